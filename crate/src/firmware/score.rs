//! Scoring calibrations on a log with the same three numbers, and measuring what the firmware
//! form loses against the full model.
//!
//! Each calibration turns a raw body-frame sample into a corrected one; it is compared with the
//! reference in the body frame, `C_bn H_n`:
//!
//! - **vector RMS**: `sqrt(mean |Ĥ − C_bn H_n|²)`, nT;
//! - **magnitude RMS**: `sqrt(mean (|Ĥ| − |H_n|)²)`, nT;
//! - **heading RMS**: the direction of the horizontal part of `C_bnᵀ Ĥ` (NED) against the
//!   reference's (its declination), wrapped to ±180°, degrees. Samples whose reference has less
//!   than 1000 nT horizontal field (near the magnetic poles) are left out of the heading.
//!
//! The rows ([`score_rows`]): the raw data, the calibration the log was recorded with (the one
//! the reader undid, applied again to the raw data by [`super::params`]), the fitted model (with
//! its lag, regressors and reference rotation) and the firmware form (at the magnetometer's time
//! stamp, against the unrotated reference, as the firmware would run). The loss ([`loss`]) is the
//! firmware form against the full model on the same samples: the same three numbers of the
//! difference of the two corrected fields in NED, each turned with the attitude it is used with
//! (the firmware's at the time stamp, the model's at `t + τ`), so a time lag counts.

use super::{params, FirmwareForm};
use crate::error::Result;
use crate::log::{Firmware, Log, OnboardCalibration};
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

/// Streams errors into the three numbers.
#[derive(Default)]
struct Acc {
    n: usize,
    sum_v2: f64,
    sum_f2: f64,
    n_h: usize,
    sum_h2: f64,
}

const MIN_HORIZONTAL_NT: f64 = 1000.0;

/// The heading of `v_ned` minus that of `r_ned` (NED, radians, wrapped into (−π, π]): the angle
/// from the horizontal part of `r` to that of `v`, positive toward east.
#[inline]
fn heading_difference_rad(v_ned: &Vector3<f64>, r_ned: &Vector3<f64>) -> f64 {
    crate::estimate::angle_of(
        r_ned.x * v_ned.y - r_ned.y * v_ned.x,
        r_ned.x * v_ned.x + r_ned.y * v_ned.y,
    )
}

impl Acc {
    /// One sample: the corrected vector and its attitude, and the comparison vector in NED with
    /// the attitude used to bring it into the body frame.
    fn add(
        &mut self,
        v_body: &Vector3<f64>,
        q_v: &UnitQuaternion<f64>,
        r_ned: &Vector3<f64>,
        q_r: &UnitQuaternion<f64>,
    ) {
        let r_body = q_r.inverse_transform_vector(r_ned);
        let e = v_body - r_body;
        let df = v_body.norm() - r_ned.norm();
        if !(e.iter().all(|x| x.is_finite()) && df.is_finite()) {
            return;
        }
        self.n += 1;
        self.sum_v2 += e.norm_squared();
        self.sum_f2 += df * df;
        if r_ned.xy().norm() >= MIN_HORIZONTAL_NT {
            let v_ned = q_v * v_body;
            let dh = heading_difference_rad(&v_ned, r_ned);
            if dh.is_finite() {
                self.n_h += 1;
                self.sum_h2 += dh * dh;
            }
        }
    }

    /// One sample whose error is already known (the scoring pass computes it once for several
    /// scores): as [`Acc::add`] with `q_v = q_r`.
    #[inline]
    fn add_known(&mut self, s: &KnownSample<'_>) {
        let v2 = s.e_body.norm_squared();
        if !(v2.is_finite() && s.df.is_finite()) {
            return;
        }
        self.n += 1;
        self.sum_v2 += v2;
        self.sum_f2 += s.df * s.df;
        if s.r_ned.xy().norm() >= MIN_HORIZONTAL_NT {
            // The heading error about the down axis is this heading difference in NED; it is
            // only missing when the reference is near vertical, which the test above excludes
            // for any plausible field, but is computed then all the same.
            let dh = s
                .heading_rad
                .unwrap_or_else(|| heading_difference_rad(&(s.q * s.v_body), s.r_ned));
            if dh.is_finite() {
                self.n_h += 1;
                self.sum_h2 += dh * dh;
            }
        }
    }

    fn finish(&self) -> (f64, f64, f64, usize) {
        let n = self.n.max(1) as f64;
        let h = if self.n_h > 0 {
            (self.sum_h2 / self.n_h as f64).sqrt().to_degrees()
        } else {
            f64::NAN
        };
        (
            (self.sum_v2 / n).sqrt(),
            (self.sum_f2 / n).sqrt(),
            h,
            self.n,
        )
    }

    fn row(&self, kind: &str, label: String) -> ScoreRow {
        let (v, f, h, n) = self.finish();
        ScoreRow {
            kind: kind.into(),
            label,
            vector_rms_nt: v,
            magnitude_rms_nt: f,
            heading_rms_deg: h,
            samples: n,
        }
    }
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
    let mut acc = Acc::default();
    for k in (0..log.len()).filter(|&k| use_sample(k) && field.is_finite_at(k)) {
        let r = values.map(|v| v[k]).unwrap_or(0.0);
        let q = &log.q_ned_from_body[k];
        acc.add(&form.apply(&log.mag_body_nt[k], r), q, &field.at(k), q);
    }
    acc.row("firmware", label)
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
    raw: Acc,
    existing: Acc,
    model: Acc,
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
        self.raw.add(h, q, r_ned, q);
        if let Some(e) = existing {
            self.existing.add(&e.apply(k, h), q, r_ned, q);
        }
        if let Some((v, q_lag, r_used)) = model {
            self.model.add(v, q_lag, r_used, q_lag);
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
        self.raw.add_known(raw);
        if let Some(e) = existing {
            let q = &log.q_ned_from_body[k];
            self.existing
                .add(&e.apply(k, &log.mag_body_nt[k]), q, raw.r_ned, q);
        }
        if let Some(m) = model {
            self.model.add_known(m);
        }
    }

    pub(crate) fn merge(&mut self, other: &RowsAcc) {
        for (a, b) in [
            (&mut self.raw, &other.raw),
            (&mut self.existing, &other.existing),
            (&mut self.model, &other.model),
        ] {
            a.n += b.n;
            a.sum_v2 += b.sum_v2;
            a.sum_f2 += b.sum_f2;
            a.n_h += b.n_h;
            a.sum_h2 += b.sum_h2;
        }
    }

    pub(crate) fn finish(
        &self,
        model: &Model,
        onboard: Option<&OnboardCalibration>,
        existing: Option<&params::OnboardApply<'_>>,
    ) -> Vec<ScoreRow> {
        let mut rows = vec![self.raw.row(
            "raw",
            "raw magnetometer (onboard calibration undone)".into(),
        )];
        if let (Some(cal), Some(existing)) = (onboard, existing) {
            let who = match cal.firmware {
                Firmware::ArduPilot => "ArduPilot",
                Firmware::Px4 => "PX4",
            };
            rows.push(self.existing.row(
                "existing",
                format!(
                    "existing {who} calibration {} as recorded{}",
                    cal.source,
                    existing.note()
                ),
            ));
        }
        rows.push(self.model.row(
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
    let (mut n, mut sv, mut sf, mut nh, mut sh) = (0usize, 0.0, 0.0, 0usize, 0.0);
    for k in (0..log.len()).filter(|&k| use_sample(k)) {
        let Some(q_model) = bound.attitude(k) else {
            continue;
        };
        let full = bound.body(k, &mut scratch);
        let fw = form.apply(&log.mag_body_nt[k], values.map(|v| v[k]).unwrap_or(0.0));
        // In NED, each with the attitude it is used with: the firmware at the time stamp, the
        // model at t + τ, so a time lag the firmware cannot hold shows as a loss.
        let (a, b) = (log.q_ned_from_body[k] * fw, q_model * full);
        let e = a - b;
        let df = fw.norm() - full.norm();
        if !(e.iter().all(|x| x.is_finite()) && df.is_finite()) {
            continue;
        }
        n += 1;
        sv += e.norm_squared();
        sf += df * df;
        if b.xy().norm() >= MIN_HORIZONTAL_NT {
            let dh = heading_difference_rad(&a, &b);
            nh += 1;
            sh += dh * dh;
        }
    }
    let m = n.max(1) as f64;
    Ok(Loss {
        vector_rms_nt: (sv / m).sqrt(),
        magnitude_rms_nt: (sf / m).sqrt(),
        heading_rms_deg: if nh > 0 {
            (sh / nh as f64).sqrt().to_degrees()
        } else {
            f64::NAN
        },
        samples: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headings_wrap_across_south() {
        let at = |deg: f64| {
            let a = deg.to_radians();
            Vector3::new(a.cos(), a.sin(), 0.3) * 20_000.0
        };
        // 177.6° and −177.6° are 4.8° apart across south, not 355.2°.
        let d = heading_difference_rad(&at(-177.6), &at(177.6));
        assert!((d.to_degrees() - 4.8).abs() < 1e-9, "{}", d.to_degrees());
        assert!((heading_difference_rad(&at(14.0), &at(0.0)).to_degrees() - 14.0).abs() < 1e-9);
    }
}
