//! Correct rounding of the delimited-text number parser: every decimal string must give the
//! same double as the standard library's `str::parse::<f64>` (correctly rounded, IEEE round half
//! to even), bit for bit, on random strings of many digit counts and exponents and on
//! adversarial ones: exact halfway points between neighbouring doubles and their nearest
//! neighbours above and below, mantissas of 20 and more digits, subnormals, huge exponents, `-0`
//! and leading zeros, and decimals of 16–19 digits just below and above halfway points (the
//! hardest for Eisel–Lemire on the parsed mantissa). Fixed seeds. Each string is parsed where the fast eight-digit path can
//! read it (followed by more cells) and at the end of the text (the scalar path), and once more
//! through the whole reader as a magnetometer column.

#[path = "readers_util/mod.rs"]
mod readers_util;

use magcomp::log::delimited::{parse_cell, parse_number};
use magcomp::log::{read_log, ReadOptions};
use readers_util::XorShift;

/// The decimal digits of `n · 2^k` as `(digits, power of ten)`: `n · 2^k = digits · 10^power`,
/// exactly (for `k < 0`, `n · 2^k = n · 5^(−k) · 10^k`).
fn exact_decimal(n: u64, k: i32) -> (String, i32) {
    // Little-endian limbs of 10⁹.
    let mut limbs: Vec<u64> = vec![n % 1_000_000_000, n / 1_000_000_000 % 1_000_000_000];
    limbs.push(n / 1_000_000_000_000_000_000);
    let (factor, times, power) = if k >= 0 { (2, k, 0) } else { (5, -k, k) };
    for _ in 0..times {
        let mut carry = 0u64;
        for limb in limbs.iter_mut() {
            let x = *limb * factor + carry;
            *limb = x % 1_000_000_000;
            carry = x / 1_000_000_000;
        }
        if carry > 0 {
            limbs.push(carry);
        }
    }
    while limbs.len() > 1 && limbs.last() == Some(&0) {
        limbs.pop();
    }
    let mut text = limbs.last().unwrap().to_string();
    for limb in limbs.iter().rev().skip(1) {
        text.push_str(&format!("{limb:09}"));
    }
    (text, power)
}

/// `digits · 10^power` written with the decimal point after the first digit.
fn scientific(digits: &str, power: i32) -> String {
    let exponent = power + digits.len() as i32 - 1;
    if digits.len() == 1 {
        format!("{digits}e{exponent}")
    } else {
        format!("{}.{}e{exponent}", &digits[..1], &digits[1..])
    }
}

/// The decimal integer one less (`digits` > 0, no sign).
fn decrement(digits: &str) -> String {
    let mut bytes = digits.as_bytes().to_vec();
    let mut i = bytes.len();
    while i > 0 {
        i -= 1;
        if bytes[i] == b'0' {
            bytes[i] = b'9';
        } else {
            bytes[i] -= 1;
            break;
        }
    }
    let text = String::from_utf8(bytes).unwrap();
    let trimmed = text.trim_start_matches('0');
    if trimmed.is_empty() {
        "0".into()
    } else {
        trimmed.into()
    }
}

/// A random finite double's exact halfway point to the next double up, and strings just above
/// and below it and truncated to 17–25 significant digits.
fn halfway_cases(rng: &mut XorShift, out: &mut Vec<String>) {
    let bits = rng.next() & 0x7FEF_FFFF_FFFF_FFFF;
    let (field, fraction) = (bits >> 52, bits & ((1 << 52) - 1));
    let (m, e) = if field == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1 << 52), field as i32 - 1075)
    };
    let (digits, power) = exact_decimal(2 * m + 1, e - 1);
    out.push(scientific(&digits, power));
    out.push(scientific(&format!("{digits}000001"), power - 6));
    let below = decrement(&digits);
    if below != "0" {
        out.push(scientific(&format!("{below}999999"), power - 6));
    }
    let keep = 17 + rng.below(9);
    if digits.len() > keep {
        let cut = digits.len() - keep;
        out.push(scientific(&digits[..keep], power + cut as i32));
    }
}

/// A random decimal: 1–30 digits, a decimal point anywhere (or none), an optional exponent up
/// to ±350, optional sign and leading zeros.
fn random_decimal(rng: &mut XorShift) -> String {
    let mut text = String::new();
    match rng.below(4) {
        0 => text.push('-'),
        1 if rng.below(4) == 0 => text.push('+'),
        _ => {}
    }
    if rng.below(6) == 0 {
        text.push_str(&"0".repeat(1 + rng.below(4)));
    }
    // Short numbers are the common case; long ones exercise the fallback.
    let count = if rng.below(3) == 0 {
        1 + rng.below(30)
    } else {
        1 + rng.below(12)
    };
    let point = rng.below(count + 2);
    for i in 0..count {
        if i == point {
            text.push('.');
        }
        text.push((b'0' + rng.below(10) as u8) as char);
    }
    if point == count && rng.below(2) == 0 {
        text.push('.');
    }
    if rng.below(3) == 0 {
        text.push(if rng.below(2) == 0 { 'e' } else { 'E' });
        match rng.below(3) {
            0 => text.push('-'),
            1 => text.push('+'),
            _ => {}
        }
        let exponent = if rng.below(4) == 0 {
            rng.below(351)
        } else {
            rng.below(30)
        };
        text.push_str(&exponent.to_string());
    }
    text
}

/// Strings chosen by hand: boundaries, subnormals, overflow, signed zeros, long mantissas.
const FIXED: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "+0.000e10",
    "00000000000000000000000000.000000000000000000001",
    "0000123.4500",
    "0.1",
    "0.2",
    "0.3",
    "1e23",
    "8.98846567431158e307",
    "1.7976931348623157e308",
    "1.7976931348623158e308",
    "1.7976931348623159e308",
    "1e308",
    "1e309",
    "1e400",
    "-1e400",
    "2.2250738585072011e-308",
    "2.2250738585072012e-308",
    "2.2250738585072014e-308",
    "4.9406564584124654e-324",
    "2.4703282292062327e-324",
    "2.4703282292062328e-324",
    "2.47032822920623272e-324",
    "1e-320",
    "1e-400",
    "9007199254740992",
    "9007199254740993",
    "9007199254740994",
    "9007199254740995",
    "9007199254740993.0000000000000000001",
    "18014398509481985",
    "123456789012345678901234567890",
    "0.12345678901234567890123456789",
    "3.14159265358979323846264338327950288",
    "7.2057594037927933e16",
    "4503599627370496.5",
    "4503599627370497.5",
    "1448997445238699",
    "2.2250738585072011360574097967091319759348195463516456480234261098e-308",
    "48469.4",
    "-41629.764",
    "135.230956",
];

/// Parse `text` as the row parser does, in the middle of a row and at the end of the text, and
/// compare with `str::parse` bit for bit.
fn check(text: &str) {
    let want: f64 = text.parse().unwrap_or_else(|e| panic!("{text}: {e}"));
    for padded in [
        format!("{text},1.5,2.25,3,4,5,6,7,8,9,10\n"),
        text.to_string(),
    ] {
        let (got, end) =
            parse_number(padded.as_bytes(), 0).unwrap_or_else(|| panic!("{text}: no number"));
        assert_eq!(end, text.len(), "{text}: stopped at {end}");
        assert_eq!(got.to_bits(), want.to_bits(), "{text}: {got:e} != {want:e}");
    }
    let cell = parse_cell(&format!(" {text} "), false).unwrap();
    assert_eq!(cell.to_bits(), want.to_bits(), "{text} as a cell");
}

#[test]
fn random_decimals_round_like_std() {
    let mut rng = XorShift(0x5EED_0001);
    for _ in 0..200_000 {
        check(&random_decimal(&mut rng));
    }
}

#[test]
fn halfway_points_round_like_std() {
    let mut rng = XorShift(0x5EED_0002);
    let mut cases = Vec::new();
    for _ in 0..5_000 {
        halfway_cases(&mut rng, &mut cases);
    }
    // Every double has a halfway point above it, so these cover all binades.
    assert!(cases.len() > 15_000, "{} cases", cases.len());
    for case in &cases {
        check(case);
    }
}

#[test]
fn short_near_halfway_decimals_round_like_std() {
    // The hardest inputs for Eisel–Lemire on a mantissa of at most 19 digits: the halfway point
    // between two doubles cut to 16–19 significant digits (just below it) and the next decimal of
    // that length (just above), for doubles from about 10^−45 to 10^69, where its table applies.
    let mut rng = XorShift(0x5EED_0004);
    let mut checked = 0;
    for _ in 0..20_000 {
        let field = 925 + rng.below(330) as u64;
        let m = (rng.next() & ((1 << 52) - 1)) | (1 << 52);
        let (digits, power) = exact_decimal(2 * m + 1, field as i32 - 1075 - 1);
        for keep in 16..=19 {
            if digits.len() <= keep {
                continue;
            }
            let cut = (digits.len() - keep) as i32;
            let below: u64 = digits[..keep].parse().unwrap();
            for mantissa in [below, below + 1] {
                check(&scientific(&mantissa.to_string(), power + cut));
                checked += 1;
            }
        }
    }
    assert!(checked > 100_000, "{checked} cases");
}

#[test]
fn adversarial_strings_round_like_std() {
    for text in FIXED {
        check(text);
    }
    // 2^53 + 1 is halfway between two doubles: ties go to the even one.
    let (v, _) = parse_number(b"9007199254740993", 0).unwrap();
    assert_eq!(v, 9007199254740992.0);
    let (zero, _) = parse_number(b"-0", 0).unwrap();
    assert!(zero == 0.0 && zero.is_sign_negative());
}

#[test]
fn helpers_write_exact_halfway_points() {
    // 1 and its successor 1 + 2^-52: halfway is 1 + 2^-53 = 1.00000000000000011102230246251565404236316680908203125.
    let (digits, power) = exact_decimal(2 * (1u64 << 52) + 1, -53);
    assert_eq!(
        scientific(&digits, power),
        "1.00000000000000011102230246251565404236316680908203125e0"
    );
    assert_eq!(decrement("1000"), "999");
}

#[test]
fn the_reader_rounds_cells_like_std() {
    // A magnetometer column of random decimals (finite, nT as named, so no scaling) read through
    // the whole reader, in one piece and in parallel pieces alike.
    let mut rng = XorShift(0x5EED_0003);
    let mut text = String::from("time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg\n");
    let mut want = Vec::new();
    while want.len() < 50_000 {
        let cell = random_decimal(&mut rng);
        let v: f64 = cell.parse().unwrap();
        if !v.is_finite() {
            continue;
        }
        text.push_str(&format!(
            "{},{cell},20000,40000,1.5,-2.25,{}\n",
            want.len(),
            want.len() % 360
        ));
        want.push(v);
    }
    let log = read_log(text.as_bytes(), "rounding.csv", &ReadOptions::default())
        .unwrap()
        .value;
    assert_eq!(log.len(), want.len());
    for (b, w) in log.mag_body_nt.iter().zip(&want) {
        assert_eq!(b.x.to_bits(), w.to_bits(), "{w:e}");
    }
}
