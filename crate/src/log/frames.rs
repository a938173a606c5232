//! The attitude conventions accepted at the edge, converted to `q_ned_from_body`.
//!
//! - Paper, eq. 1: `A_g = R_x(γ) R_y(β) R_z(α)` (passive z–y–x) maps ENU vectors to body
//!   vectors, `v_body = A_g v_enu`, so `R_ned_from_body = T A_gᵀ` with `T` the ENU↔NED swap.
//! - Aerospace: roll φ, pitch θ, yaw ψ (z–y–x, yaw clockwise from north), NED earth, FRD body:
//!   `R_ned_from_body = R_z(ψ) R_y(θ) R_x(φ)` (active rotations).
//! - Quaternion: Hamilton `w, x, y, z` rotating body vectors into NED, used as is after
//!   normalisation.
//!
//! The conversions themselves are [`crate::attitude`]'s; this module adds the reader's
//! tolerance for quaternions and the tests that pin the conventions to DOMAIN.md's numbers.

use crate::trig::sin_cos;
use nalgebra::{Quaternion, UnitQuaternion};

pub use crate::attitude::{enu_from_ned, ned_from_enu, paper_a_g, q_from_aerospace, q_from_paper};

/// A unit quaternion from Hamilton components, or `None` when the norm is far from 1 or not
/// finite (a norm within 10 % of 1 is renormalised; that covers float32 logging and rounding).
pub fn q_from_components(w: f64, x: f64, y: f64, z: f64) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(w, x, y, z);
    let n = q.norm();
    if !n.is_finite() || (n - 1.0).abs() > 0.1 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn paper_reference_value() {
        // DOMAIN.md §4: A_g(30°, 10°, −20°).
        let d = std::f64::consts::PI / 180.0;
        let a = paper_a_g(30.0 * d, 10.0 * d, -20.0 * d);
        assert!((a[(0, 0)] - 0.852868532).abs() < 1e-9);
        assert!((a[(1, 2)] - (-0.3368240888)).abs() < 1e-9);
        // The quaternion reproduces A_g on an ENU vector through NED.
        let q = q_from_paper(30.0 * d, 10.0 * d, -20.0 * d);
        let h_enu = Vector3::new(-2135.5, 35186.7, -33265.9);
        let body_direct = a * h_enu;
        let body_via_q = q.inverse() * ned_from_enu(&h_enu);
        assert!((body_direct - body_via_q).norm() < 1e-8);
    }

    #[test]
    fn aerospace_yaw_is_clockwise_from_north() {
        // Yaw 90°: body x (forward) points east.
        let q = q_from_aerospace(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let fwd_ned = q * Vector3::x();
        assert!((fwd_ned - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        // Pitch up 90°: forward points up (−down).
        let q = q_from_aerospace(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!((q * Vector3::x() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }
}

/// [`q_from_aerospace`] with [`crate::trig::sin_cos`]: the same quaternion to about 1e-16.
#[inline]
pub fn q_from_aerospace_fast(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> UnitQuaternion<f64> {
    let (sr, cr) = sin_cos(roll_rad * 0.5);
    let (sp, cp) = sin_cos(pitch_rad * 0.5);
    let (sy, cy) = sin_cos(yaw_rad * 0.5);
    UnitQuaternion::new_unchecked(Quaternion::new(
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ))
}

/// [`q_from_paper`] without matrices: `A_g(α, β, γ)` is the aerospace `C_bn` of
/// (roll γ, pitch β, yaw α) with ENU in place of NED, so `q = q_T ⊗ q_aero(γ, β, α)` with
/// `q_T = (0, 1/√2, 1/√2, 0)` the ENU↔NED swap (a half turn about the north-east diagonal).
#[inline]
pub fn q_from_paper_fast(alpha_rad: f64, beta_rad: f64, gamma_rad: f64) -> UnitQuaternion<f64> {
    let a = q_from_aerospace_fast(gamma_rad, beta_rad, alpha_rad).into_inner();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    // (0, h, h, 0) ⊗ (w, x, y, z), Hamilton product.
    UnitQuaternion::new_unchecked(Quaternion::new(
        -h * a.i - h * a.j,
        h * a.w + h * a.k,
        h * a.w - h * a.k,
        h * a.j - h * a.i,
    ))
}

#[cfg(test)]
mod fast_tests {
    use super::*;

    #[test]
    fn fast_quaternions_agree() {
        let d = std::f64::consts::PI / 180.0;
        for (a, b, g) in [
            (30.0, 10.0, -20.0),
            (-170.0, 85.0, 179.0),
            (359.0, -45.0, 0.5),
            (0.0, 0.0, 0.0),
        ] {
            let (a, b, g) = (a * d, b * d, g * d);
            assert!(q_from_aerospace_fast(a, b, g).angle_to(&q_from_aerospace(a, b, g)) < 1e-12);
            assert!(q_from_paper_fast(a, b, g).angle_to(&q_from_paper(a, b, g)) < 1e-12);
        }
    }
}
