//! The stages both binary readers (ULog, DataFlash) assemble a [`Log`] from, once the format's
//! own decoding has produced time series: which magnetometer ([`choice`]), the onboard
//! calibration undone ([`undo`]), the attitude on the magnetometer's time stamps, position and
//! UTC along the GPS track, the regressor streams, and the finished log with the window and the
//! ranges applied. What a format logs and how it is decoded stays in its reader.
//!
//! Equations (all on the magnetometer's time stamps `t_k`):
//! - attitude: `q(t_k)` by slerp between the two attitude samples around `t_k`, when both lie
//!   within the allowed gap (`--max-gap-s`, else [`crate::attitude::max_gap_s`] of the attitude);
//!   a sample without one is dropped;
//! - position: latitude and height linearly, longitude unwrapped, between the fixes around
//!   `t_k` within `max(--max-gap-s or 5 s, 10 fix intervals)`; outside, the nearest fix is held;
//! - UTC: `utc(t_k) = t_k + (utc − boot)`, the offset the reader measured from its fixes;
//! - regressors: [`align::add_regressor`] per stream, following its coverage rule.
//!
//! Conventions: seconds on the log's boot clock, radians, metres, quaternions body FRD → NED.

pub mod choice;
pub mod undo;

use nalgebra::{UnitQuaternion, Vector3};

use super::align::{self, RegressorStream};
use super::{Geodetic, Log, OnboardCalibration, ReadOptions, Regressor};
use crate::error::{Result, Warning};

/// The regressor streams a reader found, and why others were left out (one sentence each).
#[derive(Debug, Default)]
pub struct Found {
    pub streams: Vec<RegressorStream>,
    pub left_out: Vec<String>,
}

/// Attitude samples on their own clock, in time order.
pub struct Attitude {
    pub t_s: Vec<f64>,
    pub q: Vec<UnitQuaternion<f64>>,
}

impl Attitude {
    /// Samples in the order the log holds them; those out of time order (damaged time stamps)
    /// are dropped, and how many is returned with the samples.
    pub fn in_time_order(mut t_s: Vec<f64>, q: Vec<UnitQuaternion<f64>>) -> (Attitude, usize) {
        let (keep, dropped) = align::keep_time_ordered(&mut t_s);
        let q = align::pick(&q, &keep);
        (Attitude { t_s, q }, dropped)
    }

    /// The provenance line: `attitude: WHAT, N samples at R Hz`.
    pub fn sentence(&self, what: &str) -> String {
        format!(
            "attitude: {what}, {} samples at {:.1} Hz",
            self.t_s.len(),
            align::rate_hz(&self.t_s).unwrap_or(f64::NAN)
        )
    }
}

/// The attitude at each magnetometer time and which samples have one (`keep`); a coded
/// `no_attitude_dropped` info says how many do not.
pub fn attitude_at(
    att: &Attitude,
    mag_t_s: &[f64],
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> (Vec<Option<UnitQuaternion<f64>>>, Vec<bool>) {
    let max_gap = options
        .max_gap_s
        .unwrap_or_else(|| crate::attitude::max_gap_s(&att.t_s));
    let q_at = align::interp_quat(&att.t_s, &att.q, mag_t_s, max_gap);
    let keep: Vec<bool> = q_at.iter().map(|q| q.is_some()).collect();
    let cut = keep.iter().filter(|k| !**k).count();
    if cut > 0 {
        warnings.push(
            Warning::info(
                "no_attitude_dropped",
                format!(
                    "{cut} of {} magnetometer samples have no attitude within {max_gap:.3} s on \
                     both sides (outside the attitude's time span or in a gap) and are dropped",
                    mag_t_s.len()
                ),
            )
            .with("dropped", cut)
            .with("samples", mag_t_s.len())
            .with("max_gap_s", max_gap),
        );
    }
    (q_at, keep)
}

/// GPS fixes on the log's clock, in time order.
#[derive(Debug, Clone, Default)]
pub struct Track {
    pub t_s: Vec<f64>,
    pub lat_rad: Vec<f64>,
    pub lon_rad: Vec<f64>,
    pub height_m: Vec<f64>,
}

/// The position at each magnetometer time along `track` (not empty), the nearest fix held
/// outside it; a coded `position_held` info says for how many samples.
pub fn position_along(
    track: &Track,
    mag_t_s: &[f64],
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Vec<Geodetic> {
    let gap = options
        .max_gap_s
        .unwrap_or(5.0)
        .max(crate::attitude::max_gap_s(&track.t_s));
    let lat = align::interp_scalar(&track.t_s, &track.lat_rad, mag_t_s, gap);
    let lon = align::interp_angle(&track.t_s, &track.lon_rad, mag_t_s, gap);
    let h = align::interp_scalar(&track.t_s, &track.height_m, mag_t_s, gap);
    let mut held = 0;
    let pos: Vec<Geodetic> = (0..mag_t_s.len())
        .map(|i| match (lat[i], lon[i], h[i]) {
            (Some(a), Some(b), Some(c)) => Geodetic {
                lat_rad: a,
                lon_rad: b,
                height_m: c,
            },
            _ => {
                // Hold the nearest fix: position changes the field slowly.
                held += 1;
                let k = align::nearest(&track.t_s, mag_t_s[i]);
                Geodetic {
                    lat_rad: track.lat_rad[k],
                    lon_rad: track.lon_rad[k],
                    height_m: track.height_m[k],
                }
            }
        })
        .collect();
    if held > 0 {
        warnings.push(
            Warning::info(
                "position_held",
                format!(
                    "{held} magnetometer samples lie outside the GPS fixes (or in gaps); the \
                     nearest fix is used for their position"
                ),
            )
            .with("samples", held),
        );
    }
    pos
}

/// UTC (Unix seconds) of each magnetometer time, from the offset UTC − boot time.
pub fn utc_along(mag_t_s: &[f64], utc_minus_boot_s: f64) -> Vec<f64> {
    mag_t_s.iter().map(|t| t + utc_minus_boot_s).collect()
}

/// The regressor streams on the magnetometer times ([`align::add_regressor`] each, which may
/// clear `keep` in a stream's gaps), with the provenance of each and of those left out.
pub fn regressors(
    found: &Found,
    mag_t_s: &[f64],
    options: &ReadOptions,
    keep: &mut [bool],
    provenance: &mut Vec<String>,
) -> Vec<Regressor> {
    let mut out = Vec::new();
    for s in &found.streams {
        align::add_regressor(s, mag_t_s, options.max_gap_s, keep, &mut out, provenance);
    }
    if !found.left_out.is_empty() {
        provenance.push(format!(
            "regressors left out: {}",
            found.left_out.join("; ")
        ));
    }
    out
}

/// Everything a reader assembled, per magnetometer sample.
pub struct Parts {
    pub time_s: Vec<f64>,
    pub mag_body_nt: Vec<Vector3<f64>>,
    pub q_at: Vec<Option<UnitQuaternion<f64>>>,
    /// Which samples stay (an attitude, and no regressor gap that cuts).
    pub keep: Vec<bool>,
    pub position: Option<Vec<Geodetic>>,
    pub utc_unix_s: Option<Vec<f64>>,
    pub regressors: Vec<Regressor>,
    pub provenance: Vec<String>,
    pub onboard_calibration: Option<OnboardCalibration>,
}

/// The finished log: the samples `keep` marks, then the window and the ranges of `options`.
pub fn finish(parts: Parts, options: &ReadOptions, warnings: &mut Vec<Warning>) -> Result<Log> {
    let mut log = Log {
        time_s: parts.time_s,
        mag_body_nt: parts.mag_body_nt,
        q_ned_from_body: parts
            .q_at
            .into_iter()
            .map(|q| q.unwrap_or_else(UnitQuaternion::identity))
            .collect(),
        reference_ned_nt: None,
        position: parts.position,
        utc_unix_s: parts.utc_unix_s,
        regressors: parts.regressors,
        provenance: parts.provenance,
        source_rows: None,
        onboard_calibration: parts.onboard_calibration,
    };
    align::retain(&mut log, &parts.keep);
    align::apply_window(&mut log, options.window_s, warnings)?;
    align::apply_ranges(&mut log, &options.ranges_s, warnings)?;
    Ok(log)
}
