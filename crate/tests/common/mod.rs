//! Helpers shared by the integration tests: access to the real files beside the repository.
//!
//! Real logs and the official IGRF test vectors live in `../shared/data/` beside the repository
//! (never in it). A test that needs one and does not find it is skipped, and a skip must never
//! pass unnoticed: [`skip`] writes straight to the process's stderr, which the test harness does
//! not capture (it captures only the `print!`/`eprint!` macros), so the line shows in every
//! `cargo test` run; and under CI (environment variable `CI` set, as CI runs with `CI=true` and
//! has `../shared`), it panics, so a missing folder turns the run red instead of green.
#![allow(dead_code)]

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output};

/// `../shared/data` beside the repository root (`crate/` is one level below the root).
pub fn shared_data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data")
}

/// Whether this run is CI's: `CI` set to anything but empty, `0` or `false`.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !matches!(v.trim(), "" | "0" | "false"))
}

/// Reports a skipped test on the uncaptured stderr; under CI, fails the test instead.
pub fn skip(reason: &str) {
    assert!(
        !in_ci(),
        "../shared/data missing in CI: {reason} (CI must run with the shared data beside the repository)"
    );
    // A failed write to stderr has nowhere to be reported; the skip itself stands.
    let _ = writeln!(std::io::stderr(), "SKIPPED (not a pass): {reason}");
}

/// The bytes of `../shared/data/RELATIVE`, or `None` after [`skip`] said why.
pub fn shared_file(relative: &str) -> Option<Vec<u8>> {
    let full = shared_data_dir().join(relative);
    match std::fs::read(&full) {
        Ok(bytes) => Some(bytes),
        Err(e) => {
            skip(&format!("{} is not readable ({e})", full.display()));
            None
        }
    }
}

/// The `magcomp` binary run with `args`, its output captured.
pub fn magcomp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_magcomp"))
        .args(args)
        .output()
        .expect("the magcomp binary runs")
}

/// A fresh directory for `name` under the system's temporary directory, named after the test
/// binary and the process so that test binaries running at once never share one.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "magcomp-{}-{name}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The parameters of an exported file, written here independently of the crate's reader:
/// `NAME,value` lines (ArduPilot) or tab-separated `vehicle component NAME value type` rows
/// (QGroundControl), comments and blank lines skipped. Each value is read as the float32 the
/// firmware stores.
pub fn parameter_file(text: &str) -> std::collections::BTreeMap<String, f64> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split([',', '\t']).collect();
            let (name, value) = if f.len() == 5 {
                (f[2], f[3])
            } else {
                (f[0], f[1])
            };
            (
                name.to_string(),
                value.trim().parse::<f32>().unwrap() as f64,
            )
        })
        .collect()
}
