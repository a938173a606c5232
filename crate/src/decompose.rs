//! Splitting `A_sm` into soft iron and misalignment, for reporting only.
//!
//! The data determine only the product `A_sm = (I + A_s) A_m`: for any rotation `R`,
//! `(I + A_s) A_m = [(I + A_s) Rᵀ][R A_m]`. Under the assumption that `I + A_s` is symmetric
//! positive definite the left polar decomposition `A_sm = S Q` (`S = (A_sm A_smᵀ)^½`,
//! `Q = S⁻¹ A_sm`, computed from the SVD `A_sm = U Σ Vᵀ` as `S = U Σ Uᵀ`, `Q = U Vᵀ`) gives
//! `I + A_s = S` and `A_m = Q` uniquely. The misalignment angles are those of eq. 2 in the paper's
//! convention: `A_m = R_x(γ0) R_y(β0) R_z(α0)`. Compensation never needs this split.

use crate::attitude::{paper_angles, rotation_angle_rad};
use nalgebra::Matrix3;

/// The stated assumption, carried with every decomposition that is reported.
pub const ASSUMPTION: &str = "assumes I + A_s is symmetric positive definite (left polar decomposition A_sm = S·Q); the data alone determine only the product A_sm";

/// The polar split of `A_sm`.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    /// `A_s = S − I`, the induced (soft-iron) coefficient matrix.
    pub a_s: Matrix3<f64>,
    /// `A_m = Q`, the misalignment rotation.
    pub a_m: Matrix3<f64>,
    /// `(α0, β0, γ0)` of `A_m` in the paper's eq. 2 convention, radians.
    pub misalignment_rad: [f64; 3],
    /// The total misalignment rotation angle, radians.
    pub misalignment_angle_rad: f64,
    /// `false` when `det(A_sm) < 0`: then `Q` is a reflection and no rotation explains the data.
    pub proper: bool,
}

/// The left polar decomposition of `A_sm`, or `None` when it is singular or not finite.
pub fn polar(a_sm: &Matrix3<f64>) -> Option<Decomposition> {
    if !a_sm.iter().all(|v| v.is_finite()) || a_sm.determinant().abs() < 1e-12 {
        return None;
    }
    let svd = a_sm.svd(true, true);
    let u = svd.u?;
    let v_t = svd.v_t?;
    let sigma = Matrix3::from_diagonal(&svd.singular_values);
    let s = u * sigma * u.transpose();
    let q = u * v_t;
    let proper = q.determinant() > 0.0;
    let (alpha0, beta0, gamma0) = paper_angles(&q);
    Some(Decomposition {
        a_s: s - Matrix3::identity(),
        a_m: q,
        misalignment_rad: [alpha0, beta0, gamma0],
        misalignment_angle_rad: rotation_angle_rad(&q),
        proper,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::paper_a_g;

    #[test]
    fn recovers_the_default_scenario_split() {
        let deg = std::f64::consts::PI / 180.0;
        let a_s = Matrix3::new(
            0.050, 0.012, -0.008, 0.012, -0.030, 0.015, -0.008, 0.015, 0.080,
        );
        let a_m = paper_a_g(1.0 * deg, -0.5 * deg, 0.8 * deg);
        let a_sm = (Matrix3::identity() + a_s) * a_m;
        // The printed DOMAIN §4 A_sm is checked in simulate.rs; here the split is checked.
        let d = polar(&a_sm).unwrap();
        assert!((d.a_s - a_s).abs().max() < 1e-12);
        assert!((d.a_m - a_m).abs().max() < 1e-12);
        assert!((d.misalignment_rad[0] / deg - 1.0).abs() < 1e-9);
        assert!((d.misalignment_rad[1] / deg + 0.5).abs() < 1e-9);
        assert!((d.misalignment_rad[2] / deg - 0.8).abs() < 1e-9);
        // DOMAIN §6: the left-over rotation of the ellipsoid fit is the 1.377° misalignment.
        assert!((d.misalignment_angle_rad / deg - 1.377).abs() < 1e-3);
        assert!(d.proper);
    }

    #[test]
    fn singular_and_reflected_inputs() {
        assert!(polar(&Matrix3::zeros()).is_none());
        assert!(polar(&Matrix3::from_element(f64::NAN)).is_none());
        let d = polar(&Matrix3::from_diagonal(&nalgebra::Vector3::new(
            1.0, 1.0, -1.0,
        )))
        .unwrap();
        assert!(!d.proper);
    }
}
