//! The export entry point: a report (and optionally its log) in, a parameter file out, with what
//! the firmware cannot hold measured.
//!
//! Steps: read the model and the onboard calibration from the report (or the log); decide the
//! compass ([`Target`]: index, internal/external, orientation in effect, the log's parameters and
//! firmware version); refuse a reflection; project the model ([`super::project`], with the
//! misalignment as a new orientation for an external compass). When the model is not
//! representable and the log is given, fit the firmware form directly on it
//! ([`super::refit`]: the model's rung capped at `symmetric`, each single current/throttle
//! regressor of the model or none, no lag) and keep whichever form (refit or projection) is
//! closest to the reference; measure its loss against the full model ([`super::score::loss`]),
//! score raw / existing / model / firmware rows ([`super::score::score_rows`]) and test the
//! standard orientations ([`super::orientation::check`]); write the file.

use std::collections::BTreeMap;

use super::orientation::{self, OrientationCheck};
use super::params::{ardupilot_suffix, source_index};
use super::refit::{self, Candidate};
use super::score::{self, Loss, ScoreRow};
pub use super::version_from;
use super::{ardupilot, emulate, px4, verdict, FirmwareForm, Param, RegressorKind, Target};
use crate::error::{Error, Parsed, Result, Warning};
use crate::log::{Firmware, Log, OnboardCalibration};
use crate::model::{Model, ModelJson, Rung};
use crate::reference::ReferenceField;
use nalgebra::Matrix3;
use serde::Deserialize;

/// The log the model was fitted on (or another of the same vehicle), with its reference.
#[derive(Clone, Copy)]
pub struct ExportData<'a> {
    pub log: &'a Log,
    pub field: &'a ReferenceField,
}

/// What an export produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportOutput {
    /// A file name for the download, e.g. `flight-ardupilot.param`.
    pub file_name: String,
    /// The file's text.
    pub text: String,
    pub firmware: Firmware,
    /// The compass written, e.g. `compass 1 (COMPASS_)` or `CAL_MAG0_`.
    pub compass: String,
    /// `exact` (the model is representable), `refit` (fitted on the log) or `projection`.
    pub method: String,
    /// The rung of the exported form (`offsets`, `scale` or `symmetric`).
    pub rung: Rung,
    pub regressor: Option<RegressorKind>,
    /// What of the model the firmware cannot hold, in sentences.
    pub not_representable: Vec<String>,
    /// The rotation between the exported output and the model's that is left over, degrees.
    pub residual_rotation_deg: f64,
    /// The exported form against the full model on the log (`None` without the log).
    pub loss: Option<Loss>,
    /// The projection's loss, for comparison, when the refit was exported.
    pub projection_loss: Option<Loss>,
    /// Raw, existing calibration, fitted model and exported form against the reference.
    pub rows: Vec<ScoreRow>,
    pub orientation_check: Option<OrientationCheck>,
    pub params: Vec<Param>,
    /// The firmware version the file is written for, `major.minor` (`None`: unknown, taken as
    /// current).
    pub firmware_version: Option<String>,
    /// How the version and the parameters it has were decided, in words.
    pub version_decided_by: String,
    /// The calibration the vehicle flew with, as the firmware applies it (with the log).
    pub flown: Option<ScoreRow>,
    /// The written file as the firmware loads and applies it, on the same samples (with the log).
    pub loadable: Option<ScoreRow>,
    /// Whether no loadable form beats the flown calibration (keep it).
    pub keep_flown: bool,
    /// The grade of the file and its measured reasons (with several compasses: the first
    /// compass's in the file; each compass's own is in `compasses[k].export.verdict`).
    pub verdict: verdict::Verdict,
    /// The grade of the whole file: the verdict's for one compass, the worst of the compasses in
    /// it for several (a file is as bad as the worst calibration it would load).
    pub file_grade: verdict::Grade,
    /// The compass as `--compass` takes it: ArduPilot 1–3, PX4 slot 0–3.
    pub compass_number: usize,
    /// The file's header lines (without `# `).
    pub header: Vec<String>,
    /// PX4: the vehicle id of the file's first column (`MAV_SYS_ID`, 1 when unknown).
    pub vehicle_id: i64,
    /// A file with several compasses (`super::compasses`): each compass's own export, whether
    /// it is in the file and why; empty for a single-compass export.
    pub compasses: Vec<CompassFile>,
    /// The written file as the firmware emulation loaded it to score it (`loadable`), for the
    /// page's plot of that file (with the log; not part of the JSON).
    #[serde(skip)]
    pub loaded: Option<emulate::Loaded>,
}

/// One compass of a file with several: its own export, whether its parameters are in the file,
/// and why.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CompassFile {
    /// What the readers' `mag_instance` takes to read it (`MAG:1`, `vehicle_magnetometer:0`).
    pub mag_instance: String,
    pub label: String,
    pub included: bool,
    /// Why it is in the file or left out, in words.
    pub why: String,
    /// Its own export (`null` when none could be made; then `why` says why).
    pub export: Option<ExportOutput>,
}

/// Which interference regressor a file may use: any the model and the log allow, or only one
/// kind (or none): with several compasses, the kind of the file's one `COMPASS_MOTCT` or
/// `CAL_MAG_COMP_TYP`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RegressorPolicy {
    Any,
    Only(RegressorKind),
}

impl RegressorPolicy {
    fn allows(self, kind: RegressorKind) -> bool {
        match self {
            RegressorPolicy::Any => true,
            RegressorPolicy::Only(k) => k == kind,
        }
    }
}

#[derive(Deserialize, Default)]
struct OnboardIn {
    firmware: String,
    #[serde(default)]
    source: String,
    #[serde(default)]
    orientation: Option<i64>,
    #[serde(default)]
    parameters: BTreeMap<String, f64>,
    #[serde(default)]
    motor_compensation_removed: bool,
}

#[derive(Deserialize, Default)]
struct InputIn {
    #[serde(default)]
    file_name: String,
    #[serde(default)]
    provenance: Vec<String>,
    #[serde(default)]
    onboard_calibration: Option<OnboardIn>,
}

#[derive(Deserialize)]
struct SegmentIn {
    /// The input the segment belongs to (schema /2); the export's log is the first.
    #[serde(default)]
    input: usize,
    start_s: f64,
    end_s: f64,
}

/// What of a report the export reads besides its model (which it reads through
/// [`crate::report::model_from_json`], i.e. `ModelJson::to_model`).
#[derive(Deserialize)]
struct ReportMeta {
    #[serde(default)]
    input: Option<InputIn>,
    #[serde(default)]
    inputs: Option<Vec<InputIn>>,
    #[serde(default)]
    excluded_segments: Option<Vec<SegmentIn>>,
}

/// One entry of a report's `compasses`, as the export reads it.
#[derive(Deserialize)]
struct CompassIn {
    #[serde(default)]
    mag_instance: String,
    #[serde(default)]
    label: String,
    model: ModelJson,
    #[serde(default)]
    excluded_segments: Vec<SegmentIn>,
    #[serde(default)]
    inputs: Vec<InputIn>,
}

#[derive(Deserialize)]
struct CompassesIn {
    #[serde(default)]
    compasses: Vec<CompassIn>,
}

/// One compass of a report that fitted several (`report.compasses[k]`).
pub struct FittedCompass {
    /// What the readers' `mag_instance` takes to read its data again.
    pub mag_instance: String,
    pub label: String,
    pub fitted: Fitted,
}

/// A span of an input the robust fit excluded, on the log's clock, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Excluded {
    /// The input it belongs to; the export's log is input 0.
    pub input: usize,
    pub start_s: f64,
    pub end_s: f64,
}

impl From<&SegmentIn> for Excluded {
    fn from(s: &SegmentIn) -> Self {
        Excluded {
            input: s.input,
            start_s: s.start_s,
            end_s: s.end_s,
        }
    }
}

impl From<&crate::report::SegmentJson> for Excluded {
    fn from(s: &crate::report::SegmentJson) -> Self {
        Excluded {
            input: s.input,
            start_s: s.start_s,
            end_s: s.end_s,
        }
    }
}

/// What of a fit an export needs: the model, and the first input's name, provenance, logged
/// calibration (when the log itself is not given) and the spans the fit excluded.
pub struct Fitted {
    pub model: Model,
    pub file_name: String,
    pub provenance: Vec<String>,
    onboard: Option<OnboardIn>,
    pub excluded: Vec<Excluded>,
}

impl Fitted {
    /// A fit's model and its first input, as the fit holds them (no JSON); the onboard
    /// calibration is then the log's, given with the data.
    pub fn new(
        model: Model,
        file_name: &str,
        provenance: &[String],
        excluded: Vec<Excluded>,
    ) -> Fitted {
        Fitted {
            model,
            file_name: file_name.to_string(),
            provenance: provenance.to_vec(),
            onboard: None,
            excluded,
        }
    }

    /// Every compass of a report (`compasses`; empty for a report without them), each model
    /// read through `ModelJson::to_model`.
    pub fn compasses_from_json(report_json: &str) -> Result<Vec<FittedCompass>> {
        let c: CompassesIn = serde_json::from_str(report_json).map_err(|e| {
            Error::invalid(format!(
                "the report's compasses cannot be read: {e}; export needs the JSON written by `magcomp fit --out`"
            ))
        })?;
        c.compasses
            .into_iter()
            .map(|c| {
                let first = c.inputs.into_iter().next().unwrap_or_default();
                Ok(FittedCompass {
                    mag_instance: c.mag_instance,
                    label: c.label,
                    fitted: Fitted {
                        model: c.model.to_model()?,
                        file_name: first.file_name,
                        provenance: first.provenance,
                        onboard: first.onboard_calibration,
                        excluded: c.excluded_segments.iter().map(Excluded::from).collect(),
                    },
                })
            })
            .collect()
    }

    /// The fit a report describes (`magcomp fit --out`, or any JSON with `model` or
    /// `a_sm`/`h_p`).
    pub fn from_json(report_json: &str) -> Result<Fitted> {
        let model = crate::report::model_from_json(report_json)?;
        let meta: ReportMeta = serde_json::from_str(report_json).map_err(|e| {
            Error::invalid(format!(
                "the report's inputs cannot be read: {e}; export needs the JSON written by `magcomp fit --out`"
            ))
        })?;
        // Schema /2 keeps the onboard calibration in `inputs[i]`; `input` is the first input.
        let mut input = meta.input.unwrap_or_default();
        if let Some(first) = meta.inputs.unwrap_or_default().into_iter().next() {
            if input.onboard_calibration.is_none() {
                input.onboard_calibration = first.onboard_calibration;
            }
            if input.file_name.is_empty() {
                input.file_name = first.file_name;
            }
            if input.provenance.is_empty() {
                input.provenance = first.provenance;
            }
        }
        Ok(Fitted {
            model,
            file_name: input.file_name,
            provenance: input.provenance,
            onboard: input.onboard_calibration,
            excluded: meta
                .excluded_segments
                .unwrap_or_default()
                .iter()
                .map(Excluded::from)
                .collect(),
        })
    }
}

pub(crate) fn firmware_name(f: Firmware) -> &'static str {
    match f {
        Firmware::ArduPilot => "ArduPilot",
        Firmware::Px4 => "PX4",
    }
}

fn parse_firmware(s: &str) -> Option<Firmware> {
    match s.to_ascii_lowercase().replace(['_', '-', ' '], "").as_str() {
        "ardupilot" => Some(Firmware::ArduPilot),
        "px4" => Some(Firmware::Px4),
        _ => None,
    }
}

fn onboard_from_log(cal: &OnboardCalibration) -> OnboardIn {
    OnboardIn {
        firmware: firmware_name(cal.firmware).into(),
        source: cal.source.clone(),
        orientation: cal.orientation,
        parameters: cal.parameters.clone(),
        motor_compensation_removed: cal.motor_compensation_removed,
    }
}

/// Decides the compass an export writes, from the onboard calibration and the user's choice
/// (`compass`: ArduPilot 1–3, PX4 slot 0–3).
fn target(
    firmware: Firmware,
    compass: Option<usize>,
    onboard: Option<&OnboardIn>,
    version: Option<(u32, u32)>,
    warnings: &mut Vec<Warning>,
) -> Result<Target> {
    let user_index = match (firmware, compass) {
        (Firmware::ArduPilot, Some(0)) | (Firmware::ArduPilot, Some(4..)) => {
            return Err(Error::invalid(
                "ArduPilot compasses are numbered 1 to 3 (--compass 1 writes COMPASS_OFS_X, 2 COMPASS_OFS2_X, 3 COMPASS_OFS3_X)",
            ))
        }
        (Firmware::ArduPilot, Some(n)) => Some(n - 1),
        (Firmware::Px4, Some(n)) if n > 3 => {
            return Err(Error::invalid("PX4 calibration slots are 0 to 3 (CAL_MAG0_ … CAL_MAG3_)"))
        }
        (Firmware::Px4, Some(n)) => Some(n),
        (_, None) => None,
    };
    let cal = onboard.and_then(|o| {
        let f = parse_firmware(&o.firmware)?;
        let cal = OnboardCalibration {
            firmware: f,
            source: o.source.clone(),
            offsets_nt: [0.0; 3],
            matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            scale: 1.0,
            motor_compensation_removed: o.motor_compensation_removed,
            orientation: o.orientation,
            parameters: o.parameters.clone(),
            online_bias_nt: None,
            offsets_in_flight_nt: Vec::new(),
        };
        Some(cal)
    });
    let Some(cal) = cal.filter(|c| c.firmware == firmware) else {
        if let Some(c) = onboard {
            warnings.push(Warning::caution("firmware_mismatch", format!(
                "the log was recorded by {} but {} parameters are asked for: its frames are taken as the same, the compass as internal with no rotation",
                c.firmware,
                firmware_name(firmware)
            )));
        } else {
            warnings.push(Warning::caution("compass_unknown", format!(
                "the report and log say nothing of the {} compass (no onboard calibration was read): the compass is taken as {} with no rotation and the default parameter names",
                firmware_name(firmware),
                match firmware { Firmware::ArduPilot => "compass 1, internal,", Firmware::Px4 => "slot CAL_MAG0, internal," }
            )));
        }
        return Ok(Target {
            firmware,
            index: user_index.unwrap_or(0),
            external: false,
            orientation: 0,
            orientation_matrix: Matrix3::identity(),
            parameters: BTreeMap::new(),
            // The log's version line is another firmware's (or there is no log calibration at
            // all), so it says nothing of the version the file is for.
            version: onboard.map_or(version, |_| None),
        });
    };
    let log_index = source_index(&cal);
    let index = user_index.unwrap_or(log_index);
    if index != log_index {
        return Err(Error::invalid(format!(
            "the report was fitted on {} but {} was asked for: a file for another compass needs a fit of that compass's data (magcomp fit LOG --mag-instance …), since its orientation, offsets and interference differ",
            describe(firmware, log_index),
            describe(firmware, index)
        )));
    }
    let p = &cal.parameters;
    let (external, orientation, matrix) = match firmware {
        Firmware::ArduPilot => {
            let name = if log_index == 0 {
                "COMPASS_EXTERNAL".to_string()
            } else {
                format!("COMPASS_EXTERN{}", log_index + 1)
            };
            let external = match p.get(&name) {
                Some(v) => *v != 0.0,
                None => {
                    warnings.push(Warning::info("compass_external_unknown", format!(
                        "the log has no {name}: the compass is taken as internal (its orientation is not changed)"
                    )));
                    false
                }
            };
            let orient = if external {
                cal.orientation.unwrap_or(0)
            } else {
                0
            };
            let m = orientation::matrix(Firmware::ArduPilot, orient).unwrap_or_else(|| {
                warnings.push(Warning::caution("custom_rotation_unknown", format!(
                    "COMPASS_ORIENT{} = {orient} is a custom rotation whose angles the log does not hold: it is taken as no rotation",
                    ardupilot_suffix(log_index)
                )).with("orient", orient));
                Matrix3::identity()
            });
            (external, orient, m)
        }
        Firmware::Px4 => {
            let rot = p.get(&format!("CAL_MAG{log_index}_ROT")).copied();
            let external = rot.map(|r| r >= 0.0).unwrap_or(false);
            let orient = cal.orientation.unwrap_or(0);
            let m = super::params::px4_rotation(p, log_index, version).unwrap_or_else(|| {
                orientation::matrix(Firmware::Px4, orient).unwrap_or_else(Matrix3::identity)
            });
            (external, orient, m)
        }
    };
    Ok(Target {
        firmware,
        index,
        external,
        orientation,
        orientation_matrix: matrix,
        parameters: cal.parameters.clone(),
        version,
    })
}

fn describe(firmware: Firmware, index: usize) -> String {
    match firmware {
        Firmware::ArduPilot => format!(
            "compass {} (COMPASS_*{})",
            index + 1,
            ardupilot_suffix(index)
        ),
        Firmware::Px4 => format!("CAL_MAG{index}_"),
    }
}

fn fmt_loss(l: &Loss) -> String {
    format!(
        "vector {:.2} nT RMS, magnitude {:.2} nT RMS, heading {:.3}° RMS ({} samples)",
        l.vector_rms_nt, l.magnitude_rms_nt, l.heading_rms_deg, l.samples
    )
}

/// Exports the model of a report (`report_json`: `magcomp fit --out`, or any JSON with `model`
/// or `a_sm`/`h_p`) as `firmware` parameters for `compass` (ArduPilot 1–3, PX4 slot 0–3; the
/// log's own by default). With `data`, the firmware form is fitted and scored on the log.
pub fn export(
    report_json: &str,
    firmware: Firmware,
    compass: Option<usize>,
    data: Option<ExportData<'_>>,
) -> Result<Parsed<ExportOutput>> {
    export_fitted(
        &Fitted::from_json(report_json)?,
        firmware,
        compass,
        data,
        RegressorPolicy::Any,
    )
}

/// [`export`] of a fit already read, with the regressors the file may use.
pub fn export_fitted(
    fitted: &Fitted,
    firmware: Firmware,
    compass: Option<usize>,
    data: Option<ExportData<'_>>,
    policy: RegressorPolicy,
) -> Result<Parsed<ExportOutput>> {
    let log_onboard = data
        .and_then(|d| d.log.onboard_calibration.as_ref())
        .map(onboard_from_log);
    let onboard = log_onboard.as_ref().or(fitted.onboard.as_ref());
    let provenance = data
        .map(|d| d.log.provenance.clone())
        .filter(|p| !p.is_empty())
        .unwrap_or(fitted.provenance.clone());
    let mut warnings = Vec::new();
    let target = target(
        firmware,
        compass,
        onboard,
        version_from(&provenance),
        &mut warnings,
    )?;
    export_model(
        &fitted.model,
        &target,
        &fitted.file_name,
        data,
        &fitted.excluded,
        policy,
        warnings,
    )
}

/// The verdict a fit reports for its first input (`fitted` its model and first input,
/// `before`/`after` the raw and compensated scores on the fitted samples). A binary log with an onboard
/// calibration is judged by the export for its firmware, made and loaded through the emulation
/// on the log; any other log (delimited text, a simulation) has no firmware, so the raw field
/// stands for the flown calibration and the model's compensated field for the loadable one.
/// Also returns the file the verdict graded, as the emulation loaded it (`None` for a log
/// without firmware, or when no file can be written), for the plot of that file.
pub fn fit_verdict(
    fitted: &Fitted,
    before: &crate::metrics::Metrics,
    after: &crate::metrics::Metrics,
    data: ExportData<'_>,
) -> (verdict::Verdict, Option<emulate::Loaded>) {
    let Some(cal) = data.log.onboard_calibration.as_ref() else {
        // The samples the robust fit kept, as for a firmware log: a crash or a take-off transient
        // that the fit set aside must not decide the grade of the compensated data.
        let (flown, loadable, samples) = match raw_and_model_kept(fitted, data) {
            Some((raw, model)) => (raw, model, "the log's samples outside the excluded segments; the log holds no firmware calibration, so flown is the raw field and loadable the model's compensated field"),
            None => {
                let row = |kind: &str, m: &crate::metrics::Metrics| ScoreRow {
                    kind: kind.into(),
                    label: String::new(),
                    vector_rms_nt: m.vector_rms,
                    magnitude_rms_nt: m.magnitude.rms,
                    heading_rms_deg: m.heading_deg.rms,
                    samples: m.samples,
                };
                (row("raw", before), row("model", after), "the fitted samples; the log holds no firmware calibration, so flown is the raw field and loadable the model's compensated field")
            }
        };
        let v = verdict::judge(&verdict::Inputs {
            firmware: None,
            firmware_kind: None,
            flown: Some(&flown),
            loadable: Some(&loadable),
            model_heading_rms_deg: Some(loadable.heading_rms_deg),
            params: &[],
            vehicle_parameters: &BTreeMap::new(),
            samples: samples.into(),
        });
        return (v, None);
    };
    match export_fitted(fitted, cal.firmware, None, Some(data), RegressorPolicy::Any) {
        Ok(out) => (out.value.verdict, out.value.loaded),
        Err(e) => (
            verdict::refused(
                Some(verdict::FirmwareId {
                    name: firmware_name(cal.firmware).into(),
                    version: version_from(&data.log.provenance).map(|(a, b)| format!("{a}.{b}")),
                    decided_by: "the log's version line".into(),
                }),
                format!(
                    "no {} file can be written: {}",
                    firmware_name(cal.firmware),
                    e.message
                ),
            ),
            None,
        ),
    }
}

/// Whether sample `k` of the first input lies outside the report's excluded segments (the
/// samples the robust fit kept): the samples every score of the export is measured on.
fn outside_excluded(log: &Log, excluded: &[Excluded], k: usize) -> bool {
    let t = log.time_s[k];
    !excluded
        .iter()
        .any(|s| s.input == 0 && t >= s.start_s && t <= s.end_s)
}

/// The raw field and the fit's model scored on the first input outside the excluded segments
/// (the samples the robust fit kept); `None` when the log cannot be scored, in which case the
/// caller falls back to the fit's metrics.
fn raw_and_model_kept(fitted: &Fitted, d: ExportData<'_>) -> Option<(ScoreRow, ScoreRow)> {
    let use_sample = |k: usize| outside_excluded(d.log, &fitted.excluded, k);
    let rows = score::score_rows(d.log, d.field, &use_sample, &fitted.model, None, None).ok()?;
    let find = |kind: &str| rows.iter().find(|r| r.kind == kind).cloned();
    Some((find("raw")?, find("model")?))
}

/// [`fit_verdict`] for a fit's report and its first input, from the report's typed fields, with
/// the file it graded as the emulation loaded it.
pub fn report_verdict(
    report: &crate::report::Report,
    log: &Log,
    field: &ReferenceField,
) -> (verdict::Verdict, Option<emulate::Loaded>) {
    let fitted = match report.model.to_model() {
        Ok(model) => Fitted::new(
            model,
            &report.input.file_name,
            &report.input.provenance,
            report
                .excluded_segments
                .iter()
                .map(Excluded::from)
                .collect(),
        ),
        Err(e) => {
            let v = verdict::refused(
                None,
                format!("the fitted model cannot be read: {}", e.message),
            );
            return (v, None);
        }
    };
    fit_verdict(
        &fitted,
        &report.metrics.before,
        &report.metrics.after,
        ExportData { log, field },
    )
}

/// The firmware named as people type it: `ardupilot` (also `ap`, `arducopter`, `arduplane`,
/// `ardurover`) or `px4`.
pub fn firmware_from_name(name: &str) -> Result<Firmware> {
    match name.to_ascii_lowercase().as_str() {
        "ardupilot" | "ap" | "arducopter" | "arduplane" | "ardurover" => Ok(Firmware::ArduPilot),
        "px4" => Ok(Firmware::Px4),
        _ => Err(Error::invalid(format!(
            "the firmware '{name}' is not known; use ardupilot or px4"
        ))),
    }
}

/// [`export`] for callers that hold the files (the CLI, the page): the report's text and
/// optionally the log's bytes with the read options. The log's reference is `reference` unless
/// that is `auto`, in which case it is the report's own (`reference.requested`), so the log is
/// scored against the field it was fitted to. Reader and reference warnings come first.
pub fn export_bytes(
    report_json: &str,
    firmware: Firmware,
    compass: Option<usize>,
    log_file: Option<(&[u8], &str)>,
    read: &crate::log::ReadOptions,
    reference: &crate::reference::ReferenceSpec,
) -> Result<Parsed<ExportOutput>> {
    let Some(log_file) = log_file else {
        return export(report_json, firmware, compass, None);
    };
    // The log is read with the magnetometer the report was fitted on, so that the file is
    // fitted and scored on that compass's data (never compass 1 by default).
    let magnetometer = read
        .mag_instance
        .clone()
        .or_else(|| fitted_magnetometer(report_json));
    let Parsed {
        value: (log, field),
        mut warnings,
    } = read_scored_log(report_json, magnetometer, log_file, read, reference)?;
    let mut out = export(
        report_json,
        firmware,
        compass,
        Some(ExportData {
            log: &log,
            field: &field,
        }),
    )?;
    warnings.append(&mut out.warnings);
    out.warnings = warnings;
    Ok(out)
}

/// The log an export is scored on: read with `magnetometer` chosen, and its reference
/// `reference` unless that is `auto`, in which case it is the report's own
/// (`reference.requested`), so the log is scored against the field it was fitted to.
pub(crate) fn read_scored_log(
    report_json: &str,
    magnetometer: Option<String>,
    (bytes, file_name): (&[u8], &str),
    read: &crate::log::ReadOptions,
    reference: &crate::reference::ReferenceSpec,
) -> Result<Parsed<(Log, ReferenceField)>> {
    let mut read = read.clone();
    read.mag_instance = magnetometer;
    let Parsed {
        value: log,
        mut warnings,
    } = crate::log::read_log(bytes, file_name, &read)?;
    let mut spec = reference.clone();
    if spec == crate::reference::ReferenceSpec::default() {
        if let Some(requested) = serde_json::from_str::<serde_json::Value>(report_json)
            .ok()
            .and_then(|v| v.get("reference")?.get("requested").cloned())
            .and_then(|r| serde_json::from_value::<crate::reference::ReferenceSpec>(r).ok())
        {
            spec = requested;
        }
    }
    let resolved = crate::reference::resolve(&log, &spec)?;
    warnings.extend(resolved.warnings);
    Ok(Parsed {
        value: (log, resolved.value.0),
        warnings,
    })
}

/// The magnetometer a report was fitted on, as the readers' `mag_instance` takes it: the first
/// word after `magnetometer: ` in the first input's provenance (`MAG:1`, `MAG2`,
/// `vehicle_magnetometer:0`, `sensor_mag:1`).
pub fn fitted_magnetometer(report_json: &str) -> Option<String> {
    let v: serde_json::Value = serde_json::from_str(report_json).ok()?;
    let provenance = v
        .get("inputs")
        .and_then(|i| i.get(0))
        .or_else(|| v.get("input"))?
        .get("provenance")?
        .as_array()?;
    provenance.iter().filter_map(|l| l.as_str()).find_map(|l| {
        let rest = l.split_once("magnetometer: ")?.1;
        let word = rest.split_whitespace().next()?;
        (!word.is_empty()).then(|| word.to_string())
    })
}

fn export_model(
    model: &Model,
    target: &Target,
    file_name: &str,
    data: Option<ExportData<'_>>,
    excluded: &[Excluded],
    policy: RegressorPolicy,
    mut warnings: Vec<Warning>,
) -> Result<Parsed<ExportOutput>> {
    let rotate = target.external && custom_rotation_available(target);
    if target.external && !rotate {
        warnings.push(Warning::caution("no_custom_rotation", format!(
            "{} {} has no custom rotation, so the compass keeps its orientation and the misalignment is left over",
            firmware_name(target.firmware),
            target.version.map(|(a, b)| format!("{a}.{b}")).unwrap_or_default()
        )));
    }
    let cap = capacity(target);
    let mut projection = restrict(super::project(model, rotate, None)?, &cap);
    if let Some(r) = projection.form.regressor {
        if !policy.allows(r.kind) {
            projection.form.regressor = None;
            projection.dropped.push(format!(
                "the regressor '{}' (the file's one {} is another kind, shared by every compass)",
                r.kind.name(),
                match target.firmware {
                    Firmware::ArduPilot => "COMPASS_MOTCT",
                    Firmware::Px4 => "CAL_MAG_COMP_TYP",
                }
            ));
        }
    }
    let exact = projection.dropped.is_empty();
    let capped = model.rung.min(Rung::Symmetric).min(cap.rung);
    let use_sample = |k: usize| -> bool {
        match data {
            Some(d) => outside_excluded(d.log, excluded, k),
            None => true,
        }
    };
    let mut form = projection.form.clone();
    let mut method = if exact { "exact" } else { "projection" }.to_string();
    let mut rung = capped;
    let mut residual_rotation_deg = projection.residual_rotation_rad.to_degrees();
    let (mut loss, mut projection_loss, mut rows, mut check) = (None, None, Vec::new(), None);
    let mut loadable_row = None;
    if let Some(d) = data {
        let projected = loadable(d, &use_sample, target, &projection.form)?;
        let mut best_row = projected;
        if !exact {
            let mut kinds: Vec<Option<RegressorKind>> = vec![None];
            for t in model.regressors.iter().filter(|_| cap.regressor) {
                if let Some(k) = RegressorKind::from_name(&t.name).filter(|k| policy.allows(*k)) {
                    if d.log.regressors.iter().any(|r| r.name == t.name)
                        && !kinds.contains(&Some(k))
                    {
                        kinds.push(Some(k));
                    }
                }
            }
            let mut best: Option<(ScoreRow, FirmwareForm)> = None;
            let mut refusals = Vec::new();
            for kind in kinds {
                let values = kind.and_then(|k| {
                    d.log
                        .regressors
                        .iter()
                        .find(|r| r.name == k.name())
                        .map(|r| r.values.as_slice())
                });
                let cand = Candidate {
                    rung: capped,
                    rotation: projection.form.rotation,
                    diagonal_frame: cap.diagonal_frame(&projection.form.rotation),
                    regressor: kind.zip(values),
                };
                let fitted = refit::fit_robust(d.log, d.field, &cand).or_else(|e| {
                    refusals.push(format!("robust: {}", e.message));
                    refit::fit(d.log, d.field, &use_sample, &cand)
                });
                match fitted.and_then(|f| Ok((loadable(d, &use_sample, target, &f)?, f))) {
                    Ok((row, f)) => {
                        if best
                            .as_ref()
                            .map(|(b, _)| row.vector_rms_nt < b.vector_rms_nt)
                            .unwrap_or(true)
                        {
                            best = Some((row, f));
                        }
                    }
                    Err(e) => refusals.push(e.message),
                }
            }
            match best {
                Some((row, f)) if row.vector_rms_nt <= best_row.vector_rms_nt => {
                    projection_loss = Some(score::loss(d.log, &use_sample, model, &projection.form)?);
                    form = f;
                    best_row = row;
                    method = "refit".into();
                    // The refit's output is no longer a pure rotation of the model's.
                    residual_rotation_deg = residual_rotation(model, &form).to_degrees();
                }
                Some(_) => warnings.push(Warning::info(
                    "projection_exported",
                    "the firmware form fitted on the log is, as the firmware loads it, further from the reference than the projected model, so the projection is exported",
                )),
                None => warnings.push(Warning::caution("firmware_form_unfitted", format!(
                    "the firmware form could not be fitted on the log ({}); the projected model is exported",
                    refusals.join("; ")
                ))),
            }
            rung = if method == "refit" { capped } else { rung };
        }
        loss = Some(score::loss(d.log, &use_sample, model, &form)?);
        let onboard = d.log.onboard_calibration.as_ref();
        rows = score::score_rows(d.log, d.field, &use_sample, model, None, onboard)?;
        rows.push(best_row.clone());
        loadable_row = Some(best_row);
    }
    let u = super::polar(&model.l)?.u;
    if super::rotation_angle_rad(&u).to_degrees() > 5.0 {
        check = orientation::check(target.firmware, target.orientation, &u);
        if let Some(c) = &check {
            let message = format!("orientation check: {}", c.verdict);
            let w = if c.best != c.current && c.best_residual_deg < c.current_residual_deg - 1e-9 {
                Warning::fault("orientation_better", message).with("best", c.best)
            } else {
                Warning::info("orientation_current_best", message)
            };
            warnings.push(w.with("current", c.current));
        }
    }
    let written = write(&form, target)?;
    let flown_row = rows.iter().find(|r| r.kind == "existing").cloned();
    let keep_flown = match (&flown_row, &loadable_row) {
        (Some(f), Some(l)) => !beats(l, f),
        _ => false,
    };
    let verdict = verdict::judge(&verdict::Inputs {
        firmware: Some(verdict::FirmwareId {
            name: firmware_name(target.firmware).into(),
            version: target.version.map(|(a, b)| format!("{a}.{b}")),
            decided_by: version_decided_by(target, data.is_some()),
        }),
        firmware_kind: Some(target.firmware),
        flown: flown_row.as_ref(),
        loadable: loadable_row.as_ref(),
        model_heading_rms_deg: rows
            .iter()
            .find(|r| r.kind == "model")
            .map(|r| r.heading_rms_deg),
        params: &written.params,
        vehicle_parameters: &target.parameters,
        samples: if data.is_some() {
            "the log's samples outside the excluded segments, raw field as the reader undid it"
                .into()
        } else {
            "none (no log)".into()
        },
    });
    if keep_flown {
        warnings.push(Warning::caution(
            "keep_flown_calibration",
            "no calibration this firmware can hold beats the one the vehicle flew with on this log: keep the flown calibration (the file is written for comparison only)",
        ));
    }
    warnings.extend(written.warnings.iter().cloned());
    let compass = describe(target.firmware, target.index);
    let mut header = vec![
        format!(
            "magcomp {} compass calibration for {}, {}{}",
            env!("CARGO_PKG_VERSION"),
            firmware_name(target.firmware),
            compass,
            if target.external {
                ", external"
            } else {
                ", internal"
            }
        ),
        format!(
            "fitted from: {}",
            if file_name.is_empty() {
                "(the report names no file)"
            } else {
                file_name
            }
        ),
        format!(
            "model: {}{}{}",
            model.rung.name(),
            model
                .regressors
                .iter()
                .map(|r| format!(", {}", r.name))
                .collect::<String>(),
            if model.time_lag_s != 0.0 {
                format!(", time lag {:.1} ms", model.time_lag_s * 1e3)
            } else {
                String::new()
            }
        ),
        format!(
            "exported: {} form{}{} ({})",
            rung.name(),
            form.regressor
                .map(|r| format!(" with {}", r.kind.name()))
                .unwrap_or_default(),
            if super::is_identity(&form.rotation) {
                String::new()
            } else {
                format!(
                    ", with a {:.3}° rotation of the compass axes",
                    form.rotation_angle_rad().to_degrees()
                )
            },
            match method.as_str() {
                "exact" => "exact: the model fits the firmware's form",
                "refit" => "fitted on the log: the best form the firmware can hold",
                _ => "projected from the model",
            }
        ),
    ];
    header.push(format!(
        "for {} {} ({})",
        firmware_name(target.firmware),
        target
            .version
            .map(|(a, b)| format!("{a}.{b}"))
            .unwrap_or_else(|| "of unknown version".into()),
        version_decided_by(target, data.is_some())
    ));
    for d in &projection.dropped {
        header.push(format!("not representable: {d}"));
    }
    header.push(format!(
        "verdict: {}{}",
        match verdict.grade {
            verdict::Grade::Load => "load",
            verdict::Grade::Review => "review",
            verdict::Grade::DoNotLoad =>
                "do_not_load (DO NOT LOAD: written only because it was forced)",
        },
        verdict
            .reasons
            .iter()
            .map(|r| format!("; {}", r.message))
            .collect::<String>()
    ));
    if keep_flown {
        header.push("RECOMMENDATION: keep the calibration the vehicle flew with; as this firmware loads it, this file is not better on the log".into());
    }
    match &loss {
        Some(l) => header.push(format!("loss against the full model on the log: {}", fmt_loss(l))),
        None if !exact => header.push(format!(
            "loss not measured (no log given); the left-over rotation is {residual_rotation_deg:.3}°"
        )),
        None => {}
    }
    for r in &rows {
        header.push(format!(
            "{}: vector {:.1} nT, magnitude {:.1} nT, heading {:.2}° RMS",
            r.label, r.vector_rms_nt, r.magnitude_rms_nt, r.heading_rms_deg
        ));
    }
    header.extend(written.notes.iter().cloned());
    for w in &written.warnings {
        header.push(format!("warning: {w}"));
    }
    let stem = file_name
        .rsplit_once('.')
        .map(|(s, _)| s)
        .unwrap_or(file_name);
    let stem = if stem.is_empty() { "magcomp" } else { stem };
    let vehicle_id = px4::vehicle_id(target);
    let (text, file_name) = render(
        target.firmware,
        &mut header,
        &written.params,
        vehicle_id,
        stem,
    );
    Ok(Parsed {
        value: ExportOutput {
            file_name,
            text,
            firmware: target.firmware,
            compass,
            method,
            rung,
            regressor: form.regressor.map(|r| r.kind),
            not_representable: projection.dropped.clone(),
            residual_rotation_deg,
            loss,
            projection_loss,
            rows,
            orientation_check: check,
            loaded: data.map(|_| loaded_file(target, &written.params)),
            params: written.params,
            firmware_version: target.version.map(|(a, b)| format!("{a}.{b}")),
            version_decided_by: version_decided_by(target, data.is_some()),
            flown: flown_row,
            loadable: loadable_row,
            keep_flown,
            file_grade: verdict.grade,
            verdict,
            compass_number: match target.firmware {
                Firmware::ArduPilot => target.index + 1,
                Firmware::Px4 => target.index,
            },
            header,
            vehicle_id,
            compasses: Vec::new(),
        },
        warnings,
    })
}

/// The file's text and name: the header (to which the loading instruction is added) and the
/// parameters in the firmware's format; `stem` is the log's name without its extension.
pub(crate) fn render(
    firmware: Firmware,
    header: &mut Vec<String>,
    params: &[Param],
    vehicle_id: i64,
    stem: &str,
) -> (String, String) {
    match firmware {
        Firmware::ArduPilot => {
            header.push("load: Mission Planner → Config → Full Parameter List → Load from file → Write Params, then reboot".into());
            (
                ardupilot::render(header, params),
                format!("{stem}-ardupilot.param"),
            )
        }
        Firmware::Px4 => {
            header.push("load: QGroundControl → Vehicle Setup → Parameters → Tools → Load from file, then reboot; the first column must be the vehicle's MAV_SYS_ID".into());
            (
                px4::render(header, params, vehicle_id),
                format!("{stem}-px4.params"),
            )
        }
    }
}

/// The vehicle a file is for, to load it through the emulation.
fn vehicle(target: &Target) -> emulate::Vehicle<'_> {
    emulate::Vehicle {
        firmware: target.firmware,
        version: target.version,
        parameters: &target.parameters,
    }
}

/// What the vehicle's firmware can hold for the compass: the richest matrix rung, whether it
/// has an interference term, from the parameters it has, and where its diagonal scales act.
struct Capacity {
    rung: Rung,
    regressor: bool,
    /// The rotation (sensor → body, before a new rotation `Q`) of the frame in which the
    /// firmware's diagonal scales act: the identity where a `scale` form is diagonal in the body
    /// frame (ArduPilot, whose correction follows the rotation; PX4 with `ODIAG`, whose symmetric
    /// matrix holds a body-frame diagonal too); the mounting rotation in use for a PX4 without
    /// `ODIAG` (up to 1.11), which scales the sensor's axes before `CAL_MAGn_ROT`.
    scale_frame: Matrix3<f64>,
}

impl Capacity {
    /// `F = Q · scale_frame`: the frame of the diagonal of a form with the new rotation `q`.
    fn diagonal_frame(&self, q: &Matrix3<f64>) -> Matrix3<f64> {
        q * self.scale_frame
    }
}

fn capacity(target: &Target) -> Capacity {
    let v = vehicle(target);
    match target.firmware {
        Firmware::ArduPilot => {
            let sfx = ardupilot_suffix(target.index);
            Capacity {
                rung: if v.has(&format!("COMPASS_DIA{sfx}_X")) {
                    Rung::Symmetric
                } else {
                    Rung::Offsets
                },
                regressor: v.has(&format!("COMPASS_MOT{sfx}_X")) && v.has("COMPASS_MOTCT"),
                scale_frame: Matrix3::identity(),
            }
        }
        Firmware::Px4 => {
            let pre = format!("CAL_MAG{}_", target.index);
            let symmetric = v.has(&format!("{pre}XODIAG"));
            Capacity {
                rung: if symmetric {
                    Rung::Symmetric
                } else {
                    Rung::Scale
                },
                regressor: v.has(&format!("{pre}XCOMP")) && v.has("CAL_MAG_COMP_TYP"),
                scale_frame: if symmetric {
                    Matrix3::identity()
                } else {
                    target.orientation_matrix
                },
            }
        }
    }
}

/// The projection cut down to what the firmware can hold: the matrix to the identity
/// (`offsets`) or its diagonal in the firmware's scale frame `F` (`scale`: `F diag(Fᵀ M F) Fᵀ`),
/// the interference term kept on the output side (`w = −M K`, so rescaled with the matrix) or
/// dropped.
fn restrict(mut p: super::Projection, cap: &Capacity) -> super::Projection {
    let m_old = p.form.matrix;
    let m_new = match cap.rung {
        Rung::Offsets => Matrix3::identity(),
        Rung::Scale => {
            let f = cap.diagonal_frame(&p.form.rotation);
            let d = (f.transpose() * m_old * f).diagonal();
            super::symmetrize(&(f * Matrix3::from_diagonal(&d) * f.transpose()))
        }
        _ => m_old,
    };
    if (m_new - m_old).abs().max() > 1e-12 {
        p.dropped.push(match cap.rung {
            Rung::Offsets => {
                "the matrix (this firmware has no DIA/ODI: offsets and MOT only)".to_string()
            }
            _ => "the off-diagonal part of the matrix in the sensor frame (this firmware has diagonal scales only, applied to the sensor's axes before the rotation)"
                .to_string(),
        });
        if let (Some(reg), Some(inv)) = (p.form.regressor.as_mut(), m_old.try_inverse()) {
            reg.coefficients_nt = m_new * inv * reg.coefficients_nt;
        }
        p.form.matrix = m_new;
    }
    if !cap.regressor {
        if let Some(r) = p.form.regressor.take() {
            p.dropped.push(format!(
                "the regressor '{}' (this firmware has no parameter for an interference term)",
                r.kind.name()
            ));
        }
    }
    p
}

/// The parameters of a form for the target's firmware.
fn write(form: &FirmwareForm, target: &Target) -> Result<super::Written> {
    match target.firmware {
        Firmware::ArduPilot => ardupilot::write(form, target),
        Firmware::Px4 => px4::write(form, target),
    }
}

/// A form as the firmware would load it: written, read back as the printed values, loaded onto
/// the vehicle's parameters and applied by the emulation, scored against the reference.
fn loadable(
    d: ExportData<'_>,
    use_sample: &dyn Fn(usize) -> bool,
    target: &Target,
    form: &FirmwareForm,
) -> Result<ScoreRow> {
    let written = write(form, target)?;
    let loaded = loaded_file(target, &written.params);
    let label = format!(
        "the file as {} {} loads it (emulated){}",
        firmware_name(target.firmware),
        target
            .version
            .map(|(a, b)| format!("{a}.{b}"))
            .unwrap_or_else(|| "(version unknown)".into()),
        loaded
            .notes
            .iter()
            .map(|n| format!("; {n}"))
            .collect::<String>()
    );
    Ok(score::score_loaded(
        d.log, d.field, use_sample, &loaded, label,
    ))
}

/// A written file as the firmware loads it: each parameter read back from its text, loaded
/// onto the vehicle of `target` through the emulation.
fn loaded_file(target: &Target, params: &[Param]) -> emulate::Loaded {
    let file: BTreeMap<String, f64> = params
        .iter()
        .map(|p| (p.name.clone(), p.text().parse::<f64>().unwrap_or(p.value)))
        .collect();
    emulate::load(&vehicle(target), &file, target.index)
}

/// Whether a loadable file beats the flown calibration: a lower vector RMS and a heading RMS no
/// more than [`HEADING_TOLERANCE_DEG`] worse.
fn beats(loadable: &ScoreRow, flown: &ScoreRow) -> bool {
    loadable.vector_rms_nt < flown.vector_rms_nt
        && !(loadable.heading_rms_deg > flown.heading_rms_deg + HEADING_TOLERANCE_DEG)
}

/// How much worse in heading RMS a file may be and still beat the flown calibration, degrees: a
/// tenth of a degree is below what a compass heading is read to.
const HEADING_TOLERANCE_DEG: f64 = 0.1;

/// How the target's version was decided, in words.
fn version_decided_by(target: &Target, with_log: bool) -> String {
    let source = if with_log {
        "the log's version line"
    } else {
        "the report's provenance (from the log's version line)"
    };
    let params = if target.parameters.is_empty() {
        "which parameters exist by the version"
    } else {
        "which parameters exist by the log's parameter list"
    };
    match target.version {
        Some(_) => format!("version from {source}; {params}"),
        None => format!("no version in the log or report: taken as current; {params}"),
    }
}

/// Whether the firmware can take an arbitrary rotation of an external compass: ArduPilot ≥ 4.0
/// (`COMPASS_ORIENT` 100, from 4.2 custom rotations 101/102), PX4 ≥ 1.14 (`CAL_MAGn_ROT` 100).
/// An unknown version is taken as current.
fn custom_rotation_available(target: &Target) -> bool {
    match (target.firmware, target.version) {
        (_, None) => true,
        (Firmware::ArduPilot, Some(v)) => v >= (4, 0),
        (Firmware::Px4, Some(v)) => v >= (1, 14),
    }
}

/// The rotation angle of the best rotation between a form's matrix part and the model's:
/// the polar factor of `L (M Q)⁻¹`.
fn residual_rotation(model: &Model, form: &FirmwareForm) -> f64 {
    let mq = form.matrix * form.rotation;
    match mq
        .try_inverse()
        .and_then(|inv| super::polar(&(model.l * inv)).ok())
    {
        Some(p) => super::rotation_angle_rad(&p.u),
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_from_provenance() {
        let p = |s: &str| vec![s.to_string()];
        assert_eq!(
            version_from(&p(
                "x.bin: ArduPilot DataFlash (ArduCopter V4.3.7 (abc)), 5 messages"
            )),
            Some((4, 3))
        );
        assert_eq!(
            version_from(&p("x.BIN: ArduPilot DataFlash (ArduCopter V3.3-dev (xyz))")),
            Some((3, 3))
        );
        assert_eq!(
            version_from(&p("a.ulg: PX4 ULog, PX4 1.9.0, PX4_FMU_V3")),
            Some((1, 9))
        );
        assert_eq!(version_from(&p("no version here, Vehicle v")), None);
    }

    #[test]
    fn a_report_without_a_model_is_refused_with_the_reason() {
        let e = export("{\"x\": 1}", Firmware::ArduPilot, None, None).unwrap_err();
        assert!(e.message.contains("not a magcomp report"), "{}", e.message);
        let e = export(
            "{\"a_sm\": [[1,0,0],[0,1,0],[0,0,1]], \"h_p\": [0,0,0]}",
            Firmware::ArduPilot,
            Some(4),
            None,
        )
        .unwrap_err();
        assert!(e.message.contains("1 to 3"));
    }
}
