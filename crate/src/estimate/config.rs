//! One configuration of the estimator: a fixed regressor set, the lag either fixed or
//! estimated, the reference rotation either fixed or estimated. Runs the passes over the data
//! and leaves the final block statistics from which every candidate of the configuration is
//! solved.
//!
//! ## Passes
//! 1. When the lag is estimated: a coarse scan of `τ` over `±lag_range` in 50 ms steps on an
//!    even subsample of each input (the weighting model refitted at every step), so the
//!    Gauss–Newton steps below start near the optimum; likewise for the rotation (5° steps over
//!    ±45°).
//! 2. Iterations on an even subsample of at most [`ITERATION_SAMPLES`] samples: accumulate the
//!    weighted statistics at the current `τ_ℓ`, `ψ`; solve the weighting model (the full rung
//!    with every regressor and the lag and rotation corrections, with a tiny ridge so that it
//!    exists even on data that cannot determine it); move `τ_ℓ` and `ψ` by its corrections (a
//!    Gauss–Newton step, since `y0` is linearised in both); re-estimate the robust scale on a
//!    subsample. Stop when the steps are below 10 µs and 1e-6 rad and the scale has settled, or
//!    after [`MAX_ITERATIONS`]. A subsample of that size fixes `τ`, `ψ` and the weights far
//!    better than they need to be for the final pass, whose own linearised corrections (one more
//!    Gauss–Newton step, on all samples) then set the candidates' lags.
//! 3. The one pass over every sample: rejection weights from the weighting model, the block
//!    statistics of every candidate, and the excluded segments. Blocks are independent, so the
//!    pass runs in parallel natively ([`crate::parallel`]).
//!
//! Cost: steps 1 and 2 are bounded by the subsample sizes, so a configuration makes one pass
//! over a long log. The subsamples (here, for the robust scale and for the candidates' scores)
//! are runs of 64 consecutive samples spread evenly over each input ([`picks`]), so that they
//! read memory in order; a log of up to that many samples is used whole.

use super::design::{solve, Design, Normal, Params, Spec};
use super::robust::{self, SegmentTracker, REJECT_AT, SCALE_SAMPLES};
use super::stats::{
    block_ranges, picks, subsample_runs, BlockStats, Evaluator, InputView, Sample, MAX_REGRESSORS,
};
use crate::model::{batched, Rung};
use nalgebra::Vector3;

/// The most iterations of step 2.
pub const MAX_ITERATIONS: usize = 12;
/// Samples, over all inputs together, of the iterations (step 2).
pub const ITERATION_SAMPLES: usize = 50_000;
/// Samples per input in the coarse scans.
const SCAN_SAMPLES: usize = 4_000;
/// The ridge (relative to the scaled diagonal) of the weighting model.
const WEIGHTING_RIDGE: f64 = 1e-10;

/// How the lag or the rotation is treated in a configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Nuisance {
    Fixed(f64),
    Estimated,
}

/// The outcome of a configuration's passes.
pub struct ConfigRun {
    pub ev: Evaluator,
    pub lag_estimated: bool,
    pub yaw_estimated: bool,
    pub blocks: Vec<BlockStats>,
    /// The weighting model and its robust scale (`None` without robust weights).
    pub weighting: Params,
    pub scale_nt: Option<f64>,
    pub segments: Vec<robust::Segment>,
    pub rejected: usize,
    pub iterations: usize,
    pub usable: usize,
    /// Passes over subsamples (scan steps, iterations, scale estimates); the configuration makes
    /// one pass over every sample besides.
    pub subsample_passes: usize,
}

/// Runs the passes of one configuration.
#[allow(clippy::too_many_arguments)]
pub fn run(
    inputs: &[InputView<'_>],
    m: usize,
    lag: Nuisance,
    yaw: Nuisance,
    lag_range_s: f64,
    robust_on: bool,
    total_blocks: usize,
    progress: &mut dyn FnMut(f64),
) -> Option<ConfigRun> {
    debug_assert!(m <= MAX_REGRESSORS);
    let lag_estimated = lag == Nuisance::Estimated;
    let yaw_estimated = yaw == Nuisance::Estimated;
    let mut ev = centred_evaluator(inputs, m, lag, yaw)?;
    let spec = Spec {
        rung: Rung::Full,
        regressors: (0..m).collect(),
        lag: lag_estimated,
        yaw: yaw_estimated,
    };
    let design = Design::new(&spec, inputs.len());
    let ranges = block_ranges(
        &inputs.iter().map(|i| i.len()).collect::<Vec<_>>(),
        total_blocks,
    );
    let scan_passes = scan_nuisances(inputs, &mut ev, &design, &spec, lag_range_s);
    let settled = settle_weighting(
        inputs,
        &mut ev,
        &design,
        &spec,
        lag_range_s,
        robust_on,
        progress,
    )?;
    let threshold = settled.scale_nt.map(|s| REJECT_AT * s);
    let finals = final_pass(inputs, &ev, &ranges, &settled.params, &spec, threshold);
    let (blocks, segments, rejected) = excluded_segments(inputs, finals, threshold.unwrap_or(0.0));
    let usable = blocks.iter().map(|b| b.usable).sum();
    Some(ConfigRun {
        ev,
        lag_estimated,
        yaw_estimated,
        blocks,
        weighting: settled.params,
        scale_nt: settled.scale_nt,
        segments,
        rejected,
        iterations: settled.iterations,
        usable,
        subsample_passes: scan_passes + settled.passes,
    })
}

/// How many rows of `y` (the predicted field and its derivatives in the lag and rotation) the
/// statistics of a configuration keep: `y0`, then one derivative when either nuisance is
/// estimated and a second when the rotation is.
fn y_rows(spec: &Spec) -> usize {
    1 + usize::from(spec.lag || spec.yaw) + usize::from(spec.yaw)
}

/// The evaluator of a configuration, its lag and rotation at their fixed values (0 when
/// estimated), centred on the first usable sample of all inputs; `None` without one.
fn centred_evaluator(
    inputs: &[InputView<'_>],
    m: usize,
    lag: Nuisance,
    yaw: Nuisance,
) -> Option<Evaluator> {
    let fixed = |n: Nuisance| match n {
        Nuisance::Fixed(v) => v,
        Nuisance::Estimated => 0.0,
    };
    let mut ev = Evaluator {
        d: 4 + m,
        dir_shift: Vector3::zeros(),
        centre_nt: Vector3::zeros(),
        centre_r: [0.0; MAX_REGRESSORS],
        lag_s: vec![fixed(lag); inputs.len()],
        yaw_rad: fixed(yaw),
        want_lag_derivative: lag == Nuisance::Estimated,
        want_yaw_derivative: yaw == Nuisance::Estimated,
    };
    let first = inputs
        .iter()
        .enumerate()
        .find_map(|(i, input)| (0..input.len()).find_map(|k| ev.sample(input, i, k)))?;
    ev.centre_nt = first.h_nt;
    ev.dir_shift = first.dir;
    // The sample's z already subtracted the zero centre; the regressor centres are its values.
    ev.centre_r[..m].copy_from_slice(&first.z[4..4 + m]);
    Some(ev)
}

/// The starting values of the estimated nuisances by a coarse scan: each input's lag over
/// `±lag_range_s` in 0.05 s steps, then the reference rotation over ±45° in 5° steps. Returns
/// the subsample passes spent.
fn scan_nuisances(
    inputs: &[InputView<'_>],
    ev: &mut Evaluator,
    design: &Design,
    spec: &Spec,
    lag_range_s: f64,
) -> usize {
    let mut passes = 0;
    if spec.lag {
        for i in 0..inputs.len() {
            passes += scan_steps(lag_range_s, 0.05);
            ev.lag_s[i] = scan(inputs, &[i], ev, design, lag_range_s, 0.05, |ev, v| {
                ev.lag_s[i] = v
            });
        }
    }
    if spec.yaw {
        let range = 45f64.to_radians();
        passes += scan_steps(range, 5f64.to_radians());
        let all: Vec<usize> = (0..inputs.len()).collect();
        let v = scan(
            inputs,
            &all,
            ev,
            design,
            range,
            5f64.to_radians(),
            |ev, v| ev.yaw_rad = v,
        );
        ev.yaw_rad = v;
    }
    passes
}

/// The weighting model the iterations settle on, its robust scale, and what they cost.
struct Settled {
    params: Params,
    scale_nt: Option<f64>,
    iterations: usize,
    passes: usize,
}

/// Iterates weighted fits on a subsample until the lag and rotation stop moving and the robust
/// scale settles (one fit when nothing is estimated and weights are off), moving `ev`'s lag and
/// rotation by each fit's corrections. `None` when a fit is singular.
fn settle_weighting(
    inputs: &[InputView<'_>],
    ev: &mut Evaluator,
    design: &Design,
    spec: &Spec,
    lag_range_s: f64,
    robust_on: bool,
    progress: &mut dyn FnMut(f64),
) -> Option<Settled> {
    let yq = y_rows(spec);
    let mut weighting: Option<Params> = None;
    let mut scale: Option<f64> = None;
    let mut iterations = 0;
    let mut passes = 0;
    let needs_iteration = spec.lag || spec.yaw || robust_on;
    let total_samples: usize = inputs.iter().map(|i| i.len()).sum();
    let stride = total_samples.div_ceil(ITERATION_SAMPLES).max(1);
    for it in 0..MAX_ITERATIONS {
        iterations = it + 1;
        passes += 1 + usize::from(robust_on);
        let blocks = strided(inputs, ev, stride, yq, |s| match (&weighting, scale) {
            (Some(w), Some(sc)) => robust::biweight(residual(w, s, &spec.regressors), sc),
            _ => 1.0,
        });
        let normal = total(design, &blocks);
        let sol = solve(&normal, WEIGHTING_RIDGE)?;
        let mut params = design.params(&sol.x, inputs.len());
        let step = apply_corrections(ev, &mut params, spec.yaw, lag_range_s);
        let new_scale = if robust_on {
            subsample_scale(inputs, ev, &params, &spec.regressors)
        } else {
            None
        };
        let settled = match (scale, new_scale) {
            (Some(a), Some(b)) => (a - b).abs() <= 0.01 * a.max(b),
            (None, None) => true,
            _ => false,
        };
        weighting = Some(params);
        scale = new_scale;
        progress((it + 1) as f64 / (MAX_ITERATIONS + 1) as f64);
        if !needs_iteration || (step < 1.0 && settled && it >= 1) {
            break;
        }
    }
    Some(Settled {
        params: weighting?,
        scale_nt: scale,
        iterations,
        passes,
    })
}

/// Moves `ev`'s lags (each step clamped to ±0.1 s, the lag to the search range) and rotation
/// (steps clamped to ±0.2 rad) by a fit's corrections, which are then zero in `params`. Returns
/// the largest step in units of its convergence tolerance (1e-5 s, 1e-6 rad).
fn apply_corrections(ev: &mut Evaluator, params: &mut Params, yaw: bool, lag_range_s: f64) -> f64 {
    let mut step = 0.0f64;
    for (lag_s, d_lag_s) in ev.lag_s.iter_mut().zip(params.d_lag_s.iter_mut()) {
        let moved = (*lag_s + d_lag_s.clamp(-0.1, 0.1)).clamp(-lag_range_s, lag_range_s);
        step = step.max((moved - *lag_s).abs() / 1e-5);
        *lag_s = moved;
        *d_lag_s = 0.0;
    }
    if yaw {
        let d = params.d_yaw_rad.clamp(-0.2, 0.2);
        ev.yaw_rad += d;
        step = step.max(d.abs() / 1e-6);
        params.d_yaw_rad = 0.0;
    }
    step
}

/// The final pass over every sample, with rejection weights above `threshold`, block by block
/// in parallel; each block's rejected samples are kept in order for [`excluded_segments`].
fn final_pass(
    inputs: &[InputView<'_>],
    ev: &Evaluator,
    ranges: &[(usize, usize, usize)],
    weighting: &Params,
    spec: &Spec,
    threshold: Option<f64>,
) -> Vec<(BlockStats, Rejections)> {
    let yq = y_rows(spec);
    crate::parallel::map(ranges, |&(i, start, end)| {
        let mut b = BlockStats::new(i, start, end, ev.d, ev.dir_shift);
        let mut rejections = Rejections::default();
        let input = &inputs[i];
        let attitude = |k| ev.attitude(input, i, k);
        batched(start, end, attitude, |k, a| {
            let Some(s) = ev.sample_at(input, k, || a) else {
                return;
            };
            let w = match threshold {
                Some(thr) => {
                    let e = residual(weighting, &s, &spec.regressors);
                    if e <= thr {
                        rejections.accepted = true;
                        1.0
                    } else {
                        rejections.push(k, e);
                        0.0
                    }
                }
                None => 1.0,
            };
            b.add(&s, w, yq);
        });
        b.finish();
        (b, rejections)
    })
}

/// Replays the final pass's rejections in order into the excluded segments of each input:
/// the blocks, the segments and the number of rejected samples.
fn excluded_segments(
    inputs: &[InputView<'_>],
    finals: Vec<(BlockStats, Rejections)>,
    thr: f64,
) -> (Vec<BlockStats>, Vec<robust::Segment>, usize) {
    let mut trackers: Vec<SegmentTracker> = Vec::new();
    trackers.resize_with(inputs.len(), SegmentTracker::default);
    let mut blocks = Vec::with_capacity(finals.len());
    for (b, r) in finals {
        let i = b.input;
        let t = &mut trackers[i];
        for &(k, e, broken) in &r.events {
            if broken {
                t.close(i, thr);
            }
            t.record(i, inputs[i].log.time_s[k], true, e, thr);
        }
        if r.accepted {
            t.close(i, thr);
        }
        blocks.push(b);
    }
    let mut segments = Vec::new();
    let mut rejected = 0;
    for (i, mut t) in trackers.into_iter().enumerate() {
        t.close(i, thr);
        rejected += t.rejected;
        segments.append(&mut t.segments);
    }
    (blocks, segments, rejected)
}

/// The residual norm of a sample under a weighting model.
#[inline]
pub fn residual(w: &Params, s: &Sample, slots: &[usize]) -> f64 {
    robust::residual_norm(&w.compensate(&s.z, slots), &s.y[0])
}

/// The rejected samples of one block in the final pass, in order: sample index, residual norm,
/// and whether an accepted sample came between it and the previous rejected one of the block
/// (which ends a run of rejections). `accepted` is whether an accepted sample came after the
/// last rejected one (or anywhere, when none was rejected).
#[derive(Default)]
struct Rejections {
    events: Vec<(usize, f64, bool)>,
    accepted: bool,
}

impl Rejections {
    fn push(&mut self, k: usize, e: f64) {
        self.events.push((k, e, self.accepted));
        self.accepted = false;
    }
}

/// One weighted pass over an even subsample ([`picks`] of stride `stride` of each input) into one
/// block of statistics per input. The subsample is accumulated in fixed runs in parallel
/// natively and merged in order ([`subsample_runs`]).
fn strided(
    inputs: &[InputView<'_>],
    ev: &Evaluator,
    stride: usize,
    yq: usize,
    weight: impl Fn(&Sample) -> f64 + Sync,
) -> Vec<BlockStats> {
    let runs = subsample_runs(inputs);
    let parts = crate::parallel::map(&runs, |&(i, start, end)| {
        let mut b = BlockStats::new(i, start, end, ev.d, ev.dir_shift);
        for k in picks(start, end, stride) {
            if let Some(s) = ev.sample(&inputs[i], i, k) {
                b.add(&s, weight(&s), yq);
            }
        }
        b
    });
    let mut out: Vec<BlockStats> = (0..inputs.len())
        .map(|i| BlockStats::new(i, 0, inputs[i].len(), ev.d, ev.dir_shift))
        .collect();
    for part in &parts {
        out[part.input].merge(part);
    }
    for b in &mut out {
        b.finish();
    }
    out
}

fn total(design: &Design, blocks: &[BlockStats]) -> Normal {
    let mut n = Normal::zeros(design.len());
    for b in blocks {
        n.add(&design.block_normal(b));
    }
    n
}

/// The robust scale of the weighting model's residuals on an even subsample (its runs in
/// parallel natively; the median does not depend on their order).
fn subsample_scale(
    inputs: &[InputView<'_>],
    ev: &Evaluator,
    w: &Params,
    slots: &[usize],
) -> Option<f64> {
    let total: usize = inputs.iter().map(|i| i.len()).sum();
    let stride = total.div_ceil(SCALE_SAMPLES).max(1);
    let runs = subsample_runs(inputs);
    let parts = crate::parallel::map(&runs, |&(i, start, end)| {
        picks(start, end, stride)
            .filter_map(|k| ev.sample(&inputs[i], i, k).map(|s| residual(w, &s, slots)))
            .collect::<Vec<f64>>()
    });
    robust::scale_from(parts.concat())
}

/// The residual sum of squares per sample of the weighting design at one setting, on an even
/// subsample of the given inputs (unweighted).
fn subsample_rss(
    inputs: &[InputView<'_>],
    which: &[usize],
    ev: &Evaluator,
    design: &Design,
) -> f64 {
    let mut normal = Normal::zeros(design.len());
    for &i in which {
        let input = &inputs[i];
        let stride = input.len().div_ceil(SCAN_SAMPLES).max(1);
        let mut b = BlockStats::new(i, 0, input.len(), ev.d, ev.dir_shift);
        for k in picks(0, input.len(), stride) {
            if let Some(s) = ev.sample(input, i, k) {
                b.add(&s, 1.0, 1);
            }
        }
        b.finish();
        normal.add(&design.block_normal(&b));
    }
    // The scan fits without the nuisance corrections: they are what is being scanned.
    let plain = strip_nuisance(design, &normal);
    match solve(&plain, WEIGHTING_RIDGE) {
        Some(sol) if plain.count > 0.0 => plain.rss(&sol.x) / plain.count,
        _ => f64::INFINITY,
    }
}

/// The normal equations without the lag and rotation unknowns.
fn strip_nuisance(design: &Design, n: &Normal) -> Normal {
    use super::design::Unknown;
    let keep: Vec<usize> = (0..design.len())
        .filter(|&i| !matches!(design.unknowns[i], Unknown::Lag(_) | Unknown::Yaw))
        .collect();
    Normal {
        n: nalgebra::DMatrix::from_fn(keep.len(), keep.len(), |r, c| n.n[(keep[r], keep[c])]),
        g: nalgebra::DVector::from_fn(keep.len(), |r, _| n.g[keep[r]]),
        tt: n.tt,
        count: n.count,
    }
}

/// Scans a setting of the given inputs over `[−range, range]` in `step`s and returns the best
/// value.
fn scan(
    inputs: &[InputView<'_>],
    which: &[usize],
    ev: &Evaluator,
    design: &Design,
    range: f64,
    step: f64,
    set: impl Fn(&mut Evaluator, f64) + Sync,
) -> f64 {
    best_of(range, step, |v| {
        let mut e = ev.clone();
        set(&mut e, v);
        subsample_rss(inputs, which, &e, design)
    })
}

/// The number of settings a scan over `[−range, range]` in `step`s tries.
fn scan_steps(range: f64, step: f64) -> usize {
    2 * (range / step).round() as usize + 1
}

/// The setting of `[−range, range]` in `step`s with the least `f`. The settings are tried in
/// parallel natively (each is independent) and the best is picked in the order of the scan, so
/// the result does not depend on the number of threads.
fn best_of(range: f64, step: f64, f: impl Fn(f64) -> f64 + Sync) -> f64 {
    let steps = (range / step).round() as i64;
    let settings: Vec<f64> = (-steps..=steps).map(|s| s as f64 * step).collect();
    let scores = crate::parallel::map(&settings, |&v| f(v));
    let mut best: (f64, f64) = (f64::INFINITY, 0.0);
    for (&v, &rss) in settings.iter().zip(&scores) {
        // Ties go to the value nearest zero, the order of the scan from the centre outwards.
        if rss < best.0 || (rss == best.0 && v.abs() < best.1.abs()) {
            best = (rss, v);
        }
    }
    best.1
}
