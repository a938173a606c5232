//! Several logs of one vehicle fitted together must not be worse on any of them than that log's
//! own fit beyond validation noise; where one is, the report says which log and why.
//!
//! After a joint fit of two or more logs, each log is fitted alone (on the logs already read)
//! and both models are scored on all of that log's samples by the same scorer
//! ([`crate::firmware::score::score_rows`]). Log `i` disagrees when
//!
//! ```text
//! v_joint,i > v_solo,i + max(m · v_solo,i, |v_val,i − v_fit,i|)          (vector RMS, nT)
//! h_joint,i > h_solo,i + max(m · h_solo,i, |h_val,i − h_fit,i|, 0.1°)   (heading RMS)
//! ```
//!
//! with `m` the ladder's validation margin (the model chosen within `m` of the best is as good
//! as the best) and `v_val − v_fit` the gap between the solo fit's cross-validated and in-sample
//! scores of its chosen model: the noise of the fit's own estimate. A tenth of a degree is below
//! what a heading is read to. A disagreeing log gets a `joint_fit_log_disagrees` caution with the
//! figures and the causes found: a different calibration in force when the log was recorded
//! (the logged offsets differ), a different hard iron alone (the solo `H_p` beyond five of its
//! standard errors and 100 nT from the joint one: a payload changed, a compass moved, or a
//! calibration undone wrongly), another lag (over 5 ms apart), another regressor set. Every
//! input records its solo figures in `inputs[i].solo`.

use super::{fit_logs, FitSettings, LoadedLog};
use crate::error::{Result, Warning};
use crate::firmware::score::score_rows;
use crate::log::Log;
use crate::model::Model;
use crate::reference::ReferenceField;
use crate::report::{Report, SoloJson};

/// Headings closer than this are the same, degrees.
const HEADING_FLOOR_DEG: f64 = 0.1;
/// A solo hard iron this many standard errors from the joint one is another hard iron …
const HARD_IRON_SIGMAS: f64 = 5.0;
/// … when it is also this far, nT.
const HARD_IRON_FLOOR_NT: f64 = 100.0;
/// Lags further apart than this differ, s.
const LAG_APART_S: f64 = 0.005;
/// Logged offsets further apart than this are another calibration, nT.
const CALIBRATION_APART_NT: f64 = 1.0;

/// Vector and heading RMS of a model on every sample of a log.
fn scores(log: &Log, field: &ReferenceField, model: &Model) -> Result<(f64, f64)> {
    let rows = score_rows(log, field, &|_| true, model, None, None)?;
    let m = rows
        .iter()
        .find(|r| r.kind == "model")
        .ok_or_else(|| crate::error::Error::invalid("the model was not scored"))?;
    Ok((m.vector_rms_nt, m.heading_rms_deg))
}

/// Fits each of `logs` alone, fills `report.inputs[i].solo` and returns a
/// `joint_fit_log_disagrees` caution for each log the joint model fits worse (module docs).
pub(super) fn check(
    logs: &[LoadedLog],
    settings: &FitSettings,
    report: &mut Report,
) -> Result<Vec<Warning>> {
    let joint = report.model.to_model()?;
    let margin = report.validation.margin;
    let joint_regressors: Vec<String> = joint.regressors.iter().map(|r| r.name.clone()).collect();
    let mut warnings = Vec::new();
    for (i, l) in logs.iter().enumerate() {
        let (solo_report, _) = match fit_logs(std::slice::from_ref(l), settings, 2, &mut |_| {}) {
            Ok(r) => r,
            Err(e) => {
                warnings.push(
                    Warning::info(
                        "joint_fit_log_not_fitted_alone",
                        format!("{} cannot be fitted alone ({}), so the joint fit is not checked against it", l.file_name, e.message),
                    )
                    .at(l.file_name.clone()),
                );
                continue;
            }
        };
        let solo = solo_report.model.to_model()?;
        let mut joint_i = joint.clone();
        joint_i.time_lag_s = report
            .inputs
            .get(i)
            .map_or(joint.time_lag_s, |r| r.time_lag_s);
        let (v_joint, h_joint) = scores(&l.log, &l.field, &joint_i)?;
        let (v_solo, h_solo) = scores(&l.log, &l.field, &solo)?;
        let chosen = solo_report
            .candidates
            .iter()
            .find(|c| c.verdict == "chosen");
        let gap = |f: &dyn Fn(&crate::report::ScoresJson) -> Option<f64>| {
            chosen
                .and_then(|c| Some((f(c.fit.as_ref()?)? - f(c.validation.as_ref()?)?).abs()))
                .unwrap_or(0.0)
        };
        let v_noise = (margin * v_solo).max(gap(&|s| Some(s.vector_rms_nt)));
        let h_noise = (margin * h_solo)
            .max(gap(&|s| s.heading_rms_deg))
            .max(HEADING_FLOOR_DEG);
        let worse_vector = v_joint > v_solo + v_noise;
        let worse_heading = h_joint > h_solo + h_noise;
        if let Some(input) = report.inputs.get_mut(i) {
            input.solo = Some(SoloJson {
                vector_rms_nt: v_solo,
                heading_rms_deg: h_solo,
                joint_vector_rms_nt: v_joint,
                joint_heading_rms_deg: h_joint,
                vector_noise_nt: v_noise,
                heading_noise_deg: h_noise,
                disagrees: worse_vector || worse_heading,
            });
        }
        if !(worse_vector || worse_heading) {
            continue;
        }
        let causes = causes(
            logs,
            i,
            &joint,
            &joint_regressors,
            &solo,
            &solo_report,
            joint_i.time_lag_s,
        );
        warnings.push(
            Warning::caution(
                "joint_fit_log_disagrees",
                format!(
                    "the joint fit is worse on {} than that log's own fit beyond validation noise: vector {v_joint:.0} nT against {v_solo:.0} nT alone (noise {v_noise:.0} nT), heading {h_joint:.2}° against {h_solo:.2}° alone (noise {h_noise:.2}°); {}",
                    l.file_name,
                    if causes.is_empty() {
                        "no single cause found (the calibrations in force, the hard iron, the lag and the regressors agree): fit the logs one by one".to_string()
                    } else {
                        format!("why: {}", causes.join("; "))
                    }
                ),
            )
            .at(l.file_name.clone())
            .with("input", i)
            .with("joint_vector_rms_nt", v_joint)
            .with("solo_vector_rms_nt", v_solo)
            .with("vector_noise_nt", v_noise)
            .with("joint_heading_rms_deg", h_joint)
            .with("solo_heading_rms_deg", h_solo)
            .with("heading_noise_deg", h_noise)
            .with("causes", causes.len()),
        );
    }
    Ok(warnings)
}

/// Why log `i` may disagree with the joint fit, in sentences.
fn causes(
    logs: &[LoadedLog],
    i: usize,
    joint: &Model,
    joint_regressors: &[String],
    solo: &Model,
    solo_report: &Report,
    joint_lag_s: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    let offsets = |l: &LoadedLog| {
        l.log
            .onboard_calibration
            .as_ref()
            .map(|c| nalgebra::Vector3::from(c.offsets_nt))
    };
    if let Some(own) = offsets(&logs[i]) {
        let apart = logs.iter().enumerate().find_map(|(j, other)| {
            let d = (own - offsets(other)?).norm();
            (j != i && d > CALIBRATION_APART_NT).then_some((other, d))
        });
        if let Some((other, d)) = apart {
            out.push(format!(
                "it was recorded with another calibration in force than {} (logged offsets {d:.0} nT apart)",
                other.file_name
            ));
        }
    }
    let d = (solo.h_p_nt - joint.h_p_nt).norm();
    let sigma = solo_report
        .std_errors
        .as_ref()
        .map(|e| nalgebra::Vector3::from(e.h_p).norm())
        .unwrap_or(0.0);
    if d > HARD_IRON_FLOOR_NT && d > HARD_IRON_SIGMAS * sigma {
        out.push(format!(
            "its hard iron alone is {d:.0} nT from the joint one ({:.0} σ): a payload changed, a compass moved, or the logged calibration was undone wrongly",
            if sigma > 0.0 { d / sigma } else { f64::INFINITY }
        ));
    }
    if (solo.time_lag_s - joint_lag_s).abs() > LAG_APART_S {
        out.push(format!(
            "its own lag is {:.1} ms, the joint fit's {:.1} ms",
            1e3 * solo.time_lag_s,
            1e3 * joint_lag_s
        ));
    }
    let solo_regressors: Vec<String> = solo.regressors.iter().map(|r| r.name.clone()).collect();
    if solo_regressors != joint_regressors {
        out.push(format!(
            "alone it takes the regressors [{}], the joint fit [{}]",
            solo_regressors.join(", "),
            joint_regressors.join(", ")
        ));
    }
    out
}
