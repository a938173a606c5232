//! Delimited text (CSV, TSV, whitespace, Geosoft XYZ …) with a mapping, the reader alone: the
//! path of the page's mapping step, `log::inspect` (dialect, layout and mapping guess with the
//! user's overrides, then the log read through that mapping), `log::read_log` on its own, and
//! the streaming reader in small chunks, none of which may panic, overflow, hang or allocate
//! without bound, and the last of which must read what `read_log` reads. The fast twin of the
//! `delimited` target, which also runs the fit per input.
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
    let _ = magcomp::log::inspect(file, "fuzz.csv", &read);
    let whole = magcomp::log::read_log(file, "fuzz.csv", &read);
    // The streaming reader (the CLI's, and pushed piece by piece the page's) reads the same log
    // with the same warnings, here in chunks of 64 bytes to 4 kB that cut lines anywhere.
    let delimited = magcomp::log::detect_format(file, "fuzz.csv", &read)
        == magcomp::log::Format::Delimited;
    if let (true, Ok(whole)) = (delimited, &whole) {
        let chunk = 64 + usize::from(control[1]) * 16;
        let streamed =
            magcomp::log::delimited::read_from(file, Vec::new(), "fuzz.csv", &read, chunk);
        assert_eq!(
            format!("{streamed:?}"),
            format!("{:?}", Ok::<_, magcomp::Error>(whole)),
            "chunks of {chunk} bytes"
        );
    }
});
