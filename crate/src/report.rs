//! The report: everything a fit produced, as a stable JSON document.
//!
//! The CLI writes it with `--out`, the page downloads it, and `apply` reads a model back from it.
//! The schema is identified by [`SCHEMA`]; fields are only ever added, never renamed. Matrices are
//! row-major nested arrays (`a_sm[row][column]`); vectors are body-frame `[x, y, z]` unless the
//! name says otherwise; every field quantity is in nT and every angle in degrees (the JSON is an
//! edge of the crate, so it uses the units people read). A value that is not finite (for example
//! an infinite condition number) is written as `null`.

use crate::decompose::{Decomposition, ASSUMPTION};
use crate::ellipsoid::{BaselineScores, Ellipsoid};
use crate::error::{Error, Result, Warning};
use crate::estimate::{self, Candidate, Estimate, Segment};
use crate::firmware::verdict::Verdict;
use crate::fit::Excitation;
use crate::metrics::{Metrics, Scores};
use crate::model::{mat3, matrix_from, vec3, Mat3};
use crate::model::{Model, ModelJson, Rung};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The schema identifier written into every report. `/2` added the model family (`model`,
/// `candidates`, `excluded_segments`, `validation`, `heading`, `robust`, `inputs`); every field
/// of `/1` is still there with its meaning, and `apply` reads both.
pub const SCHEMA: &str = "magcomp-report/2";

/// One-sigma standard errors, in the same layout as the parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StdErrorsJson {
    pub a_sm: Mat3,
    pub h_p: [f64; 3],
    pub l: Mat3,
    pub p: [f64; 3],
    /// Per regressor of the model, nT per unit.
    #[serde(default)]
    pub regressors_nt: Vec<[f64; 3]>,
    /// Per input, s (0 when the lag was not estimated).
    #[serde(default)]
    pub time_lags_s: Vec<f64>,
    #[serde(default)]
    pub reference_yaw_deg: f64,
}

/// Residual RMS of the fit, nT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualJson {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub magnitude: f64,
}

/// The excitation measure and the thresholds it was judged by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExcitationJson {
    pub lambda_min: f64,
    pub eigenvalues: [f64; 3],
    pub weakest_direction_body: [f64; 3],
    pub reject_below: f64,
    pub warn_below: f64,
    /// `"good"` or `"weak"` (refused fits produce no report).
    pub verdict: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnglesJson {
    pub alpha0: f64,
    pub beta0: f64,
    pub gamma0: f64,
}

/// The polar split of `A_sm`, always with its assumption.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecompositionJson {
    pub assumption: String,
    pub a_s: Mat3,
    pub a_m: Mat3,
    pub misalignment_deg: AnglesJson,
    pub misalignment_angle_deg: f64,
    pub proper_rotation: bool,
}

impl DecompositionJson {
    pub fn from(d: &Decomposition) -> Self {
        DecompositionJson {
            assumption: ASSUMPTION.to_string(),
            a_s: mat3(&d.a_s),
            a_m: mat3(&d.a_m),
            misalignment_deg: AnglesJson {
                alpha0: d.misalignment_rad[0].to_degrees(),
                beta0: d.misalignment_rad[1].to_degrees(),
                gamma0: d.misalignment_rad[2].to_degrees(),
            },
            misalignment_angle_deg: d.misalignment_angle_rad.to_degrees(),
            proper_rotation: d.proper,
        }
    }
}

/// The scalar ellipsoid baseline on the same samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineJson {
    pub method: String,
    /// `null` when the baseline could not be fitted; then `error` says why.
    pub centre_nt: Option<[f64; 3]>,
    pub soft_iron: Option<Mat3>,
    pub f_nt: Option<f64>,
    pub residual_rms_magnitude_nt: Option<f64>,
    /// The ellipsoid correction scored against the reference (magnitude right, vector rotated).
    pub metrics: Option<Metrics>,
    /// The ellipsoid followed by the best rotation against the reference (the two-step idea).
    pub rotated_metrics: Option<Metrics>,
    pub rotation_angle_deg: Option<f64>,
    /// Both metrics are over every `scored_every`-th sample of the first input (1: every
    /// sample; a long log's on an even subsample, see `scoring::BASELINE_SAMPLES`).
    #[serde(default)]
    pub scored_every: Option<usize>,
    pub error: Option<String>,
}

impl BaselineJson {
    pub fn from(result: &Result<(Ellipsoid, BaselineScores)>) -> Self {
        let method = "ellipsoid fit (hard + symmetric soft iron), magnitude only".to_string();
        match result {
            Ok((e, s)) => BaselineJson {
                method,
                centre_nt: Some(vec3(&e.centre_nt)),
                soft_iron: Some(mat3(&e.soft_iron)),
                f_nt: Some(e.f_nt),
                residual_rms_magnitude_nt: Some(e.residual_rms_magnitude_nt),
                metrics: Some(s.ellipsoid),
                rotated_metrics: s.ellipsoid_rotated,
                rotation_angle_deg: s.rotation_angle_rad.map(f64::to_degrees),
                scored_every: Some(s.scored_every),
                error: None,
            },
            Err(err) => BaselineJson {
                method,
                centre_nt: None,
                soft_iron: None,
                f_nt: None,
                residual_rms_magnitude_nt: None,
                metrics: None,
                rotated_metrics: None,
                rotation_angle_deg: None,
                scored_every: None,
                error: Some(err.message.clone()),
            },
        }
    }
}

/// Scores against the reference on the fitted samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsJson {
    /// The raw magnetometer.
    pub before: Metrics,
    /// The vector compensation.
    pub after: Metrics,
    /// The ellipsoid baseline, when it could be fitted.
    pub baseline: Option<Metrics>,
}

/// What was read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputJson {
    pub file_name: String,
    pub samples: usize,
    /// First and last sample time on the log's clock, s.
    pub time_span_s: Option<[f64; 2]>,
    pub provenance: Vec<String>,
}

/// The settings the fit ran with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptionsJson {
    pub attitude_sigma_deg: f64,
    /// `auto` or the forced rung.
    #[serde(default)]
    pub model: String,
    /// `auto`, `none` or the named regressors.
    #[serde(default)]
    pub regressors: Vec<String>,
    /// `auto` or the fixed lag in seconds.
    #[serde(default)]
    pub time_lag: String,
    /// `off`, `auto` or the fixed rotation in degrees.
    #[serde(default)]
    pub reference_yaw: String,
    #[serde(default)]
    pub robust: bool,
}

/// Root-mean-square scores of one model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoresJson {
    pub vector_rms_nt: f64,
    pub magnitude_rms_nt: f64,
    pub heading_rms_deg: Option<f64>,
    pub samples: usize,
}

impl From<&Scores> for ScoresJson {
    fn from(s: &Scores) -> Self {
        ScoresJson {
            vector_rms_nt: s.vector_rms_nt,
            magnitude_rms_nt: s.magnitude_rms_nt,
            heading_rms_deg: s.heading_rms_deg,
            samples: s.samples,
        }
    }
}

/// One candidate of the ladder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateJson {
    pub id: String,
    pub kind: Rung,
    pub regressors: Vec<String>,
    /// Whether the lag was estimated.
    pub time_lag: bool,
    /// Whether the reference rotation was estimated.
    pub reference_yaw: bool,
    pub unknowns: usize,
    /// The fitted model, when it could be solved (also for candidates not determined).
    pub model: Option<ModelJson>,
    pub time_lags_s: Vec<f64>,
    /// In-sample scores.
    pub fit: Option<ScoresJson>,
    /// Cross-validated scores.
    pub validation: Option<ScoresJson>,
    /// `chosen`, `determined`, `not_validated` or `not_determined`.
    pub verdict: String,
    pub reason: String,
}

impl CandidateJson {
    pub fn from(c: &Candidate) -> Self {
        CandidateJson {
            id: c.id.clone(),
            kind: c.rung,
            regressors: c.regressors.clone(),
            time_lag: c.lag,
            reference_yaw: c.yaw,
            unknowns: c.unknowns,
            model: c.model.as_ref().map(ModelJson::from_model),
            time_lags_s: c.time_lags_s.clone(),
            fit: c.fit.as_ref().map(ScoresJson::from),
            validation: c.validation.as_ref().map(ScoresJson::from),
            verdict: match c.verdict {
                estimate::Verdict::Chosen => "chosen",
                estimate::Verdict::Determined => "determined",
                estimate::Verdict::NotValidated => "not_validated",
                estimate::Verdict::NotDetermined => "not_determined",
            }
            .into(),
            reason: c.reason.clone(),
        }
    }
}

/// A run of samples the robust fit excluded, on the log's time axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentJson {
    /// Index into `inputs`.
    pub input: usize,
    pub start_s: f64,
    pub end_s: f64,
    pub samples: usize,
    pub median_residual_nt: f64,
    pub reason: String,
}

impl From<&Segment> for SegmentJson {
    fn from(s: &Segment) -> Self {
        SegmentJson {
            input: s.input,
            start_s: s.start_s,
            end_s: s.end_s,
            samples: s.samples,
            median_residual_nt: s.median_residual_nt,
            reason: s.reason.clone(),
        }
    }
}

/// How the model was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationJson {
    pub method: String,
    pub blocks: usize,
    pub margin: f64,
    pub rule: String,
    /// The raw magnetometer on the scored samples.
    pub raw: ScoresJson,
    /// The chosen model, cross-validated.
    pub chosen: Option<ScoresJson>,
    /// Logs longer than this are scored (magnitude, heading) on an even subsample.
    pub metric_samples: usize,
}

/// Heading error of the horizontal field against the reference's declination, degrees RMS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeadingJson {
    pub before_rms_deg: f64,
    pub after_rms_deg: f64,
    pub after_validated_rms_deg: Option<f64>,
}

/// What the robust weighting did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobustJson {
    pub enabled: bool,
    pub method: String,
    pub scale_nt: Option<f64>,
    pub threshold_nt: Option<f64>,
    pub rejected_samples: usize,
    pub iterations: usize,
}

/// How many times the fit went over the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PassesJson {
    /// Passes over every sample: one per estimator configuration, one scoring pass per input.
    pub over_all_samples: usize,
    /// Passes over bounded subsamples (lag and rotation scans, iterations, robust scale,
    /// candidate scores); their cost does not grow with the log.
    pub over_subsamples: usize,
}

/// One input log of the fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputRecord {
    pub file_name: String,
    pub samples: usize,
    pub time_span_s: Option<[f64; 2]>,
    pub provenance: Vec<String>,
    /// The chosen model's lag for this input, s.
    pub time_lag_s: f64,
    /// The reference field used for this input.
    pub reference: serde_json::Value,
    /// The calibration the log was recorded with, as the reader found and undid it.
    pub onboard_calibration: Option<serde_json::Value>,
    /// The regressors the log carries.
    pub regressors: Vec<String>,
    /// With several logs: this log fitted alone against the joint model on it
    /// (`pipeline::joint`); `null` for a single log.
    #[serde(default)]
    pub solo: Option<SoloJson>,
    /// The model as the fit applies it to this input: the shared model with this input's own
    /// lag (what `magcomp apply` and the page's compensated CSV of this log use).
    #[serde(default)]
    pub model: Option<ModelJson>,
    /// The sanity verdict on this input's measured field against its reference
    /// ([`crate::sanity`]: unit, inclination gap, field ratio).
    #[serde(default)]
    pub sanity: Option<crate::sanity::Sanity>,
    /// Where the command line read this log (absolute), so that `magcomp export` finds it again
    /// to measure the file; `null` in the page's reports, which have no paths.
    #[serde(default)]
    pub path: Option<String>,
}

/// One log of a joint fit fitted alone, both models scored on all of its samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SoloJson {
    /// The log's own fit.
    pub vector_rms_nt: f64,
    pub heading_rms_deg: f64,
    /// The joint model on this log.
    pub joint_vector_rms_nt: f64,
    pub joint_heading_rms_deg: f64,
    /// How much worse the joint model may be and still agree (validation noise).
    pub vector_noise_nt: f64,
    pub heading_noise_deg: f64,
    /// Whether the joint model is worse beyond the noise (`joint_fit_log_disagrees`).
    pub disagrees: bool,
}

/// One warning of the report: `code` (stable, snake_case) is what a reader branches on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticJson {
    pub code: String,
    /// `"info"`, `"caution"` or `"fault"`.
    pub kind: String,
    pub message: String,
    pub location: Option<String>,
    pub values: std::collections::BTreeMap<String, serde_json::Value>,
}

impl From<&Warning> for DiagnosticJson {
    fn from(w: &Warning) -> Self {
        DiagnosticJson {
            code: w.code.to_string(),
            kind: w.kind.as_str().to_string(),
            message: w.message.clone(),
            location: w.location.clone(),
            values: w.values.clone(),
        }
    }
}

/// One input as one compass's fit saw it: the magnetometer's provenance and the calibration the
/// log was recorded with for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompassInputJson {
    pub file_name: String,
    pub provenance: Vec<String>,
    pub onboard_calibration: Option<serde_json::Value>,
    /// This compass's lag for this input, s.
    pub time_lag_s: f64,
}

/// One fitted magnetometer: its own model, scores and verdict (`report.compasses[k]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompassJson {
    /// What `--mag-instance` takes to choose it again (`MAG:1`, `MAG2`, `vehicle_magnetometer:0`);
    /// empty when the log has a single magnetometer and none was named.
    pub mag_instance: String,
    /// The compass in words, e.g. `compass 2 (MAG:1, COMPASS_*2)`.
    pub label: String,
    pub model: ModelJson,
    pub verdict: Option<Verdict>,
    pub metrics: MetricsJson,
    /// As the report's `calibration_scores`, for this compass.
    pub calibration_scores: serde_json::Value,
    pub heading: HeadingJson,
    /// The chosen model, cross-validated.
    pub validation: Option<ScoresJson>,
    pub samples_used: usize,
    pub excluded_segments: Vec<SegmentJson>,
    pub inputs: Vec<CompassInputJson>,
    /// This compass's own fit warnings (the report's `diagnostics` are the first compass's).
    pub diagnostics: Vec<DiagnosticJson>,
}

impl CompassJson {
    /// The compass entry of a one-compass report.
    pub fn of(report: &Report, mag_instance: &str, label: &str) -> CompassJson {
        CompassJson {
            mag_instance: mag_instance.to_string(),
            label: label.to_string(),
            model: report.model.clone(),
            verdict: report.verdict.clone(),
            metrics: report.metrics.clone(),
            calibration_scores: report.calibration_scores.clone(),
            heading: report.heading.clone(),
            validation: report.validation.chosen,
            samples_used: report.samples_used,
            excluded_segments: report.excluded_segments.clone(),
            inputs: report
                .inputs
                .iter()
                .map(|i| CompassInputJson {
                    file_name: i.file_name.clone(),
                    provenance: i.provenance.clone(),
                    onboard_calibration: i.onboard_calibration.clone(),
                    time_lag_s: i.time_lag_s,
                })
                .collect(),
            diagnostics: report.diagnostics.clone(),
        }
    }
}

/// One scalar magnetometer's Tolles–Lawson model and figures (`report.tolles_lawson[i]`), the
/// scalar half of the report's model set (see [`crate::survey`]): `apply` rebuilds
/// [`crate::survey::TollesLawson`] from `terms`, `coefficients` and the filter settings, and the
/// cosines from `vector` (with `vector_model` when `cosine_source` is `compensated_fluxgate`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TollesLawsonJson {
    /// The scalar magnetometer as named (`mag_4_uc`), and the column it matched.
    pub scalar: String,
    pub column: String,
    /// The fluxgate stem the direction cosines come from (`flux_b`).
    pub vector: String,
    /// `fluxgate`, `compensated_fluxgate` or `attitude`, and why it was used.
    pub cosine_source: String,
    pub cosine_source_chosen_by: String,
    /// The fluxgate's vector model, when the cosines are its compensated field.
    pub vector_model: Option<ModelJson>,
    /// Term names in column order (`u_x`, `induced_xy`, `eddy_zx`, …).
    pub terms: Vec<String>,
    /// nT per unit of each term's column (see `crate::survey::tl`).
    pub coefficients: Vec<f64>,
    pub lambda: f64,
    /// `given` or `validation`; λ is on standardised columns when chosen by validation.
    pub lambda_chosen_by: String,
    pub lambda_standardised: bool,
    /// Band-pass edges, Hz; `null`: no filter.
    pub band_hz: Option<[f64; 2]>,
    pub poles: usize,
    pub rate_hz: f64,
    /// Samples trimmed at each end of each filtered segment.
    pub trim: usize,
    pub calibration: TlCalibrationJson,
    pub manoeuvres: Vec<ManoeuvreJson>,
    pub before: TlFiguresJson,
    pub after: TlFiguresJson,
    pub improvement_ratio: Option<f64>,
    /// What the per-line figures are measured against: a total-field column, or `none`.
    pub per_line_truth: String,
    /// The diurnal column the diurnal-corrected figures and `apply`'s `<scalar>_dc_nt` subtract
    /// (`DIURNAL`/`diurnal`); `null` when the file has none.
    #[serde(default)]
    pub diurnal_column: Option<String>,
    pub per_line: Vec<TlLineJson>,
    /// `use`, `review` or `do_not_use`, with the reasons in sentences.
    pub grade: String,
    pub grade_reasons: Vec<String>,
}

/// The samples a Tolles–Lawson model was fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TlCalibrationJson {
    pub lines: Option<Vec<f64>>,
    pub windows_s: Option<Vec<[f64; 2]>>,
    /// The contiguous runs fitted, `[t0, t1]` s.
    pub segments_s: Vec<[f64; 2]>,
    /// Samples in the regression (after trimming).
    pub samples: usize,
}

/// One manoeuvre of a calibration box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManoeuvreJson {
    /// `roll`, `pitch` or `yaw`.
    pub axis: String,
    pub heading_deg: f64,
    pub start_s: f64,
    pub end_s: f64,
    pub swing_deg: f64,
}

/// Figures of one scalar magnetometer over the calibration data, nT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TlFiguresJson {
    /// Sum of the peak-to-peak band-passed signal over the manoeuvres (`null`: none found).
    pub fom_nt: Option<f64>,
    /// Fourth-difference noise.
    pub noise_nt: Option<f64>,
    /// Standard deviation of the band-passed signal.
    pub std_nt: Option<f64>,
}

/// One survey line's spread about its mean, nT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TlLineJson {
    pub line: f64,
    pub samples: usize,
    pub std_before_nt: Option<f64>,
    pub std_after_nt: Option<f64>,
    /// The diurnal-corrected compensated reading's spread about the line mean, against the
    /// truth without its diurnal (`crate::survey::calibrate`); `null` without a diurnal.
    #[serde(default)]
    pub std_after_dc_nt: Option<f64>,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub schema: String,
    pub magcomp_version: String,
    /// The chosen model's effective `A_sm` (identity for `offsets`) of
    /// `H_o = A_sm C_bn H_n + H_p + Σ K_j r_j`.
    pub a_sm: Mat3,
    /// Hard-iron field, body frame, nT.
    pub h_p: [f64; 3],
    /// `L = A_sm⁻¹`.
    pub l: Mat3,
    /// `P = L H_p`, nT.
    pub p: [f64; 3],
    /// The whole chosen model (rung, regressors, lag, reference rotation): what `apply` uses.
    pub model: ModelJson,
    pub std_errors: Option<StdErrorsJson>,
    pub residual_rms_nt: ResidualJson,
    pub condition_number: Option<f64>,
    pub excitation: ExcitationJson,
    pub samples_used: usize,
    pub samples_skipped: usize,
    /// Every warning as text, `location: message` (kept for readers of `diagnostics`' age).
    pub warnings: Vec<String>,
    /// The same warnings with their stable code, kind and cited values, in the same order.
    #[serde(default)]
    pub diagnostics: Vec<DiagnosticJson>,
    pub decomposition: Option<DecompositionJson>,
    pub baseline: BaselineJson,
    pub metrics: MetricsJson,
    /// The ladder: every candidate with its parameters, scores, verdict and reason.
    pub candidates: Vec<CandidateJson>,
    pub excluded_segments: Vec<SegmentJson>,
    /// All excluded segments, of which `excluded_segments` lists the longest.
    pub excluded_segments_total: usize,
    pub validation: ValidationJson,
    pub heading: HeadingJson,
    pub robust: RobustJson,
    /// Passes over the data (absent in reports before this field).
    #[serde(default)]
    pub passes: Option<PassesJson>,
    /// Which reference field was used (for the first input) and how to reproduce it.
    pub reference: serde_json::Value,
    /// The first input.
    pub input: InputJson,
    /// Every input (several logs of one vehicle share one model).
    pub inputs: Vec<InputRecord>,
    /// The first input scored three ways on the same samples, with the same metrics: `raw`, the
    /// calibration the log was recorded with (`existing`, when the reader found one) and the
    /// fitted `model`; each {`kind`, `label`, `vector_rms_nt`, `magnitude_rms_nt`,
    /// `heading_rms_deg`, `samples`}. `magcomp export` adds the firmware form.
    #[serde(default)]
    pub calibration_scores: serde_json::Value,
    pub options: OptionsJson,
    /// The verdict on the file a pilot would load for the fitted magnetometer
    /// (`crate::firmware::verdict`): `{grade, reasons, flown, loadable, firmware, samples}`;
    /// `null` when it was not judged.
    #[serde(default)]
    pub verdict: Option<Verdict>,
    /// Every fitted magnetometer, each with its own model and verdict; the first is the one the
    /// top-level fields describe (one entry for a single-compass fit).
    #[serde(default)]
    pub compasses: Vec<CompassJson>,
    /// One Tolles–Lawson model per scalar magnetometer of a survey fit (empty otherwise), the
    /// scalar half of the report's model set (`crate::pipeline::survey`).
    #[serde(default)]
    pub tolles_lawson: Vec<TollesLawsonJson>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl Report {
    /// The parameter part of a report from an estimate.
    pub fn parameters(e: &Estimate) -> (Mat3, [f64; 3], Mat3, [f64; 3], Option<StdErrorsJson>) {
        let m = &e.model;
        let se = &e.errors;
        let se = StdErrorsJson {
            a_sm: mat3(&se.a_sm),
            h_p: vec3(&se.h_p_nt),
            l: mat3(&se.l),
            p: vec3(&se.p_nt),
            regressors_nt: se.regressors_nt.iter().map(vec3).collect(),
            time_lags_s: se.time_lag_s.clone(),
            reference_yaw_deg: se.reference_yaw_rad.to_degrees(),
        };
        (
            mat3(&m.a_sm),
            vec3(&m.h_p_nt),
            mat3(&m.l),
            vec3(&m.p_nt()),
            Some(se),
        )
    }

    /// The excitation section.
    pub fn excitation(e: &Excitation) -> ExcitationJson {
        ExcitationJson {
            lambda_min: e.lambda_min,
            eigenvalues: e.eigenvalues,
            weakest_direction_body: vec3(&e.weakest_direction_body),
            reject_below: e.reject_below,
            warn_below: e.warn_below,
            verdict: if e.lambda_min < e.reject_below {
                "insufficient for the full model"
            } else if e.lambda_min < e.warn_below {
                "weak"
            } else {
                "good"
            }
            .into(),
        }
    }

    pub fn condition(c: f64) -> Option<f64> {
        finite(c)
    }
}

/// The model part of a report, as read back by `apply`: the whole `model` when present
/// (schema `/2`), else `a_sm` and `h_p` (schema `/1`, or a hand-written
/// `{"a_sm": [[…]], "h_p": […]}`), which is the full rung without regressors or lag.
#[derive(Debug, Clone, Deserialize)]
struct ModelFile {
    model: Option<ModelJson>,
    a_sm: Option<Mat3>,
    h_p: Option<[f64; 3]>,
}

/// Reads the compensation model from a report JSON (or any JSON with `a_sm` and `h_p`).
pub fn model_from_json(json: &str) -> Result<Model> {
    let file: ModelFile = serde_json::from_str(json).map_err(|e| {
        Error::invalid(format!(
            "the model file is not a magcomp report: {e}; it needs \"model\" or \"a_sm\" (3×3 row-major) and \"h_p\" (3 values, nT), as written by `magcomp fit --out`"
        ))
    })?;
    if let Some(m) = file.model {
        return m.to_model();
    }
    match (file.a_sm, file.h_p) {
        (Some(a_sm), Some(h_p)) => Model::affine(Rung::Full, matrix_from(&a_sm), Vector3::from(h_p)),
        _ => Err(Error::invalid(
            "the model file is not a magcomp report: it needs \"model\" or \"a_sm\" (3×3 row-major) and \"h_p\" (3 values, nT), as written by `magcomp fit --out`",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_round_trips_through_minimal_json() {
        let model = model_from_json(r#"{"a_sm": [[1.05, 0, 0], [0, 0.97, 0], [0, 0, 1.08]], "h_p": [2000, -1500, 3000], "other": 1}"#).unwrap();
        assert!((model.l[(0, 0)] - 1.0 / 1.05).abs() < 1e-15);
        assert!((model.p_nt().x - 2000.0 / 1.05).abs() < 1e-9);
        let v2 = model_from_json(r#"{"a_sm": [[9, 0, 0], [0, 9, 0], [0, 0, 9]], "h_p": [0, 0, 0], "model": {"kind": "offsets", "a_sm": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "h_p": [1, 2, 3], "regressors": [{"name": "throttle", "unit": "1", "coefficients_nt": [5, 0, 0]}], "time_lag_s": 0.02}}"#).unwrap();
        assert_eq!(
            (v2.rung, v2.time_lag_s, v2.regressors.len()),
            (Rung::Offsets, 0.02, 1)
        );
        let err = model_from_json(r#"{"a_sm": [[1, 0], [0, 1]]}"#).unwrap_err();
        assert!(
            err.message.contains("not a magcomp report"),
            "{}",
            err.message
        );
        let err =
            model_from_json(r#"{"a_sm": [[0,0,0],[0,0,0],[0,0,0]], "h_p": [0,0,0]}"#).unwrap_err();
        assert!(err.message.contains("singular"));
    }
}
