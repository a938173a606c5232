//! The estimator for real logs: a ladder of models chosen by the data, robust to outliers, with
//! time lag and interference regressors, over one log or several logs of the same vehicle.
//!
//! ## Model
//! The [`crate::model::Model`]: `H_o = A_sm · C_bn(t + τ) · R_D(ψ) · H_n + H_p + Σ_j K_j r_j(t)`,
//! fitted in the inverse form `C_bn(t + τ) R_D(ψ) H_n = L H_o − P − Σ_j M_j r_j` (`L = A_sm⁻¹`,
//! `P = L H_p`, `M_j = L K_j`), which is linear in `L`, `P` and `M_j` for every rung and, after
//! linearising `y0` in `τ` and `ψ`, in their corrections too (see `design`).
//!
//! ## Candidates
//! Rungs `offsets`, `scale`, `symmetric`, `full` × regressor sets (none, each one alone, all
//! together) × lag (fixed at 0, or estimated per input) × reference rotation (fixed, or estimated
//! when asked). A *configuration* is one regressor set (all requested regressors) with one lag
//! and rotation treatment; its passes over the data (see `config`) leave block statistics from
//! which all its candidates are solved without another pass. The lag is estimated only when the
//! samples follow the attitude's motion: when some log's attitude turns by a median of more than
//! [`MAX_LAG_STEP_DEG`] between consecutive samples, the attitude at `t + τ` cannot be
//! interpolated, the lag candidates are listed as not determined with that reason, and their
//! configuration is not run.
//!
//! ## Selection
//! Candidates the data cannot determine are listed with the reason (see `candidates`). Among the
//! determined and cross-validated ones, with `V_min` the smallest validated vector RMS, the
//! chosen model is the simplest candidate (fewest unknowns; then without lag, without rotation,
//! lower rung) whose validated vector RMS is at most `(1 + margin) · V_min`, margin 2 % by
//! default: a richer candidate wins only when it lowers the validated vector error by more than
//! the margin.
//!
//! ## Robustness
//! Redescending weights (Tukey's biweight) while iterating, hard rejection at 5 σ̂ in the final
//! fit (see `robust`); the rejected runs are reported as excluded segments.
//!
//! ## Several logs
//! Inputs share `A_sm`, `H_p` and `K_j`; each has its own reference field and its own lag.
//! Blocks never straddle two inputs; excitation and validation are over the union.

mod candidates;
mod config;
mod design;
pub mod identifiability;
mod metrics;
mod robust;
mod stats;

pub use crate::metrics::Scores;
pub use candidates::ParamErrors;
pub use metrics::METRIC_SAMPLES;
pub use robust::{Segment, BIWEIGHT_C, REJECT_AT};

use crate::error::{Error, ErrorKind, Result, Warning, WarningKind};
use crate::fit::{self, FitOptions, Reference};
use crate::log::Log;
use crate::model::{regressor_unit, Model, RegressorTerm, Rung};
use candidates::{solve_candidate, Judge, Solved};
use config::{ConfigRun, Nuisance};
use design::Spec;
use identifiability::{excitation_from_moments, Excitation};
use nalgebra::{Matrix3, Vector3};
use stats::{InputView, MAX_REGRESSORS};

/// The regressors `auto` looks for, in this order.
pub const AUTO_REGRESSORS: [&str; 2] = ["battery_current_a", "throttle"];

/// One log with its reference field.
pub struct Input<'a> {
    pub log: &'a Log,
    pub reference: Reference<'a>,
    pub name: &'a str,
}

/// Which rungs are candidates.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum ModelChoice {
    #[default]
    Auto,
    Only(Rung),
}

/// Which regressors are candidates.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum RegressorChoice {
    /// The [`AUTO_REGRESSORS`] every input has and that vary.
    #[default]
    Auto,
    None,
    Named(Vec<String>),
}

/// How the time lag is treated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum LagChoice {
    /// Candidates with the lag fixed at 0 and with the lag estimated.
    #[default]
    Auto,
    Fixed(f64),
}

/// How the reference rotation about the down axis is treated.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum YawChoice {
    #[default]
    Off,
    /// Candidates without and with an estimated rotation.
    Auto,
    Fixed(f64),
}

/// Settings of the estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub model: ModelChoice,
    pub regressors: RegressorChoice,
    pub lag: LagChoice,
    pub yaw: YawChoice,
    pub robust: bool,
    pub fit: FitOptions,
    /// Cross-validation blocks over all inputs together.
    pub blocks: usize,
    /// A richer candidate must lower the validated vector RMS by more than this fraction.
    pub margin: f64,
    /// The lag search range, ± seconds.
    pub lag_range_s: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            model: ModelChoice::Auto,
            regressors: RegressorChoice::Auto,
            lag: LagChoice::Auto,
            yaw: YawChoice::Off,
            robust: true,
            fit: FitOptions::default(),
            blocks: 10,
            margin: 0.02,
            lag_range_s: 0.5,
        }
    }
}

/// Whether a candidate was chosen, could be, or could not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Chosen,
    /// Determined and validated, but not chosen.
    Determined,
    /// Determined on all data but the cross-validation could not be run for it.
    NotValidated,
    NotDetermined,
}

/// One rung of the ladder as fitted.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// A short name: `symmetric+battery_current_a+lag`.
    pub id: String,
    pub rung: Rung,
    pub regressors: Vec<String>,
    pub lag: bool,
    pub yaw: bool,
    /// Unknowns including the nuisance ones.
    pub unknowns: usize,
    /// The fitted model (also for candidates that are not determined, when it could be solved).
    pub model: Option<Model>,
    /// Per input, s.
    pub time_lags_s: Vec<f64>,
    pub errors: Option<ParamErrors>,
    pub fit: Option<Scores>,
    pub validation: Option<Scores>,
    pub verdict: Verdict,
    pub reason: String,
}

/// What the robust weighting did.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustSummary {
    pub enabled: bool,
    pub method: String,
    /// `σ̂`, nT per component.
    pub scale_nt: Option<f64>,
    pub threshold_nt: Option<f64>,
    pub rejected: usize,
    pub iterations: usize,
}

/// The estimator's result.
#[derive(Debug, Clone)]
pub struct Estimate {
    pub model: Model,
    /// Passes over every sample (one per configuration) and over subsamples (scans,
    /// iterations, scale estimates, candidate scoring on at most [`METRIC_SAMPLES`]).
    pub passes: (usize, usize),
    /// The chosen model's lag per input, s (the model carries the first input's).
    pub time_lags_s: Vec<f64>,
    pub errors: ParamErrors,
    pub chosen: usize,
    pub candidates: Vec<Candidate>,
    /// Excluded segments of the chosen candidate's configuration (at most [`MAX_SEGMENTS`],
    /// the longest, in time order).
    pub segments: Vec<Segment>,
    pub segments_total: usize,
    pub robust: RobustSummary,
    pub excitation: Excitation,
    /// Scaled condition number of `[H_o | 1]` over the weighted samples.
    pub condition_number: f64,
    /// Scores of the raw magnetometer on the scored samples.
    pub raw: Scores,
    pub blocks: usize,
    pub margin: f64,
    pub samples_used: usize,
    pub samples_skipped: usize,
    pub warnings: Vec<Warning>,
}

/// Above this fraction of the samples left out, the `samples_skipped` warning is a caution
/// rather than information: a few missing values are normal at a log's edges, a tenth is not.
pub const SKIPPED_CAUTION_FRACTION: f64 = 0.1;

/// The most excluded segments listed.
pub const MAX_SEGMENTS: usize = 200;

/// The [`MAX_SEGMENTS`] longest segments in input and time order. Times that are not numbers (a
/// damaged clock) sort after every number rather than stopping the fit.
fn longest_segments(mut segments: Vec<Segment>) -> Vec<Segment> {
    if segments.len() > MAX_SEGMENTS {
        segments.sort_by(|a, b| b.samples.cmp(&a.samples));
        segments.truncate(MAX_SEGMENTS);
        segments.sort_by(|a, b| a.input.cmp(&b.input).then(a.start_s.total_cmp(&b.start_s)));
    }
    segments
}

/// Fits the ladder of candidate models to one or more logs and chooses one.
pub fn estimate(inputs: &[Input<'_>], options: &Options) -> Result<Estimate> {
    estimate_with_progress(inputs, options, &mut |_| {})
}

/// [`estimate`], reporting the fraction of the work done.
// Past one screen only by the Estimate literal, one field a line; the work is in the steps below.
pub fn estimate_with_progress(
    inputs: &[Input<'_>],
    options: &Options,
    progress: &mut dyn FnMut(f64),
) -> Result<Estimate> {
    if inputs.is_empty() {
        return Err(Error::invalid("no log to fit"));
    }
    check_options(options)?;
    for input in inputs {
        check_lengths(input)?;
    }
    let names = regressor_set(inputs, &options.regressors)?;
    let views = input_views(inputs, &names);
    let total_samples: usize = inputs.iter().map(|i| i.log.len()).sum();

    // A lag is estimated only where the samples follow the attitude's motion: otherwise its
    // candidates are listed as not determined, with the reason, and their pass is not run.
    let aliased = match options.lag {
        LagChoice::Auto => aliased_attitude(inputs, &views),
        LagChoice::Fixed(_) => None,
    };
    let plan = Plan::new(options, aliased.is_some(), names.len());
    let fitted = fit_configurations(&views, &plan, &names, options, progress);
    check_usable(&fitted, inputs, total_samples)?;

    // Selection.
    let chosen = select(&fitted.all, options.margin);
    let Some(chosen) = chosen else {
        return Err(refusal(&fitted.all));
    };
    let mut candidates =
        listed_candidates(&fitted.all, &plan, aliased.as_deref(), &names, inputs.len());
    let not_validated_choice = candidates[chosen].verdict == Verdict::NotValidated;
    candidates[chosen].verdict = Verdict::Chosen;
    let run = &fitted.runs[fitted.all[chosen].0];
    let model = candidates[chosen]
        .model
        .clone()
        .ok_or_else(|| Error::new(ErrorKind::Singular, "the chosen model could not be formed"))?;
    let (excitation, _, _) = summaries(run, names.len(), &options.fit);
    let skipped = total_samples - run.usable;
    let warnings = estimate_warnings(
        skipped,
        total_samples,
        not_validated_choice,
        &model,
        &excitation,
    );
    Ok(Estimate {
        passes: (
            fitted.runs.len(),
            fitted.runs.iter().map(|r| r.subsample_passes + 1).sum(),
        ),
        time_lags_s: candidates[chosen].time_lags_s.clone(),
        errors: candidates[chosen]
            .errors
            .clone()
            .unwrap_or_else(ParamErrors::zero),
        model,
        chosen,
        segments_total: run.segments.len(),
        segments: longest_segments(run.segments.clone()),
        candidates,
        robust: robust_summary(options.robust, run),
        condition_number: condition_number(run),
        excitation,
        raw: fitted.raw.unwrap_or_default(),
        blocks: run.blocks.len(),
        margin: options.margin,
        samples_used: run.usable - run.rejected,
        samples_skipped: skipped,
        warnings,
    })
}

/// An error when no configuration ran or the first one kept fewer than 4 usable samples.
fn check_usable(fitted: &Fitted, inputs: &[Input<'_>], total_samples: usize) -> Result<()> {
    let Some(first_run) = fitted.runs.first() else {
        return Err(no_usable(inputs, total_samples));
    };
    let usable = first_run.usable;
    if usable < 4 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "only {usable} usable samples (of {total_samples}); a fit needs at least 4, and in practice several hundred spread over many headings"
            ),
        ));
    }
    Ok(())
}

/// One view per input with the columns of the regressor set (empty where an input lacks one).
fn input_views<'a>(inputs: &[Input<'a>], names: &[String]) -> Vec<InputView<'a>> {
    inputs
        .iter()
        .map(|input| {
            let cols = names
                .iter()
                .map(|n| {
                    let r = input.log.regressors.iter().find(|r| &r.name == n);
                    r.map(|r| r.values.as_slice()).unwrap_or(&[])
                })
                .collect();
            InputView::new(input.log, input.reference, cols)
        })
        .collect()
}

/// What the ladder tries: each configuration (lag and rotation treatment) and, within each, the
/// rungs and regressor subsets of its candidates.
struct Plan {
    configs: Vec<(Nuisance, Nuisance)>,
    rungs: Vec<Rung>,
    subsets: Vec<Vec<usize>>,
}

impl Plan {
    /// The plan of the options over `m` regressors; no lag pass when the attitude is `aliased`.
    fn new(options: &Options, aliased: bool, m: usize) -> Plan {
        let lag_modes: Vec<Nuisance> = match (options.lag, aliased) {
            (LagChoice::Auto, false) => vec![Nuisance::Fixed(0.0), Nuisance::Estimated],
            (LagChoice::Auto, true) => vec![Nuisance::Fixed(0.0)],
            (LagChoice::Fixed(v), _) => vec![Nuisance::Fixed(v)],
        };
        let yaw_modes: Vec<Nuisance> = match options.yaw {
            YawChoice::Off => vec![Nuisance::Fixed(0.0)],
            YawChoice::Auto => vec![Nuisance::Fixed(0.0), Nuisance::Estimated],
            YawChoice::Fixed(v) => vec![Nuisance::Fixed(v)],
        };
        let configs = lag_modes
            .iter()
            .flat_map(|&l| yaw_modes.iter().map(move |&y| (l, y)))
            .collect();
        let rungs = match options.model {
            ModelChoice::Auto => Rung::ALL.to_vec(),
            ModelChoice::Only(r) => vec![r],
        };
        Plan {
            configs,
            rungs,
            subsets: regressor_subsets(m, &options.regressors),
        }
    }

    /// The candidate specifications of one configuration, rung by rung.
    fn specs(&self, lag: bool, yaw: bool) -> impl Iterator<Item = Spec> + '_ {
        self.rungs.iter().flat_map(move |&rung| {
            self.subsets.iter().map(move |subset| Spec {
                rung,
                regressors: subset.clone(),
                lag,
                yaw,
            })
        })
    }
}

/// The configurations that ran, their solved and described candidates (each with the index of
/// its run) and the raw scores of the first run's scoring pass (lag 0 when the lag is compared).
struct Fitted {
    runs: Vec<ConfigRun>,
    all: Vec<(usize, Solved, Candidate)>,
    raw: Option<Scores>,
}

/// Runs every configuration of the plan and solves and scores its candidates.
fn fit_configurations(
    views: &[InputView<'_>],
    plan: &Plan,
    names: &[String],
    options: &Options,
    progress: &mut dyn FnMut(f64),
) -> Fitted {
    let m = names.len();
    let mut fitted = Fitted {
        runs: Vec::new(),
        all: Vec::new(),
        raw: None,
    };
    let nconf = plan.configs.len() as f64;
    for (ci, &(lag, yaw)) in plan.configs.iter().enumerate() {
        let mut report = |f: f64| progress((ci as f64 + 0.8 * f) / nconf);
        let Some(run) = config::run(
            views,
            m,
            lag,
            yaw,
            options.lag_range_s,
            options.robust,
            options.blocks,
            &mut report,
        ) else {
            continue;
        };
        let (excitation, f_nt, reg_std) = summaries(&run, m, &options.fit);
        let judge = Judge {
            excitation: &excitation,
            f_nt,
            regressor_names: names,
            regressor_std: &reg_std,
            lag_range_s: options.lag_range_s,
        };
        let solved: Vec<Solved> = plan
            .specs(run.lag_estimated, run.yaw_estimated)
            .map(|spec| solve_candidate(&run, &spec, views.len(), &judge))
            .collect();
        let scores = metrics::score(views, &run, &solved);
        fitted.raw.get_or_insert(scores.raw);
        for (si, s) in solved.into_iter().enumerate() {
            let cand = describe(&s, &run, names, scores.fit[si], scores.validation[si]);
            fitted.all.push((fitted.runs.len(), s, cand));
        }
        progress((ci as f64 + 1.0) / nconf);
        fitted.runs.push(run);
    }
    fitted
}

/// Every candidate for the report: the solved ones in order, then, when the attitude is aliased,
/// the lag candidates that were not run, listed as not determined with the `aliased` reason.
fn listed_candidates(
    all: &[(usize, Solved, Candidate)],
    plan: &Plan,
    aliased: Option<&str>,
    names: &[String],
    inputs: usize,
) -> Vec<Candidate> {
    let mut candidates: Vec<Candidate> = all.iter().map(|(_, _, c)| c.clone()).collect();
    if let Some(reason) = aliased {
        for &(_, yaw) in &plan.configs {
            for spec in plan.specs(true, yaw == Nuisance::Estimated) {
                candidates.push(not_interpolable(&spec, names, inputs, reason));
            }
        }
    }
    candidates
}

/// The scaled condition number of `[H_o | 1]` over the weighted samples of a run.
fn condition_number(run: &ConfigRun) -> f64 {
    let mut s_zz = nalgebra::Matrix4::zeros();
    for b in &run.blocks {
        for i in 0..4 {
            for j in 0..4 {
                s_zz[(i, j)] += b.szz(i, j);
            }
        }
    }
    identifiability::condition_number(&s_zz, &run.ev.centre_nt)
}

/// The warnings of a fit: skipped samples, a choice without validation, a left-handed
/// calibration, and weak excitation under the full rung.
fn estimate_warnings(
    skipped: usize,
    total_samples: usize,
    not_validated_choice: bool,
    model: &Model,
    excitation: &Excitation,
) -> Vec<Warning> {
    let mut warnings = Vec::new();
    if skipped > 0 {
        let message = format!(
            "{skipped} of {total_samples} samples were skipped because a magnetometer, attitude, reference or regressor value is missing, not finite or implausible, or the lagged attitude falls outside the log"
        );
        let kind = if skipped as f64 > SKIPPED_CAUTION_FRACTION * total_samples as f64 {
            WarningKind::Caution
        } else {
            WarningKind::Info
        };
        warnings.push(
            Warning::new(kind, "samples_skipped", message)
                .with("skipped", skipped)
                .with("samples", total_samples),
        );
    }
    if not_validated_choice {
        warnings.push(Warning::caution(
            "not_validated",
            "too few samples or blocks for cross-validation: the simplest determined candidate was chosen without a validated error",
        ));
    }
    if model.a_sm.determinant() < 0.0 {
        warnings.push(fit::left_handed_warning());
    }
    if excitation.lambda_min < excitation.warn_below && model.rung == Rung::Full {
        warnings.push(identifiability::excitation_warning(excitation));
    }
    warnings
}

/// How outliers were treated in a run.
fn robust_summary(enabled: bool, run: &ConfigRun) -> RobustSummary {
    RobustSummary {
        enabled,
        method: if enabled {
            format!("Tukey biweight (c = {BIWEIGHT_C} σ̂) iterations, then rejection above {REJECT_AT} σ̂ (σ̂ = median |e| / 1.538)")
        } else {
            "off (plain least squares)".into()
        },
        scale_nt: run.scale_nt,
        threshold_nt: run.scale_nt.map(|s| REJECT_AT * s),
        rejected: run.rejected,
        iterations: run.iterations,
    }
}

fn check_options(o: &Options) -> Result<()> {
    if !(o.lag_range_s.is_finite() && o.lag_range_s > 0.0 && o.lag_range_s <= 10.0) {
        return Err(Error::invalid(format!(
            "the lag search range must be between 0 and 10 s, got {}",
            o.lag_range_s
        )));
    }
    if let LagChoice::Fixed(v) = o.lag {
        if !(v.is_finite() && v.abs() <= crate::model::MAX_TIME_LAG_S) {
            return Err(Error::invalid(format!(
                "a fixed time lag must be a finite number of seconds within ±{}, got {v}",
                crate::model::MAX_TIME_LAG_S
            )));
        }
    }
    if let YawChoice::Fixed(v) = o.yaw {
        if !v.is_finite() {
            return Err(Error::invalid("a fixed reference rotation must be finite"));
        }
    }
    if !(o.margin.is_finite() && o.margin >= 0.0) {
        return Err(Error::invalid(format!(
            "the selection margin must be ≥ 0, got {}",
            o.margin
        )));
    }
    Ok(())
}

fn check_lengths(input: &Input<'_>) -> Result<()> {
    let log = input.log;
    let n = log.len();
    if log.q_ned_from_body.len() != n || log.time_s.len() != n {
        return Err(Error::invalid(format!(
            "{}: {} magnetometer samples but {} attitudes and {} times; every sample needs one of each",
            input.name,
            n,
            log.q_ned_from_body.len(),
            log.time_s.len()
        )));
    }
    if let Reference::PerSample(r) = input.reference {
        if r.len() != n {
            return Err(Error::invalid(format!(
                "{}: {n} magnetometer samples but {} reference vectors",
                input.name,
                r.len()
            )));
        }
    }
    Ok(())
}

/// The regressor names of the configuration.
fn regressor_set(inputs: &[Input<'_>], choice: &RegressorChoice) -> Result<Vec<String>> {
    let has = |name: &str| {
        inputs.iter().all(|i| {
            i.log
                .regressors
                .iter()
                .any(|r| r.name == name && r.values.len() == i.log.len())
        })
    };
    let varies = |name: &str| {
        inputs.iter().any(|i| {
            i.log.regressors.iter().any(|r| {
                r.name == name && {
                    let mut it = r.values.iter().filter(|v| v.is_finite());
                    match it.next() {
                        Some(first) => it.any(|v| v != first),
                        None => false,
                    }
                }
            })
        })
    };
    let names: Vec<String> = match choice {
        RegressorChoice::None => vec![],
        RegressorChoice::Auto => AUTO_REGRESSORS
            .iter()
            .filter(|n| has(n) && varies(n))
            .map(|n| n.to_string())
            .collect(),
        RegressorChoice::Named(list) => {
            for n in list {
                if !has(n) {
                    let available: Vec<String> = inputs
                        .iter()
                        .flat_map(|i| i.log.regressors.iter().map(|r| r.name.clone()))
                        .collect::<std::collections::BTreeSet<_>>()
                        .into_iter()
                        .collect();
                    return Err(Error::invalid(format!(
                        "the regressor '{n}' is not in {}; available: {}",
                        if inputs.len() == 1 {
                            "the log".to_string()
                        } else {
                            "every log".to_string()
                        },
                        if available.is_empty() {
                            "none".to_string()
                        } else {
                            available.join(", ")
                        }
                    )));
                }
            }
            let mut v: Vec<String> = Vec::new();
            for n in list {
                if !v.contains(n) {
                    v.push(n.clone());
                }
            }
            v
        }
    };
    if names.len() > MAX_REGRESSORS {
        return Err(Error::invalid(format!(
            "{} regressors were named; at most {MAX_REGRESSORS} can be fitted together",
            names.len()
        )));
    }
    Ok(names)
}

/// Regressor subsets of the candidates: none, each alone, all (named regressors: only all).
fn regressor_subsets(m: usize, choice: &RegressorChoice) -> Vec<Vec<usize>> {
    let all: Vec<usize> = (0..m).collect();
    if m == 0 {
        return vec![vec![]];
    }
    if matches!(choice, RegressorChoice::Named(_)) {
        return vec![all];
    }
    let mut out = vec![vec![]];
    if m > 1 {
        out.extend((0..m).map(|j| vec![j]));
    }
    out.push(all);
    out
}

/// Excitation, mean field and regressor spreads of a configuration's final statistics.
fn summaries(run: &ConfigRun, m: usize, fit_options: &FitOptions) -> (Excitation, f64, Vec<f64>) {
    let mut n = 0.0;
    let mut s_d = Vector3::zeros();
    let mut s_dd = Matrix3::zeros();
    let mut s_r = [0.0; MAX_REGRESSORS];
    let mut s_rr = [0.0; MAX_REGRESSORS];
    let mut yy = 0.0;
    for b in &run.blocks {
        n += b.n;
        s_d += b.s_d;
        s_dd += b.s_dd;
        for j in 0..m {
            s_r[j] += b.szz(3, 4 + j);
            s_rr[j] += b.szz(4 + j, 4 + j);
        }
        yy += b.syy[0][0];
    }
    let excitation = excitation_from_moments(n, &s_d, &s_dd, fit_options.attitude_sigma_rad);
    let f_nt = (yy / n.max(1.0)).sqrt();
    let reg_std = (0..m)
        .map(|j| {
            let mean = s_r[j] / n.max(1.0);
            (s_rr[j] / n.max(1.0) - mean * mean).max(0.0).sqrt()
        })
        .collect();
    (excitation, f_nt, reg_std)
}

/// The largest median attitude step (between consecutive samples) at which a lag is estimated.
pub const MAX_LAG_STEP_DEG: f64 = 45.0;

/// Why no lag can be estimated, when some input's attitude turns by more than
/// [`MAX_LAG_STEP_DEG`] between consecutive samples (the median step): its samples do not follow
/// the motion, so the attitude at `t + τ` cannot be interpolated between them. `None` when every
/// input's samples follow it.
fn aliased_attitude(inputs: &[Input<'_>], views: &[InputView<'_>]) -> Option<String> {
    inputs.iter().zip(views).find_map(|(input, view)| {
        let step_deg = view.median_attitude_step_rad()?.to_degrees();
        (step_deg > MAX_LAG_STEP_DEG).then(|| {
            format!(
                "no lag: the attitude turns by a median {step_deg:.0}° between consecutive samples of {} (more than {MAX_LAG_STEP_DEG:.0}°), too far to interpolate it at t + τ",
                input.name
            )
        })
    })
}

/// A lag candidate of a log whose attitude cannot be interpolated: listed, not fitted.
fn not_interpolable(spec: &Spec, names: &[String], inputs: usize, reason: &str) -> Candidate {
    let regressors: Vec<String> = spec.regressors.iter().map(|&j| names[j].clone()).collect();
    Candidate {
        id: candidate_id(spec.rung, &regressors, "+lag", spec.yaw),
        rung: spec.rung,
        regressors,
        lag: true,
        yaw: spec.yaw,
        unknowns: design::Design::new(spec, inputs).len(),
        model: None,
        time_lags_s: Vec::new(),
        errors: None,
        fit: None,
        validation: None,
        verdict: Verdict::NotDetermined,
        reason: reason.to_string(),
    }
}

/// A candidate's short name: `symmetric+battery_current_a+lag+yaw`.
fn candidate_id(rung: Rung, regressors: &[String], lag: &str, yaw: bool) -> String {
    let mut id = rung.name().to_string();
    for r in regressors {
        id.push('+');
        id.push_str(r);
    }
    id.push_str(lag);
    if yaw {
        id.push_str("+yaw");
    }
    id
}

fn describe(
    s: &Solved,
    run: &ConfigRun,
    names: &[String],
    fit: Option<Scores>,
    validation: Option<Scores>,
) -> Candidate {
    let regs: Vec<String> = s
        .spec
        .regressors
        .iter()
        .map(|&j| names[j].clone())
        .collect();
    let lag = if s.spec.lag {
        "+lag".to_string()
    } else if run.ev.lag_s.iter().any(|&v| v != 0.0) {
        format!("+lag{:.3}s", run.ev.lag_s[0])
    } else {
        String::new()
    };
    let id = candidate_id(s.spec.rung, &regs, &lag, s.spec.yaw);
    let time_lags_s: Vec<f64> = match &s.params {
        Some(p) => run
            .ev
            .lag_s
            .iter()
            .zip(&p.d_lag_s)
            .map(|(a, b)| a + b)
            .collect(),
        None => run.ev.lag_s.clone(),
    };
    let model = match (&s.physical, &s.params) {
        (Some((a, h, k)), Some(p)) => a.try_inverse().map(|l| Model {
            rung: s.spec.rung,
            a_sm: *a,
            h_p_nt: *h,
            l,
            regressors: regs
                .iter()
                .zip(k)
                .map(|(name, kj)| RegressorTerm {
                    name: name.clone(),
                    unit: regressor_unit(name).to_string(),
                    coefficients_nt: [kj.x, kj.y, kj.z],
                })
                .collect(),
            time_lag_s: time_lags_s.first().copied().unwrap_or(0.0),
            reference_yaw_rad: run.ev.yaw_rad + p.d_yaw_rad,
        }),
        _ => None,
    };
    let (verdict, reason) = match (&s.problem, s.validated) {
        (Some(p), _) => (Verdict::NotDetermined, p.clone()),
        (None, true) => (Verdict::Determined, "determined and validated".to_string()),
        (None, false) => (
            Verdict::NotValidated,
            "determined, but too few samples or blocks to cross-validate it".to_string(),
        ),
    };
    Candidate {
        id,
        rung: s.spec.rung,
        regressors: regs,
        lag: s.spec.lag,
        yaw: s.spec.yaw,
        unknowns: s.design.len(),
        model,
        time_lags_s,
        errors: s.errors.clone(),
        fit,
        validation,
        verdict,
        reason,
    }
}

/// The chosen index: the simplest validated candidate within the margin of the best, or when
/// nothing could be validated, the simplest determined candidate.
fn select(all: &[(usize, Solved, Candidate)], margin: f64) -> Option<usize> {
    let key = |c: &Candidate| (c.unknowns, c.lag, c.yaw, c.rung, c.regressors.len());
    let validated: Vec<usize> = (0..all.len())
        .filter(|&i| all[i].2.verdict == Verdict::Determined && all[i].2.validation.is_some())
        .collect();
    if let Some(best) = validated
        .iter()
        .map(|&i| all[i].2.validation.unwrap().vector_rms_nt)
        .min_by(f64::total_cmp)
    {
        let limit = best * (1.0 + margin);
        return validated
            .into_iter()
            .filter(|&i| all[i].2.validation.unwrap().vector_rms_nt <= limit)
            .min_by(|&a, &b| key(&all[a].2).cmp(&key(&all[b].2)));
    }
    (0..all.len())
        .filter(|&i| all[i].2.verdict == Verdict::NotValidated)
        .min_by(|&a, &b| key(&all[a].2).cmp(&key(&all[b].2)))
}

/// The refusal when no candidate is determined: the reason of the simplest one.
fn refusal(all: &[(usize, Solved, Candidate)]) -> Error {
    let simplest = all
        .iter()
        .min_by_key(|(_, _, c)| (c.unknowns, c.lag, c.yaw, c.rung));
    match simplest {
        Some((_, _, c)) => {
            let kind = if c.reason.starts_with("insufficient excitation") {
                ErrorKind::InsufficientExcitation
            } else {
                ErrorKind::Singular
            };
            let what = if all.iter().all(|(_, _, x)| x.rung == c.rung) {
                format!("the {} model cannot", c.rung.name())
            } else {
                "not even the offsets can".to_string()
            };
            Error::new(
                kind,
                format!(
                    "{what} be determined from these data ({}): {}",
                    c.id, c.reason
                ),
            )
        }
        None => Error::new(
            ErrorKind::TooFewSamples,
            "no candidate model could be fitted",
        ),
    }
}

fn no_usable(inputs: &[Input<'_>], total: usize) -> Error {
    let names: Vec<&str> = inputs.iter().map(|i| i.name).collect();
    Error::new(
        ErrorKind::TooFewSamples,
        format!(
            "no usable sample in {} ({total} samples): every sample lacks a finite magnetometer, attitude, reference or regressor value; check the column mapping and the reference",
            names.join(", ")
        ),
    )
}

#[cfg(test)]
mod segment_tests {
    use super::*;

    #[test]
    fn segments_with_times_that_are_not_numbers_are_listed_not_a_panic() {
        let segments: Vec<Segment> = (0..MAX_SEGMENTS + 5)
            .map(|k| Segment {
                input: k % 2,
                start_s: if k % 3 == 0 { f64::NAN } else { k as f64 },
                end_s: k as f64 + 0.5,
                samples: 10 + k,
                median_residual_nt: 1.0,
                reason: String::new(),
            })
            .collect();
        let kept = longest_segments(segments);
        assert_eq!(kept.len(), MAX_SEGMENTS);
        // The five shortest are left out; the rest are by input, then time, NaN last.
        assert!(kept.iter().all(|s| s.samples >= 15));
        for w in kept.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            assert!(a.input < b.input || (a.input == b.input && !(a.start_s > b.start_s)));
            assert!(!(a.input == b.input && a.start_s.is_nan() && !b.start_s.is_nan()));
        }
    }
}
