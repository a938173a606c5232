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

fn heading_rad(v_ned: &Vector3<f64>) -> f64 {
    v_ned.y.atan2(v_ned.x)
}

fn wrap_rad(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if w.is_finite() {
        w
    } else {
        a
    }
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
            let dh = wrap_rad(heading_rad(&v_ned) - heading_rad(r_ned));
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
    let n = log.len();
    let usable = |k: usize| use_sample(k) && field.is_finite_at(k);
    let mut rows = Vec::new();
    let mut raw = Acc::default();
    for k in (0..n).filter(|&k| usable(k)) {
        let q = &log.q_ned_from_body[k];
        raw.add(&log.mag_body_nt[k], q, &field.at(k), q);
    }
    rows.push(raw.row(
        "raw",
        "raw magnetometer (onboard calibration undone)".into(),
    ));
    if let Some(cal) = onboard {
        let existing = params::OnboardApply::new(cal, log);
        let mut acc = Acc::default();
        for k in (0..n).filter(|&k| usable(k)) {
            let q = &log.q_ned_from_body[k];
            acc.add(&existing.apply(k, &log.mag_body_nt[k]), q, &field.at(k), q);
        }
        let who = match cal.firmware {
            Firmware::ArduPilot => "ArduPilot",
            Firmware::Px4 => "PX4",
        };
        rows.push(acc.row(
            "existing",
            format!(
                "existing {who} calibration {} as recorded{}",
                cal.source,
                existing.note()
            ),
        ));
    }
    let bound = model.bind(log)?;
    let mut scratch = Vec::new();
    let mut acc = Acc::default();
    for k in (0..n).filter(|&k| usable(k)) {
        let Some(q) = bound.attitude(k) else { continue };
        let v = bound.body(k, &mut scratch);
        acc.add(&v, &q, &model.rotate_reference(&field.at(k)), &q);
    }
    rows.push(acc.row(
        "model",
        format!(
            "fitted model ({}{})",
            model.rung.name(),
            describe_extras(model)
        ),
    ));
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
            let dh = wrap_rad(heading_rad(&a) - heading_rad(&b));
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
        assert!((wrap_rad(3.1 - (-3.1)) - (6.2 - std::f64::consts::TAU)).abs() < 1e-12);
        assert_eq!(wrap_rad(0.25), 0.25);
    }
}
