//! PX4 ULog: the reader, `inspect`, and the pipeline's fit (IGRF along the track when the log has
//! position and UTC), none of which may panic, overflow, hang or allocate without bound.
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
