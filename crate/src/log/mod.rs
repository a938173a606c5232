//! The one input representation every reader produces and the fit consumes.
//!
//! A [`Log`] holds magnetometer samples with their attitude, already converted to the crate's
//! internal frame and units (see the crate docs): nanotesla, radians, seconds, NED earth frame,
//! attitude as the unit quaternion that rotates body vectors into NED. Readers for each file
//! format live in the submodules and convert at the edge; nothing downstream knows which format
//! a log came from except through [`Log::provenance`].

use nalgebra::{UnitQuaternion, Vector3};

/// A geodetic WGS84 position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height above the WGS84 ellipsoid.
    pub height_m: f64,
}

/// An extra interference regressor sampled at the magnetometer times (battery current, throttle).
#[derive(Debug, Clone, PartialEq)]
pub struct Regressor {
    /// A name with its unit, for example `battery_current_a`.
    pub name: String,
    pub values: Vec<f64>,
}

/// Magnetometer samples with attitude and optional position, time and reference, all aligned to
/// the magnetometer timestamps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    /// Sample times on the log's own clock, seconds, non-decreasing.
    pub time_s: Vec<f64>,
    /// Magnetometer vectors in the body frame of the attitude, nT.
    pub mag_body_nt: Vec<Vector3<f64>>,
    /// Attitude per sample: the rotation taking body vectors into NED (`v_ned = q * v_body`).
    pub q_ned_from_body: Vec<UnitQuaternion<f64>>,
    /// A per-sample reference field from the file itself, NED, nT.
    pub reference_ned_nt: Option<Vec<Vector3<f64>>>,
    /// Per-sample position, when the log carries one.
    pub position: Option<Vec<Geodetic>>,
    /// Per-sample UTC as Unix seconds, when the log carries absolute time.
    pub utc_unix_s: Option<Vec<f64>>,
    /// Extra regressors, each with one value per sample.
    pub regressors: Vec<Regressor>,
    /// What the reader found and did, in sentences: source format, streams used, calibration undone.
    pub provenance: Vec<String>,
}

impl Log {
    /// Number of magnetometer samples.
    pub fn len(&self) -> usize {
        self.mag_body_nt.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mag_body_nt.is_empty()
    }
}
