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
    /// Default: the one the log's magnetometer is.
    #[arg(long)]
    pub compass: Option<usize>,
    /// Write the file here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The log the report was fitted on: the firmware form is then fitted and scored on it.
    pub log: Option<PathBuf>,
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
    let log_bytes = a.log.as_ref().map(super::read_file).transpose()?;
    let log_name = a.log.as_deref().map(super::file_name).unwrap_or_default();
    let out = firmware::export_bytes(
        &report,
        firmware,
        a.compass,
        log_bytes.as_deref().map(|b| (b, log_name.as_str())),
        &a.read.to_options()?,
        &a.reference.to_spec()?,
    )?;
    eprint!("{}", summary(&out.value));
    for w in &out.warnings {
        eprintln!("magcomp: warning: {w}");
    }
    match &a.out {
        Some(path) => super::write_file(path, &out.value.text),
        None => super::write_stdout(&out.value.text),
    }
}

/// The summary printed on stderr.
fn summary(o: &firmware::ExportOutput) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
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
