//! The estimator for real logs (`magcomp::estimate`) against simulated truth: each rung, the
//! lag, the current regressor, spikes and a crash, weak excitation, a short low-rate log.
//! Every scenario has a fixed seed; each tolerance says where it comes from.

use magcomp::estimate::{
    estimate, Estimate, Input, LagChoice, ModelChoice, Options, RegressorChoice, Verdict,
};
use magcomp::fit::{self, FitOptions, Reference};
use magcomp::model::Rung;
use magcomp::simulate::{simulate, Scenario, Simulation, Trajectory};
use nalgebra::{Matrix3, Vector3};

fn run(sim: &Simulation, options: &Options) -> Estimate {
    let input = Input {
        log: &sim.log,
        reference: Reference::Constant(sim.scenario.reference_ned_nt),
        name: "sim",
    };
    estimate(&[input], options).unwrap_or_else(|e| panic!("{}", e.message))
}

/// The RMS over random clean attitudes of the compensated field minus the truth: the error the
/// fitted parameters themselves cause, free of measurement noise.
fn parameter_error_nt(a_sm: &Matrix3<f64>, h_p: &Vector3<f64>, s: &Scenario) -> f64 {
    let clean = simulate(&Scenario {
        samples: 2000,
        seed: 999,
        mag_noise_nt: 0.0,
        attitude_noise_rad: 0.0,
        trajectory: Trajectory::Random,
        ..s.clone()
    });
    let l = a_sm.try_inverse().unwrap();
    let mut sum = 0.0;
    for k in 0..clean.log.len() {
        let b = clean.log.q_ned_from_body[k].inverse_transform_vector(&s.reference_ned_nt);
        let comp = l * (clean.log.mag_body_nt[k] - h_p);
        sum += (comp - b).norm_squared();
    }
    (sum / clean.log.len() as f64).sqrt()
}

fn noise_free(a_s: Matrix3<f64>, misalignment_deg: [f64; 3]) -> Scenario {
    Scenario {
        trajectory: Trajectory::YawTilt {
            tilt_rad: 20f64.to_radians(),
        },
        samples: 600,
        mag_noise_nt: 0.0,
        attitude_noise_rad: 0.0,
        a_s,
        misalignment_rad: misalignment_deg.map(f64::to_radians),
        ..Scenario::default()
    }
}

#[test]
fn each_rung_is_recovered_without_noise() {
    let diag = Matrix3::from_diagonal(&Vector3::new(0.05, -0.03, 0.08));
    let sym = Scenario::default().a_s;
    let cases = [
        (Rung::Offsets, Matrix3::zeros(), [0.0; 3]),
        (Rung::Scale, diag, [0.0; 3]),
        (Rung::Symmetric, sym, [0.0; 3]),
        (Rung::Full, sym, [1.0, -0.5, 0.8]),
    ];
    for (rung, a_s, mis) in cases {
        let s = noise_free(a_s, mis);
        let sim = simulate(&s);
        let est = run(
            &sim,
            &Options {
                model: ModelChoice::Only(rung),
                lag: LagChoice::Fixed(0.0),
                ..Options::default()
            },
        );
        let m = &est.model;
        assert_eq!(m.rung, rung);
        // Rounding of the scaled normal equations: 1e-9 relative on A_sm, 1e-9 of F on H_p.
        let da = (m.a_sm - s.a_sm()).abs().max();
        let dh = (m.h_p_nt - s.h_p_nt).abs().max();
        assert!(
            da < 1e-9 && dh < 1e-9 * 5e4,
            "{rung:?}: ΔA {da:e}, ΔH_p {dh:e}"
        );
    }
}

#[test]
fn noisy_parameters_are_within_the_theory_floor() {
    // The plain twelve-parameter least squares is the efficient linear estimator on clean
    // Gaussian data; its parameter error is the floor. The full estimator (robust weights, lag
    // search, selection) may lose at most 20 % against it, over 12 seeds (median).
    let mut ours = Vec::new();
    let mut floor = Vec::new();
    for seed in 1..=12 {
        let s = Scenario {
            seed,
            ..Scenario::default()
        };
        let sim = simulate(&s);
        let est = run(&sim, &Options::default());
        ours.push(parameter_error_nt(&est.model.a_sm, &est.model.h_p_nt, &s));
        let plain = fit::fit(
            &sim.log.mag_body_nt,
            &sim.log.q_ned_from_body,
            Reference::Constant(s.reference_ned_nt),
            &FitOptions::default(),
        )
        .unwrap();
        floor.push(parameter_error_nt(&plain.a_sm, &plain.h_p_nt, &s));
        assert_eq!(est.model.rung, Rung::Full, "seed {seed}");
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (a, b) = (median(&mut ours), median(&mut floor));
    assert!(a <= 1.2 * b, "estimator {a:.3} nT vs floor {b:.3} nT");
}

fn flight(samples: usize, rate_hz: f64) -> Scenario {
    Scenario {
        trajectory: Trajectory::YawTilt {
            tilt_rad: 20f64.to_radians(),
        },
        samples,
        rate_hz,
        ..Scenario::default()
    }
}

#[test]
fn lag_is_recovered_within_a_millisecond() {
    let s = Scenario {
        time_lag_s: 0.025,
        ..flight(3000, 10.0)
    };
    let sim = simulate(&s);
    let est = run(&sim, &Options::default());
    let chosen = &est.candidates[est.chosen];
    assert!(chosen.lag, "chosen {}", chosen.id);
    let lag = est.model.time_lag_s;
    // The target: 1 ms at 10 Hz with a true lag of 25 ms.
    assert!((lag - 0.025).abs() < 1e-3, "lag {lag}");
}

#[test]
fn no_lag_is_estimated_where_the_attitude_cannot_be_interpolated() {
    // A random attitude at every sample: the samples do not follow any motion, so the lag
    // candidates are listed as not determined with the reason, and their pass is not run.
    let sim = simulate(&Scenario {
        samples: 3000,
        ..Scenario::default()
    });
    let est = run(&sim, &Options::default());
    let lagged: Vec<_> = est.candidates.iter().filter(|c| c.lag).collect();
    assert_eq!(
        lagged.len(),
        4,
        "one lag candidate per rung is still listed"
    );
    for c in &lagged {
        assert_eq!(c.verdict, Verdict::NotDetermined, "{}", c.id);
        assert!(
            c.reason
                .starts_with("no lag: the attitude turns by a median"),
            "{}",
            c.reason
        );
        assert!(c.model.is_none() && c.validation.is_none());
    }
    // The unknowns are those of the lag candidates of a log that can be interpolated: the
    // rung's and the lag.
    let plain = est.candidates.iter().find(|c| c.id == "full").unwrap();
    let full_lag = lagged.iter().find(|c| c.id == "full+lag").unwrap();
    assert_eq!(full_lag.unknowns, plain.unknowns + 1);
    assert_eq!(est.passes.0, 1, "one configuration, lag 0");
    assert_eq!(est.candidates[est.chosen].id, "full");
    // The same log with its attitude moving smoothly (the paper's sweep) estimates a lag.
    let smooth = simulate(&Scenario {
        samples: 3000,
        trajectory: Trajectory::PaperSweep,
        ..Scenario::default()
    });
    let est = run(&smooth, &Options::default());
    assert_eq!(est.passes.0, 2);
    assert!(est
        .candidates
        .iter()
        .any(|c| c.lag && c.verdict != Verdict::NotDetermined));
}

#[test]
fn current_coefficients_within_two_percent() {
    let k = Vector3::new(12.0, -8.0, 25.0);
    let s = Scenario {
        current_k_nt_per_a: Some(k),
        current_swing_a: 20.0,
        ..flight(3000, 10.0)
    };
    let sim = simulate(&s);
    let est = run(&sim, &Options::default());
    let term = est
        .model
        .regressors
        .iter()
        .find(|r| r.name == "battery_current_a")
        .expect("the current regressor is chosen");
    let err = (Vector3::from(term.coefficients_nt) - k).norm() / k.norm();
    assert!(err < 0.02, "relative error {err}");
}

#[test]
fn spikes_and_a_crash_do_not_steer_the_fit() {
    let clean = flight(3000, 10.0);
    let dirty = Scenario {
        spike_fraction: 0.03,
        spike_nt: 3000.0,
        crash_s: Some((150.0, 4.0)),
        ..clean.clone()
    };
    let options = Options {
        model: ModelChoice::Only(Rung::Full),
        regressors: RegressorChoice::None,
        lag: LagChoice::Fixed(0.0),
        ..Options::default()
    };
    let a = run(&simulate(&clean), &options);
    let b = run(&simulate(&dirty), &options);
    // Within noise: the difference of the two fits stays below three of the clean fit's
    // standard errors (per parameter).
    let da = (a.model.a_sm - b.model.a_sm).abs();
    let dh = (a.model.h_p_nt - b.model.h_p_nt).abs();
    for i in 0..3 {
        assert!(
            dh[i] <= 3.0 * a.errors.h_p_nt[i],
            "H_p[{i}]: {} vs se {}",
            dh[i],
            a.errors.h_p_nt[i]
        );
        for j in 0..3 {
            assert!(da[(i, j)] <= 3.0 * a.errors.a_sm[(i, j)], "A_sm[{i}][{j}]");
        }
    }
    let crash = b
        .segments
        .iter()
        .find(|s| s.samples >= 30)
        .expect("the crash is an excluded segment");
    assert!(crash.start_s >= 149.9 && crash.end_s <= 154.1, "{crash:?}");
    assert!(crash.samples >= 38, "{crash:?}");
    // The plain least squares is steered: its parameters move by far more than the noise.
    let plain = run(
        &simulate(&dirty),
        &Options {
            robust: false,
            ..options.clone()
        },
    );
    assert!((plain.model.h_p_nt - a.model.h_p_nt).abs().max() > 10.0 * a.errors.h_p_nt.max());
}

#[test]
fn yaw_only_never_gets_the_full_model() {
    for noise_deg in [0.01, 0.5] {
        let s = Scenario {
            trajectory: Trajectory::YawOnly,
            samples: 1000,
            attitude_noise_rad: f64::to_radians(noise_deg),
            ..Scenario::default()
        };
        let est = run(&simulate(&s), &Options::default());
        assert_ne!(est.model.rung, Rung::Full, "attitude noise {noise_deg}°");
        let full = est
            .candidates
            .iter()
            .find(|c| c.rung == Rung::Full)
            .unwrap();
        assert_eq!(full.verdict, Verdict::NotDetermined, "{}", full.reason);
    }
}

#[test]
fn short_low_rate_tilted_log_gets_the_full_model() {
    let s = flight(150, 2.0);
    let est = run(&simulate(&s), &Options::default());
    assert_eq!(
        est.model.rung,
        Rung::Full,
        "chosen {}",
        est.candidates[est.chosen].id
    );
    let chosen = &est.candidates[est.chosen];
    assert!(chosen.validation.is_some());
    assert!(chosen.validation.unwrap().vector_rms_nt < 30.0);
    // Each of the twelve parameters within 4.5 of its own standard error of the truth: a correct
    // fit with correct errors leaves all twelve inside with probability 1 − 8e-5. A standard
    // error of zero or not finite would let nothing (or anything) pass, so it fails too.
    let m = &est.model;
    let mut checked = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            checked.push((
                format!("A_sm[{i}][{j}]"),
                m.a_sm[(i, j)],
                s.a_sm()[(i, j)],
                est.errors.a_sm[(i, j)],
            ));
        }
        checked.push((
            format!("H_p[{i}]"),
            m.h_p_nt[i],
            s.h_p_nt[i],
            est.errors.h_p_nt[i],
        ));
    }
    for (name, got, truth, se) in checked {
        assert!(se > 0.0 && se.is_finite(), "{name}: standard error {se}");
        assert!(
            (got - truth).abs() <= 4.5 * se,
            "{name}: fit {got}, truth {truth}, {:.1} standard errors ({se:e}) apart",
            (got - truth).abs() / se
        );
    }
    // And the compensation error the parameters cause over random attitudes, free of
    // measurement noise: 5.1 nT for this seed (150 samples with 5 nT of noise leave that much in
    // twelve parameters); 10 nT allows twice it, where a wrong sign, unit or term in any one
    // parameter costs hundreds.
    let error = parameter_error_nt(&m.a_sm, &m.h_p_nt, &s);
    assert!(error < 10.0, "parameter error {error:.2} nT");
}
