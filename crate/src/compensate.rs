//! Applying a fitted model, and scoring data before and after compensation.
//!
//! A [`Model`] bound to a log turns a raw body-frame measurement into the compensated field
//!
//! ```text
//! body frame:       Ĥ_b = L (H_o − H_p − Σ_j K_j r_j)
//! earth frame NED:  Ĥ_n = C_bn(t + τ)ᵀ Ĥ_b
//! magnitude:        |Ĥ_b|            (independent of any attitude error)
//! ```
//!
//! Metrics compare a vector series with the reference expressed in the body frame,
//! `C_bn(t + τ) R_D(ψ) H_n`, per body axis, per earth axis (the same error rotated into NED), for
//! the magnitude against `|H_n|`, and for the heading: the angle about the down axis between
//! the horizontal parts of the vector and of the reference, degrees, positive clockwise seen from
//! above. RMS, mean and the largest absolute error. "Before" scores the raw `H_o` with the log's
//! own attitude and the unrotated reference; "after" scores `Ĥ_b` with the model's lag and
//! rotation. Both use the same samples: those the model can compensate.

use crate::estimate::heading_error_rad;
use crate::model::{BoundModel, Model};
use nalgebra::{UnitQuaternion, Vector3};

/// Error statistics of one quantity, nT.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Stats {
    pub rms: f64,
    pub mean: f64,
    /// The largest absolute error.
    pub max: f64,
}

/// Error statistics per body axis, per earth axis and of the magnitude, nT.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// Body axes.
    pub x: Stats,
    pub y: Stats,
    pub z: Stats,
    /// Earth axes: the body-frame error rotated into NED with the sample's attitude.
    #[serde(default)]
    pub north: Stats,
    #[serde(default)]
    pub east: Stats,
    #[serde(default)]
    pub down: Stats,
    pub magnitude: Stats,
    /// Heading error, degrees (samples with a horizontal reference only).
    #[serde(default)]
    pub heading_deg: Stats,
    /// RMS of the vector error length, `sqrt(mean |e|²)`.
    pub vector_rms: f64,
    pub samples: usize,
}

/// Streams error samples into [`Metrics`].
///
/// The seven quantities of a sample (body x, y, z, the magnitude, north, east, down) sit in lanes
/// of eight-wide arrays, the eighth always zero, so that adding a sample is a few SIMD operations
/// without a branch per quantity; each lane's sums are added in sample order, as one at a time.
#[derive(Debug, Clone, Default)]
pub struct MetricsAccumulator {
    n: usize,
    sum: [f64; 8],
    sum2: [f64; 8],
    max: [f64; 8],
    heading_n: usize,
    heading: [f64; 3],
}

impl MetricsAccumulator {
    /// Adds one body-frame vector error `e_body`, the same error in NED and the magnitude error
    /// `de`; non-finite samples are ignored.
    #[inline]
    pub fn add(&mut self, e_body: &Vector3<f64>, e_ned: &Vector3<f64>, de: f64) {
        let values = [
            e_body.x, e_body.y, e_body.z, de, e_ned.x, e_ned.y, e_ned.z, 0.0,
        ];
        // `v - v` is zero for a finite `v` and NaN otherwise, so the sum is zero only when every
        // value is finite.
        #[allow(clippy::eq_op)]
        if values.iter().map(|v| v - v).sum::<f64>() != 0.0 {
            return;
        }
        self.n += 1;
        for i in 0..8 {
            let v = values[i];
            self.sum[i] += v;
            self.sum2[i] += v * v;
            raise(&mut self.max[i], v.abs());
        }
    }

    /// Adds one sample's errors with its heading error (radians, `None` when the reference is
    /// vertical); like [`MetricsAccumulator::add`] followed by the heading when the sample counts.
    #[inline]
    pub fn add_scored(
        &mut self,
        e_body: &Vector3<f64>,
        e_ned: &Vector3<f64>,
        de: f64,
        heading_rad: Option<f64>,
    ) {
        let before = self.n;
        self.add(e_body, e_ned, de);
        if self.n > before {
            if let Some(h) = heading_rad {
                self.add_heading(h.to_degrees());
            }
        }
    }

    /// Adds the sums of another accumulator (another run of samples).
    pub fn merge(&mut self, other: &MetricsAccumulator) {
        self.n += other.n;
        self.heading_n += other.heading_n;
        for i in 0..8 {
            self.sum[i] += other.sum[i];
            self.sum2[i] += other.sum2[i];
            self.max[i] = self.max[i].max(other.max[i]);
        }
        self.heading[0] += other.heading[0];
        self.heading[1] += other.heading[1];
        self.heading[2] = self.heading[2].max(other.heading[2]);
    }

    /// Adds a body-frame vector `v` with the attitude `q` used for it and the reference `r` in
    /// NED: the error against `q⁻¹ r` per body and earth axis, of the magnitude and the heading.
    #[inline]
    pub fn add_sample(&mut self, v: &Vector3<f64>, q: &UnitQuaternion<f64>, r: &Vector3<f64>) {
        let b = q.inverse_transform_vector(r);
        let down = q.inverse_transform_vector(&Vector3::z());
        self.add_sample_with(v, q, r, &b, &down);
    }

    /// [`MetricsAccumulator::add_sample`] with the reference in the body frame `b = q⁻¹ r` and
    /// the down axis `q⁻¹ ẑ` already computed.
    #[inline]
    pub fn add_sample_with(
        &mut self,
        v: &Vector3<f64>,
        q: &UnitQuaternion<f64>,
        r: &Vector3<f64>,
        b: &Vector3<f64>,
        down: &Vector3<f64>,
    ) {
        let e = v - b;
        self.add_scored(
            &e,
            &(q * e),
            v.norm() - r.norm(),
            heading_error_rad(v, b, down),
        );
    }

    /// Adds one heading error, degrees.
    pub fn add_heading(&mut self, e_deg: f64) {
        if e_deg.is_finite() {
            self.heading_n += 1;
            self.heading[0] += e_deg;
            self.heading[1] += e_deg * e_deg;
            raise(&mut self.heading[2], e_deg.abs());
        }
    }

    pub fn finish(&self) -> Metrics {
        let n = self.n.max(1) as f64;
        let stats = |i: usize| Stats {
            rms: (self.sum2[i] / n).sqrt(),
            mean: self.sum[i] / n,
            max: self.max[i],
        };
        Metrics {
            x: stats(0),
            y: stats(1),
            z: stats(2),
            magnitude: stats(3),
            north: stats(4),
            east: stats(5),
            down: stats(6),
            heading_deg: {
                let h = self.heading_n.max(1) as f64;
                Stats {
                    rms: (self.heading[1] / h).sqrt(),
                    mean: self.heading[0] / h,
                    max: self.heading[2],
                }
            },
            vector_rms: ((self.sum2[0] + self.sum2[1] + self.sum2[2]) / n).sqrt(),
            samples: self.n,
        }
    }
}

/// Scores body-frame vectors `v_k` (raw or compensated) against the reference, with the log's
/// attitude and no lag.
pub fn score<F>(
    n: usize,
    mut vector_body_nt: F,
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
) -> Metrics
where
    F: FnMut(usize) -> Vector3<f64>,
{
    score_with(n, |k| {
        Some((vector_body_nt(k), q_ned_from_body[k], reference_ned_nt(k)))
    })
}

/// Scores per-sample triples `(vector in the body frame, attitude used, reference used in NED)`;
/// `None` leaves a sample out.
pub fn score_with(
    n: usize,
    mut sample: impl FnMut(usize) -> Option<(Vector3<f64>, UnitQuaternion<f64>, Vector3<f64>)>,
) -> Metrics {
    let mut acc = MetricsAccumulator::default();
    for k in 0..n {
        let Some((v, q, r)) = sample(k) else {
            continue;
        };
        acc.add_sample(&v, &q, &r);
    }
    acc.finish()
}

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

/// The model a bare `(L, P)` pair stands for, for callers that hold the inverse form.
pub fn affine_model(a_sm: &nalgebra::Matrix3<f64>, h_p_nt: &Vector3<f64>) -> Option<Model> {
    Model::affine(crate::model::Rung::Full, *a_sm, *h_p_nt).ok()
}

/// `*max = max.max(v)` for a `v` that is not NaN, as a comparison: in WebAssembly `f64::max` is
/// a call (its NaN rule differs from the instruction's), and this runs several times per sample.
/// A select rather than a conditional store, so that the lanes of [`MetricsAccumulator::add`]
/// take their maxima together.
#[inline(always)]
fn raise(max: &mut f64, v: f64) {
    *max = if v > *max { v } else { *max };
}

#[cfg(test)]
mod tests {
    use super::*;

    use nalgebra::Matrix3;

    #[test]
    fn model_inverts_the_forward_model() {
        let a_sm = Matrix3::new(1.05, 0.03, 0.0, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let h_p = Vector3::new(2000.0, -1500.0, 3000.0);
        let model = affine_model(&a_sm, &h_p).unwrap();
        let q = UnitQuaternion::from_euler_angles(0.1, -0.3, 2.0);
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let h_o = a_sm * q.inverse_transform_vector(&h_ned) + h_p;
        assert!((q * model.body(&h_o, &[]) - h_ned).norm() < 1e-9);
        assert!(affine_model(&Matrix3::zeros(), &h_p).is_none());
    }

    #[test]
    fn metrics_of_a_known_error() {
        let mut acc = MetricsAccumulator::default();
        let ned = Vector3::new(0.0, 0.0, 5.0);
        acc.add(&Vector3::new(3.0, -4.0, 0.0), &ned, 1.0);
        acc.add(&Vector3::new(-3.0, 4.0, 0.0), &-ned, -1.0);
        // A sample with any quantity not finite is left out, whichever lane it is in.
        acc.add(&Vector3::new(f64::NAN, 0.0, 0.0), &ned, 0.0);
        acc.add(
            &Vector3::zeros(),
            &Vector3::new(0.0, f64::NEG_INFINITY, 0.0),
            0.0,
        );
        acc.add(&Vector3::zeros(), &ned, f64::INFINITY);
        acc.add(&Vector3::new(0.0, 0.0, f64::MAX), &ned, 0.0);
        let m = acc.finish();
        assert_eq!(m.samples, 3, "the largest finite value counts");
        assert_eq!(m.z.max, f64::MAX);
        let mut acc = MetricsAccumulator::default();
        acc.add(&Vector3::new(3.0, -4.0, 0.0), &ned, 1.0);
        acc.add(&Vector3::new(-3.0, 4.0, 0.0), &-ned, -1.0);
        let m = acc.finish();
        assert_eq!(m.samples, 2);
        assert_eq!((m.x.rms, m.x.mean, m.x.max), (3.0, 0.0, 3.0));
        assert_eq!(m.vector_rms, 5.0);
        assert_eq!(m.magnitude.rms, 1.0);
        assert_eq!((m.down.rms, m.down.mean, m.north.max), (5.0, 0.0, 0.0));
    }
}
