//! Benchmark of the plain twelve-parameter fit and of the estimator (auto selection, lag
//! search, robust weights) (prints numbers; not a test): 1e4, 1e5 and 1e6 samples.
//!
//! Run with `cargo run --release --example bench_fit`. Targets: 1e6 samples in under 50 ms, and
//! memory for the fit independent of N beyond the input arrays (the peak resident set is read from
//! /proc/self/status before and after the fit).

use magcomp::fit::{fit, FitOptions, Reference};
use magcomp::simulate::{simulate, Scenario};
use std::time::Instant;

fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() {
    let start = Instant::now();
    let clock = move || start.elapsed().as_secs_f64() * 1000.0;
    for samples in [10_000usize, 100_000, 1_000_000] {
        let sim = simulate(&Scenario {
            samples,
            ..Scenario::default()
        });
        let before = peak_rss_kib();
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t0 = clock();
            let f = fit(
                &sim.log.mag_body_nt,
                &sim.log.q_ned_from_body,
                Reference::Constant(sim.scenario.reference_ned_nt),
                &FitOptions::default(),
            )
            .expect("the simulated log fits");
            best = best.min(clock() - t0);
            std::hint::black_box(f);
        }
        let after = peak_rss_kib();
        let growth = match (before, after) {
            (Some(b), Some(a)) => format!("{} KiB", a.saturating_sub(b)),
            _ => "unknown".into(),
        };
        println!(
            "fit native: {samples:>8} samples  best {best:8.2} ms  {:6.1} M samples/s  peak-RSS growth during fit {growth}",
            samples as f64 / best / 1000.0
        );
    }
    // The estimator's target: at most 4× the plain fit of 1e6 samples (43 ms → 172 ms).
    for samples in [10_000usize, 100_000, 1_000_000] {
        let before = peak_rss_kib();
        let r = magcomp::bench::bench_estimate(samples, 3, &clock).expect("the flight fits");
        let growth = match (before, peak_rss_kib()) {
            (Some(b), Some(a)) => format!("{} KiB", a.saturating_sub(b)),
            _ => "unknown".into(),
        };
        println!(
            "estimate native (auto, lag, robust, 1 regressor): {samples:>8} samples  best {:8.2} ms  {:6.2} M samples/s  peak-RSS growth {growth}  (target for 1e6: 172 ms)",
            r.best_ms,
            r.samples_per_s / 1e6
        );
    }
}
