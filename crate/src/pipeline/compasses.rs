//! Every magnetometer of a log at once: each fitted with its own model and verdict, in one
//! report (`report.compasses`, the first also in the top-level fields).
//!
//! Which magnetometers: with `mag_instance` `all`, or by default for an autopilot's binary log
//! (ArduPilot DataFlash, PX4 ULog), every magnetometer the log holds, one per physical compass: DataFlash
//! every `MAG` instance (`MAG`, `MAG:1`, or `MAG2`, `MAG3` in old logs); ULog every instance of
//! the topic a fit uses by default (`vehicle_magnetometer:0`, `vehicle_magnetometer:1`), since
//! `sensor_mag` is the same compass again; delimited text and HDF5 survey files (only with
//! `all`) every magnetometer triple. A named `mag_instance` fits that one alone. The CLI and the page share
//! this default (MAGFit, the closest peer, also fits every compass): the top-level fields stay
//! the first compass's, so a reader of one compass sees what it saw before.
//!
//! An autopilot log is read and decoded once ([`log::read_each_magnetometer`]); each compass's
//! log is built from that one reading. Delimited text and HDF5 with `all` are parsed once per
//! triple. Several logs of one vehicle pair their compasses by `mag_instance`.

use super::{
    fit_loaded, load_log, load_log_from, with_reference, FitOutcome, FitRequest, LoadedLog,
};
use crate::error::{Error, Parsed, Result, Warning};
use crate::log::{self, Format, Log, ReadOptions};
use crate::report::CompassJson;

/// The `mag_instance` that asks for every magnetometer.
pub const ALL: &str = "all";

/// One magnetometer of a file, read: what `mag_instance` takes to read it again, and its log.
pub struct LoadedCompass {
    /// Empty when the file has one magnetometer and the request named none.
    pub mag_instance: String,
    pub loaded: Parsed<LoadedLog>,
}

/// Whether a file of `format` fits every compass unless a magnetometer is named: the
/// autopilots' binary logs.
pub fn every_compass_by_default(format: Format) -> bool {
    matches!(format, Format::Ulog | Format::Dataflash)
}

/// Whether a fit of these files reads them through [`fit_files`]: `all` asked for, or a file
/// that fits every compass by default.
pub fn wanted(files: &[(&[u8], &str)], read: &ReadOptions) -> bool {
    asks_all(read)
        || (read.mag_instance.is_none()
            && files
                .iter()
                .any(|(b, n)| every_compass_by_default(log::detect_format(b, n, read))))
}

/// Whether `read` asks for every magnetometer (`all`, any case).
pub fn asks_all(read: &ReadOptions) -> bool {
    read.mag_instance
        .as_deref()
        .is_some_and(|m| m.trim().eq_ignore_ascii_case(ALL))
}

/// The magnetometers of a file that a fit of every compass takes, as `mag_instance` names them
/// (see the module docs); one name or none means one compass.
fn magnetometers(bytes: &[u8], file_name: &str, read: &ReadOptions) -> Result<Vec<String>> {
    let mut one = read.clone();
    one.mag_instance = None;
    let ins = log::inspect(bytes, file_name, &one)?.value;
    let topic = |id: &str| id.split(':').next().unwrap_or("").to_string();
    let selected = ins
        .magnetometers
        .iter()
        .find(|m| m.selected)
        .map(|m| topic(&m.id));
    Ok(ins
        .magnetometers
        .iter()
        .filter(|m| m.samples > 0)
        .filter(|m| match ins.format {
            Format::Ulog => selected.as_deref() == Some(topic(&m.id).as_str()),
            Format::Dataflash | Format::Delimited | Format::Hdf5 => true,
        })
        .map(|m| m.id.clone())
        .collect())
}

/// Reads every magnetometer of a file that the request asks for (see the module docs): one
/// entry for a named magnetometer, a file with one, or delimited text without `all`.
pub fn load_compasses(
    bytes: &[u8],
    file_name: &str,
    req: &FitRequest,
) -> Result<Vec<LoadedCompass>> {
    let format = log::detect_format(bytes, file_name, &req.read);
    let every = asks_all(&req.read)
        || (req.read.mag_instance.is_none() && every_compass_by_default(format));
    if every {
        let mut one = req.read.clone();
        one.mag_instance = None;
        // An autopilot log is decoded once; each compass's log is built from that reading.
        if let Some(each) = log::read_each_magnetometer(bytes, file_name, &one) {
            return from_one_reading(each?, file_name, req);
        }
    }
    let ids = if every {
        magnetometers(bytes, file_name, &req.read)?
    } else {
        Vec::new()
    };
    if ids.len() <= 1 {
        let mut one = req.clone();
        if asks_all(&one.read) {
            one.read.mag_instance = None;
        }
        return Ok(vec![LoadedCompass {
            mag_instance: one.read.mag_instance.clone().unwrap_or_default(),
            loaded: load_log(bytes, file_name, &one)?,
        }]);
    }
    ids.into_iter()
        .map(|id| {
            let mut one = req.clone();
            one.read.mag_instance = Some(id.clone());
            Ok(LoadedCompass {
                mag_instance: id,
                loaded: load_log(bytes, file_name, &one)?,
            })
        })
        .collect()
}

/// The compasses of one reading of a file with their references. A compass whose log cannot
/// be built is left out with a `compass_not_read` caution (on the first compass), unless it is
/// the first.
fn from_one_reading(
    each: Vec<(String, Result<Parsed<Log>>)>,
    file_name: &str,
    req: &FitRequest,
) -> Result<Vec<LoadedCompass>> {
    let mut out: Vec<LoadedCompass> = Vec::with_capacity(each.len());
    let mut skipped = Vec::new();
    for (id, log) in each {
        match log.and_then(|l| with_reference(l, file_name, req)) {
            Ok(loaded) => out.push(LoadedCompass {
                mag_instance: id,
                loaded,
            }),
            Err(e) if out.is_empty() => return Err(e),
            Err(e) => skipped.push(
                Warning::caution(
                    "compass_not_read",
                    format!(
                        "{id} is left out of the fit of every compass: {}",
                        e.message
                    ),
                )
                .with("mag_instance", id.clone()),
            ),
        }
    }
    if let Some(first) = out.first_mut() {
        first.loaded.warnings.extend(skipped);
    }
    if out.len() == 1 {
        // One compass: named as a plain fit names it (by its provenance).
        out[0].mag_instance = String::new();
    }
    Ok(out)
}

/// [`load_compasses`] from a stream (an open file): delimited text of one magnetometer is
/// parsed as it is read ([`load_log_from`]), anything else is read whole once.
pub fn load_compasses_from(
    mut reader: impl std::io::Read,
    file_name: &str,
    req: &FitRequest,
) -> Result<Vec<LoadedCompass>> {
    use std::io::Read as _;
    let io = |e: std::io::Error| {
        Error::new(
            crate::error::ErrorKind::Io,
            format!("{file_name}: reading failed: {e}"),
        )
    };
    let mut bytes = Vec::new();
    (&mut reader)
        .take(4096)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if log::detect_format(&bytes, file_name, &req.read) == Format::Delimited && !asks_all(&req.read)
    {
        // Parsed as it arrives, never held whole.
        return Ok(vec![LoadedCompass {
            mag_instance: req.read.mag_instance.clone().unwrap_or_default(),
            loaded: load_log_from(std::io::Cursor::new(bytes).chain(reader), file_name, req)?,
        }]);
    }
    reader.read_to_end(&mut bytes).map_err(io)?;
    load_compasses(&bytes, file_name, req)
}

/// The label of the `k`-th magnetometer (0-based) of a fit.
fn label(k: usize, mag_instance: &str) -> String {
    if mag_instance.is_empty() {
        format!("compass {}", k + 1)
    } else {
        format!("compass {} ({mag_instance})", k + 1)
    }
}

/// Fits every compass of the logs (`inputs[i]`: the compasses of log `i`, from
/// [`load_compasses`]): compass `k` is the `k`-th of the first log, fitted on every log that
/// has a magnetometer of the same name. One report: the first compass fitted in the top-level
/// fields, every compass in `compasses`. A compass whose fit fails is left out, with a
/// `compass_not_fitted` caution saying why.
pub fn fit_compasses(
    inputs: Vec<Vec<LoadedCompass>>,
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    let Some(first) = inputs.first() else {
        return Err(Error::invalid("no file to fit"));
    };
    let ids: Vec<String> = first.iter().map(|c| c.mag_instance.clone()).collect();
    let n = ids.len();
    let mut by_input: Vec<Vec<(String, Option<Parsed<LoadedLog>>)>> = inputs
        .into_iter()
        .map(|cs| {
            cs.into_iter()
                .map(|c| (c.mag_instance, Some(c.loaded)))
                .collect()
        })
        .collect();
    let mut outcomes: Vec<(usize, Result<FitOutcome>)> = Vec::with_capacity(n);
    for (k, id) in ids.iter().enumerate() {
        // Compass k of every log that has a magnetometer of its name.
        let logs: Vec<Parsed<LoadedLog>> = by_input
            .iter_mut()
            .filter_map(|input| {
                input
                    .iter_mut()
                    .find(|(name, l)| l.is_some() && name.eq_ignore_ascii_case(id))
                    .and_then(|(_, l)| l.take())
            })
            .collect();
        if n == 1 {
            // One compass: the plain fit, whose report names its magnetometer itself.
            return fit_loaded(logs, req, progress);
        }
        let mut sub = |stage: &str, f: f64| progress(stage, (k as f64 + f) / n as f64);
        outcomes.push((k, fit_loaded(logs, req, &mut sub)));
    }
    let mut entries = Vec::with_capacity(n);
    let mut failures = Vec::new();
    let mut top: Option<FitOutcome> = None;
    let mut series = Vec::with_capacity(n);
    for (k, outcome) in outcomes {
        match outcome {
            Ok(o) => {
                entries.push(CompassJson::of(&o.report, &ids[k], &label(k, &ids[k])));
                series.push(o.series.clone());
                if top.is_none() {
                    top = Some(o);
                }
            }
            Err(e) => failures.push(
                Warning::caution(
                    "compass_not_fitted",
                    format!("{} could not be fitted: {}", label(k, &ids[k]), e.message),
                )
                .with("mag_instance", ids[k].clone()),
            ),
        }
    }
    let Some(mut top) = top else {
        return Err(Error::invalid(format!(
            "no compass of the log could be fitted: {}",
            failures
                .iter()
                .map(|w| w.message.clone())
                .collect::<Vec<_>>()
                .join("; ")
        )));
    };
    for w in failures {
        top.report.warnings.push(w.to_string());
        top.report.diagnostics.push((&w).into());
        top.warnings.push(w);
    }
    top.report.compasses = entries;
    top.series_by_compass = series;
    Ok(top)
}

/// Reads and fits several files, every compass of each (the page's and the CLI's entry for
/// binary logs).
pub fn fit_files(
    files: &[(&[u8], &str)],
    req: &FitRequest,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<FitOutcome> {
    progress("reading", 0.0);
    let mut inputs = Vec::with_capacity(files.len());
    for (i, (bytes, name)) in files.iter().enumerate() {
        inputs.push(load_compasses(bytes, name, req)?);
        progress(
            "reference",
            0.5 * (i + 1) as f64 / files.len().max(1) as f64,
        );
    }
    fit_compasses(inputs, req, progress)
}

/// The one entry of `report.compasses` of a single-compass fit: the magnetometer asked for, or
/// the one the log was read from.
pub(super) fn name_the_compass(report: &mut crate::report::Report, read: &ReadOptions, log: &Log) {
    let magnetometer = read
        .mag_instance
        .clone()
        .filter(|_| !asks_all(read))
        .or_else(|| magnetometer_of(&log.provenance))
        .unwrap_or_default();
    report.compasses = vec![CompassJson::of(
        report,
        &magnetometer,
        &label(0, &magnetometer),
    )];
}

/// The magnetometer a log was read from, as `mag_instance` names it: the first word after
/// `magnetometer: ` in its provenance (`MAG:1`, `MAG2`, `vehicle_magnetometer:0`).
pub fn magnetometer_of(provenance: &[String]) -> Option<String> {
    provenance.iter().find_map(|l| {
        let rest = l.split_once("magnetometer: ")?.1;
        let word = rest.split_whitespace().next()?;
        (!word.is_empty()).then(|| word.to_string())
    })
}
