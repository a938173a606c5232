//! Scores of every candidate: in sample and cross-validated, for the vector, the magnitude and
//! the heading, in one pass per configuration.
//!
//! For a sample of held-out block `f` the candidate trained without `f` gives the compensated
//! body field `Θ_f z`; the reference it is compared with is `y0 + δτ_f y1 + δψ_f y2` (the
//! configuration's reference with the candidate's own lag and rotation corrections). Errors:
//!
//! ```text
//! vector     |Θ z − b|                       nT
//! magnitude  |Θ z| − |H_n|                   nT
//! heading    ∠(horizontal(Θ z), horizontal(b)) about the down axis, degrees, positive clockwise
//! ```
//!
//! where "horizontal" removes the component along the down axis at the sample's attitude. Samples
//! the robust fit rejected are not scored. Logs longer than [`METRIC_SAMPLES`] are scored on an
//! even subsample of that many samples (the vector error of the cross-validation itself is exact
//! over all samples, see `candidates`).

use super::candidates::Solved;
use super::config::{residual, ConfigRun};
use super::design::Params;
use super::stats::{picks, InputView, Sample};
use nalgebra::Vector3;

/// The most samples the metric pass scores.
pub const METRIC_SAMPLES: usize = 50_000;

/// Root-mean-square scores of one model on a set of samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Scores {
    pub vector_rms_nt: f64,
    pub magnitude_rms_nt: f64,
    /// `None` when no sample had a horizontal reference.
    pub heading_rms_deg: Option<f64>,
    pub samples: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    v2: f64,
    m2: f64,
    h2: f64,
    n: usize,
    nh: usize,
}

impl Acc {
    #[inline]
    fn add(&mut self, comp: &Vector3<f64>, b: &Vector3<f64>, f_nt: f64, down: &Vector3<f64>) {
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

    fn merge(&mut self, other: &Acc) {
        self.v2 += other.v2;
        self.m2 += other.m2;
        self.h2 += other.h2;
        self.n += other.n;
        self.nh += other.nh;
    }

    fn finish(&self) -> Scores {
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
    Some(angle_of(s, c))
}

/// `s.atan2(c)`, with a series for the small angles that compensated data mostly have: for
/// `|s| ≤ c / 64` the odd series of `atan(s / c)` to the `t¹¹` term is exact to rounding
/// (the first term left out is below `t¹³ / 13 < 2.4e-25`); other angles use
/// [`crate::trig::atan2`]. Both are several times cheaper than the C library's `atan2`, which
/// dominated the scoring passes.
#[inline]
pub fn angle_of(s: f64, c: f64) -> f64 {
    if c > 0.0 && s.abs() * 64.0 <= c {
        let t = s / c;
        let t2 = t * t;
        t * (1.0
            - t2 * (1.0 / 3.0 - t2 * (1.0 / 5.0 - t2 * (1.0 / 7.0 - t2 * (1.0 / 9.0 - t2 / 11.0)))))
    } else {
        crate::trig::atan2(s, c)
    }
}

/// In-sample and validated scores per candidate, and the raw scores.
pub struct CandidateScores {
    pub fit: Vec<Option<Scores>>,
    pub validation: Vec<Option<Scores>>,
    pub raw: Scores,
}

/// One pass over a configuration's samples scoring every candidate in `solved`. The blocks are
/// scored in parallel natively and their sums merged in block order, so the scores do not depend
/// on the number of threads.
pub fn score(inputs: &[InputView<'_>], run: &ConfigRun, solved: &[Solved]) -> CandidateScores {
    let total: usize = inputs.iter().map(|i| i.len()).sum();
    let stride = total.div_ceil(METRIC_SAMPLES).max(1);
    let c = solved.len();
    let threshold = run.scale_nt.map(|s| super::robust::REJECT_AT * s);
    let slots_w: Vec<usize> = (0..run.ev.d - 4).collect();
    let indexed: Vec<usize> = (0..run.blocks.len()).collect();
    let parts = crate::parallel::map(&indexed, |&bi| {
        let block = &run.blocks[bi];
        let mut fit = vec![Acc::default(); c];
        let mut val = vec![Acc::default(); c];
        let mut raw = Acc::default();
        let input = &inputs[block.input];
        let i = block.input;
        for k in picks(block.start, block.end, stride) {
            let Some(s) = run.ev.sample(input, i, k) else {
                continue;
            };
            if let Some(thr) = threshold {
                if !(residual(&run.weighting, &s, &slots_w) <= thr) {
                    continue;
                }
            }
            raw.add(&s.h_nt, &s.y[0], s.f_nt, &s.down_body);
            for (ci, cand) in solved.iter().enumerate() {
                if let Some(p) = &cand.params {
                    add(&mut fit[ci], p, &s, i, &cand.spec.regressors);
                }
                if cand.validated {
                    if let Some(Some(p)) = cand.folds.get(bi) {
                        add(&mut val[ci], p, &s, i, &cand.spec.regressors);
                    }
                }
            }
        }
        (fit, val, raw)
    });
    let mut fit = vec![Acc::default(); c];
    let mut val = vec![Acc::default(); c];
    let mut raw = Acc::default();
    for (f, v, r) in &parts {
        for ci in 0..c {
            fit[ci].merge(&f[ci]);
            val[ci].merge(&v[ci]);
        }
        raw.merge(r);
    }
    CandidateScores {
        fit: solved
            .iter()
            .zip(&fit)
            .map(|(s, a)| s.params.as_ref().map(|_| a.finish()))
            .collect(),
        validation: solved
            .iter()
            .zip(&val)
            .map(|(s, a)| s.validated.then(|| a.finish()))
            .collect(),
        raw: raw.finish(),
    }
}

#[inline]
fn add(acc: &mut Acc, p: &Params, s: &Sample, input: usize, slots: &[usize]) {
    let comp = p.compensate(&s.z, slots);
    let b = s.y[0] + s.y[1] * p.d_lag_s[input] + s.y[2] * p.d_yaw_rad;
    acc.add(&comp, &b, s.f_nt, &s.down_body);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_small_angle_series_is_atan2_to_rounding() {
        let mut worst = 0.0f64;
        for i in 0..=20_000 {
            let t = (i as f64 / 20_000.0 - 0.5) * 2.0 / 64.0;
            for c in [1e-3, 1.0, 4.8e4] {
                let (a, b) = (angle_of(t * c, c), (t * c).atan2(c));
                worst = worst.max((a - b).abs() / b.abs().max(f64::MIN_POSITIVE));
            }
        }
        // A few units in the last place: the series and atan2 round differently.
        assert!(worst < 1e-15, "relative difference {worst:e}");
        assert_eq!(angle_of(1.0, 0.0), 1f64.atan2(0.0));
        assert_eq!(angle_of(-1.0, -1.0), crate::trig::atan2(-1.0, -1.0));
        assert!(angle_of(f64::NAN, 1.0).is_nan());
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
}
