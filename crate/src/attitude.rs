//! Attitude conventions and frame swaps.
//!
//! Inside the crate an attitude is the unit quaternion `q_ned_from_body` that rotates body
//! vectors into the North-East-Down earth frame, `v_ned = q * v_body`. Its inverse, the matrix
//! `C_bn = R(q)ᵀ`, takes an earth-frame vector (the reference field) into the body frame. Three
//! input conventions are converted here, each in one sentence:
//!
//! - **Paper (Zhang et al. 2016, eq. 1):** `A_g = R_x(γ) R_y(β) R_z(α)` maps an East-North-Up
//!   vector into the body frame, with the passive rotations
//!   `R_z(α) = [[cα, sα, 0], [−sα, cα, 0], [0, 0, 1]]`,
//!   `R_y(β) = [[cβ, 0, −sβ], [0, 1, 0], [sβ, 0, cβ]]`,
//!   `R_x(γ) = [[1, 0, 0], [0, cγ, sγ], [0, −sγ, cγ]]`; α is positive counter-clockwise seen
//!   from above.
//! - **Aerospace (autopilots, most INS):** `C_bn = R_x(roll) R_y(pitch) R_z(yaw)` with the same
//!   passive matrices maps a NED vector into the FRD body frame; yaw is clockwise from north.
//! - **Quaternion:** Hamilton `(w, x, y, z)` rotating FRD body vectors into NED, as PX4 logs
//!   `vehicle_attitude.q`.
//!
//! Because ENU and NED differ by the fixed swap `E = y_NED, N = x_NED, U = −z_NED`, the paper's
//! matrix relates to the internal one by `C_bn = A_g · T_enu_from_ned`.
//!
//! Between two attitude samples the attitude is the shortest-path slerp
//! `q(u) = a · exp(u · log(a⁻¹ b))`, `0 ≤ u ≤ 1`; it bridges no gap longer than [`max_gap_s`]
//! (ten median sample intervals, at least 0.5 s). The readers' alignment and the fit's lag
//! interpolation both use these two, so a log is cut and interpolated one way everywhere.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The angle of a rotation matrix, radians: `acos((trace − 1) / 2)`, the argument clamped so
/// that rounding cannot leave the domain.
pub fn rotation_angle_rad(r: &Matrix3<f64>) -> f64 {
    ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos()
}

/// The passive rotation about x used by eq. 1: `[[1, 0, 0], [0, c, s], [0, −s, c]]`.
pub fn r_x(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)
}

/// The passive rotation about y used by eq. 1: `[[c, 0, −s], [0, 1, 0], [s, 0, c]]`.
pub fn r_y(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// The passive rotation about z used by eq. 1: `[[c, s, 0], [−s, c, 0], [0, 0, 1]]`.
pub fn r_z(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The paper's `A_g = R_x(γ) R_y(β) R_z(α)`: the matrix taking ENU vectors into the body frame.
pub fn paper_a_g(alpha_rad: f64, beta_rad: f64, gamma_rad: f64) -> Matrix3<f64> {
    r_x(gamma_rad) * r_y(beta_rad) * r_z(alpha_rad)
}

/// The paper's angles `(α, β, γ)` of a matrix of the form `A_g` (eq. 1 inverted):
/// `α = atan2(A12, A11)`, `β = −asin(A13)`, `γ = atan2(A23, A33)`.
///
/// At β = ±90° (gimbal lock) only α ∓ γ is defined; then γ = 0 and `α = atan2(−A21, A22)`.
pub fn paper_angles(a_g: &Matrix3<f64>) -> (f64, f64, f64) {
    let beta = -a_g[(0, 2)].clamp(-1.0, 1.0).asin();
    if a_g[(0, 2)].abs() > 1.0 - 1e-12 {
        return (-a_g[(1, 0)].atan2(a_g[(1, 1)]), beta, 0.0);
    }
    let alpha = a_g[(0, 1)].atan2(a_g[(0, 0)]);
    let gamma = a_g[(1, 2)].atan2(a_g[(2, 2)]);
    (alpha, beta, gamma)
}

/// The fixed matrix taking NED components to ENU components.
pub fn t_enu_from_ned() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

/// Re-expresses a NED vector in ENU: `[E, N, U] = [y, x, −z]`.
pub fn enu_from_ned(v_ned: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v_ned.y, v_ned.x, -v_ned.z)
}

/// Re-expresses an ENU vector in NED: `[N, E, D] = [y, x, −z]`.
pub fn ned_from_enu(v_enu: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v_enu.y, v_enu.x, -v_enu.z)
}

/// The internal attitude from a rotation matrix `C_bn` (NED vectors into the body frame).
///
/// The matrix must be a proper rotation; the quaternion is renormalised to absorb rounding.
pub fn q_from_c_bn(c_bn: &Matrix3<f64>) -> UnitQuaternion<f64> {
    let r_ned_from_body = Rotation3::from_matrix_unchecked(c_bn.transpose());
    let q = UnitQuaternion::from_rotation_matrix(&r_ned_from_body);
    UnitQuaternion::new_normalize(q.into_inner())
}

/// The matrix `C_bn` that takes NED vectors into the body frame.
pub fn c_bn(q_ned_from_body: &UnitQuaternion<f64>) -> Matrix3<f64> {
    q_ned_from_body.to_rotation_matrix().matrix().transpose()
}

/// The internal attitude from the paper's eq. 1 angles (reference frame ENU).
pub fn q_from_paper(alpha_rad: f64, beta_rad: f64, gamma_rad: f64) -> UnitQuaternion<f64> {
    q_from_c_bn(&(paper_a_g(alpha_rad, beta_rad, gamma_rad) * t_enu_from_ned()))
}

/// The paper's eq. 1 angles `(α, β, γ)` of an internal attitude.
pub fn paper_from_q(q_ned_from_body: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    // A_g = C_bn · T_ned_from_enu, and T_ned_from_enu equals T_enu_from_ned (it is its own inverse).
    paper_angles(&(c_bn(q_ned_from_body) * t_enu_from_ned()))
}

/// The internal attitude from aerospace roll, pitch and yaw (NED, FRD, z-y-x, yaw clockwise
/// from north).
pub fn q_from_aerospace(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// Aerospace `(roll, pitch, yaw)` of an internal attitude; yaw in (−π, π].
pub fn aerospace_from_q(q_ned_from_body: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let c = c_bn(q_ned_from_body);
    // C_bn = R_x(roll) R_y(pitch) R_z(yaw) has the same layout as the paper's A_g.
    paper_angles(&c).rev3()
}

/// The internal attitude from a Hamilton quaternion `(w, x, y, z)` rotating body into NED.
///
/// Returns `None` when the quaternion is not finite or has (near) zero norm; a non-unit norm is
/// normalised.
pub fn q_from_wxyz(w: f64, x: f64, y: f64, z: f64) -> Option<UnitQuaternion<f64>> {
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !norm.is_finite() || norm < 1e-9 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

/// Reorders an `(α, β, γ)` triple into `(γ, β, α)`, which for `C_bn` is `(roll, pitch, yaw)`.
trait Rev3 {
    fn rev3(self) -> Self;
}

impl Rev3 for (f64, f64, f64) {
    fn rev3(self) -> Self {
        (self.2, self.1, self.0)
    }
}

/// The longest gap between two samples of a series that interpolation bridges: ten median
/// intervals and at least 0.5 s. The readers cut longer gaps in attitude with it, and the lag
/// interpolation of a fit ([`crate::model::lagged_attitude`]) bridges no more than it.
pub fn max_gap_s(times: &[f64]) -> f64 {
    let dt = median_interval(times);
    if dt.is_finite() {
        (10.0 * dt).max(0.5)
    } else {
        0.5
    }
}

/// The median interval of a sorted time series (NaN with fewer than two samples): the upper
/// median of the positive intervals, taken over at most about 20 000 evenly spread ones so the
/// cost does not grow with the log.
pub fn median_interval(times: &[f64]) -> f64 {
    if times.len() < 2 {
        return f64::NAN;
    }
    let step = (times.len() / 20_000).max(1);
    let mut d: Vec<f64> = times
        .windows(2)
        .step_by(step)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if d.is_empty() {
        return f64::NAN;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// Shortest-path spherical interpolation that never fails (nearly equal or opposite inputs):
/// `a · exp(u · log(a⁻¹ b))`.
#[inline]
pub fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, u: f64) -> UnitQuaternion<f64> {
    let rel = a.inverse() * b;
    a * rotation_exp(&(rotation_log(&rel) * u))
}

/// Half-angles up to this use the series below; consecutive attitude samples of a log are
/// almost always this close (3.6° apart at most).
const SERIES_HALF_ANGLE: f64 = 1.0 / 32.0;

/// The rotation vector (axis times angle, radians) of a unit quaternion, on the shortest path
/// (`q` and `−q` give the same vector). For half-angles up to 1/32 rad it sums the series of
/// `atan(t) / t` to the `t¹⁰` term, exact to rounding (the next term is below `t¹² / 13 < 1e-19`);
/// larger ones use [`crate::trig::atan2`]. Interpolating attitudes spent most of its time in
/// `atan2`, `sin` and `cos` before.
#[inline]
pub fn rotation_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    let factor = if s <= SERIES_HALF_ANGLE * w {
        // angle = 2 atan(t), t = s / w, and the vector is v · angle / s.
        let t2 = (s / w) * (s / w);
        2.0 / w
            * (1.0
                - t2 * (1.0 / 3.0
                    - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 / 11.0)))))
    } else {
        2.0 * crate::trig::atan2(s, w) / s
    };
    v * factor
}

/// The unit quaternion of a rotation vector (axis times angle, radians): `(cos φ, sin φ · r / |r|)`
/// with `φ = |r| / 2`. For `φ` up to 1/32 rad the Taylor series of `cos φ` and `sin φ / φ` to the
/// `φ¹⁰` term are exact to rounding; larger angles use [`crate::trig::sin_cos`].
#[inline]
pub fn rotation_exp(r: &Vector3<f64>) -> UnitQuaternion<f64> {
    let p2 = r.norm_squared() / 4.0;
    let (c, sinc) = if p2 <= SERIES_HALF_ANGLE * SERIES_HALF_ANGLE {
        (
            1.0 - p2 / 2.0
                * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0 * (1.0 - p2 / 56.0 * (1.0 - p2 / 90.0)))),
            1.0 - p2 / 6.0
                * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0 * (1.0 - p2 / 72.0 * (1.0 - p2 / 110.0)))),
        )
    } else {
        let p = p2.sqrt();
        let (sn, cs) = crate::trig::sin_cos(p);
        (cs, sn / p)
    };
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::from_parts(c, r * (0.5 * sinc)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const DEG: f64 = std::f64::consts::PI / 180.0;

    #[test]
    fn reference_matrix_of_domain_section_4() {
        // DOMAIN §4: A_g(30°, 10°, −20°), printed to 10 significant digits.
        let a = paper_a_g(30.0 * DEG, 10.0 * DEG, -20.0 * DEG);
        let expected = Matrix3::new(
            0.852868532,
            0.4924038765,
            -0.1736481777,
            -0.5212805764,
            0.784102094,
            -0.3368240888,
            -0.0296955873,
            0.3777860883,
            0.9254165784,
        );
        assert!((a - expected).abs().max() < 1e-9, "{a}");
        // The printed digits limit the comparison; the explicit formula checks to 1e-15.
        let (ca, sa) = ((30.0 * DEG).cos(), (30.0 * DEG).sin());
        let (cb, sb) = ((10.0 * DEG).cos(), (10.0 * DEG).sin());
        let (cg, sg) = ((-20.0 * DEG).cos(), (-20.0 * DEG).sin());
        let explicit = Matrix3::new(
            cb * ca,
            cb * sa,
            -sb,
            sg * sb * ca - cg * sa,
            sg * sb * sa + cg * ca,
            sg * cb,
            cg * sb * ca + sg * sa,
            cg * sb * sa - sg * ca,
            cg * cb,
        );
        assert!((a - explicit).abs().max() < 1e-15);
        assert!((a * a.transpose() - Matrix3::identity()).abs().max() < 1e-15);
        assert!((a.determinant() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn paper_round_trip_including_near_vertical_pitch() {
        for &(a, b, g) in &[
            (30.0, 10.0, -20.0),
            (-170.0, 89.0, 45.0),
            (120.0, -89.5, -150.0),
            (0.0, 0.0, 0.0),
            (179.0, 60.0, 179.0),
        ] {
            let q = q_from_paper(a * DEG, b * DEG, g * DEG);
            let (a2, b2, g2) = paper_from_q(&q);
            let back = paper_a_g(a2, b2, g2);
            let orig = paper_a_g(a * DEG, b * DEG, g * DEG);
            assert!((back - orig).abs().max() < 1e-10, "({a}, {b}, {g})");
            assert!(((a2 / DEG) - a).abs() < 1e-7 && ((b2 / DEG) - b).abs() < 1e-7);
            assert!(((g2 / DEG) - g).abs() < 1e-7);
        }
    }

    #[test]
    fn gimbal_lock_round_trips_to_the_same_attitude() {
        for &(a, b, g) in &[(30.0, 90.0, 0.0), (45.0, 90.0, 20.0), (-120.0, -90.0, 75.0)] {
            let orig = paper_a_g(a * DEG, b * DEG, g * DEG);
            let (a2, b2, g2) = paper_angles(&orig);
            assert!(
                (paper_a_g(a2, b2, g2) - orig).abs().max() < 1e-9,
                "({a}, {b}, {g})"
            );
        }
        let q = q_from_aerospace(20.0 * DEG, 90.0 * DEG, 50.0 * DEG);
        let (r, p, y) = aerospace_from_q(&q);
        assert!(q_from_aerospace(r, p, y).angle_to(&q) < 1e-6);
    }

    #[test]
    fn aerospace_round_trip_and_heading() {
        for &(r, p, y) in &[
            (10.0, 20.0, 30.0),
            (-45.0, 89.9, -170.0),
            (170.0, -80.0, 90.0),
        ] {
            let q = q_from_aerospace(r * DEG, p * DEG, y * DEG);
            let (r2, p2, y2) = aerospace_from_q(&q);
            assert!((r2 / DEG - r).abs() < 1e-6, "roll {r} -> {}", r2 / DEG);
            assert!((p2 / DEG - p).abs() < 1e-6);
            assert!((y2 / DEG - y).abs() < 1e-6);
            let c = c_bn(&q);
            assert!((c - r_x(r * DEG) * r_y(p * DEG) * r_z(y * DEG)).abs().max() < 1e-12);
        }
        // Yaw 90° (facing east, clockwise from north): the body x axis points east.
        let q = q_from_aerospace(0.0, 0.0, 90.0 * DEG);
        let x_ned = q * Vector3::x();
        assert!((x_ned - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn three_conventions_agree_on_one_physical_attitude() {
        // A vehicle with body x forward, y right, z down, heading ψ = 40° east of north, pitched up
        // 10° and rolled right 5°. With body x forward the paper's α is 90° − ψ only for an
        // ENU-aligned body; here the paper angles are derived from the same matrix instead.
        let q_aero = q_from_aerospace(5.0 * DEG, 10.0 * DEG, 40.0 * DEG);
        let (a, b, g) = paper_from_q(&q_aero);
        let q_paper = q_from_paper(a, b, g);
        let q_quat = q_from_wxyz(q_aero.w, q_aero.i, q_aero.j, q_aero.k).unwrap();
        let h_ned = Vector3::new(20_000.0, -1_500.0, 45_000.0);
        let b1 = c_bn(&q_aero) * h_ned;
        let b2 = paper_a_g(a, b, g) * enu_from_ned(&h_ned);
        let b3 = q_quat.inverse() * h_ned;
        assert!((b1 - b2).norm() < 1e-9 && (b1 - b3).norm() < 1e-9);
        assert!(q_paper.angle_to(&q_aero) < 1e-12);
    }

    #[test]
    fn level_paper_attitude_is_the_enu_frame_and_heading_conventions() {
        // At α = β = γ = 0 the paper's body axes are east, north, up.
        let q = q_from_paper(0.0, 0.0, 0.0);
        assert!((q * Vector3::x() - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        assert!((q * Vector3::y() - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((q * Vector3::z() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // With body y forward, compass heading ψ = 30° corresponds to α = −30°.
        let q = q_from_paper(-30.0 * DEG, 0.0, 0.0);
        let forward_ned = q * Vector3::y();
        let heading = forward_ned.y.atan2(forward_ned.x);
        assert!((heading - 30.0 * DEG).abs() < 1e-12);
    }

    #[test]
    fn heading_bias_is_a_rotation_of_the_reference_about_up() {
        // DOMAIN §5: A_g(α + δ, β, γ) = A_g(α, β, γ) R_z(δ).
        let (a, b, g, d) = (0.3, -0.2, 0.7, 0.05);
        let lhs = paper_a_g(a + d, b, g);
        let rhs = paper_a_g(a, b, g) * r_z(d);
        assert!((lhs - rhs).abs().max() < 1e-15);
    }

    #[test]
    fn degenerate_quaternions_are_refused() {
        assert!(q_from_wxyz(0.0, 0.0, 0.0, 0.0).is_none());
        assert!(q_from_wxyz(f64::NAN, 0.0, 0.0, 1.0).is_none());
        let q = q_from_wxyz(2.0, 0.0, 0.0, 0.0).unwrap();
        assert!((q.w - 1.0).abs() < 1e-15);
    }

    #[test]
    fn the_rotation_series_agree_with_nalgebra() {
        let mut rng = crate::rng::Rng::new(7);
        let mut worst: f64 = 0.0;
        for i in 0..4000 {
            // Angles from 1e-9 rad to 3 rad, so both the series and the fallback are checked.
            let angle = 10f64.powf(-9.0 + 9.5 * (i as f64 / 4000.0)).min(3.0);
            let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let r = axis * angle;
            let q = UnitQuaternion::from_scaled_axis(r);
            worst = worst.max((rotation_exp(&r).coords - q.coords).norm());
            let minus_q = UnitQuaternion::new_unchecked(-q.into_inner());
            worst = worst.max((rotation_log(&q) - r).norm() / angle);
            worst = worst.max((rotation_log(&minus_q) - r).norm() / angle);
        }
        assert!(worst < 1e-14, "{worst:e}");
        let (a, b) = (
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.12, -0.19, 0.33),
        );
        // Against the same formula in nalgebra's functions (its `slerp` goes through `acos`
        // and is itself off by 1e-13 for close attitudes).
        for u in [0.0, 0.25, 0.5, 1.0] {
            let expected =
                a * UnitQuaternion::from_scaled_axis((a.inverse() * b).scaled_axis() * u);
            let d = (slerp(&a, &b, u).coords - expected.coords).norm();
            assert!(d < 1e-15, "u = {u}: {d:e}");
        }
    }
}
