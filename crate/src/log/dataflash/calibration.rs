//! ArduPilot compass calibration parameters: which `COMPASS_*` set belongs to a `MAG` message,
//! and the offsets, soft-iron matrix and scale it describes (the correction and its inverse are
//! in the parent module's docs). Instance `n` (from `MAG` with `I = n`, or `MAG2`/`MAG3`) uses the
//! parameter suffix `""`, `2`, `3`. Reference: ArduPilot `libraries/AP_Compass/AP_Compass.cpp`
//! (parameter table) and `AP_Compass_Backend.cpp` (`correct_field`).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use super::MILLIGAUSS_NT;

/// ArduPilot applies `COMPASS_SCALE` only inside `[1/1.5, 1.5]` (`COMPASS_MAX_SCALE_FACTOR`).
pub(crate) const SCALE_MAX: f64 = 1.5;
use crate::log::{Firmware, OnboardCalibration};

/// The firmware version `(major, minor)` of a version line such as `ArduCopter V3.4.6 (…)`.
pub(crate) fn version_of(line: &str) -> Option<(u32, u32)> {
    let at = line
        .find(" V")
        .map(|i| i + 2)
        .or_else(|| line.starts_with('V').then_some(1))?;
    let mut parts = line[at..].split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next()?.parse().ok()?;
    Some((major, minor))
}

/// The compass instance index (0, 1, 2) of a MAG message.
pub(super) fn compass_index(name: &str, inst: u8) -> usize {
    match name {
        "MAG2" => 1,
        "MAG3" => 2,
        _ => inst as usize,
    }
}

/// The calibration parameters of compass `k`.
pub(crate) fn ardupilot_calibration(
    params: &BTreeMap<String, f64>,
    k: usize,
) -> (OnboardCalibration, Matrix3<f64>, f64, Vector3<f64>) {
    let sfx = if k == 0 {
        String::new()
    } else {
        (k + 1).to_string()
    };
    let mut used = BTreeMap::new();
    let mut get = |name: String, default: f64| {
        let v = params.get(&name).copied();
        if let Some(v) = v {
            used.insert(name, v);
        }
        v.unwrap_or(default)
    };
    let ofs = Vector3::new(
        get(format!("COMPASS_OFS{sfx}_X"), 0.0),
        get(format!("COMPASS_OFS{sfx}_Y"), 0.0),
        get(format!("COMPASS_OFS{sfx}_Z"), 0.0),
    );
    let mut dia = Vector3::new(
        get(format!("COMPASS_DIA{sfx}_X"), 1.0),
        get(format!("COMPASS_DIA{sfx}_Y"), 1.0),
        get(format!("COMPASS_DIA{sfx}_Z"), 1.0),
    );
    if dia == Vector3::zeros() {
        dia = Vector3::new(1.0, 1.0, 1.0);
    }
    let odi = Vector3::new(
        get(format!("COMPASS_ODI{sfx}_X"), 0.0),
        get(format!("COMPASS_ODI{sfx}_Y"), 0.0),
        get(format!("COMPASS_ODI{sfx}_Z"), 0.0),
    );
    // The firmware applies the scale only inside 1/1.5…1.5 (`correct_field`); 0 means none.
    let mut scale = get(format!("COMPASS_SCALE{sfx}"), 1.0);
    if !(1.0 / SCALE_MAX..=SCALE_MAX).contains(&scale) {
        scale = 1.0;
    }
    let orient = params.get(&format!("COMPASS_ORIENT{sfx}")).copied();
    if let Some(o) = orient {
        used.insert(format!("COMPASS_ORIENT{sfx}"), o);
    }
    // Every compass parameter the log lists, so that what is loaded later can be judged by
    // which parameters this firmware has and what the other compasses hold.
    for (n, v) in params {
        if n.starts_with("COMPASS_") || n.starts_with("CUST_ROT") || n == "AHRS_ORIENTATION" {
            used.insert(n.clone(), *v);
        }
    }
    let m = Matrix3::new(
        dia.x, odi.x, odi.y, odi.x, dia.y, odi.z, odi.y, odi.z, dia.z,
    );
    let cal = OnboardCalibration {
        firmware: Firmware::ArduPilot,
        source: format!("COMPASS_*{sfx}"),
        offsets_nt: [
            ofs.x * MILLIGAUSS_NT,
            ofs.y * MILLIGAUSS_NT,
            ofs.z * MILLIGAUSS_NT,
        ],
        matrix: [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ],
        scale,
        motor_compensation_removed: false,
        orientation: orient.map(|o| o as i64),
        parameters: used,
        online_bias_nt: None,
        offsets_in_flight_nt: Vec::new(),
    };
    (cal, m, scale, ofs)
}
