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
use crate::metrics::{RmsAccumulator, Scores};

/// The most samples the metric pass scores.
pub const METRIC_SAMPLES: usize = 50_000;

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
        let mut fit = vec![RmsAccumulator::default(); c];
        let mut val = vec![RmsAccumulator::default(); c];
        let mut raw = RmsAccumulator::default();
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
    let mut fit = vec![RmsAccumulator::default(); c];
    let mut val = vec![RmsAccumulator::default(); c];
    let mut raw = RmsAccumulator::default();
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
fn add(acc: &mut RmsAccumulator, p: &Params, s: &Sample, input: usize, slots: &[usize]) {
    let comp = p.compensate(&s.z, slots);
    let b = s.y[0] + s.y[1] * p.d_lag_s[input] + s.y[2] * p.d_yaw_rad;
    acc.add(&comp, &b, s.f_nt, &s.down_body);
}
