//! One parameter file with every compass of a report (`report.compasses`): ArduPilot
//! `COMPASS_*`, `*2`, `*3` with one shared `COMPASS_MOTCT`, PX4 `CAL_MAGn_*` by device id with one
//! shared `CAL_MAG_COMP_TYP`.
//!
//! Each compass is exported on its own ([`super::export::export_fitted`]: its own model, its
//! own magnetometer's data, its own loadable score through the firmware emulation, its own
//! verdict). A compass graded `do_not_load` is left out of the file (the vehicle keeps flying
//! with its present calibration) unless the export is forced; the header says which compasses
//! are in and why.
//!
//! The shared regressor type: when the compasses in the file chose different interference
//! regressors (one current, one throttle), one file cannot hold both, since the firmware has one
//! type for all. Each kind `K` the compasses chose is then tried for all of them (each compass
//! refitted with `K` or with none, whichever the emulation scores better), and the kind whose
//! summed loadable vector RMS over the compasses in the file is lowest is written:
//!
//! ```text
//! K* = argmin_K  Σ_c  vector_rms_c(K)
//! ```
//!
//! Without a log nothing can be refitted or measured, so the first compass's kind is kept and
//! the other compasses drop theirs.

pub use super::export::CompassFile;
use super::export::{
    self, firmware_name, read_scored_log, render, ExportData, ExportOutput, FittedCompass,
    RegressorPolicy,
};
use super::verdict::Grade;
use super::{Param, RegressorKind};
use crate::error::{Error, Parsed, Result, Warning};
use crate::log::{Firmware, Log, ReadOptions};
use crate::reference::{ReferenceField, ReferenceSpec};

/// Which compasses of a report go into the file.
#[derive(Debug, Clone, Default)]
pub struct Choice {
    /// The compasses as `--compass` numbers them (ArduPilot 1–3, PX4 slot 0–3); empty: all.
    pub compasses: Vec<usize>,
    /// The compasses by the magnetometer they were fitted on (`MAG:1`); empty: all.
    pub mag_instances: Vec<String>,
    /// Write a `do_not_load` compass too (its header then says so).
    pub force: bool,
}

/// The firmware's one parameter for the regressor type of every compass.
fn type_parameter(firmware: Firmware) -> &'static str {
    match firmware {
        Firmware::ArduPilot => "COMPASS_MOTCT",
        Firmware::Px4 => "CAL_MAG_COMP_TYP",
    }
}

/// The file for a report: with several compasses, one file holding the chosen ones; with one,
/// [`export::export_bytes`] for it (`choice.compasses` names at most one compass then). The log
/// is read once per compass, each time with that compass's magnetometer.
pub fn export_bytes(
    report_json: &str,
    firmware: Firmware,
    choice: &Choice,
    log_file: Option<(&[u8], &str)>,
    read: &ReadOptions,
    reference: &ReferenceSpec,
) -> Result<Parsed<ExportOutput>> {
    let all = export::Fitted::compasses_from_json(report_json)?;
    if all.len() <= 1 {
        if choice.compasses.len() > 1 {
            return Err(Error::invalid(
                "the report holds one compass, so one --compass at most; fit every compass with `magcomp fit LOG --mag-instance all` for a file with several",
            ));
        }
        let mut read = read.clone();
        if let (Some(m), None) = (choice.mag_instances.first(), &read.mag_instance) {
            read.mag_instance = Some(m.clone());
        }
        return export::export_bytes(
            report_json,
            firmware,
            choice.compasses.first().copied(),
            log_file,
            &read,
            reference,
        );
    }
    let picked = pick_by_magnetometer(&all, &choice.mag_instances)?;
    let mut warnings = Vec::new();
    let mut data: Vec<Option<(Log, ReferenceField)>> = Vec::new();
    for c in &picked {
        match log_file {
            Some(file) => {
                let read = read_scored_log(
                    report_json,
                    Some(c.mag_instance.clone()),
                    file,
                    read,
                    reference,
                )?;
                warnings.extend(read.warnings.into_iter().map(|w| locate(w, &c.label)));
                data.push(Some(read.value));
            }
            None => data.push(None),
        }
    }
    let run = |i: usize, policy: RegressorPolicy| {
        let d = data[i]
            .as_ref()
            .map(|(log, field)| ExportData { log, field });
        export::export_fitted(&picked[i].fitted, firmware, None, d, policy)
    };
    let mut outs: Vec<Result<Parsed<ExportOutput>>> = (0..picked.len())
        .map(|i| run(i, RegressorPolicy::Any))
        .collect();
    let keep = by_number(&outs, &choice.compasses)?;
    let included = |o: &ExportOutput| choice.force || o.verdict.grade != Grade::DoNotLoad;
    let joint = shared_regressor(&mut outs, &keep, &included, log_file.is_some(), &run)?;
    let mut files = Vec::new();
    for (i, out) in outs
        .into_iter()
        .enumerate()
        .filter(|(i, _)| keep.contains(i))
    {
        let c = &picked[i];
        files.push(match out {
            Ok(Parsed { value, warnings: w }) => {
                warnings.extend(
                    w.into_iter()
                        .filter(|w| w.code != "motct_shared")
                        .map(|w| locate(w, &c.label)),
                );
                // Two compasses for one slot (a file for another firmware than the log's, whose
                // slots the log does not say): the first keeps it.
                let taken = files.iter().any(|f: &CompassFile| {
                    f.included
                        && f.export.as_ref().map(|o| o.compass_number) == Some(value.compass_number)
                });
                let inside = included(&value) && !taken;
                CompassFile {
                    mag_instance: c.mag_instance.clone(),
                    label: c.label.clone(),
                    included: inside,
                    why: if taken {
                        format!(
                            "left out: {} is already written for another compass of this report (the log does not say which {} slot this compass is)",
                            value.compass,
                            firmware_name(firmware)
                        )
                    } else {
                        why(&value, inside, choice.force)
                    },
                    export: Some(value),
                }
            }
            Err(e) => CompassFile {
                mag_instance: c.mag_instance.clone(),
                label: c.label.clone(),
                included: false,
                why: format!("no file can be written for it: {}", e.message),
                export: None,
            },
        });
    }
    let Some(first) = files
        .iter()
        .find(|f| f.included)
        .and_then(|f| f.export.clone())
    else {
        return Err(Error::invalid(format!(
            "no compass can go into the file: {}. Pass --force (the page: confirm) to write do_not_load compasses anyway (the header then says they must not be loaded)",
            files
                .iter()
                .map(|f| format!("{}: {}", f.label, f.why))
                .collect::<Vec<_>>()
                .join("; ")
        )));
    };
    Ok(Parsed {
        value: combine(firmware, first, files, joint),
        warnings,
    })
}

/// The compasses whose magnetometer is one of `names` (all when empty), or an error listing
/// the report's.
fn pick_by_magnetometer<'a>(
    all: &'a [FittedCompass],
    names: &[String],
) -> Result<Vec<&'a FittedCompass>> {
    if names.is_empty() {
        return Ok(all.iter().collect());
    }
    let list = || {
        all.iter()
            .map(|c| c.mag_instance.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    names
        .iter()
        .map(|n| {
            all.iter()
                .find(|c| c.mag_instance.eq_ignore_ascii_case(n.trim()))
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "--mag-instance {n}: the report fitted no such magnetometer; it has {}",
                        list()
                    ))
                })
        })
        .collect()
}

/// The indices of the exports whose compass number is one of `numbers` (all when empty), or an
/// error listing the report's.
fn by_number(outs: &[Result<Parsed<ExportOutput>>], numbers: &[usize]) -> Result<Vec<usize>> {
    if numbers.is_empty() {
        return Ok((0..outs.len()).collect());
    }
    let number = |o: &Result<Parsed<ExportOutput>>| o.as_ref().ok().map(|o| o.value.compass_number);
    numbers
        .iter()
        .map(|n| {
            outs.iter()
                .position(|o| number(o) == Some(*n))
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "--compass {n}: the report fitted no such compass; it has {}",
                        outs.iter()
                            .filter_map(number)
                            .map(|k| k.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
        })
        .collect()
}

/// Why a compass is in the file or left out.
fn why(o: &ExportOutput, included: bool, forced: bool) -> String {
    let grade = o.verdict.grade.as_str();
    let scores = match (&o.verdict.flown, &o.verdict.loadable) {
        (Some(f), Some(l)) => format!(
            ", flown → loadable {:.0} → {:.0} nT, {:.2}° → {:.2}°",
            f.vector_rms_nt, l.vector_rms_nt, f.heading_rms_deg, l.heading_rms_deg
        ),
        _ => String::new(),
    };
    let reasons = o
        .verdict
        .reasons
        .iter()
        .map(|r| r.code.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    let reasons = if reasons.is_empty() {
        String::new()
    } else {
        format!(" ({reasons})")
    };
    match (included, o.verdict.grade) {
        (true, Grade::DoNotLoad) if forced => {
            format!("in, FORCED: graded {grade}{reasons}{scores}; DO NOT LOAD it")
        }
        (true, _) => format!("in: graded {grade}{reasons}{scores}"),
        (false, _) => format!(
            "left out: graded {grade}{reasons}{scores}; the vehicle keeps its present calibration for it (force to include it)"
        ),
    }
}

/// How the file's one regressor type was chosen, in a sentence, and the kind.
struct Joint {
    kind: Option<RegressorKind>,
    note: Option<String>,
}

/// Makes the compasses in the file agree on one regressor kind (see the module docs): when
/// they chose different kinds, each kind is tried for all of them and the one with the lowest
/// summed loadable vector RMS is kept, the compasses refitted with it.
fn shared_regressor(
    outs: &mut [Result<Parsed<ExportOutput>>],
    keep: &[usize],
    included: &dyn Fn(&ExportOutput) -> bool,
    with_log: bool,
    run: &dyn Fn(usize, RegressorPolicy) -> Result<Parsed<ExportOutput>>,
) -> Result<Joint> {
    let inside: Vec<usize> = keep
        .iter()
        .copied()
        .filter(|&i| outs[i].as_ref().is_ok_and(|o| included(&o.value)))
        .collect();
    let mut kinds: Vec<RegressorKind> = Vec::new();
    for &i in &inside {
        if let Some(k) = outs[i].as_ref().ok().and_then(|o| o.value.regressor) {
            if !kinds.contains(&k) {
                kinds.push(k);
            }
        }
    }
    if kinds.len() <= 1 {
        return Ok(Joint {
            kind: kinds.first().copied(),
            note: None,
        });
    }
    let mut trials = Vec::new();
    for &k in &kinds {
        let mut sum = 0.0;
        let mut tried = Vec::new();
        for &i in &inside {
            let o = run(i, RegressorPolicy::Only(k))?;
            sum += o
                .value
                .loadable
                .as_ref()
                .map_or(f64::NAN, |l| l.vector_rms_nt);
            tried.push((i, o));
        }
        trials.push((k, sum, tried));
    }
    let best = if with_log {
        trials
            .iter()
            .enumerate()
            .min_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
            .map_or(0, |(j, _)| j)
    } else {
        0
    };
    let sums = trials
        .iter()
        .map(|(k, s, _)| format!("{} {s:.0} nT", k.name()))
        .collect::<Vec<_>>()
        .join(", ");
    let (kind, _, tried) = trials.swap_remove(best);
    let note = if with_log {
        format!(
            "the compasses chose different interference regressors, and the file holds one type for all: {} was chosen, the lowest loadable vector RMS summed over the compasses in the file ({sums}); every compass was refitted with it (or without a regressor, when that scores better)",
            kind.name()
        )
    } else {
        format!(
            "the compasses chose different interference regressors, and the file holds one type for all: without the log nothing can be refitted or measured, so the first compass's {} is kept and the others drop theirs",
            kind.name()
        )
    };
    for (i, o) in tried {
        outs[i] = Ok(o);
    }
    Ok(Joint {
        kind: Some(kind),
        note: Some(note),
    })
}

/// A warning of one compass, located at it.
fn locate(mut w: Warning, label: &str) -> Warning {
    w.location = Some(match w.location.take() {
        Some(l) => format!("{label}: {l}"),
        None => label.to_string(),
    });
    w
}

/// The one file: the header (which compasses are in and why, the shared regressor type, then
/// each included compass's own header), the included compasses' parameters and the one type
/// parameter. The output's other fields are the first included compass's.
fn combine(
    firmware: Firmware,
    first: ExportOutput,
    files: Vec<CompassFile>,
    joint: Joint,
) -> ExportOutput {
    let type_name = type_parameter(firmware);
    let inside: Vec<&ExportOutput> = files
        .iter()
        .filter(|f| f.included)
        .filter_map(|f| f.export.as_ref())
        .collect();
    let mut params: Vec<Param> = inside
        .iter()
        .flat_map(|o| o.params.iter().filter(|p| p.name != type_name).cloned())
        .collect();
    let used = inside.iter().find_map(|o| o.regressor).or(joint
        .kind
        .filter(|_| inside.iter().any(|o| o.regressor.is_some())));
    if let Some(k) = used {
        params.push(Param::int(
            type_name,
            match k {
                RegressorKind::Throttle => 1,
                RegressorKind::Current => 2,
            },
        ));
    }
    let mut header = vec![
        format!(
            "magcomp {} compass calibration for {} {}: {} of {} compasses in this file",
            env!("CARGO_PKG_VERSION"),
            firmware_name(firmware),
            first
                .firmware_version
                .as_deref()
                .unwrap_or("(version unknown)"),
            inside.len(),
            files.len()
        ),
        format!("version: {}", first.version_decided_by),
    ];
    for f in &files {
        let compass = f.export.as_ref().map_or("", |o| o.compass.as_str());
        header.push(format!("{} {compass}: {}", f.label, f.why));
    }
    header.push(match used {
        Some(k) => format!(
            "{type_name} = {} ({}), one setting for every compass in the file{}",
            if k == RegressorKind::Throttle { 1 } else { 2 },
            k.name(),
            joint
                .note
                .as_deref()
                .map(|n| format!(": {n}"))
                .unwrap_or_default()
        ),
        None => format!("no interference term: {type_name} is not written"),
    });
    for o in &inside {
        header.push(format!("── {} ──", o.compass));
        header.extend(
            o.header
                .iter()
                .filter(|l| !l.starts_with("load: "))
                .cloned(),
        );
    }
    let stem = first
        .file_name
        .rsplit_once('-')
        .map(|(s, _)| s.to_string())
        .unwrap_or_else(|| "magcomp".into());
    let (text, file_name) = render(firmware, &mut header, &params, first.vehicle_id, &stem);
    let file_grade = inside
        .iter()
        .map(|o| o.verdict.grade)
        .max()
        .unwrap_or(first.verdict.grade);
    ExportOutput {
        file_name,
        text,
        params,
        header,
        file_grade,
        compasses: files,
        ..first
    }
}
