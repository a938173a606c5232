//! What a file contains, for `magcomp inspect` and the page: streams with counts and rates, the
//! time span, position, the mapping guess with the magnetometer triples and the units used
//! (delimited text) or the magnetometer and attitude sources (binary logs), and a summary of the
//! [`Log`] a fit would get with the same options.
//!
//! The summary includes the field the magnetometer sees rotated into NED by the attitude: its
//! median intensity, inclination and declination. A magnetometer whose mounting (orientation)
//! does not match the attitude shows up here as an inclination far from the site's (for example
//! −8° where the geomagnetic field dips +75°) and as a large spread of the NED components while
//! the vehicle turns. The comparison with the field the site should have (IGRF-14, or a dipole
//! without a date) is made above the readers, in [`crate::inspect_igrf`], which fills
//! [`Inspection::igrf`] and the notes; this module only measures.
//!
//! The readers fill these types (binary readers through [`collect_and_build`]); the dispatcher
//! [`super::inspect`] chooses the reader and adds the log.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::{align, delimited, units, Format, Log};
use crate::error::{Parsed, Result, Warning};

/// One message stream (binary logs) or the rows of a delimited file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Stream {
    /// `sensor_mag:1`, `MAG2`, `ATT`, or `rows`.
    pub name: String,
    pub count: usize,
    pub rate_hz: Option<f64>,
    pub first_s: Option<f64>,
    pub last_s: Option<f64>,
    /// Field names (up to a few dozen).
    pub fields: Vec<String>,
}

/// A candidate magnetometer or attitude source.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Source {
    /// What to pass to `--mag-instance` / `--attitude-source` to pick it.
    pub id: String,
    pub description: String,
    pub samples: usize,
    pub rate_hz: Option<f64>,
    /// The one a fit uses with the given options.
    pub selected: bool,
}

/// The first valid position of the log.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PositionSummary {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub height_m: f64,
    pub samples: usize,
}

/// What a fit would get: the [`Log`] after reading, aligning and windowing.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LogSummary {
    pub samples: usize,
    pub time_span_s: Option<[f64; 2]>,
    pub rate_hz: Option<f64>,
    pub median_intensity_nt: f64,
    /// Median inclination of the measured field rotated into NED, degrees (positive down).
    pub median_inclination_deg: f64,
    /// Median declination of the measured field rotated into NED, degrees (east of north).
    pub median_declination_deg: f64,
    /// Per-axis standard deviation of the measured field in NED, nT: large while turning when the
    /// magnetometer and attitude disagree.
    pub ned_std_nt: [f64; 3],
    pub has_reference: bool,
    pub has_position: bool,
    pub has_utc: bool,
    pub utc_start: Option<String>,
    /// The first UTC of the log as Unix seconds, when it has absolute time.
    pub utc_start_unix_s: Option<f64>,
    /// The first position of the log, when it has one.
    pub first_position: Option<PositionSummary>,
    pub regressors: Vec<String>,
    pub provenance: Vec<String>,
}

/// The description of a file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Inspection {
    pub file_name: String,
    pub format: Format,
    pub size_bytes: usize,
    pub streams: Vec<Stream>,
    pub duration_s: Option<f64>,
    pub time_span_s: Option<[f64; 2]>,
    pub utc_start: Option<String>,
    pub position: Option<PositionSummary>,
    /// Delimited text: dialect, columns and the mapping guess with confidences.
    pub layout: Option<delimited::Layout>,
    pub magnetometers: Vec<Source>,
    pub attitude_sources: Vec<Source>,
    /// Calibration-related parameters found in the log.
    pub parameters: BTreeMap<String, f64>,
    /// The log a fit would get, or `None` with the reason in `log_error`.
    pub log: Option<LogSummary>,
    pub log_error: Option<String>,
    /// Binary logs whose onboard calibration was undone: the same log with it kept, i.e. the
    /// field as the firmware saw it.
    pub onboard_calibrated_log: Option<LogSummary>,
    /// Delimited text: the units the reader used (magnetometer, angles, time, position), each
    /// given, named in the columns or guessed, with its evidence.
    pub units: Option<units::ChosenUnits>,
    /// IGRF-14 at the first position and time of the log, when it has both. Filled above the
    /// readers, by `crate::inspect_igrf::compare` (the readers do not depend on IGRF).
    pub igrf: Option<ExpectedField>,
    pub notes: Vec<String>,
}

/// The field the site should have, for comparison with the measured one.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExpectedField {
    pub intensity_nt: f64,
    pub inclination_deg: f64,
    pub declination_deg: f64,
    /// Where and when: `lat, lon, height, UTC`.
    pub at: String,
}

impl Inspection {
    pub fn empty(file_name: &str, format: Format, size_bytes: usize) -> Self {
        Inspection {
            file_name: file_name.to_string(),
            format,
            size_bytes,
            streams: Vec::new(),
            duration_s: None,
            time_span_s: None,
            utc_start: None,
            position: None,
            layout: None,
            magnetometers: Vec::new(),
            attitude_sources: Vec::new(),
            parameters: BTreeMap::new(),
            log: None,
            log_error: None,
            onboard_calibrated_log: None,
            units: None,
            igrf: None,
            notes: Vec::new(),
        }
    }
}

/// Summarise a log: counts, span, rate, and the measured field in NED.
pub fn summarize(log: &Log) -> LogSummary {
    let n = log.len();
    let step = (n / 20_000).max(1);
    let mut intensity = Vec::new();
    let mut inclination = Vec::new();
    let mut declination = Vec::new();
    let mut sum = Vector3::zeros();
    let mut sum2 = Vector3::zeros();
    let mut m = 0.0;
    for i in (0..n).step_by(step) {
        let b = log.q_ned_from_body[i] * log.mag_body_nt[i];
        if !b.iter().all(|c| c.is_finite()) {
            // A missing value (delimited text `*`): the fit skips such samples too.
            continue;
        }
        let h = (b.x * b.x + b.y * b.y).sqrt();
        intensity.push(b.norm());
        inclination.push(b.z.atan2(h).to_degrees());
        declination.push(b.y.atan2(b.x).to_degrees());
        sum += b;
        sum2 += b.component_mul(&b);
        m += 1.0;
    }
    let std = if m > 0.0 {
        let mean = sum / m;
        let var = sum2 / m - mean.component_mul(&mean);
        [
            var.x.max(0.0).sqrt(),
            var.y.max(0.0).sqrt(),
            var.z.max(0.0).sqrt(),
        ]
    } else {
        [f64::NAN; 3]
    };
    LogSummary {
        samples: n,
        time_span_s: (n > 0).then(|| [log.time_s[0], log.time_s[n - 1]]),
        rate_hz: align::rate_hz(&log.time_s),
        median_intensity_nt: units::median(&intensity),
        median_inclination_deg: units::median(&inclination),
        median_declination_deg: circular_median_deg(&declination),
        ned_std_nt: std,
        has_reference: log.reference_ned_nt.is_some(),
        has_position: log.position.is_some(),
        has_utc: log.utc_unix_s.is_some(),
        utc_start: log
            .utc_unix_s
            .as_ref()
            .and_then(|u| u.first())
            .map(|t| units::format_iso8601(*t)),
        utc_start_unix_s: log.utc_unix_s.as_ref().and_then(|u| u.first()).copied(),
        first_position: log
            .position
            .as_ref()
            .and_then(|p| p.first())
            .map(|p| PositionSummary {
                lat_deg: p.lat_rad.to_degrees(),
                lon_deg: p.lon_rad.to_degrees(),
                height_m: p.height_m,
                samples: n,
            }),
        regressors: log.regressors.iter().map(|r| r.name.clone()).collect(),
        provenance: log.provenance.clone(),
    }
}

/// A median of angles in degrees that copes with wrap-around (rotated to the circular mean).
fn circular_median_deg(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let (s, c) = values.iter().fold((0.0, 0.0), |(s, c), v| {
        (s + v.to_radians().sin(), c + v.to_radians().cos())
    });
    let mean = s.atan2(c).to_degrees();
    let rel: Vec<f64> = values
        .iter()
        .map(|v| (v - mean + 540.0).rem_euclid(360.0) - 180.0)
        .collect();
    let m = units::median(&rel) + mean;
    (m + 540.0).rem_euclid(360.0) - 180.0
}

/// What a binary reader collected from a file and the log it builds of that, or why it cannot:
/// `collect` reads the file, its warnings going to `warnings` and with the log; `build` makes the
/// log of what it read. One reading serves the inspection and the log.
pub(crate) fn collect_and_build<C>(
    warnings: &mut Vec<Warning>,
    collect: impl FnOnce(&mut Vec<Warning>) -> Result<C>,
    build: impl FnOnce(&C, &mut Vec<Warning>) -> Result<Log>,
) -> Result<(C, Result<Parsed<Log>>)> {
    let mut read_warnings = Vec::new();
    let collected = collect(&mut read_warnings)?;
    warnings.extend(read_warnings.iter().cloned());
    let log = build(&collected, &mut read_warnings).map(|log| Parsed {
        value: log,
        warnings: read_warnings,
    });
    Ok((collected, log))
}
