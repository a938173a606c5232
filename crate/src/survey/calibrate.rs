//! Choosing the calibration data of a survey flight (by line number or time window), fitting one
//! scalar magnetometer's Tolles–Lawson model there, applying it to the whole flight and scoring
//! it before and after.
//!
//! ## Selection
//! A sample is calibration data when its line number is one of `lines` (when given) and its time
//! lies in one of `windows_s` (when given, ends included); with neither, every sample is. The
//! selected samples whose scalar, vector and current readings are finite form contiguous
//! **segments** (a NaN in a current column cuts a segment as a NaN scalar does);
//! segments shorter than [`min_segment_len`] (too short to be filtered and trimmed) are left out
//! and counted. Each segment is filtered on its own ([`super::fit_segments`]).
//!
//! ## Figures
//! Before/after over the calibration segments ([`super::evaluate_segments`]); the box's
//! manoeuvres are found in each segment's attitude ([`super::boxes::detect`]) when the file has
//! one. Per line: the standard deviation after removing the line's mean of `x − truth`, where
//! truth is a measured total field (a compensated stinger) when one is given, else zero (the
//! signal's own spread about its line mean). With a diurnal `d`, also the spread of the
//! diurnal-corrected `x_after − d` against `truth − d` (a measured total field holds the diurnal;
//! see [`crate::pipeline::survey`]), or against zero without a truth.
//!
//! ## Conventions
//! nT, s, rad; ranges are sample indices of the whole series.

use super::boxes::{self, Manoeuvre};
use super::metrics;
use super::{evaluate_segments, fit_segments, TlMetrics, TlSettings, TollesLawson};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use nalgebra::Vector3;
use std::ops::Range;

/// Which samples calibrate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Selection {
    pub lines: Option<Vec<f64>>,
    pub windows_s: Option<Vec<[f64; 2]>>,
}

/// The shortest segment worth fitting: twice the trim (when the settings filter) plus 20
/// samples.
pub fn min_segment_len(settings: &TlSettings) -> usize {
    let filtered = matches!(settings.filter(), Ok(Some(_)));
    2 * if filtered { settings.trim } else { 0 } + 20
}

/// Two line numbers are the same line when they agree to 1e-6 (the text's decimals).
fn same_line(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// The distinct finite line numbers in order of appearance.
pub fn distinct_lines(line: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &l in line {
        if l.is_finite() && !out.iter().any(|o| same_line(*o, l)) {
            out.push(l);
        }
    }
    out
}

/// The calibration segments; `usable[k]` says whether sample `k` has finite readings.
pub fn segments(
    time_s: &[f64],
    line: Option<&[f64]>,
    selection: &Selection,
    usable: &[bool],
    min_len: usize,
) -> Result<Parsed<Vec<Range<usize>>>> {
    let n = time_s.len();
    let mut selected = vec![true; n];
    if let Some(lines) = &selection.lines {
        let Some(line) = line else {
            return Err(Error::invalid(
                "calibration lines were asked for but the file has no LINE/line column; choose \
                 time windows instead (--tl-window T0,T1)",
            ));
        };
        let present = distinct_lines(line);
        for l in lines {
            if !present.iter().any(|p| same_line(*p, *l)) {
                return Err(Error::invalid(format!(
                    "calibration line {l} is not in the file; its lines are {}",
                    present
                        .iter()
                        .map(|p| p.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
        for (s, l) in selected.iter_mut().zip(line) {
            *s &= lines.iter().any(|w| same_line(*w, *l));
        }
    }
    if let Some(windows) = &selection.windows_s {
        let span = (
            time_s.first().copied().unwrap_or(f64::NAN),
            time_s.last().copied().unwrap_or(f64::NAN),
        );
        for w in windows {
            if !(w[0] < w[1]) || !time_s.iter().any(|t| *t >= w[0] && *t <= w[1]) {
                return Err(Error::invalid(format!(
                    "the calibration window {}..{} s holds no sample (the file spans {}..{} s); \
                     give T0,T1 with T0 < T1 on the file's clock",
                    w[0], w[1], span.0, span.1
                )));
            }
        }
        for (s, t) in selected.iter_mut().zip(time_s) {
            *s &= windows.iter().any(|w| *t >= w[0] && *t <= w[1]);
        }
    }
    let mut out = Vec::new();
    let (mut short, mut short_samples, mut longest) = (0, 0, 0);
    let mut start = None;
    for k in 0..=n {
        let on = k < n && selected[k] && usable.get(k).copied().unwrap_or(false);
        match (on, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                if k - s >= min_len {
                    out.push(s..k);
                } else {
                    short += 1;
                    short_samples += k - s;
                    longest = longest.max(k - s);
                }
                start = None;
            }
            _ => {}
        }
    }
    if out.is_empty() {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "the calibration data hold no run of at least {min_len} consecutive samples with \
                 finite scalar, vector and current readings ({short} shorter runs, the longest \
                 {longest} samples); choose other lines or windows, or lower --tl-trim"
            ),
        ));
    }
    let mut warnings = Vec::new();
    if short > 0 {
        warnings.push(
            Warning::info(
                "tl_short_segments_skipped",
                format!(
                    "{short} calibration runs shorter than {min_len} samples ({short_samples} \
                     samples) were left out of the Tolles–Lawson fit"
                ),
            )
            .with("runs", short)
            .with("samples", short_samples),
        );
    }
    Ok(Parsed {
        value: out,
        warnings,
    })
}

/// One line's spread before and after.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFigures {
    pub line: f64,
    pub samples: usize,
    pub std_before_nt: f64,
    pub std_after_nt: f64,
    /// The diurnal-corrected compensated reading's spread (see the module docs); `None` without
    /// a diurnal.
    pub std_after_dc_nt: Option<f64>,
}

/// Everything one scalar magnetometer's calibration produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorCalibration {
    pub model: TollesLawson,
    pub segments: Vec<Range<usize>>,
    /// Manoeuvres with sample indices of the whole series.
    pub manoeuvres: Vec<Manoeuvre>,
    pub metrics: TlMetrics,
    pub per_line: Vec<LineFigures>,
    /// `y − A c` for every sample (NaN where the inputs are not finite).
    pub compensated_nt: Vec<f64>,
}

/// The inputs of one sensor's calibration, aligned sample by sample.
pub struct SensorData<'a> {
    pub time_s: &'a [f64],
    pub b_body_nt: &'a [Vector3<f64>],
    pub scalar_nt: &'a [f64],
    pub line: Option<&'a [f64]>,
    /// Roll, pitch, yaw (rad) per sample, NaN where unknown; `None`: no attitude.
    pub attitude_rad: Option<[&'a [f64]; 3]>,
    /// The truth of the per-line figures (a measured total field), when there is one.
    pub truth_nt: Option<&'a [f64]>,
    /// The columns of the model's `current:NAME` terms, in their order, in their own unit.
    pub currents: &'a [&'a [f64]],
    /// The diurnal (base-station variation, subtracted to correct), when the file has one.
    pub diurnal_nt: Option<&'a [f64]>,
}

/// `y − A c` for every sample, NaN where the inputs (vector, scalar or a current) are not
/// finite; `currents` as in [`SensorData::currents`].
pub fn compensate_all(
    model: &TollesLawson,
    b_body_nt: &[Vector3<f64>],
    scalar_nt: &[f64],
    currents: &[&[f64]],
) -> Vec<f64> {
    let mut out = vec![f64::NAN; scalar_nt.len()];
    for run in finite_runs(b_body_nt, scalar_nt, currents) {
        let cur: Vec<&[f64]> = currents.iter().map(|c| &c[run.clone()]).collect();
        if let Ok(c) = model.compensate(&b_body_nt[run.clone()], &scalar_nt[run.clone()], &cur) {
            out[run].copy_from_slice(&c);
        }
    }
    out
}

/// Whether sample `k` has a finite scalar, a finite non-zero vector and finite currents (a
/// current column shorter than the scalar leaves its missing samples unusable).
fn usable(b_body_nt: &[Vector3<f64>], scalar_nt: &[f64], currents: &[&[f64]], k: usize) -> bool {
    let b = &b_body_nt[k];
    scalar_nt[k].is_finite()
        && b.iter().all(|v| v.is_finite())
        && b.norm() > 0.0
        && currents
            .iter()
            .all(|c| c.get(k).is_some_and(|v| v.is_finite()))
}

/// Runs of samples with finite readings (each compensated on its own: the eddy terms'
/// differences must not reach across a gap).
fn finite_runs(
    b_body_nt: &[Vector3<f64>],
    scalar_nt: &[f64],
    currents: &[&[f64]],
) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    let n = scalar_nt.len().min(b_body_nt.len());
    for k in 0..=n {
        let on = k < n && usable(b_body_nt, scalar_nt, currents, k);
        match (on, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Fits, applies and scores one scalar magnetometer.
pub fn calibrate(
    data: &SensorData<'_>,
    selection: &Selection,
    settings: &TlSettings,
) -> Result<Parsed<SensorCalibration>> {
    let n = data.scalar_nt.len().min(data.b_body_nt.len());
    let ok: Vec<bool> = (0..n)
        .map(|k| usable(data.b_body_nt, data.scalar_nt, data.currents, k))
        .collect();
    let Parsed {
        value: segs,
        mut warnings,
    } = segments(
        data.time_s,
        data.line,
        selection,
        &ok,
        min_segment_len(settings),
    )?;
    let fitted = fit_segments(
        data.b_body_nt,
        data.scalar_nt,
        data.currents,
        &segs,
        settings,
    )?;
    warnings.extend(fitted.warnings);
    let model = fitted.value;
    let compensated_nt = compensate_all(&model, data.b_body_nt, data.scalar_nt, data.currents);
    let mut manoeuvres = Vec::new();
    let mut local = Vec::new();
    for seg in &segs {
        let found = match data.attitude_rad {
            Some([r, p, y]) => boxes::detect(
                &r[seg.clone()],
                &p[seg.clone()],
                &y[seg.clone()],
                settings.rate_hz,
            ),
            None => boxes::BoxSurvey::default(),
        };
        local.push(found.ranges());
        manoeuvres.extend(found.manoeuvres.into_iter().map(|m| Manoeuvre {
            start: m.start + seg.start,
            end: m.end + seg.start,
            ..m
        }));
    }
    let metrics = evaluate_segments(&model, data.scalar_nt, &compensated_nt, &segs, &local)?;
    let per_line = match data.line {
        Some(line) => per_line(&data, &compensated_nt, line),
        None => Vec::new(),
    };
    Ok(Parsed {
        value: SensorCalibration {
            model,
            segments: segs,
            manoeuvres,
            metrics,
            per_line,
            compensated_nt,
        },
        warnings,
    })
}

/// Per line, the spread of raw and compensated readings about the line mean (against the
/// truth), and of the diurnal-corrected compensated reading when there is a diurnal.
fn per_line(data: &SensorData<'_>, after: &[f64], line: &[f64]) -> Vec<LineFigures> {
    let before = data.scalar_nt;
    let zero = vec![0.0; before.len()];
    let truth = data.truth_nt.unwrap_or(&zero);
    // Only samples where every figure is finite, so they all cover the same samples.
    let diurnal = data.diurnal_nt.unwrap_or(&zero);
    let keep: Vec<usize> = (0..before.len())
        .filter(|&k| {
            (before[k] - truth[k]).is_finite()
                && (after[k] - truth[k]).is_finite()
                && diurnal[k].is_finite()
        })
        .collect();
    let pick = |x: &dyn Fn(usize) -> f64| keep.iter().map(|&k| x(k)).collect::<Vec<f64>>();
    let (t, l) = (pick(&|k| truth[k]), pick(&|k| line[k]));
    let b = metrics::per_line_std(&pick(&|k| before[k]), &t, &l);
    let a = metrics::per_line_std(&pick(&|k| after[k]), &t, &l);
    let dc = data.diurnal_nt.map(|d| {
        let truth_dc = match data.truth_nt {
            Some(truth) => pick(&|k| truth[k] - d[k]),
            None => vec![0.0; keep.len()],
        };
        metrics::per_line_std(&pick(&|k| after[k] - d[k]), &truth_dc, &l)
    });
    b.into_iter()
        .zip(a)
        .enumerate()
        .map(|(i, (b, a))| LineFigures {
            line: b.line,
            samples: b.samples,
            std_before_nt: b.std_nt,
            std_after_nt: a.std_nt,
            std_after_dc_nt: dc.as_ref().map(|dc| dc[i].std_nt),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_windows_select_runs_and_bad_choices_say_why() {
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.1).collect();
        let line: Vec<f64> = (0..200)
            .map(|k| if k < 120 { 1.01 } else { 2.01 })
            .collect();
        let mut ok = vec![true; 200];
        ok[50] = false;
        let sel = Selection {
            lines: Some(vec![1.01]),
            windows_s: None,
        };
        let s = segments(&t, Some(&line), &sel, &ok, 30).unwrap().value;
        assert_eq!(s, vec![0..50, 51..120]);
        let sel = Selection {
            lines: Some(vec![1.01]),
            windows_s: Some(vec![[6.0, 11.0]]),
        };
        let s = segments(&t, Some(&line), &sel, &ok, 30).unwrap().value;
        assert_eq!(s, vec![60..111]);
        let e = segments(
            &t,
            Some(&line),
            &Selection {
                lines: Some(vec![3.01]),
                windows_s: None,
            },
            &ok,
            30,
        )
        .unwrap_err();
        assert!(
            e.message.contains("3.01") && e.message.contains("1.01, 2.01"),
            "{}",
            e.message
        );
        let e = segments(
            &t,
            None,
            &Selection {
                lines: None,
                windows_s: Some(vec![[50.0, 60.0]]),
            },
            &ok,
            30,
        )
        .unwrap_err();
        assert!(e.message.contains("holds no sample"), "{}", e.message);
    }
}
