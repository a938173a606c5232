//! Benchmark of the Tolles–Lawson fit (prints numbers; not a test): 1e4, 1e5 and 1e6 samples of a
//! manoeuvring aircraft at 10 Hz, 18 terms, band-pass 0.1–0.9 Hz, trim 20, λ fixed (MagNav.jl's
//! 0.025) and chosen by 10-block validation over 25 values.
//!
//! Run with `cargo run --release --example bench_tl`.

use magcomp::attitude::q_from_aerospace;
use magcomp::survey::ridge::Lambda;
use magcomp::survey::tl::{self, TermSet};
use magcomp::survey::{fit, TlSettings};
use nalgebra::Vector3;
use std::time::Instant;

fn main() {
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
}
