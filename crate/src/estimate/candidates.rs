//! Solving every candidate of a configuration on all blocks and on each cross-validation fold,
//! and judging from the data whether it is determined.
//!
//! ## Identifiability
//! A candidate is *determined* when its normal equations are positive definite, every regressor
//! it uses varies, the full rung's excitation `λ_min` reaches the threshold of [`crate::fit`],
//! and its standard errors stay within what a calibration can use: `se(A_sm) ≤ 0.05`,
//! `se(H_p) ≤ 2 % of F`, `se(K_j) · std(r_j) ≤ 2 % of F`, `se(τ) ≤ 20 ms`, `se(ψ) ≤ 2°`.
//!
//! ## Cross-validation
//! Each contiguous block is held out in turn; the candidate is solved on the others (normal
//! equations of all blocks minus the block's own) and its squared vector error on the held-out
//! block follows exactly from the block's statistics. Blocks, not random samples, because
//! neighbouring samples are correlated: a random split would let the model see the neighbours
//! of every validation sample.

use super::config::ConfigRun;
use super::design::{solve, Design, Normal, Params, Spec, Unknown};
use super::identifiability::{excitation_message, Excitation};
use crate::fit::MAX_STD_ERROR_A_SM;
use crate::model::Rung;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Largest standard error of a lag that still counts as determined, s.
pub const MAX_STD_ERROR_LAG_S: f64 = 0.02;
/// Largest standard error of the reference rotation that still counts as determined, degrees.
pub const MAX_STD_ERROR_YAW_DEG: f64 = 2.0;

/// Standard errors of a candidate's physical parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamErrors {
    pub a_sm: Matrix3<f64>,
    pub h_p_nt: Vector3<f64>,
    pub l: Matrix3<f64>,
    pub p_nt: Vector3<f64>,
    pub regressors_nt: Vec<Vector3<f64>>,
    pub time_lag_s: Vec<f64>,
    pub reference_yaw_rad: f64,
}

impl ParamErrors {
    /// No errors: what a candidate without a covariance reports.
    pub fn zero() -> ParamErrors {
        ParamErrors {
            a_sm: Matrix3::zeros(),
            h_p_nt: Vector3::zeros(),
            l: Matrix3::zeros(),
            p_nt: Vector3::zeros(),
            regressors_nt: vec![],
            time_lag_s: vec![],
            reference_yaw_rad: 0.0,
        }
    }
}

/// A solved candidate.
pub struct Solved {
    pub spec: Spec,
    pub design: Design,
    /// On all blocks.
    pub params: Option<Params>,
    /// `(A_sm, H_p, K_j)`.
    pub physical: Option<(Matrix3<f64>, Vector3<f64>, Vec<Vector3<f64>>)>,
    pub errors: Option<ParamErrors>,
    /// Per block: the model trained without it (`None` when that solve failed).
    pub folds: Vec<Option<Params>>,
    /// Σ squared vector error on held-out blocks and the weight behind it.
    pub validation_sse: f64,
    pub validation_n: f64,
    pub validated: bool,
    /// In-sample residual sum of squares.
    pub rss: f64,
    /// Why it is not determined; `None` when it is.
    pub problem: Option<String>,
}

/// Context for the judgement.
pub struct Judge<'a> {
    pub excitation: &'a Excitation,
    pub f_nt: f64,
    pub regressor_names: &'a [String],
    /// Standard deviation of each regressor of the configuration.
    pub regressor_std: &'a [f64],
    pub lag_range_s: f64,
}

/// Solves one candidate on a configuration's blocks.
pub fn solve_candidate(run: &ConfigRun, spec: &Spec, inputs: usize, judge: &Judge<'_>) -> Solved {
    let design = Design::new(spec, inputs);
    let per_block: Vec<Normal> = run.blocks.iter().map(|b| design.block_normal(b)).collect();
    let mut all = Normal::zeros(design.len());
    for n in &per_block {
        all.add(n);
    }
    let mut out = Solved {
        spec: spec.clone(),
        design,
        params: None,
        physical: None,
        errors: None,
        folds: Vec::new(),
        validation_sse: 0.0,
        validation_n: 0.0,
        validated: false,
        rss: 0.0,
        problem: None,
    };
    let p = out.design.len();
    let dof = 3.0 * all.count - p as f64;
    if !(dof > 0.0) {
        out.problem = Some(format!(
            "{} usable samples give {} equations, fewer than its {p} unknowns",
            all.count,
            3.0 * all.count
        ));
        return out;
    }
    let Some(sol) = solve(&all, 0.0) else {
        out.problem = Some(
            "its normal equations are singular: the data do not separate its parameters".into(),
        );
        return out;
    };
    if let Some(&i) = sol.inactive.first() {
        out.problem = Some(inactive_reason(&out.design.unknowns[i], judge));
        return out;
    }
    let params = out.design.params(&sol.x, inputs);
    out.rss = all.rss(&sol.x);
    let slots = &spec.regressors;
    let physical = params.physical(&run.ev.centre_nt, &run.ev.centre_r, slots);
    let Some(physical) = physical else {
        out.problem = Some("its fitted L is singular".into());
        return out;
    };
    let sigma2 = out.rss / dof;
    let cov = &sol.n_inv * sigma2;
    let errors = param_errors(&out.design, &sol.x, &cov, run, inputs);
    let rms_nt = (out.rss / all.count.max(1.0)).sqrt();
    out.problem = judge_candidate(spec, &params, &errors, run, judge, rms_nt);
    out.errors = Some(errors);
    out.physical = Some(physical);
    out.params = Some(params);

    // Cross-validation over the blocks.
    if run.blocks.len() >= 2 {
        let mut ok = true;
        for held in &per_block {
            let mut train = all.clone();
            train.n -= &held.n;
            train.g -= &held.g;
            train.tt -= held.tt;
            train.count -= held.count;
            if held.count <= 0.0 {
                out.folds.push(None);
                continue;
            }
            match solve(&train, 0.0) {
                Some(s) if 3.0 * train.count > p as f64 => {
                    // An unknown the training blocks cannot see (the lag of an input whose only
                    // block is held out) stays at the all-blocks configuration's value.
                    out.validation_sse += held.rss(&s.x);
                    out.validation_n += held.count;
                    out.folds.push(Some(out.design.params(&s.x, inputs)));
                }
                _ => {
                    ok = false;
                    out.folds.push(None);
                }
            }
        }
        out.validated = ok && out.validation_n > 0.0;
    }
    out
}

fn inactive_reason(u: &Unknown, judge: &Judge<'_>) -> String {
    match u {
        Unknown::N(j, _) => format!(
            "the regressor {} does not vary in the samples used",
            judge
                .regressor_names
                .get(*j)
                .map(String::as_str)
                .unwrap_or("?")
        ),
        Unknown::Lag(_) => {
            "the attitude does not change during the log, so a time lag cannot be measured".into()
        }
        Unknown::Yaw => "the reference rotation has no effect on these data".into(),
        _ => {
            "the magnetometer does not vary along one of its axes (a dead or unmapped axis)".into()
        }
    }
}

fn judge_candidate(
    spec: &Spec,
    params: &Params,
    e: &ParamErrors,
    run: &ConfigRun,
    judge: &Judge<'_>,
    rms_nt: f64,
) -> Option<String> {
    if spec.rung == Rung::Full && judge.excitation.lambda_min < judge.excitation.reject_below {
        return Some(excitation_message(judge.excitation, true));
    }
    let se_a = e.a_sm.max();
    let se_h = e.h_p_nt.max();
    let f = judge.f_nt;
    if se_a > MAX_STD_ERROR_A_SM || se_h > 0.02 * f {
        return Some(format!(
            "the data do not determine this form: standard errors up to {se_a:.3} in A_sm (limit {MAX_STD_ERROR_A_SM}) and {se_h:.0} nT in H_p (limit {:.0} nT, 2 % of F); {}",
            0.02 * f,
            motion_hint(judge.excitation, rms_nt, f)
        ));
    }
    for (slot, se) in spec.regressors.iter().zip(&e.regressors_nt) {
        let effect = se.max() * judge.regressor_std.get(*slot).copied().unwrap_or(0.0);
        if effect > 0.02 * f {
            return Some(format!(
                "the coefficients of {} are not determined: standard error {:.1} nT per unit, {:.0} nT over its spread (limit {:.0} nT)",
                judge.regressor_names.get(*slot).map(String::as_str).unwrap_or("?"),
                se.max(),
                effect,
                0.02 * f
            ));
        }
    }
    if spec.lag {
        for (i, (&se, &base)) in e.time_lag_s.iter().zip(&run.ev.lag_s).enumerate() {
            let lag = base + params.d_lag_s[i];
            if se > MAX_STD_ERROR_LAG_S {
                return Some(format!(
                    "the time lag is not determined (standard error {:.0} ms, limit {:.0} ms): the attitude changes too little",
                    se * 1e3,
                    MAX_STD_ERROR_LAG_S * 1e3
                ));
            }
            if lag.abs() > judge.lag_range_s - 1e-9 {
                return Some(format!(
                    "the time lag runs to the edge of the search range ({:+.3} s of ±{} s); the magnetometer and attitude clocks probably disagree by more",
                    lag, judge.lag_range_s
                ));
            }
        }
    }
    if spec.yaw && e.reference_yaw_rad.to_degrees() > MAX_STD_ERROR_YAW_DEG {
        return Some(format!(
            "the reference rotation is not determined (standard error {:.1}°, limit {MAX_STD_ERROR_YAW_DEG}°)",
            e.reference_yaw_rad.to_degrees()
        ));
    }
    None
}

/// Why standard errors are large: too little motion, or a residual so large that the data do
/// not follow the model at all.
fn motion_hint(e: &Excitation, rms_nt: f64, f_nt: f64) -> String {
    if e.lambda_min >= e.warn_below && rms_nt > 0.05 * f_nt {
        format!(
            "the attitudes vary enough, but the residual is {rms_nt:.0} nT RMS: the magnetometer does not follow the attitude and reference as this model says (check the magnetometer's mapping, units and mounting rotation, or add the interference regressor it lacks)"
        )
    } else if e.eigenvalues[2] < 1e-3 {
        "the attitude hardly changes; turn through all headings and tilt by ±10° or more".into()
    } else if e.eigenvalues[1] > 20.0 * e.lambda_min.max(1e-12) {
        "the attitudes rotate about nearly one axis; add pitch and roll while turning".into()
    } else {
        "more varied attitudes (all headings, ±10° or more of tilt) would determine it".into()
    }
}

/// Standard errors of `(A_sm, H_p, K, τ, ψ)` by central differences of the parameter map.
fn param_errors(
    design: &Design,
    x: &DVector<f64>,
    cov: &DMatrix<f64>,
    run: &ConfigRun,
    inputs: usize,
) -> ParamErrors {
    let slots = &design.spec.regressors;
    let m = slots.len();
    let out_len = 24 + 3 * m + inputs + 1;
    let map = |x: &DVector<f64>| -> Option<DVector<f64>> {
        let p = design.params(x, inputs);
        let (a, h, k) = p.physical(&run.ev.centre_nt, &run.ev.centre_r, slots)?;
        let mut v = DVector::zeros(out_len);
        for i in 0..3 {
            for j in 0..3 {
                v[3 * i + j] = a[(i, j)];
            }
            v[9 + i] = h[i];
        }
        let p_nt = p.l * h;
        for i in 0..3 {
            for j in 0..3 {
                v[12 + 3 * i + j] = p.l[(i, j)];
            }
            v[21 + i] = p_nt[i];
        }
        for (j, kj) in k.iter().enumerate() {
            for a in 0..3 {
                v[24 + 3 * j + a] = kj[a];
            }
        }
        for i in 0..inputs {
            v[24 + 3 * m + i] = p.d_lag_s[i];
        }
        v[out_len - 1] = p.d_yaw_rad;
        Some(v)
    };
    let p = x.len();
    let mut jac = DMatrix::zeros(out_len, p);
    for c in 0..p {
        let h = (cov[(c, c)].max(0.0).sqrt() * 1e-3).max(1e-12 * (1.0 + x[c].abs()));
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[c] += h;
        xm[c] -= h;
        if let (Some(a), Some(b)) = (map(&xp), map(&xm)) {
            jac.set_column(c, &((a - b) / (2.0 * h)));
        }
    }
    let out = &jac * cov * jac.transpose();
    let se = |i: usize| out[(i, i)].max(0.0).sqrt();
    ParamErrors {
        a_sm: Matrix3::from_fn(|i, j| se(3 * i + j)),
        h_p_nt: Vector3::from_fn(|i, _| se(9 + i)),
        l: Matrix3::from_fn(|i, j| se(12 + 3 * i + j)),
        p_nt: Vector3::from_fn(|i, _| se(21 + i)),
        regressors_nt: (0..m)
            .map(|j| Vector3::from_fn(|a, _| se(24 + 3 * j + a)))
            .collect(),
        time_lag_s: (0..inputs).map(|i| se(24 + 3 * m + i)).collect(),
        reference_yaw_rad: se(out_len - 1),
    }
}
