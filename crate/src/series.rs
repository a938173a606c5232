//! Plot-ready series of a fitted log, decimated for drawing (never for fitting).
//!
//! Large logs are reduced by min/max decimation: the samples are cut into `buckets` runs of
//! consecutive samples and each run contributes two points per series, its minimum and its
//! maximum in the order they occur, at the run's first and last time. The envelope of every
//! series is therefore preserved exactly at any zoom level down to one bucket. Logs with at most
//! `2 · buckets` samples are passed through unchanged.

use crate::compensate::Model;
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
    pub histogram: Histogram,
    pub coverage: Coverage,
}

const SERIES: usize = 11;

/// Builds the plot series with at most about `2 · buckets` points per series.
pub fn build(
    time_s: &[f64],
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
    model: &Model,
    buckets: usize,
) -> Series {
    let n = mag_body_nt
        .len()
        .min(q_ned_from_body.len())
        .min(time_s.len());
    let buckets = buckets.max(16);
    let values = |k: usize| -> [f64; SERIES] {
        let h = mag_body_nt[k];
        let r = reference_ned_nt(k);
        let b = q_ned_from_body[k].inverse_transform_vector(&r);
        let c = model.body(&h);
        let f = r.norm();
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
    Series {
        samples: n,
        decimated,
        time_s: time,
        raw_body_nt,
        compensated_body_nt,
        reference_body_nt,
        magnitude_error_before_nt,
        magnitude_error_after_nt,
        histogram: histogram(n, &values),
        coverage: coverage(n, q_ned_from_body, &reference_ned_nt, buckets),
    }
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
        let model = Model {
            l: Matrix3::identity(),
            p_nt: Vector3::zeros(),
        };
        let s = build(
            &time,
            &mag,
            &att,
            |_| Vector3::new(1.0, 0.0, 0.0),
            &model,
            100,
        );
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
