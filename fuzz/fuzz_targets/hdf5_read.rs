//! HDF5 (MagNav.jl's flat datasets), the reader alone: `log::inspect` (the datasets as a table,
//! its CSV, the log) and, when that fails, `log::read_log` on its own may not panic, overflow,
//! hang or allocate without bound, whatever the bytes. The `hdf5-pure` crate parses the
//! structure; this target is what shows that hostile superblocks, object headers, B-trees,
//! chunk indexes and deflate streams come back as errors.
//!
//! The whole input is the file; bit 0 of its length names a dataset as a column (`current` →
//! `mag_4_uc`), so the refusal of a dataset that cannot be a column is reached too.
#![no_main]

use libfuzzer_sys::fuzz_target;
use magcomp::log::{Format, ReadOptions};

fuzz_target!(|data: &[u8]| {
    let mut read = ReadOptions {
        format: Some(Format::Hdf5),
        ..ReadOptions::default()
    };
    if data.len() & 1 == 1 {
        read.columns.insert("current".into(), "mag_4_uc".into());
    }
    if magcomp::log::inspect(data, "fuzz.h5", &read).is_err() {
        let _ = magcomp::log::read_log(data, "fuzz.h5", &read);
    }
});
