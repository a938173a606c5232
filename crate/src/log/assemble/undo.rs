//! The onboard calibration undone: the inverse of each firmware's correction, per sample, in
//! the body frame the readers keep (the mounting rotation stays applied, so a wrong rotation
//! shows up as a field that does not follow the attitude). One formula per firmware, used by
//! both readers and by [`crate::firmware::params`].
//!
//! ```text
//! ArduPilot from 3.6:   logged = M s (r + ofs) + mot      r = M⁻¹ (logged − mot) / s − ofs
//! ArduPilot 3.3–3.5:    logged = M (r + ofs + mot)        r = M⁻¹ logged − mot − ofs
//! PX4:                  c = R S (Rᵀ r − off)              r = R (S⁻¹ Rᵀ c + off)
//! ```
//!
//! `r` the raw field in the body frame, nT; `M` ArduPilot's symmetric `DIA`/`ODI` matrix (the
//! identity where the firmware has none), `s` its scale, `ofs` the offsets (added), `mot` the
//! logged motor compensation; PX4's `R` the rotation sensor → body with the level adjustment,
//! `S` the symmetric scale matrix, `off` the offsets (subtracted). References: ArduPilot
//! `AP_Compass_Backend.cpp` `correct_field` (3.3–3.5: `apply_corrections`), PX4
//! `src/lib/sensor_calibration/Magnetometer.hpp` `Correct`.

use nalgebra::{Matrix3, Vector3};

/// ArduPilot's correction of one compass, to undo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArduPilotUndo {
    pub m_inv: Matrix3<f64>,
    pub scale: f64,
    /// ArduPilot 3.3–3.5 add the motor compensation before the matrix.
    pub mot_before_matrix: bool,
}

impl ArduPilotUndo {
    /// The raw body field of a logged sample with the offsets `ofs_nt` and the motor
    /// compensation `mot_nt` in force at that sample.
    #[inline]
    pub fn raw(
        &self,
        logged_nt: &Vector3<f64>,
        mot_nt: &Vector3<f64>,
        ofs_nt: &Vector3<f64>,
    ) -> Vector3<f64> {
        if self.mot_before_matrix {
            self.m_inv * logged_nt - mot_nt - ofs_nt
        } else {
            self.m_inv * (logged_nt - mot_nt) / self.scale - ofs_nt
        }
    }
}

/// PX4's correction of one magnetometer slot, to undo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Px4Undo {
    /// `R`: sensor → body.
    pub r: Matrix3<f64>,
    pub s_inv: Matrix3<f64>,
    pub off_nt: Vector3<f64>,
}

impl Px4Undo {
    /// The raw body field `R m` of a corrected body-frame sample `c = R S (m − off)`.
    #[inline]
    pub fn raw(&self, corrected_body_nt: &Vector3<f64>) -> Vector3<f64> {
        self.r * (self.s_inv * (self.r.transpose() * corrected_body_nt) + self.off_nt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_undo_inverts_its_firmware_formula() {
        let m = Matrix3::new(1.02, 0.01, -0.02, 0.01, 0.97, 0.005, -0.02, 0.005, 1.0);
        let raw = Vector3::new(20000.0, -3000.0, 40000.0);
        let ofs = Vector3::new(12000.0, -4000.0, 700.0);
        let mot = Vector3::new(30.0, -10.0, 5.0);
        let m_inv = m.try_inverse().unwrap();
        let new = ArduPilotUndo {
            m_inv,
            scale: 1.1,
            mot_before_matrix: false,
        };
        let logged = m * ((raw + ofs) * 1.1) + mot;
        assert!((new.raw(&logged, &mot, &ofs) - raw).norm() < 1e-9);
        let old = ArduPilotUndo {
            m_inv,
            scale: 1.0,
            mot_before_matrix: true,
        };
        let logged = m * (raw + ofs + mot);
        assert!((old.raw(&logged, &mot, &ofs) - raw).norm() < 1e-9);

        let r = *nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 2.0).matrix();
        let s = Matrix3::new(1.05, 0.02, 0.0, 0.02, 0.95, -0.01, 0.0, -0.01, 1.0);
        let off = Vector3::new(-5000.0, 2000.0, 300.0);
        let m_sensor = r.transpose() * raw;
        let c = r * (s * (m_sensor - off));
        let px4 = Px4Undo {
            r,
            s_inv: s.try_inverse().unwrap(),
            off_nt: off,
        };
        assert!((px4.raw(&c) - raw).norm() < 1e-9);
    }
}
