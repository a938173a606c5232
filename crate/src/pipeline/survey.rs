//! The airborne-survey job: one fit of a survey file gives the vector model of each fluxgate and
//! the Tolles–Lawson model of each scalar magnetometer, in one report; apply adds the
//! compensated scalar columns.
//!
//! ## The model set
//! A survey report's models are exactly: the vector [`crate::model::Model`] of each fluxgate
//! that could be fitted and one [`crate::survey::TollesLawson`] per scalar magnetometer
//! (`report.tolles_lawson[i]`). The fluxgates' models are where a fit of several compasses
//! keeps them: `report.compasses[k]` (`mag_instance` = the stem, with its own verdict, scores
//! and series in `series_by_compass`) when more than one was fitted, the first also in the
//! top-level fields; each Tolles–Lawson entry names the fluxgate its cosines come from
//! (`vector`) and carries that fluxgate's model (`vector_model`) when its cosines are the
//! compensated fluxgate's. `apply`, the report, the series and the page consume exactly these;
//! nothing is refitted downstream.
//!
//! ## Pairing a scalar with a fluxgate
//! A scalar named `NAME@STEM` (`mag_4_uc@flux_c`, CLI `--scalar mag_4_uc@flux_c`) takes its
//! direction cosines from fluxgate `STEM`; a plain `NAME` from the first fluxgate. The fluxgates
//! read are the request's `vectors` (default: the triple the reader picks), then each paired one
//! not among them.
//!
//! ## Procedure
//! 1. Read the survey side-table ([`crate::log::delimited::survey`]): the scalars named, the
//!    fluxgates by stem (default: the triple the reader picks), lines, diurnal, total field. An
//!    HDF5 file's table is read from the CSV its datasets make ([`crate::log::hdf5`]), which is
//!    also what the log reader reads, so table rows and log samples match as for text.
//! 2. For each fluxgate, try the vector fit as `magcomp fit` runs it (with
//!    `mag_instance` = the stem). A file without attitude, or whose vector fit is refused, is
//!    still compensated by Tolles–Lawson, which needs neither attitude nor reference; the
//!    vector fit is then skipped with an info diagnostic (`survey_vector_fit_skipped`).
//!    The vector fit's reference: a measured total-field column (`COMPMAG1`/`mag_1_c` or the
//!    one named) along the resolved reference's direction, `F_k R_k / |R_k|`; else, when the
//!    file has a diurnal column, the resolved reference (IGRF) plus the diurnal along its
//!    direction, `R_k (1 + d_k / |R_k|)` (info `survey_reference_diurnal`). A measured total
//!    field already holds the diurnal (see the convention below), so nothing is added to it,
//!    nor to a total field given as one number (`--total-field-nt`).
//! 3. Each scalar's direction cosines come from its fluxgate (see the pairing above):
//!    compensated by that fluxgate's vector model when it was fitted (the source that measured
//!    best on simulated truth, `tests/survey_truth.rs`), else raw, unless the request names
//!    `fluxgate`, `compensated` or `attitude`.
//! 4. Each scalar is calibrated on the lines or windows asked for
//!    ([`crate::survey::calibrate`]), applied everywhere and scored; the box's manoeuvres are
//!    found in the attitude when the file has one.
//!
//! ## The diurnal
//! The diurnal column `d` (`DIURNAL`/`diurnal`) is the base station's variation, which the
//! survey subtracts: the diurnal-corrected field is `x_dc = x − d`. Measured on the SGL sample
//! (`../shared/data/survey/sgl2020_flt1003_sample.xyz`, nine rows of flight 1003):
//! `DCMAG1 = LAGMAG1 − DIURNAL` to 0.001 nT (the print's last digit), while
//! `COMPMAG1 − DIURNAL` differs from `DCMAG1` by the lag correction (1.1–1.8 nT); so the
//! compensated stinger holds the diurnal, and `IGRFMAG1 = DCMAG1 − |IGRF|` (our IGRF-14 at the
//! `MSL-Z` height gives a |IGRF| 7.1 nT lower on all nine rows, a constant of the model
//! version and height datum). `apply` writes `<scalar>_dc_nt = <scalar>_comp_nt − d` beside the
//! compensated column, and each line's figures gain `std_after_dc_nt`, the spread of
//! `x_dc − truth_dc` about the line mean (`truth_dc = truth − d` for a measured total field,
//! which holds the diurnal, so there the two figures agree; zero without a truth, where the
//! diurnal's share of the line's spread is removed).
//!
//! ## Progress
//! [`fit_survey`] reports `progress(stage, fraction)` with the fraction running 0 → 1:
//! `reading` (the table) at 0, then `vector_fit:STEM` for each fluxgate across
//! [`VECTOR_FITS_PROGRESS`] shared equally (the vector fit's own progress scaled into its share),
//! then `tolles_lawson:NAME` as each scalar's calibration starts, up to `done` at 1.
//!
//! ## Conventions
//! The request is an edge (Hz, s, names as the user types them); everything inside is nT, s,
//! rad. Grades: `do_not_use` when the improvement ratio is below 1 (the compensation adds
//! interference), `review` below 2 or without manoeuvres to judge the FOM by, else `use`.

use crate::attitude;
use crate::error::{Error, Parsed, Result, Warning};
use crate::log::delimited::survey::{self as table_reader, SurveyColumns, SurveyTable};
use crate::log::{self, Log};
use crate::model::{BoundModel, Model, ModelJson};
use crate::pipeline::{self, FitOutcome, FitRequest};
use crate::reference::{self, ReferenceField};
use crate::report::{
    DiagnosticJson, ManoeuvreJson, TlCalibrationJson, TlFiguresJson, TlLineJson, TollesLawsonJson,
};
use crate::series::TollesLawsonSeries;
use crate::survey::calibrate::{self, Selection, SensorCalibration, SensorData};
use crate::survey::ridge::Lambda;
use crate::survey::tl::TermSet;
use crate::survey::{CosineSource, TlSettings, TollesLawson};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::HashMap;

/// What to compensate and how, in the units people type. Every field is optional except the
/// scalars.
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SurveyRequest {
    /// Scalar magnetometers by name (`mag_4_uc`, `UNCOMPMAG4`), each optionally paired with
    /// the fluxgate its cosines come from: `mag_4_uc@flux_c` (default: the first fluxgate).
    pub scalars: Vec<String>,
    /// Fluxgates by stem (`flux_b`, `FLUXB`), each fitted; the first gives the cosines of the
    /// scalars not paired with another. Default: the triple the reader picks.
    pub vectors: Vec<String>,
    /// A named term set (`18`, `16`, or groups; see [`TermSet::parse`]); default 18.
    pub terms: Option<String>,
    /// `auto` (default) or λ ≥ 0 on the raw columns.
    pub lambda: Option<String>,
    /// `LO,HI` Hz (default 0.1,0.9), or `off`.
    pub band_hz: Option<String>,
    /// Samples trimmed at each end of each filtered segment (default 20).
    pub trim: Option<usize>,
    /// Calibration line numbers (`1006.04`).
    pub lines: Option<Vec<f64>>,
    /// Calibration windows `[t0, t1]`, s on the file's clock.
    pub windows_s: Option<Vec<[f64; 2]>>,
    /// `fluxgate`, `compensated` or `attitude`; default compensated when the vector fit ran.
    pub cosines: Option<String>,
    /// The measured total-field column (default `COMPMAG1`/`mag_1_c` when present).
    pub total_field: Option<String>,
}

/// A Tolles–Lawson-only report: what a survey fit gives when no vector fit could run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TlOnlyReport {
    pub schema: String,
    pub magcomp_version: String,
    /// Why there is no vector model.
    pub vector_fit: String,
    pub input: TlInputJson,
    pub warnings: Vec<String>,
    pub diagnostics: Vec<DiagnosticJson>,
    pub tolles_lawson: Vec<TollesLawsonJson>,
}

/// The file a Tolles–Lawson-only report describes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TlInputJson {
    pub file_name: String,
    pub samples: usize,
    pub time_span_s: Option<[f64; 2]>,
}

/// The schema of a Tolles–Lawson-only report.
pub const TL_ONLY_SCHEMA: &str = "magcomp-report-tl/1";

/// What a survey fit produced.
#[derive(Debug, Clone, Serialize)]
pub struct SurveyOutcome {
    /// The vector fit of the first fluxgate with the Tolles–Lawson entries in its report and
    /// series, when the vector fit ran.
    pub vector: Option<FitOutcome>,
    /// Otherwise the Tolles–Lawson-only report.
    pub tl_only: Option<TlOnlyReport>,
    /// `series.tolles_lawson` (also inside `vector`'s series when there is one).
    pub tolles_lawson_series: Vec<TollesLawsonSeries>,
    pub warnings: Vec<Warning>,
}

impl SurveyOutcome {
    /// The report as JSON, whichever kind it is.
    pub fn report_json(&self) -> Result<serde_json::Value> {
        let v = match (&self.vector, &self.tl_only) {
            (Some(o), _) => serde_json::to_value(&o.report),
            (None, Some(r)) => serde_json::to_value(r),
            (None, None) => return Err(Error::invalid("the survey fit produced no report")),
        };
        v.map_err(|e| Error::invalid(format!("the report cannot be written: {e}")))
    }

    /// The Tolles–Lawson entries.
    pub fn tolles_lawson(&self) -> &[TollesLawsonJson] {
        match (&self.vector, &self.tl_only) {
            (Some(o), _) => &o.report.tolles_lawson,
            (None, Some(r)) => &r.tolles_lawson,
            _ => &[],
        }
    }
}

impl SurveyRequest {
    /// The TL settings for data at `rate_hz`, checked against it.
    pub fn settings(&self, rate_hz: f64) -> Result<TlSettings> {
        let mut s = TlSettings {
            rate_hz,
            ..TlSettings::default()
        };
        if let Some(t) = &self.terms {
            s.terms = TermSet::parse(t)?;
        }
        if let Some(l) = &self.lambda {
            s.lambda = Lambda::parse(l)?;
        }
        if let Some(t) = self.trim {
            s.trim = t;
        }
        match self.band_hz.as_deref().map(str::trim) {
            None => {}
            Some("off") => {
                s.low_hz = 0.0;
                s.high_hz = f64::INFINITY;
            }
            Some(text) => {
                let edges: Vec<f64> = text
                    .split(',')
                    .map(|v| v.trim().parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| band_error(text))?;
                let [lo, hi] = edges[..] else {
                    return Err(band_error(text));
                };
                s.low_hz = lo;
                s.high_hz = hi;
            }
        }
        let nyquist = rate_hz / 2.0;
        let filtering = s.low_hz > 0.0 || s.high_hz.is_finite();
        if filtering && !(s.low_hz >= 0.0 && s.low_hz < s.high_hz) {
            return Err(band_error(&format!("{},{}", s.low_hz, s.high_hz)));
        }
        if filtering && s.high_hz.is_finite() && s.high_hz >= nyquist {
            return Err(Error::invalid(format!(
                "the Tolles–Lawson band's upper edge {} Hz is at or above the Nyquist frequency \
                 {nyquist} Hz of this file (samples every {:.4} s); choose --tl-band LO,HI with \
                 HI below {nyquist} Hz, or --tl-band off",
                s.high_hz,
                1.0 / rate_hz
            )));
        }
        Ok(s)
    }

    fn cosines(&self) -> Result<Option<CosineSource>> {
        match self.cosines.as_deref().map(str::trim) {
            None | Some("auto") | Some("") => Ok(None),
            Some("fluxgate") => Ok(Some(CosineSource::Fluxgate)),
            Some("compensated") | Some("compensated_fluxgate") => {
                Ok(Some(CosineSource::CompensatedFluxgate))
            }
            Some("attitude") => Ok(Some(CosineSource::Attitude)),
            Some(other) => Err(Error::invalid(format!(
                "unknown cosine source '{other}'; choose fluxgate, compensated or attitude"
            ))),
        }
    }

    /// Each scalar's name and the fluxgate it is paired with: `NAME@STEM` pairs `NAME` with
    /// fluxgate `STEM`, a plain `NAME` takes the first fluxgate.
    fn pairs(&self) -> Result<Vec<(String, Option<String>)>> {
        self.scalars
            .iter()
            .map(|spec| match spec.split_once('@') {
                None => Ok((spec.trim().to_string(), None)),
                Some((name, stem)) if !name.trim().is_empty() && !stem.trim().is_empty() => {
                    Ok((name.trim().to_string(), Some(stem.trim().to_string())))
                }
                Some(_) => Err(Error::invalid(format!(
                    "the scalar '{spec}' is not NAME or NAME@FLUXGATE (e.g. mag_4_uc@flux_c): \
                     give the scalar's name, then optionally @ and the stem of the fluxgate \
                     whose direction cosines it takes"
                ))),
            })
            .collect()
    }

    /// The current columns the terms name (`current:NAME`), in their order.
    fn current_terms(&self) -> Result<Vec<String>> {
        Ok(match &self.terms {
            Some(t) => TermSet::parse(t)?.currents,
            None => Vec::new(),
        })
    }

    fn selection(&self) -> Selection {
        Selection {
            lines: self.lines.clone(),
            windows_s: self.windows_s.clone(),
        }
    }
}

fn band_error(text: &str) -> Error {
    Error::invalid(format!(
        "the Tolles–Lawson band '{text}' is not LO,HI in Hz with 0 ≤ LO < HI (e.g. 0.1,0.9), \
         or off"
    ))
}

/// A survey file as the delimited reader reads it, with the options to read it by.
pub(crate) struct SurveyText<'a> {
    pub bytes: Cow<'a, [u8]>,
    pub read: log::ReadOptions,
}

/// The survey file as delimited text: an HDF5 file's datasets as the CSV MagNav.jl exports
/// ([`log::hdf5::delimited_text`], with the warnings on datasets left out), any other file as it
/// is. The HDF5 log reader reads that same CSV, so a log's `source_rows` and the survey table's
/// rows index the same lines whichever of the two read the file.
pub(crate) fn survey_text<'a>(
    bytes: &'a [u8],
    file_name: &str,
    read: &log::ReadOptions,
) -> Result<Parsed<SurveyText<'a>>> {
    if log::detect_format(bytes, file_name, read) != log::Format::Hdf5 {
        return Ok(Parsed {
            value: SurveyText {
                bytes: Cow::Borrowed(bytes),
                read: read.clone(),
            },
            warnings: Vec::new(),
        });
    }
    let Parsed {
        value: (_, csv),
        warnings,
    } = log::hdf5::delimited_text(bytes, file_name, read)?;
    Ok(Parsed {
        value: SurveyText {
            bytes: Cow::Owned(csv.into_bytes()),
            read: log::hdf5::csv_options(read),
        },
        warnings,
    })
}

/// A fitted fluxgate: its log (the samples the vector fit read), reference and model.
struct VectorFit {
    stem: String,
    log: Log,
    field: ReferenceField,
    outcome: FitOutcome,
    model: Model,
}

/// For each table row, the log sample read from the same line.
fn rows_to_samples(table: &SurveyTable, log: &Log) -> Vec<Option<usize>> {
    let Some(rows) = &log.source_rows else {
        return vec![None; table.len()];
    };
    let by_row: HashMap<usize, usize> = rows.iter().enumerate().map(|(k, r)| (*r, k)).collect();
    table
        .source_rows
        .iter()
        .map(|r| by_row.get(r).copied())
        .collect()
}

/// The fluxgate stem as the reader names it (`FLUXB_X` → `FLUXB`).
fn reader_stem(x_column: &str) -> String {
    x_column
        .strip_suffix("_X")
        .or_else(|| x_column.strip_suffix("_x"))
        .unwrap_or(x_column)
        .to_string()
}

/// A table column per log sample (NaN where the log's sample has no table row).
fn per_sample(log: &Log, table: &SurveyTable, values: &[f64]) -> Vec<f64> {
    let row_of: HashMap<usize, usize> = table
        .source_rows
        .iter()
        .enumerate()
        .map(|(k, r)| (*r, k))
        .collect();
    let rows = log.source_rows.as_deref().unwrap_or(&[]);
    (0..log.len())
        .map(|i| {
            rows.get(i)
                .and_then(|r| row_of.get(r))
                .map_or(f64::NAN, |k| values[*k])
        })
        .collect()
}

/// A per-sample reference along the resolved reference's direction with the magnitude
/// `magnitude(k, |R_k|)` (NaN where the direction or the magnitude is missing).
fn along_reference(
    field: &ReferenceField,
    log: &Log,
    magnitude: impl Fn(usize, f64) -> f64,
) -> ReferenceField {
    ReferenceField::PerSample(
        (0..log.len())
            .map(|i| {
                let r = field.at(i);
                r.try_normalize(0.0)
                    .map_or(Vector3::repeat(f64::NAN), |d| d * magnitude(i, r.norm()))
            })
            .collect(),
    )
}

/// The reference of a survey's vector fit: the measured total field `total_nt` of each sample
/// along the resolved reference's direction, `F_k · R_k / |R_k|` (NaN where either is missing).
fn total_field_reference(
    field: &ReferenceField,
    log: &Log,
    table: &SurveyTable,
    total_nt: &[f64],
) -> ReferenceField {
    let f = per_sample(log, table, total_nt);
    along_reference(field, log, |i, _| f[i])
}

/// The reference of a survey's vector fit with the diurnal `d_k` added along the resolved
/// reference's direction: `R_k (1 + d_k / |R_k|)` (NaN where either is missing).
fn diurnal_reference(
    field: &ReferenceField,
    log: &Log,
    table: &SurveyTable,
    diurnal_nt: &[f64],
) -> ReferenceField {
    let d = per_sample(log, table, diurnal_nt);
    along_reference(field, log, |i, r| r + d[i])
}

/// The progress fractions the fluxgates' vector fits run between (reading the table before,
/// the Tolles–Lawson calibrations after): the vector fits take most of a survey fit's time.
pub const VECTOR_FITS_PROGRESS: [f64; 2] = [0.05, 0.8];

/// Runs the vector fit of one fluxgate; `Err` holds why it was skipped. With a measured total
/// field, the reference is that field along the resolved reference's direction; without one,
/// the resolved reference plus the file's diurnal along its direction (see the module docs).
/// `progress` hears the fit's own fraction, 0 → 1.
fn vector_fit(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
    stem: &str,
    table: &SurveyTable,
    progress: &mut dyn FnMut(f64),
) -> std::result::Result<VectorFit, String> {
    progress(0.0);
    let mut r = req.clone();
    r.read.mag_instance = Some(stem.to_string());
    let mut loaded = pipeline::load_log(bytes, file_name, &r).map_err(|e| e.message)?;
    let total = table.total_field_nt.as_ref();
    // A measured total field holds the diurnal, and so does one given as a number (the field at
    // its time): nothing is added to either.
    let diurnal = (table.diurnal_nt.as_ref())
        .filter(|_| total.is_none() && r.reference.total_field_nt.is_none());
    let l = &loaded.value;
    let chosen = match (total, diurnal) {
        (Some(t), _) => Some((
            total_field_reference(&l.field, &l.log, table, &t.values),
            "survey_reference_total_field",
            format!(
                "the vector fit's reference is the measured total field '{}' along the \
                 reference's direction",
                t.column
            ),
            t.column.as_str(),
        )),
        (None, Some(d)) => Some((
            diurnal_reference(&l.field, &l.log, table, &d.values),
            "survey_reference_diurnal",
            format!(
                "the vector fit's reference is the reference field plus the diurnal '{}' along \
                 its direction",
                d.column
            ),
            d.column.as_str(),
        )),
        (None, None) => None,
    };
    if let Some((field, code, message, column)) = chosen {
        loaded.value.field = field;
        loaded
            .warnings
            .push(Warning::info(code, message).with("column", column));
    }
    let (log, field) = (loaded.value.log.clone(), loaded.value.field.clone());
    let outcome =
        pipeline::fit_loaded(vec![loaded], &r, &mut |_, f| progress(f)).map_err(|e| e.message)?;
    let model = outcome.report.model.to_model().map_err(|e| e.message)?;
    Ok(VectorFit {
        stem: stem.to_string(),
        log,
        field,
        outcome,
        model,
    })
}

/// The body-frame vectors the direction cosines come from, per table row (NaN where the source
/// has no value).
fn cosine_vectors(
    source: CosineSource,
    table: &SurveyTable,
    raw: &[Vector3<f64>],
    fitted: Option<(&Log, &Model, &ReferenceField)>,
) -> Result<Vec<Vector3<f64>>> {
    let nan = Vector3::repeat(f64::NAN);
    match (source, fitted) {
        (CosineSource::Fluxgate, _) => Ok(raw.to_vec()),
        (CosineSource::CompensatedFluxgate, Some((log, model, _))) => {
            let bound = model.bind(log)?;
            let mut scratch = Vec::new();
            Ok(rows_to_samples(table, log)
                .into_iter()
                .map(|k| k.map_or(nan, |k| bound_body(&bound, k, &mut scratch)))
                .collect())
        }
        (CosineSource::Attitude, Some((log, _, field))) => Ok(rows_to_samples(table, log)
            .into_iter()
            .map(|k| {
                k.map_or(nan, |k| {
                    log.q_ned_from_body[k].inverse_transform_vector(&field.at(k))
                })
            })
            .collect()),
        (s, None) => Err(Error::invalid(format!(
            "the {} direction cosines need the fluxgate's vector fit, which could not run on \
             this file (see the diagnostics); use --tl-cosines fluxgate",
            s.name()
        ))),
    }
}

fn bound_body(bound: &BoundModel<'_>, k: usize, scratch: &mut Vec<f64>) -> Vector3<f64> {
    bound.body(k, scratch)
}

/// Roll, pitch, yaw per table row from a log's attitude (NaN where the log has no sample).
fn attitude_rows(table: &SurveyTable, log: &Log) -> [Vec<f64>; 3] {
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    for k in rows_to_samples(table, log) {
        let (r, p, y) = k.map_or((f64::NAN, f64::NAN, f64::NAN), |k| {
            attitude::aerospace_from_q(&log.q_ned_from_body[k])
        });
        out[0].push(r);
        out[1].push(p);
        out[2].push(y);
    }
    out
}

/// The fluxgates a survey fit reads: the request's `vectors` (default: the triple the reader
/// picks), then each fluxgate a scalar is paired with that is not among them.
fn fluxgate_stems(
    text: &SurveyText<'_>,
    file_name: &str,
    survey: &SurveyRequest,
    pairs: &[(String, Option<String>)],
) -> Result<Vec<String>> {
    let mut stems = match survey.vectors.is_empty() {
        false => survey.vectors.clone(),
        true => default_stem(&text.bytes, &text.read, file_name)?,
    };
    for stem in pairs.iter().filter_map(|(_, p)| p.as_ref()) {
        let n = table_reader::normalise(stem);
        if !stems.iter().any(|s| table_reader::normalise(s) == n) {
            stems.push(stem.clone());
        }
    }
    Ok(stems)
}

/// The table's fluxgate a paired stem names (names compared as the table reader compares them;
/// every paired stem was read, so one matches).
fn vector_index(table: &SurveyTable, stem: &str) -> usize {
    let n = table_reader::normalise(stem);
    table
        .vectors
        .iter()
        .position(|v| table_reader::normalise(&v.stem) == n)
        .unwrap_or(0)
}

/// The vector fit of each fluxgate of the table that can have one; each one skipped adds a
/// `survey_vector_fit_skipped` info saying why. Progress runs as `vector_fit:STEM` across
/// [`VECTOR_FITS_PROGRESS`], each fluxgate an equal share.
fn fit_fluxgates(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
    table: &SurveyTable,
    warnings: &mut Vec<Warning>,
    progress: &mut dyn FnMut(&str, f64),
) -> Vec<VectorFit> {
    let mut fits = Vec::new();
    let [start, end] = VECTOR_FITS_PROGRESS;
    let share = (end - start) / table.vectors.len().max(1) as f64;
    for (k, v) in table.vectors.iter().enumerate() {
        let stem = reader_stem(&v.columns[0]);
        let stage = format!("vector_fit:{stem}");
        let base = start + share * k as f64;
        let mut sub = |f: f64| progress(&stage, base + share * f.clamp(0.0, 1.0));
        match vector_fit(bytes, file_name, req, &stem, table, &mut sub) {
            Ok(f) => fits.push(f),
            Err(why) => warnings.push(
                Warning::info(
                    "survey_vector_fit_skipped",
                    format!(
                        "no vector fit of fluxgate {stem}: {why}; the Tolles–Lawson fit needs \
                         neither attitude nor reference and runs on its own"
                    ),
                )
                .with("fluxgate", stem.as_str()),
            ),
        }
    }
    fits
}

/// The direction-cosine vectors of one fluxgate, and where they came from.
#[derive(Clone)]
struct Cosines {
    source: CosineSource,
    chosen_by: &'static str,
    b_body_nt: Vec<Vector3<f64>>,
}

impl Cosines {
    /// Fluxgate `j`'s cosines: the source asked for, else compensated by its vector fit when
    /// it has one, else raw.
    fn of(
        asked: Option<CosineSource>,
        table: &SurveyTable,
        j: usize,
        fit: Option<&VectorFit>,
    ) -> Result<Cosines> {
        let (source, chosen_by) = match (asked, fit) {
            (Some(s), _) => (s, "given"),
            (None, Some(_)) => (CosineSource::CompensatedFluxgate, "vector fit available"),
            (None, None) => (CosineSource::Fluxgate, "no vector fit"),
        };
        let context = fit.map(|f| (&f.log, &f.model, &f.field));
        let b_body_nt = cosine_vectors(source, table, &table.vectors[j].values_nt, context)?;
        Ok(Cosines {
            source,
            chosen_by,
            b_body_nt,
        })
    }
}

/// The survey report with vector fits: the first fluxgate's fit (`first_stem`, else the first
/// fitted) in the top-level fields, every fitted fluxgate in `compasses` (and its series in
/// `series_by_compass`) when there are several, the Tolles–Lawson entries and series, and the
/// survey's diagnostics.
fn with_fluxgates(
    mut fits: Vec<VectorFit>,
    first_stem: &str,
    entries: Vec<TollesLawsonJson>,
    series: Vec<TollesLawsonSeries>,
    warnings: Vec<Warning>,
) -> SurveyOutcome {
    let top = fits.iter().position(|f| f.stem == first_stem).unwrap_or(0);
    let first = fits.remove(top);
    fits.insert(0, first);
    let compasses: Vec<crate::report::CompassJson> = fits
        .iter()
        .map(|f| {
            let label = format!("fluxgate {}", f.stem);
            crate::report::CompassJson::of(&f.outcome.report, &f.stem, &label)
        })
        .collect();
    let by_compass: Vec<_> = fits
        .iter()
        .map(|f| {
            let mut s = f.outcome.series.clone();
            s.tolles_lawson = series.clone();
            s
        })
        .collect();
    let several = fits.len() > 1;
    let mut outcome = fits.swap_remove(0).outcome;
    if several {
        outcome.report.compasses = compasses;
        outcome.series_by_compass = by_compass;
    }
    outcome.report.tolles_lawson = entries;
    outcome
        .report
        .warnings
        .extend(warnings.iter().map(|w| w.to_string()));
    outcome
        .report
        .diagnostics
        .extend(warnings.iter().map(DiagnosticJson::from));
    outcome.series.tolles_lawson = series.clone();
    if let Some(s) = outcome.series_by_input.first_mut() {
        s.tolles_lawson = series.clone();
    }
    outcome.warnings.extend(warnings.iter().cloned());
    SurveyOutcome {
        vector: Some(outcome),
        tl_only: None,
        tolles_lawson_series: series,
        warnings,
    }
}

/// Reads a survey file's table, runs the vector fit of each fluxgate it can, and the
/// Tolles–Lawson fit of each scalar; `progress(stage, fraction)` hears each stage (see the
/// module's "Progress").
pub fn fit_survey(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
    survey: &SurveyRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<SurveyOutcome> {
    if survey.scalars.is_empty() {
        return Err(Error::invalid(
            "a survey fit needs at least one scalar magnetometer; name it with --scalar NAME",
        ));
    }
    progress("reading", 0.0);
    let Parsed {
        value: text,
        warnings: text_warnings,
    } = survey_text(bytes, file_name, &req.read)?;
    let pairs = survey.pairs()?;
    let stems = fluxgate_stems(&text, file_name, survey, &pairs)?;
    let Parsed {
        value: table,
        mut warnings,
    } = table_reader::read_survey(
        &text.bytes,
        file_name,
        &text.read,
        &SurveyColumns {
            scalars: pairs.iter().map(|(s, _)| s.clone()).collect(),
            vectors: stems,
            total_field: survey.total_field.clone(),
            currents: survey.current_terms()?,
        },
    )?;
    // The rate to a micro-hertz: the text's time stamps (0.1 s steps summed) leave a rounding
    // error in the last digits that would show in every message quoting the Nyquist frequency.
    let rate_hz = (1e6 / table.median_interval_s()).round() / 1e6;
    if !rate_hz.is_finite() {
        return Err(Error::invalid(format!(
            "{file_name}: the time column '{}' does not increase, so the sample rate the \
             band-pass needs is unknown",
            table.time_column
        )));
    }
    let settings = survey.settings(rate_hz)?;
    let asked = survey.cosines()?;
    if let Some(d) = &table.diurnal_nt {
        warnings.push(
            Warning::info(
                "survey_diurnal_column",
                format!(
                    "the diurnal is taken from the column '{}': the per-line figures gain the \
                     diurnal-corrected spread, and apply writes <scalar>_dc_nt = \
                     <scalar>_comp_nt − {}",
                    d.column, d.column
                ),
            )
            .with("column", d.column.as_str()),
        );
    }
    let fits = fit_fluxgates(bytes, file_name, req, &table, &mut warnings, progress);
    if fits.is_empty() {
        // Otherwise the vector fit's own reading of the file already said this.
        warnings.extend(text_warnings);
    }
    let fit_of = |j: usize| {
        let stem = reader_stem(&table.vectors[j].columns[0]);
        fits.iter().find(|f| f.stem == stem)
    };
    let mut cosines: Vec<Option<Cosines>> = vec![None; table.vectors.len()];
    let truth = table.total_field_nt.as_ref();
    let line = table.line.as_ref().map(|l| l.values.as_slice());
    let currents: Vec<&[f64]> = table.currents.iter().map(|c| c.values.as_slice()).collect();
    // Without a vector fit (no reference, or one refused) the box's manoeuvres are still found
    // in the file's attitude, read as the vector fit would have read it; a file without
    // attitude has none (its reader's complaint is already the skipped fit's reason).
    let unfitted_attitude = match fits.is_empty() {
        true => log::read_log(&text.bytes, file_name, &text.read)
            .ok()
            .map(|l| attitude_rows(&table, &l.value)),
        false => None,
    };
    let mut entries = Vec::new();
    let mut series = Vec::new();
    let tl_share = (1.0 - VECTOR_FITS_PROGRESS[1]) / table.scalars.len().max(1) as f64;
    for (i, (scalar, (_, paired))) in table.scalars.iter().zip(&pairs).enumerate() {
        progress(
            &format!("tolles_lawson:{}", scalar.name),
            VECTOR_FITS_PROGRESS[1] + tl_share * i as f64,
        );
        let j = paired.as_deref().map_or(0, |p| vector_index(&table, p));
        let fit = fit_of(j);
        if cosines[j].is_none() {
            cosines[j] = Some(Cosines::of(asked, &table, j, fit)?);
        }
        let c = cosines[j].as_ref().expect("just made");
        let attitude = (fit.or(fits.first()).map(|f| attitude_rows(&table, &f.log)))
            .or_else(|| unfitted_attitude.clone());
        let truth_here = truth.filter(|t| t.column != scalar.column);
        let data = SensorData {
            time_s: &table.time_s,
            b_body_nt: &c.b_body_nt,
            scalar_nt: &scalar.values,
            line,
            attitude_rad: attitude.as_ref().map(|[r, p, y]| [&r[..], &p[..], &y[..]]),
            truth_nt: truth_here.map(|t| t.values.as_slice()),
            currents: &currents,
            diurnal_nt: table.diurnal_nt.as_ref().map(|d| d.values.as_slice()),
        };
        let cal = calibrate::calibrate(&data, &survey.selection(), &settings)
            .map_err(|e| Error::new(e.kind, format!("{}: {}", scalar.name, e.message)))?;
        warnings.extend(cal.warnings.into_iter().map(|w| w.at(scalar.name.clone())));
        let cal = cal.value;
        series.push(TollesLawsonSeries::new(
            &scalar.name,
            &table.time_s,
            &scalar.values,
            &cal.compensated_nt,
            req.plot_buckets.unwrap_or(1500),
        ));
        entries.push(entry(
            &table,
            scalar,
            &table.vectors[j],
            (c.source, c.chosen_by),
            fit.filter(|_| c.source == CosineSource::CompensatedFluxgate)
                .map(|f| ModelJson::from_model(&f.model)),
            truth_here.map_or("none".to_string(), |t| t.column.clone()),
            survey,
            &cal,
        ));
    }
    progress("done", 1.0);
    let first_stem = reader_stem(&table.vectors[0].columns[0]);
    if !fits.is_empty() {
        return Ok(with_fluxgates(fits, &first_stem, entries, series, warnings));
    }
    let vector_fit = warnings
        .iter()
        .find(|w| w.code == "survey_vector_fit_skipped")
        .map_or("not run".to_string(), |w| w.message.clone());
    Ok(SurveyOutcome {
        vector: None,
        tl_only: Some(TlOnlyReport {
            schema: TL_ONLY_SCHEMA.into(),
            magcomp_version: env!("CARGO_PKG_VERSION").into(),
            vector_fit,
            input: TlInputJson {
                file_name: file_name.to_string(),
                samples: table.len(),
                time_span_s: table
                    .time_s
                    .first()
                    .zip(table.time_s.last())
                    .map(|(a, b)| [*a, *b]),
            },
            warnings: warnings.iter().map(|w| w.to_string()).collect(),
            diagnostics: warnings.iter().map(DiagnosticJson::from).collect(),
            tolles_lawson: entries,
        }),
        tolles_lawson_series: series,
        warnings,
    })
}

/// The fluxgate the reader picks when none is named.
pub fn default_stem(bytes: &[u8], read: &log::ReadOptions, file_name: &str) -> Result<Vec<String>> {
    let layout = log::delimited::layout(bytes, read)?.value;
    let group = layout
        .mapping
        .magnetometers
        .iter()
        .find(|g| g.selected)
        .or(layout.mapping.magnetometers.first())
        .ok_or_else(|| {
            Error::invalid(format!(
                "{file_name}: no fluxgate (x/y/z triple) was found for the Tolles–Lawson \
                 direction cosines; name one with --tl-vector STEM"
            ))
        })?;
    Ok(vec![reader_stem(&group.columns[0])])
}

/// The grade of a sensor's compensation and its reasons.
fn grade(cal: &SensorCalibration) -> (String, Vec<String>) {
    let m = &cal.metrics;
    let mut reasons = Vec::new();
    let ir = m.improvement_ratio;
    let grade = if !(ir >= 1.0) {
        reasons.push(format!(
            "The improvement ratio is {ir:.2}: the compensation adds more interference than it \
             removes."
        ));
        "do_not_use"
    } else if ir < 2.0 || m.fom_after_nt.is_none() {
        if ir < 2.0 {
            reasons.push(format!(
                "The improvement ratio is only {ir:.2}; check the calibration data."
            ));
        }
        if m.fom_after_nt.is_none() {
            reasons.push(
                "No box manoeuvres were found, so there is no figure of merit to judge by."
                    .to_string(),
            );
        }
        "review"
    } else {
        reasons.push(format!("The improvement ratio is {ir:.1}."));
        "use"
    };
    (grade.to_string(), reasons)
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// One report entry.
#[allow(clippy::too_many_arguments)]
fn entry(
    table: &SurveyTable,
    scalar: &table_reader::NamedSeries,
    vector: &table_reader::NamedVectors,
    (source, chosen_by): (CosineSource, &str),
    vector_model: Option<ModelJson>,
    per_line_truth: String,
    survey: &SurveyRequest,
    cal: &SensorCalibration,
) -> TollesLawsonJson {
    let model: &TollesLawson = &cal.model;
    let s = &model.settings;
    let t = |k: usize| table.time_s[k.min(table.len() - 1)];
    let m = &cal.metrics;
    let (grade, grade_reasons) = grade(cal);
    TollesLawsonJson {
        scalar: scalar.name.clone(),
        column: scalar.column.clone(),
        vector: vector.stem.clone(),
        cosine_source: source.name().to_string(),
        cosine_source_chosen_by: chosen_by.to_string(),
        vector_model,
        terms: model.terms.names(),
        coefficients: model.coefficients.clone(),
        lambda: model.lambda,
        lambda_chosen_by: if model.lambda_standardised {
            "validation"
        } else {
            "given"
        }
        .into(),
        lambda_standardised: model.lambda_standardised,
        band_hz: s.filter().ok().flatten().map(|_| [s.low_hz, s.high_hz]),
        poles: s.poles,
        rate_hz: s.rate_hz,
        trim: s.trim,
        calibration: TlCalibrationJson {
            lines: survey.lines.clone(),
            windows_s: survey.windows_s.clone(),
            segments_s: cal
                .segments
                .iter()
                .map(|r| [t(r.start), t(r.end - 1)])
                .collect(),
            samples: model.fit_samples,
        },
        manoeuvres: cal
            .manoeuvres
            .iter()
            .map(|mv| ManoeuvreJson {
                axis: mv.axis.name().into(),
                heading_deg: mv.heading_rad.to_degrees(),
                start_s: t(mv.start),
                end_s: t(mv.end.saturating_sub(1)),
                swing_deg: mv.swing_rad.to_degrees(),
            })
            .collect(),
        before: TlFiguresJson {
            fom_nt: m.fom_before_nt,
            noise_nt: finite(m.noise_before_nt),
            std_nt: finite(m.std_bp_before_nt),
        },
        after: TlFiguresJson {
            fom_nt: m.fom_after_nt,
            noise_nt: finite(m.noise_after_nt),
            std_nt: finite(m.std_bp_after_nt),
        },
        improvement_ratio: finite(m.improvement_ratio),
        per_line_truth,
        diurnal_column: table.diurnal_nt.as_ref().map(|d| d.column.clone()),
        per_line: cal
            .per_line
            .iter()
            .map(|l| TlLineJson {
                line: l.line,
                samples: l.samples,
                std_before_nt: finite(l.std_before_nt),
                std_after_nt: finite(l.std_after_nt),
                std_after_dc_nt: l.std_after_dc_nt.and_then(finite),
            })
            .collect(),
        grade,
        grade_reasons,
    }
}

/// The Tolles–Lawson model of a report entry, as the fit made it.
pub fn model_of(entry: &TollesLawsonJson) -> Result<TollesLawson> {
    let terms = TermSet::parse(&terms_spec(&entry.terms)?)?;
    if terms.names() != entry.terms || entry.coefficients.len() != entry.terms.len() {
        return Err(Error::invalid(format!(
            "the Tolles–Lawson entry of {} has {} coefficients for the terms {:?}; it is not a \
             report magcomp wrote",
            entry.scalar,
            entry.coefficients.len(),
            entry.terms
        )));
    }
    let (low_hz, high_hz) = entry.band_hz.map_or((0.0, f64::INFINITY), |b| (b[0], b[1]));
    Ok(TollesLawson {
        terms: terms.clone(),
        coefficients: entry.coefficients.clone(),
        lambda: entry.lambda,
        lambda_standardised: entry.lambda_standardised,
        settings: TlSettings {
            terms,
            lambda: Lambda::Fixed(entry.lambda),
            low_hz,
            high_hz,
            poles: entry.poles,
            trim: entry.trim,
            rate_hz: entry.rate_hz,
        },
        fit_samples: entry.calibration.samples,
    })
}

/// The group list that gives these term names back.
fn terms_spec(names: &[String]) -> Result<String> {
    let has = |n: &str| names.iter().any(|t| t == n);
    let mut groups = Vec::new();
    if has("u_x") {
        groups.push("permanent");
    }
    if has("induced_zz") {
        groups.push("induced");
    } else if has("induced_xx") {
        groups.push("induced5");
    }
    if has("eddy_zz") {
        groups.push("eddy");
    } else if has("eddy_xx") {
        groups.push("eddy8");
    }
    if has("bias") {
        groups.push("bias");
    }
    let currents = names.iter().filter(|t| t.starts_with("current:"));
    let groups: Vec<&str> = groups
        .into_iter()
        .chain(currents.map(String::as_str))
        .collect();
    if groups.is_empty() {
        return Err(Error::invalid(format!(
            "the Tolles–Lawson terms {names:?} are not ones magcomp writes"
        )));
    }
    Ok(groups.join(","))
}

/// `x − d` per table row, the diurnal-corrected value (see the module docs), when the table has
/// a diurnal.
fn diurnal_corrected(table: &SurveyTable, x: &[f64]) -> Option<Vec<f64>> {
    let d = table.diurnal_nt.as_ref()?;
    Some(x.iter().zip(&d.values).map(|(x, d)| x - d).collect())
}

/// The compensated columns of each Tolles–Lawson entry: `(<scalar>_comp_nt, table row values)`,
/// computed by [`TollesLawson::compensate`] on the table the file gives, each followed by
/// `(<scalar>_dc_nt, values)`, the diurnal-corrected one, when the file has a diurnal.
pub fn compensated_columns(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
    entries: &[TollesLawsonJson],
) -> Result<Parsed<(SurveyTable, Vec<(String, Vec<f64>)>)>> {
    let mut cols = SurveyColumns::default();
    let models = entries.iter().map(model_of).collect::<Result<Vec<_>>>()?;
    for (e, m) in entries.iter().zip(&models) {
        cols.scalars.push(e.scalar.clone());
        cols.vectors.push(e.vector.clone());
        for c in &m.terms.currents {
            if !cols.currents.contains(c) {
                cols.currents.push(c.clone());
            }
        }
    }
    let Parsed {
        value: text,
        mut warnings,
    } = survey_text(bytes, file_name, &req.read)?;
    let (bytes, read) = (&text.bytes[..], &text.read);
    let Parsed {
        value: table,
        warnings: w,
    } = table_reader::read_survey(bytes, file_name, read, &cols)?;
    warnings.extend(w);
    let mut out = Vec::new();
    let mut logs: HashMap<String, Log> = HashMap::new();
    for (i, (e, model)) in entries.iter().zip(&models).enumerate() {
        let source = match e.cosine_source.as_str() {
            "fluxgate" => CosineSource::Fluxgate,
            "compensated_fluxgate" => CosineSource::CompensatedFluxgate,
            _ => CosineSource::Attitude,
        };
        let raw = &table.vectors[i].values_nt;
        let b = match source {
            CosineSource::Fluxgate => raw.clone(),
            _ => {
                // Each fluxgate's log is read once, however many entries take their cosines
                // from it.
                let stem = reader_stem(&table.vectors[i].columns[0]);
                if !logs.contains_key(&stem) {
                    let mut read = read.clone();
                    read.mag_instance = Some(stem.clone());
                    let Parsed { value, warnings: w } = log::read_log(bytes, file_name, &read)?;
                    warnings.extend(w);
                    logs.insert(stem.clone(), value);
                }
                let log = &logs[&stem];
                let (vector_model, field) = match source {
                    CosineSource::CompensatedFluxgate => {
                        let m = e.vector_model.as_ref().ok_or_else(|| {
                            Error::invalid(format!(
                                "the Tolles–Lawson entry of {} uses the compensated fluxgate \
                                 but holds no vector_model",
                                e.scalar
                            ))
                        })?;
                        (m.to_model()?, ReferenceField::Constant(Vector3::zeros()))
                    }
                    // The attitude source needs the reference the fit used (give the same
                    // reference options) and no vector model; any affine one binds.
                    _ => {
                        let r = reference::resolve(log, &req.reference)?;
                        warnings.extend(r.warnings);
                        let identity = Model::affine(
                            crate::model::Rung::Offsets,
                            nalgebra::Matrix3::identity(),
                            Vector3::zeros(),
                        )?;
                        (identity, r.value.0)
                    }
                };
                cosine_vectors(source, &table, raw, Some((log, &vector_model, &field)))?
            }
        };
        // The model's current columns in its terms' order (each was read by its name).
        let currents: Vec<&[f64]> = model
            .terms
            .currents
            .iter()
            .filter_map(|c| table.currents.iter().find(|t| &t.name == c))
            .map(|t| t.values.as_slice())
            .collect();
        let comp = calibrate::compensate_all(model, &b, &table.scalars[i].values, &currents);
        let dc = diurnal_corrected(&table, &comp);
        out.push((format!("{}_comp_nt", e.scalar), comp));
        if let Some(dc) = dc {
            out.push((format!("{}_dc_nt", e.scalar), dc));
        }
    }
    Ok(Parsed {
        value: (table, out),
        warnings,
    })
}

/// Reads the Tolles–Lawson entries of a report (either kind); empty when it has none.
pub fn entries_from_json(json: &str) -> Result<Vec<TollesLawsonJson>> {
    #[derive(Deserialize)]
    struct Entries {
        #[serde(default)]
        tolles_lawson: Vec<TollesLawsonJson>,
    }
    serde_json::from_str::<Entries>(json)
        .map(|e| e.tolles_lawson)
        .map_err(|e| {
            Error::invalid(format!(
                "the report's tolles_lawson entries cannot be read: {e}; use a report written by \
                 `magcomp fit --scalar … --out`"
            ))
        })
}

/// `magcomp apply` for a report with Tolles–Lawson entries: the vector apply's CSV (when the
/// report has a vector model and the file its attitude) with `<scalar>_comp_nt` appended to each
/// row, else every data row of the input with those columns appended.
pub fn apply_survey(
    bytes: &[u8],
    file_name: &str,
    report_json: &str,
    req: &FitRequest,
) -> Result<pipeline::ApplyOutcome> {
    let entries = entries_from_json(report_json)?;
    // An HDF5 file is applied as its CSV: the output keeps every dataset as a column.
    let Parsed {
        value: text,
        warnings: mut text_warnings,
    } = survey_text(bytes, file_name, &req.read)?;
    let req = &FitRequest {
        read: text.read.clone(),
        ..req.clone()
    };
    let bytes = &text.bytes[..];
    let Parsed {
        value: (table, columns),
        warnings,
    } = compensated_columns(bytes, file_name, req, &entries)?;
    text_warnings.extend(warnings);
    let warnings = text_warnings;
    let by_row: HashMap<usize, usize> = table
        .source_rows
        .iter()
        .enumerate()
        .map(|(k, r)| (*r, k))
        .collect();
    let has_vector = serde_json::from_str::<serde_json::Value>(report_json)
        .map(|v| v.get("model").is_some_and(|m| !m.is_null()))
        .unwrap_or(false);
    let (dialect, lines) = log::delimited::source_lines(bytes, &req.read)?;
    let sep = match dialect.delimiter {
        log::delimited::Delimiter::Byte(b) => b as char,
        log::delimited::Delimiter::Whitespace => ' ',
    };
    let names: String = columns.iter().map(|(n, _)| format!("{sep}{n}")).collect();
    let value_text = |k: Option<usize>| -> String {
        columns
            .iter()
            .map(|(_, v)| match k.map(|k| v[k]).filter(|v| v.is_finite()) {
                Some(v) => format!("{sep}{v}"),
                None => format!("{sep}NaN"),
            })
            .collect()
    };
    let mut out = String::new();
    let mut outcome = if has_vector {
        let mut o = pipeline::apply_bytes(bytes, file_name, report_json, req)?;
        let log = log::read_log(bytes, file_name, &req.read)?.value;
        let rows = log.source_rows.clone().unwrap_or_default();
        for (i, line) in o.csv.lines().enumerate() {
            out.push_str(line);
            if i == 0 {
                out.push_str(&names);
            } else {
                let row = rows.get(i - 1).and_then(|r| by_row.get(r)).copied();
                out.push_str(&value_text(row));
            }
            out.push('\n');
        }
        o.csv = std::mem::take(&mut out);
        o
    } else {
        if let Some(h) = dialect.header_line.and_then(|i| lines.get(i)) {
            out.push_str(&String::from_utf8_lossy(h));
        }
        out.push_str(&names);
        out.push('\n');
        for (k, &row) in table.source_rows.iter().enumerate() {
            if let Some(line) = lines.get(row) {
                out.push_str(&String::from_utf8_lossy(line));
            }
            out.push_str(&value_text(Some(k)));
            out.push('\n');
        }
        let stem = file_name
            .rsplit_once('.')
            .map(|(s, _)| s)
            .unwrap_or(file_name);
        pipeline::ApplyOutcome {
            csv: out,
            file_name: format!("{stem}-compensated.csv"),
            xyz: None,
            xyz_file_name: None,
            metrics: None,
            warnings: Vec::new(),
        }
    };
    // Geosoft XYZ input: the input's own layout (with the vector columns when there are some)
    // and the compensated scalar columns appended; every line keeps its index, so the table's
    // rows name the lines.
    let tl_columns: Vec<crate::survey::xyz::LineColumn<'_>> = columns
        .iter()
        .map(|(name, values)| crate::survey::xyz::LineColumn {
            name,
            lines: &table.source_rows,
            values,
        })
        .collect();
    let base = outcome
        .xyz
        .take()
        .map_or_else(|| bytes.to_vec(), String::into_bytes);
    outcome.xyz = pipeline::input_layout_xyz(&base, &req.read, &tl_columns);
    outcome.xyz_file_name = outcome.xyz.as_ref().map(|_| {
        let stem = file_name.rsplit_once('.').map_or(file_name, |(s, _)| s);
        format!("{stem}-compensated.xyz")
    });
    outcome.warnings.extend(warnings);
    outcome.warnings = distinct(std::mem::take(&mut outcome.warnings));
    Ok(outcome)
}

/// Each warning once, in the order of first appearance: the same code, message and location
/// state one fact. Apply reads the file with the table reader, the log reader (once per
/// fluxgate whose cosines need the log) and the vector apply, and each reports what it finds in
/// the same text; sharing one parse between them would need the vector apply, which the page
/// calls on its own, to take a parsed log, so the repeats are dropped here instead.
fn distinct(warnings: Vec<Warning>) -> Vec<Warning> {
    let mut seen = std::collections::HashSet::new();
    warnings
        .into_iter()
        .filter(|w| seen.insert((w.code, w.message.clone(), w.location.clone())))
        .collect()
}
