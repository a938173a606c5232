//! IGRF-14 along a survey track: one NED field vector per sample, fast.
//!
//! Two savings, both with a stated error:
//!
//! 1. **One coefficient set per five-year piece, exactly.** The coefficients are linear in time
//!    within each piece of the table ([`super::coefficients::Segment`]), so a single prepared
//!    [`IgrfEpoch`] serves every sample of that piece with the sample's own date; no per-day
//!    snapshot and no time error.
//! 2. **Reuse between nearby samples (optional, on by default), with a bound.** The model is
//!    evaluated exactly at the ends of a run of samples `i..=j`; for the samples between, the
//!    field is interpolated linearly *in Earth-centred Cartesian axes* along the sample index and
//!    rotated into each sample's own NED frame (so the rotation of the local frame along the track
//!    is exact). Write `s = (k − i)/(j − i)`, `q(s)` the straight chord between the end positions
//!    and `t(s)` the straight line between the end dates. Then for every sample `k`
//!
//!    ```text
//!    |B(p_k, t_k) − lerp| ≤ C1 · |p_k − q(s)| + C_sv · |t_k − t(s)| + (L²/8) · C2 (+ a mixed term)
//!    ```
//!
//!    with `L = |p_j − p_i|`, `C1` a bound on the spatial gradient of the field (operator norm,
//!    nT/m), `C2` a bound on its second derivative along any direction (nT/m²), `C_sv` a bound on
//!    its secular variation (nT/yr), and the mixed term `L·Δt·|∇Ḃ|/4` made negligible by limiting
//!    a run to one day. [`reuse_limits`] splits the tolerance: 45 % to the chord length, 35 % to
//!    the positions' distance from the chord, 10 % to the dates' distance from their line, 10 %
//!    spare. A run that fails any limit is halved (the middle sample evaluated exactly) until it
//!    passes or has no samples between its ends. The bounds hold for radii above
//!    [`REUSE_MIN_RADIUS_M`] (about 70 km below the surface at the equator); deeper samples are
//!    always evaluated exactly. The constants are the maxima found on a 3° global grid at radii
//!    6300 km and 6356 km for dates 1900–2035 (`C1` 0.037 nT/m, `C2` 2.7e-8 nT/m², `C_sv` 325
//!    nT/yr, the last in the 1940s) times a safety factor of about two; `tests/igrf.rs` re-checks
//!    them on random points and measures the end-to-end error on several tracks. For the default
//!    0.01 nT the limits are a 775 m chord, 5 cm off the chord and 48 s off the time line.

use super::{check_date, check_position, Ecef, IgrfEpoch, MODEL_NAME};
use crate::error::{Error, Parsed, Result, Warning};
use crate::geodetic::Geodetic;
use nalgebra::Vector3;

/// A bound on the operator norm of the field's spatial gradient `∂B_i/∂x_j`, nT/m, for radii
/// above [`REUSE_MIN_RADIUS_M`] and any date 1900–2035.
pub const GRADIENT_BOUND_NT_PER_M: f64 = 0.07;

/// A bound on `|d²B/du²|` along any unit direction `u`, nT/m², same domain.
pub const CURVATURE_BOUND_NT_PER_M2: f64 = 6.0e-8;

/// A bound on the magnitude of the secular variation, nT/yr, same domain.
pub const SV_BOUND_NT_PER_YEAR: f64 = 650.0;

/// Below this geocentric radius every sample is evaluated exactly.
pub const REUSE_MIN_RADIUS_M: f64 = 6_300_000.0;

/// The longest time a reuse run may span, seconds.
pub const REUSE_MAX_SPAN_S: f64 = 86_400.0;

/// The default largest error reuse may add, nT.
pub const DEFAULT_REUSE_TOLERANCE_NT: f64 = 0.01;

/// How the track is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackOptions {
    /// The largest error reuse between nearby samples may add, nT; `None` evaluates the model at
    /// every sample.
    pub reuse_tolerance_nt: Option<f64>,
}

impl Default for TrackOptions {
    fn default() -> Self {
        TrackOptions {
            reuse_tolerance_nt: Some(DEFAULT_REUSE_TOLERANCE_NT),
        }
    }
}

/// The limits a run must meet for reuse, derived from a tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReuseLimits {
    /// Longest chord between the ends of a run, metres.
    pub chord_m: f64,
    /// Largest distance of a sample from the chord, metres.
    pub off_chord_m: f64,
    /// Largest distance of a sample's date from the straight line between the end dates, years.
    pub off_line_years: f64,
}

/// The reuse limits that keep the added error at or below `tolerance_nt` (see the module docs).
pub fn reuse_limits(tolerance_nt: f64) -> ReuseLimits {
    ReuseLimits {
        chord_m: (8.0 * 0.45 * tolerance_nt / CURVATURE_BOUND_NT_PER_M2).sqrt(),
        off_chord_m: 0.35 * tolerance_nt / GRADIENT_BOUND_NT_PER_M,
        off_line_years: 0.10 * tolerance_nt / SV_BOUND_NT_PER_YEAR,
    }
}

/// The IGRF-14 field, NED, nT, at each `(position, decimal year)` of a track, with the default
/// options (reuse with an added error of at most 0.01 nT).
///
/// Every sample must have a valid position and a date in 1900.0–2035.0; the error names the first
/// sample that does not (the reference resolver splits a log into valid runs first). One warning
/// is returned when any date lies past 2030.0.
pub fn b_ned_track(
    positions: &[Geodetic],
    decimal_years: &[f64],
) -> Result<Parsed<Vec<Vector3<f64>>>> {
    b_ned_track_with(positions, decimal_years, TrackOptions::default())
}

/// [`b_ned_track`] with explicit options.
pub fn b_ned_track_with(
    positions: &[Geodetic],
    decimal_years: &[f64],
    options: TrackOptions,
) -> Result<Parsed<Vec<Vector3<f64>>>> {
    let n = positions.len();
    if decimal_years.len() != n {
        return Err(Error::invalid(format!(
            "the track has {n} positions but {} dates; give one date per position",
            decimal_years.len()
        )));
    }
    let mut warnings: Vec<Warning> = Vec::new();
    for k in 0..n {
        check_position(&positions[k])
            .map_err(|e| Error::new(e.kind, format!("sample {k}: {}", e.message)))?;
        let w = check_date(decimal_years[k])
            .map_err(|e| Error::new(e.kind, format!("sample {k}: {}", e.message)))?;
        if warnings.is_empty() {
            if let Some(first) = w.into_iter().next() {
                let message = format!("{MODEL_NAME}: {}", first.message);
                warnings.push(Warning { message, ..first }.at(format!("sample {k}")));
            }
        }
    }
    let mut epochs = EpochCache::default();
    let mut out = vec![Vector3::zeros(); n];
    match options.reuse_tolerance_nt {
        Some(tolerance) if tolerance.is_finite() && tolerance > 0.0 && n > 2 => {
            fill_with_reuse(
                positions,
                decimal_years,
                reuse_limits(tolerance),
                &mut epochs,
                &mut out,
            )?;
        }
        _ => {
            for k in 0..n {
                let epoch = epochs.get(decimal_years[k])?;
                out[k] = epoch.b_ned_nt(&positions[k], decimal_years[k]);
            }
        }
    }
    Ok(Parsed {
        value: out,
        warnings,
    })
}

/// The prepared epochs a track has needed so far (usually one).
#[derive(Default)]
struct EpochCache {
    epochs: Vec<IgrfEpoch>,
    last: usize,
}

impl EpochCache {
    fn get(&mut self, decimal_year: f64) -> Result<&IgrfEpoch> {
        if self
            .epochs
            .get(self.last)
            .is_some_and(|e| e.contains(decimal_year))
        {
            return Ok(&self.epochs[self.last]);
        }
        if let Some(k) = self.epochs.iter().position(|e| e.contains(decimal_year)) {
            self.last = k;
        } else {
            self.epochs.push(IgrfEpoch::new(decimal_year)?.value);
            self.last = self.epochs.len() - 1;
        }
        Ok(&self.epochs[self.last])
    }
}

/// Samples per block; the ends of each block are evaluated exactly.
const BLOCK: usize = 1024;

fn fill_with_reuse(
    positions: &[Geodetic],
    years: &[f64],
    limits: ReuseLimits,
    epochs: &mut EpochCache,
    out: &mut [Vector3<f64>],
) -> Result<()> {
    let n = positions.len();
    let max_span_years = REUSE_MAX_SPAN_S / (365.25 * 86_400.0);
    let mut ecef: Vec<Ecef> = Vec::with_capacity(BLOCK + 1);
    let mut b_ecef: Vec<[f64; 3]> = Vec::with_capacity(BLOCK + 1);
    let mut stack: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    while start < n - 1 {
        let end = (start + BLOCK).min(n - 1);
        ecef.clear();
        ecef.extend(positions[start..=end].iter().map(Ecef::new));
        b_ecef.clear();
        b_ecef.resize(end - start + 1, [f64::NAN; 3]);
        if start == 0 {
            exact(epochs, years, start, 0, &ecef, &mut b_ecef, out)?;
        } else {
            // The first sample of this block is the last of the previous one.
            b_ecef[0] = ecef[0].ecef_from_ned(&out[start]);
        }
        exact(epochs, years, start, end - start, &ecef, &mut b_ecef, out)?;
        stack.push((0, end - start));
        while let Some((i, j)) = stack.pop() {
            if j - i <= 1 {
                continue;
            }
            if run_is_reusable(
                &ecef[i..=j],
                &years[start + i..=start + j],
                &limits,
                max_span_years,
                epochs,
            )? {
                let (bi, bj) = (b_ecef[i], b_ecef[j]);
                let span = (j - i) as f64;
                for k in i + 1..j {
                    let s = (k - i) as f64 / span;
                    let b = [
                        bi[0] + s * (bj[0] - bi[0]),
                        bi[1] + s * (bj[1] - bi[1]),
                        bi[2] + s * (bj[2] - bi[2]),
                    ];
                    out[start + k] = ecef[k].ned_from_ecef(&b);
                }
            } else {
                let m = (i + j) / 2;
                exact(epochs, years, start, m, &ecef, &mut b_ecef, out)?;
                stack.push((m, j));
                stack.push((i, m));
            }
        }
        start = end;
    }
    Ok(())
}

/// Evaluates block-relative sample `k` of the block starting at `start` exactly.
fn exact(
    epochs: &mut EpochCache,
    years: &[f64],
    start: usize,
    k: usize,
    ecef: &[Ecef],
    b_ecef: &mut [[f64; 3]],
    out: &mut [Vector3<f64>],
) -> Result<()> {
    let year = years[start + k];
    let b = epochs.get(year)?.b_ned_at(&ecef[k].geocentric(), year);
    out[start + k] = b;
    b_ecef[k] = ecef[k].ecef_from_ned(&b);
    Ok(())
}

/// True when the run whose ends are `ecef[0]` and `ecef[last]` meets every reuse limit.
fn run_is_reusable(
    ecef: &[Ecef],
    years: &[f64],
    limits: &ReuseLimits,
    max_span_years: f64,
    epochs: &mut EpochCache,
) -> Result<bool> {
    let last = ecef.len() - 1;
    let (pi, pj) = (ecef[0].xyz_m, ecef[last].xyz_m);
    let (ti, tj) = (years[0], years[last]);
    let norm2 = |v: [f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let chord = [pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]];
    let min_r2 = REUSE_MIN_RADIUS_M * REUSE_MIN_RADIUS_M;
    if norm2(chord) > limits.chord_m * limits.chord_m
        || norm2(pi) < min_r2
        || norm2(pj) < min_r2
        || (tj - ti).abs() > max_span_years
    {
        return Ok(false);
    }
    let epoch = epochs.get(ti)?;
    let off2 = limits.off_chord_m * limits.off_chord_m;
    let span = last as f64;
    for k in 1..last {
        let s = k as f64 / span;
        let p = ecef[k].xyz_m;
        let d = [
            p[0] - pi[0] - s * chord[0],
            p[1] - pi[1] - s * chord[1],
            p[2] - pi[2] - s * chord[2],
        ];
        if norm2(d) > off2
            || (years[k] - ti - s * (tj - ti)).abs() > limits.off_line_years
            || !epoch.contains(years[k])
        {
            return Ok(false);
        }
    }
    Ok(epoch.contains(tj))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_follow_the_tolerance() {
        let l = reuse_limits(0.01);
        // (L²/8) C2 + C1 d + C_sv δt = 0.9 × tolerance.
        let total = l.chord_m * l.chord_m / 8.0 * CURVATURE_BOUND_NT_PER_M2
            + GRADIENT_BOUND_NT_PER_M * l.off_chord_m
            + SV_BOUND_NT_PER_YEAR * l.off_line_years;
        assert!((total - 0.009).abs() < 1e-12, "{total}");
        assert!(l.chord_m > 500.0 && l.off_chord_m > 0.02);
    }

    #[test]
    fn mismatched_or_invalid_tracks_are_refused_with_the_sample() {
        let p = Geodetic {
            lat_rad: 0.3,
            lon_rad: 0.2,
            height_m: 10.0,
        };
        assert!(b_ned_track(&[p, p], &[2020.0]).is_err());
        let mut bad = p;
        bad.lat_rad = f64::NAN;
        let e = b_ned_track(&[p, p, bad], &[2020.0; 3]).unwrap_err();
        assert!(e.message.starts_with("sample 2:"), "{}", e.message);
        let e = b_ned_track(&[p, p, p], &[2020.0, 1850.0, 2020.0]).unwrap_err();
        assert!(e.message.starts_with("sample 1:"), "{}", e.message);
        let w = b_ned_track(&[p, p, p], &[2020.0, 2031.0, 2032.0])
            .unwrap()
            .warnings;
        assert_eq!(w.len(), 1);
        assert_eq!(w[0].location.as_deref(), Some("sample 1"));
        assert!(b_ned_track(&[], &[]).unwrap().value.is_empty());
    }
}
