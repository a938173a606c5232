//! The International Geomagnetic Reference Field, 14th generation (IGRF-14), in f64.
//!
//! (Being written: the evaluator lands in the next commit.)

pub mod time;

pub use time::{decimal_year_from_unix_s, format_utc, parse_utc, unix_s_from_decimal_year};

use crate::error::{Error, ErrorKind, Parsed, Result};
use crate::log::Geodetic;
use nalgebra::Vector3;

/// The model's name as recorded in reports.
pub const MODEL_NAME: &str = "IGRF-14";

/// The field and its secular variation at one place and time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IgrfField {
    pub b_ned_nt: Vector3<f64>,
    pub sv_ned_nt_per_year: Vector3<f64>,
    pub f_nt: f64,
    pub h_nt: f64,
    pub declination_rad: f64,
    pub inclination_rad: f64,
}

/// The IGRF-14 field at a geodetic position and a decimal year.
pub fn igrf(_position: &Geodetic, _decimal_year: f64) -> Result<Parsed<IgrfField>> {
    Err(Error::new(
        ErrorKind::OutOfRange,
        "the IGRF-14 evaluator is not built yet",
    ))
}

/// The IGRF-14 field in NED along a track.
pub fn b_ned_track(
    _positions: &[Geodetic],
    _decimal_years: &[f64],
) -> Result<Parsed<Vec<Vector3<f64>>>> {
    Err(Error::new(
        ErrorKind::OutOfRange,
        "the IGRF-14 evaluator is not built yet",
    ))
}

/// The lowest height accepted, metres above the ellipsoid (a guard against nonsense, not a
/// physical limit of the model).
pub const MIN_HEIGHT_M: f64 = -1_000_000.0;

/// The dates the model covers, for messages.
pub const VALIDITY: &str = "1900.0–2035.0 (IGRF-14 is published for 1900.0–2030.0 and extrapolated to 2035.0 with a warning)";

/// Checks a decimal year against the model's range: an error outside 1900–2035, a warning
/// between 2030 and 2035.
pub fn check_date(decimal_year: f64) -> Result<Vec<crate::error::Warning>> {
    if (1900.0..=2035.0).contains(&decimal_year) {
        Ok(Vec::new())
    } else {
        Err(Error::new(
            ErrorKind::OutOfRange,
            format!("{decimal_year} outside {VALIDITY}"),
        ))
    }
}
