//! PX4 ULog, end to end: the reader, `inspect`, and the pipeline's whole fit per input (IGRF
//! along the track when the log has position and UTC), none of which may panic, overflow, hang
//! or allocate without bound. The slow target (tens of executions per second: the estimator
//! dominates); it finds the estimator's bugs on parsed logs. `ulog_read` is its fast
//! reader-only twin.
//!
//! The whole input is the file. The length's lowest bit chooses whether the onboard calibration
//! is undone (the default) or kept, so that both paths are explored.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::{Format, ReadOptions};
use magcomp::pipeline::{self, FitRequest};

fuzz_target!(|data: &[u8]| {
    let read = ReadOptions {
        format: Some(Format::Ulog),
        keep_onboard_calibration: data.len() % 2 == 1,
        ..ReadOptions::default()
    };
    let _ = magcomp::log::inspect(data, "fuzz.ulg", &read);
    let request = FitRequest {
        read,
        ..FitRequest::default()
    };
    let _ = pipeline::fit_bytes(data, "fuzz.ulg", &request);
});
