//! The operations the CLI and the page share: simulate, fit a file, apply a model, IGRF.
//!
//! Each takes plain bytes and a serde request (every field optional, so `{}` is a valid request)
//! and returns a serde result, so the command line and the WebAssembly boundary are thin
//! translations of the same calls. Requests and results are edges of the crate: they carry
//! degrees and the user's frames, converted here to the internal radians and NED.

use crate::attitude::{enu_from_ned, ned_from_enu};
use crate::compensate::{before_after, BeforeAfter};
use crate::decompose;
use crate::ellipsoid;
use crate::error::{Error, Parsed, Result, Warning};
use crate::estimate::{self, Estimate, LagChoice, ModelChoice, RegressorChoice, YawChoice};
use crate::fit::{self, FitOptions};
use crate::log::{self, Log, ReadOptions};
use crate::model::{mat3, matrix_from, vec3, Model, ModelJson, Rung};
use crate::reference::{self, ReferenceField, ReferenceSpec};
use crate::report::{
    self, BaselineJson, CandidateJson, DecompositionJson, DiagnosticJson, HeadingJson, InputJson,
    InputRecord, MetricsJson, OptionsJson, Report, RobustJson, ScoresJson, SegmentJson,
    ValidationJson,
};
use crate::scoring;
use crate::series::{self, Series};
use crate::simulate::{self, Convention, Scenario, Trajectory};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Every setting of a simulation; absent fields take the default scenario's values.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulateRequest {
    /// `random`, `paper`, `yaw_only`, `yaw_tilt` or `headings`.
    pub trajectory: Option<String>,
    pub samples: Option<usize>,
    pub seed: Option<u64>,
    pub rate_hz: Option<f64>,
    pub mag_noise_nt: Option<f64>,
    pub attitude_noise_deg: Option<f64>,
    /// Tilt amplitude of `yaw_tilt` and `headings`, degrees (default 10).
    pub tilt_deg: Option<f64>,
    pub a_s: Option<[[f64; 3]; 3]>,
    /// `(α0, β0, γ0)` of eq. 2, degrees.
    pub misalignment_deg: Option<[f64; 3]>,
    pub h_p_nt: Option<[f64; 3]>,
    pub reference_enu_nt: Option<[f64; 3]>,
    /// How the CSV writes the attitude: `paper` (default), `aerospace` or `quaternion`.
    pub convention: Option<String>,
    /// Write per-sample reference columns (default true).
    pub reference_columns: Option<bool>,
    /// The magnetometer sees the attitude this much later, s (default 0).
    pub time_lag_s: Option<f64>,
    /// Battery-current interference `K`, nT per A (adds a `battery_current_a` column).
    pub current_k_nt_per_a: Option<[f64; 3]>,
    /// Fraction of samples with a spike, and its size in nT.
    pub spike_fraction: Option<f64>,
    pub spike_nt: Option<f64>,
    /// A crash `[start_s, duration_s]`: the vehicle tumbles while the attitude freezes.
    pub crash_s: Option<[f64; 2]>,
}

/// The truth behind a simulated log.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Truth {
    pub a_sm: [[f64; 3]; 3],
    pub h_p: [f64; 3],
    pub l: [[f64; 3]; 3],
    pub p: [f64; 3],
    pub a_s: [[f64; 3]; 3],
    pub misalignment_deg: [f64; 3],
    pub reference_ned_nt: [f64; 3],
    pub reference_enu_nt: [f64; 3],
    pub trajectory: String,
    pub samples: usize,
    pub rate_hz: f64,
    pub mag_noise_nt: f64,
    pub attitude_noise_deg: f64,
    pub seed: u64,
    pub convention: String,
    pub time_lag_s: f64,
    pub current_k_nt_per_a: Option<[f64; 3]>,
}

/// A simulated log as CSV text plus its truth.
#[derive(Debug, Clone, Serialize)]
pub struct SimulationOutput {
    pub file_name: String,
    pub csv: String,
    pub truth: Truth,
}

fn check_positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(format!(
            "{name} must be a finite number ≥ 0, got {v}"
        )))
    }
}

/// The scenario a request describes.
pub fn scenario(req: &SimulateRequest) -> Result<Scenario> {
    let mut s = Scenario::default();
    let tilt_rad = req.tilt_deg.unwrap_or(10.0).to_radians();
    if let Some(name) = &req.trajectory {
        s.trajectory = Trajectory::from_name(name, tilt_rad).ok_or_else(|| {
            Error::invalid(format!(
                "unknown trajectory '{name}'; choose one of {}",
                Trajectory::NAMES.join(", ")
            ))
        })?;
    }
    if let Some(n) = req.samples {
        if n == 0 || n > 50_000_000 {
            return Err(Error::invalid(format!(
                "samples must be between 1 and 50 000 000, got {n}"
            )));
        }
        s.samples = n;
    }
    if let Some(seed) = req.seed {
        s.seed = seed;
    }
    if let Some(rate) = req.rate_hz {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(Error::invalid(format!(
                "rate_hz must be positive, got {rate}"
            )));
        }
        s.rate_hz = rate;
    }
    if let Some(v) = req.mag_noise_nt {
        s.mag_noise_nt = check_positive("mag_noise_nt", v)?;
    }
    if let Some(v) = req.attitude_noise_deg {
        s.attitude_noise_rad = check_positive("attitude_noise_deg", v)?.to_radians();
    }
    if let Some(m) = &req.a_s {
        s.a_s = matrix_from(m);
    }
    if let Some([a, b, g]) = req.misalignment_deg {
        s.misalignment_rad = [a.to_radians(), b.to_radians(), g.to_radians()];
    }
    if let Some(h) = req.h_p_nt {
        s.h_p_nt = Vector3::from(h);
    }
    if let Some(r) = req.reference_enu_nt {
        s.reference_ned_nt = ned_from_enu(&Vector3::from(r));
    }
    if let Some(v) = req.time_lag_s {
        if !(v.is_finite() && v.abs() <= 10.0) {
            return Err(Error::invalid(format!(
                "time_lag_s must be within ±10 s, got {v}"
            )));
        }
        s.time_lag_s = v;
    }
    if let Some(k) = req.current_k_nt_per_a {
        s.current_k_nt_per_a = Some(Vector3::from(k));
    }
    if let Some(f) = req.spike_fraction {
        if !(0.0..=1.0).contains(&f) {
            return Err(Error::invalid(format!(
                "spike_fraction must be between 0 and 1, got {f}"
            )));
        }
        s.spike_fraction = f;
    }
    if let Some(v) = req.spike_nt {
        s.spike_nt = check_positive("spike_nt", v)?;
    }
    if let Some([start, dur]) = req.crash_s {
        s.crash_s = Some((start, check_positive("crash duration", dur)?));
    }
    let all = s
        .a_s
        .iter()
        .chain(s.h_p_nt.iter())
        .chain(s.reference_ned_nt.iter())
        .chain(s.misalignment_rad.iter());
    if !all.copied().all(f64::is_finite) {
        return Err(Error::invalid(
            "a_s, misalignment_deg, h_p_nt and reference_enu_nt must be finite numbers",
        ));
    }
    if s.a_sm().determinant().abs() < 1e-9 {
        return Err(Error::invalid("I + a_s is singular, so no magnetometer could measure this field; use coefficients well below 1"));
    }
    Ok(s)
}

/// The truth of a scenario.
pub fn truth(s: &Scenario, convention: &str) -> Truth {
    let a_sm = s.a_sm();
    let l = a_sm.try_inverse().unwrap_or_else(Matrix3::identity);
    Truth {
        a_sm: mat3(&a_sm),
        h_p: vec3(&s.h_p_nt),
        l: mat3(&l),
        p: vec3(&(l * s.h_p_nt)),
        a_s: mat3(&s.a_s),
        misalignment_deg: s.misalignment_rad.map(f64::to_degrees),
        reference_ned_nt: vec3(&s.reference_ned_nt),
        reference_enu_nt: vec3(&enu_from_ned(&s.reference_ned_nt)),
        trajectory: format!("{:?}", s.trajectory),
        samples: s.samples,
        rate_hz: s.rate_hz,
        mag_noise_nt: s.mag_noise_nt,
        attitude_noise_deg: s.attitude_noise_rad.to_degrees(),
        seed: s.seed,
        convention: convention.to_string(),
        time_lag_s: s.time_lag_s,
        current_k_nt_per_a: s.current_k_nt_per_a.map(|k| vec3(&k)),
    }
}

/// Simulates a log and writes it as the canonical CSV.
pub fn simulate(req: &SimulateRequest) -> Result<SimulationOutput> {
    let s = scenario(req)?;
    let convention_name = req.convention.as_deref().unwrap_or("paper");
    let convention = Convention::from_name(convention_name).ok_or_else(|| {
        Error::invalid(format!(
            "unknown convention '{convention_name}'; choose paper, aerospace or quaternion"
        ))
    })?;
    let sim = simulate::simulate(&s);
    Ok(SimulationOutput {
        file_name: format!(
            "magcomp-simulated-{}-seed{}.csv",
            req.trajectory.as_deref().unwrap_or("random"),
            s.seed
        ),
        csv: simulate::to_csv(&sim.log, convention, req.reference_columns.unwrap_or(true)),
        truth: truth(&s, convention_name),
    })
}

/// Settings of the estimator, in the units people type.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Attitude noise assumed when judging excitation, degrees (default 0.1).
    pub attitude_sigma_deg: Option<f64>,
    /// `auto` (default), `offsets`, `scale`, `symmetric` or `full`.
    pub model: Option<String>,
    /// Regressor names; absent or `["auto"]`: battery current and throttle when the log has
    /// them; `["none"]`: none.
    pub regressors: Option<Vec<String>>,
    /// `auto` (default) or a fixed lag in seconds (`0` turns it off).
    pub time_lag: Option<String>,
    /// `off` (default), `auto`, or a fixed rotation in degrees.
    pub reference_yaw: Option<String>,
    /// Robust weights (default true).
    pub robust: Option<bool>,
}

impl FitSettings {
    pub fn options(&self) -> Result<FitOptions> {
        let mut o = FitOptions::default();
        if let Some(s) = self.attitude_sigma_deg {
            o.attitude_sigma_rad = check_positive("attitude_sigma_deg", s)?.to_radians();
        }
        Ok(o)
    }

    /// The estimator's options.
    pub fn estimate_options(&self) -> Result<estimate::Options> {
        let mut o = estimate::Options {
            fit: self.options()?,
            ..estimate::Options::default()
        };
        o.model = match self.model.as_deref().map(str::trim) {
            None | Some("auto") | Some("") => ModelChoice::Auto,
            Some(name) => ModelChoice::Only(Rung::from_name(name).ok_or_else(|| {
                Error::invalid(format!(
                    "unknown model '{name}'; choose auto, offsets, scale, symmetric or full"
                ))
            })?),
        };
        o.regressors = match self.regressors.as_deref() {
            None => RegressorChoice::Auto,
            Some(list) if list.is_empty() || list == ["auto"] => RegressorChoice::Auto,
            Some(list) if list == ["none"] => RegressorChoice::None,
            Some(list) => {
                if list.iter().any(|n| n == "none" || n == "auto") {
                    return Err(Error::invalid(
                        "regressors: 'none' and 'auto' cannot be combined with names",
                    ));
                }
                RegressorChoice::Named(list.to_vec())
            }
        };
        o.lag = match self.time_lag.as_deref().map(str::trim) {
            None | Some("auto") | Some("") => LagChoice::Auto,
            Some(v) => LagChoice::Fixed(parse_number("time_lag", v, "auto or seconds")?),
        };
        o.yaw = match self.reference_yaw.as_deref().map(str::trim) {
            None | Some("off") | Some("") => YawChoice::Off,
            Some("auto") => YawChoice::Auto,
            Some(v) => YawChoice::Fixed(
                parse_number("reference_yaw", v, "off, auto or degrees")?.to_radians(),
            ),
        };
        o.robust = self.robust.unwrap_or(true);
        Ok(o)
    }
}

fn parse_number(what: &str, v: &str, choices: &str) -> Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| Error::invalid(format!("{what}: '{v}' is not {choices}")))
}

/// A request to read a file, resolve its reference and fit it.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default)]
pub struct FitRequest {
    pub read: ReadOptions,
    pub reference: ReferenceSpec,
    pub fit: FitSettings,
    /// Buckets of the min/max decimation of the plot series (default 1500).
    pub plot_buckets: Option<usize>,
}

/// A fit's report, its plot series, and the warnings of reading and reference resolution with
/// their locations (the report's `warnings` has all warnings as text).
#[derive(Debug, Clone, Serialize)]
pub struct FitOutcome {
    pub report: Report,
    /// The plot series of the first input.
    pub series: Series,
    /// The plot series of every input (the first is `series` again).
    pub series_by_input: Vec<Series>,
    pub warnings: Vec<Warning>,
}

pub use crate::reference::fit_reference;

/// A log that has been read, with its resolved reference.
pub struct LoadedLog {
    pub file_name: String,
    pub log: Log,
    pub field: ReferenceField,
    /// The reference record (kind, model, inputs) as JSON.
    pub record: serde_json::Value,
    pub mean_f_nt: f64,
}

/// Fits one log that has been read, with its resolved reference, and assembles the report.
pub fn fit_log(
    log: &Log,
    field: &ReferenceField,
    reference_record: serde_json::Value,
    mean_f_nt: f64,
    settings: &FitSettings,
    file_name: &str,
    plot_buckets: usize,
) -> Result<(Report, Series)> {
    let loaded = LoadedLog {
        file_name: file_name.to_string(),
        log: log.clone(),
        field: field.clone(),
        record: reference_record,
        mean_f_nt,
    };
    let (report, mut series) = fit_logs(
        std::slice::from_ref(&loaded),
        settings,
        plot_buckets,
        &mut |_| {},
    )?;
    Ok((report, series.swap_remove(0)))
}

/// Fits several logs of one vehicle with one shared model (each with its own reference and lag)
/// and assembles the report and the plot series of each.
pub fn fit_logs(
    logs: &[LoadedLog],
    settings: &FitSettings,
    plot_buckets: usize,
    progress: &mut dyn FnMut(f64),
) -> Result<(Report, Vec<Series>)> {
    let options = settings.estimate_options()?;
    // A magnetometer whose axes do not match the attitude is worth saying even when the fit is
    // refused for another reason, so the check runs first and rides along with any refusal.
    let inclination: Vec<Warning> = logs
        .iter()
        .filter_map(|l| {
            inclination_check(&l.log, &l.field).map(|w| {
                if logs.len() > 1 {
                    w.at(l.file_name.clone())
                } else {
                    w
                }
            })
        })
        .collect();
    let inputs: Vec<estimate::Input<'_>> = logs
        .iter()
        .map(|l| estimate::Input {
            log: &l.log,
            reference: fit_reference(&l.field),
            name: &l.file_name,
        })
        .collect();
    let est = estimate::estimate_with_progress(&inputs, &options, &mut |f| progress(0.8 * f))
        .map_err(|mut e| {
            for note in &inclination {
                e.message = format!("{}. Also: {note}", e.message);
            }
            e
        })?;
    progress(0.8);
    // The one scoring pass per input: metrics, baseline and calibration rows (first input), and
    // the plot series.
    let half_nt = {
        let fit = est.candidates[est.chosen].fit.unwrap_or_default();
        scoring::histogram_half_nt(fit.vector_rms_nt, fit.magnitude_rms_nt)
    };
    let baseline = baseline_fit(&logs[0]);
    let mut scored = Vec::with_capacity(logs.len());
    for (i, l) in logs.iter().enumerate() {
        let model = model_for_input(&est, i);
        let bound = model.bind(&l.log)?;
        let extras = scoring::Extras {
            baseline: match (i, &baseline) {
                (0, Ok((e, rotation))) => Some((e, *rotation)),
                _ => None,
            },
            rows: i == 0,
            onboard: l.log.onboard_calibration.as_ref(),
        };
        scored.push(scoring::score(
            &bound,
            &l.field,
            plot_buckets,
            half_nt,
            &extras,
        ));
        progress(0.8 + 0.2 * (i + 1) as f64 / logs.len() as f64);
    }
    let mut report = assemble_report(
        logs,
        &est,
        settings,
        &options,
        inclination,
        &baseline,
        &mut scored,
    )?;
    // The verdict on the file a pilot would load, judged through the firmware emulation.
    report.verdict = crate::firmware::export::report_verdict(&report, &logs[0].log, &logs[0].field);
    let series = scored.into_iter().map(|s| s.series).collect();
    progress(1.0);
    Ok((report, series))
}

/// The ellipsoid baseline of a log and its Procrustes rotation, both fitted on an even subsample
/// of at most [`estimate::METRIC_SAMPLES`] samples: a quadric of nine parameters is fixed by that
/// many samples to far better than the baseline's own error, and the scoring pass then scores it
/// on an even subsample of at most [`scoring::BASELINE_SAMPLES`].
fn baseline_fit(l: &LoadedLog) -> Result<(ellipsoid::Ellipsoid, Option<Matrix3<f64>>)> {
    let log = &l.log;
    let n = log.len().min(log.q_ned_from_body.len());
    let stride = n.div_ceil(estimate::METRIC_SAMPLES).max(1);
    let picks: Vec<usize> = (0..n).step_by(stride).collect();
    let mag: Vec<Vector3<f64>> = picks.iter().map(|&k| log.mag_body_nt[k]).collect();
    let q: Vec<_> = picks.iter().map(|&k| log.q_ned_from_body[k]).collect();
    let e = ellipsoid::fit_ellipsoid(&mag, l.mean_f_nt)?;
    let rotation = ellipsoid::procrustes_rotation(&e, &mag, &q, |j| l.field.at(picks[j]));
    Ok((e, rotation))
}

/// The chosen model with input `i`'s own lag.
fn model_for_input(est: &Estimate, i: usize) -> Model {
    let mut m = est.model.clone();
    if let Some(&lag) = est.time_lags_s.get(i) {
        m.time_lag_s = lag;
    }
    m
}

fn assemble_report(
    logs: &[LoadedLog],
    est: &Estimate,
    settings: &FitSettings,
    options: &estimate::Options,
    inclination: Vec<Warning>,
    baseline_fit: &Result<(ellipsoid::Ellipsoid, Option<Matrix3<f64>>)>,
    scored: &mut [scoring::Scored],
) -> Result<Report> {
    let first = &logs[0];
    let mut warnings = est.warnings.clone();
    let decomposition = decompose::polar(&est.model.a_sm);
    if let Some(d) = &decomposition {
        if d.misalignment_angle_rad.to_degrees() > 10.0 {
            let deg = d.misalignment_angle_rad.to_degrees();
            warnings.push(Warning::fault("misalignment_large", format!(
                "the fitted misalignment between magnetometer and attitude axes is {deg:.1}°: the magnetometer's mounting rotation (or axis order) probably does not match the attitude's body frame; the compensation absorbs it, but check the orientation setting before trusting the raw sensor"
            )).with("misalignment_deg", deg));
        }
    }
    warnings.extend(inclination);

    // Scores on every input together: the raw data and the chosen model.
    let before: Vec<_> = scored.iter().map(|s| s.before_after.before).collect();
    let after: Vec<_> = scored.iter().map(|s| s.before_after.after).collect();
    let scores = BeforeAfter {
        before: crate::metrics::merge(&before),
        after: crate::metrics::merge(&after),
    };
    // The ellipsoid baseline is fitted to the first input's raw magnetometer.
    let baseline_result = match (baseline_fit, scored[0].baseline.take()) {
        (Ok((e, _)), Some(s)) => Ok((e.clone(), s)),
        (Err(e), _) => Err(e.clone()),
        (Ok(_), None) => Err(Error::invalid("the ellipsoid baseline was not scored")),
    };
    let baseline = BaselineJson::from(&baseline_result);
    let (a_sm, h_p, l, p, std_errors) = Report::parameters(est);
    let chosen = &est.candidates[est.chosen];
    let after_m = &scores.after;
    let input_json = |l: &LoadedLog| InputJson {
        file_name: l.file_name.clone(),
        samples: l.log.len(),
        time_span_s: l
            .log
            .time_s
            .first()
            .zip(l.log.time_s.last())
            .map(|(a, b)| [*a, *b]),
        provenance: l.log.provenance.clone(),
    };
    Ok(Report {
        schema: report::SCHEMA.into(),
        magcomp_version: env!("CARGO_PKG_VERSION").into(),
        a_sm,
        h_p,
        l,
        p,
        model: ModelJson::from_model(&est.model),
        std_errors,
        residual_rms_nt: report::ResidualJson {
            x: after_m.x.rms,
            y: after_m.y.rms,
            z: after_m.z.rms,
            magnitude: after_m.magnitude.rms,
        },
        condition_number: Report::condition(est.condition_number),
        excitation: Report::excitation(&est.excitation),
        samples_used: est.samples_used,
        samples_skipped: est.samples_skipped,
        warnings: warnings.iter().map(|w| w.to_string()).collect(),
        diagnostics: warnings.iter().map(DiagnosticJson::from).collect(),
        decomposition: decomposition.as_ref().map(DecompositionJson::from),
        metrics: MetricsJson {
            before: scores.before,
            after: scores.after,
            baseline: baseline.metrics,
        },
        baseline,
        candidates: est.candidates.iter().map(CandidateJson::from).collect(),
        excluded_segments: est.segments.iter().map(SegmentJson::from).collect(),
        excluded_segments_total: est.segments_total,
        validation: ValidationJson {
            method: format!(
                "contiguous time blocks ({} over all inputs), each held out in turn",
                est.blocks
            ),
            blocks: est.blocks,
            margin: est.margin,
            rule: format!(
                "the simplest determined candidate whose validated vector RMS is within {:.0} % of the best",
                100.0 * est.margin
            ),
            raw: ScoresJson::from(&est.raw),
            chosen: chosen.validation.as_ref().map(ScoresJson::from),
            metric_samples: estimate::METRIC_SAMPLES,
        },
        heading: HeadingJson {
            before_rms_deg: scores.before.heading_deg.rms,
            after_rms_deg: scores.after.heading_deg.rms,
            after_validated_rms_deg: chosen.validation.and_then(|v| v.heading_rms_deg),
        },
        robust: RobustJson {
            enabled: est.robust.enabled,
            method: est.robust.method.clone(),
            scale_nt: est.robust.scale_nt,
            threshold_nt: est.robust.threshold_nt,
            rejected_samples: est.robust.rejected,
            iterations: est.robust.iterations,
        },
        passes: Some(report::PassesJson {
            over_all_samples: est.passes.0 + logs.len(),
            over_subsamples: est.passes.1,
        }),
        reference: first.record.clone(),
        input: input_json(first),
        inputs: logs
            .iter()
            .enumerate()
            .map(|(i, l)| InputRecord {
                file_name: l.file_name.clone(),
                samples: l.log.len(),
                time_span_s: input_json(l).time_span_s,
                provenance: l.log.provenance.clone(),
                time_lag_s: est.time_lags_s.get(i).copied().unwrap_or(0.0),
                reference: l.record.clone(),
                onboard_calibration: l
                    .log
                    .onboard_calibration
                    .as_ref()
                    .and_then(|c| serde_json::to_value(c).ok()),
                regressors: l.log.regressors.iter().map(|r| r.name.clone()).collect(),
            })
            .collect(),
        calibration_scores: scored[0]
            .rows
            .take()
            .and_then(|rows| serde_json::to_value(rows).ok())
            .unwrap_or(serde_json::Value::Null),
        options: OptionsJson {
            attitude_sigma_deg: options.fit.attitude_sigma_rad.to_degrees(),
            model: settings.model.clone().unwrap_or_else(|| "auto".into()),
            regressors: settings
                .regressors
                .clone()
                .unwrap_or_else(|| vec!["auto".into()]),
            time_lag: settings.time_lag.clone().unwrap_or_else(|| "auto".into()),
            reference_yaw: settings.reference_yaw.clone().unwrap_or_else(|| "off".into()),
            robust: options.robust,
        },
        verdict: serde_json::Value::Null,
    })
}

/// Compares the inclination of the raw field rotated into NED with the reference's: a large
/// difference means the magnetometer axes and the attitude do not belong together.
/// The means are over an even subsample of at most [`estimate::METRIC_SAMPLES`] samples, which
/// fixes a mean direction far better than the 20° this check looks for.
fn inclination_check(log: &Log, field: &ReferenceField) -> Option<Warning> {
    let (mut sum_raw, mut sum_ref, mut n) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    let len = log.len().min(log.q_ned_from_body.len());
    for k in (0..len).step_by(len.div_ceil(estimate::METRIC_SAMPLES).max(1)) {
        let raw = log.q_ned_from_body[k] * log.mag_body_nt[k];
        let r = field.at(k);
        if raw.iter().chain(r.iter()).all(|v| v.is_finite()) && raw.norm() > 0.0 && r.norm() > 0.0 {
            sum_raw += raw.normalize();
            sum_ref += r.normalize();
            n += 1;
        }
    }
    if n == 0 {
        return None;
    }
    let incl = |v: Vector3<f64>| v.z.atan2(v.x.hypot(v.y)).to_degrees();
    let (i_raw, i_ref) = (incl(sum_raw), incl(sum_ref));
    ((i_raw - i_ref).abs() > 20.0).then(|| {
        Warning::fault("inclination_mismatch", format!(
            "the raw magnetometer rotated with the attitude has a mean inclination of {i_raw:.1}° where the reference has {i_ref:.1}°: the magnetometer's axes or mounting rotation do not match the attitude (or the unit/frame mapping is wrong); the fit absorbs a fixed rotation into A_sm, but check the sensor orientation"
        ))
        .with("inclination_raw_deg", i_raw)
        .with("inclination_reference_deg", i_ref)
    })
}

/// Reads a file, resolves its reference and fits it.
pub fn fit_bytes(bytes: &[u8], file_name: &str, req: &FitRequest) -> Result<FitOutcome> {
    fit_bytes_with_progress(bytes, file_name, req, &mut |_, _| {})
}

/// [`fit_bytes`], reporting each stage (`"reading"`, `"reference"`, `"fitting"`, `"done"`) with
/// the fraction of the work done before it, so a caller can show progress.
pub fn fit_bytes_with_progress(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    fit_files_with_progress(&[(bytes, file_name)], req, progress)
}

/// Reads one log and resolves its reference.
pub fn load_log(bytes: &[u8], file_name: &str, req: &FitRequest) -> Result<Parsed<LoadedLog>> {
    let log = log::read_log(bytes, file_name, &req.read)?;
    with_reference(log, file_name, req)
}

/// [`load_log`] from a stream (an open file): delimited text is parsed chunk by chunk and never
/// held whole (see [`log::read_log_from`]), which is what keeps the CLI's memory near the size of
/// the parsed log.
pub fn load_log_from(
    reader: impl std::io::Read,
    file_name: &str,
    req: &FitRequest,
) -> Result<Parsed<LoadedLog>> {
    let log = log::read_log_from(reader, file_name, &req.read)?;
    with_reference(log, file_name, req)
}

/// A log already read (by [`log::read_log`], or parsed while its bytes arrived) with its
/// reference resolved: what [`load_log`] does after reading.
pub fn with_reference(
    parsed: Parsed<Log>,
    file_name: &str,
    req: &FitRequest,
) -> Result<Parsed<LoadedLog>> {
    let Parsed {
        value: mut log,
        mut warnings,
    } = parsed;
    // The fit never reads the log's reference columns again: they become the field.
    let Parsed {
        value: (field, record),
        warnings: ref_warnings,
    } = reference::resolve_owned(&mut log, &req.reference)?;
    warnings.extend(ref_warnings);
    let mean_f_nt = record.mean_f_nt;
    let record = serde_json::to_value(&record)
        .map_err(|e| Error::invalid(format!("the reference record cannot be written: {e}")))?;
    Ok(Parsed {
        value: LoadedLog {
            file_name: file_name.to_string(),
            log,
            field,
            record,
            mean_f_nt,
        },
        warnings,
    })
}

/// [`fit_bytes_with_progress`] on delimited text parsed while it arrived: `stream` was given the
/// whole file by [`log::delimited::stream::Stream::push`]. The same outcome as on the bytes.
///
/// With `describe`, the outcome comes with [`inspect`]'s description of the file (options
/// `req.read`), made from the rows this fit read, the stream's count of the file's bytes and the
/// row parser's count of its lines, rather than by reading the rows again.
pub fn fit_stream(
    stream: log::delimited::stream::Stream,
    file_name: &str,
    req: &FitRequest,
    describe: bool,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<(FitOutcome, Option<Parsed<log::Inspection>>)> {
    progress("reading", 0.0);
    let size_bytes = stream.pushed_bytes();
    let log::delimited::stream::Finished {
        read: Parsed {
            value: (log, units),
            warnings,
        },
        layout,
        lines,
    } = stream.finish_pushed()?;
    log::require_samples(&log, file_name, log::Format::Delimited)?;
    let described = describe.then(|| {
        let mut parsed = log::inspect_read(
            file_name, layout, size_bytes, lines, &log, &warnings, &units,
        );
        crate::inspect_igrf::compare(&mut parsed.value);
        parsed
    });
    let loaded = with_reference(
        Parsed {
            value: log,
            warnings,
        },
        file_name,
        req,
    )?;
    progress("reference", 0.5);
    Ok((fit_loaded(vec![loaded], req, progress)?, described))
}

/// The progress fraction of the `"fitting"` stage at which the estimator is done and the scoring
/// pass begins.
pub const SCORING_PROGRESS: f64 = 0.6 + 0.4 * 0.8;

/// Reads several logs of one vehicle, resolves each one's reference and fits one model to all.
pub fn fit_files_with_progress(
    files: &[(&[u8], &str)],
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    if files.is_empty() {
        return Err(Error::invalid("no file to fit"));
    }
    progress("reading", 0.0);
    let mut loaded = Vec::with_capacity(files.len());
    for (i, (bytes, name)) in files.iter().enumerate() {
        loaded.push(load_log(bytes, name, req)?);
        progress("reference", 0.5 * (i + 1) as f64 / files.len() as f64);
    }
    fit_loaded(loaded, req, progress)
}

/// Fits logs already read (with [`load_log`] or [`load_log_from`]): one model for all, the
/// readers' warnings carried into the report (located by file when there are several).
pub fn fit_loaded(
    loaded: Vec<Parsed<LoadedLog>>,
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    if loaded.is_empty() {
        return Err(Error::invalid("no file to fit"));
    }
    let several = loaded.len() > 1;
    let mut logs = Vec::with_capacity(loaded.len());
    let mut warnings = Vec::new();
    for Parsed { value, warnings: w } in loaded {
        for mut w in w {
            if several {
                let name = &value.file_name;
                w.location = Some(match w.location.take() {
                    Some(l) => format!("{name}: {l}"),
                    None => name.to_string(),
                });
            }
            warnings.push(w);
        }
        logs.push(value);
    }
    progress("fitting", 0.6);
    let (mut report, series_by_input) = fit_logs(
        &logs,
        &req.fit,
        req.plot_buckets.unwrap_or(1500),
        &mut |f| progress("fitting", 0.6 + 0.4 * f),
    )?;
    let mut all: Vec<String> = warnings.iter().map(|w| w.to_string()).collect();
    all.append(&mut report.warnings);
    report.warnings = all;
    let mut all: Vec<DiagnosticJson> = warnings.iter().map(DiagnosticJson::from).collect();
    all.append(&mut report.diagnostics);
    report.diagnostics = all;
    progress("done", 1.0);
    Ok(FitOutcome {
        report,
        series: series_by_input[0].clone(),
        series_by_input,
        warnings,
    })
}

/// The compensated data of a file under a saved model.
#[derive(Debug, Clone, Serialize)]
pub struct ApplyOutcome {
    /// CSV text: the input's columns (for delimited input) or the log's canonical columns,
    /// followed by the compensated body vector, the compensated NED vector and its magnitude.
    pub csv: String,
    pub file_name: String,
    /// Before/after scores when a reference could be resolved for the file.
    pub metrics: Option<BeforeAfter>,
    pub warnings: Vec<Warning>,
}

/// The columns [`apply_bytes`] adds, in order.
pub const COMPENSATED_COLUMNS: [&str; 7] = [
    "comp_x_nt",
    "comp_y_nt",
    "comp_z_nt",
    "comp_n_nt",
    "comp_e_nt",
    "comp_d_nt",
    "comp_f_nt",
];

/// Applies a saved model (report JSON) to a file.
pub fn apply_bytes(
    bytes: &[u8],
    file_name: &str,
    model_json: &str,
    req: &FitRequest,
) -> Result<ApplyOutcome> {
    let model = report::model_from_json(model_json)?;
    let Parsed {
        value: log,
        mut warnings,
    } = log::read_log(bytes, file_name, &req.read)?;
    let bound = model.bind(&log)?;
    let field = match reference::resolve(&log, &req.reference) {
        Ok(Parsed {
            value: (field, _),
            warnings: w,
        }) => {
            warnings.extend(w);
            Some(field)
        }
        Err(e) => {
            warnings.push(Warning::info(
                "apply_no_scores",
                format!("no before/after scores: {}", e.message),
            ));
            None
        }
    };
    let metrics = field
        .as_ref()
        .map(|field| before_after(&bound, |k| field.at(k)));
    let csv = compensated_csv(bytes, &bound, &req.read, field.as_ref());
    let stem = file_name
        .rsplit_once('.')
        .map(|(s, _)| s)
        .unwrap_or(file_name);
    Ok(ApplyOutcome {
        csv,
        file_name: format!("{stem}-compensated.csv"),
        metrics,
        warnings,
    })
}

/// Writes the compensated columns after the input's own columns. For delimited text the header
/// and separator are the reader's own (the same dialect sniffing, comment rules and line
/// numbering), so every output row is the input row it came from plus seven fields. A binary
/// log has no columns of its own: it gets the log's time, UTC, position, reference field and
/// regressors ([`log_columns`]) before the compensated ones.
fn compensated_csv(
    bytes: &[u8],
    bound: &crate::model::BoundModel<'_>,
    read: &ReadOptions,
    field: Option<&reference::ReferenceField>,
) -> String {
    let log = bound.log;
    let mut out = String::with_capacity(log.len() * 200);
    let mut scratch = Vec::new();
    let mut comp = |out: &mut String, k: usize, sep: char, decimal_comma: bool| {
        // A sample whose lagged attitude falls outside the log keeps its body-frame value and
        // gets no NED value.
        let b = bound.body(k, &mut scratch);
        let n = bound
            .attitude(k)
            .map(|q| q * b)
            .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        for v in [b.x, b.y, b.z, n.x, n.y, n.z, b.norm()] {
            out.push(sep);
            if decimal_comma {
                out.push_str(&v.to_string().replace('.', ","));
            } else {
                let _ = write!(out, "{v}");
            }
        }
    };
    let dialect = log
        .source_rows
        .as_ref()
        .and_then(|_| log::delimited::sniff(bytes, read).ok())
        .map(|p| p.value);
    if let (Some(rows), Some(dialect)) = (&log.source_rows, dialect) {
        let sep = match dialect.delimiter {
            log::delimited::Delimiter::Byte(b) => b as char,
            log::delimited::Delimiter::Whitespace => ' ',
        };
        let lines: Vec<&[u8]> = log::delimited::lines(bytes).collect();
        let header = match dialect.header_line.and_then(|i| lines.get(i)) {
            Some(line) => String::from_utf8_lossy(line).into_owned(),
            None => dialect.names.join(&sep.to_string()),
        };
        out.push_str(&header);
        for name in COMPENSATED_COLUMNS {
            out.push(sep);
            out.push_str(name);
        }
        out.push('\n');
        for (k, &row) in rows.iter().enumerate() {
            if let Some(line) = lines.get(row) {
                out.push_str(&String::from_utf8_lossy(line));
            }
            comp(&mut out, k, sep, dialect.decimal_comma);
            out.push('\n');
        }
        return out;
    }
    let (names, values) = log_columns(log, field);
    out.push_str(&names.join(","));
    for name in COMPENSATED_COLUMNS {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    let mut row = Vec::with_capacity(names.len());
    for k in 0..log.len() {
        row.clear();
        values(k, &mut row);
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            let _ = write!(out, "{v}");
        }
        comp(&mut out, k, ',', false);
        out.push('\n');
    }
    out
}

/// The columns of a log that has none of its own (a binary log), for the compensated CSV: time,
/// UTC (Unix seconds), position (degrees, metres), the raw field and attitude, the reference
/// field (NED, nT) when one was resolved, and each regressor under its own name. Returns the
/// names and a function that writes sample `k`'s values.
fn log_columns<'a>(
    log: &'a log::Log,
    field: Option<&'a reference::ReferenceField>,
) -> (Vec<String>, impl Fn(usize, &mut Vec<f64>) + 'a) {
    let mut names: Vec<String> = vec!["time_s".into()];
    if log.utc_unix_s.is_some() {
        names.push("utc_unix_s".into());
    }
    if log.position.is_some() {
        names.extend(["lat_deg", "lon_deg", "height_m"].map(String::from));
    }
    names.extend(["mag_x_nt", "mag_y_nt", "mag_z_nt", "qw", "qx", "qy", "qz"].map(String::from));
    if field.is_some() {
        names.extend(["ref_n_nt", "ref_e_nt", "ref_d_nt"].map(String::from));
    }
    names.extend(log.regressors.iter().map(|r| r.name.clone()));
    let values = move |k: usize, row: &mut Vec<f64>| {
        row.push(log.time_s[k]);
        if let Some(utc) = &log.utc_unix_s {
            row.push(utc[k]);
        }
        if let Some(position) = &log.position {
            let p = &position[k];
            row.extend([p.lat_rad.to_degrees(), p.lon_rad.to_degrees(), p.height_m]);
        }
        let m = &log.mag_body_nt[k];
        let q = &log.q_ned_from_body[k];
        row.extend([m.x, m.y, m.z, q.w, q.i, q.j, q.k]);
        if let Some(field) = field {
            let r = field.at(k);
            row.extend([r.x, r.y, r.z]);
        }
        row.extend(log.regressors.iter().map(|r| r.values[k]));
    };
    (names, values)
}

/// A request for the IGRF-14 field at one place and time.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IgrfRequest {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    /// ISO 8601 UTC or a decimal year.
    pub time: String,
}

/// Evaluates IGRF-14 at one place and time, in the units people read (the CLI's `igrf --json`).
pub fn igrf(req: &IgrfRequest) -> Result<crate::igrf::IgrfReport> {
    crate::igrf::igrf_report(req.lat_deg, req.lon_deg, req.height_m, &req.time)
}

/// Describes what a file contains (the readers' inspection) and compares the measured field with
/// the one the site should have (IGRF-14, see [`crate::inspect_igrf`]).
pub fn inspect(
    bytes: &[u8],
    file_name: &str,
    read: &ReadOptions,
) -> Result<Parsed<log::Inspection>> {
    let mut parsed = log::inspect(bytes, file_name, read)?;
    crate::inspect_igrf::compare(&mut parsed.value);
    Ok(parsed)
}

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

/// The whole log, decimated for the page's time plot and window brush, before any fit.
#[derive(Debug, Clone, Serialize)]
pub struct Preview {
    pub samples: usize,
    pub decimated: bool,
    pub time_s: Vec<f64>,
    /// Raw magnetometer, body x, y, z, nT.
    pub mag_body_nt: [Vec<f64>; 3],
    /// `|H_o|`, nT.
    pub intensity_nt: Vec<f64>,
    /// Aerospace angles of the attitude, degrees.
    pub roll_deg: Vec<f64>,
    pub pitch_deg: Vec<f64>,
    pub yaw_deg: Vec<f64>,
    /// Height above the ellipsoid, m, when the log has a position: to find take-off and landing.
    pub height_m: Option<Vec<f64>>,
    /// What the vehicle's power was doing: the throttle regressor, else the battery current,
    /// when the log has one.
    pub activity: Option<PreviewTrace>,
}

/// One named trace of the preview.
#[derive(Debug, Clone, Serialize)]
pub struct PreviewTrace {
    pub name: String,
    pub values: Vec<f64>,
}

/// Reads a file ignoring any time window or ranges and decimates it for plotting (`buckets` min/max pairs).
pub fn preview(
    bytes: &[u8],
    file_name: &str,
    read: &ReadOptions,
    buckets: usize,
) -> Result<Parsed<Preview>> {
    let mut read = read.clone();
    read.window_s = None;
    read.ranges_s.clear();
    let Parsed {
        value: log,
        warnings,
    } = log::read_log(bytes, file_name, &read)?;
    let activity = ["throttle", "battery_current"]
        .iter()
        .find_map(|stem| log.regressors.iter().find(|r| r.name.starts_with(stem)));
    let (time_s, cols, decimated) =
        series::decimate(&log.time_s, log.len(), buckets.max(16), |k| {
            let m = log.mag_body_nt[k];
            let (r, p, y) = crate::attitude::aerospace_from_q(&log.q_ned_from_body[k]);
            [
                m.x,
                m.y,
                m.z,
                m.norm(),
                r.to_degrees(),
                p.to_degrees(),
                y.to_degrees(),
                log.position.as_ref().map_or(0.0, |p| p[k].height_m),
                activity.map_or(0.0, |a| a.values[k]),
            ]
        });
    let mut it = cols.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let mag_body_nt = [next(), next(), next()];
    let intensity_nt = next();
    let (roll_deg, pitch_deg, yaw_deg) = (next(), next(), next());
    let (height, activity_values) = (next(), next());
    Ok(Parsed {
        value: Preview {
            samples: log.len(),
            decimated,
            time_s,
            mag_body_nt,
            intensity_nt,
            roll_deg,
            pitch_deg,
            yaw_deg,
            height_m: log.position.as_ref().map(|_| height),
            activity: activity.map(|a| PreviewTrace {
                name: a.name.clone(),
                values: activity_values,
            }),
        },
        warnings,
    })
}
