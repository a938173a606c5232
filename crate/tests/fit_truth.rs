//! The estimator against simulated truth (fixed seeds; each tolerance says why it is what it is).
//!
//! Figures from the domain brief §3 (default scenario: random attitudes, N = 1000, 5 nT
//! magnetometer noise, 0.01° attitude noise): error due to the estimated parameters median
//! 0.50 nT RMS (99th percentile 0.80), per-sample error about 8.3 nT per component, magnitude about
//! 4.9 nT, raw error 2600–3200 nT.

use magcomp::attitude::{self, enu_from_ned};
use magcomp::decompose;
use magcomp::ellipsoid;
use magcomp::error::ErrorKind;
use magcomp::fit::{fit, Fit, FitOptions, Reference};
use magcomp::rng::Rng;
use magcomp::simulate::{simulate, true_attitude, Scenario, Simulation, Trajectory};
use nalgebra::{Matrix4, UnitQuaternion, Vector3, Vector4};

fn noise_free(trajectory: Trajectory, samples: usize) -> Scenario {
    Scenario {
        trajectory,
        samples,
        mag_noise_nt: 0.0,
        attitude_noise_rad: 0.0,
        ..Scenario::default()
    }
}

fn fit_sim(sim: &Simulation, options: &FitOptions) -> magcomp::Result<Fit> {
    fit(
        &sim.log.mag_body_nt,
        &sim.log.q_ned_from_body,
        Reference::Constant(sim.scenario.reference_ned_nt),
        options,
    )
}

fn relative_error(fit: &Fit, s: &Scenario) -> (f64, f64) {
    let a_sm = s.a_sm();
    (
        (fit.a_sm - a_sm).abs().max() / a_sm.abs().max(),
        (fit.h_p_nt - s.h_p_nt).abs().max(),
    )
}

/// The compensated body-frame vector of the inverse form, `L̂ H_o − P̂`, written here from the
/// paper's equation rather than taken from the crate.
fn compensated(fit: &Fit, h_o: &Vector3<f64>) -> Vector3<f64> {
    fit.l * h_o - fit.p_nt
}

/// RMS over components of `L̂ H_o − P̂ − C_bn H_n` on clean validation samples: the error the
/// estimated parameters cause, free of measurement noise.
fn parameter_error_nt(fit: &Fit, s: &Scenario, seed: u64) -> f64 {
    let mut rng = Rng::new(seed ^ 0xABCD);
    let a_sm = s.a_sm();
    let n = 2000;
    let mut sum2 = 0.0;
    for k in 0..n {
        let q = true_attitude(Trajectory::Random, k, n, &mut rng);
        let b = q.inverse_transform_vector(&s.reference_ned_nt);
        let h_o = a_sm * b + s.h_p_nt;
        sum2 += (compensated(fit, &h_o) - b).norm_squared();
    }
    (sum2 / (3 * n) as f64).sqrt()
}

#[test]
fn noise_free_recovery_is_exact_on_several_trajectories() {
    // Rounding alone limits these: f64 with a refinement step reaches ~1e-15 relative on
    // well-excited data; ±1° tilt has a condition number of ~140 against 1–5, hence its looser bound.
    let cases = [
        ("random N=100", Trajectory::Random, 100, 1e-12, 1e-9),
        (
            "yaw ±30° N=360",
            Trajectory::YawTilt {
                tilt_rad: 30f64.to_radians(),
            },
            360,
            1e-12,
            1e-9,
        ),
        (
            "yaw ±1° N=360",
            Trajectory::YawTilt {
                tilt_rad: 1f64.to_radians(),
            },
            360,
            1e-11,
            1e-8,
        ),
        ("random N=4", Trajectory::Random, 4, 1e-12, 1e-9),
        (
            "paper sweep N=1000",
            Trajectory::PaperSweep,
            1000,
            1e-12,
            1e-9,
        ),
        (
            "headings ±30° N=240",
            Trajectory::Headings {
                tilt_rad: 30f64.to_radians(),
            },
            240,
            1e-12,
            1e-9,
        ),
    ];
    for (name, trajectory, n, tol_a, tol_h) in cases {
        let s = noise_free(trajectory, n);
        let f = fit_sim(&simulate(&s), &FitOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let (ea, eh) = relative_error(&f, &s);
        println!(
            "{name}: relative A_sm error {ea:.2e}, H_p error {eh:.2e} nT, condition {:.1}",
            f.condition_number
        );
        assert!(ea < tol_a, "{name}: A_sm relative error {ea:e}");
        assert!(eh < tol_h, "{name}: H_p error {eh:e} nT");
    }
}

#[test]
fn default_scenario_accuracy_over_20_seeds() {
    let mut param_errors = Vec::new();
    for seed in 1..=20u64 {
        let s = Scenario {
            seed,
            ..Scenario::default()
        };
        let sim = simulate(&s);
        let f = fit_sim(&sim, &FitOptions::default()).unwrap();
        let param = parameter_error_nt(&f, &s, seed);
        param_errors.push(param);
        // The per-sample error a user sees, with the recorded (noisy) attitude, in ENU.
        let (mut comp2, mut mag2, mut raw2) = (0.0, 0.0, 0.0);
        let h_enu = enu_from_ned(&s.reference_ned_nt);
        let f_nt = s.reference_ned_nt.norm();
        for k in 0..s.samples {
            let (h_o, q) = (sim.log.mag_body_nt[k], sim.log.q_ned_from_body[k]);
            let out_enu = enu_from_ned(&(q * compensated(&f, &h_o)));
            comp2 += (out_enu - h_enu).norm_squared();
            mag2 += (compensated(&f, &h_o).norm() - f_nt).powi(2);
            raw2 += (h_o - q.inverse_transform_vector(&s.reference_ned_nt)).norm_squared();
        }
        let n = s.samples as f64;
        let per_component = (comp2 / (3.0 * n)).sqrt();
        let magnitude = (mag2 / n).sqrt();
        let raw = (raw2 / (3.0 * n)).sqrt();
        // Bounds from the issue: the brief's 8.3 and 4.9 nT are the expected values, the
        // intervals allow for the scatter of N = 1000 samples (≈ 2.2 % of the RMS) with margin.
        assert!(
            param < 1.5,
            "seed {seed}: parameter-induced error {param:.3} nT"
        );
        assert!(
            (7.5..=9.5).contains(&per_component),
            "seed {seed}: per-component {per_component:.2} nT"
        );
        assert!(
            (4.5..=5.5).contains(&magnitude),
            "seed {seed}: magnitude {magnitude:.2} nT"
        );
        assert!(raw > 1000.0, "seed {seed}: raw {raw:.0} nT");
        assert!(f.warnings.is_empty(), "seed {seed}: {:?}", f.warnings);
    }
    param_errors.sort_by(f64::total_cmp);
    let median = 0.5 * (param_errors[9] + param_errors[10]);
    println!(
        "parameter-induced error: median {median:.3} nT, max {:.3} nT",
        param_errors[19]
    );
    // The brief measured a median of 0.50 nT over 200 runs; 20 runs scatter by about ±0.05 nT.
    assert!((0.35..0.7).contains(&median), "median {median}");
}

#[test]
fn standard_errors_match_the_scatter_over_seeds() {
    // The reported 1σ of H_p should match the empirical spread across seeds within the
    // sampling error of a 30-run standard deviation (±13 % at 1σ; we allow ±40 %).
    let mut values = Vec::new();
    let mut reported = Vec::new();
    let (mut a_err2, mut a_se) = (nalgebra::Matrix3::zeros(), nalgebra::Matrix3::zeros());
    for seed in 100..130u64 {
        let s = Scenario {
            seed,
            ..Scenario::default()
        };
        let f = fit_sim(&simulate(&s), &FitOptions::default()).unwrap();
        values.push(f.h_p_nt - s.h_p_nt);
        let se = f.std_errors.unwrap();
        reported.push(se.h_p_nt);
        let d = f.a_sm - s.a_sm();
        a_err2 += d.component_mul(&d) / 30.0;
        a_se += se.a_sm / 30.0;
    }
    // The same for the nine entries of A_sm, pooled into one ratio of 270 samples (±5 % at 1σ).
    let ratio = (a_err2.sum() / 9.0).sqrt() / (a_se.sum() / 9.0);
    println!("A_sm: empirical / reported spread {ratio:.3}");
    assert!((ratio - 1.0).abs() < 0.25, "A_sm spread ratio {ratio}");
    for axis in 0..3 {
        let spread =
            (values.iter().map(|v| v[axis] * v[axis]).sum::<f64>() / values.len() as f64).sqrt();
        let sigma = reported.iter().map(|v| v[axis]).sum::<f64>() / reported.len() as f64;
        println!("H_p axis {axis}: empirical {spread:.3} nT, reported {sigma:.3} nT");
        assert!(
            (spread / sigma - 1.0).abs() < 0.4,
            "axis {axis}: empirical {spread}, reported {sigma}"
        );
    }
}

/// The parameter-induced error that the fit's own covariance predicts for the validation set of
/// [`parameter_error_nt`]: each row `[L_i, −P_i]` has covariance `σ_i² N⁻¹` with `N = Σ z zᵀ`,
/// `z = [H_o; 1]` over the fitted samples and `σ_i²` the residual variance (`n − 4` degrees of
/// freedom), the same covariance the reported standard errors come from. So the expected squared
/// error at a validation `z_v` is `Σ_i σ_i² z_vᵀ N⁻¹ z_v`, averaged here over the validation set
/// and the three components.
fn predicted_parameter_error_nt(fit: &Fit, sim: &Simulation, seed: u64) -> f64 {
    let mag = &sim.log.mag_body_nt;
    let n = mag.len();
    // Centred on the mean so that the 4×4 inverse is well conditioned (|H_o| ≈ 5e4 nT).
    let centre = mag.iter().sum::<Vector3<f64>>() / n as f64;
    let z_of = |h: &Vector3<f64>| {
        let d = h - centre;
        Vector4::new(d.x, d.y, d.z, 1.0)
    };
    let normal: Matrix4<f64> = mag.iter().map(|h| z_of(h) * z_of(h).transpose()).sum();
    let normal_inv = normal
        .try_inverse()
        .expect("the fitted samples span 4 dimensions");
    let sigma2_sum: f64 = fit
        .residual_rms_body_nt
        .iter()
        .map(|r| r * r * n as f64 / (n - 4) as f64)
        .sum();
    let s = &sim.scenario;
    let mut rng = Rng::new(seed ^ 0xABCD);
    let validation = 2000;
    let mut leverage = 0.0;
    for k in 0..validation {
        let q = true_attitude(Trajectory::Random, k, validation, &mut rng);
        let z = z_of(&(s.a_sm() * q.inverse_transform_vector(&s.reference_ned_nt) + s.h_p_nt));
        leverage += (z.transpose() * normal_inv * z)[0];
    }
    (sigma2_sum * leverage / (3 * validation) as f64).sqrt()
}

#[test]
fn paper_sweep_accuracy() {
    // Fitted on the paper-like trajectory (yaw 3 × 360°, pitch 30° sin(2π·7t), roll
    // 30° cos(2π·5t), N = 1000, 5 nT and 0.01° noise); validated, as everywhere in this file, by
    // `parameter_error_nt`: 2000 clean samples at uniformly random true attitudes (an RNG stream
    // of their own), i.e. the error the parameters cause over all orientations, not only the
    // flown ones. Over 200 seeds, so that the tolerances below are a few standard errors.
    let seeds = 1..=200u64;
    let mut errors = Vec::new();
    let mut ratio2_sum = 0.0;
    for seed in seeds.clone() {
        let s = Scenario {
            seed,
            trajectory: Trajectory::PaperSweep,
            ..Scenario::default()
        };
        let sim = simulate(&s);
        let f = fit_sim(&sim, &FitOptions::default()).unwrap();
        let actual = parameter_error_nt(&f, &s, seed);
        let predicted = predicted_parameter_error_nt(&f, &sim, seed);
        errors.push(actual);
        ratio2_sum += (actual / predicted).powi(2);
    }
    let runs = errors.len() as f64;
    let ratio2_mean = ratio2_sum / runs;
    errors.sort_by(f64::total_cmp);
    let median = 0.5 * (errors[99] + errors[100]);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / runs).sqrt();
    println!(
        "paper sweep over {runs} seeds: parameter-induced error median {median:.3} nT, RMS {rms:.3} nT; mean (actual/predicted)² {ratio2_mean:.3}"
    );
    // Theory: the squared error of one run is a weighted χ² whose mean is the covariance's
    // prediction, so E[(actual/predicted)²] = 1 (measured 0.99, 1.00, 0.99 on seeds 1–200,
    // 201–400, 401–600). One run's ratio² scatters with a standard deviation of 0.64–0.70, so the
    // mean of 200 has a standard error of at most 0.05; ±0.15 is 3 standard errors.
    assert!(
        (ratio2_mean - 1.0).abs() < 0.15,
        "mean (actual/predicted)² {ratio2_mean}: the errors do not follow the fit's covariance"
    );
    // The domain brief's median of 0.90 nT (its own 200 runs). That χ² is skewed (few effective
    // degrees of freedom), so the median sits below the RMS of about 1.03 nT the covariance
    // predicts. Medians of 10 runs scatter by 0.10 nT (seeds 1–10 give 1.2 nT), so a median of
    // 200 has a standard error of about 0.022 nT (measured 0.907, 0.955, 0.956 on the three seed
    // blocks above); ±0.07 nT is 3 standard errors.
    assert!((median - 0.90).abs() < 0.07, "median {median} nT");
}

#[test]
fn error_falls_as_one_over_root_n() {
    let mean_error = |n: usize| -> f64 {
        (1..=12u64)
            .map(|seed| {
                let s = Scenario {
                    seed,
                    samples: n,
                    ..Scenario::default()
                };
                parameter_error_nt(
                    &fit_sim(&simulate(&s), &FitOptions::default()).unwrap(),
                    &s,
                    seed,
                )
            })
            .sum::<f64>()
            / 12.0
    };
    let (e250, e1000, e4000) = (mean_error(250), mean_error(1000), mean_error(4000));
    println!("parameter-induced error: N=250 {e250:.3}, N=1000 {e1000:.3}, N=4000 {e4000:.3} nT");
    // Each quadrupling of N should halve the error; 12 seeds leave about ±15 % scatter per ratio.
    for ratio in [e250 / e1000, e1000 / e4000] {
        assert!((1.5..2.7).contains(&ratio), "ratio {ratio}");
    }
}

#[test]
fn single_axis_rotation_is_refused_with_and_without_noise() {
    let yaw_clean = noise_free(Trajectory::YawOnly, 360);
    let yaw_noisy = Scenario {
        trajectory: Trajectory::YawOnly,
        samples: 360,
        ..Scenario::default()
    };
    let yaw_very_noisy = Scenario {
        attitude_noise_rad: 0.5f64.to_radians(),
        ..yaw_noisy.clone()
    };
    for (name, s, sigma_deg) in [
        ("clean", &yaw_clean, 0.1),
        ("5 nT, 0.01°", &yaw_noisy, 0.1),
        ("0.5° attitude noise", &yaw_very_noisy, 0.5),
    ] {
        let options = FitOptions {
            attitude_sigma_rad: f64::to_radians(sigma_deg),
        };
        let err = fit_sim(&simulate(s), &options).unwrap_err();
        assert_eq!(err.kind, ErrorKind::InsufficientExcitation, "{name}: {err}");
        assert!(
            err.message.contains("rotate about nearly one axis"),
            "{name}: {err}"
        );
        assert!(err.message.contains("close to body z"), "{name}: {err}");
        assert!(err.message.contains("pitch and roll"), "{name}: {err}");
    }
    // Attitude noise larger than assumed raises λ_min above the threshold; the standard-error
    // check must still refuse (the default assumes 0.1°).
    for noise_deg in [0.5, 1.0] {
        let s = Scenario {
            trajectory: Trajectory::YawOnly,
            samples: 2000,
            attitude_noise_rad: f64::to_radians(noise_deg),
            ..Scenario::default()
        };
        let err = fit_sim(&simulate(&s), &FitOptions::default()).unwrap_err();
        assert_eq!(
            err.kind,
            ErrorKind::InsufficientExcitation,
            "{noise_deg}°: {err}"
        );
        // The message names the real cause: the excitation threshold, or (when λ_min passes
        // it) the standard errors, never a threshold that λ_min in fact meets.
        assert!(
            err.message.contains("standard errors") != err.message.contains("needs at least"),
            "{noise_deg}°: {err}"
        );
    }
    // A pure pitch sweep is a single-axis rotation too (about body x of the paper's frame).
    let n = 360;
    let att: Vec<UnitQuaternion<f64>> = (0..n)
        .map(|k| {
            attitude::q_from_paper(
                0.3,
                (k as f64 / n as f64 * std::f64::consts::TAU).sin(),
                0.0,
            )
        })
        .collect();
    let s = Scenario::default();
    let mag: Vec<Vector3<f64>> = att
        .iter()
        .map(|q| s.a_sm() * q.inverse_transform_vector(&s.reference_ned_nt) + s.h_p_nt)
        .collect();
    let err = fit(
        &mag,
        &att,
        Reference::Constant(s.reference_ned_nt),
        &FitOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::InsufficientExcitation);
}

#[test]
fn three_samples_are_refused_also_with_noise() {
    for noise in [0.0, 5.0] {
        let s = Scenario {
            samples: 3,
            mag_noise_nt: noise,
            ..Scenario::default()
        };
        let err = fit_sim(&simulate(&s), &FitOptions::default()).unwrap_err();
        assert_eq!(err.kind, ErrorKind::TooFewSamples);
        assert!(err.message.contains("at least 4"));
    }
}

#[test]
fn weak_tilt_warns_and_excitation_follows_the_rule_of_thumb() {
    for (tilt_deg, expect_warning) in [(1.0, true), (5.0, false), (30.0, false)] {
        let tilt = f64::to_radians(tilt_deg);
        let s = Scenario {
            trajectory: Trajectory::YawTilt { tilt_rad: tilt },
            samples: 2000,
            ..Scenario::default()
        };
        let f = fit_sim(&simulate(&s), &FitOptions::default()).unwrap();
        let h = s.reference_ned_nt;
        let rule = 0.5 * (tilt * h.x.hypot(h.y) / h.norm()).powi(2);
        println!(
            "±{tilt_deg}° tilt: λ_min {:.2e} (rule of thumb {rule:.2e}), condition {:.1} (2.5/tilt = {:.1})",
            f.excitation.lambda_min,
            f.condition_number,
            2.5 / tilt
        );
        // The rule of thumb is an approximation for small tilt; a factor of 2 either way.
        assert!(f.excitation.lambda_min / rule > 0.5 && f.excitation.lambda_min / rule < 2.0);
        let warned = f.warnings.iter().any(|w| w.code == "weak_excitation");
        assert_eq!(warned, expect_warning, "±{tilt_deg}°: {:?}", f.warnings);
    }
}

#[test]
fn polar_split_recovers_soft_iron_and_misalignment() {
    let s = noise_free(Trajectory::Random, 500);
    let f = fit_sim(&simulate(&s), &FitOptions::default()).unwrap();
    let d = decompose::polar(&f.a_sm).unwrap();
    assert!((d.a_s - s.a_s).abs().max() < 1e-10);
    for i in 0..3 {
        assert!((d.misalignment_rad[i] - s.misalignment_rad[i]).abs() < 1e-10);
    }
}

#[test]
fn ellipsoid_baseline_gets_the_magnitude_but_not_the_vector() {
    let s = Scenario {
        samples: 2000,
        ..Scenario::default()
    };
    let sim = simulate(&s);
    let e = ellipsoid::fit_ellipsoid(&sim.log.mag_body_nt, s.reference_ned_nt.norm()).unwrap();
    let scores =
        ellipsoid::score_baseline(&e, &sim.log.mag_body_nt, &sim.log.q_ned_from_body, |_| {
            s.reference_ned_nt
        });
    let rotated = scores.ellipsoid_rotated.unwrap();
    println!(
        "ellipsoid: magnitude RMS {:.2} nT, vector RMS {:.1} nT; rotated vector RMS {:.2} nT; rotation {:.3}°",
        scores.ellipsoid.magnitude.rms,
        scores.ellipsoid.vector_rms,
        rotated.vector_rms,
        scores.rotation_angle_rad.unwrap().to_degrees()
    );
    // The brief: magnitude 4.85 nT, vector 547 nT per component, rotation 1.377°. Scored here
    // against the recorded (noisy) attitude, so the rotated baseline keeps the ~8 nT per-component
    // floor of 0.01° attitude noise instead of the brief's 4.83 nT against the true attitude.
    let per_component = |m: &magcomp::metrics::Metrics| m.vector_rms / 3f64.sqrt();
    assert!(scores.ellipsoid.magnitude.rms < 6.0);
    assert!((450.0..650.0).contains(&per_component(&scores.ellipsoid)));
    assert!(per_component(&rotated) < 10.0);
    assert!((scores.rotation_angle_rad.unwrap().to_degrees() - 1.377).abs() < 0.05);
}

#[test]
fn a_vehicle_standing_still_is_told_so() {
    let s = Scenario {
        trajectory: Trajectory::Headings { tilt_rad: 0.0 },
        samples: 24,
        ..Scenario::default()
    };
    // Only the first pose (heading 0, level) with its attitude noise: one attitude held still.
    let sim = simulate(&Scenario { samples: 400, ..s });
    let n = 16;
    let err = fit(
        &sim.log.mag_body_nt[..n],
        &sim.log.q_ned_from_body[..n],
        Reference::Constant(sim.scenario.reference_ned_nt),
        &FitOptions::default(),
    )
    .unwrap_err();
    assert_eq!(err.kind, ErrorKind::InsufficientExcitation);
    assert!(err.message.contains("standing still"), "{err}");
}
