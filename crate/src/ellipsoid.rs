//! The scalar baseline: an ellipsoid (hard- plus soft-iron) fit, for comparison.
//!
//! Ellipsoid methods (Fang 2011, Gebre-Egziabher's two-step, Renaudin 2010, Merayo 2000) use only
//! the magnitude constraint `|W (H_o − o)| = F`: a quadric
//!
//! ```text
//! xᵀ M x + 2 gᵀ x = 1      (9 parameters, on centred and scaled data)
//! ```
//!
//! whose centre is the hard iron `o = −M⁻¹ g` and whose shape gives the symmetric soft-iron
//! correction `W = F (M / k)^½`, `k = 1 + oᵀ M o`. `W` is known only up to a rotation, so the
//! magnitude comes out right while the vector is off by the misalignment. The optional second
//! step (orthogonal Procrustes against the attitude-rotated reference `C_bn H_n`) finds that
//! rotation, which is what the vector method estimates directly.

use crate::error::{Error, ErrorKind, Result};
use crate::metrics::{score, Metrics};
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// The fitted ellipsoid correction `W (H_o − o)`, optionally followed by a rotation `R`.
#[derive(Debug, Clone, PartialEq)]
pub struct Ellipsoid {
    /// Hard-iron centre `o`, body frame, nT.
    pub centre_nt: Vector3<f64>,
    /// Symmetric soft-iron correction `W` scaled so that corrected magnitudes equal `F`.
    pub soft_iron: Matrix3<f64>,
    /// The field magnitude the sphere was scaled to, nT.
    pub f_nt: f64,
    /// RMS of `|W (H_o − o)| − F`, nT.
    pub residual_rms_magnitude_nt: f64,
}

impl Ellipsoid {
    /// The magnitude-corrected vector `W (H_o − o)`.
    pub fn correct(&self, mag_body_nt: &Vector3<f64>) -> Vector3<f64> {
        self.soft_iron * (mag_body_nt - self.centre_nt)
    }
}

/// Fits the ellipsoid to the finite samples of `mag_body_nt`, scaling its sphere to `f_nt`.
pub fn fit_ellipsoid(mag_body_nt: &[Vector3<f64>], f_nt: f64) -> Result<Ellipsoid> {
    let finite: Vec<&Vector3<f64>> = mag_body_nt
        .iter()
        .filter(|v| v.iter().all(|c| c.is_finite()))
        .collect();
    if finite.len() < 9 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "the ellipsoid baseline needs at least 9 finite samples, got {}",
                finite.len()
            ),
        ));
    }
    if !(f_nt.is_finite() && f_nt > 0.0) {
        return Err(Error::invalid(format!(
            "the ellipsoid baseline needs a positive field magnitude, got {f_nt}"
        )));
    }
    // Centre and scale the data so every regressor is of order one.
    let n = finite.len() as f64;
    let mean = finite.iter().fold(Vector3::zeros(), |a, v| a + *v) / n;
    let scale = (finite
        .iter()
        .map(|v| (*v - mean).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    if !(scale > 0.0) {
        return Err(Error::new(
            ErrorKind::Singular,
            "the magnetometer samples are all equal, so no ellipsoid can be fitted",
        ));
    }
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    let mut atb = SVector::<f64, 9>::zeros();
    for v in &finite {
        let x = (*v - mean) / scale;
        let phi = SVector::<f64, 9>::from_column_slice(&[
            x.x * x.x,
            x.y * x.y,
            x.z * x.z,
            2.0 * x.x * x.y,
            2.0 * x.x * x.z,
            2.0 * x.y * x.z,
            2.0 * x.x,
            2.0 * x.y,
            2.0 * x.z,
        ]);
        ata += phi * phi.transpose();
        atb += phi;
    }
    let d = ata
        .diagonal()
        .map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
    let scaled = SMatrix::<f64, 9, 9>::from_fn(|i, j| ata[(i, j)] * d[i] * d[j]);
    let rhs = atb.component_mul(&d);
    let not_ellipsoid = || {
        Error::new(
            ErrorKind::InsufficientExcitation,
            "the magnetometer samples do not outline an ellipsoid (they cover too few directions); the scalar baseline needs rotations about all three axes",
        )
    };
    let sol = scaled
        .cholesky()
        .ok_or_else(not_ellipsoid)?
        .solve(&rhs)
        .component_mul(&d);
    let m = Matrix3::new(
        sol[0], sol[3], sol[4], sol[3], sol[1], sol[5], sol[4], sol[5], sol[2],
    );
    let g = Vector3::new(sol[6], sol[7], sol[8]);
    let m_inv = m.try_inverse().ok_or_else(not_ellipsoid)?;
    let o = -(m_inv * g);
    let k = 1.0 + o.dot(&(m * o));
    let shape = m / k;
    let eig = shape.symmetric_eigen();
    if !(k > 0.0) || eig.eigenvalues.iter().any(|&l| !(l > 0.0)) {
        return Err(not_ellipsoid());
    }
    // In raw units the shape is (M / k) / scale², centred at mean + scale · o.
    let sqrt_shape = eig.eigenvectors
        * Matrix3::from_diagonal(&eig.eigenvalues.map(f64::sqrt))
        * eig.eigenvectors.transpose();
    let soft_iron = sqrt_shape * (f_nt / scale);
    let centre_nt = mean + o * scale;
    let mut sum2 = 0.0;
    for v in &finite {
        let e = (soft_iron * (*v - centre_nt)).norm() - f_nt;
        sum2 += e * e;
    }
    Ok(Ellipsoid {
        centre_nt,
        soft_iron,
        f_nt,
        residual_rms_magnitude_nt: (sum2 / n).sqrt(),
    })
}

/// The rotation `R` minimising `Σ |R W (H_o − o) − C_bn H_n|²` (orthogonal Procrustes).
pub fn procrustes_rotation(
    ellipsoid: &Ellipsoid,
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let mut cross = Matrix3::zeros();
    for k in 0..mag_body_nt.len().min(q_ned_from_body.len()) {
        let corrected = ellipsoid.correct(&mag_body_nt[k]);
        let b = q_ned_from_body[k].inverse_transform_vector(&reference_ned_nt(k));
        if corrected.iter().chain(b.iter()).all(|v| v.is_finite()) {
            cross += b * corrected.transpose();
        }
    }
    let svd = cross.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut fix = Matrix3::identity();
    fix[(2, 2)] = (u * v_t).determinant().signum();
    Some(u * fix * v_t)
}

/// Scores of the baseline: the ellipsoid alone and followed by the Procrustes rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct BaselineScores {
    pub ellipsoid: Metrics,
    pub ellipsoid_rotated: Option<Metrics>,
    /// The angle of the Procrustes rotation, radians: what the ellipsoid cannot see.
    pub rotation_angle_rad: Option<f64>,
    /// The scores are over every `scored_every`-th sample (1: every sample; the scoring pass
    /// scores a long log's baseline on an even subsample, see `scoring::BASELINE_SAMPLES`).
    pub scored_every: usize,
}

/// Scores the ellipsoid correction and its rotated variant against the reference.
pub fn score_baseline(
    ellipsoid: &Ellipsoid,
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64> + Copy,
) -> BaselineScores {
    let rotation = procrustes_rotation(ellipsoid, mag_body_nt, q_ned_from_body, reference_ned_nt);
    score_baseline_with(
        ellipsoid,
        rotation,
        mag_body_nt,
        q_ned_from_body,
        reference_ned_nt,
    )
}

/// [`score_baseline`] with the Procrustes rotation already found.
pub fn score_baseline_with(
    ellipsoid: &Ellipsoid,
    rotation: Option<Matrix3<f64>>,
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64> + Copy,
) -> BaselineScores {
    let n = mag_body_nt.len().min(q_ned_from_body.len());
    let plain = score(
        n,
        |k| ellipsoid.correct(&mag_body_nt[k]),
        q_ned_from_body,
        reference_ned_nt,
    );
    let rotated = rotation.map(|r| {
        score(
            n,
            |k| r * ellipsoid.correct(&mag_body_nt[k]),
            q_ned_from_body,
            reference_ned_nt,
        )
    });
    BaselineScores {
        ellipsoid: plain,
        ellipsoid_rotated: rotated,
        rotation_angle_rad: rotation.as_ref().map(crate::attitude::rotation_angle_rad),
        scored_every: 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_known_ellipsoid_exactly() {
        let w_true = Matrix3::new(1.02, 0.01, -0.02, 0.01, 0.97, 0.015, -0.02, 0.015, 1.05);
        let w_inv = w_true.try_inverse().unwrap();
        let centre = Vector3::new(500.0, -300.0, 800.0);
        let f = 48_000.0;
        let mut rng = crate::rng::Rng::new(3);
        let samples: Vec<Vector3<f64>> = (0..300)
            .map(|_| {
                let u = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
                w_inv * (u * f) + centre
            })
            .collect();
        let e = fit_ellipsoid(&samples, f).unwrap();
        assert!((e.centre_nt - centre).norm() < 1e-6, "{}", e.centre_nt);
        assert!((e.soft_iron - w_true).abs().max() < 1e-10);
        assert!(e.residual_rms_magnitude_nt < 1e-6);
    }

    #[test]
    fn refuses_degenerate_data() {
        let planar: Vec<Vector3<f64>> = (0..50)
            .map(|k| Vector3::new((k as f64).cos(), (k as f64).sin(), 0.0) * 3e4)
            .collect();
        assert!(fit_ellipsoid(&planar, 48_000.0).is_err());
        assert!(fit_ellipsoid(&planar[..5], 48_000.0).is_err());
    }
}
