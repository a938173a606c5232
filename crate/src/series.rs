//! Plot-ready series of a fitted log, decimated for drawing (never for fitting).
//!
//! Large logs are reduced by min/max decimation: the samples are cut into `buckets` runs of
//! consecutive samples and each run contributes two points per series, its minimum and its
//! maximum in the order they occur, at the run's first and last time. The envelope of every
//! series is therefore preserved exactly at any zoom level down to one bucket. Logs with at most
//! `2 · buckets` samples are passed through unchanged.

use crate::compensate::compensated_sample;
use crate::estimate::heading_error_rad;
use crate::model::BoundModel;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

/// Histogram of compensated-minus-reference errors after compensation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Histogram {
    /// Bin edges, nT (one more than the counts).
    pub edges_nt: Vec<f64>,
    /// Counts per bin for body x, y, z and the magnitude.
    pub x: Vec<u32>,
    pub y: Vec<u32>,
    pub z: Vec<u32>,
    pub magnitude: Vec<u32>,
}

/// Attitude coverage: an even subsample of the attitudes (aerospace angles of the body frame,
/// degrees) and of the reference direction in the body frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coverage {
    pub roll_deg: Vec<f64>,
    pub pitch_deg: Vec<f64>,
    pub yaw_deg: Vec<f64>,
    /// Unit reference direction in the body frame, x, y, z.
    pub direction_body: [Vec<f64>; 3],
}

/// Everything the page plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    /// Number of samples in the log, and whether the series below are decimated.
    pub samples: usize,
    pub decimated: bool,
    pub time_s: Vec<f64>,
    /// Raw magnetometer, body x, y, z, nT.
    pub raw_body_nt: [Vec<f64>; 3],
    /// Compensated `L H_o − P`, body x, y, z, nT.
    pub compensated_body_nt: [Vec<f64>; 3],
    /// Reference in the body frame `C_bn H_n`, x, y, z, nT.
    pub reference_body_nt: [Vec<f64>; 3],
    /// `|H_o| − |H_n|` and `|L H_o − P| − |H_n|`, nT.
    pub magnitude_error_before_nt: Vec<f64>,
    pub magnitude_error_after_nt: Vec<f64>,
    /// Heading error of the raw and of the compensated field, degrees.
    pub heading_error_before_deg: Vec<f64>,
    pub heading_error_after_deg: Vec<f64>,
    pub histogram: Histogram,
    pub coverage: Coverage,
    /// For each regressor of the model: the residual along its coefficient against its value.
    pub regressors: Vec<RegressorSeries>,
}

/// The residual against one regressor, on an even subsample: "before" leaves the regressor's own
/// term out of the compensation, "after" is the whole model. Both are the residual's component
/// along the body-frame direction `L K_j` in which the regressor acts, nT.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegressorSeries {
    pub name: String,
    pub unit: String,
    pub value: Vec<f64>,
    pub before_nt: Vec<f64>,
    pub after_nt: Vec<f64>,
}

const SERIES: usize = 13;

/// Builds the plot series with at most about `2 · buckets` points per series.
pub fn build(
    bound: &BoundModel<'_>,
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
    buckets: usize,
) -> Series {
    let log = bound.log;
    let time_s = &log.time_s;
    let mag_body_nt = &log.mag_body_nt;
    let q_ned_from_body = &log.q_ned_from_body;
    let n = mag_body_nt
        .len()
        .min(q_ned_from_body.len())
        .min(time_s.len());
    let buckets = buckets.max(16);
    let scratch = std::cell::RefCell::new(Vec::new());
    let values = |k: usize| -> [f64; SERIES] {
        let h = mag_body_nt[k];
        let r = reference_ned_nt(k);
        let b_raw = q_ned_from_body[k].inverse_transform_vector(&r);
        let f = r.norm();
        let down_raw = q_ned_from_body[k].inverse_transform_vector(&Vector3::z());
        let deg = |v: Option<f64>| v.map(f64::to_degrees).unwrap_or(f64::NAN);
        let (c, b, hb, ha) = match compensated_sample(bound, k, &r, &mut scratch.borrow_mut()) {
            Some((c, q, r_used)) => {
                let b = q.inverse_transform_vector(&r_used);
                let down = q.inverse_transform_vector(&Vector3::z());
                (
                    c,
                    b,
                    deg(heading_error_rad(&h, &b_raw, &down_raw)),
                    deg(heading_error_rad(&c, &b, &down)),
                )
            }
            None => (
                Vector3::repeat(f64::NAN),
                b_raw,
                deg(heading_error_rad(&h, &b_raw, &down_raw)),
                f64::NAN,
            ),
        };
        [
            h.x,
            h.y,
            h.z,
            c.x,
            c.y,
            c.z,
            b.x,
            b.y,
            b.z,
            h.norm() - f,
            c.norm() - f,
            hb,
            ha,
        ]
    };
    let (time, cols, decimated) = decimate(time_s, n, buckets, values);
    let mut it = cols.into_iter();
    let mut take3 = || {
        [
            it.next().unwrap_or_default(),
            it.next().unwrap_or_default(),
            it.next().unwrap_or_default(),
        ]
    };
    let raw_body_nt = take3();
    let compensated_body_nt = take3();
    let reference_body_nt = take3();
    let magnitude_error_before_nt = it.next().unwrap_or_default();
    let magnitude_error_after_nt = it.next().unwrap_or_default();
    let heading_error_before_deg = it.next().unwrap_or_default();
    let heading_error_after_deg = it.next().unwrap_or_default();
    Series {
        samples: n,
        decimated,
        time_s: time,
        raw_body_nt,
        compensated_body_nt,
        reference_body_nt,
        magnitude_error_before_nt,
        magnitude_error_after_nt,
        heading_error_before_deg,
        heading_error_after_deg,
        histogram: histogram(n, &values),
        coverage: coverage(n, q_ned_from_body, &reference_ned_nt, buckets),
        regressors: regressor_series(bound, &reference_ned_nt, 2 * buckets),
    }
}

fn regressor_series(
    bound: &BoundModel<'_>,
    reference_ned_nt: &impl Fn(usize) -> Vector3<f64>,
    points: usize,
) -> Vec<RegressorSeries> {
    let model = bound.model;
    let n = bound.log.len();
    let step = n.div_ceil(points.max(1)).max(1);
    let mut out: Vec<RegressorSeries> = model
        .regressors
        .iter()
        .map(|t| RegressorSeries {
            name: t.name.clone(),
            unit: t.unit.clone(),
            value: Vec::new(),
            before_nt: Vec::new(),
            after_nt: Vec::new(),
        })
        .collect();
    let mut scratch = Vec::new();
    let mut values = Vec::new();
    for k in (0..n).step_by(step) {
        let r = reference_ned_nt(k);
        let Some((c, q, r_used)) = compensated_sample(bound, k, &r, &mut scratch) else {
            continue;
        };
        let e = c - q.inverse_transform_vector(&r_used);
        bound.regressor_values(k, &mut values);
        for (j, term) in model.regressors.iter().enumerate() {
            let effect = model.l * Vector3::from(term.coefficients_nt);
            let dir = effect.try_normalize(0.0).unwrap_or_else(Vector3::x);
            let after = e.dot(&dir);
            let before = after + effect.dot(&dir) * values[j];
            out[j].value.push(values[j]);
            out[j].before_nt.push(before);
            out[j].after_nt.push(after);
        }
    }
    out
}

/// Min/max decimation of `K` series sharing one time axis: at most `2 · buckets` points each,
/// or every sample when there are no more than that. Returns the times, the series and whether
/// they were decimated. Non-finite values become NaN gaps.
pub fn decimate<const K: usize>(
    time_s: &[f64],
    n: usize,
    buckets: usize,
    values: impl Fn(usize) -> [f64; K],
) -> (Vec<f64>, Vec<Vec<f64>>, bool) {
    let n = n.min(time_s.len());
    let buckets = buckets.max(1);
    let clean = |v: f64| if v.is_finite() { v } else { f64::NAN };
    let mut time = Vec::new();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); K];
    let decimated = n > 2 * buckets;
    if !decimated {
        for k in 0..n {
            time.push(time_s[k]);
            for (col, v) in cols.iter_mut().zip(values(k)) {
                col.push(clean(v));
            }
        }
        return (time, cols, false);
    }
    for bucket in 0..buckets {
        let (start, end) = (bucket * n / buckets, (bucket + 1) * n / buckets);
        if start >= end {
            continue;
        }
        let mut lo = [(f64::INFINITY, 0usize); K];
        let mut hi = [(f64::NEG_INFINITY, 0usize); K];
        for k in start..end {
            for (s, v) in values(k).into_iter().enumerate() {
                if v < lo[s].0 {
                    lo[s] = (v, k);
                }
                if v > hi[s].0 {
                    hi[s] = (v, k);
                }
            }
        }
        time.push(time_s[start]);
        time.push(time_s[end - 1]);
        for s in 0..K {
            // The extremes go out in the order they occur, so the drawn line keeps its shape.
            let (first, second) = if lo[s].1 <= hi[s].1 {
                (lo[s].0, hi[s].0)
            } else {
                (hi[s].0, lo[s].0)
            };
            cols[s].push(clean(first));
            cols[s].push(clean(second));
        }
    }
    (time, cols, true)
}

fn histogram(n: usize, values: &impl Fn(usize) -> [f64; SERIES]) -> Histogram {
    const BINS: usize = 41;
    let mut sum2 = [0.0; 4];
    let mut count = 0usize;
    let err = |v: &[f64; SERIES]| [v[3] - v[6], v[4] - v[7], v[5] - v[8], v[10]];
    for k in 0..n {
        let e = err(&values(k));
        if e.iter().all(|x| x.is_finite()) {
            for i in 0..4 {
                sum2[i] += e[i] * e[i];
            }
            count += 1;
        }
    }
    let rms_max = sum2
        .iter()
        .map(|s| (s / count.max(1) as f64).sqrt())
        .fold(0.0, f64::max);
    let half = if rms_max > 0.0 { 4.0 * rms_max } else { 1.0 };
    let width = 2.0 * half / BINS as f64;
    let edges_nt = (0..=BINS).map(|i| -half + i as f64 * width).collect();
    let mut counts = [
        vec![0u32; BINS],
        vec![0u32; BINS],
        vec![0u32; BINS],
        vec![0u32; BINS],
    ];
    for k in 0..n {
        let e = err(&values(k));
        for i in 0..4 {
            if e[i].is_finite() {
                let bin = (((e[i] + half) / width).floor().max(0.0) as usize).min(BINS - 1);
                counts[i][bin] += 1;
            }
        }
    }
    let [x, y, z, magnitude] = counts;
    Histogram {
        edges_nt,
        x,
        y,
        z,
        magnitude,
    }
}

fn coverage(
    n: usize,
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: &impl Fn(usize) -> Vector3<f64>,
    points: usize,
) -> Coverage {
    let step = n.div_ceil(points.max(1)).max(1);
    let mut c = Coverage {
        roll_deg: Vec::new(),
        pitch_deg: Vec::new(),
        yaw_deg: Vec::new(),
        direction_body: [Vec::new(), Vec::new(), Vec::new()],
    };
    for k in (0..n).step_by(step) {
        let (r, p, y) = crate::attitude::aerospace_from_q(&q_ned_from_body[k]);
        c.roll_deg.push(r.to_degrees());
        c.pitch_deg.push(p.to_degrees());
        c.yaw_deg.push(y.to_degrees());
        let d = q_ned_from_body[k]
            .inverse_transform_vector(&reference_ned_nt(k))
            .normalize();
        for i in 0..3 {
            c.direction_body[i].push(d[i]);
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn decimation_keeps_the_envelope() {
        let n = 10_000;
        let time: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
        let mag: Vec<Vector3<f64>> = (0..n)
            .map(|k| {
                Vector3::new(
                    (k as f64 * 0.37).sin() * 100.0,
                    0.0,
                    if k == 5_000 { 1e6 } else { 0.0 },
                )
            })
            .collect();
        let att = vec![UnitQuaternion::identity(); n];
        let model = crate::model::Model::affine(
            crate::model::Rung::Offsets,
            Matrix3::identity(),
            Vector3::zeros(),
        )
        .unwrap();
        let log = crate::log::Log {
            time_s: time,
            mag_body_nt: mag,
            q_ned_from_body: att,
            ..Default::default()
        };
        let bound = model.bind(&log).unwrap();
        let s = build(&bound, |_| Vector3::new(1.0, 0.0, 0.0), 100);
        assert!(s.decimated);
        assert_eq!(s.time_s.len(), 200);
        let max_z = s.raw_body_nt[2].iter().cloned().fold(f64::MIN, f64::max);
        assert_eq!(max_z, 1e6, "the single spike survives decimation");
        let max_x = s.raw_body_nt[0].iter().cloned().fold(f64::MIN, f64::max);
        assert!(max_x > 99.9);
        assert_eq!(s.histogram.x.iter().sum::<u32>() as usize, n);
        assert!(s.coverage.roll_deg.len() <= 100);
    }
}
