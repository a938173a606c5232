//! PX4 ULog, the reader alone: `log::inspect` (the streams, the log, and the log again as
//! calibrated onboard when a calibration was undone) and, when that fails, `log::read_log` on
//! its own may not panic, overflow, hang or allocate without bound. The fast twin of the
//! `ulog` target, which also runs the fit per input; this one reaches the 10⁶ executions of
//! issue 10 in minutes.
//!
//! The whole input is the file; the options come from its length, so that the seeds of the
//! `ulog` target serve unchanged: bit 0 keeps the onboard calibration, bits 1–2 choose the
//! magnetometer (guessed, `sensor_mag:1`, `sensor_combined`, instance `1`), bits 3–4 the
//! attitude source (guessed, `vehicle_attitude:1`, `vehicle_attitude`, `sensor_mag`: not an
//! attitude), bit 5 a time window and a short gap limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::{Format, ReadOptions};

fn options(len: usize) -> ReadOptions {
    let pick =
        |shift: u32, values: [Option<&str>; 4]| values[(len >> shift) & 3].map(str::to_string);
    let windowed = (len >> 5) & 1 == 1;
    ReadOptions {
        format: Some(Format::Ulog),
        keep_onboard_calibration: len & 1 == 1,
        mag_instance: pick(
            1,
            [
                None,
                Some("sensor_mag:1"),
                Some("sensor_combined"),
                Some("1"),
            ],
        ),
        attitude_source: pick(
            3,
            [
                None,
                Some("vehicle_attitude:1"),
                Some("vehicle_attitude"),
                Some("sensor_mag"),
            ],
        ),
        window_s: windowed.then_some([0.5, 2.0]),
        max_gap_s: windowed.then_some(0.05),
        ..ReadOptions::default()
    }
}

fuzz_target!(|data: &[u8]| {
    let read = options(data.len());
    // `inspect` reads the log itself; only when it stops early is the reader run on its own.
    if magcomp::log::inspect(data, "fuzz.ulg", &read).is_err() {
        let _ = magcomp::log::read_log(data, "fuzz.ulg", &read);
    }
});
