//! Error metrics of a vector series against the reference: the one place that says what an
//! error, an RMS and a heading error are.
//!
//! For a body-frame vector `v` (raw or compensated), the attitude `q` used for it and the
//! reference `r` in NED, with `b = q⁻¹ r` the reference in the body frame and `d = q⁻¹ ẑ` the
//! down axis in the body frame:
//!
//! ```text
//! vector     e = v − b                                   nT, per body axis
//! earth      q e                                         nT, per NED axis
//! magnitude  |v| − |r|                                   nT
//! heading    ∠(horizontal(v), horizontal(b)) about d     degrees, positive clockwise from above
//! ```
//!
//! where "horizontal" removes the component along `d`; samples whose reference is within about
//! 0.6° of vertical have no heading error. [`MetricsAccumulator`] keeps RMS, mean and largest
//! absolute error of each quantity ([`Metrics`]); [`RmsAccumulator`] only the RMS of the vector,
//! magnitude and heading ([`Scores`]), for the estimator's many candidates. [`merge`] combines
//! the metrics of several inputs. A leaf: it depends on nothing in the crate but [`crate::trig`].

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
    /// The samples `heading_deg` is over (those with a horizontal reference), at most `samples`.
    #[serde(default)]
    pub heading_samples: usize,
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
            heading_samples: self.heading_n,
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

/// Metrics of several inputs together: RMS and means weighted by each part's samples (the
/// heading's by its heading samples, which a part with a vertical reference lacks), maxima of
/// maxima.
pub fn merge(parts: &[Metrics]) -> Metrics {
    if parts.len() == 1 {
        return parts[0];
    }
    let total: usize = parts.iter().map(|m| m.samples).sum();
    let total_heading: usize = parts.iter().map(|m| m.heading_samples).sum();
    let merge = |f: &dyn Fn(&Metrics) -> Stats, count: &dyn Fn(&Metrics) -> usize, total: usize| {
        let w = |m: &Metrics| count(m) as f64 / total.max(1) as f64;
        Stats {
            rms: parts
                .iter()
                .map(|m| w(m) * f(m).rms.powi(2))
                .sum::<f64>()
                .sqrt(),
            mean: parts.iter().map(|m| w(m) * f(m).mean).sum(),
            max: parts.iter().map(|m| f(m).max).fold(0.0, f64::max),
        }
    };
    let samples = |m: &Metrics| m.samples;
    let by_samples = |f: &dyn Fn(&Metrics) -> Stats| merge(f, &samples, total);
    Metrics {
        x: by_samples(&|m| m.x),
        y: by_samples(&|m| m.y),
        z: by_samples(&|m| m.z),
        north: by_samples(&|m| m.north),
        east: by_samples(&|m| m.east),
        down: by_samples(&|m| m.down),
        magnitude: by_samples(&|m| m.magnitude),
        heading_deg: merge(&|m| m.heading_deg, &|m| m.heading_samples, total_heading),
        vector_rms: parts
            .iter()
            .map(|m| m.samples as f64 / total.max(1) as f64 * m.vector_rms.powi(2))
            .sum::<f64>()
            .sqrt(),
        samples: total,
        heading_samples: total_heading,
    }
}

/// Root-mean-square scores of one model on a set of samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Scores {
    pub vector_rms_nt: f64,
    pub magnitude_rms_nt: f64,
    /// `None` when no sample had a horizontal reference.
    pub heading_rms_deg: Option<f64>,
    pub samples: usize,
}

/// Streams samples into [`Scores`]: the sums of squares of the vector, magnitude and heading
/// errors only. The estimator keeps one per candidate and block, where [`MetricsAccumulator`]'s
/// per-axis sums and maxima would be four times the memory and work for numbers it never shows.
#[derive(Debug, Clone, Copy, Default)]
pub struct RmsAccumulator {
    v2: f64,
    m2: f64,
    h2: f64,
    n: usize,
    nh: usize,
}

impl RmsAccumulator {
    #[inline]
    /// Adds a compensated body vector `comp` against the body-frame reference `b` of magnitude
    /// `f_nt`, with the down axis `down` in the body frame; non-finite samples are ignored.
    pub fn add(&mut self, comp: &Vector3<f64>, b: &Vector3<f64>, f_nt: f64, down: &Vector3<f64>) {
        let e = comp - b;
        let de = comp.norm() - f_nt;
        if !(e.norm_squared().is_finite() && de.is_finite()) {
            return;
        }
        self.v2 += e.norm_squared();
        self.m2 += de * de;
        self.n += 1;
        if let Some(h) = heading_error_rad(comp, b, down) {
            self.h2 += h * h;
            self.nh += 1;
        }
    }

    /// Adds the sums of another accumulator (another run of samples).
    pub fn merge(&mut self, other: &RmsAccumulator) {
        self.v2 += other.v2;
        self.m2 += other.m2;
        self.h2 += other.h2;
        self.n += other.n;
        self.nh += other.nh;
    }

    pub fn finish(&self) -> Scores {
        let n = self.n.max(1) as f64;
        Scores {
            vector_rms_nt: (self.v2 / n).sqrt(),
            magnitude_rms_nt: (self.m2 / n).sqrt(),
            heading_rms_deg: (self.nh > 0).then(|| (self.h2 / self.nh as f64).sqrt().to_degrees()),
            samples: self.n,
        }
    }
}

/// The heading error of `comp` against `reference` (both body frame) about the down axis
/// `down` (body frame, unit), radians, positive clockwise seen from above. `None` when the
/// reference is within about 0.6° of vertical.
#[inline]
pub fn heading_error_rad(
    comp: &Vector3<f64>,
    reference: &Vector3<f64>,
    down: &Vector3<f64>,
) -> Option<f64> {
    // With the horizontal parts r_h = r − d (r·d) and c_h = c − d (c·d) of a unit d:
    // |r_h|² = |r|² − (r·d)², r_h·c_h = r·c − (r·d)(c·d), and d·(r_h × c_h) = d·(r × c), since
    // the parts along d drop out of the component of the cross product along d.
    let (rd, cd, rr) = (
        reference.dot(down),
        comp.dot(down),
        reference.norm_squared(),
    );
    if rr - rd * rd < 1e-4 * rr {
        return None;
    }
    // A rotation about down by +ψ takes north toward east, so the sign is that of d·(r × c).
    let s = down.dot(&reference.cross(comp));
    let c = reference.dot(comp) - rd * cd;
    Some(crate::trig::angle_of(s, c))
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

    #[test]
    fn heading_error_sign_and_size() {
        // Level attitude: body = NED. Reference north, compensated turned 2° toward east.
        let down = Vector3::z();
        let r = Vector3::new(20000.0, 0.0, 40000.0);
        let psi = 2f64.to_radians();
        let c = crate::model::rotate_about_down(&r, psi);
        let e = heading_error_rad(&c, &r, &down).unwrap();
        assert!((e - psi).abs() < 1e-12);
        assert!(heading_error_rad(&c, &Vector3::new(0.0, 0.0, 1.0), &down).is_none());
    }

    #[test]
    fn merged_heading_is_weighted_by_heading_samples() {
        // Two inputs of 100 samples: the first with 1° heading error on each, the second with a
        // vertical reference, so no heading at all. The merged heading RMS is the first's, 1°;
        // weighting by the vector samples would halve its square.
        let mut with_heading = MetricsAccumulator::default();
        let mut without = MetricsAccumulator::default();
        let e = Vector3::new(1.0, 0.0, 0.0);
        for _ in 0..100 {
            with_heading.add_scored(&e, &e, 0.0, Some(1f64.to_radians()));
            without.add_scored(&e, &e, 0.0, None);
        }
        let parts = [with_heading.finish(), without.finish()];
        assert_eq!(
            (parts[0].heading_samples, parts[1].heading_samples),
            (100, 0)
        );
        let m = merge(&parts);
        assert_eq!((m.samples, m.heading_samples), (200, 100));
        assert!(
            (m.heading_deg.rms - 1.0).abs() < 1e-12,
            "{}",
            m.heading_deg.rms
        );
        assert!(
            (m.heading_deg.mean - 1.0).abs() < 1e-12,
            "{}",
            m.heading_deg.mean
        );
        assert_eq!(m.vector_rms, 1.0);
    }
}
