//! An expect test of the readable summary `magcomp fit` prints: the whole stdout of the binary on
//! the page's demo simulation and on one real flight (`flights/px4_190_fmuv3_esc_status.ulg`),
//! against `crate/tests/data/summary-*.txt`. Every change of what a user reads (a figure, a line,
//! its order or wording) fails here until the file is rewritten, so that it is a reviewed diff:
//! `UPDATE_EXPECT=1 cargo test --test cli_summary` writes the summaries of today. Timings are not
//! part of it: they are printed only with `--timings` (on stderr), and a line of them would be
//! dropped here. The crate's version is written as `{version}`, so a release does not change the
//! files.

mod common;

use common::temp_dir;
use std::path::Path;

/// The standard output of a `magcomp` run that must succeed.
fn magcomp(args: &[&str]) -> String {
    let out = common::magcomp(args);
    assert!(
        out.status.success(),
        "magcomp {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("the summary is UTF-8")
}

/// `magcomp fit FILE` as a user reads it: stdout, without timing lines, the version replaced.
fn summary(file: &Path) -> String {
    let text = magcomp(&["fit", file.to_str().expect("a UTF-8 path")]);
    text.lines()
        .filter(|line| !line.contains("timings:"))
        .map(|line| line.replace(env!("CARGO_PKG_VERSION"), "{version}") + "\n")
        .collect()
}

/// Compares `got` with `crate/tests/data/NAME`, or rewrites the file under `UPDATE_EXPECT=1`.
fn expect(name: &str, got: &str) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    if std::env::var("UPDATE_EXPECT").is_ok_and(|v| v == "1") {
        std::fs::write(&file, got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&file).unwrap_or_default();
    if want == got {
        return;
    }
    let (want_lines, got_lines): (Vec<&str>, Vec<&str>) =
        (want.lines().collect(), got.lines().collect());
    let first = (0..want_lines.len().max(got_lines.len()))
        .find(|&i| want_lines.get(i) != got_lines.get(i))
        .unwrap_or(0);
    panic!(
        "the summary differs from {} from line {}:\n  want: {:?}\n  got:  {:?}\n\
         (if the change is meant, rewrite it with UPDATE_EXPECT=1 and review the diff)\n\
         --- got in full ---\n{got}",
        file.display(),
        first + 1,
        want_lines.get(first),
        got_lines.get(first),
    );
}

#[test]
fn the_fit_summary_of_the_demo_flight_is_as_expected() {
    // The page's demo (web/app.js, `DEMO`): a lag, battery current, spikes and a crash, so that
    // the lag, regressor, excluded-segment and warning lines are all in the summary.
    let dir = temp_dir("demo");
    let csv = magcomp(&[
        "simulate",
        "--trajectory",
        "yaw_tilt",
        "--tilt-deg",
        "20",
        "--rate-hz",
        "10",
        "--samples",
        "3000",
        "--seed",
        "3",
        "--time-lag-s",
        "0.04",
        "--current-k-nt-per-a",
        "25,-15,40",
        "--spike-fraction",
        "0.01",
        "--spike-nt",
        "3000",
        "--crash-s",
        "200,5",
    ]);
    let file = dir.join("demo.csv");
    std::fs::write(&file, csv).unwrap();
    expect("summary-demo.txt", &summary(&file));
}

#[test]
fn the_fit_summary_of_a_real_px4_flight_is_as_expected() {
    let file = common::shared_data_dir().join("flights/px4_190_fmuv3_esc_status.ulg");
    if !file.is_file() {
        common::skip(&format!("{} is missing", file.display()));
        return;
    }
    expect("summary-px4_190.txt", &summary(&file));
}
