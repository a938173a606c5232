//! Time alignment: attitude, position and regressors onto the magnetometer time stamps.
//!
//! Conventions: all series are `(time_s, value)` pairs on the log's own clock, sorted in time.
//! Interpolation is linear for scalars and vectors, spherical-linear (slerp) for quaternions,
//! and linear on unwrapped angles for headings. A magnetometer sample is kept only when it lies
//! between two samples of the interpolated series that are at most `max_gap_s` apart, so a gap
//! in attitude is cut, never bridged; samples before the first or after the last sample of the
//! series are dropped too (no extrapolation). A sample that coincides with a series sample (to
//! 1 µs) uses it directly.

use nalgebra::UnitQuaternion;

use super::Log;
use crate::error::{Error, ErrorKind, Result, Warning};

pub use crate::attitude::median_interval;

/// The rate in Hz of a sorted series from its median interval.
pub fn rate_hz(times: &[f64]) -> Option<f64> {
    let dt = median_interval(times);
    (dt.is_finite() && dt > 0.0).then(|| 1.0 / dt)
}

/// Where each target time falls in a sorted series: `(i, fraction)` with the value between
/// samples `i` and `i + 1`, or `None` outside it or across a gap longer than `max_gap_s`.
pub fn brackets(times: &[f64], at: &[f64], max_gap_s: f64) -> Vec<Option<(usize, f64)>> {
    const EPS: f64 = 1e-6;
    let n = times.len();
    let mut out = Vec::with_capacity(at.len());
    let mut i = 0usize;
    for &t in at {
        if n == 0 || !t.is_finite() {
            out.push(None);
            continue;
        }
        // `at` is sorted, so the bracket moves forward; restart when it is not.
        if i > 0 && times[i] > t {
            i = match times.binary_search_by(|x| x.total_cmp(&t)) {
                Ok(k) | Err(k) => k.saturating_sub(1),
            };
        }
        while i + 1 < n && times[i + 1] <= t {
            i += 1;
        }
        if (t - times[i]).abs() <= EPS {
            out.push(Some((i, 0.0)));
        } else if i + 1 < n && times[i] <= t && t <= times[i + 1] {
            let span = times[i + 1] - times[i];
            if span > max_gap_s || span <= 0.0 {
                out.push(None);
            } else {
                out.push(Some((i, (t - times[i]) / span)));
            }
        } else if i + 1 < n && (times[i + 1] - t).abs() <= EPS {
            out.push(Some((i + 1, 0.0)));
        } else {
            out.push(None);
        }
    }
    out
}

/// Slerp of a quaternion series onto target times.
pub fn interp_quat(
    times: &[f64],
    values: &[UnitQuaternion<f64>],
    at: &[f64],
    max_gap_s: f64,
) -> Vec<Option<UnitQuaternion<f64>>> {
    brackets(times, at, max_gap_s)
        .into_iter()
        .map(|b| {
            let (i, f) = b?;
            if f == 0.0 {
                return values.get(i).copied();
            }
            let a = values.get(i)?;
            let b = values.get(i + 1)?;
            Some(crate::attitude::slerp(a, b, f))
        })
        .collect()
}

/// Linear interpolation of a scalar series onto target times.
pub fn interp_scalar(
    times: &[f64],
    values: &[f64],
    at: &[f64],
    max_gap_s: f64,
) -> Vec<Option<f64>> {
    brackets(times, at, max_gap_s)
        .into_iter()
        .map(|b| {
            let (i, f) = b?;
            let a = *values.get(i)?;
            if f == 0.0 {
                return Some(a);
            }
            let b = *values.get(i + 1)?;
            Some(a + (b - a) * f)
        })
        .collect()
}

/// Unwrap an angle series (radians) so consecutive values differ by less than π.
pub fn unwrap_rad(values: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut offset = 0.0;
    let mut prev: Option<f64> = None;
    for &v in values {
        if let Some(p) = prev {
            let d = v - p;
            if d > std::f64::consts::PI {
                offset -= std::f64::consts::TAU
                    * ((d + std::f64::consts::PI) / std::f64::consts::TAU).floor();
            } else if d < -std::f64::consts::PI {
                offset += std::f64::consts::TAU
                    * ((-d + std::f64::consts::PI) / std::f64::consts::TAU).floor();
            }
        }
        prev = Some(v);
        out.push(v + offset);
    }
    out
}

/// Interpolate angles (radians) on the unwrapped series.
pub fn interp_angle(
    times: &[f64],
    values_rad: &[f64],
    at: &[f64],
    max_gap_s: f64,
) -> Vec<Option<f64>> {
    let u = unwrap_rad(values_rad);
    interp_scalar(times, &u, at, max_gap_s)
}

/// Keep only the samples with `keep[i]`, in every per-sample vector of the log.
pub fn retain(log: &mut Log, keep: &[bool]) {
    let kept: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
    select(log, keep.len(), &kept);
}

/// Reorder every per-sample vector by `order`.
fn permute(log: &mut Log, order: &[usize]) {
    select(log, order.len(), order);
}

/// Replaces every per-sample vector of length `n` by its entries at `indices`, in that order;
/// vectors of another length are left alone.
fn select(log: &mut Log, n: usize, indices: &[usize]) {
    fn pick<T: Clone>(v: &mut Vec<T>, n: usize, indices: &[usize]) {
        if v.len() == n {
            *v = indices.iter().map(|&i| v[i].clone()).collect();
        }
    }
    pick(&mut log.time_s, n, indices);
    pick(&mut log.mag_body_nt, n, indices);
    pick(&mut log.q_ned_from_body, n, indices);
    if let Some(v) = log.reference_ned_nt.as_mut() {
        pick(v, n, indices);
    }
    if let Some(v) = log.position.as_mut() {
        pick(v, n, indices);
    }
    if let Some(v) = log.utc_unix_s.as_mut() {
        pick(v, n, indices);
    }
    if let Some(v) = log.source_rows.as_mut() {
        pick(v, n, indices);
    }
    for r in log.regressors.iter_mut() {
        pick(&mut r.values, n, indices);
    }
}

/// Make the time stamps non-decreasing: warn where time goes backwards (and sort stably), and
/// say how many time stamps repeat.
pub fn order_in_time(log: &mut Log, warnings: &mut Vec<Warning>, _what: &str) {
    let t = &log.time_s;
    let mut backwards = 0usize;
    let mut first_back: Option<usize> = None;
    let mut duplicates = 0usize;
    for i in 1..t.len() {
        if t[i] < t[i - 1] {
            backwards += 1;
            first_back.get_or_insert(i);
        } else if t[i] == t[i - 1] {
            duplicates += 1;
        }
    }
    let where_ = |i: usize| match &log.source_rows {
        Some(rows) => format!("line {}", rows.get(i).map(|r| r + 1).unwrap_or(0)),
        None => format!(
            "sample {i} (t = {:.6} s)",
            log.time_s.get(i).copied().unwrap_or(f64::NAN)
        ),
    };
    if let Some(i) = first_back {
        warnings.push(
            Warning::caution(
                "time_backwards",
                format!(
                "time goes backwards {backwards} time(s) (first here: {:.6} s after {:.6} s); the \
                 samples were sorted by time",
                log.time_s[i],
                log.time_s[i - 1]
            ),
            )
            .at(where_(i))
            .with("backwards", backwards),
        );
        let mut order: Vec<usize> = (0..log.time_s.len()).collect();
        order.sort_by(|&a, &b| log.time_s[a].total_cmp(&log.time_s[b]));
        permute(log, &order);
    }
    if duplicates > 0 {
        warnings.push(
            Warning::info(
                "duplicate_times",
                format!(
            "{duplicates} samples repeat the time stamp of the sample before; they are kept (the \
             fit does not need distinct times)"
        ),
            )
            .with("duplicates", duplicates),
        );
    }
}

/// Keep only samples inside `[t0, t1]`; an empty result is an error naming the span there is.
pub fn apply_window(
    log: &mut Log,
    window: Option<[f64; 2]>,
    warnings: &mut Vec<Warning>,
) -> Result<()> {
    let Some([t0, t1]) = window else {
        return Ok(());
    };
    if !(t0 <= t1) {
        return Err(Error::invalid(format!(
            "the time window [{t0}, {t1}] is empty or not a number; give --window T0,T1 with T0 ≤ T1 \
             in seconds"
        )));
    }
    let before = log.len();
    let span = (
        log.time_s.first().copied().unwrap_or(f64::NAN),
        log.time_s.last().copied().unwrap_or(f64::NAN),
    );
    let keep: Vec<bool> = log.time_s.iter().map(|t| *t >= t0 && *t <= t1).collect();
    retain(log, &keep);
    if log.is_empty() {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "no sample lies in the time window [{t0}, {t1}] s; the log spans {:.3} to {:.3} s",
                span.0, span.1
            ),
        ));
    }
    log.provenance.push(format!(
        "time window [{t0}, {t1}] s kept {} of {before} samples",
        log.len()
    ));
    if log.len() < before / 100 {
        warnings.push(
            Warning::info(
                "window_keeps_few",
                format!(
                    "the time window keeps only {} of {before} samples",
                    log.len()
                ),
            )
            .with("kept", log.len())
            .with("samples", before),
        );
    }
    Ok(())
}

/// Keep the samples that lie in any `include` range (every sample when no range includes) and in
/// no excluded range; ends are included. An empty or non-numeric range, or nothing left, is an
/// error that says which range and what span the log has.
pub fn apply_ranges(
    log: &mut Log,
    ranges: &[super::TimeRange],
    warnings: &mut Vec<Warning>,
) -> Result<()> {
    if ranges.is_empty() {
        return Ok(());
    }
    for (i, r) in ranges.iter().enumerate() {
        if !(r.start_s <= r.end_s) {
            return Err(Error::invalid(format!(
                "range {} [{}, {}] s is empty or not a number: its start must not come after its end",
                i + 1,
                r.start_s,
                r.end_s
            )));
        }
    }
    let before = log.len();
    let span = (
        log.time_s.first().copied().unwrap_or(f64::NAN),
        log.time_s.last().copied().unwrap_or(f64::NAN),
    );
    let any_include = ranges.iter().any(|r| r.include);
    let inside = |t: f64, r: &super::TimeRange| t >= r.start_s && t <= r.end_s;
    let keep: Vec<bool> = log
        .time_s
        .iter()
        .map(|&t| {
            let included = !any_include || ranges.iter().any(|r| r.include && inside(t, r));
            included && !ranges.iter().any(|r| !r.include && inside(t, r))
        })
        .collect();
    retain(log, &keep);
    if log.is_empty() {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "no sample lies in the chosen ranges; the log spans {:.3} to {:.3} s",
                span.0, span.1
            ),
        ));
    }
    let included = ranges.iter().filter(|r| r.include).count();
    log.provenance.push(format!(
        "{included} range{} to fit and {} to leave out kept {} of {before} samples",
        if included == 1 { "" } else { "s" },
        ranges.len() - included,
        log.len()
    ));
    if log.len() < before / 100 {
        warnings.push(
            Warning::info(
                "ranges_keep_few",
                format!(
                    "the chosen ranges keep only {} of {before} samples",
                    log.len()
                ),
            )
            .with("kept", log.len())
            .with("samples", before),
        );
    }
    Ok(())
}

/// The indices of a longest strictly increasing subsequence of `times` in file order, skipping
/// non-finite times (patience sorting, O(n log n)).
///
/// A binary log's streams are written in time order, so a time stamp out of that order is a
/// damaged one (a flipped bit in `TimeUS`, a message misframed after damage). Keeping the
/// longest increasing run drops those few samples; keeping "every sample later than the last
/// kept one" would instead let one time stamp far in the future drop the rest of the stream,
/// and sorting would move the sample to a time it was not measured at.
pub fn increasing_subsequence(times: &[f64]) -> Vec<usize> {
    // The usual case, a stream already in order, in one pass.
    if times.iter().all(|t| t.is_finite()) && times.windows(2).all(|w| w[0] < w[1]) {
        return (0..times.len()).collect();
    }
    // tails[l]: the index ending the best run of length l + 1 found so far.
    let mut tails: Vec<usize> = Vec::new();
    let mut prev: Vec<Option<usize>> = vec![None; times.len()];
    for (i, &t) in times.iter().enumerate() {
        if !t.is_finite() {
            continue;
        }
        let l = match tails.last() {
            Some(&j) if times[j] < t => tails.len(),
            _ => tails.partition_point(|&j| times[j] < t),
        };
        prev[i] = l.checked_sub(1).map(|k| tails[k]);
        if l == tails.len() {
            tails.push(i);
        } else {
            tails[l] = i;
        }
    }
    let mut out = Vec::with_capacity(tails.len());
    let mut cur = tails.last().copied();
    while let Some(i) = cur {
        out.push(i);
        cur = prev[i];
    }
    out.reverse();
    out
}

/// Keeps, in each of `t` and the value vectors given to `pick`, only the entries of
/// [`increasing_subsequence`]; returns how many were dropped.
pub fn keep_time_ordered(t: &mut Vec<f64>) -> (Vec<usize>, usize) {
    let keep = increasing_subsequence(t);
    let dropped = t.len() - keep.len();
    *t = keep.iter().map(|&i| t[i]).collect();
    (keep, dropped)
}

/// The entries of `v` at `keep`, in that order.
pub fn pick<T: Clone>(v: &[T], keep: &[usize]) -> Vec<T> {
    keep.iter().map(|&i| v[i].clone()).collect()
}

/// The index of the entry of the sorted `times` nearest to `x` (the earlier one on a tie).
/// `times` must not be empty.
pub fn nearest(times: &[f64], x: f64) -> usize {
    match times.binary_search_by(|v| v.total_cmp(&x)) {
        Ok(k) => k,
        Err(0) => 0,
        Err(k) if k >= times.len() => times.len() - 1,
        Err(k) => {
            if (times[k] - x).abs() < (x - times[k - 1]).abs() {
                k
            } else {
                k - 1
            }
        }
    }
}

/// How a regressor stream is put on the magnetometer times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    /// A primary regressor (`battery_current_a`, `throttle`): samples inside a gap of the
    /// stream are dropped from the log, and the stream is left out when more than a tenth of
    /// the samples would be lost.
    CutGaps,
    /// Any other regressor: samples inside a gap carry NaN, and the log keeps them; left out
    /// when more than a tenth of the samples would be NaN.
    NanInGaps,
}

/// One regressor stream as a reader found it, on its own clock.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressorStream {
    /// The regressor's name with its unit, e.g. `bat2_current_a`, `rcou_c3_us`.
    pub name: String,
    /// Where it came from, e.g. `BAT[1].Curr`, for the provenance.
    pub source: String,
    pub t_s: Vec<f64>,
    pub values: Vec<f64>,
    pub coverage: Coverage,
}

/// Why a stream would be no use as a regressor, if it would not: fewer than two finite values,
/// constant over the log (a battery monitor reading zero throughout, an unused output: no
/// information, and a column that makes the estimator's normal matrix singular), or a
/// `throttle` outside −0.05…1.05 (a percentage or a raw value misread as a fraction).
pub fn screen(stream: &RegressorStream) -> Option<String> {
    let finite = stream.values.iter().copied().filter(|v| v.is_finite());
    let (lo, hi, n) = finite.fold(
        (f64::INFINITY, f64::NEG_INFINITY, 0usize),
        |(l, h, n), v| (l.min(v), h.max(v), n + 1),
    );
    if n < 2 {
        return Some(format!(
            "{} has fewer than two valid values, so no {} regressor",
            stream.source, stream.name
        ));
    }
    if lo == hi {
        return Some(format!(
            "{} is constant at {lo} throughout, so no {} regressor",
            stream.source, stream.name
        ));
    }
    if stream.name == "throttle" && (lo < -0.05 || hi > 1.05) {
        return Some(format!(
            "{} spans {lo}…{hi}, not a throttle of 0–1, so no throttle regressor",
            stream.source
        ));
    }
    None
}

/// Interpolates a regressor stream onto the magnetometer times and adds it to `regressors`
/// (one `Vec<f64>` at the magnetometer rate), following its [`Coverage`]; non-finite values and
/// times are left out first, then samples out of time order ([`increasing_subsequence`]).
/// Returns whether it was added; the provenance says either way.
pub fn add_regressor(
    stream: &RegressorStream,
    mag_t_s: &[f64],
    max_gap_s: Option<f64>,
    keep: &mut [bool],
    regressors: &mut Vec<super::Regressor>,
    provenance: &mut Vec<String>,
) -> bool {
    let n = stream.t_s.len().min(stream.values.len());
    let valid: Vec<usize> = (0..n)
        .filter(|&i| stream.t_s[i].is_finite() && stream.values[i].is_finite())
        .collect();
    let t_valid: Vec<f64> = valid.iter().map(|&i| stream.t_s[i]).collect();
    let idx: Vec<usize> = increasing_subsequence(&t_valid)
        .into_iter()
        .map(|k| valid[k])
        .collect();
    let t: Vec<f64> = idx.iter().map(|&i| stream.t_s[i]).collect();
    let v: Vec<f64> = idx.iter().map(|&i| stream.values[i]).collect();
    if t.len() < 2 {
        provenance.push(format!(
            "regressor {} from {}: left out (fewer than two valid samples)",
            stream.name, stream.source
        ));
        return false;
    }
    let gap = crate::attitude::max_gap_s(&t).max(max_gap_s.unwrap_or(0.0));
    let at = interp_scalar(&t, &v, mag_t_s, gap);
    let missing = at.iter().filter(|x| x.is_none()).count();
    if missing * 10 >= mag_t_s.len().max(1) {
        provenance.push(format!(
            "regressor {} from {}: left out ({missing} of {} magnetometer samples would have no value)",
            stream.name,
            stream.source,
            mag_t_s.len()
        ));
        return false;
    }
    if stream.coverage == Coverage::CutGaps {
        for (i, a) in at.iter().enumerate() {
            if a.is_none() {
                if let Some(k) = keep.get_mut(i) {
                    *k = false;
                }
            }
        }
    }
    regressors.push(super::Regressor {
        name: stream.name.clone(),
        values: at.iter().map(|x| x.unwrap_or(f64::NAN)).collect(),
    });
    provenance.push(format!(
        "regressor {} from {} ({} samples{})",
        stream.name,
        stream.source,
        t.len(),
        match (missing, stream.coverage) {
            (0, _) => String::new(),
            (m, Coverage::CutGaps) => format!("; {m} magnetometer samples in its gaps dropped"),
            (m, Coverage::NanInGaps) => format!("; NaN at {m} magnetometer samples in its gaps"),
        }
    ));
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// Ten samples at t = 0..9 s; two ranges to fit and one to leave out inside the first keep
    /// 1, 2, 4 (3 is left out) and 8, 9: ends included, exclusion winning over inclusion.
    #[test]
    fn ranges_keep_the_included_spans_without_the_excluded_ones() {
        use crate::log::TimeRange;
        let mut log = Log {
            time_s: (0..10).map(f64::from).collect(),
            mag_body_nt: vec![Vector3::zeros(); 10],
            q_ned_from_body: vec![UnitQuaternion::identity(); 10],
            ..Log::default()
        };
        let range = |start_s, end_s, include| TimeRange {
            start_s,
            end_s,
            include,
        };
        let mut warnings = Vec::new();
        apply_ranges(
            &mut log,
            &[
                range(1.0, 4.0, true),
                range(8.0, 20.0, true),
                range(2.5, 3.5, false),
            ],
            &mut warnings,
        )
        .unwrap();
        assert_eq!(log.time_s, vec![1.0, 2.0, 4.0, 8.0, 9.0]);
        assert_eq!(log.mag_body_nt.len(), 5);
        // Only excluded ranges: everything else is kept.
        apply_ranges(&mut log, &[range(0.0, 2.0, false)], &mut warnings).unwrap();
        assert_eq!(log.time_s, vec![4.0, 8.0, 9.0]);
        let e = apply_ranges(&mut log, &[range(5.0, 4.0, true)], &mut warnings).unwrap_err();
        assert!(e.message.contains("range 1 [5, 4]"), "{}", e.message);
        let e = apply_ranges(&mut log, &[range(5.0, 6.0, true)], &mut warnings).unwrap_err();
        assert!(
            e.message.contains("no sample lies in the chosen ranges"),
            "{}",
            e.message
        );
    }

    #[test]
    fn gaps_are_cut() {
        let t = [0.0, 1.0, 2.0, 10.0, 11.0];
        let v = [0.0, 1.0, 2.0, 10.0, 11.0];
        let at = [-0.5, 0.0, 0.5, 1.5, 5.0, 10.5, 11.0, 12.0];
        let r = interp_scalar(&t, &v, &at, 2.0);
        assert_eq!(
            r,
            vec![
                None,
                Some(0.0),
                Some(0.5),
                Some(1.5),
                None,
                Some(10.5),
                Some(11.0),
                None
            ]
        );
    }

    #[test]
    fn unwrap_and_slerp() {
        let d = std::f64::consts::PI / 180.0;
        let u = unwrap_rad(&[170.0 * d, -170.0 * d, -150.0 * d]);
        assert!((u[1] - 190.0 * d).abs() < 1e-12);
        let r = interp_angle(&[0.0, 1.0], &[170.0 * d, -170.0 * d], &[0.5], 2.0);
        assert!((r[0].unwrap() - 180.0 * d).abs() < 1e-12);
        // Slerp half way between yaw 170° and −170° (and through a sign flip) is yaw 180°.
        let a = UnitQuaternion::from_euler_angles(0.0, 0.0, 170.0 * d);
        let b = UnitQuaternion::new_unchecked(
            -UnitQuaternion::from_euler_angles(0.0, 0.0, -170.0 * d).into_inner(),
        );
        let q = interp_quat(&[0.0, 1.0], &[a, b], &[0.5], 2.0)[0].unwrap();
        assert!((q.euler_angles().2.abs() - 180.0 * d).abs() < 1e-9);
    }

    #[test]
    fn one_damaged_time_stamp_costs_one_sample() {
        let t = [1.0, 2.0, 3.0, 1e9, 4.0, 5.0, f64::NAN, 6.0, 2.5, 7.0];
        assert_eq!(increasing_subsequence(&t), vec![0, 1, 2, 4, 5, 7, 9]);
        assert_eq!(increasing_subsequence(&[2.0, 2.0, 1.0]).len(), 1);
        assert!(increasing_subsequence(&[]).is_empty());
    }

    #[test]
    fn regressor_coverage_cuts_or_marks_gaps() {
        let mag_t: Vec<f64> = (0..200).map(|i| i as f64 * 0.5).collect();
        // A stream with an 8.5 s gap between 9 and 17.5 s (magnetometer samples 19..=34 inside
        // it), longer than the 5 s it may bridge (ten median intervals).
        let t: Vec<f64> = (0..=18).chain(35..200).map(|i| i as f64 * 0.5).collect();
        let v: Vec<f64> = t.iter().map(|x| 2.0 * x).collect();
        for (coverage, kept) in [(Coverage::CutGaps, 184), (Coverage::NanInGaps, 200)] {
            let s = RegressorStream {
                name: "x_a".into(),
                source: "test".into(),
                t_s: t.clone(),
                values: v.clone(),
                coverage,
            };
            let mut keep = vec![true; mag_t.len()];
            let mut regs = Vec::new();
            let mut prov = Vec::new();
            assert!(add_regressor(
                &s,
                &mag_t,
                Some(1.0),
                &mut keep,
                &mut regs,
                &mut prov
            ));
            assert_eq!(keep.iter().filter(|k| **k).count(), kept, "{coverage:?}");
            let r = &regs[0].values;
            assert_eq!(r.iter().filter(|x| x.is_nan()).count(), 16);
            assert!((r[3] - 3.0).abs() < 1e-12);
            assert!(prov[0].contains("16 magnetometer samples"), "{prov:?}");
        }
        // More than a tenth missing: left out, and said so.
        let s = RegressorStream {
            name: "y".into(),
            source: "test".into(),
            t_s: vec![0.0, 1.0],
            values: vec![1.0, 2.0],
            coverage: Coverage::NanInGaps,
        };
        let mut prov = Vec::new();
        let mut regs = Vec::new();
        assert!(!add_regressor(
            &s,
            &mag_t,
            None,
            &mut vec![true; 200],
            &mut regs,
            &mut prov
        ));
        assert!(regs.is_empty() && prov[0].contains("left out"));
    }
}
