//! Number parsing for delimited text: the exact fast path the row parser uses, and the slow
//! path for cells that need trimming, quotes or a decimal comma.
//!
//! [`parse_number`] reads a decimal at a byte offset without allocating. Short decimals (at most
//! 16 integer and 15 fraction digits, no exponent, 32 bytes of text left from the number's
//! start) go through a SWAR path that converts eight digits per step inside a fixed 32-byte
//! window; everything else through a scalar loop. Both are exact: the Clinger fast path
//! (mantissa ≤ 2⁵³, |exponent| ≤ 22, so one correctly rounded IEEE multiplication or division
//! gives the correctly rounded result) is taken only when it applies. Other numbers of at most 19
//! digits (as the 17-digit output of shortest round-trip printers) go to Eisel–Lemire on the
//! mantissa already read ([`super::eisel_lemire`]); the rest (more digits, powers of ten beyond
//! its table, and its rare undecided products) to `fast-float2`, which parses the text exactly.
//! The tests below and `tests/number_rounding.rs` check every path bit for bit against the
//! standard library's `str::parse::<f64>`.
//!
//! Reference: W. D. Clinger, *How to read floating point numbers accurately*, PLDI 1990.

use super::eisel_lemire;

/// Parse a cell as a number the slow way: trimmed, unquoted, decimal comma allowed.
pub fn parse_cell(text: &str, decimal_comma: bool) -> Option<f64> {
    let t = text.trim().trim_matches('"').trim();
    if t.is_empty() {
        return None;
    }
    if let Ok(v) = t.parse::<f64>() {
        return Some(v);
    }
    if decimal_comma && t.contains(',') {
        return t.replace(',', ".").parse::<f64>().ok();
    }
    None
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// Parse a decimal number at `bytes[i..]` (after blanks), returning the value and the index
/// after it.
///
/// Exact: the Clinger fast path is taken only when the decimal mantissa is at most 2⁵³ and the
/// power of ten at most 22 in magnitude (both exactly representable, so one IEEE operation gives
/// the correctly rounded result); everything else goes to `str::parse::<f64>`. Returns `None` when
/// no number starts at `i`.
#[inline]
pub fn parse_number(bytes: &[u8], mut i: usize) -> Option<(f64, usize)> {
    while bytes.get(i) == Some(&b' ') {
        i += 1;
    }
    if let Some(window) = bytes
        .get(i..i + SWAR_WINDOW)
        .and_then(|w| <&[u8; SWAR_WINDOW]>::try_from(w).ok())
    {
        if let Some((v, len)) = parse_number_swar(window) {
            return Some((v, i + len));
        }
    }
    parse_number_scalar(bytes, i)
}

/// The bytes the eight-digit path may read from where the number starts: a sign, 16 integer
/// digits, the point, 8 fraction digits and the byte after them (27), rounded up. A fixed-size
/// window lets the compiler drop the bounds checks inside it.
const SWAR_WINDOW: usize = 32;

/// Up to eight ASCII digits at the start of `chunk` (little-endian bytes): their value and
/// count (SWAR, no loop).
#[inline(always)]
fn eight_digits(chunk: u64) -> (u64, usize) {
    let sub = chunk.wrapping_sub(0x3030_3030_3030_3030);
    // A byte is a digit when (b − '0') < 10; borrows and carries only move towards later bytes,
    // which lie after the first non-digit and are masked off.
    let nondigit = (sub | sub.wrapping_add(0x7676_7676_7676_7676)) & 0x8080_8080_8080_8080;
    let count = (nondigit.trailing_zeros() / 8) as usize;
    if count == 0 {
        return (0, 0);
    }
    // Keep the digits and move them to the high bytes, so leading bytes are zeros.
    let v = sub << (8 * (8 - count));
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let v = ((v & 0x0000_00FF_0000_00FF)
        .wrapping_mul(100 + (1_000_000 << 32))
        .wrapping_add(((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32))))
        >> 32;
    (v, count)
}

/// The eight bytes of the window from `i`, little-endian.
#[inline(always)]
fn load8(window: &[u8; SWAR_WINDOW], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&window[i..i + 8]);
    u64::from_le_bytes(a)
}

const POW10_U64: [u64; 16] = [
    1,
    10,
    100,
    1000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
    10_000_000_000,
    100_000_000_000,
    1_000_000_000_000,
    10_000_000_000_000,
    100_000_000_000_000,
    1_000_000_000_000_000,
];

/// The fast path for short decimals (at most 16 integer and 15 fraction digits, 19 in all, no
/// exponent) at the start of the window: the value and its length, or `None` to hand the number
/// to the scalar parser. Mantissas above 2⁵³ go to Eisel–Lemire from here.
#[inline(always)]
fn parse_number_swar(w: &[u8; SWAR_WINDOW]) -> Option<(f64, usize)> {
    let neg = w[0] == b'-';
    let mut i = (neg || w[0] == b'+') as usize;
    let (mut mant, n1) = eight_digits(load8(w, i));
    i += n1;
    let mut digits = n1;
    if n1 == 8 {
        let (m2, n2) = eight_digits(load8(w, i));
        if n2 == 8 {
            return None;
        }
        // At most 16 digits: below 10¹⁶, no overflow.
        mant = mant * POW10_U64[n2] + m2;
        i += n2;
        digits += n2;
    }
    let mut fraction = 0;
    if w[i] == b'.' {
        let (mut f, mut nf) = eight_digits(load8(w, i + 1));
        if nf == 8 {
            // A second group of fraction digits, when the window holds it and the byte after.
            if i + 17 > SWAR_WINDOW {
                return None;
            }
            let (f2, nf2) = eight_digits(load8(w, i + 9));
            if nf2 == 8 {
                return None;
            }
            // Below 10⁸ · 10⁷ + 10⁷: no overflow.
            f = f * POW10_U64[nf2] + f2;
            nf = 8 + nf2;
        }
        // At most 19 digits stay below 10¹⁹ < 2⁶⁴; more go to the scalar parser. (Counting
        // digits rather than `checked_mul`, which is a 128-bit multiplication call in
        // WebAssembly.)
        if digits + nf > 19 {
            return None;
        }
        mant = mant * POW10_U64[nf] + f;
        fraction = nf;
        digits += nf;
        i += 1 + nf;
    }
    // `| 0x20` folds 'E' into 'e'.
    if digits == 0 || w[i] | 0x20 == b'e' {
        return None;
    }
    if mant > (1u64 << 53) {
        // Up to 19 digits (17 is what a shortest round-trip printer writes): beyond Clinger's
        // fast path, so Eisel–Lemire on the mantissa read, or else the exact general parser on
        // the same text.
        return match eisel_lemire::to_f64(mant, -(fraction as i32)) {
            Some(v) => Some((if neg { -v } else { v }, i)),
            None => exact(&w[..i]).map(|v| (v, i)),
        };
    }
    let v = mant as f64 / POW10[fraction];
    Some((if neg { -v } else { v }, i))
}

/// The correctly rounded value of the decimal text `text` (a sign, digits, a point, digits, an
/// exponent; nothing else), for the numbers the fast paths cannot take: `fast-float2`
/// (Eisel–Lemire, with an exact big-decimal fallback; correctly rounded like `str::parse`, about
/// twice as fast on such numbers and without the UTF-8 check).
#[inline]
fn exact(text: &[u8]) -> Option<f64> {
    fast_float2::parse::<f64, _>(text).ok()
}

/// The general scalar parser (any length, exponents), exact like [`parse_number`].
#[inline]
fn parse_number_scalar(bytes: &[u8], mut i: usize) -> Option<(f64, usize)> {
    let n = bytes.len();
    while i < n && bytes[i] == b' ' {
        i += 1;
    }
    let start = i;
    let mut neg = false;
    if i < n && (bytes[i] == b'-' || bytes[i] == b'+') {
        neg = bytes[i] == b'-';
        i += 1;
    }
    let mut mant: u64 = 0;
    let mut digits = 0u32;
    let mut exp: i32 = 0;
    while i < n {
        let d = bytes[i].wrapping_sub(b'0');
        if d > 9 {
            break;
        }
        mant = mant.wrapping_mul(10).wrapping_add(d as u64);
        digits += 1;
        i += 1;
    }
    let int_digits = digits;
    if i < n && bytes[i] == b'.' {
        i += 1;
        while i < n {
            let d = bytes[i].wrapping_sub(b'0');
            if d > 9 {
                break;
            }
            mant = mant.wrapping_mul(10).wrapping_add(d as u64);
            digits += 1;
            exp -= 1;
            i += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    let _ = int_digits;
    if i < n && (bytes[i] == b'e' || bytes[i] == b'E') {
        let mut j = i + 1;
        let mut eneg = false;
        if j < n && (bytes[j] == b'-' || bytes[j] == b'+') {
            eneg = bytes[j] == b'-';
            j += 1;
        }
        let mut e: i32 = 0;
        let estart = j;
        while j < n && bytes[j].is_ascii_digit() {
            if e < 100_000 {
                e = e * 10 + (bytes[j] - b'0') as i32;
            }
            j += 1;
        }
        if j == estart {
            return None;
        }
        exp += if eneg { -e } else { e };
        i = j;
    }
    if digits <= 19 {
        let v = if mant <= (1u64 << 53) && (-22..=22).contains(&exp) {
            let m = mant as f64;
            if exp < 0 {
                m / POW10[(-exp) as usize]
            } else {
                m * POW10[exp as usize]
            }
        } else if let Some(v) = eisel_lemire::to_f64(mant, exp) {
            v
        } else {
            return exact(&bytes[start..i]).map(|v| (v, i));
        };
        return Some((if neg { -v } else { v }, i));
    }
    exact(&bytes[start..i]).map(|v| (v, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_exact() {
        let cases = [
            "0",
            "1",
            "-1",
            "3.14159",
            "-0.000123",
            "1e10",
            "1.5E-7",
            "123456789012345678",
            "1234567890123456789012",
            "0.1",
            "2.2250738585072014e-308",
            "1.7976931348623157e308",
            "+5.",
            ".5",
            "48469.4",
            "-33265.9",
            "9007199254740993",
        ];
        for c in cases {
            let (v, end) = parse_number(c.as_bytes(), 0).unwrap();
            assert_eq!(end, c.len(), "{c}");
            assert_eq!(v, c.parse::<f64>().unwrap(), "{c}");
        }
        assert!(parse_number(b"-", 0).is_none());
        assert!(parse_number(b"abc", 0).is_none());
        assert!(parse_number(b"1e", 0).is_none());
    }

    #[test]
    fn shortest_round_trip_text_reads_back_exactly() {
        // What Rust, Python and JavaScript print for computed values: up to 17 significant
        // digits, which the two-group fraction path and `fast-float2` take.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..20000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = (x >> 11) as f64 / (1u64 << 53) as f64 * 10f64.powi((x % 13) as i32 - 4)
                - 0.5 * 10f64.powi((x % 5) as i32);
            let padded = format!("{v},1.5,2.25,3,4,5,6,7,8,9,10");
            let (got, end) = parse_number(padded.as_bytes(), 0).unwrap();
            assert_eq!(got.to_bits(), v.to_bits(), "{padded}");
            assert_eq!(padded.as_bytes()[end], b',', "{padded}");
        }
    }

    #[test]
    fn swar_matches_scalar() {
        let mut x: u64 = 12345;
        for _ in 0..20000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let int_digits = (x % 22) as usize;
            let frac_digits = ((x >> 8) % 18) as usize;
            let mut t = String::new();
            if x & (1 << 20) != 0 {
                t.push('-');
            }
            for k in 0..int_digits {
                t.push((b'0' + ((x >> (k * 3 % 60)) % 10) as u8) as char);
            }
            if frac_digits > 0 || int_digits == 0 {
                t.push('.');
                for k in 0..frac_digits.max(1) {
                    t.push((b'0' + ((x >> (k * 5 % 59)) % 10) as u8) as char);
                }
            }
            let padded = format!("{t},1.5,2.25,3,4,5,6,7,8,9,10");
            let got = parse_number(padded.as_bytes(), 0);
            let want = parse_number_scalar(padded.as_bytes(), 0);
            assert_eq!(got, want, "{t}");
            if let Some((v, end)) = got {
                assert_eq!(end, t.len(), "{t}");
                assert_eq!(v, t.parse::<f64>().unwrap(), "{t}");
            }
        }
    }
}
