//! The six control bytes of the delimited targets (`delimited`, `delimited_read`): the overrides
//! a user can give, chosen by the fuzzer so that it explores the mapping code as well as the
//! guesses. Six zero bytes mean "guess everything", which is how the seeds (fuzz/seeds) prefix
//! the real and generated files.
//!
//! Byte 0: bits 0–2 the delimiter (guessed, `,`, tab, `;`, `|`, whitespace), bits 3–4 the header
//! (guessed, yes, no), bit 5 the `xyzw` quaternion order, bit 6 a constant reference instead of
//! the automatic one (for the fit; the reader-only target reads it as radian positions), bit 7
//! free (the reader-only target: the `FLUXB` magnetometer). Byte 1: bits 0–1 the attitude
//! convention, bits 2–4 the magnetometer unit, bits 5–6 the angle unit, bit 7 milliseconds.
//! Bytes 2–5: up to two `--map ROLE=COLUMN` entries (role 0 means none).

use magcomp::log::{AngleUnit, Convention, Format, MagUnit, QuatOrder, ReadOptions, TimeUnit};
use magcomp::reference::{ReferenceChoice, ReferenceSpec};

/// Splits an input into its control bytes and the file; an input shorter than six bytes is a
/// file read with every guess.
pub fn split(data: &[u8]) -> ([u8; 6], &[u8]) {
    match data.split_first_chunk::<6>() {
        Some((control, file)) => (*control, file),
        None => ([0; 6], data),
    }
}

/// The roles of `ReadOptions::columns`, and a few names that are not roles.
const ROLES: [&str; 28] = [
    "time", "time_utc", "mag_x", "mag_y", "mag_z", "alpha", "beta", "gamma", "roll", "pitch",
    "yaw", "qw", "qx", "qy", "qz", "ref_n", "ref_e", "ref_d", "ref_u", "lat", "lon", "height",
    "current", "throttle", "date", "", "mag_w", "#1",
];

/// Column names seen in real files, for a mapping by name.
const NAMES: [&str; 8] = [
    "time_s", "mag_x_nt", "FLUXB_X", "INS_LAT", "AZIMUTH", "TIME", "/", "*",
];

fn column(byte: u8) -> String {
    match byte {
        0 => "none".into(),
        1..=200 => format!("#{byte}"),
        _ => NAMES[usize::from(byte - 201) % NAMES.len()].into(),
    }
}

pub fn options(control: &[u8; 6]) -> (ReadOptions, ReferenceSpec) {
    let [c0, c1, c2, c3, c4, c5] = *control;
    let mut read = ReadOptions {
        format: Some(Format::Delimited),
        delimiter: [
            None,
            Some(','),
            Some('\t'),
            Some(';'),
            Some('|'),
            Some(' '),
            None,
            None,
        ][usize::from(c0 & 7)],
        header: [None, Some(true), Some(false), None][usize::from((c0 >> 3) & 3)],
        quat_order: (c0 & 0x20 != 0).then_some(QuatOrder::Xyzw),
        convention: [
            None,
            Some(Convention::Paper),
            Some(Convention::Aerospace),
            Some(Convention::Quaternion),
        ][usize::from(c1 & 3)],
        mag_unit: [
            None,
            Some(MagUnit::Nt),
            Some(MagUnit::Ut),
            Some(MagUnit::Mg),
            Some(MagUnit::G),
            Some(MagUnit::T),
            None,
            None,
        ][usize::from((c1 >> 2) & 7)],
        angle_unit: [None, Some(AngleUnit::Deg), Some(AngleUnit::Rad), None]
            [usize::from((c1 >> 5) & 3)],
        time_unit: (c1 & 0x80 != 0).then_some(TimeUnit::Ms),
        ..ReadOptions::default()
    };
    for (role, col) in [(c2, c3), (c4, c5)] {
        if role != 0 {
            let name = ROLES[usize::from(role - 1) % ROLES.len()];
            read.columns.insert(name.to_string(), column(col));
        }
    }
    let reference = if c0 & 0x40 != 0 {
        ReferenceSpec {
            choice: ReferenceChoice::ConstantNed {
                ned_nt: [35186.7, -2135.5, 33265.9],
            },
            total_field_nt: None,
        }
    } else {
        ReferenceSpec::default()
    };
    (read, reference)
}
