//! Plot-ready series of a fitted log, decimated for drawing (never for fitting).
//!
//! Large logs are reduced by min/max decimation: the samples are cut into `buckets` runs of
//! consecutive samples and each run contributes two points per series, its minimum and its
//! maximum in the order they occur, at the run's first and last time. The envelope of every
//! series is therefore preserved exactly at any zoom level down to one bucket. Logs with at most
//! `2 · buckets` samples are passed through unchanged.

use crate::compensate::compensated_sample;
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
    /// The calibration the vehicle flew with, applied to the raw field as the firmware applies
    /// it ([`crate::firmware::params::OnboardApply`]), body x, y, z, nT; the raw field for a log
    /// without an onboard calibration. With its magnitude error, nT, and heading error, degrees,
    /// against the log's attitude and the unrotated reference (as the firmware uses them).
    pub flown_body_nt: [Vec<f64>; 3],
    pub magnitude_error_flown_nt: Vec<f64>,
    pub heading_error_flown_deg: Vec<f64>,
    /// The file a pilot would load, as the firmware emulation applies it, with its errors as for
    /// `flown`: the model's compensated field for a log without firmware, and `None` when the
    /// log has firmware but no file could be written (the export refused).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loadable_body_nt: Option<[Vec<f64>; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnitude_error_loadable_nt: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub heading_error_loadable_deg: Option<Vec<f64>>,
    pub histogram: Histogram,
    pub coverage: Coverage,
    /// For each regressor of the model: the residual along its coefficient against its value.
    pub regressors: Vec<RegressorSeries>,
    /// For each Tolles–Lawson entry of the report: raw and compensated scalar readings.
    pub tolles_lawson: Vec<TollesLawsonSeries>,
}

/// One scalar magnetometer's raw and Tolles–Lawson-compensated readings on its own time axis,
/// min/max decimated like the other series ([`decimate`]), nT.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TollesLawsonSeries {
    pub scalar: String,
    pub t_s: Vec<f64>,
    pub raw_nt: Vec<f64>,
    pub comp_nt: Vec<f64>,
}

impl TollesLawsonSeries {
    /// Decimates `raw_nt` and `comp_nt` (aligned with `time_s`) into at most `2 · buckets`
    /// points each.
    pub fn new(
        scalar: &str,
        time_s: &[f64],
        raw_nt: &[f64],
        comp_nt: &[f64],
        buckets: usize,
    ) -> TollesLawsonSeries {
        let n = time_s.len().min(raw_nt.len()).min(comp_nt.len());
        let (t_s, cols, _) = decimate::<2>(time_s, n, buckets, |k| [raw_nt[k], comp_nt[k]]);
        let mut it = cols.into_iter();
        TollesLawsonSeries {
            scalar: scalar.to_string(),
            t_s,
            raw_nt: it.next().unwrap_or_default(),
            comp_nt: it.next().unwrap_or_default(),
        }
    }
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

/// The values per sample the time plots draw, in order: raw body x, y, z; compensated x, y, z;
/// the reference in the body frame x, y, z; the magnitude error before and after, nT; the
/// heading error before and after, degrees; the flown calibration x, y, z, its magnitude error
/// and its heading error. The scoring pass ([`crate::scoring`]) computes them.
pub const SERIES: usize = 18;

/// The values per sample of a calibration the time plots compare (the loadable file): body
/// x, y, z, the magnitude error, nT, and the heading error, degrees.
pub const CALIBRATION_SERIES: usize = 5;

/// The samples the series cover: those with a magnetometer value, an attitude and a time.
pub fn plotted_len(log: &crate::log::Log) -> usize {
    log.mag_body_nt
        .len()
        .min(log.q_ned_from_body.len())
        .min(log.time_s.len())
}

/// Assembles the plot series of a log from the scoring pass's decimation and histogram, and adds
/// the attitude coverage and the residual-against-regressor plots, each on an even subsample of
/// about `2 · buckets` samples.
pub fn assemble(
    bound: &BoundModel<'_>,
    reference_ned_nt: impl Fn(usize) -> Vector3<f64>,
    buckets: usize,
    decimation: (Vec<f64>, Vec<Vec<f64>>, bool),
    histogram: Histogram,
) -> Series {
    let log = bound.log;
    let n = plotted_len(log);
    let buckets = buckets.max(16);
    let (time, cols, decimated) = decimation;
    let mut it = cols.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let raw_body_nt = [next(), next(), next()];
    let compensated_body_nt = [next(), next(), next()];
    let reference_body_nt = [next(), next(), next()];
    let magnitude_error_before_nt = next();
    let magnitude_error_after_nt = next();
    let heading_error_before_deg = next();
    let heading_error_after_deg = next();
    let flown_body_nt = [next(), next(), next()];
    let magnitude_error_flown_nt = next();
    let heading_error_flown_deg = next();
    // Without firmware, the file to load is the model's compensated field (see the verdict).
    let firmware = log.onboard_calibration.is_some();
    let loadable_body_nt = (!firmware).then(|| compensated_body_nt.clone());
    let magnitude_error_loadable_nt = (!firmware).then(|| magnitude_error_after_nt.clone());
    let heading_error_loadable_deg = (!firmware).then(|| heading_error_after_deg.clone());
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
        flown_body_nt,
        magnitude_error_flown_nt,
        heading_error_flown_deg,
        loadable_body_nt,
        magnitude_error_loadable_nt,
        heading_error_loadable_deg,
        histogram,
        coverage: coverage(n, &log.q_ned_from_body, &reference_ned_nt, buckets),
        regressors: regressor_series(bound, &reference_ned_nt, 2 * buckets),
        tolles_lawson: Vec::new(),
    }
}

impl Series {
    /// Sets the loadable file's series from a decimation of [`CALIBRATION_SERIES`] columns over
    /// the same samples and buckets as this one's (so on the same time axis).
    pub fn set_loadable(&mut self, decimation: (Vec<f64>, Vec<Vec<f64>>, bool)) {
        let (time, cols, _) = decimation;
        if time.len() != self.time_s.len() {
            return;
        }
        let mut it = cols.into_iter();
        let mut next = || it.next().unwrap_or_default();
        self.loadable_body_nt = Some([next(), next(), next()]);
        self.magnitude_error_loadable_nt = Some(next());
        self.heading_error_loadable_deg = Some(next());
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
    let mut d = Decimation::<K>::new(time_s, n, buckets);
    for k in 0..n {
        d.push(k, values(k));
    }
    d.finish()
}

/// The streaming form of [`decimate`]: samples pushed in increasing order, from any starting
/// sample. A run of pushes that starts and ends on bucket boundaries (see
/// [`Decimation::bucket_start`]) can be decimated on its own and [`Decimation::append`]ed to the
/// run before it, which is how the scoring pass decimates in parallel.
pub struct Decimation<'a, const K: usize> {
    time_s: &'a [f64],
    n: usize,
    buckets: usize,
    decimated: bool,
    time: Vec<f64>,
    cols: Vec<Vec<f64>>,
    /// The current bucket: its first and one-past-last sample, the extremes so far.
    bucket: Option<(usize, usize)>,
    lo: [(f64, usize); K],
    hi: [(f64, usize); K],
}

impl<'a, const K: usize> Decimation<'a, K> {
    pub fn new(time_s: &'a [f64], n: usize, buckets: usize) -> Self {
        let n = n.min(time_s.len());
        let buckets = buckets.max(1);
        Decimation {
            time_s,
            n,
            buckets,
            decimated: n > 2 * buckets,
            time: Vec::new(),
            cols: vec![Vec::new(); K],
            bucket: None,
            lo: [(f64::INFINITY, 0); K],
            hi: [(f64::NEG_INFINITY, 0); K],
        }
    }

    /// The first sample of bucket `b` (of `buckets` over `n` samples).
    pub fn bucket_start(n: usize, buckets: usize, b: usize) -> usize {
        b * n / buckets.max(1)
    }

    /// The bucket that holds sample `k`.
    fn bucket_of(&self, k: usize) -> (usize, usize) {
        let (n, m) = (self.n, self.buckets);
        let mut b = (k * m / n.max(1)).min(m - 1);
        while b + 1 < m && (b + 1) * n / m <= k {
            b += 1;
        }
        while b > 0 && b * n / m > k {
            b -= 1;
        }
        (b * n / m, (b + 1) * n / m)
    }

    #[inline]
    pub fn push(&mut self, k: usize, values: [f64; K]) {
        let clean = |v: f64| if v.is_finite() { v } else { f64::NAN };
        if !self.decimated {
            self.time.push(self.time_s[k]);
            for (col, v) in self.cols.iter_mut().zip(values) {
                col.push(clean(v));
            }
            return;
        }
        match self.bucket {
            Some((_, end)) if k < end => {}
            _ => {
                self.flush();
                self.bucket = Some(self.bucket_of(k));
            }
        }
        for (s, v) in values.into_iter().enumerate() {
            if v < self.lo[s].0 {
                self.lo[s] = (v, k);
            }
            if v > self.hi[s].0 {
                self.hi[s] = (v, k);
            }
        }
    }

    fn flush(&mut self) {
        let Some((start, end)) = self.bucket.take() else {
            return;
        };
        let clean = |v: f64| if v.is_finite() { v } else { f64::NAN };
        self.time.push(self.time_s[start]);
        self.time.push(self.time_s[end - 1]);
        for s in 0..K {
            // The extremes go out in the order they occur, so the drawn line keeps its shape.
            let (first, second) = if self.lo[s].1 <= self.hi[s].1 {
                (self.lo[s].0, self.hi[s].0)
            } else {
                (self.hi[s].0, self.lo[s].0)
            };
            self.cols[s].push(clean(first));
            self.cols[s].push(clean(second));
        }
        self.lo = [(f64::INFINITY, 0); K];
        self.hi = [(f64::NEG_INFINITY, 0); K];
    }

    /// Appends the decimation of the samples that follow this one's.
    pub fn append(&mut self, mut next: Decimation<'a, K>) {
        self.flush();
        next.flush();
        self.time.append(&mut next.time);
        for (a, b) in self.cols.iter_mut().zip(next.cols.iter_mut()) {
            a.append(b);
        }
    }

    /// The times, the series and whether they were decimated.
    pub fn finish(mut self) -> (Vec<f64>, Vec<Vec<f64>>, bool) {
        self.flush();
        (self.time, self.cols, self.decimated)
    }
}

/// Bins of the histogram.
const BINS: usize = 41;

/// The error histogram, filled sample by sample. Its bins span `±half_nt`, chosen before the
/// pass (the scoring pass uses four times the chosen model's error scale).
#[derive(Debug, Clone)]
pub struct HistogramAcc {
    half_nt: f64,
    counts: [[u32; BINS]; 4],
}

impl HistogramAcc {
    pub fn new(half_nt: f64) -> Self {
        HistogramAcc {
            half_nt: if half_nt.is_finite() && half_nt > 0.0 {
                half_nt
            } else {
                1.0
            },
            counts: [[0; BINS]; 4],
        }
    }

    /// Errors of body x, y, z and of the magnitude, nT; non-finite ones are left out.
    #[inline]
    pub fn add(&mut self, e: [f64; 4]) {
        let width = 2.0 * self.half_nt / BINS as f64;
        for (i, v) in e.into_iter().enumerate() {
            if v.is_finite() {
                // Truncation is the floor for the non-negative values `max` leaves.
                let bin = (((v + self.half_nt) / width).max(0.0) as usize).min(BINS - 1);
                self.counts[i][bin] += 1;
            }
        }
    }

    pub fn merge(&mut self, other: &HistogramAcc) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            for (x, y) in a.iter_mut().zip(b.iter()) {
                *x += y;
            }
        }
    }

    pub fn finish(&self) -> Histogram {
        let width = 2.0 * self.half_nt / BINS as f64;
        let [x, y, z, magnitude] = self.counts.map(|c| c.to_vec());
        Histogram {
            edges_nt: (0..=BINS)
                .map(|i| -self.half_nt + i as f64 * width)
                .collect(),
            x,
            y,
            z,
            magnitude,
        }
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
