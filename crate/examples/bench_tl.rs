//! Benchmark of the Tolles–Lawson fit (prints numbers; not a test): 1e4, 1e5 and 1e6 samples of a
//! manoeuvring aircraft at 10 Hz, 18 terms, band-pass 0.1–0.9 Hz, trim 20, λ fixed (MagNav.jl's
//! 0.025) and chosen by 10-block validation over 25 values.
//!
//! In the same run, for comparison on the same machine and load: the vector side's 1e6-sample
//! benchmarks of `magcomp::bench` (the plain twelve-parameter fit, and the estimator with lag
//! search and robust weights at 1e5, as `bench_fit` prints them). The load average is printed
//! before and after.
//!
//! Run with `cargo run --release --features bench --example bench_tl`.

use magcomp::attitude::q_from_aerospace;
use magcomp::survey::ridge::Lambda;
use magcomp::survey::tl::{self, TermSet};
use magcomp::survey::{fit, TlSettings};
use nalgebra::Vector3;
use std::time::Instant;

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|l| l.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn main() {
    println!("load average (1, 5, 15 min) before: {}", load_average());
    let start = Instant::now();
    let clock = move || start.elapsed().as_secs_f64() * 1000.0;
    let plain = magcomp::bench::bench_fit(1_000_000, 3, &clock).expect("fits");
    println!(
        "vector fit (plain, 12 parameters), {:>9} samples: {:8.1} ms (best of 3)",
        plain.samples, plain.best_ms
    );
    for samples in [100_000, 1_000_000] {
        let est = magcomp::bench::bench_estimate(samples, 1, &clock).expect("estimates");
        println!(
            "vector estimator (auto, lag, robust), {:>9} samples: {:8.1} ms (1 run)",
            est.samples, est.best_ms
        );
    }
    let field = Vector3::new(17_600.0, -3_900.0, 51_300.0);
    for samples in [10_000usize, 100_000, 1_000_000] {
        let b: Vec<Vector3<f64>> = (0..samples)
            .map(|k| {
                let t = k as f64 / 10.0;
                let roll = 0.17 * (t * 1.3).sin();
                let pitch = 0.09 * (t * 0.9 + 1.0).sin();
                let yaw = t * 0.01 + 0.09 * (t * 1.1).sin();
                q_from_aerospace(roll, pitch, yaw).inverse_transform_vector(&field)
            })
            .collect();
        let truth: Vec<f64> = (0..18).map(|j| 10.0 * (j as f64 - 8.5)).collect();
        let cols = tl::columns(&b, None, &TermSet::default(), &[]).expect("finite");
        let y: Vec<f64> = tl::interference(&cols, &truth)
            .iter()
            .map(|i| field.norm() + i)
            .collect();
        drop(cols);
        for (label, lambda) in [
            ("fixed λ", Lambda::Fixed(0.025)),
            ("λ by validation", Lambda::Auto),
        ] {
            let settings = TlSettings {
                lambda,
                ..TlSettings::default()
            };
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let t0 = Instant::now();
                let model = fit(&b, &y, &[], &settings).expect("fits");
                best = best.min(t0.elapsed().as_secs_f64() * 1000.0);
                std::hint::black_box(model);
            }
            println!(
                "TL fit, {samples:>9} samples, 18 terms, {label:16}: {best:8.1} ms (best of 3)"
            );
        }
    }
    println!("load average (1, 5, 15 min) after: {}", load_average());
}
