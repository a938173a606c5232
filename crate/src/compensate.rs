//! Applying a fitted model, and scoring data before and after compensation.
//!
//! A model `(L, P)` turns a raw body-frame measurement into the compensated field
//!
//! ```text
//! body frame:       Ĥ_b = L H_o − P
//! earth frame NED:  Ĥ_n = C_bnᵀ (L H_o − P)
//! magnitude:        |Ĥ_b|            (independent of any attitude error)
//! ```
//!
//! Metrics compare a vector series with the reference expressed in the body frame,
//! `C_bn H_n`, per body axis, per earth axis (the same error rotated into NED) and for the
//! magnitude against `|H_n|`: RMS, mean and the largest absolute error. "Before" scores the raw `H_o`; "after" scores `Ĥ_b`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A compensation model in its inverse form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub l: Matrix3<f64>,
    pub p_nt: Vector3<f64>,
}

impl Model {
    /// The model of `H_o = A_sm C_bn H_n + H_p`, or `None` when `A_sm` is singular.
    pub fn from_forward(a_sm: &Matrix3<f64>, h_p_nt: &Vector3<f64>) -> Option<Model> {
        let l = a_sm.try_inverse()?;
        Some(Model {
            l,
            p_nt: l * h_p_nt,
        })
    }

    /// The compensated body-frame vector `L H_o − P`.
    #[inline]
    pub fn body(&self, mag_body_nt: &Vector3<f64>) -> Vector3<f64> {
        self.l * mag_body_nt - self.p_nt
    }

    /// The compensated vector rotated into NED with the sample's attitude.
    #[inline]
    pub fn ned(
        &self,
        mag_body_nt: &Vector3<f64>,
        q_ned_from_body: &UnitQuaternion<f64>,
    ) -> Vector3<f64> {
        q_ned_from_body * self.body(mag_body_nt)
    }
}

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
    /// RMS of the vector error length, `sqrt(mean |e|²)`.
    pub vector_rms: f64,
    pub samples: usize,
}

/// Streams error samples into [`Metrics`].
#[derive(Debug, Clone, Default)]
pub struct MetricsAccumulator {
    n: usize,
    sum: [f64; 7],
    sum2: [f64; 7],
    max: [f64; 7],
}

impl MetricsAccumulator {
    /// Adds one body-frame vector error `e_body`, the same error in NED and the magnitude error
    /// `de`; non-finite samples are ignored.
    pub fn add(&mut self, e_body: &Vector3<f64>, e_ned: &Vector3<f64>, de: f64) {
        let values = [e_body.x, e_body.y, e_body.z, de, e_ned.x, e_ned.y, e_ned.z];
        if !values.iter().all(|v| v.is_finite()) {
            return;
        }
        self.n += 1;
        for (i, v) in values.iter().enumerate() {
            self.sum[i] += v;
            self.sum2[i] += v * v;
            self.max[i] = self.max[i].max(v.abs());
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
            vector_rms: ((self.sum2[0] + self.sum2[1] + self.sum2[2]) / n).sqrt(),
            samples: self.n,
        }
    }
}

/// Scores body-frame vectors `v_k` (raw or compensated) against the reference.
pub fn score<F>(
    n: usize,
    mut vector_body_nt: F,
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
) -> Metrics
where
    F: FnMut(usize) -> Vector3<f64>,
{
    let mut acc = MetricsAccumulator::default();
    for k in 0..n {
        let r = reference_ned_nt(k);
        let b = q_ned_from_body[k].inverse_transform_vector(&r);
        let v = vector_body_nt(k);
        let e = v - b;
        acc.add(&e, &(q_ned_from_body[k] * e), v.norm() - r.norm());
    }
    acc.finish()
}

/// Before and after compensation, on the same samples and reference.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BeforeAfter {
    pub before: Metrics,
    pub after: Metrics,
}

/// Scores the raw data and the model's output against the reference.
pub fn before_after(
    model: &Model,
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64> + Copy,
) -> BeforeAfter {
    let n = mag_body_nt.len().min(q_ned_from_body.len());
    BeforeAfter {
        before: score(n, |k| mag_body_nt[k], q_ned_from_body, reference_ned_nt),
        after: score(
            n,
            |k| model.body(&mag_body_nt[k]),
            q_ned_from_body,
            reference_ned_nt,
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_inverts_the_forward_model() {
        let a_sm = Matrix3::new(1.05, 0.03, 0.0, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let h_p = Vector3::new(2000.0, -1500.0, 3000.0);
        let model = Model::from_forward(&a_sm, &h_p).unwrap();
        let q = UnitQuaternion::from_euler_angles(0.1, -0.3, 2.0);
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let h_o = a_sm * q.inverse_transform_vector(&h_ned) + h_p;
        assert!((model.ned(&h_o, &q) - h_ned).norm() < 1e-9);
        assert!(Model::from_forward(&Matrix3::zeros(), &h_p).is_none());
    }

    #[test]
    fn metrics_of_a_known_error() {
        let mut acc = MetricsAccumulator::default();
        let ned = Vector3::new(0.0, 0.0, 5.0);
        acc.add(&Vector3::new(3.0, -4.0, 0.0), &ned, 1.0);
        acc.add(&Vector3::new(-3.0, 4.0, 0.0), &-ned, -1.0);
        acc.add(&Vector3::new(f64::NAN, 0.0, 0.0), &ned, 0.0);
        let m = acc.finish();
        assert_eq!(m.samples, 2);
        assert_eq!((m.x.rms, m.x.mean, m.x.max), (3.0, 0.0, 3.0));
        assert_eq!(m.vector_rms, 5.0);
        assert_eq!(m.magnitude.rms, 1.0);
        assert_eq!((m.down.rms, m.down.mean, m.north.max), (5.0, 0.0, 0.0));
    }
}
