//! Delimited text (CSV, TSV, whitespace, Geosoft XYZ …) with a mapping: the reader, `inspect`,
//! and the pipeline's fit, none of which may panic, overflow or hang.
//!
//! Input layout: six control bytes, then the file. The control bytes choose the overrides a
//! user can give (delimiter, header, attitude convention, units, quaternion order, a constant
//! reference instead of the automatic one) and up to two `--map ROLE=COLUMN` entries, so that
//! the fuzzer explores the mapping code as well as the guesses. Six zero bytes mean "guess
//! everything", which is how scripts/fuzz.sh prefixes the real and generated seed files.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::{AngleUnit, Convention, Format, MagUnit, QuatOrder, ReadOptions, TimeUnit};
use magcomp::pipeline::{self, FitRequest};
use magcomp::reference::{ReferenceChoice, ReferenceSpec};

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

fn options(control: &[u8; 6]) -> (ReadOptions, ReferenceSpec) {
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

fuzz_target!(|data: &[u8]| {
    let (control, file) = match data.split_first_chunk::<6>() {
        Some((control, file)) => (*control, file),
        None => ([0; 6], data),
    };
    let (read, reference) = options(&control);
    let _ = magcomp::log::inspect(file, "fuzz.csv", &read);
    let request = FitRequest {
        read,
        reference,
        ..FitRequest::default()
    };
    let _ = pipeline::fit_bytes(file, "fuzz.csv", &request);
});
