//! Benchmark of the IGRF-14 evaluator on a realistic survey track.
//!
//! One million samples at 100 Hz (2.8 hours), an aircraft flying 60 m/s survey lines 4 km long
//! joined by 400 m turns, 150 m above the ellipsoid with a ±5 m altitude wave, near Changsha,
//! continuous UTC time from 2026-05-01T08:00Z. Positions come from a 10 Hz GPS with 2 cm of
//! noise per fix, interpolated linearly onto the 100 Hz magnetometer timestamps (what the log
//! readers do); the noise is what limits reuse in practice. Prints points per second for the
//! single-point API, a prepared epoch, the exact track evaluator and the track evaluator with
//! reuse, and the largest difference reuse made. Each rate is the best of five repetitions, so a
//! busy machine disturbs it less.
//!
//! Run with `cargo run --release --example bench_igrf` (add `-- 200000` for fewer points).

use magcomp::igrf::{self, IgrfEpoch, TrackOptions};
use magcomp::log::Geodetic;
use std::time::Instant;

fn track(n: usize) -> (Vec<Geodetic>, Vec<f64>) {
    let (lat0, lon0) = (28.2f64.to_radians(), 112.9f64.to_radians());
    let (m_north, m_east) = (6_378_137.0, 6_378_137.0 * lat0.cos());
    let t0 = igrf::parse_utc("2026-05-01T08:00Z").expect("a valid time");
    let (speed, line, radius) = (60.0, 4000.0, 400.0);
    let turn = std::f64::consts::PI * radius;
    let lap = 2.0 * (line + turn);
    let mut state = 1u64;
    let mut noise = move || {
        // A cheap deterministic noise of about 2 cm standard deviation.
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.07
    };
    // The true path at time t, metres east and north of the origin and height.
    let path = |t: f64| -> (f64, f64, f64) {
        let s = (speed * t) % lap;
        let laps = ((speed * t) / lap).floor();
        let (e, nn) = if s < line {
            (s, 0.0)
        } else if s < line + turn {
            let a = (s - line) / radius;
            (line + radius * a.sin(), radius - radius * a.cos())
        } else if s < 2.0 * line + turn {
            (line - (s - line - turn), 2.0 * radius)
        } else {
            let a = (s - 2.0 * line - turn) / radius;
            (-radius * a.sin(), radius + radius * a.cos())
        };
        let h = 150.0 + 5.0 * (2.0 * std::f64::consts::PI * t / 60.0).sin();
        (e, nn + 2000.0 * laps, h)
    };
    // GPS fixes every 0.1 s with noise, then linear interpolation to the 100 Hz samples.
    let fixes: Vec<(f64, f64, f64)> = (0..=n / 10 + 1)
        .map(|j| {
            let (e, nn, h) = path(j as f64 / 10.0);
            (e + noise(), nn + noise(), h + noise())
        })
        .collect();
    let mut positions = Vec::with_capacity(n);
    let mut years = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / 100.0;
        let (j, w) = (k / 10, (k % 10) as f64 / 10.0);
        let (a, b) = (fixes[j], fixes[j + 1]);
        let e = a.0 + w * (b.0 - a.0);
        let nn = a.1 + w * (b.1 - a.1);
        let h = a.2 + w * (b.2 - a.2);
        positions.push(Geodetic {
            lat_rad: lat0 + nn / m_north,
            lon_rad: lon0 + e / m_east,
            height_m: h,
        });
        years.push(igrf::decimal_year_from_unix_s(t0 + t));
    }
    (positions, years)
}

/// The best rate over five repetitions of `work`, which handles `points` points.
fn best_rate<T>(points: usize, mut work: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..5 {
        let start = Instant::now();
        let out = work();
        best = best.min(start.elapsed().as_secs_f64());
        last = Some(out);
    }
    (points as f64 / best, last.expect("five runs"))
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let (positions, years) = track(n);
    println!(
        "IGRF-14 benchmark: {n} points at 100 Hz, moving aircraft, continuous time (best of 5)"
    );

    // The single-point API: validity checks and a coefficient piece per call.
    let m = n.min(200_000);
    let (rate, sum) = best_rate(m, || {
        (0..m)
            .map(|k| {
                igrf::igrf(&positions[k], years[k])
                    .expect("valid")
                    .value
                    .f_nt
            })
            .sum::<f64>()
    });
    println!(
        "  igrf() per point, with SV and F/H/D/I: {rate:>10.0} points/s  (mean F {:.1} nT)",
        sum / m as f64
    );

    // One prepared epoch, field only.
    let epoch = IgrfEpoch::new(years[0]).expect("valid").value;
    let (rate, sum) = best_rate(n, || {
        (0..n)
            .map(|k| epoch.b_ned_nt(&positions[k], years[k]).z)
            .sum::<f64>()
    });
    println!(
        "  IgrfEpoch::b_ned_nt, field only:       {rate:>10.0} points/s  (mean Z {:.1} nT)",
        sum / n as f64
    );

    let (rate, exact) = best_rate(n, || {
        igrf::b_ned_track_with(
            &positions,
            &years,
            TrackOptions {
                reuse_tolerance_nt: None,
            },
        )
        .expect("valid")
        .value
    });
    println!("  b_ned_track, exact at every point:     {rate:>10.0} points/s");

    let (rate, reused) = best_rate(n, || {
        igrf::b_ned_track(&positions, &years).expect("valid").value
    });
    let worst = exact
        .iter()
        .zip(&reused)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    println!(
        "  b_ned_track, reuse (bound {} nT):    {rate:>10.0} points/s  (largest added error {worst:.1e} nT)",
        igrf::track::DEFAULT_REUSE_TOLERANCE_NT
    );
}
