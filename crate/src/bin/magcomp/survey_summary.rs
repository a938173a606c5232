//! The airborne-survey part of `magcomp fit`: the `--scalar`/`--tl-*` flags and the summary of
//! each scalar magnetometer's Tolles–Lawson compensation (FOM, IR, noise, per-line spread, λ
//! and how it was chosen, the calibration data, the manoeuvres, a grade).
//!
//! Calibration windows are `--tl-window T0,T1` rather than the reader's `--window`/ranges:
//! those choose which samples the reader delivers to every fit, while a Tolles–Lawson window
//! chooses only the calibration data; the model is applied to the whole flight.

use magcomp::error::{Error, Result};
use magcomp::pipeline::survey::SurveyRequest;
use magcomp::report::TollesLawsonJson;
use std::fmt::Write as _;

/// The survey flags of `magcomp fit`.
#[derive(clap::Args, Debug, Default)]
pub struct SurveyArgs {
    /// A scalar magnetometer to compensate by Tolles–Lawson (repeatable), e.g. mag_4_uc or
    /// UNCOMPMAG4; NAME@STEM (mag_4_uc@flux_c) takes its direction cosines from fluxgate STEM
    /// instead of the first. Turns on the survey fit.
    #[arg(long = "scalar", value_name = "NAME[@STEM]")]
    pub scalars: Vec<String>,
    /// The fluxgate stem the direction cosines come from, e.g. flux_b or FLUXB (repeatable:
    /// each gets its vector fit, kept in the report's compasses; the first gives the cosines of
    /// every scalar not paired with another by NAME@STEM). Default: the triple the reader picks.
    #[arg(long = "tl-vector", value_name = "STEM")]
    pub vectors: Vec<String>,
    /// The Tolles–Lawson terms: 18 (default, MagNav.jl), 16 (deinterf), or groups
    /// permanent,induced,induced5,eddy,eddy8,bias, plus current:NAME for an aircraft current or
    /// voltage column as a regressor (e.g. 18,current:CUR_STRB; coefficient in nT per the
    /// column's unit).
    #[arg(long, value_name = "SET")]
    pub tl_terms: Option<String>,
    /// The ridge parameter: auto (default, contiguous-block cross-validation on standardised
    /// columns) or a number on the raw columns (MagNav.jl: 0.025).
    #[arg(long, value_name = "X|auto")]
    pub tl_lambda: Option<String>,
    /// The band-pass edges in Hz (default 0.1,0.9), or off.
    #[arg(long, value_name = "LO,HI|off")]
    pub tl_band: Option<String>,
    /// Samples dropped at each end of each filtered segment (default 20).
    #[arg(long, value_name = "N")]
    pub tl_trim: Option<usize>,
    /// Calibration lines, comma-separated (e.g. 1006.04): the LINE/line column's values.
    #[arg(long, value_name = "L1,L2,…")]
    pub lines: Option<String>,
    /// A calibration window T0,T1 in seconds on the file's clock (repeatable); with --lines,
    /// only the samples in both.
    #[arg(long = "tl-window", value_name = "T0,T1", allow_hyphen_values = true)]
    pub windows: Vec<String>,
    /// Where the direction cosines come from: fluxgate, compensated (default when the vector
    /// fit runs) or attitude.
    #[arg(long, value_name = "fluxgate|compensated|attitude")]
    pub tl_cosines: Option<String>,
    /// The measured total-field column (default COMPMAG1/mag_1_c when present), the truth of
    /// the per-line figures.
    #[arg(long, value_name = "NAME")]
    pub tl_total_field: Option<String>,
}

fn numbers(flag: &str, text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    Error::invalid(format!(
                        "{flag}: '{v}' in '{text}' is not a number; give comma-separated numbers"
                    ))
                })
        })
        .collect()
}

impl SurveyArgs {
    /// The survey request, or `None` without `--scalar`.
    pub fn request(&self) -> Result<Option<SurveyRequest>> {
        if self.scalars.is_empty() {
            let stray = self.vectors.len()
                + self.windows.len()
                + [
                    &self.tl_terms,
                    &self.tl_lambda,
                    &self.tl_band,
                    &self.lines,
                    &self.tl_cosines,
                ]
                .iter()
                .filter(|o| o.is_some())
                .count();
            if stray > 0 || self.tl_trim.is_some() {
                return Err(Error::invalid(
                    "the --tl-* and --lines options need at least one --scalar NAME (the scalar \
                     magnetometer to compensate)",
                ));
            }
            return Ok(None);
        }
        let windows = self
            .windows
            .iter()
            .map(|w| match numbers("--tl-window", w)?[..] {
                [a, b] => Ok([a, b]),
                _ => Err(Error::invalid(format!(
                    "--tl-window '{w}' is not T0,T1 (two numbers, seconds)"
                ))),
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Some(SurveyRequest {
            scalars: self.scalars.clone(),
            vectors: self.vectors.clone(),
            terms: self.tl_terms.clone(),
            lambda: self.tl_lambda.clone(),
            band_hz: self.tl_band.clone(),
            trim: self.tl_trim,
            lines: self
                .lines
                .as_deref()
                .map(|l| numbers("--lines", l))
                .transpose()?,
            windows_s: (!windows.is_empty()).then_some(windows),
            cosines: self.tl_cosines.clone(),
            total_field: self.tl_total_field.clone(),
        }))
    }
}

fn nt(v: Option<f64>) -> String {
    match v {
        Some(v) if v.abs() >= 100.0 => format!("{v:.0}"),
        Some(v) if v.abs() >= 1.0 => format!("{v:.2}"),
        Some(v) => format!("{v:.3}"),
        None => "–".into(),
    }
}

/// The summary of the Tolles–Lawson entries.
pub fn summary(entries: &[TollesLawsonJson], vector_fit: Option<&str>) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Tolles–Lawson (scalar magnetometers):");
    if let Some(why) = vector_fit {
        let _ = writeln!(s, "  vector fit: {why}");
    }
    for e in entries {
        let _ = writeln!(
            s,
            "  {} ({}): {}",
            e.scalar,
            e.column,
            match e.grade.as_str() {
                "use" => "use",
                "review" => "review before use",
                _ => "do not use",
            }
        );
        for r in &e.grade_reasons {
            let _ = writeln!(s, "    {r}");
        }
        let _ = writeln!(
            s,
            "    FOM {} → {} nT over {} manoeuvres; IR {}; noise {} → {} nT; band-passed std {} → {} nT",
            nt(e.before.fom_nt),
            nt(e.after.fom_nt),
            e.manoeuvres.len(),
            e.improvement_ratio.map_or("–".into(), |v| format!("{v:.1}")),
            nt(e.before.noise_nt),
            nt(e.after.noise_nt),
            nt(e.before.std_nt),
            nt(e.after.std_nt),
        );
        let band = e
            .band_hz
            .map_or("no filter".to_string(), |b| format!("{}–{} Hz", b[0], b[1]));
        let _ = writeln!(
            s,
            "    {} terms, λ {:e} ({}), band {band}, trim {}, cosines from {} ({} of {})",
            e.terms.len(),
            e.lambda,
            if e.lambda_chosen_by == "validation" {
                "chosen by cross-validation on standardised columns"
            } else {
                "given, on the raw columns"
            },
            e.trim,
            e.cosine_source,
            e.cosine_source_chosen_by,
            e.vector,
        );
        for (term, k) in e.terms.iter().zip(&e.coefficients) {
            if let Some(name) = term.strip_prefix("current:") {
                let _ = writeln!(
                    s,
                    "    current {name}: {k:.4} nT per unit of {name} (A: nT/A)"
                );
            }
        }
        let c = &e.calibration;
        let chosen = match (&c.lines, &c.windows_s) {
            (None, None) => "every sample".to_string(),
            (l, w) => {
                let mut parts = Vec::new();
                if let Some(l) = l {
                    parts.push(format!(
                        "lines {}",
                        l.iter()
                            .map(|v| v.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                if let Some(w) = w {
                    parts.push(format!(
                        "windows {}",
                        w.iter()
                            .map(|w| format!("{}..{} s", w[0], w[1]))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                }
                parts.join(" and ")
            }
        };
        let _ = writeln!(
            s,
            "    calibration: {chosen}; {} segments, {} samples fitted",
            c.segments_s.len(),
            c.samples
        );
        if !e.manoeuvres.is_empty() {
            let list: Vec<String> = e
                .manoeuvres
                .iter()
                .map(|m| format!("{} at {:.0}°", m.axis, m.heading_deg))
                .collect();
            let _ = writeln!(s, "    manoeuvres: {}", list.join(", "));
        }
        for l in &e.per_line {
            let dc = match (l.std_after_dc_nt, &e.diurnal_column) {
                (Some(v), Some(col)) => format!(", {} nT with {col} subtracted", nt(Some(v))),
                _ => String::new(),
            };
            let _ = writeln!(
                s,
                "    line {}: std about the line mean {} → {} nT{dc} ({} samples, against {})",
                l.line,
                nt(l.std_before_nt),
                nt(l.std_after_nt),
                l.samples,
                e.per_line_truth
            );
        }
    }
    s
}
