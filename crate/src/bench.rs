//! Benchmarks that run alike natively (`examples/bench_fit.rs`) and in WebAssembly (`bench_fit`,
//! `bench_estimate` in `wasm.rs`, printed by `scripts/bench-wasm.mjs`): the plain fit and the
//! estimator on simulated logs, timed with the caller's clock. Built only with the `bench`
//! feature, so neither the library nor the page's wasm carries them.

use crate::error::Result;
use crate::estimate;
use crate::fit::{self, FitOptions};
use crate::simulate::{self, Scenario, Trajectory};
use nalgebra::Vector3;
use serde::Serialize;

/// Timing of [`bench_fit`].
#[derive(Debug, Clone, Serialize)]
pub struct BenchFit {
    pub samples: usize,
    pub repeats: usize,
    /// The fastest of the repeats, milliseconds.
    pub best_ms: f64,
    pub samples_per_s: f64,
}

/// Times the fit alone (no parsing) on a simulated log of `samples` random attitudes, best of
/// `repeats`. `now_ms` is the caller's clock, so the same code runs natively and in WebAssembly.
pub fn bench_fit(samples: usize, repeats: usize, now_ms: &dyn Fn() -> f64) -> Result<BenchFit> {
    let sim = simulate::simulate(&Scenario {
        samples,
        ..Scenario::default()
    });
    let reference = fit::Reference::Constant(sim.scenario.reference_ned_nt);
    best_of(samples, repeats, now_ms, || {
        fit::fit(
            &sim.log.mag_body_nt,
            &sim.log.q_ned_from_body,
            reference,
            &FitOptions::default(),
        )
    })
}

/// The fastest of `repeats` runs of `work`, timed with the caller's clock.
fn best_of<T>(
    samples: usize,
    repeats: usize,
    now_ms: &dyn Fn() -> f64,
    mut work: impl FnMut() -> Result<T>,
) -> Result<BenchFit> {
    let mut best_ms = f64::INFINITY;
    for _ in 0..repeats.max(1) {
        let t0 = now_ms();
        let out = work()?;
        let elapsed = now_ms() - t0;
        std::hint::black_box(out);
        best_ms = best_ms.min(elapsed);
    }
    Ok(BenchFit {
        samples,
        repeats: repeats.max(1),
        best_ms,
        samples_per_s: samples as f64 / (best_ms / 1000.0),
    })
}

/// Times the estimator (auto selection over the ladder, lag search, robust weights, one
/// battery-current regressor) on a simulated flight of `samples` samples: tilted turns at
/// 100 Hz with a 25 ms lag, current interference and 1 % spikes. Best of `repeats`.
pub fn bench_estimate(
    samples: usize,
    repeats: usize,
    now_ms: &dyn Fn() -> f64,
) -> Result<BenchFit> {
    let sim = simulate::simulate(&Scenario {
        samples,
        trajectory: Trajectory::YawTilt {
            tilt_rad: 20f64.to_radians(),
        },
        time_lag_s: 0.025,
        current_k_nt_per_a: Some(Vector3::new(12.0, -8.0, 25.0)),
        spike_fraction: 0.01,
        spike_nt: 3000.0,
        ..Scenario::default()
    });
    let input = estimate::Input {
        log: &sim.log,
        reference: fit::Reference::Constant(sim.scenario.reference_ned_nt),
        name: "bench",
    };
    best_of(samples, repeats, now_ms, || {
        estimate::estimate(std::slice::from_ref(&input), &estimate::Options::default())
    })
}
