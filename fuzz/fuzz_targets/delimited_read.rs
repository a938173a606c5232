//! Delimited text (CSV, TSV, whitespace, Geosoft XYZ …) with a mapping, the reader alone: the
//! path of the page's mapping step, `log::inspect` (dialect, layout and mapping guess with the
//! user's overrides, then the log read through that mapping) and, when that fails,
//! `log::read_log` on its own, none of which may panic, overflow, hang or allocate without
//! bound. The fast twin of the `delimited` target, which also runs the fit per input.
//!
//! Input layout: six control bytes, then the file, as in `delimited` (see `common/delimited.rs`),
//! so that the seeds and regressions of that target serve unchanged. The bits that choose the
//! fit's reference there choose reader options here: bit 6 of byte 0 reads latitude and
//! longitude as radians, bit 7 picks the `FLUXB` magnetometer of a multi-fluxgate survey file.
#![no_main]

#[path = "common/delimited.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use magcomp::log::AngleUnit;

fuzz_target!(|data: &[u8]| {
    let (control, file) = common::split(data);
    let (mut read, _reference) = common::options(&control);
    if control[0] & 0x40 != 0 {
        read.position_unit = Some(AngleUnit::Rad);
    }
    if control[0] & 0x80 != 0 {
        read.mag_instance = Some("FLUXB".into());
    }
    // `inspect` reads the log itself; only when it stops early is the reader run on its own.
    if magcomp::log::inspect(file, "fuzz.csv", &read).is_err() {
        let _ = magcomp::log::read_log(file, "fuzz.csv", &read);
    }
});
