//! Airborne-survey scalar compensation: Tolles–Lawson fitted on a calibration box, applied to the
//! whole flight, judged by figure of merit, improvement ratio and noise.
//!
//! ## Procedure (MagNav.jl's `create_TL_coef`, with λ chosen by validation as the default)
//! 1. Build the TL columns `A` ([`tl::columns`]) from a body-frame field vector: the raw fluxgate
//!    (as MagNav.jl), our vector-compensated fluxgate `L(H_o − H_p)`, or the reference field
//!    turned into the body frame by the INS attitude ([`CosineSource`]).
//! 2. Band-pass every column and the scalar measurement `y` (Butterworth, forward and backward,
//!    [`filter`]), and drop `trim` samples at each end. A current column is filtered like the
//!    others, so its coefficient is set by the current's variation inside the band (switching,
//!    ramps); a current that stays constant leaves it to the ridge's shrinking.
//! 3. Ridge-regress the filtered `y` on the filtered `A` ([`ridge`]).
//! 4. Apply the coefficients **unfiltered** to any samples: `compensated = y − A c`.
//!
//! The model type is [`TollesLawson`]: one per scalar magnetometer, holding the terms, the
//! coefficients and the settings that produced them, so that apply and the metrics consume
//! exactly what the fit produced. It is kept beside the vector [`crate::model::Model`] rather
//! than inside it: the vector model maps a fluxgate's three components to the earth's field,
//! TL maps one scalar reading to the earth's total field from a vector's direction, and a flight
//! carries one vector model per fluxgate and one TL model per scalar sensor. A report-level set
//! holding both kinds is the integration point (see the report's `tolles_lawson` entries).
//!
//! ## Conventions
//! nT, s, body frame of the fluxgate or attitude; sample rate in Hz; band edges in Hz.

pub mod boxes;
pub mod calibrate;
pub mod filter;
pub mod metrics;
pub mod ridge;
pub mod tl;
pub mod xyz;

use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use filter::{butterworth, Band, Sos};
use nalgebra::Vector3;
use ridge::Lambda;
use std::ops::Range;
use tl::TermSet;

/// Where the direction cosines of the TL columns come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CosineSource {
    /// The fluxgate's raw three components (MagNav.jl).
    Fluxgate,
    /// The fluxgate compensated by the vector model, `L (H_o − H_p)`.
    CompensatedFluxgate,
    /// The reference field (IGRF) turned into the body frame by the INS attitude.
    Attitude,
}

impl CosineSource {
    pub fn name(self) -> &'static str {
        match self {
            CosineSource::Fluxgate => "fluxgate",
            CosineSource::CompensatedFluxgate => "compensated_fluxgate",
            CosineSource::Attitude => "attitude",
        }
    }
}

/// How a TL fit is made.
#[derive(Debug, Clone, PartialEq)]
pub struct TlSettings {
    pub terms: TermSet,
    pub lambda: Lambda,
    /// Band edges, Hz; an edge outside `(0, rate/2)` turns the band-pass into a low- or
    /// high-pass, both outside turns filtering (and trimming) off, as in MagNav.jl.
    pub low_hz: f64,
    pub high_hz: f64,
    pub poles: usize,
    /// Samples dropped at each end after filtering.
    pub trim: usize,
    pub rate_hz: f64,
}

impl Default for TlSettings {
    /// MagNav.jl's filter and terms (4 poles, 0.1–0.9 Hz at 10 Hz, trim 20, 18 terms) with λ
    /// chosen by validation.
    fn default() -> Self {
        TlSettings {
            terms: TermSet::default(),
            lambda: Lambda::Auto,
            low_hz: 0.1,
            high_hz: 0.9,
            poles: 4,
            trim: 20,
            rate_hz: 10.0,
        }
    }
}

impl TlSettings {
    /// MagNav.jl's default settings exactly: λ = 0.025 on the raw columns.
    pub fn magnav() -> TlSettings {
        TlSettings {
            lambda: Lambda::Fixed(0.025),
            ..TlSettings::default()
        }
    }

    /// The filter these settings ask for (`None`: no filtering).
    pub fn filter(&self) -> Result<Option<Sos>> {
        Band::from_edges(self.low_hz, self.high_hz, self.rate_hz)
            .map(|band| butterworth(self.poles, band, self.rate_hz))
            .transpose()
    }
}

/// The Tolles–Lawson model of one scalar magnetometer.
#[derive(Debug, Clone, PartialEq)]
pub struct TollesLawson {
    pub terms: TermSet,
    /// One per [`TermSet::names`] entry, nT per unit of its column.
    pub coefficients: Vec<f64>,
    /// The λ used (on standardised columns when `lambda_standardised`).
    pub lambda: f64,
    pub lambda_standardised: bool,
    pub settings: TlSettings,
    /// Samples the regression used (after trimming).
    pub fit_samples: usize,
}

impl TollesLawson {
    /// The interference `A c` for every sample.
    pub fn interference(
        &self,
        b_body_nt: &[Vector3<f64>],
        currents: &[&[f64]],
    ) -> Result<Vec<f64>> {
        let cols = tl::columns(b_body_nt, None, &self.terms, currents)?;
        Ok(tl::interference(&cols, &self.coefficients))
    }

    /// `y − A c`: the compensated scalar readings.
    pub fn compensate(
        &self,
        b_body_nt: &[Vector3<f64>],
        scalar_nt: &[f64],
        currents: &[&[f64]],
    ) -> Result<Vec<f64>> {
        if scalar_nt.len() != b_body_nt.len() {
            return Err(Error::invalid(format!(
                "{} scalar readings but {} vector samples; they must be aligned",
                scalar_nt.len(),
                b_body_nt.len()
            )));
        }
        let a = self.interference(b_body_nt, currents)?;
        Ok(scalar_nt.iter().zip(a).map(|(y, i)| y - i).collect())
    }
}

/// Filters each series and drops `trim` samples at each end (no filter: the series as they are).
pub fn band_pass_trimmed(sos: Option<&Sos>, x: &[f64], trim: usize) -> Result<Vec<f64>> {
    match sos {
        None => Ok(x.to_vec()),
        Some(sos) => {
            let y = sos.filtfilt(x)?;
            if y.len() <= 2 * trim {
                return Err(Error::new(
                    ErrorKind::TooFewSamples,
                    format!(
                        "{} samples leave nothing after trimming {trim} at each end",
                        y.len()
                    ),
                ));
            }
            Ok(y[trim..y.len() - trim].to_vec())
        }
    }
}

/// Fits the TL model of a scalar magnetometer on aligned samples (a calibration box).
///
/// `b_body_nt` gives the direction cosines (see [`CosineSource`]), `scalar_nt` the scalar
/// readings, `currents` the columns named in `settings.terms.currents`.
pub fn fit(
    b_body_nt: &[Vector3<f64>],
    scalar_nt: &[f64],
    currents: &[&[f64]],
    settings: &TlSettings,
) -> Result<Parsed<TollesLawson>> {
    fit_segments(
        b_body_nt,
        scalar_nt,
        currents,
        &[0..scalar_nt.len()],
        settings,
    )
}

/// [`fit`] on several calibration segments of the same series (boxes, lines, time windows):
/// each segment's columns are built, band-passed and trimmed on their own (a segment's ends are
/// ends of the filter), then all segments enter one ridge regression.
pub fn fit_segments(
    b_body_nt: &[Vector3<f64>],
    scalar_nt: &[f64],
    currents: &[&[f64]],
    segments: &[Range<usize>],
    settings: &TlSettings,
) -> Result<Parsed<TollesLawson>> {
    if scalar_nt.len() != b_body_nt.len() || currents.iter().any(|c| c.len() != scalar_nt.len()) {
        return Err(Error::invalid(format!(
            "{} scalar readings, {} vector samples and current columns of {:?} samples; they \
             must be aligned",
            scalar_nt.len(),
            b_body_nt.len(),
            currents.iter().map(|c| c.len()).collect::<Vec<_>>()
        )));
    }
    let sos = settings.filter()?;
    let trim = if sos.is_some() { settings.trim } else { 0 };
    let mut y = Vec::new();
    let mut filtered: Vec<Vec<f64>> = vec![Vec::new(); settings.terms.len()];
    for seg in segments {
        let seg = seg.start.min(scalar_nt.len())..seg.end.min(scalar_nt.len());
        if let Some(k) = scalar_nt[seg.clone()].iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "scalar reading {} is not a number; drop such samples before the Tolles–Lawson \
                 fit",
                seg.start + k
            )));
        }
        let cur: Vec<&[f64]> = currents.iter().map(|c| &c[seg.clone()]).collect();
        let cols = tl::columns(&b_body_nt[seg.clone()], None, &settings.terms, &cur)?;
        y.extend(band_pass_trimmed(sos.as_ref(), &scalar_nt[seg], trim)?);
        for (f, c) in filtered.iter_mut().zip(&cols) {
            f.extend(band_pass_trimmed(sos.as_ref(), c, trim)?);
        }
    }
    let fit = ridge::ridge(&filtered, &y, settings.lambda)?;
    let mut warnings = Vec::new();
    if sos.is_none() {
        warnings.push(
            Warning::caution(
                "tl_unfiltered",
                "the band edges lie outside (0, rate/2), so the Tolles–Lawson columns were not \
                 filtered: the earth's field and anomalies enter the fit",
            )
            .with("low_hz", settings.low_hz)
            .with("high_hz", settings.high_hz),
        );
    }
    if fit.standardised && fit.validation.first().is_some_and(|v| v.0 == fit.lambda) {
        warnings.push(
            Warning::info(
                "tl_lambda_at_grid_floor",
                format!(
                    "the cross-validation chose the smallest λ of its grid ({:e}): the box \
                     determines every term without shrinking",
                    fit.lambda
                ),
            )
            .with("lambda", fit.lambda),
        );
    }
    Ok(Parsed {
        value: TollesLawson {
            terms: settings.terms.clone(),
            coefficients: fit.coefficients,
            lambda: fit.lambda,
            lambda_standardised: fit.standardised,
            settings: settings.clone(),
            fit_samples: y.len(),
        },
        warnings,
    })
}

/// Before/after figures of one scalar magnetometer over the same samples.
#[derive(Debug, Clone, PartialEq)]
pub struct TlMetrics {
    /// Sum of the peak-to-peak band-passed signal over the manoeuvres, nT (`None`: none found).
    pub fom_before_nt: Option<f64>,
    pub fom_after_nt: Option<f64>,
    pub manoeuvres: usize,
    /// Standard deviations of the band-passed signal, nT, and their ratio.
    pub std_bp_before_nt: f64,
    pub std_bp_after_nt: f64,
    pub improvement_ratio: f64,
    /// Fourth-difference noise of the unfiltered signal, nT.
    pub noise_before_nt: f64,
    pub noise_after_nt: f64,
}

/// Scores raw and compensated readings: band-passed with the model's filter (edges trimmed,
/// manoeuvre ranges shifted accordingly), the FOM over `manoeuvres` (sample ranges of the series
/// given).
pub fn evaluate(
    model: &TollesLawson,
    before_nt: &[f64],
    after_nt: &[f64],
    manoeuvres: &[Range<usize>],
) -> Result<TlMetrics> {
    evaluate_segments(
        model,
        before_nt,
        after_nt,
        &[0..before_nt.len()],
        &[manoeuvres.to_vec()],
    )
}

/// [`evaluate`] over several segments of the series: each segment is band-passed and trimmed
/// on its own, `manoeuvres[i]` holds segment `i`'s manoeuvres as ranges from the segment's
/// start; the FOM sums over all of them, the IR and noise pool the segments.
pub fn evaluate_segments(
    model: &TollesLawson,
    before_nt: &[f64],
    after_nt: &[f64],
    segments: &[Range<usize>],
    manoeuvres: &[Vec<Range<usize>>],
) -> Result<TlMetrics> {
    let sos = model.settings.filter()?;
    let trim = if sos.is_some() {
        model.settings.trim
    } else {
        0
    };
    let (mut b_all, mut a_all) = (Vec::new(), Vec::new());
    let (mut d_before, mut d_after) = (Vec::new(), Vec::new());
    let (mut fom_b, mut fom_a, mut count) = (0.0, 0.0, 0);
    for (i, seg) in segments.iter().enumerate() {
        let b = band_pass_trimmed(sos.as_ref(), &before_nt[seg.clone()], trim)?;
        let a = band_pass_trimmed(sos.as_ref(), &after_nt[seg.clone()], trim)?;
        let shifted: Vec<Range<usize>> = manoeuvres
            .get(i)
            .map_or(&[][..], |m| m.as_slice())
            .iter()
            .map(|r| r.start.saturating_sub(trim)..r.end.saturating_sub(trim).min(b.len()))
            .filter(|r| r.end > r.start)
            .collect();
        if !shifted.is_empty() {
            fom_b += metrics::figure_of_merit(&b, &shifted);
            fom_a += metrics::figure_of_merit(&a, &shifted);
            count += shifted.len();
        }
        d_before.extend(metrics::fourth_difference(&before_nt[seg.clone()]));
        d_after.extend(metrics::fourth_difference(&after_nt[seg.clone()]));
        b_all.extend(b);
        a_all.extend(a);
    }
    Ok(TlMetrics {
        fom_before_nt: (count > 0).then_some(fom_b),
        fom_after_nt: (count > 0).then_some(fom_a),
        manoeuvres: count,
        std_bp_before_nt: metrics::std_dev(&b_all),
        std_bp_after_nt: metrics::std_dev(&a_all),
        improvement_ratio: metrics::improvement_ratio(&b_all, &a_all),
        noise_before_nt: metrics::std_dev(&d_before),
        noise_after_nt: metrics::std_dev(&d_after),
    })
}
