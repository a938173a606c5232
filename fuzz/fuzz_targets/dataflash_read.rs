//! ArduPilot DataFlash, the reader alone: `log::inspect` (the streams, the log, and the log again as
//! calibrated onboard when a calibration was undone) and, when that fails, `log::read_log` on
//! its own may not panic, overflow, hang or allocate without bound. The fast twin of the
//! `dataflash` target, which also runs the fit per input; this one reaches the 10⁶ executions of
//! issue 10 in minutes.
//!
//! The whole input is the file; the options come from its length, so that the seeds of the
//! `dataflash` target serve unchanged: bit 0 keeps the onboard calibration, bits 1–2 choose the
//! magnetometer (guessed, `MAG2`, `MAG:1`, instance `2`), bits 3–4 the attitude source (guessed,
//! `AHR2`, `NKQ1`, `XKQ1`), bit 5 a time window and a short gap limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::{Format, ReadOptions};

fn options(len: usize) -> ReadOptions {
    let pick =
        |shift: u32, values: [Option<&str>; 4]| values[(len >> shift) & 3].map(str::to_string);
    let windowed = (len >> 5) & 1 == 1;
    ReadOptions {
        format: Some(Format::Dataflash),
        keep_onboard_calibration: len & 1 == 1,
        mag_instance: pick(1, [None, Some("MAG2"), Some("MAG:1"), Some("2")]),
        attitude_source: pick(3, [None, Some("AHR2"), Some("NKQ1"), Some("XKQ1")]),
        window_s: windowed.then_some([10.5, 12.0]),
        max_gap_s: windowed.then_some(0.05),
        ..ReadOptions::default()
    }
}

fuzz_target!(|data: &[u8]| {
    let read = options(data.len());
    // `inspect` reads the log itself; only when it stops early is the reader run on its own.
    if magcomp::log::inspect(data, "fuzz.bin", &read).is_err() {
        let _ = magcomp::log::read_log(data, "fuzz.bin", &read);
    }
});
