//! Delimited text (CSV, TSV, whitespace, Geosoft XYZ …) with a mapping, end to end: the reader,
//! `inspect`, and the pipeline's whole fit per input, none of which may panic, overflow or hang.
//! The slow target (tens of executions per second: the estimator dominates); it finds the
//! estimator's bugs on parsed files. `delimited_read` is its fast reader-only twin.
//!
//! Input layout: six control bytes, then the file (see `common/delimited.rs`): the overrides a
//! user can give (delimiter, header, attitude convention, units, quaternion order, a constant
//! reference instead of the automatic one) and up to two `--map ROLE=COLUMN` entries, so that
//! the fuzzer explores the mapping code as well as the guesses. Six zero bytes mean "guess
//! everything", which is how the seeds prefix the real and generated files.
#![no_main]

#[path = "common/delimited.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use magcomp::pipeline::{self, FitRequest};

fuzz_target!(|data: &[u8]| {
    let (control, file) = common::split(data);
    let (read, reference) = common::options(&control);
    let _ = magcomp::log::inspect(file, "fuzz.csv", &read);
    let request = FitRequest {
        read,
        reference,
        ..FitRequest::default()
    };
    let _ = pipeline::fit_bytes(file, "fuzz.csv", &request);
});
