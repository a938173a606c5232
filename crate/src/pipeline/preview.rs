//! The preview of a log before any fit: the whole log decimated for the page's time plot and
//! range brush (raw field, intensity, attitude, height, and the throttle or current).

use crate::error::{Parsed, Result};
use crate::log::{self, ReadOptions};
use crate::series;
use serde::Serialize;

/// The whole log, decimated for the page's time plot and window brush, before any fit.
#[derive(Debug, Clone, Serialize)]
pub struct Preview {
    pub samples: usize,
    pub decimated: bool,
    pub time_s: Vec<f64>,
    /// Raw magnetometer, body x, y, z, nT.
    pub mag_body_nt: [Vec<f64>; 3],
    /// `|H_o|`, nT.
    pub intensity_nt: Vec<f64>,
    /// Aerospace angles of the attitude, degrees.
    pub roll_deg: Vec<f64>,
    pub pitch_deg: Vec<f64>,
    pub yaw_deg: Vec<f64>,
    /// Height above the ellipsoid, m, when the log has a position: to find take-off and landing.
    pub height_m: Option<Vec<f64>>,
    /// What the vehicle's power was doing: the throttle regressor, else the battery current,
    /// when the log has one.
    pub activity: Option<PreviewTrace>,
}

/// One named trace of the preview.
#[derive(Debug, Clone, Serialize)]
pub struct PreviewTrace {
    pub name: String,
    pub values: Vec<f64>,
}

/// Reads a file ignoring any time window or ranges and decimates it for plotting (`buckets` min/max pairs).
pub fn preview(
    bytes: &[u8],
    file_name: &str,
    read: &ReadOptions,
    buckets: usize,
) -> Result<Parsed<Preview>> {
    let mut read = read.clone();
    read.window_s = None;
    read.ranges_s.clear();
    let Parsed {
        value: log,
        warnings,
    } = log::read_log(bytes, file_name, &read)?;
    let activity = ["throttle", "battery_current"]
        .iter()
        .find_map(|stem| log.regressors.iter().find(|r| r.name.starts_with(stem)));
    let (time_s, cols, decimated) =
        series::decimate(&log.time_s, log.len(), buckets.max(16), |k| {
            let m = log.mag_body_nt[k];
            let (r, p, y) = crate::attitude::aerospace_from_q(&log.q_ned_from_body[k]);
            [
                m.x,
                m.y,
                m.z,
                m.norm(),
                r.to_degrees(),
                p.to_degrees(),
                y.to_degrees(),
                log.position.as_ref().map_or(0.0, |p| p[k].height_m),
                activity.map_or(0.0, |a| a.values[k]),
            ]
        });
    let mut it = cols.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let mag_body_nt = [next(), next(), next()];
    let intensity_nt = next();
    let (roll_deg, pitch_deg, yaw_deg) = (next(), next(), next());
    let (height, activity_values) = (next(), next());
    Ok(Parsed {
        value: Preview {
            samples: log.len(),
            decimated,
            time_s,
            mag_body_nt,
            intensity_nt,
            roll_deg,
            pitch_deg,
            yaw_deg,
            height_m: log.position.as_ref().map(|_| height),
            activity: activity.map(|a| PreviewTrace {
                name: a.name.clone(),
                values: activity_values,
            }),
        },
        warnings,
    })
}
