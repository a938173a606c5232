//! Fit orchestration: logs read and referenced go through the estimator and the one scoring pass
//! per input, and come back as the report and plot series (`fit_logs`); the entry points from
//! bytes, files and streams (`fit_bytes*`, `fit_files_with_progress`, `fit_stream`) and the
//! readers' warnings carried into the report (`fit_loaded`). Progress runs 0 → 1: reading and
//! reference up to [`FITTING_PROGRESS`], the estimator to [`SCORING_PROGRESS`], the scoring pass
//! to 1.

use super::assemble::assemble_report;
use super::inputs::{add_loadable_series, model_for_input, sanity_of};
use super::{fit_reference, load_log, with_reference, FitRequest, FitSettings, LoadedLog};
use crate::ellipsoid;
use crate::error::{Error, Parsed, Result, Warning};
use crate::estimate;
use crate::log;
use crate::report::{DiagnosticJson, Report};
use crate::scoring;
use crate::series::Series;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// A fit's report, its plot series, and the warnings of reading and reference resolution with
/// their locations (the report's `warnings` has all warnings as text).
#[derive(Debug, Clone, Serialize)]
pub struct FitOutcome {
    pub report: Report,
    /// The plot series of the first input.
    pub series: Series,
    /// The plot series of every input (the first is `series` again).
    pub series_by_input: Vec<Series>,
    /// With several compasses, each compass's series of the first input (the first is `series`
    /// again); empty for one compass.
    pub series_by_compass: Vec<Series>,
    pub warnings: Vec<Warning>,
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
    // refused for another reason, so the sanity check runs first and rides along with any refusal.
    let (sanity, inclination) = sanity_of(logs);
    let inputs: Vec<estimate::Input<'_>> = logs
        .iter()
        .map(|l| estimate::Input {
            log: &l.log,
            reference: fit_reference(&l.field),
            name: &l.file_name,
        })
        .collect();
    let est =
        estimate::estimate_with_progress(&inputs, &options, &mut |f| progress(ESTIMATOR_SHARE * f))
            .map_err(|mut e| {
                for note in &inclination {
                    e.message = format!("{}. Also: {note}", e.message);
                }
                e
            })?;
    progress(ESTIMATOR_SHARE);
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
        progress(ESTIMATOR_SHARE + (1.0 - ESTIMATOR_SHARE) * (i + 1) as f64 / logs.len() as f64);
    }
    let mut report = assemble_report(
        logs,
        &est,
        settings,
        &options,
        inclination,
        sanity,
        &baseline,
        &mut scored,
    )?;
    // The verdict on the file a pilot would load, judged through the firmware emulation, and
    // that file's lines on the first input's plots.
    let (verdict, loaded) =
        crate::firmware::export::report_verdict(&report, &logs[0].log, &logs[0].field);
    report.verdict = Some(verdict);
    let mut series: Vec<Series> = scored.into_iter().map(|s| s.series).collect();
    add_loadable_series(&mut series[0], &logs[0], loaded, plot_buckets);
    progress(1.0);
    Ok((report, series))
}

/// The most samples the ellipsoid baseline and its Procrustes rotation are fitted on (an even
/// subsample), see [`baseline_fit`].
pub const BASELINE_FIT_SAMPLES: usize = 50_000;

/// The ellipsoid baseline of a log and its Procrustes rotation, both fitted on an even subsample
/// of at most [`BASELINE_FIT_SAMPLES`] samples: a quadric of nine parameters is fixed by that
/// many samples to far better than the baseline's own error, and the scoring pass then scores it
/// on an even subsample of at most [`scoring::BASELINE_SAMPLES`].
fn baseline_fit(l: &LoadedLog) -> Result<(ellipsoid::Ellipsoid, Option<Matrix3<f64>>)> {
    let log = &l.log;
    let n = log.len().min(log.q_ned_from_body.len());
    let stride = n.div_ceil(BASELINE_FIT_SAMPLES).max(1);
    let picks: Vec<usize> = (0..n).step_by(stride).collect();
    let mag: Vec<Vector3<f64>> = picks.iter().map(|&k| log.mag_body_nt[k]).collect();
    let q: Vec<_> = picks.iter().map(|&k| log.q_ned_from_body[k]).collect();
    let e = ellipsoid::fit_ellipsoid(&mag, l.mean_f_nt)?;
    let rotation = ellipsoid::procrustes_rotation(&e, &mag, &q, |j| l.field.at(picks[j]));
    Ok((e, rotation))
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
/// [`fit_bytes_with_progress`] on delimited text parsed while it arrived: `stream` was given the
/// whole file by [`log::delimited::stream::Stream::push`]. The same outcome as on the bytes.
///
/// With `describe`, the outcome comes with [`inspect`](super::inspect)'s description of the file (options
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

/// The progress fraction at which the `"fitting"` stage begins: reading and resolving the
/// references take the part before it.
pub const FITTING_PROGRESS: f64 = 0.6;

/// The share of [`fit_logs`]' own progress (0 → 1) that the estimator takes; the scoring pass
/// takes the rest.
pub const ESTIMATOR_SHARE: f64 = 0.8;

/// The progress fraction of the `"fitting"` stage at which the estimator is done and the scoring
/// pass begins.
pub const SCORING_PROGRESS: f64 = FITTING_PROGRESS + (1.0 - FITTING_PROGRESS) * ESTIMATOR_SHARE;

/// Reads several logs of one vehicle, resolves each one's reference and fits one model to all.
pub fn fit_files_with_progress(
    files: &[(&[u8], &str)],
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    if files.is_empty() {
        return Err(Error::invalid("no file to fit"));
    }
    // Autopilot logs (and `mag_instance` `all`) fit every compass (`super::compasses`).
    if super::compasses::wanted(files, &req.read) {
        return super::compasses::fit_files(files, req, progress);
    }
    progress("reading", 0.0);
    let mut loaded = Vec::with_capacity(files.len());
    for (i, (bytes, name)) in files.iter().enumerate() {
        loaded.push(load_log(bytes, name, &req.for_input(i))?);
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
    progress("fitting", FITTING_PROGRESS);
    let (mut report, series_by_input) = fit_logs(
        &logs,
        &req.fit,
        req.plot_buckets.unwrap_or(1500),
        &mut |f| progress("fitting", FITTING_PROGRESS + (1.0 - FITTING_PROGRESS) * f),
    )?;
    // Several logs: the joint fit checked against each log's own (`super::joint`).
    if logs.len() > 1 {
        warnings.extend(super::joint::check(&logs, &req.fit, &mut report)?);
    }
    let mut all: Vec<String> = warnings.iter().map(|w| w.to_string()).collect();
    all.append(&mut report.warnings);
    report.warnings = all;
    let mut all: Vec<DiagnosticJson> = warnings.iter().map(DiagnosticJson::from).collect();
    all.append(&mut report.diagnostics);
    report.diagnostics = all;
    super::compasses::name_the_compass(&mut report, &req.read, &logs[0].log);
    progress("done", 1.0);
    Ok(FitOutcome {
        report,
        series: series_by_input[0].clone(),
        series_by_input,
        series_by_compass: Vec::new(),
        warnings,
    })
}
