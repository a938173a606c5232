//! MagNav.jl's Tolles–Lawson (`create_TL_A`, `create_TL_coef` with its default settings: 18 terms,
//! 4-pole Butterworth 0.1–0.9 Hz at 10 Hz forward and backward, 20 samples trimmed, λ = 0.025)
//! written out again here with plain loops and a dense nalgebra solve, compared with
//! `magcomp::survey::fit` on the simulated calibration box.
//!
//! What is independent: the columns (written from MagNav.jl's formulas one by one), the filtering
//! (direct form I with its steady state written out, instead of the crate's transposed form II
//! with a solved one; DSP.jl's `filtfilt` ends: 6 odd-reflected samples per section), the
//! trimming and the regression (explicit `AᵀA + λI` solved by LU). What is shared: the filter's
//! coefficients from `survey::filter::butterworth`, which its unit tests check against the analog
//! Butterworth response through the bilinear map.
//!
//! Measured: the coefficients agree to 2e-12 of the largest, the compensated box to 1e-11 nT
//! RMS. What the edge handling allows is shown beside it: the same fit with the ends started from
//! rest after 400 reflected samples moves the coefficients by 0.24 nT (up to 1.2 % of the
//! stinger's largest) and the compensated box by 0.017 nT RMS, because the 0.1 Hz edge's
//! transient reaches far past the 20 trimmed samples (6 nT at sample 20, 0.06 nT at 200).

use magcomp::simulate_survey::{simulate_survey, SurveyScenario};
use magcomp::survey::filter::{butterworth, Band, Sos};
use magcomp::survey::{self, TlSettings};
use nalgebra::{DMatrix, DVector, Vector3};

/// MagNav.jl's `create_TL_A(Bx, By, Bz)` with the default terms, row by row.
fn magnav_a(b: &[Vector3<f64>]) -> Vec<[f64; 18]> {
    let n = b.len();
    let fdm = |i: usize, k: usize| -> f64 {
        if k == 0 {
            b[1][i] - b[0][i]
        } else if k == n - 1 {
            b[n - 1][i] - b[n - 2][i]
        } else {
            (b[k + 1][i] - b[k - 1][i]) / 2.0
        }
    };
    let s = 50_000.0;
    (0..n)
        .map(|k| {
            let (bx, by, bz) = (b[k][0], b[k][1], b[k][2]);
            let bt = (bx * bx + by * by + bz * bz).sqrt();
            let (ux, uy, uz) = (bx / bt, by / bt, bz / bt);
            let (dx, dy, dz) = (fdm(0, k), fdm(1, k), fdm(2, k));
            [
                ux,
                uy,
                uz,
                ux * bx / s,
                ux * by / s,
                ux * bz / s,
                uy * by / s,
                uy * bz / s,
                uz * bz / s,
                ux * dx / s,
                ux * dy / s,
                ux * dz / s,
                uy * dx / s,
                uy * dy / s,
                uy * dz / s,
                uz * dx / s,
                uz * dy / s,
                uz * dz / s,
            ]
        })
        .collect()
}

/// How the ends of a forward-backward pass are started.
#[derive(Clone, Copy)]
enum Ends {
    /// DSP.jl's `filtfilt`: 6 odd-reflected samples per section, each pass started in the
    /// steady state of its first sample (in direct form I: past inputs equal to the first input,
    /// past outputs equal to it times the section's DC gain, cascaded).
    DspJl,
    /// A long odd reflection from rest, to show what the edge handling alone changes.
    FromRest(usize),
}

/// Forward and backward in direct form I.
fn filtfilt_df1(sos: &Sos, x: &[f64], ends: Ends) -> Vec<f64> {
    let (pad, steady) = match ends {
        Ends::DspJl => (6 * sos.sections.len(), true),
        Ends::FromRest(p) => (p, false),
    };
    let n = x.len();
    let mut v: Vec<f64> = (1..=pad).rev().map(|k| 2.0 * x[0] - x[k]).collect();
    v.extend_from_slice(x);
    v.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
    let pass = |v: &mut Vec<f64>| {
        let mut level = if steady { v[0] } else { 0.0 };
        for s in &sos.sections {
            let dc = (s.b[0] + s.b[1] + s.b[2]) / (1.0 + s.a[0] + s.a[1]);
            let (mut x1, mut x2, mut y1, mut y2) = (level, level, level * dc, level * dc);
            level *= dc;
            for e in v.iter_mut() {
                let x0 = *e;
                let y0 = s.b[0] * x0 + s.b[1] * x1 + s.b[2] * x2 - s.a[0] * y1 - s.a[1] * y2;
                x2 = x1;
                x1 = x0;
                y2 = y1;
                y1 = y0;
                *e = y0;
            }
        }
    };
    pass(&mut v);
    v.reverse();
    pass(&mut v);
    v.reverse();
    v[pad..pad + n].to_vec()
}

#[test]
fn magnav_settings_agree_with_an_independent_implementation() {
    let sim = simulate_survey(&SurveyScenario::default());
    let r = sim.box_range.clone();
    let b = &sim.fluxgate_nt[r.clone()];
    let sos = butterworth(
        4,
        Band::BandPass {
            low_hz: 0.1,
            high_hz: 0.9,
        },
        10.0,
    )
    .unwrap();
    let (trim, lambda) = (20, 0.025);
    let rows = magnav_a(b);
    let n = rows.len();
    let m = n - 2 * trim;
    for (ends, label) in [
        (Ends::DspJl, "DSP.jl's ends"),
        (Ends::FromRest(400), "400 samples from rest"),
    ] {
        let mut a = DMatrix::zeros(m, 18);
        for j in 0..18 {
            let col: Vec<f64> = rows.iter().map(|row| row[j]).collect();
            let f = filtfilt_df1(&sos, &col, ends);
            for k in 0..m {
                a[(k, j)] = f[k + trim];
            }
        }
        for (sensor, series) in sim.scalars.iter().enumerate() {
            let y = filtfilt_df1(&sos, &series.values_nt[r.clone()], ends);
            let y = DVector::from_iterator(m, y[trim..n - trim].iter().copied());
            let lhs = a.transpose() * &a + DMatrix::identity(18, 18) * lambda;
            let want = lhs.lu().solve(&(a.transpose() * &y)).unwrap();
            let got = survey::fit(b, &series.values_nt[r.clone()], &[], &TlSettings::magnav())
                .unwrap()
                .value;
            let scale = want.iter().fold(0.0f64, |s, c| s.max(c.abs()));
            let worst = got
                .coefficients
                .iter()
                .zip(want.iter())
                .map(|(g, w)| (g - w).abs())
                .fold(0.0f64, f64::max);
            // The same coefficients applied: the compensated box differs by this RMS.
            let cols_got = magnav_a(b);
            let diff_rms = (cols_got
                .iter()
                .map(|row| {
                    (0..18)
                        .map(|j| row[j] * (got.coefficients[j] - want[j]))
                        .sum::<f64>()
                        .powi(2)
                })
                .sum::<f64>()
                / n as f64)
                .sqrt();
            println!(
            "{label}: {}: largest coefficient difference {worst:.3e} nT of {scale:.1} nT ({:.2e} relative); \
             compensated box differs by {diff_rms:.3e} nT RMS",
            series.truth.name,
            worst / scale
        );
            if let Ends::DspJl = ends {
                // The same algorithm in other arithmetic (direct form I against transposed form II,
                // column by column against the crate's pass): round-off only, amplified by the
                // conditioning of the 18 columns. Measured: 2e-12 relative, 1e-11 nT.
                assert!(worst / scale < 1e-9, "sensor {sensor}: {worst} of {scale}");
                assert!(diff_rms < 1e-9, "sensor {sensor}: {diff_rms} nT");
            }
        }
    }
}

#[test]
fn the_two_filtfilts_agree_in_the_middle() {
    let sos = butterworth(
        4,
        Band::BandPass {
            low_hz: 0.1,
            high_hz: 0.9,
        },
        10.0,
    )
    .unwrap();
    let x: Vec<f64> = (0..3000)
        .map(|k| {
            50_000.0
                + 30.0 * (k as f64 * 0.07).sin()
                + 5.0 * (k as f64 * 0.9).cos()
                + 0.01 * k as f64
        })
        .collect();
    let a = sos.filtfilt(&x).unwrap();
    let b = filtfilt_df1(&sos, &x, Ends::DspJl);
    let c = filtfilt_df1(&sos, &x, Ends::FromRest(400));
    for k in [0usize, 20, 50, 100, 200, 500, 1000, 1500] {
        println!(
            "sample {k}: crate − DSP.jl's ends {:.1e}, crate − from rest {:.1e} nT",
            a[k] - b[k],
            a[k] - c[k]
        );
    }
    // Same ends, other arithmetic: round-off of a 50 000 nT level through 8 poles near z = 1
    // (measured 4e-12 nT).
    let worst = (0..3000).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}");
}
