//! The correctly rounded double nearest `w · 10^q`, for a decimal mantissa `w` the row parser has
//! already read (at most 19 digits, so exact in a `u64`) and a power of ten `q` in
//! [`Q_MIN`]`..=`[`Q_MAX`]: the Eisel–Lemire algorithm.
//!
//! Write `w · 10^q = w · 5^q · 2^q`. A table holds the 128 leading bits of `5^q` (for `q < 0`,
//! of `2^b / 5^−q`, rounded up), normalised so that bit 127 is set. One 64 × 64 → 128-bit product
//! of the normalised `w` with the table's high word, and a second one with its low word when the
//! first leaves the rounding bits undecided, give the 55 leading bits of `w · 5^q`; the binary
//! exponent is `⌊q · log₂ 10⌋` plus the shifts. Rounding those to 53 bits, half to even, is the
//! correctly rounded result, except in the rare products whose discarded bits are all ones
//! outside `−27 ≤ q ≤ 55`, where the truncated table may have hidden a carry: then this returns
//! `None` and the caller uses `fast-float2`'s exact parser. The range keeps the results normal
//! and finite (`10^−64 ≤ w · 10^q < 2⁶⁴ · 10⁵⁵`), so neither subnormals nor overflow arise here.
//!
//! Why it is here: the numbers that shortest round-trip printers write (Python, pandas, Rust,
//! JavaScript) have 16 or 17 significant digits, beyond Clinger's fast path (mantissa ≤ 2⁵³).
//! `fast-float2` implements the same algorithm, but from the text, so every such number was read
//! twice; this takes the mantissa as the row parser leaves it. Its products are written with
//! 32-bit halves in WebAssembly, which has no 64 × 64 → 128-bit multiplication (the `u128` form
//! is a call to a general 128-bit multiply there).
//!
//! The table is computed at compile time from its definition (exact integer arithmetic on
//! 512-bit numbers), not copied. The unit tests check it against independently known powers, and
//! `tests/number_rounding.rs` checks the results bit for bit against `str::parse::<f64>`.
//!
//! References: D. Lemire, *Number parsing at a gigabyte per second*, Software: Practice and
//! Experience 51(8), 2021 (sections 5 and 6); N. Mushtak and D. Lemire, *Fast number parsing
//! without fallback*, Software: Practice and Experience 53(6), 2023.

/// The smallest power of ten taken here: sensor logs rarely print anything smaller.
pub const Q_MIN: i32 = -64;
/// The largest power of ten taken here: `5^55` is the largest power of five below 2¹²⁸, so the
/// positive entries are exact.
pub const Q_MAX: i32 = 55;

/// `w · 10^q` correctly rounded to the nearest double (ties to even), or `None` when `q` is
/// outside [`Q_MIN`]`..=`[`Q_MAX`] or the product cannot be rounded with certainty (the caller
/// then parses the text exactly). `w` is the exact decimal mantissa; the sign is the caller's.
#[inline]
pub fn to_f64(w: u64, q: i32) -> Option<f64> {
    if !(Q_MIN..=Q_MAX).contains(&q) {
        return None;
    }
    if w == 0 {
        return Some(0.0);
    }
    let lz = w.leading_zeros();
    let w = w << lz;
    let (hi5, lo5) = POWERS_OF_FIVE[(q - Q_MIN) as usize];
    // 55 bits decide the rounding: 52 explicit, the implicit one, one for the top bit of the
    // product (it may start at bit 127 or 126) and the rounding bit.
    const MASK: u64 = u64::MAX >> 55;
    let (mut lo, mut hi) = mul_64x64(w, hi5);
    if hi & MASK == MASK {
        let (_, second_hi) = mul_64x64(w, lo5);
        lo = lo.wrapping_add(second_hi);
        if second_hi > lo {
            hi += 1;
        }
    }
    if lo == u64::MAX && !(-27..=55).contains(&q) {
        return None;
    }
    let upper = (hi >> 63) as i32;
    let mut mantissa = hi >> (upper + 9);
    // ⌊q · log₂ 10⌋ + 63 (exact for |q| ≤ 4 · 10⁴), plus the double's exponent bias.
    let mut power2 = ((q.wrapping_mul(152_170 + 65_536)) >> 16) + 63 + upper - lz as i32 + 1023;
    // An exact halfway product (only possible for small |q|): round to even, not up.
    if lo <= 1 && (-4..=23).contains(&q) && mantissa & 3 == 1 && (mantissa << (upper + 9)) == hi {
        mantissa &= !1;
    }
    mantissa += mantissa & 1;
    mantissa >>= 1;
    if mantissa >= 2 << 52 {
        mantissa = 1 << 52;
        power2 += 1;
    }
    mantissa &= !(1 << 52);
    debug_assert!(
        power2 > 0 && power2 < 0x7FF,
        "q = {q} keeps the result normal"
    );
    Some(f64::from_bits(mantissa | (power2 as u64) << 52))
}

/// `a · b` as `(low, high)` 64-bit words.
#[cfg(not(target_arch = "wasm32"))]
#[inline(always)]
fn mul_64x64(a: u64, b: u64) -> (u64, u64) {
    let r = a as u128 * b as u128;
    (r as u64, (r >> 64) as u64)
}

#[cfg(target_arch = "wasm32")]
use mul_halves as mul_64x64;

/// [`mul_64x64`] from four 32 × 32 → 64-bit products (each an `i64.mul` in WebAssembly).
#[cfg_attr(not(any(test, target_arch = "wasm32")), allow(dead_code))]
#[inline(always)]
fn mul_halves(a: u64, b: u64) -> (u64, u64) {
    let (a0, a1) = (a & 0xFFFF_FFFF, a >> 32);
    let (b0, b1) = (b & 0xFFFF_FFFF, b >> 32);
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    // The middle column: at most 3 · (2³² − 1) < 2³⁴, no overflow.
    let middle = (p00 >> 32) + (p01 & 0xFFFF_FFFF) + (p10 & 0xFFFF_FFFF);
    let lo = (middle << 32) | (p00 & 0xFFFF_FFFF);
    let hi = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32);
    (lo, hi)
}

/// `(high, low)` words of the normalised 128-bit power of five for each `q` from [`Q_MIN`].
static POWERS_OF_FIVE: [(u64, u64); (Q_MAX - Q_MIN + 1) as usize] = powers_of_five();

/// A 512-bit unsigned integer, little-endian 64-bit limbs: room for `2^b` with the largest `b`
/// the table needs (`2 · 149 + 128 = 426` at `q = −64`).
type Big = [u64; 8];

const fn big_one_shl(shift: u32) -> Big {
    let mut x = [0u64; 8];
    x[(shift / 64) as usize] = 1 << (shift % 64);
    x
}

const fn big_from_u128(v: u128) -> Big {
    let mut x = [0u64; 8];
    x[0] = v as u64;
    x[1] = (v >> 64) as u64;
    x
}

/// The number of significant bits.
const fn big_bits(x: &Big) -> u32 {
    let mut i = 8;
    while i > 0 {
        i -= 1;
        if x[i] != 0 {
            return 64 * i as u32 + 64 - x[i].leading_zeros();
        }
    }
    0
}

const fn big_bit(x: &Big, i: u32) -> u64 {
    (x[(i / 64) as usize] >> (i % 64)) & 1
}

const fn big_ge(a: &Big, b: &Big) -> bool {
    let mut i = 8;
    while i > 0 {
        i -= 1;
        if a[i] != b[i] {
            return a[i] > b[i];
        }
    }
    true
}

const fn big_add(a: &Big, b: &Big) -> Big {
    let mut out = [0u64; 8];
    let mut carry = 0u64;
    let mut i = 0;
    while i < 8 {
        let (s, c1) = a[i].overflowing_add(b[i]);
        let (s, c2) = s.overflowing_add(carry);
        out[i] = s;
        carry = (c1 || c2) as u64;
        i += 1;
    }
    out
}

const fn big_sub(a: &Big, b: &Big) -> Big {
    let mut out = [0u64; 8];
    let mut borrow = 0u64;
    let mut i = 0;
    while i < 8 {
        let (d, b1) = a[i].overflowing_sub(b[i]);
        let (d, b2) = d.overflowing_sub(borrow);
        out[i] = d;
        borrow = (b1 || b2) as u64;
        i += 1;
    }
    out
}

/// `x · 2 + bit`.
const fn big_shl1(x: &Big, bit: u64) -> Big {
    let mut out = [0u64; 8];
    let mut carry = bit;
    let mut i = 0;
    while i < 8 {
        out[i] = (x[i] << 1) | carry;
        carry = x[i] >> 63;
        i += 1;
    }
    out
}

const fn big_shr(x: &Big, shift: u32) -> Big {
    let mut out = [0u64; 8];
    let (limbs, bits) = ((shift / 64) as usize, shift % 64);
    let mut i = 0;
    while i + limbs < 8 {
        let mut v = x[i + limbs] >> bits;
        if bits > 0 && i + limbs + 1 < 8 {
            v |= x[i + limbs + 1] << (64 - bits);
        }
        out[i] = v;
        i += 1;
    }
    out
}

const fn big_add1(x: &Big) -> Big {
    let mut out = *x;
    let mut i = 0;
    while i < 8 {
        let (v, carry) = out[i].overflowing_add(1);
        out[i] = v;
        if !carry {
            break;
        }
        i += 1;
    }
    out
}

/// `⌊n / d⌋`, bit by bit.
const fn big_div(n: &Big, d: &Big) -> Big {
    let mut quotient = [0u64; 8];
    let mut remainder = [0u64; 8];
    let mut i = big_bits(n);
    while i > 0 {
        i -= 1;
        remainder = big_shl1(&remainder, big_bit(n, i));
        quotient = big_shl1(&quotient, 0);
        if big_ge(&remainder, d) {
            remainder = big_sub(&remainder, d);
            quotient[0] |= 1;
        }
    }
    quotient
}

/// The table entry for `q`: for `q ≥ 0`, `5^q`; for `q < 0`, `⌊2^b / 5^−q⌋ + 1` with
/// `b = z + 127` (`q ≥ −27`) or `b = 2z + 128`, where `2^z` is the least power of two not below
/// `5^−q`; then shifted (truncating) so that its leading bit is bit 127 (Lemire 2021, section 5).
const fn power_of_five(q: i32) -> (u64, u64) {
    // 5^|q|, in 512 bits (5^64 < 2^149).
    let mut power5: Big = big_from_u128(1);
    let mut k = 0;
    while k < q.unsigned_abs() {
        // × 5 = × 4 + × 1.
        power5 = big_add(&big_shl1(&big_shl1(&power5, 0), 0), &power5);
        k += 1;
    }
    let mut c = if q >= 0 {
        power5
    } else {
        // 5^k (k ≥ 1) is never a power of two, so the least 2^z not below it has z = its
        // number of bits.
        let z = big_bits(&power5);
        let b = if q >= -27 { z + 127 } else { 2 * z + 128 };
        big_add1(&big_div(&big_one_shl(b), &power5))
    };
    let bits = big_bits(&c);
    if bits > 128 {
        c = big_shr(&c, bits - 128);
    } else {
        let mut s = bits;
        while s < 128 {
            c = big_shl1(&c, 0);
            s += 1;
        }
    }
    (c[1], c[0])
}

const fn powers_of_five() -> [(u64, u64); (Q_MAX - Q_MIN + 1) as usize] {
    let mut table = [(0u64, 0u64); (Q_MAX - Q_MIN + 1) as usize];
    let mut i = 0;
    while i < table.len() {
        table[i] = power_of_five(Q_MIN + i as i32);
        i += 1;
    }
    table
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_holds_the_leading_bits_of_the_powers_of_five() {
        let at = |q: i32| POWERS_OF_FIVE[(q - Q_MIN) as usize];
        assert_eq!(at(0), (1 << 63, 0));
        assert_eq!(at(1), (0xA000_0000_0000_0000, 0));
        assert_eq!(at(2), (0xC800_0000_0000_0000, 0));
        // 5^55, the largest entry that is exact, normalised.
        let p55 = 5u128.pow(55);
        let p55 = p55 << p55.leading_zeros();
        assert_eq!(at(55), ((p55 >> 64) as u64, p55 as u64));
        // 1/5 = 0.0011 0011… in binary: 2^130 / 5 rounded up.
        assert_eq!(at(-1), (0xCCCC_CCCC_CCCC_CCCC, 0xCCCC_CCCC_CCCC_CCCD));
        // 1/25 and 1/125 (the 128-bit reciprocals, rounded up).
        assert_eq!(at(-2), (0xA3D7_0A3D_70A3_D70A, 0x3D70_A3D7_0A3D_70A4));
        assert_eq!(at(-3), (0x8312_6E97_8D4F_DF3B, 0x645A_1CAC_0831_26EA));
        // Every entry is normalised.
        assert!(POWERS_OF_FIVE.iter().all(|&(hi, _)| hi >> 63 == 1));
    }

    #[test]
    fn the_wide_product_is_exact() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..10_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let y = x.rotate_left(29) ^ 0xDEAD_BEEF;
            let r = x as u128 * y as u128;
            assert_eq!(mul_halves(x, y), (r as u64, (r >> 64) as u64));
            assert_eq!(mul_64x64(x, y), (r as u64, (r >> 64) as u64));
        }
        assert_eq!(mul_halves(u64::MAX, u64::MAX), (1, u64::MAX - 1));
    }

    #[test]
    fn mantissas_and_powers_round_like_std() {
        let mut x: u64 = 0x0123_4567_89AB_CDEF;
        let mut ambiguous = 0;
        for n in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // Mantissas of every length up to 19 digits, powers over the whole range.
            let digits = 1 + (x % 19) as u32;
            let w = (x >> 8) % 10u64.pow(digits);
            let q = Q_MIN + (n % (Q_MAX - Q_MIN + 1) as u64) as i32;
            let want: f64 = format!("{w}e{q}").parse().unwrap();
            match to_f64(w, q) {
                Some(got) => assert_eq!(got.to_bits(), want.to_bits(), "{w}e{q}"),
                None => ambiguous += 1,
            }
        }
        // The fallback is for rare products only.
        assert!(
            ambiguous < 20,
            "{ambiguous} products left to the exact parser"
        );
        assert_eq!(to_f64(5, Q_MAX + 1), None);
        assert_eq!(to_f64(5, Q_MIN - 1), None);
        assert_eq!(to_f64(0, -10), Some(0.0));
        // 2^53 + 1 is halfway between two doubles: ties go to the even one.
        assert_eq!(
            to_f64(9_007_199_254_740_993, 0),
            Some(9_007_199_254_740_992.0)
        );
        assert_eq!(to_f64(u64::MAX, 0), Some(18_446_744_073_709_551_615.0));
    }
}
