//! The firmwares' standard sensor rotations, and the orientation check.
//!
//! Both firmwares name a sensor mounting by an enum whose matrix `R` takes sensor vectors into
//! the body frame, `v_body = R v_sensor`, with `R = R_z(yaw) R_y(pitch) R_x(roll)` (Euler 3-2-1).
//!
//! - ArduPilot `libraries/AP_Math/rotations.h` (`enum Rotation`, values 0–43, 101/102 custom;
//!   `Vector3::rotate` in `vector3.cpp` for the matrices). Entry 38 is written there as an
//!   explicit matrix (roll 90°, pitch ≈ 68.8°, yaw ≈ 293.3°), which is used as is.
//! - PX4 `src/lib/conversion/rotation.h` (`rot_lookup`, values 0–47, integer degrees; 38 is
//!   roll 90, pitch 68, yaw 293 there) and `CAL_MAGn_ROT = 100` with `CAL_MAGn_ROLL/PITCH/YAW`.
//!
//! The check ([`check`]): an external compass's fitted misalignment `U` means its true mounting
//! is `U · R_current`; each standard enum `R_j` is scored by the angle of `R_jᵀ U R_current`
//! (the rotation still left over if the enum were chosen), and the best one is reported with the
//! angle it leaves, beside the angle the current setting leaves.

use crate::log::Firmware;
use nalgebra::{Matrix3, UnitQuaternion};

/// `(value, name, roll, pitch, yaw)` in degrees, ArduPilot (`rotations.h`).
const ARDUPILOT: [(i64, &str, f64, f64, f64); 44] = [
    (0, "None", 0.0, 0.0, 0.0),
    (1, "Yaw45", 0.0, 0.0, 45.0),
    (2, "Yaw90", 0.0, 0.0, 90.0),
    (3, "Yaw135", 0.0, 0.0, 135.0),
    (4, "Yaw180", 0.0, 0.0, 180.0),
    (5, "Yaw225", 0.0, 0.0, 225.0),
    (6, "Yaw270", 0.0, 0.0, 270.0),
    (7, "Yaw315", 0.0, 0.0, 315.0),
    (8, "Roll180", 180.0, 0.0, 0.0),
    (9, "Roll180Yaw45", 180.0, 0.0, 45.0),
    (10, "Roll180Yaw90", 180.0, 0.0, 90.0),
    (11, "Roll180Yaw135", 180.0, 0.0, 135.0),
    (12, "Pitch180", 0.0, 180.0, 0.0),
    (13, "Roll180Yaw225", 180.0, 0.0, 225.0),
    (14, "Roll180Yaw270", 180.0, 0.0, 270.0),
    (15, "Roll180Yaw315", 180.0, 0.0, 315.0),
    (16, "Roll90", 90.0, 0.0, 0.0),
    (17, "Roll90Yaw45", 90.0, 0.0, 45.0),
    (18, "Roll90Yaw90", 90.0, 0.0, 90.0),
    (19, "Roll90Yaw135", 90.0, 0.0, 135.0),
    (20, "Roll270", 270.0, 0.0, 0.0),
    (21, "Roll270Yaw45", 270.0, 0.0, 45.0),
    (22, "Roll270Yaw90", 270.0, 0.0, 90.0),
    (23, "Roll270Yaw135", 270.0, 0.0, 135.0),
    (24, "Pitch90", 0.0, 90.0, 0.0),
    (25, "Pitch270", 0.0, 270.0, 0.0),
    (26, "Pitch180Yaw90", 0.0, 180.0, 90.0),
    (27, "Pitch180Yaw270", 0.0, 180.0, 270.0),
    (28, "Roll90Pitch90", 90.0, 90.0, 0.0),
    (29, "Roll180Pitch90", 180.0, 90.0, 0.0),
    (30, "Roll270Pitch90", 270.0, 90.0, 0.0),
    (31, "Roll90Pitch180", 90.0, 180.0, 0.0),
    (32, "Roll270Pitch180", 270.0, 180.0, 0.0),
    (33, "Roll90Pitch270", 90.0, 270.0, 0.0),
    (34, "Roll180Pitch270", 180.0, 270.0, 0.0),
    (35, "Roll270Pitch270", 270.0, 270.0, 0.0),
    (36, "Roll90Pitch180Yaw90", 90.0, 180.0, 90.0),
    (37, "Roll90Yaw270", 90.0, 0.0, 270.0),
    (38, "Roll90Pitch68Yaw293", 90.0, 68.8, 293.3),
    (39, "Pitch315", 0.0, 315.0, 0.0),
    (40, "Roll90Pitch315", 90.0, 315.0, 0.0),
    (41, "Pitch7", 0.0, 7.0, 0.0),
    (42, "Roll45", 45.0, 0.0, 0.0),
    (43, "Roll315", 315.0, 0.0, 0.0),
];

/// ArduPilot's entry 38 exactly as `Vector3::rotate` writes it (rows of `R`).
const ARDUPILOT_38: [[f64; 3]; 3] = [
    [0.143038972312237, 0.368776486503204, -0.918446381343087],
    [-0.332132777796647, -0.856289421466419, -0.395545502562965],
    [-0.932323801215512, 0.361624570082092, 0.0],
];

/// `(value, roll, pitch, yaw)` in degrees, PX4 (`rot_lookup`).
const PX4: [(i64, f64, f64, f64); 48] = [
    (0, 0.0, 0.0, 0.0),
    (1, 0.0, 0.0, 45.0),
    (2, 0.0, 0.0, 90.0),
    (3, 0.0, 0.0, 135.0),
    (4, 0.0, 0.0, 180.0),
    (5, 0.0, 0.0, 225.0),
    (6, 0.0, 0.0, 270.0),
    (7, 0.0, 0.0, 315.0),
    (8, 180.0, 0.0, 0.0),
    (9, 180.0, 0.0, 45.0),
    (10, 180.0, 0.0, 90.0),
    (11, 180.0, 0.0, 135.0),
    (12, 0.0, 180.0, 0.0),
    (13, 180.0, 0.0, 225.0),
    (14, 180.0, 0.0, 270.0),
    (15, 180.0, 0.0, 315.0),
    (16, 90.0, 0.0, 0.0),
    (17, 90.0, 0.0, 45.0),
    (18, 90.0, 0.0, 90.0),
    (19, 90.0, 0.0, 135.0),
    (20, 270.0, 0.0, 0.0),
    (21, 270.0, 0.0, 45.0),
    (22, 270.0, 0.0, 90.0),
    (23, 270.0, 0.0, 135.0),
    (24, 0.0, 90.0, 0.0),
    (25, 0.0, 270.0, 0.0),
    (26, 0.0, 180.0, 90.0),
    (27, 0.0, 180.0, 270.0),
    (28, 90.0, 90.0, 0.0),
    (29, 180.0, 90.0, 0.0),
    (30, 270.0, 90.0, 0.0),
    (31, 90.0, 180.0, 0.0),
    (32, 270.0, 180.0, 0.0),
    (33, 90.0, 270.0, 0.0),
    (34, 180.0, 270.0, 0.0),
    (35, 270.0, 270.0, 0.0),
    (36, 90.0, 180.0, 90.0),
    (37, 90.0, 0.0, 270.0),
    (38, 90.0, 68.0, 293.0),
    (39, 0.0, 315.0, 0.0),
    (40, 90.0, 315.0, 0.0),
    (41, 270.0, 0.0, 180.0),
    (42, 270.0, 0.0, 270.0),
    (43, 0.0, 90.0, 180.0),
    (44, 0.0, 9.0, 180.0),
    (45, 0.0, 45.0, 0.0),
    (46, 270.0, 0.0, 225.0),
    (47, 270.0, 0.0, 315.0),
];

/// ArduPilot's custom rotation slots (`ROTATION_CUSTOM_1`, `_2`) and the pre-4.2 custom value.
pub const ARDUPILOT_CUSTOM_1: i64 = 101;
pub const ARDUPILOT_CUSTOM_2: i64 = 102;
pub const ARDUPILOT_CUSTOM_OLD: i64 = 100;
/// PX4's `ROTATION_CUSTOM` (Euler angles in `CAL_MAGn_ROLL/PITCH/YAW`).
pub const PX4_CUSTOM: i64 = 100;

/// `R_z(yaw) R_y(pitch) R_x(roll)` from degrees, with exact right angles snapped.
pub fn from_euler_deg(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let m =
        *UnitQuaternion::from_euler_angles(roll.to_radians(), pitch.to_radians(), yaw.to_radians())
            .to_rotation_matrix()
            .matrix();
    m.map(|v| {
        if (v - v.round()).abs() < 1e-12 {
            v.round()
        } else {
            v
        }
    })
}

/// Euler 3-2-1 angles `(roll, pitch, yaw)` in degrees of a rotation matrix.
pub fn euler_deg(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let (roll, pitch, yaw) = rot.euler_angles();
    (roll.to_degrees(), pitch.to_degrees(), yaw.to_degrees())
}

/// The standard enum values of a firmware (custom rotations excluded).
pub fn values(firmware: Firmware) -> Vec<i64> {
    match firmware {
        Firmware::ArduPilot => ARDUPILOT.iter().map(|e| e.0).collect(),
        Firmware::Px4 => PX4.iter().map(|e| e.0).collect(),
    }
}

/// The matrix of a standard enum value, `v_body = R v_sensor`, or `None` for a value the
/// firmware does not define (or a custom one).
pub fn matrix(firmware: Firmware, value: i64) -> Option<Matrix3<f64>> {
    match firmware {
        Firmware::ArduPilot if value == 38 => {
            let a = ARDUPILOT_38;
            Some(Matrix3::new(
                a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], a[2][0], a[2][1], a[2][2],
            ))
        }
        Firmware::ArduPilot => ARDUPILOT
            .iter()
            .find(|e| e.0 == value)
            .map(|e| from_euler_deg(e.2, e.3, e.4)),
        Firmware::Px4 => PX4
            .iter()
            .find(|e| e.0 == value)
            .map(|e| from_euler_deg(e.1, e.2, e.3)),
    }
}

/// A readable name of an enum value.
pub fn name(firmware: Firmware, value: i64) -> String {
    match firmware {
        Firmware::ArduPilot => ARDUPILOT
            .iter()
            .find(|e| e.0 == value)
            .map(|e| e.1.to_string())
            .unwrap_or_else(|| format!("rotation {value}")),
        Firmware::Px4 => PX4
            .iter()
            .find(|e| e.0 == value)
            .map(|e| {
                let mut parts = Vec::new();
                for (label, deg) in [("Roll", e.1), ("Pitch", e.2), ("Yaw", e.3)] {
                    if deg != 0.0 {
                        parts.push(format!("{label}{deg}"));
                    }
                }
                if parts.is_empty() {
                    "None".into()
                } else {
                    parts.join("")
                }
            })
            .unwrap_or_else(|| format!("rotation {value}")),
    }
}

/// The outcome of the orientation check.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OrientationCheck {
    /// The orientation the log was recorded with.
    pub current: i64,
    pub current_name: String,
    /// The rotation left over with the current orientation, degrees (the fitted misalignment).
    pub current_residual_deg: f64,
    /// The standard orientation closest to the fitted mounting.
    pub best: i64,
    pub best_name: String,
    /// The rotation left over with the best standard orientation, degrees.
    pub best_residual_deg: f64,
    /// The three runners-up with their residuals, degrees.
    pub runners_up: Vec<(i64, String, f64)>,
    /// One sentence for people.
    pub verdict: String,
}

/// Tests every standard orientation against the fitted misalignment `u` (the rotation the
/// compass needs on top of `current`).
pub fn check(firmware: Firmware, current: i64, u: &Matrix3<f64>) -> Option<OrientationCheck> {
    let r_current = matrix(firmware, current)?;
    let wanted = u * r_current;
    let mut scored: Vec<(i64, f64)> = values(firmware)
        .into_iter()
        .filter_map(|v| {
            matrix(firmware, v).map(|r| {
                (
                    v,
                    super::rotation_angle_rad(&(r.transpose() * wanted)).to_degrees(),
                )
            })
        })
        .collect();
    scored.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (best, best_residual) = scored[0];
    let current_residual = super::rotation_angle_rad(u).to_degrees();
    let verdict = if best == current || best_residual >= current_residual - 1e-9 {
        format!(
            "the current orientation {} ({}) fits best among the standard ones; {:.2}° of misalignment is left",
            current,
            name(firmware, current),
            current_residual
        )
    } else {
        format!(
            "orientation {} ({}) fits the data better than the current {} ({}): {:.2}° left instead of {:.2}°",
            best,
            name(firmware, best),
            current,
            name(firmware, current),
            best_residual,
            current_residual
        )
    };
    Some(OrientationCheck {
        current,
        current_name: name(firmware, current),
        current_residual_deg: current_residual,
        best,
        best_name: name(firmware, best),
        best_residual_deg: best_residual,
        runners_up: scored[1..4.min(scored.len())]
            .iter()
            .map(|(v, d)| (*v, name(firmware, *v), *d))
            .collect(),
        verdict,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn yaw_90_turns_x_into_y_as_the_firmware_code_does() {
        // ArduPilot ROTATION_YAW_90: tmp = x; x = -y; y = tmp.
        let r = matrix(Firmware::ArduPilot, 2).unwrap();
        assert_eq!(
            r * Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(-2.0, 1.0, 3.0)
        );
        // ROTATION_ROLL_180: y = -y; z = -z.
        let r = matrix(Firmware::Px4, 8).unwrap();
        assert_eq!(
            r * Vector3::new(1.0, 2.0, 3.0),
            Vector3::new(1.0, -2.0, -3.0)
        );
    }

    #[test]
    fn ardupilot_38_is_close_to_its_euler_name_and_a_rotation() {
        let r = matrix(Firmware::ArduPilot, 38).unwrap();
        assert!((r * r.transpose() - Matrix3::identity()).abs().max() < 1e-12);
        let e = from_euler_deg(90.0, 68.8, 293.3);
        assert!(super::super::rotation_angle_rad(&(e.transpose() * r)).to_degrees() < 0.05);
        let (roll, pitch, yaw) = euler_deg(&e);
        assert!((roll - 90.0).abs() < 1e-9 && (pitch - 68.8).abs() < 1e-9);
        assert!((yaw - (293.3 - 360.0)).abs() < 1e-9);
    }

    #[test]
    fn the_check_finds_a_compass_mounted_yaw_90_off() {
        // Current None, true mounting Yaw90 plus 1° of tilt.
        let u = from_euler_deg(1.0, 0.0, 90.0);
        let c = check(Firmware::ArduPilot, 0, &u).unwrap();
        assert_eq!(c.best, 2);
        assert!((c.best_residual_deg - 1.0).abs() < 1e-9);
        assert!((c.current_residual_deg - 90.0).abs() < 0.1);
        assert!(c.verdict.contains("Yaw90"));
        let c = check(Firmware::Px4, 0, &from_euler_deg(0.5, 0.0, 0.0)).unwrap();
        assert_eq!(c.best, 0);
    }
}
