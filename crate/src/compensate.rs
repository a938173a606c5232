//! Applying a fitted model, and scoring data before and after compensation.
//!
//! A [`Model`](crate::model::Model) bound to a log turns a raw body-frame measurement into the compensated field
//!
//! ```text
//! body frame:       Ĥ_b = L (H_o − H_p − Σ_j K_j r_j)
//! earth frame NED:  Ĥ_n = C_bn(t + τ)ᵀ Ĥ_b
//! magnitude:        |Ĥ_b|            (independent of any attitude error)
//! ```
//!
//! Scores ([`crate::metrics`]) compare a vector series with the reference expressed in the body
//! frame, `C_bn(t + τ) R_D(ψ) H_n`. "Before" scores the raw `H_o` with the log's
//! own attitude and the unrotated reference; "after" scores `Ĥ_b` with the model's lag and
//! rotation. Both use the same samples: those the model can compensate.

use crate::metrics::{Metrics, MetricsAccumulator};
use crate::model::BoundModel;
use nalgebra::{UnitQuaternion, Vector3};

/// Before and after compensation, on the same samples and reference.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BeforeAfter {
    pub before: Metrics,
    pub after: Metrics,
}

/// The compensated body field, the attitude and the reference the model uses for sample `k`,
/// or `None` when the sample cannot be compensated (no attitude at `t + τ`, a missing value).
#[inline]
pub fn compensated_sample(
    bound: &BoundModel<'_>,
    k: usize,
    reference_ned_nt: &Vector3<f64>,
    scratch: &mut Vec<f64>,
) -> Option<(Vector3<f64>, UnitQuaternion<f64>, Vector3<f64>)> {
    compensated_sample_at(bound, k, bound.attitude(k), reference_ned_nt, scratch)
}

/// [`compensated_sample`] with the model's attitude for sample `k` already computed
/// (`bound.attitude(k)`, which a pass may compute for a batch of samples at a time).
#[inline]
pub fn compensated_sample_at(
    bound: &BoundModel<'_>,
    k: usize,
    attitude: Option<UnitQuaternion<f64>>,
    reference_ned_nt: &Vector3<f64>,
    scratch: &mut Vec<f64>,
) -> Option<(Vector3<f64>, UnitQuaternion<f64>, Vector3<f64>)> {
    let q = attitude?;
    let v = bound.body(k, scratch);
    if !v.iter().all(|c| c.is_finite()) {
        return None;
    }
    Some((v, q, bound.model.rotate_reference(reference_ned_nt)))
}

/// Scores the raw data and the model's output against the reference, on the samples the model
/// can compensate.
pub fn before_after(
    bound: &BoundModel<'_>,
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
) -> BeforeAfter {
    let log = bound.log;
    let mut before = MetricsAccumulator::default();
    let mut after = MetricsAccumulator::default();
    let mut scratch = Vec::new();
    for k in 0..log.len() {
        let r = reference_ned_nt(k);
        if let Some((v, q, r_used)) = compensated_sample(bound, k, &r, &mut scratch) {
            before.add_sample(&log.mag_body_nt[k], &log.q_ned_from_body[k], &r);
            after.add_sample(&v, &q, &r_used);
        }
    }
    BeforeAfter {
        before: before.finish(),
        after: after.finish(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::model::{Model, Rung};
    use nalgebra::Matrix3;

    #[test]
    fn model_inverts_the_forward_model() {
        let a_sm = Matrix3::new(1.05, 0.03, 0.0, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let h_p = Vector3::new(2000.0, -1500.0, 3000.0);
        let model = Model::affine(Rung::Full, a_sm, h_p).unwrap();
        let q = UnitQuaternion::from_euler_angles(0.1, -0.3, 2.0);
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let h_o = a_sm * q.inverse_transform_vector(&h_ned) + h_p;
        assert!((q * model.body(&h_o, &[]) - h_ned).norm() < 1e-9);
        assert!(Model::affine(Rung::Full, Matrix3::zeros(), h_p).is_err());
    }
}
