//! `magcomp export`: a fitted report as an ArduPilot `.param` or a PX4 (QGroundControl)
//! `.params` file.
//!
//! The file goes to stdout, or to `--out`; the summary (method, what the firmware cannot hold,
//! the loss, the score rows, warnings) goes to stderr. With the log as a positional argument the
//! firmware form is fitted and scored on it; its reference is the report's own unless reference
//! flags are given.

use magcomp::error::{Error, Result};
use magcomp::firmware;
use std::path::PathBuf;

/// `magcomp export` arguments.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// A report written by `magcomp fit --out`.
    #[arg(long)]
    pub model: PathBuf,
    /// ardupilot (a .param file) or px4 (a QGroundControl .params file).
    #[arg(long)]
    pub firmware: String,
    /// The compass: ArduPilot 1–3 (COMPASS_, COMPASS_*2, COMPASS_*3), PX4 slot 0–3 (CAL_MAGn_).
    /// Default: the one the log's magnetometer is; for a report of several compasses
    /// (`fit --mag-instance all`) every compass, or those listed (`--compass 1,2`). The
    /// magnetometers can be chosen by name too (`--mag-instance MAG:1`).
    #[arg(long, value_delimiter = ',')]
    pub compass: Vec<usize>,
    /// Write the file here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The log the report was fitted on: the firmware form is then fitted and scored on it.
    /// Default: the log the report names, when it is found where `magcomp fit` read it, beside
    /// the report or in the current directory.
    pub log: Option<PathBuf>,
    /// Write the file even when its verdict is do_not_load (its header then says so); with
    /// several compasses, include the do_not_load ones instead of leaving them out.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub read: super::read_cmd::ReadArgs,
    #[command(flatten)]
    pub reference: super::igrf_cmd::ReferenceArgs,
}

/// Runs `magcomp export`.
pub fn run(a: &ExportArgs) -> Result<()> {
    let firmware = firmware::firmware_from_name(&a.firmware)?;
    let report = String::from_utf8(super::read_file(&a.model)?)
        .map_err(|_| Error::invalid(format!("{} is not a text (JSON) file", a.model.display())))?;
    let log_path = a.log.clone().or_else(|| named_log(&a.model, &report));
    if a.log.is_none() {
        if let Some(p) = &log_path {
            eprintln!(
                "magcomp export: using the log the report names, {}",
                p.display()
            );
        }
    }
    let log_bytes = log_path.as_ref().map(super::read_file).transpose()?;
    let log_name = log_path
        .as_deref()
        .map(super::file_name)
        .unwrap_or_default();
    let mut read = a.read.to_options()?;
    let choice = firmware::compasses::Choice {
        compasses: a.compass.clone(),
        mag_instances: read
            .mag_instance
            .take()
            .map(|m| m.split(',').map(|s| s.trim().to_string()).collect())
            .unwrap_or_default(),
        force: a.force,
    };
    let out = firmware::compasses::export_bytes(
        &report,
        firmware,
        &choice,
        log_bytes.as_deref().map(|b| (b, log_name.as_str())),
        &read,
        &a.reference.to_spec()?,
    )?;
    eprint!("{}", summary(&out.value));
    for w in &out.warnings {
        eprintln!("magcomp: warning: {w}");
    }
    if out.value.verdict.grade == firmware::verdict::Grade::DoNotLoad && !a.force {
        return Err(Error::invalid(
            "the verdict on this file is do_not_load (reasons above); nothing was written. Pass --force to write it anyway (its header then says it must not be loaded)",
        ));
    }
    match &a.out {
        Some(path) => super::write_file(path, &out.value.text),
        None => super::write_stdout(&out.value.text),
    }
}

/// The first input file the report names: where `magcomp fit` read it, else a file of that
/// name beside the report or in the current directory.
fn named_log(model: &std::path::Path, report: &str) -> Option<PathBuf> {
    let v: serde_json::Value = serde_json::from_str(report).ok()?;
    let input = v
        .get("inputs")
        .and_then(|i| i.get(0))
        .or_else(|| v.get("input"))?;
    let read_at = input
        .get("path")
        .and_then(|p| p.as_str())
        .map(PathBuf::from);
    let name = std::path::Path::new(input.get("file_name")?.as_str()?).file_name()?;
    let beside = model.parent().map(|d| d.join(name));
    read_at
        .into_iter()
        .chain(beside)
        .chain(std::iter::once(PathBuf::from(name)))
        .find(|p| p.is_file())
}

/// The summary printed on stderr: per compass the verdict and flown → loadable (and whether it
/// is in the file), then the rest.
fn summary(o: &firmware::ExportOutput) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    if o.compasses.is_empty() {
        super::summary::verdict(&mut s, "verdict", &o.verdict);
    }
    for c in &o.compasses {
        match &c.export {
            Some(e) => {
                super::summary::verdict(&mut s, &format!("{}, {}", c.label, e.compass), &e.verdict)
            }
            None => {
                let _ = writeln!(s, "{}:", c.label);
            }
        }
        let _ = writeln!(s, "  {}", c.why);
    }
    let _ = writeln!(
        s,
        "magcomp export: {} ({}), {} form{}, method {}",
        o.file_name,
        o.compass,
        o.rung.name(),
        o.regressor
            .map(|r| format!(" with {}", r.name()))
            .unwrap_or_default(),
        o.method
    );
    for d in &o.not_representable {
        let _ = writeln!(s, "  not representable: {d}");
    }
    match &o.loss {
        Some(l) => {
            let _ = writeln!(
                s,
                "  loss against the full model: vector {:.2} nT, magnitude {:.2} nT, heading {:.3}° RMS",
                l.vector_rms_nt, l.magnitude_rms_nt, l.heading_rms_deg
            );
        }
        None => {
            let _ = writeln!(
                s,
                "  left-over rotation {:.3}° (give the log to measure the loss)",
                o.residual_rotation_deg
            );
        }
    }
    if !o.rows.is_empty() {
        let _ = writeln!(
            s,
            "  against the reference          vector RMS  magnitude RMS (nT)  heading RMS (°)"
        );
        for r in &o.rows {
            let _ = writeln!(
                s,
                "    {:<10} {:>18.2} {:>14.2} {:>18.3}   {}",
                r.kind, r.vector_rms_nt, r.magnitude_rms_nt, r.heading_rms_deg, r.label
            );
        }
    }
    s
}
