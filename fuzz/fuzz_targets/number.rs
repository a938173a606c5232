//! The row parser's number reader against the standard library's, bit for bit: whatever text
//! `parse_number` reads as a number must give the double that `str::parse::<f64>` gives for the
//! same characters (correctly rounded, ties to even). A differential target: it finds wrong
//! roundings in the fast paths (Clinger, Eisel–Lemire on the parsed mantissa, the eight-digit
//! path) and text the two accept differently, as well as panics.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::delimited::parse_number;

fuzz_target!(|data: &[u8]| {
    let Some((got, end)) = parse_number(data, 0) else {
        return;
    };
    let text = std::str::from_utf8(&data[..end]).expect("a number read is ASCII");
    let number = text.trim_start_matches(' ');
    let want: f64 = number
        .parse()
        .unwrap_or_else(|e| panic!("{number:?} was read as {got:e}, but str::parse refuses it: {e}"));
    assert_eq!(
        got.to_bits(),
        want.to_bits(),
        "{number:?}: {got:e} against str::parse's {want:e}"
    );
});
