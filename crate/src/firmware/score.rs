//! Scoring calibrations on a log with the same three numbers, and measuring what the firmware
//! form loses against the full model.
//!
//! Each calibration turns a raw body-frame sample into a corrected one; it is compared with the
//! reference in the body frame, `C_bn H_n`, by the crate's one accumulator
//! ([`crate::metrics::MetricsAccumulator`]): vector RMS `sqrt(mean |Ĥ − C_bn H_n|²)`,
//! magnitude RMS `sqrt(mean (|Ĥ| − |H_n|)²)` and heading RMS (its heading rule: the angle about
//! the down axis between the horizontal parts, samples with a near-vertical reference left out).
//!
//! The rows ([`score_rows`]): the raw data, the calibration the log was recorded with (the one
//! the reader undid, applied again to the raw data as the firmware applies it,
//! [`super::params::OnboardApply`] through [`super::emulate`]), the fitted model (with its lag,
//! regressors and reference rotation) and the exported file as the firmware loads and applies it
//! ([`score_loaded`], at the magnetometer's time stamp against the unrotated reference). The loss ([`loss`]) is the
//! firmware form against the full model on the same samples: the same three numbers of the
//! difference of the two corrected fields in NED, each turned with the attitude it is used with
//! (the firmware's at the time stamp, the model's at `t + τ`), so a time lag counts.

use super::{emulate, params, FirmwareForm};
use crate::error::Result;
use crate::log::{Firmware, Log, OnboardCalibration};
use crate::metrics::MetricsAccumulator;
use crate::model::Model;
use crate::reference::ReferenceField;
use nalgebra::{UnitQuaternion, Vector3};

/// One row of the comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ScoreRow {
    /// `raw`, `existing`, `model` or `firmware`.
    pub kind: String,
    /// What the row is, in words.
    pub label: String,
    pub vector_rms_nt: f64,
    pub magnitude_rms_nt: f64,
    pub heading_rms_deg: f64,
    pub samples: usize,
}

/// What the firmware form loses against the full model on a log.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Loss {
    pub vector_rms_nt: f64,
    pub magnitude_rms_nt: f64,
    pub heading_rms_deg: f64,
    pub samples: usize,
}

fn row(acc: &MetricsAccumulator, kind: &str, label: String) -> ScoreRow {
    let m = acc.finish();
    ScoreRow {
        kind: kind.into(),
        label,
        vector_rms_nt: m.vector_rms,
        magnitude_rms_nt: m.magnitude.rms,
        heading_rms_deg: m.heading_deg.rms,
        samples: m.samples,
    }
}

/// A sample whose error is already known (the scoring pass computes it once for several
/// scores) into the accumulator.
#[inline]
fn add_known(acc: &mut MetricsAccumulator, s: &KnownSample<'_>) {
    acc.add_scored(&s.e_body, &(s.q * s.e_body), s.df, s.heading_rad);
}

/// The regressor value of sample `k` a firmware form uses (0 without a regressor).
pub fn form_regressor_values<'a>(log: &'a Log, form: &FirmwareForm) -> Option<&'a [f64]> {
    let reg = form.regressor.as_ref()?;
    log.regressors
        .iter()
        .find(|r| r.name == reg.kind.name() && r.values.len() == log.len())
        .map(|r| r.values.as_slice())
}

/// Scores a firmware form against the reference on the usable samples.
pub fn score_form(
    log: &Log,
    field: &ReferenceField,
    use_sample: &dyn Fn(usize) -> bool,
    form: &FirmwareForm,
    label: String,
) -> ScoreRow {
    let values = form_regressor_values(log, form);
    score_with(log, field, use_sample, "firmware", label, |k, raw| {
        form.apply(raw, values.map(|v| v[k]).unwrap_or(0.0))
    })
}

/// Scores a loaded parameter file (the firmware's own correction, [`super::emulate`]) against
/// the reference on the usable samples.
pub fn score_loaded(
    log: &Log,
    field: &ReferenceField,
    use_sample: &dyn Fn(usize) -> bool,
    loaded: &emulate::Loaded,
    label: String,
) -> ScoreRow {
    let bound = emulate::Bound::new(loaded.clone(), log);
    score_with(log, field, use_sample, "firmware", label, |k, raw| {
        bound.apply(k, raw)
    })
}

/// Scores a per-sample correction `correct(k, raw)` against the reference with the log's
/// attitude.
fn score_with(
    log: &Log,
    field: &ReferenceField,
    use_sample: &dyn Fn(usize) -> bool,
    kind: &str,
    label: String,
    correct: impl Fn(usize, &Vector3<f64>) -> Vector3<f64>,
) -> ScoreRow {
    let mut acc = MetricsAccumulator::default();
    for k in (0..log.len()).filter(|&k| use_sample(k) && field.is_finite_at(k)) {
        let v = correct(k, &log.mag_body_nt[k]);
        acc.add_sample(&v, &log.q_ned_from_body[k], &field.at(k));
    }
    row(&acc, kind, label)
}

/// The rows raw / existing / model / firmware form.
pub fn score_rows(
    log: &Log,
    field: &ReferenceField,
    use_sample: &dyn Fn(usize) -> bool,
    model: &Model,
    form: Option<&FirmwareForm>,
    onboard: Option<&OnboardCalibration>,
) -> Result<Vec<ScoreRow>> {
    let bound = model.bind(log)?;
    let existing = onboard.map(|cal| params::OnboardApply::new(cal, log));
    let mut rows = RowsAcc::default();
    let mut scratch = Vec::new();
    for k in 0..log.len() {
        if use_sample(k) && field.is_finite_at(k) {
            let r = field.at(k);
            let comp = bound
                .attitude(k)
                .map(|q| (bound.body(k, &mut scratch), q, model.rotate_reference(&r)));
            rows.add(log, k, &r, existing.as_ref(), comp.as_ref());
        }
    }
    let mut rows = rows.finish(model, onboard, existing.as_ref());
    if let Some(form) = form {
        rows.push(score_form(
            log,
            field,
            use_sample,
            form,
            "firmware form (as exported)".into(),
        ));
    }
    Ok(rows)
}

/// A sample scored against its reference: the vector and the attitude used for it, the reference
/// in NED, the body-frame error, the magnitude error and the heading error about the down axis
/// when known.
pub(crate) struct KnownSample<'a> {
    pub v_body: &'a Vector3<f64>,
    pub q: &'a UnitQuaternion<f64>,
    pub r_ned: &'a Vector3<f64>,
    pub e_body: Vector3<f64>,
    pub df: f64,
    pub heading_rad: Option<f64>,
}

/// The sums of the raw, existing and model rows, added sample by sample (so that the scoring
/// pass of [`crate::scoring`] can fill them along with everything else) and merged across runs
/// of samples.
#[derive(Default)]
pub(crate) struct RowsAcc {
    raw: MetricsAccumulator,
    existing: MetricsAccumulator,
    model: MetricsAccumulator,
}

impl RowsAcc {
    /// Sample `k` with its finite reference `r_ned`: the raw magnetometer, the existing
    /// calibration applied to it, and the model's output `(body vector, lagged attitude, rotated
    /// reference)` when the model has an attitude for the sample.
    #[inline]
    pub(crate) fn add(
        &mut self,
        log: &Log,
        k: usize,
        r_ned: &Vector3<f64>,
        existing: Option<&params::OnboardApply<'_>>,
        model: Option<&(Vector3<f64>, UnitQuaternion<f64>, Vector3<f64>)>,
    ) {
        let q = &log.q_ned_from_body[k];
        let h = &log.mag_body_nt[k];
        self.raw.add_sample(h, q, r_ned);
        if let Some(e) = existing {
            self.existing.add_sample(&e.apply(k, h), q, r_ned);
        }
        if let Some((v, q_lag, r_used)) = model {
            self.model.add_sample(v, q_lag, r_used);
        }
    }

    /// Sample `k` from errors the caller already has: the raw magnetometer's, and the model's
    /// when it compensates the sample (only the existing calibration is scored here).
    #[inline]
    pub(crate) fn add_known(
        &mut self,
        log: &Log,
        k: usize,
        raw: &KnownSample<'_>,
        existing: Option<&params::OnboardApply<'_>>,
        model: Option<&KnownSample<'_>>,
    ) {
        add_known(&mut self.raw, raw);
        if let Some(e) = existing {
            let q = &log.q_ned_from_body[k];
            self.existing
                .add_sample(&e.apply(k, &log.mag_body_nt[k]), q, raw.r_ned);
        }
        if let Some(m) = model {
            add_known(&mut self.model, m);
        }
    }

    pub(crate) fn merge(&mut self, other: &RowsAcc) {
        self.raw.merge(&other.raw);
        self.existing.merge(&other.existing);
        self.model.merge(&other.model);
    }

    pub(crate) fn finish(
        &self,
        model: &Model,
        onboard: Option<&OnboardCalibration>,
        existing: Option<&params::OnboardApply<'_>>,
    ) -> Vec<ScoreRow> {
        let mut rows = vec![row(
            &self.raw,
            "raw",
            "raw magnetometer (onboard calibration undone)".into(),
        )];
        if let (Some(cal), Some(existing)) = (onboard, existing) {
            let who = match cal.firmware {
                Firmware::ArduPilot => "ArduPilot",
                Firmware::Px4 => "PX4",
            };
            rows.push(row(
                &self.existing,
                "existing",
                format!(
                    "existing {who} calibration {} as recorded{}",
                    cal.source,
                    existing.note()
                ),
            ));
        }
        rows.push(row(
            &self.model,
            "model",
            format!(
                "fitted model ({}{})",
                model.rung.name(),
                describe_extras(model)
            ),
        ));
        rows
    }
}

fn describe_extras(model: &Model) -> String {
    let mut s = String::new();
    for r in &model.regressors {
        s.push_str(&format!(", {}", r.name));
    }
    if model.time_lag_s != 0.0 {
        s.push_str(&format!(", lag {:.1} ms", model.time_lag_s * 1e3));
    }
    if model.reference_yaw_rad != 0.0 {
        s.push_str(&format!(
            ", reference yaw {:.2}°",
            model.reference_yaw_rad.to_degrees()
        ));
    }
    s
}

/// The firmware form against the full model on the samples where the model can be evaluated.
pub fn loss(
    log: &Log,
    use_sample: &dyn Fn(usize) -> bool,
    model: &Model,
    form: &FirmwareForm,
) -> Result<Loss> {
    let bound = model.bind(log)?;
    let values = form_regressor_values(log, form);
    let mut scratch = Vec::new();
    let mut acc = MetricsAccumulator::default();
    for k in (0..log.len()).filter(|&k| use_sample(k)) {
        let Some(q_model) = bound.attitude(k) else {
            continue;
        };
        let full = bound.body(k, &mut scratch);
        let fw = form.apply(&log.mag_body_nt[k], values.map(|v| v[k]).unwrap_or(0.0));
        // The firmware's output against the model's in NED, each with the attitude it is used
        // with: the firmware at the time stamp, the model at t + τ, so a time lag the firmware
        // cannot hold shows as a loss.
        acc.add_sample(&fw, &log.q_ned_from_body[k], &(q_model * full));
    }
    let m = acc.finish();
    Ok(Loss {
        vector_rms_nt: m.vector_rms,
        magnitude_rms_nt: m.magnitude.rms,
        heading_rms_deg: m.heading_deg.rms,
        samples: m.samples,
    })
}
