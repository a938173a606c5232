//! PX4 magnetometer calibration parameters (`CAL_MAGn_*`): which set belongs to a sensor, and
//! the offsets, scale matrix and rotation they describe. How they are undone is in the parent
//! module's docs.
//!
//! Matching. Each sensor has a device id (`sensor_mag.device_id`, and
//! `vehicle_magnetometer.device_id` since PX4 1.12); the calibration set is the `n` whose
//! `CAL_MAGn_ID` equals it, whatever the instance order. Rotation: `CAL_MAGn_ROT`, or the board
//! rotation `SENS_BOARD_ROT` for internal sensors (`ROT` = −1). Reference: PX4-Autopilot
//! `src/lib/sensor_calibration/Magnetometer.cpp`, `src/lib/conversion/rotation.h`.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::GAUSS_TO_NT;
use crate::log::{Firmware, OnboardCalibration};

/// PX4/ArduPilot rotation enum → the matrix taking sensor vectors into the body frame.
pub fn rotation_matrix(rotation: i64) -> Option<Matrix3<f64>> {
    // (roll, pitch, yaw) in degrees for ROTATION_* 0..=40, as in both firmwares' rotation tables.
    const TABLE: [(f64, f64, f64); 41] = [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 45.0),
        (0.0, 0.0, 90.0),
        (0.0, 0.0, 135.0),
        (0.0, 0.0, 180.0),
        (0.0, 0.0, 225.0),
        (0.0, 0.0, 270.0),
        (0.0, 0.0, 315.0),
        (180.0, 0.0, 0.0),
        (180.0, 0.0, 45.0),
        (180.0, 0.0, 90.0),
        (180.0, 0.0, 135.0),
        (0.0, 180.0, 0.0),
        (180.0, 0.0, 225.0),
        (180.0, 0.0, 270.0),
        (180.0, 0.0, 315.0),
        (90.0, 0.0, 0.0),
        (90.0, 0.0, 45.0),
        (90.0, 0.0, 90.0),
        (90.0, 0.0, 135.0),
        (270.0, 0.0, 0.0),
        (270.0, 0.0, 45.0),
        (270.0, 0.0, 90.0),
        (270.0, 0.0, 135.0),
        (0.0, 90.0, 0.0),
        (0.0, 270.0, 0.0),
        (0.0, 180.0, 90.0),
        (0.0, 180.0, 270.0),
        (90.0, 90.0, 0.0),
        (180.0, 90.0, 0.0),
        (270.0, 90.0, 0.0),
        (90.0, 180.0, 0.0),
        (270.0, 180.0, 0.0),
        (90.0, 270.0, 0.0),
        (180.0, 270.0, 0.0),
        (270.0, 270.0, 0.0),
        (90.0, 180.0, 90.0),
        (90.0, 0.0, 270.0),
        (90.0, 68.8, 293.3),
        (0.0, 315.0, 0.0),
        (90.0, 315.0, 0.0),
    ];
    let (r, p, y) = *TABLE.get(usize::try_from(rotation).ok()?)?;
    let d = std::f64::consts::PI / 180.0;
    let m = *UnitQuaternion::from_euler_angles(r * d, p * d, y * d)
        .to_rotation_matrix()
        .matrix();
    // Snap the exact right angles.
    Some(m.map(|v| {
        if (v - v.round()).abs() < 1e-12 {
            v.round()
        } else {
            v
        }
    }))
}

/// The CAL_MAGn index whose `CAL_MAGn_ID` is `device_id`, else `fallback`.
pub(super) fn cal_index(
    params: &BTreeMap<String, f64>,
    device_id: Option<f64>,
    fallback: usize,
) -> usize {
    if let Some(id) = device_id.filter(|d| d.is_finite() && *d != 0.0) {
        for k in 0..4 {
            if params.get(&format!("CAL_MAG{k}_ID")) == Some(&id) {
                return k;
            }
        }
    }
    fallback
}

/// PX4's board level adjustment `R_z(Z_OFF) R_y(Y_OFF) R_x(X_OFF)` from `SENS_BOARD_X/Y/Z_OFF`
/// (degrees; `GetSensorLevelAdjustment`), identity when they are absent.
pub(crate) fn level_adjustment(params: &BTreeMap<String, f64>) -> Matrix3<f64> {
    let a = |n: &str| params.get(n).copied().unwrap_or(0.0).to_radians();
    *UnitQuaternion::from_euler_angles(
        a("SENS_BOARD_X_OFF"),
        a("SENS_BOARD_Y_OFF"),
        a("SENS_BOARD_Z_OFF"),
    )
    .to_rotation_matrix()
    .matrix()
}

/// The onboard calibration for CAL_MAGn, when its parameters exist. The rotation `R` includes
/// the board level adjustment `Euler(SENS_BOARD_X/Y/Z_OFF)` (`R = level · rot`, PX4
/// `Magnetometer::set_rotation`, "always apply board level adjustments") for an internal
/// magnetometer, and for an external one when `level_external` (PX4 1.11 and later).
pub(crate) fn px4_calibration(
    params: &BTreeMap<String, f64>,
    k: usize,
    external: Option<bool>,
    level_external: bool,
) -> Option<(OnboardCalibration, Matrix3<f64>, Matrix3<f64>, Vector3<f64>)> {
    let p = |s: &str| params.get(&format!("CAL_MAG{k}_{s}")).copied();
    let off = Vector3::new(p("XOFF")?, p("YOFF")?, p("ZOFF")?);
    let diag = Vector3::new(
        p("XSCALE").unwrap_or(1.0),
        p("YSCALE").unwrap_or(1.0),
        p("ZSCALE").unwrap_or(1.0),
    );
    let od = Vector3::new(
        p("XODIAG").unwrap_or(0.0),
        p("YODIAG").unwrap_or(0.0),
        p("ZODIAG").unwrap_or(0.0),
    );
    let s = Matrix3::new(diag.x, od.x, od.y, od.x, diag.y, od.z, od.y, od.z, diag.z);
    let rot_param = p("ROT");
    let board = params.get("SENS_BOARD_ROT").copied();
    // Internal sensors use the board rotation (PX4 sets CAL_MAGn_ROT to -1 for them).
    let is_internal = external == Some(false) || rot_param.map(|r| r < 0.0).unwrap_or(false);
    let rot_enum = if is_internal {
        board.unwrap_or(0.0)
    } else {
        rot_param.unwrap_or(0.0)
    } as i64;
    // ROT = 100 (ROTATION_CUSTOM, PX4 ≥ 1.14) takes Euler 3-2-1 angles from CAL_MAGn_ROLL/PITCH/YAW.
    let custom = (rot_enum == 100).then(|| {
        let d = std::f64::consts::PI / 180.0;
        let [r, p_, y] = ["ROLL", "PITCH", "YAW"].map(|a| p(a).unwrap_or(0.0) * d);
        *UnitQuaternion::from_euler_angles(r, p_, y)
            .to_rotation_matrix()
            .matrix()
    });
    let r = custom
        .or_else(|| rotation_matrix(rot_enum))
        .unwrap_or_else(Matrix3::identity);
    let r = if is_internal || level_external {
        level_adjustment(params) * r
    } else {
        r
    };
    let mut used = BTreeMap::new();
    for key in [
        "ID", "ROT", "XOFF", "YOFF", "ZOFF", "XSCALE", "YSCALE", "ZSCALE", "XODIAG", "YODIAG",
        "ZODIAG", "PRIO", "ROLL", "PITCH", "YAW",
    ] {
        if let Some(v) = p(key) {
            used.insert(format!("CAL_MAG{k}_{key}"), v);
        }
    }
    // Every magnetometer and board parameter the log lists, so that what is loaded later can
    // be judged by which parameters this firmware has.
    for (n, v) in params {
        if n.starts_with("CAL_MAG") || n.starts_with("SENS_BOARD_") || n == "MAV_SYS_ID" {
            used.insert(n.clone(), *v);
        }
    }
    let cal = OnboardCalibration {
        firmware: Firmware::Px4,
        source: format!("CAL_MAG{k}_"),
        offsets_nt: [
            off.x * GAUSS_TO_NT,
            off.y * GAUSS_TO_NT,
            off.z * GAUSS_TO_NT,
        ],
        matrix: [
            [s[(0, 0)], s[(0, 1)], s[(0, 2)]],
            [s[(1, 0)], s[(1, 1)], s[(1, 2)]],
            [s[(2, 0)], s[(2, 1)], s[(2, 2)]],
        ],
        scale: 1.0,
        motor_compensation_removed: false,
        orientation: Some(rot_enum),
        parameters: used,
        online_bias_nt: None,
        offsets_in_flight_nt: Vec::new(),
    };
    Some((cal, s, r, off))
}
