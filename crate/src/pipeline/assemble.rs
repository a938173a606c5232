//! The report of a fit: the estimate, the scoring pass and the inputs assembled into
//! [`Report`], with the checks on the result that become warnings (a large misalignment; a raw
//! inclination that does not match the reference's comes from each input's sanity verdict,
//! [`super::inputs`]).

use super::inputs::model_for_input;
use super::{FitSettings, LoadedLog};
use crate::compensate::BeforeAfter;
use crate::decompose;
use crate::ellipsoid;
use crate::error::{Error, Result, Warning};
use crate::estimate::{self, Estimate};
use crate::model::ModelJson;
use crate::report::{
    self, BaselineJson, CandidateJson, DecompositionJson, DiagnosticJson, HeadingJson, InputJson,
    InputRecord, MetricsJson, OptionsJson, Report, RobustJson, ScoresJson, SegmentJson,
    ValidationJson,
};
use crate::sanity::Sanity;
use crate::scoring;
use nalgebra::Matrix3;

/// A fitted misalignment between magnetometer and attitude axes beyond this, degrees, is a fault
/// warning: a mounting rotation or axis order that does not match the attitude's body frame,
/// rather than the few degrees a careful installation leaves.
pub const MISALIGNMENT_WARNING_DEG: f64 = 10.0;

// Past one screen only by the report's struct literal, one field a line; every field that
// takes work is built by a function below.
pub(super) fn assemble_report(
    logs: &[LoadedLog],
    est: &Estimate,
    settings: &FitSettings,
    options: &estimate::Options,
    inclination: Vec<Warning>,
    sanity: Vec<Sanity>,
    baseline_fit: &Result<(ellipsoid::Ellipsoid, Option<Matrix3<f64>>)>,
    scored: &mut [scoring::Scored],
) -> Result<Report> {
    let first = &logs[0];
    let decomposition = decompose::polar(&est.model.a_sm);
    let mut warnings = est.warnings.clone();
    warnings.extend(misalignment_warning(decomposition.as_ref()));
    warnings.extend(inclination);
    let scores = merged_scores(scored);
    let baseline = ellipsoid_baseline(baseline_fit, &mut scored[0]);
    let (a_sm, h_p, l, p, std_errors) = Report::parameters(est);
    let chosen = &est.candidates[est.chosen];
    let after_m = &scores.after;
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
        validation: validation_json(est),
        heading: HeadingJson {
            before_rms_deg: scores.before.heading_deg.rms,
            after_rms_deg: scores.after.heading_deg.rms,
            after_validated_rms_deg: chosen.validation.and_then(|v| v.heading_rms_deg),
        },
        robust: robust_json(est),
        passes: Some(report::PassesJson {
            over_all_samples: est.passes.0 + logs.len(),
            over_subsamples: est.passes.1,
        }),
        reference: first.record.clone(),
        input: input_json(first),
        inputs: input_records(logs, sanity, est),
        calibration_scores: scored[0]
            .rows
            .take()
            .and_then(|rows| serde_json::to_value(rows).ok())
            .unwrap_or(serde_json::Value::Null),
        options: options_json(settings, options),
        verdict: None,
        compasses: Vec::new(),
        tolles_lawson: Vec::new(),
    })
}

/// A fault when the fitted misalignment exceeds [`MISALIGNMENT_WARNING_DEG`].
fn misalignment_warning(decomposition: Option<&decompose::Decomposition>) -> Option<Warning> {
    let deg = decomposition?.misalignment_angle_rad.to_degrees();
    (deg > MISALIGNMENT_WARNING_DEG).then(|| {
        Warning::fault("misalignment_large", format!(
            "the fitted misalignment between magnetometer and attitude axes is {deg:.1}°: the magnetometer's mounting rotation (or axis order) probably does not match the attitude's body frame; the compensation absorbs it, but check the orientation setting before trusting the raw sensor"
        )).with("misalignment_deg", deg)
    })
}

/// Scores on every input together: the raw data and the chosen model.
fn merged_scores(scored: &[scoring::Scored]) -> BeforeAfter {
    let before: Vec<_> = scored.iter().map(|s| s.before_after.before).collect();
    let after: Vec<_> = scored.iter().map(|s| s.before_after.after).collect();
    BeforeAfter {
        before: crate::metrics::merge(&before),
        after: crate::metrics::merge(&after),
    }
}

/// The ellipsoid baseline, fitted to the first input's raw magnetometer, with its scores (taken
/// from that input's scoring).
fn ellipsoid_baseline(
    baseline_fit: &Result<(ellipsoid::Ellipsoid, Option<Matrix3<f64>>)>,
    first: &mut scoring::Scored,
) -> BaselineJson {
    let baseline_result = match (baseline_fit, first.baseline.take()) {
        (Ok((e, _)), Some(s)) => Ok((e.clone(), s)),
        (Err(e), _) => Err(e.clone()),
        (Ok(_), None) => Err(Error::invalid("the ellipsoid baseline was not scored")),
    };
    BaselineJson::from(&baseline_result)
}

/// The input record of a log: its file, samples, time span and provenance.
fn input_json(l: &LoadedLog) -> InputJson {
    InputJson {
        file_name: l.file_name.clone(),
        samples: l.log.len(),
        time_span_s: l
            .log
            .time_s
            .first()
            .zip(l.log.time_s.last())
            .map(|(a, b)| [*a, *b]),
        provenance: l.log.provenance.clone(),
    }
}

/// One record per input: its file, own lag, reference, onboard calibration, regressors, its
/// model (the shared one with its own lag) and sanity verdict.
fn input_records(logs: &[LoadedLog], sanity: Vec<Sanity>, est: &Estimate) -> Vec<InputRecord> {
    logs.iter()
        .zip(sanity)
        .enumerate()
        .map(|(i, (l, sanity))| InputRecord {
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
            solo: None,
            model: Some(ModelJson::from_model(&model_for_input(est, i))),
            sanity: Some(sanity),
            path: None,
        })
        .collect()
}

/// How the candidates were validated and chosen.
fn validation_json(est: &Estimate) -> ValidationJson {
    let chosen = &est.candidates[est.chosen];
    ValidationJson {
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
    }
}

/// The robust weighting of the fit.
fn robust_json(est: &Estimate) -> RobustJson {
    RobustJson {
        enabled: est.robust.enabled,
        method: est.robust.method.clone(),
        scale_nt: est.robust.scale_nt,
        threshold_nt: est.robust.threshold_nt,
        rejected_samples: est.robust.rejected,
        iterations: est.robust.iterations,
    }
}

/// The fit's options as the report echoes them ("auto"/"off" where not given).
fn options_json(settings: &FitSettings, options: &estimate::Options) -> OptionsJson {
    OptionsJson {
        attitude_sigma_deg: options.fit.attitude_sigma_rad.to_degrees(),
        model: settings.model.clone().unwrap_or_else(|| "auto".into()),
        regressors: settings
            .regressors
            .clone()
            .unwrap_or_else(|| vec!["auto".into()]),
        time_lag: settings.time_lag.clone().unwrap_or_else(|| "auto".into()),
        reference_yaw: settings
            .reference_yaw
            .clone()
            .unwrap_or_else(|| "off".into()),
        robust: options.robust,
    }
}
