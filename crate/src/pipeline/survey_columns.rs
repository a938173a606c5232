//! What a survey file offers a Tolles–Lawson fit, for the page to propose before the user
//! chooses: the scalar magnetometers among its columns, its fluxgates, its line numbers, its
//! measured total field, and the settings a survey fit uses when none are given.
//!
//! ## Which columns are scalar magnetometers
//! A column is a scalar magnetometer when its name, compared as the survey reader compares names
//! ([`crate::log::delimited::survey::normalise`]: lower case without `_`, `-` and blanks), is one
//! of SGL's or MagNav.jl's spellings: `mag_N_uc` / `UNCOMPMAGN` / `MAGNUC` (uncompensated),
//! `mag_N_c` / `COMPMAGN` / `MAGNC` (compensated by the survey's own system), `mag_N` (neither
//! said). The uncompensated ones are proposed: Tolles–Lawson is fitted on what the sensor
//! measured, and a compensated column is the truth the per-line figures use, not a sensor to
//! compensate again. A file with no such column is not offered a survey fit.
//!
//! ## Which columns are currents
//! A column whose name starts with `cur_` or `v_` in any case
//! ([`crate::log::delimited::survey::is_current_name`]: SGL's `CUR_STRB`, `CUR_ACHi`, `V_BAT1`)
//! is an aircraft current or voltage, a candidate regressor of a `current:NAME` term
//! (request `terms: "18,current:CUR_STRB"`). None is proposed: a current term helps only when
//! that current's switching reaches the sensor, which the fit's figures, not the name, tell.
//!
//! ## Conventions
//! Names as the file writes them; line numbers as the `LINE`/`line` column writes them, in the
//! order they first appear; band edges in Hz, trim in samples (the units of
//! [`crate::pipeline::survey::SurveyRequest`]).

use crate::error::{Parsed, Result};
use crate::log::delimited::survey::{self as table_reader, normalise, SurveyColumns};
use crate::log::{self, Format, ReadOptions};
use crate::pipeline::survey::{default_stem, survey_text, SurveyText};
use crate::survey::ridge::Lambda;
use crate::survey::TlSettings;
use serde::Serialize;

/// A column that holds a scalar magnetometer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScalarColumn {
    /// The header name, as the file writes it (what the request may name).
    pub column: String,
    /// Whether the name says the survey's own system compensated it (`mag_1_c`, `COMPMAG1`).
    pub compensated: bool,
    /// Whether the page should tick it by default: every uncompensated scalar.
    pub proposed: bool,
}

/// The settings a survey fit uses when the request leaves them out ([`TlSettings::default`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurveyDefaults {
    /// The term set's name (`18`).
    pub terms: String,
    /// `auto` or λ.
    pub lambda: String,
    /// `[lo, hi]` Hz.
    pub band_hz: [f64; 2],
    pub trim: usize,
    /// `auto`: the compensated fluxgate when its vector fit runs, else the raw one.
    pub cosines: String,
}

/// What a file offers a survey fit.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurveyCandidates {
    pub scalars: Vec<ScalarColumn>,
    /// Fluxgate stems as the file writes them (`FLUXB`, `flux_b`).
    pub fluxgates: Vec<String>,
    /// The fluxgate a fit uses when none is named (the triple the reader picks).
    pub proposed_fluxgate: Option<String>,
    /// The line-number column, when there is one.
    pub line_column: Option<String>,
    /// Every line number, in the order it first appears.
    pub lines: Vec<f64>,
    /// The measured total field the per-line figures compare against, when there is one.
    pub total_field: Option<String>,
    /// Aircraft current and voltage columns (`cur_*`, `v_*` in any case, as SGL's `CUR_STRB`,
    /// `V_BAT1`), as the file writes them: what a `current:NAME` term may name. None is
    /// proposed by default.
    pub currents: Vec<String>,
    pub defaults: SurveyDefaults,
}

impl SurveyCandidates {
    /// Whether the file looks like a survey file: it has a scalar magnetometer column.
    pub fn is_survey(&self) -> bool {
        !self.scalars.is_empty()
    }
}

/// The defaults of [`TlSettings::default`] in the request's words.
fn defaults() -> SurveyDefaults {
    let s = TlSettings::default();
    SurveyDefaults {
        terms: s.terms.names().len().to_string(),
        lambda: match s.lambda {
            Lambda::Auto => "auto".to_string(),
            Lambda::Fixed(x) => x.to_string(),
        },
        band_hz: [s.low_hz, s.high_hz],
        trim: s.trim,
        cosines: "auto".to_string(),
    }
}

/// The scalar-magnetometer reading of a normalised name: `Some(compensated)` when it is one.
fn scalar_kind(normalised: &str) -> Option<bool> {
    let digits = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_digit());
    if normalised
        .strip_prefix("uncompmag")
        .is_some_and(|n| digits(n))
    {
        return Some(false);
    }
    if normalised
        .strip_prefix("compmag")
        .is_some_and(|n| digits(n))
    {
        return Some(true);
    }
    let rest = normalised.strip_prefix("mag")?;
    if rest.strip_suffix("uc").is_some_and(|n| digits(n)) {
        Some(false)
    } else if rest.strip_suffix('c').is_some_and(|n| digits(n)) {
        Some(true)
    } else {
        digits(rest).then_some(false)
    }
}

/// The candidates among a header's names (no line numbers yet).
fn from_names(names: &[String]) -> SurveyCandidates {
    let scalars = names
        .iter()
        .filter_map(|n| {
            scalar_kind(&normalise(n)).map(|compensated| ScalarColumn {
                column: n.clone(),
                compensated,
                proposed: !compensated,
            })
        })
        .collect();
    let has = |want: &str| names.iter().find(|n| normalise(n) == want).cloned();
    SurveyCandidates {
        scalars,
        fluxgates: table_reader::vector_stems(names),
        proposed_fluxgate: None,
        line_column: has("line"),
        lines: Vec::new(),
        total_field: has("mag1c").or_else(|| has("compmag1")),
        currents: table_reader::current_names(names),
        defaults: defaults(),
    }
}

/// What `bytes` (a delimited or HDF5 file) offers a survey fit; a ULog or DataFlash log, or a
/// file without a header, offers nothing (no scalar, `is_survey()` false).
pub fn survey_columns(
    bytes: &[u8],
    file_name: &str,
    read: &ReadOptions,
) -> Result<Parsed<SurveyCandidates>> {
    if matches!(
        log::detect_format(bytes, file_name, read),
        Format::Ulog | Format::Dataflash
    ) {
        return Ok(Parsed {
            value: from_names(&[]),
            warnings: Vec::new(),
        });
    }
    // The text the survey fit reads: an HDF5 file's datasets as CSV, any other file as it is.
    let Parsed {
        value: SurveyText { bytes: text, read },
        mut warnings,
    } = survey_text(bytes, file_name, read)?;
    let layout = log::delimited::layout(&text, &read)?;
    warnings.extend(layout.warnings);
    let mut found = from_names(&layout.value.dialect.names);
    if !found.is_survey() {
        return Ok(Parsed {
            value: found,
            warnings,
        });
    }
    found.proposed_fluxgate = default_stem(&text, &read, file_name)
        .ok()
        .and_then(|s| s.into_iter().next());
    // The line numbers; a file the table reader refuses (no time column) has none to offer,
    // and the fit then says why it cannot run.
    if let Ok(table) = table_reader::read_survey(&text, file_name, &read, &SurveyColumns::default())
    {
        for v in table.value.line.iter().flat_map(|l| &l.values) {
            if v.is_finite() && !found.lines.contains(v) {
                found.lines.push(*v);
            }
        }
    }
    Ok(Parsed {
        value: found,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const XYZ: &str =
        "/ survey\n/ LINE TIME MSL-Z UNCOMPMAG1 UNCOMPMAG4 COMPMAG1 FLUXB_X FLUXB_Y FLUXB_Z \
        ROLL PITCH AZIMUTH\nLine 1001.01\n\
        1001.01 0.0 3000 54000 54100 54010 17000 -3000 51000 1 2 3\n\
        1001.01 0.1 3000 54001 54101 54011 17001 -3001 51001 1 2 3\n\
        Line 1002.01\n\
        1002.01 0.2 3000 54002 54102 54012 17002 -3002 51002 1 2 3\n";

    #[test]
    fn names_are_read_in_both_spellings() {
        assert_eq!(scalar_kind("uncompmag4"), Some(false));
        assert_eq!(scalar_kind("compmag1"), Some(true));
        assert_eq!(scalar_kind("mag4uc"), Some(false));
        assert_eq!(scalar_kind("mag1c"), Some(true));
        assert_eq!(scalar_kind("mag2"), Some(false));
        for other in ["magx", "mag", "magnetometer", "fluxbx", "mag1cx", "diurnal"] {
            assert_eq!(scalar_kind(other), None, "{other}");
        }
    }

    #[test]
    fn a_geosoft_file_offers_its_scalars_fluxgate_and_lines() {
        let c = survey_columns(XYZ.as_bytes(), "box.xyz", &ReadOptions::default())
            .unwrap()
            .value;
        let cols: Vec<(&str, bool)> = c
            .scalars
            .iter()
            .map(|s| (s.column.as_str(), s.proposed))
            .collect();
        assert_eq!(
            cols,
            [
                ("UNCOMPMAG1", true),
                ("UNCOMPMAG4", true),
                ("COMPMAG1", false)
            ]
        );
        assert_eq!(c.fluxgates, ["FLUXB"]);
        assert_eq!(c.proposed_fluxgate.as_deref(), Some("FLUXB"));
        assert_eq!(c.lines, [1001.01, 1002.01]);
        assert_eq!(c.line_column.as_deref(), Some("LINE"));
        assert_eq!(c.total_field.as_deref(), Some("COMPMAG1"));
        assert_eq!(c.defaults.terms, "18");
        assert_eq!(c.defaults.band_hz, [0.1, 0.9]);
        assert_eq!(c.defaults.trim, 20);
        assert_eq!(c.defaults.lambda, "auto");
        assert!(c.currents.is_empty());
    }

    #[test]
    fn current_and_voltage_columns_are_offered_as_the_file_writes_them() {
        let xyz = "/ LINE TIME UNCOMPMAG4 FLUXB_X FLUXB_Y FLUXB_Z CUR_STRB CUR_ACHi V_BAT1 \
            cur_heater VBAT CURSOR\n1001.01 0.0 54000 17000 -3000 51000 1 2 28 0.5 1 1\n\
            1001.01 0.1 54001 17001 -3001 51001 1 2 28 0.5 1 1\n";
        let c = survey_columns(xyz.as_bytes(), "box.xyz", &ReadOptions::default())
            .unwrap()
            .value;
        assert_eq!(c.currents, ["CUR_STRB", "CUR_ACHi", "V_BAT1", "cur_heater"]);
    }

    #[test]
    fn a_log_without_scalars_is_not_a_survey() {
        let csv = "t,mag_x,mag_y,mag_z,roll,pitch,yaw\n0,1,2,3,0,0,0\n0.1,1,2,3,0,0,0\n";
        let c = survey_columns(csv.as_bytes(), "flight.csv", &ReadOptions::default())
            .unwrap()
            .value;
        assert!(!c.is_survey());
        assert!(c.lines.is_empty());
        let ulog = survey_columns(b"ULog\x01\x12", "f.ulg", &ReadOptions::default()).unwrap();
        assert!(!ulog.value.is_survey());
    }
}
