//! The one pass over a fitted log that scores and draws it.
//!
//! Once the estimator has chosen a model, everything the report and the page show about a log
//! comes from a single pass over its samples, which evaluates each sample once:
//!
//! - the before/after metrics ([`crate::compensate`]): the raw `H_o` against `C_bn H_n`, and the
//!   compensated `Ĥ_b` against `C_bn(t + τ) R_D(ψ) H_n`, on the samples the model compensates;
//! - the ellipsoid baseline, alone and followed by its Procrustes rotation
//!   ([`crate::ellipsoid`]), on an even subsample of at most [`BASELINE_SAMPLES`] (first input
//!   only);
//! - the calibration rows raw / existing / model ([`crate::firmware::score`]) (first input only);
//! - the min/max-decimated plot series and the error histogram ([`crate::series`]), with the
//!   calibration the vehicle flew with as the firmware applies it (the raw field without one).
//!
//! The loadable file's series need the file, which the verdict writes after this pass:
//! [`calibration_series`] decimates them over the same buckets in a pass of their own.
//!
//! The pass is cut into contiguous runs of whole plot buckets, scored in parallel natively
//! ([`crate::parallel`]) and merged in order, so the decimated series are the same as from one
//! thread. Sums are merged per run, so the last digits of an RMS may depend on the number of
//! threads; the counts and extremes do not.
//!
//! The histogram's bins must be fixed before the pass: they span four times the model's error
//! scale from the estimator's in-sample scores (see [`histogram_half_nt`]).

use crate::compensate::{compensated_sample_at, BeforeAfter};
use crate::ellipsoid::{BaselineScores, Ellipsoid};
use crate::firmware::params::OnboardApply;
use crate::firmware::score::{KnownSample, RowsAcc, ScoreRow};
use crate::log::OnboardCalibration;
use crate::metrics::{heading_error_rad, MetricsAccumulator};
use crate::model::{batched, BoundModel};
use crate::reference::ReferenceField;
use crate::series::{self, Decimation, HistogramAcc, Series, SERIES};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// What to score besides the before/after metrics and the series.
pub struct Extras<'a> {
    /// The ellipsoid baseline and its Procrustes rotation.
    pub baseline: Option<(&'a Ellipsoid, Option<Matrix3<f64>>)>,
    /// The calibration rows, with the calibration the log was recorded with.
    pub rows: bool,
    pub onboard: Option<&'a OnboardCalibration>,
}

/// Everything the pass produces for one log.
pub struct Scored {
    pub before_after: BeforeAfter,
    pub baseline: Option<BaselineScores>,
    pub rows: Option<Vec<ScoreRow>>,
    pub series: Series,
}

/// The most samples the ellipsoid baseline is scored on: a longer log's baseline is scored on
/// every `⌈n / BASELINE_SAMPLES⌉`-th sample, spread evenly over the whole log. The baseline is a
/// comparison row (what a magnitude-only calibration leaves), and its RMS over this many samples
/// spread over the log is the RMS over all of them to the third significant digit (on the
/// simulated 1e6-sample log of `scripts/side-by-side.sh`: 950.86 against 951.51 nT vector,
/// 1.090° against 1.093° heading). Scored on every sample, its two corrections and two heading
/// errors were a third of the pass's time.
pub const BASELINE_SAMPLES: usize = 100_000;

/// The half-width of the histogram's bins, nT: four times the larger of the per-axis error the
/// vector RMS implies (`vector_rms / √3`) and the magnitude RMS.
pub fn histogram_half_nt(vector_rms_nt: f64, magnitude_rms_nt: f64) -> f64 {
    4.0 * (vector_rms_nt / 3f64.sqrt()).max(magnitude_rms_nt)
}

/// One run of samples' share of the pass.
struct Part<'a> {
    before: MetricsAccumulator,
    after: MetricsAccumulator,
    ellipsoid: MetricsAccumulator,
    rotated: MetricsAccumulator,
    rows: RowsAcc,
    decimation: Decimation<'a, SERIES>,
    histogram: HistogramAcc,
}

/// Scores and draws one log under its bound model.
pub fn score(
    bound: &BoundModel<'_>,
    field: &ReferenceField,
    buckets: usize,
    histogram_half_nt: f64,
    extras: &Extras<'_>,
) -> Scored {
    let log = bound.log;
    let n = series::plotted_len(log);
    let buckets = buckets.max(16);
    // The calibration the vehicle flew with, for the flown series (every input) and the rows.
    let existing = extras.onboard.map(|cal| OnboardApply::new(cal, log));
    let baseline_stride = log.len().div_ceil(BASELINE_SAMPLES).max(1);
    let ranges = runs(n, buckets);
    let empty = || Part {
        before: MetricsAccumulator::default(),
        after: MetricsAccumulator::default(),
        ellipsoid: MetricsAccumulator::default(),
        rotated: MetricsAccumulator::default(),
        rows: RowsAcc::default(),
        decimation: Decimation::new(&log.time_s, n, buckets),
        histogram: HistogramAcc::new(histogram_half_nt),
    };
    let parts = crate::parallel::map(&ranges, |&(start, end)| {
        let mut p = empty();
        let mut scratch = Vec::new();
        // The next sample the baseline is scored on (the multiples of its stride).
        let mut next_baseline = start.next_multiple_of(baseline_stride);
        // The model's attitudes (interpolated at t + τ for a lagged model) a batch at a time.
        batched(
            start,
            end,
            |k| bound.attitude(k),
            |k, attitude| {
                let baseline = k == next_baseline;
                if baseline {
                    next_baseline += baseline_stride;
                }
                sample(
                    bound,
                    field,
                    extras,
                    existing.as_ref(),
                    k,
                    attitude,
                    baseline,
                    &mut p,
                    &mut scratch,
                );
            },
        );
        p
    });
    let mut parts = parts.into_iter();
    let mut all = parts.next().unwrap_or_else(empty);
    for p in parts {
        all.before.merge(&p.before);
        all.after.merge(&p.after);
        all.ellipsoid.merge(&p.ellipsoid);
        all.rotated.merge(&p.rotated);
        all.rows.merge(&p.rows);
        all.histogram.merge(&p.histogram);
        all.decimation.append(p.decimation);
    }
    let baseline = extras.baseline.map(|(_, rotation)| BaselineScores {
        ellipsoid: all.ellipsoid.finish(),
        ellipsoid_rotated: rotation.map(|_| all.rotated.finish()),
        rotation_angle_rad: rotation.as_ref().map(crate::attitude::rotation_angle_rad),
        scored_every: baseline_stride,
    });
    let rows = extras.rows.then(|| {
        all.rows
            .finish(bound.model, extras.onboard, existing.as_ref())
    });
    let series = series::assemble(
        bound,
        |k| field.at(k),
        buckets,
        all.decimation.finish(),
        all.histogram.finish(),
    );
    Scored {
        before_after: BeforeAfter {
            before: all.before.finish(),
            after: all.after.finish(),
        },
        baseline,
        rows,
        series,
    }
}

/// Runs of whole buckets (or of samples, when the series are not decimated), a few per thread,
/// over the `n` plotted samples: each run decimates on its own and the runs append in order.
fn runs(n: usize, buckets: usize) -> Vec<(usize, usize)> {
    let decimated = n > 2 * buckets;
    let runs = (crate::parallel::threads() * 4).min(buckets);
    (0..runs)
        .map(|r| {
            if decimated {
                (
                    Decimation::<SERIES>::bucket_start(n, buckets, r * buckets / runs),
                    Decimation::<SERIES>::bucket_start(n, buckets, (r + 1) * buckets / runs),
                )
            } else {
                (r * n / runs, (r + 1) * n / runs)
            }
        })
        .filter(|(a, b)| a < b)
        .collect()
}

/// The series of a calibration `correct(k, raw)` on a log (the loadable file as the firmware
/// emulation applies it), decimated over the same samples and buckets as [`score`]'s, so that
/// [`Series::set_loadable`] puts them on the same time axis: body x, y, z, the magnitude error
/// and the heading error, each against the log's attitude at the time stamp and the unrotated
/// reference, as the firmware uses them.
pub fn calibration_series(
    log: &crate::log::Log,
    field: &ReferenceField,
    buckets: usize,
    correct: &(dyn Fn(usize, &Vector3<f64>) -> Vector3<f64> + Sync),
) -> (Vec<f64>, Vec<Vec<f64>>, bool) {
    const K: usize = series::CALIBRATION_SERIES;
    let n = series::plotted_len(log);
    let buckets = buckets.max(16);
    let parts = crate::parallel::map(&runs(n, buckets), |&(start, end)| {
        let mut d = Decimation::<K>::new(&log.time_s, n, buckets);
        for k in start..end {
            let (c, q, r) = (
                correct(k, &log.mag_body_nt[k]),
                log.q_ned_from_body[k],
                field.at(k),
            );
            let rot = q.to_rotation_matrix().into_inner();
            let (b, down) = body_frame(&rot, &r);
            let heading = heading_error_rad(&c, &b, &down).map(f64::to_degrees);
            d.push(
                k,
                [
                    c.x,
                    c.y,
                    c.z,
                    c.norm() - r.norm(),
                    heading.unwrap_or(f64::NAN),
                ],
            );
        }
        d
    });
    let mut parts = parts.into_iter();
    let Some(mut all) = parts.next() else {
        return Decimation::<K>::new(&log.time_s, n, buckets).finish();
    };
    for p in parts {
        all.append(p);
    }
    all.finish()
}

/// Everything about sample `k` (the baseline only when `baseline` is set). The raw and the
/// compensated errors are computed once and feed the metrics, the calibration rows, the series
/// and the histogram. Each attitude becomes one
/// rotation matrix: it takes the reference into the body frame (`Rᵀ r`), gives the down axis in
/// the body frame (its third row) and turns every body-frame error into NED (`R e`), and a model
/// without lag or reference rotation reuses the raw attitude's.
#[inline]
fn sample(
    bound: &BoundModel<'_>,
    field: &ReferenceField,
    extras: &Extras<'_>,
    existing: Option<&OnboardApply<'_>>,
    k: usize,
    attitude: Option<UnitQuaternion<f64>>,
    baseline: bool,
    p: &mut Part<'_>,
    scratch: &mut Vec<f64>,
) {
    let log = bound.log;
    let h = log.mag_body_nt[k];
    let q = log.q_ned_from_body[k];
    let r = field.at(k);
    let f = r.norm();
    let rot = q.to_rotation_matrix().into_inner();
    let (b_raw, down_raw) = body_frame(&rot, &r);
    let raw = KnownSample {
        v_body: &h,
        q: &q,
        r_ned: &r,
        e_body: h - b_raw,
        df: h.norm() - f,
        heading_rad: heading_error_rad(&h, &b_raw, &down_raw),
    };
    let comp = compensated_sample_at(bound, k, attitude, &r, scratch);
    let model = comp.as_ref().map(|(c, q_lag, r_used)| {
        let same = q_lag.coords == q.coords && *r_used == r;
        let (rot_lag, b, down) = if same {
            (rot, b_raw, down_raw)
        } else {
            let rot_lag = q_lag.to_rotation_matrix().into_inner();
            let (b, down) = body_frame(&rot_lag, r_used);
            (rot_lag, b, down)
        };
        (
            KnownSample {
                v_body: c,
                q: q_lag,
                r_ned: r_used,
                e_body: c - b,
                df: c.norm() - if same { f } else { r_used.norm() },
                heading_rad: heading_error_rad(c, &b, &down),
            },
            b,
            rot_lag,
        )
    });
    if let Some((m, _, rot_lag)) = &model {
        p.before
            .add_scored(&raw.e_body, &(rot * raw.e_body), raw.df, raw.heading_rad);
        p.after
            .add_scored(&m.e_body, &(rot_lag * m.e_body), m.df, m.heading_rad);
    }
    let deg = |v: Option<f64>| v.map(f64::to_degrees).unwrap_or(f64::NAN);
    let (c, b, heading_after) = match &model {
        Some((m, b, _)) => (*m.v_body, *b, m.heading_rad),
        None => (Vector3::repeat(f64::NAN), b_raw, None),
    };
    let (dc_f, e) = (c.norm() - f, c - b);
    // The flown calibration, with the log's attitude against the unrotated reference.
    let (flown, flown_df, flown_heading) = match existing {
        Some(cal) => {
            let v = cal.apply(k, &h);
            (v, v.norm() - f, heading_error_rad(&v, &b_raw, &down_raw))
        }
        None => (h, raw.df, raw.heading_rad),
    };
    p.decimation.push(
        k,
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
            raw.df,
            dc_f,
            deg(raw.heading_rad),
            deg(heading_after),
            flown.x,
            flown.y,
            flown.z,
            flown_df,
            deg(flown_heading),
        ],
    );
    if e.iter().all(|v| v.is_finite()) && dc_f.is_finite() {
        p.histogram.add([e.x, e.y, e.z, dc_f]);
    }
    if let Some((ellipsoid, rotation)) = extras.baseline.filter(|_| baseline) {
        // Scored with the log's own attitude against the raw reference, as `score_baseline`.
        let against_raw = |acc: &mut MetricsAccumulator, v: &Vector3<f64>| {
            let e = v - b_raw;
            acc.add_scored(
                &e,
                &(rot * e),
                v.norm() - f,
                heading_error_rad(v, &b_raw, &down_raw),
            );
        };
        let corrected = ellipsoid.correct(&h);
        against_raw(&mut p.ellipsoid, &corrected);
        if let Some(rot) = rotation {
            against_raw(&mut p.rotated, &(rot * corrected));
        }
    }
    if extras.rows && field.is_finite_at(k) {
        p.rows.add_known(
            log,
            k,
            &raw,
            existing.filter(|_| extras.rows),
            model.as_ref().map(|(m, _, _)| m),
        );
    }
}

/// The reference `r` (NED) in the body frame of the attitude whose body → NED matrix is `rot`,
/// and the down axis in that body frame.
#[inline]
fn body_frame(rot: &Matrix3<f64>, r: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        rot.tr_mul(r),
        Vector3::new(rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::Metrics;
    use crate::model::{Model, Rung};
    use nalgebra::UnitQuaternion;

    fn spiky_log(n: usize) -> crate::log::Log {
        crate::log::Log {
            time_s: (0..n).map(|k| k as f64 * 0.01).collect(),
            mag_body_nt: (0..n)
                .map(|k| {
                    Vector3::new(
                        (k as f64 * 0.37).sin() * 100.0,
                        0.0,
                        if k == 5_000 { 1e6 } else { 0.0 },
                    )
                })
                .collect(),
            q_ned_from_body: (0..n)
                .map(|k| UnitQuaternion::from_euler_angles(0.0, 0.0, k as f64 * 1e-3))
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn decimation_keeps_the_envelope() {
        let n = 10_000;
        let log = spiky_log(n);
        let model = Model::affine(Rung::Offsets, Matrix3::identity(), Vector3::zeros()).unwrap();
        let bound = model.bind(&log).unwrap();
        let field = ReferenceField::Constant(Vector3::new(1.0, 0.0, 0.0));
        let extras = Extras {
            baseline: None,
            rows: false,
            onboard: None,
        };
        let s = score(&bound, &field, 100, 1e3, &extras).series;
        assert!(s.decimated);
        assert_eq!(s.time_s.len(), 200);
        let max_z = s.raw_body_nt[2].iter().cloned().fold(f64::MIN, f64::max);
        assert_eq!(max_z, 1e6, "the single spike survives decimation");
        let max_x = s.raw_body_nt[0].iter().cloned().fold(f64::MIN, f64::max);
        assert!(max_x > 99.9);
        assert_eq!(s.histogram.x.iter().sum::<u32>() as usize, n);
        assert!(s.coverage.roll_deg.len() <= 100);
    }

    #[test]
    fn the_pass_matches_the_separate_scorers() {
        // The fused pass against `before_after`, `score_rows` and `score_baseline`, each its own
        // pass, on a log the model compensates only in part (a lag leaves the ends out).
        let n = 20_000;
        let log = spiky_log(n);
        let mut model = Model::affine(
            Rung::Full,
            Matrix3::new(1.02, 0.01, 0.0, -0.01, 0.98, 0.02, 0.0, 0.0, 1.01),
            Vector3::new(30.0, -20.0, 10.0),
        )
        .unwrap();
        model.time_lag_s = 0.025;
        let bound = model.bind(&log).unwrap();
        // Horizontal enough (over 1000 nT) for the rows' heading errors.
        let field = ReferenceField::Constant(Vector3::new(20_000.0, 3_000.0, 40_000.0));
        let ellipsoid = Ellipsoid {
            centre_nt: Vector3::new(1.0, 2.0, 3.0),
            soft_iron: Matrix3::identity() * 1.1,
            f_nt: 45.0,
            residual_rms_magnitude_nt: 0.0,
        };
        let rotation = Some(*nalgebra::Rotation3::from_euler_angles(0.1, 0.0, 0.2).matrix());
        let extras = Extras {
            baseline: Some((&ellipsoid, rotation)),
            rows: true,
            onboard: None,
        };
        let fused = score(&bound, &field, 300, 1e3, &extras);
        let separate = crate::compensate::before_after(&bound, |k| field.at(k));
        let close = |a: &Metrics, b: &Metrics| {
            assert_eq!(a.samples, b.samples);
            for (x, y) in [
                (a.vector_rms, b.vector_rms),
                (a.magnitude.rms, b.magnitude.rms),
                (a.heading_deg.rms, b.heading_deg.rms),
                (a.north.max, b.north.max),
            ] {
                assert!((x - y).abs() <= 1e-9 * y.abs().max(1.0), "{x} vs {y}");
            }
        };
        close(&fused.before_after.before, &separate.before);
        close(&fused.before_after.after, &separate.after);
        assert!(
            fused.before_after.after.samples < n,
            "the lag leaves samples out"
        );
        let rows = crate::firmware::score::score_rows(&log, &field, &|_| true, &model, None, None)
            .unwrap();
        for (a, b) in fused.rows.unwrap().iter().zip(rows.iter()) {
            assert_eq!((a.kind.as_str(), a.samples), (b.kind.as_str(), b.samples));
            assert!((a.vector_rms_nt - b.vector_rms_nt).abs() <= 1e-9 * b.vector_rms_nt);
            assert!(b.heading_rms_deg.is_finite());
            assert!((a.heading_rms_deg - b.heading_rms_deg).abs() <= 1e-9 * b.heading_rms_deg);
        }
        let base = crate::ellipsoid::score_baseline_with(
            &ellipsoid,
            rotation,
            &log.mag_body_nt,
            &log.q_ned_from_body,
            |k| field.at(k),
        );
        let fb = fused.baseline.unwrap();
        close(&fb.ellipsoid, &base.ellipsoid);
        close(
            fb.ellipsoid_rotated.as_ref().unwrap(),
            base.ellipsoid_rotated.as_ref().unwrap(),
        );
    }

    #[test]
    fn a_long_log_scores_its_baseline_on_an_even_subsample() {
        // Three times the subsample: every third sample, against every sample's scores. The
        // tolerance: the simulated errors vary smoothly along the trajectory, so every third
        // sample gives the same RMS to well under 1 %; a stride that skipped whole stretches of
        // the log (or scored the first third only) would not.
        let n = 3 * BASELINE_SAMPLES;
        let s = crate::simulate::Scenario {
            samples: n,
            ..Default::default()
        };
        let sim = crate::simulate::simulate(&s);
        let log = &sim.log;
        let f = s.reference_ned_nt.norm();
        let ellipsoid = crate::ellipsoid::fit_ellipsoid(&log.mag_body_nt[..20_000], f).unwrap();
        let rotation = crate::ellipsoid::procrustes_rotation(
            &ellipsoid,
            &log.mag_body_nt,
            &log.q_ned_from_body,
            |_| s.reference_ned_nt,
        );
        let model = Model::affine(Rung::Full, Matrix3::identity(), Vector3::zeros()).unwrap();
        let bound = model.bind(log).unwrap();
        let field = ReferenceField::Constant(s.reference_ned_nt);
        let extras = Extras {
            baseline: Some((&ellipsoid, rotation)),
            rows: false,
            onboard: None,
        };
        let fused = score(&bound, &field, 300, 1e3, &extras).baseline.unwrap();
        let every = crate::ellipsoid::score_baseline_with(
            &ellipsoid,
            rotation,
            &log.mag_body_nt,
            &log.q_ned_from_body,
            |_| s.reference_ned_nt,
        );
        for (sub, all) in [
            (&fused.ellipsoid, &every.ellipsoid),
            (
                fused.ellipsoid_rotated.as_ref().unwrap(),
                every.ellipsoid_rotated.as_ref().unwrap(),
            ),
        ] {
            assert_eq!(sub.samples, BASELINE_SAMPLES);
            assert_eq!(all.samples, n);
            for (x, y) in [
                (sub.vector_rms, all.vector_rms),
                (sub.magnitude.rms, all.magnitude.rms),
                (sub.heading_deg.rms, all.heading_deg.rms),
            ] {
                assert!((x - y).abs() < 0.01 * y, "{x} against {y} on every sample");
            }
        }
        assert_eq!(fused.rotation_angle_rad, every.rotation_angle_rad);
        assert_eq!((fused.scored_every, every.scored_every), (3, 1));
    }

    #[test]
    fn flown_and_loadable_series_share_the_time_axis() {
        // Without firmware, flown is the raw field and loadable the model's compensated field;
        // a calibration pass over the same buckets lands on the same time axis, and the raw
        // field passed through it is the raw series again, extremes and all.
        let n = 10_000;
        let log = spiky_log(n);
        let model = Model::affine(
            Rung::Full,
            Matrix3::new(1.02, 0.01, 0.0, -0.01, 0.98, 0.02, 0.0, 0.0, 1.01),
            Vector3::new(30.0, -20.0, 10.0),
        )
        .unwrap();
        let bound = model.bind(&log).unwrap();
        let field = ReferenceField::Constant(Vector3::new(20_000.0, 3_000.0, 40_000.0));
        let extras = Extras {
            baseline: None,
            rows: false,
            onboard: None,
        };
        let mut s = score(&bound, &field, 100, 1e3, &extras).series;
        assert!(s.decimated);
        assert_eq!(s.flown_body_nt, s.raw_body_nt);
        assert_eq!(s.magnitude_error_flown_nt, s.magnitude_error_before_nt);
        assert_eq!(s.loadable_body_nt.as_ref(), Some(&s.compensated_body_nt));
        let d = calibration_series(&log, &field, 100, &|_, raw| *raw);
        assert_eq!(d.0, s.time_s);
        s.set_loadable(d);
        assert_eq!(s.loadable_body_nt.as_ref(), Some(&s.raw_body_nt));
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() < 1e-9 || (x.is_nan() && y.is_nan()))
        };
        assert!(same(
            s.magnitude_error_loadable_nt.as_ref().unwrap(),
            &s.magnitude_error_before_nt
        ));
        assert!(same(
            s.heading_error_loadable_deg.as_ref().unwrap(),
            &s.heading_error_before_deg
        ));
    }

    #[test]
    fn parallel_runs_decimate_like_one() {
        let n = 7_919;
        let time: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let value = |k: usize| [((k * 7919) % 1013) as f64, -(k as f64)];
        let (t1, c1, d1) = series::decimate(&time, n, 97, value);
        let mut whole = Decimation::<2>::new(&time, n, 97);
        let cuts = [0usize, 10, 11, 50, 97];
        let mut first = true;
        for w in cuts.windows(2) {
            let (a, b) = (
                Decimation::<2>::bucket_start(n, 97, w[0]),
                Decimation::<2>::bucket_start(n, 97, w[1]),
            );
            let mut part = Decimation::<2>::new(&time, n, 97);
            for k in a..b {
                part.push(k, value(k));
            }
            if first {
                whole = part;
                first = false;
            } else {
                whole.append(part);
            }
        }
        let (t2, c2, d2) = whole.finish();
        assert!(d1 && d2);
        assert_eq!(t1, t2);
        assert_eq!(c1, c2);
    }
}
