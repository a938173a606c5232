//! Sufficient statistics of the inverse-form least squares, accumulated per contiguous block.
//!
//! For one configuration (a regressor set `R` of `m` regressors, a lag `τ_ℓ` per input, a
//! reference rotation `ψ`) every usable sample `k` gives
//!
//! ```text
//! z_k  = [H_o,k − c; 1; r_k − c_r]                  (d = 4 + m regressors of the model)
//! y0_k = C_bn(t_k + τ) R_D(ψ) H_n,k                  (the reference in the body frame)
//! y1_k = ∂y0/∂τ = −ω_b × y0                          (ω_b the body rate of the slerp interval)
//! y2_k = ∂y0/∂ψ = C_bn(t_k + τ) (d̂ × R_D(ψ) H_n,k)    (d̂ the down axis)
//! ```
//!
//! and a block keeps `Σ w z zᵀ`, `Σ w y_q zᵀ` and `Σ w y_qᵀ y_r` (`w` the robust weight), from
//! which the normal equations of every candidate model follow exactly (see `design`). Memory per
//! block is a few hundred numbers, independent of the number of samples. The centres `c`, `c_r`
//! (the first usable sample) only condition the sums; they cancel from the parameters.

use crate::attitude::max_gap_s;
use crate::fit::Reference;
use crate::log::Log;
use crate::model::{interval_at, rotate_about_down, rotation_exp, rotation_log};
use nalgebra::{UnitQuaternion, Vector3};

/// The most regressors one configuration carries.
pub const MAX_REGRESSORS: usize = 8;
/// The largest `z` dimension.
pub const MAX_D: usize = 4 + MAX_REGRESSORS;
/// Magnetometer components at or above this size (1 T) are no reading.
const IMPLAUSIBLE_NT: f64 = 1e9;

/// One log prepared for a configuration: the columns it needs and its lag.
pub struct InputView<'a> {
    pub log: &'a Log,
    pub reference: Reference<'a>,
    /// Regressor columns in the configuration's order.
    pub regressors: Vec<&'a [f64]>,
    pub gap_s: f64,
}

impl<'a> InputView<'a> {
    pub fn new(log: &'a Log, reference: Reference<'a>, regressors: Vec<&'a [f64]>) -> Self {
        InputView {
            log,
            reference,
            regressors,
            gap_s: max_gap_s(&log.time_s),
        }
    }

    pub fn len(&self) -> usize {
        self.log.len()
    }
}

/// Intervals the median attitude step ([`InputView::median_attitude_step_rad`]) looks at.
const STEP_INTERVALS: usize = 4096;

impl InputView<'_> {
    /// The median angle (radians) the attitude turns between consecutive samples, over at most
    /// [`STEP_INTERVALS`] intervals spread evenly over the log (intervals longer than the gap
    /// limit, or not increasing in time, are left out); `None` when there is no such interval.
    ///
    /// The lag is estimated by interpolating the attitude between neighbouring samples, which
    /// assumes the samples follow the vehicle's motion. A median step of many degrees says they
    /// do not: the attitude is aliased (a simulated random attitude at every sample turns by a
    /// median of about 130°, the real logs of `../shared/data` by 0.03–7.2°).
    pub fn median_attitude_step_rad(&self) -> Option<f64> {
        let t = &self.log.time_s;
        let q = &self.log.q_ned_from_body;
        let n = t.len().min(q.len());
        if n < 2 {
            return None;
        }
        let step = ((n - 1) / STEP_INTERVALS).max(1);
        let mut angles: Vec<f64> = (0..n - 1)
            .step_by(step)
            .filter(|&j| {
                let dt = t[j + 1] - t[j];
                dt > 0.0 && dt <= self.gap_s
            })
            .map(|j| (q[j].inverse() * q[j + 1]).angle())
            .filter(|a| a.is_finite())
            .collect();
        if angles.is_empty() {
            return None;
        }
        let mid = angles.len() / 2;
        Some(*angles.select_nth_unstable_by(mid, f64::total_cmp).1)
    }
}

/// Everything the estimator needs of one sample.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub z: [f64; MAX_D],
    pub y: [Vector3<f64>; 3],
    /// The down axis in the body frame at `t + τ` (for heading errors).
    pub down_body: Vector3<f64>,
    /// `|H_n|`.
    pub f_nt: f64,
    /// The unit reference direction in the body frame.
    pub dir: Vector3<f64>,
    /// The raw magnetometer, nT.
    pub h_nt: Vector3<f64>,
}

/// How a configuration evaluates samples.
#[derive(Debug, Clone)]
pub struct Evaluator {
    pub d: usize,
    /// The shift of the direction moments (the first usable sample's direction).
    pub dir_shift: Vector3<f64>,
    pub centre_nt: Vector3<f64>,
    pub centre_r: [f64; MAX_REGRESSORS],
    /// Per input.
    pub lag_s: Vec<f64>,
    pub yaw_rad: f64,
    /// Whether `y1` and `y2` are needed.
    pub want_lag_derivative: bool,
    pub want_yaw_derivative: bool,
}

impl Evaluator {
    /// The sample `k` of input `i`, or `None` when it is not usable (non-finite or implausible
    /// values, no reference, or an attitude at `t + τ` outside the log or inside a gap).
    #[inline(always)]
    pub fn sample(&self, input: &InputView<'_>, i: usize, k: usize) -> Option<Sample> {
        self.sample_at(input, k, || self.attitude(input, i, k))
    }

    /// The attitude at `t_k + τ_i` and the body rate of its interval (see [`attitude_at`]).
    #[inline(always)]
    pub fn attitude(&self, input: &InputView<'_>, i: usize, k: usize) -> Attitude {
        attitude_at(input, k, self.lag_s[i], self.want_lag_derivative)
    }

    /// [`Evaluator::sample`] with the attitude computed by `attitude` (only when the rest of
    /// the sample is usable, or already, in a batch: [`crate::model::batched`]).
    #[inline(always)]
    pub fn sample_at(
        &self,
        input: &InputView<'_>,
        k: usize,
        attitude: impl FnOnce() -> Attitude,
    ) -> Option<Sample> {
        let log = input.log;
        let h = log.mag_body_nt[k];
        if !h.iter().all(|v| v.is_finite() && v.abs() < IMPLAUSIBLE_NT) {
            return None;
        }
        let n = input.reference.at(k);
        let f_nt = n.norm();
        if !(f_nt.is_finite() && f_nt > 0.0 && f_nt < IMPLAUSIBLE_NT) {
            return None;
        }
        let m = self.d - 4;
        let mut z = [0.0; MAX_D];
        for j in 0..m {
            let r = input.regressors[j][k];
            if !r.is_finite() {
                return None;
            }
            z[4 + j] = r - self.centre_r[j];
        }
        let dh = h - self.centre_nt;
        z[0] = dh.x;
        z[1] = dh.y;
        z[2] = dh.z;
        z[3] = 1.0;
        let (q, omega_body) = attitude()?;
        if !q.coords.iter().all(|v| v.is_finite()) {
            return None;
        }
        let n_used = rotate_about_down(&n, self.yaw_rad);
        // One rotation matrix (body → NED) serves every vector: Rᵀ v takes v into the body
        // frame, and the down axis in the body frame is its third row.
        let rot = q.to_rotation_matrix().into_inner();
        let y0 = rot.tr_mul(&n_used);
        let y1 = if self.want_lag_derivative {
            -omega_body.cross(&y0)
        } else {
            Vector3::zeros()
        };
        let y2 = if self.want_yaw_derivative {
            rot.tr_mul(&Vector3::new(-n_used.y, n_used.x, 0.0))
        } else {
            Vector3::zeros()
        };
        Some(Sample {
            z,
            y: [y0, y1, y2],
            down_body: Vector3::new(rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]),
            f_nt,
            dir: y0 / f_nt,
            h_nt: h,
        })
    }
}

/// An attitude at `t + τ` and the body rate of its interval, or `None` outside the log or in a
/// gap.
pub type Attitude = Option<(UnitQuaternion<f64>, Vector3<f64>)>;

/// The attitude at `t_k + lag_s` (slerp in the log's attitude sequence) and, when asked, the
/// body-frame angular rate of the interpolation interval (the mean of the two neighbouring
/// intervals when `t_k + lag_s` falls on a sample).
#[inline(always)]
fn attitude_at(input: &InputView<'_>, k: usize, lag_s: f64, want_rate: bool) -> Attitude {
    let t = &input.log.time_s;
    let q = &input.log.q_ned_from_body;
    let n = t.len().min(q.len());
    let rate = |j: usize| -> Option<Vector3<f64>> {
        if j + 1 >= n {
            return None;
        }
        let dt = t[j + 1] - t[j];
        if !(dt > 0.0) || dt > input.gap_s {
            return None;
        }
        Some(rotation_log(&(q[j].inverse() * q[j + 1])) / dt)
    };
    if lag_s == 0.0 {
        if !want_rate {
            return Some((q[k], Vector3::zeros()));
        }
        let w = match (k.checked_sub(1).and_then(rate), rate(k)) {
            (Some(a), Some(b)) => (a + b) * 0.5,
            (Some(a), None) => a,
            (None, Some(b)) => b,
            (None, None) => Vector3::zeros(),
        };
        return Some((q[k], w));
    }
    let target = t[k] + lag_s;
    let j = interval_at(t, n, k, target);
    if j + 1 >= n || t[j] > target || t[j + 1] < target {
        return None;
    }
    let dt = t[j + 1] - t[j];
    if !(dt > 0.0) || dt > input.gap_s {
        return None;
    }
    let axis = rotation_log(&(q[j].inverse() * q[j + 1]));
    let u = (target - t[j]) / dt;
    let at = q[j] * rotation_exp(&(axis * u));
    Some((at, axis / dt))
}

/// The sums of one contiguous block of one input.
#[derive(Debug, Clone)]
pub struct BlockStats {
    pub input: usize,
    /// Sample index range `[start, end)` in the input.
    pub start: usize,
    pub end: usize,
    pub d: usize,
    /// Σ w.
    pub n: f64,
    /// Usable samples, whatever their weight.
    pub usable: usize,
    /// Σ w z zᵀ, row-major `d × d`.
    pub szz: Vec<f64>,
    /// Σ w y_q zᵀ for q = 0, 1, 2: `3 × 3 × d`, index `(q * 3 + a) * d + p`.
    pub syz: Vec<f64>,
    /// Σ w y_qᵀ y_r.
    pub syy: [[f64; 3]; 3],
    /// Shifted moments of the unit reference direction (for the excitation measure).
    pub dir_shift: Vector3<f64>,
    pub s_d: Vector3<f64>,
    pub s_dd: nalgebra::Matrix3<f64>,
}

impl BlockStats {
    pub fn new(input: usize, start: usize, end: usize, d: usize, dir_shift: Vector3<f64>) -> Self {
        BlockStats {
            input,
            start,
            end,
            d,
            n: 0.0,
            usable: 0,
            szz: vec![0.0; d * d],
            syz: vec![0.0; 9 * d],
            syy: [[0.0; 3]; 3],
            dir_shift,
            s_d: Vector3::zeros(),
            s_dd: nalgebra::Matrix3::zeros(),
        }
    }

    #[inline]
    pub fn szz(&self, p: usize, r: usize) -> f64 {
        self.szz[p * self.d + r]
    }

    #[inline]
    pub fn syz(&self, q: usize, a: usize, p: usize) -> f64 {
        self.syz[(q * 3 + a) * self.d + p]
    }

    /// Adds one sample with weight `w` (`yq` says how many responses are needed).
    #[inline]
    pub fn add(&mut self, s: &Sample, w: f64, yq: usize) {
        // One copy of the loops per dimension, so that each is unrolled at its fixed size and
        // carries no bounds checks; the short loops of a dynamic `d` cost several times more.
        match self.d {
            4 => self.add_sized::<4>(s, w, yq),
            5 => self.add_sized::<5>(s, w, yq),
            6 => self.add_sized::<6>(s, w, yq),
            7 => self.add_sized::<7>(s, w, yq),
            8 => self.add_sized::<8>(s, w, yq),
            9 => self.add_sized::<9>(s, w, yq),
            10 => self.add_sized::<10>(s, w, yq),
            11 => self.add_sized::<11>(s, w, yq),
            _ => self.add_sized::<MAX_D>(s, w, yq),
        }
    }

    #[inline(always)]
    fn add_sized<const D: usize>(&mut self, s: &Sample, w: f64, yq: usize) {
        self.usable += 1;
        if w <= 0.0 {
            return;
        }
        let z = &s.z;
        self.n += w;
        let szz = &mut self.szz[..D * D];
        for p in 0..D {
            let wz = w * z[p];
            for r in p..D {
                szz[p * D + r] += wz * z[r];
            }
        }
        let yq = yq.min(3);
        let syz = &mut self.syz[..9 * D];
        for q in 0..yq {
            for a in 0..3 {
                let wy = w * s.y[q][a];
                for p in 0..D {
                    syz[(q * 3 + a) * D + p] += wy * z[p];
                }
            }
            for r in q..yq {
                self.syy[q][r] += w * s.y[q].dot(&s.y[r]);
            }
        }
        let dd = s.dir - self.dir_shift;
        let wd = dd * w;
        self.s_d += wd;
        for c in 0..3 {
            for r in 0..3 {
                self.s_dd[(r, c)] += wd[r] * dd[c];
            }
        }
    }

    /// Adds the sums of `other` (a later run of samples of the same input and configuration),
    /// before either is finished.
    pub fn merge(&mut self, other: &BlockStats) {
        debug_assert_eq!(self.d, other.d);
        self.end = self.end.max(other.end);
        self.n += other.n;
        self.usable += other.usable;
        for (a, b) in self.szz.iter_mut().zip(&other.szz) {
            *a += b;
        }
        for (a, b) in self.syz.iter_mut().zip(&other.syz) {
            *a += b;
        }
        for q in 0..3 {
            for r in 0..3 {
                self.syy[q][r] += other.syy[q][r];
            }
        }
        self.s_d += other.s_d;
        self.s_dd += other.s_dd;
    }

    /// Completes the symmetric halves after accumulation.
    pub fn finish(&mut self) {
        let d = self.d;
        for p in 0..d {
            for r in 0..p {
                self.szz[p * d + r] = self.szz[r * d + p];
            }
        }
        for q in 0..3 {
            for r in 0..q {
                self.syy[q][r] = self.syy[r][q];
            }
        }
    }
}

/// Consecutive samples per run of an even subsample (see [`picks`]).
pub const PICK_RUN: usize = 64;

/// The samples of `start..end` in the even subsample of stride `stride`: whole runs of
/// [`PICK_RUN`] consecutive samples, the runs whose number (counted from sample 0) is a multiple
/// of `stride`, so about one sample in `stride`. A pass over them reads each column in order;
/// every `stride`-th sample alone would touch a new cache line of every column for each sample.
/// Because the runs are numbered from sample 0, the picks of consecutive ranges join into the
/// picks of their union, and a stride of 1 picks every sample.
pub fn picks(start: usize, end: usize, stride: usize) -> impl Iterator<Item = usize> {
    let stride = stride.max(1);
    (start / PICK_RUN..end.div_ceil(PICK_RUN))
        .filter(move |r| r % stride == 0)
        .flat_map(move |r| (r * PICK_RUN).max(start)..((r + 1) * PICK_RUN).min(end))
}

/// Each input's samples cut into [`SUBSAMPLE_RUNS`] contiguous ranges `(input, start, end)`,
/// which the subsample passes accumulate in parallel ([`picks`] of each range in turn are the
/// picks of the whole). Their number is fixed, not the number of threads, so the merged sums do
/// not depend on the machine.
pub fn subsample_runs(inputs: &[InputView<'_>]) -> Vec<(usize, usize, usize)> {
    inputs
        .iter()
        .enumerate()
        .flat_map(|(i, input)| {
            ranges_of(input.len())
                .into_iter()
                .map(move |(a, b)| (i, a, b))
        })
        .collect()
}

/// `0..len` in [`SUBSAMPLE_RUNS`] contiguous ranges.
fn ranges_of(len: usize) -> Vec<(usize, usize)> {
    (0..SUBSAMPLE_RUNS)
        .map(|r| (r * len / SUBSAMPLE_RUNS, (r + 1) * len / SUBSAMPLE_RUNS))
        .filter(|(a, b)| a < b)
        .collect()
}

/// The number of ranges a subsample pass is cut into (see [`subsample_runs`]).
pub const SUBSAMPLE_RUNS: usize = 8;

/// Splits each input into contiguous blocks, about `total_blocks` over all inputs together
/// (at least one per input), in proportion to their lengths.
pub fn block_ranges(lengths: &[usize], total_blocks: usize) -> Vec<(usize, usize, usize)> {
    let total: usize = lengths.iter().sum();
    let mut out = Vec::new();
    for (i, &n) in lengths.iter().enumerate() {
        if n == 0 {
            continue;
        }
        let share = (total_blocks as f64 * n as f64 / total.max(1) as f64).round() as usize;
        let blocks = share.clamp(1, n);
        for b in 0..blocks {
            out.push((i, b * n / blocks, (b + 1) * n / blocks));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_attitude_step_is_the_turn_between_samples() {
        // A yaw turning 2° a sample at 10 Hz, with one long gap whose 90° jump is left out.
        let n = 500;
        let mut time_s: Vec<f64> = (0..n).map(|k| k as f64 * 0.1).collect();
        for t in &mut time_s[300..] {
            *t += 100.0;
        }
        let q_ned_from_body = (0..n)
            .map(|k| {
                let extra = if k >= 300 { 90.0 } else { 0.0 };
                UnitQuaternion::from_euler_angles(0.0, 0.0, (2.0 * k as f64 + extra).to_radians())
            })
            .collect();
        let log = Log {
            time_s,
            mag_body_nt: vec![Vector3::zeros(); n],
            q_ned_from_body,
            ..Default::default()
        };
        let view = InputView::new(&log, Reference::Constant(Vector3::x()), vec![]);
        let step = view.median_attitude_step_rad().unwrap().to_degrees();
        // Rounding of the quaternion products and the angle: far below 1e-9°.
        assert!((step - 2.0).abs() < 1e-9, "{step}");
        let one = Log {
            time_s: vec![0.0],
            mag_body_nt: vec![Vector3::zeros()],
            q_ned_from_body: vec![UnitQuaternion::identity()],
            ..Default::default()
        };
        let view = InputView::new(&one, Reference::Constant(Vector3::x()), vec![]);
        assert_eq!(view.median_attitude_step_rad(), None);
    }

    #[test]
    fn picks_are_whole_runs_and_join_over_ranges() {
        for (len, stride) in [
            (0, 1),
            (1, 1),
            (7, 3),
            (1000, 20),
            (1001, 3),
            (5, 10),
            (100, 1),
        ] {
            let all: Vec<usize> = picks(0, len, stride).collect();
            let joined: Vec<usize> = ranges_of(len)
                .iter()
                .flat_map(|&(a, b)| picks(a, b, stride))
                .collect();
            assert_eq!(joined, all, "{len} {stride}");
            let expect: Vec<usize> = (0..len).filter(|k| (k / PICK_RUN) % stride == 0).collect();
            assert_eq!(all, expect, "{len} {stride}");
        }
        assert_eq!(picks(0, 100, 1).count(), 100);
        // About one sample in `stride`.
        assert_eq!(picks(0, 64_000, 10).count(), 6_400);
    }

    #[test]
    fn blocks_cover_every_sample_once() {
        let r = block_ranges(&[1000, 0, 10, 3], 10);
        assert_eq!(r.iter().filter(|b| b.0 == 0).count(), 10);
        assert_eq!(r.iter().filter(|b| b.0 == 2).count(), 1);
        for i in [0usize, 2, 3] {
            let mut next = 0;
            for b in r.iter().filter(|b| b.0 == i) {
                assert_eq!(b.1, next);
                next = b.2;
            }
            assert_eq!(next, [1000, 0, 10, 3][i]);
        }
    }
}
