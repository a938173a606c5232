//! The verdict on the file a pilot would load: `load`, `review` or `do_not_load`, with the
//! measured reasons.
//!
//! Inputs (all measured on the log, on the same samples): the flown calibration and the loadable
//! file, both as the firmware applies them ([`super::emulate`]); the fitted model's heading RMS
//! (the best this magnetometer can do against the attitude); the written parameters. The rule
//! (each reason has a stable `code`; the grade is the worst reason's):
//!
//! | code | when | grade |
//! |---|---|---|
//! | `loadable_worse_than_flown` | loadable vector RMS > 1.1 × flown, or heading RMS > flown + 1° | `do_not_load` |
//! | `not_better_than_flown` | loadable vector RMS ≥ flown, or heading RMS > flown + 0.1° | `review` |
//! | `heading_error_high` | loadable heading RMS > 5° (`do_not_load`), > 2° (`review`) | |
//! | `attitude_not_followed` | the fitted model itself leaves > 10° heading RMS: the field does not turn with the attitude | `do_not_load` |
//! | `beyond_arming_limit` | ArduPilot \|OFS\| > `COMPASS_OFFS_MAX` (1800 mGauss by default); PX4 a scale outside 0.1–3.0 | `do_not_load` |
//! | `implausible_parameter` | ArduPilot DIA outside 0.8–1.2, \|ODI\| > 0.2, \|OFS\| > 1500 mGauss, SCALE outside 0.8–1.2 (MAGFit's bounds) | `review` |
//! | `loss_not_measured` | no log to measure the file on | `review` |
//! | `no_loadable_file` | no file can be written (a reflection, a singular matrix) | `do_not_load` |
//!
//! Without any reason the grade is `load`.

use std::collections::BTreeMap;

use super::score::ScoreRow;
use super::Param;
use crate::error::WarningKind;
use crate::log::Firmware;

/// The three grades, from best to worst.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Grade {
    Load,
    Review,
    DoNotLoad,
}

impl Grade {
    /// The serialised name: `"load"`, `"review"` or `"do_not_load"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Grade::Load => "load",
            Grade::Review => "review",
            Grade::DoNotLoad => "do_not_load",
        }
    }
}

/// One measured reason for the grade. Its kind says the grade it gives: `info` none (`load`),
/// `caution` `review`, `fault` `do_not_load`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reason {
    pub code: String,
    pub kind: WarningKind,
    pub message: String,
    pub values: BTreeMap<String, serde_json::Value>,
}

impl Reason {
    /// The grade this reason gives.
    pub fn grade(&self) -> Grade {
        match self.kind {
            WarningKind::Info => Grade::Load,
            WarningKind::Caution => Grade::Review,
            WarningKind::Fault => Grade::DoNotLoad,
        }
    }
}

/// A score that was not finite is written as `null` (see [`crate::report`]); it is read back
/// as NaN.
fn nan_when_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Vector, magnitude and heading RMS on the verdict's samples.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    #[serde(deserialize_with = "nan_when_null")]
    pub vector_rms_nt: f64,
    #[serde(deserialize_with = "nan_when_null")]
    pub magnitude_rms_nt: f64,
    #[serde(deserialize_with = "nan_when_null")]
    pub heading_rms_deg: f64,
    pub samples: usize,
}

impl From<&ScoreRow> for Scores {
    fn from(r: &ScoreRow) -> Scores {
        Scores {
            vector_rms_nt: r.vector_rms_nt,
            magnitude_rms_nt: r.magnitude_rms_nt,
            heading_rms_deg: r.heading_rms_deg,
            samples: r.samples,
        }
    }
}

/// The firmware the file is for.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FirmwareId {
    pub name: String,
    pub version: Option<String>,
    pub decided_by: String,
}

/// The verdict (the report's `verdict`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    pub grade: Grade,
    pub reasons: Vec<Reason>,
    pub flown: Option<Scores>,
    pub loadable: Option<Scores>,
    pub firmware: Option<FirmwareId>,
    /// Which samples the scores are on, in words.
    pub samples: String,
}

/// The loadable file against the flown calibration worse than this factor in vector RMS is
/// `do_not_load`.
pub const WORSE_FACTOR: f64 = 1.1;
/// … or worse than this in heading RMS, degrees.
pub const WORSE_HEADING_DEG: f64 = 1.0;
/// Not better by this much heading is `review` (a tenth of a degree, below what a heading is
/// read to).
pub const NOT_BETTER_HEADING_DEG: f64 = 0.1;
/// Heading RMS of the loadable file above which the grade is `review`, and `do_not_load`.
pub const HEADING_REVIEW_DEG: f64 = 2.0;
pub const HEADING_REFUSE_DEG: f64 = 5.0;
/// The fitted model's heading RMS above which the magnetometer does not follow the attitude.
pub const NOT_FOLLOWING_DEG: f64 = 10.0;

/// What the verdict is computed from.
pub struct Inputs<'a> {
    pub firmware: Option<FirmwareId>,
    pub firmware_kind: Option<Firmware>,
    pub flown: Option<&'a ScoreRow>,
    pub loadable: Option<&'a ScoreRow>,
    /// The fitted model's heading RMS on the log, degrees.
    pub model_heading_rms_deg: Option<f64>,
    pub params: &'a [Param],
    /// The vehicle's parameters (for `COMPASS_OFFS_MAX`).
    pub vehicle_parameters: &'a BTreeMap<String, f64>,
    pub samples: String,
}

fn reason(code: &str, grade: Grade, message: String, values: &[(&str, f64)]) -> Reason {
    Reason {
        code: code.to_string(),
        kind: match grade {
            Grade::Load => WarningKind::Info,
            Grade::Review => WarningKind::Caution,
            Grade::DoNotLoad => WarningKind::Fault,
        },
        message,
        values: values
            .iter()
            .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
            .collect(),
    }
}

/// The verdict by the rule of the module docs.
pub fn judge(i: &Inputs<'_>) -> Verdict {
    let mut reasons = Vec::new();
    match (i.flown, i.loadable) {
        (Some(f), Some(l)) => {
            let v = [
                ("flown_vector_rms_nt", f.vector_rms_nt),
                ("loadable_vector_rms_nt", l.vector_rms_nt),
                ("flown_heading_rms_deg", f.heading_rms_deg),
                ("loadable_heading_rms_deg", l.heading_rms_deg),
            ];
            if l.vector_rms_nt > WORSE_FACTOR * f.vector_rms_nt
                || l.heading_rms_deg > f.heading_rms_deg + WORSE_HEADING_DEG
            {
                reasons.push(reason("loadable_worse_than_flown", Grade::DoNotLoad, format!(
                    "as the firmware loads it, the file is worse than the calibration the vehicle flew with: {:.0} nT / {:.2}° against {:.0} nT / {:.2}°; keep the flown calibration",
                    l.vector_rms_nt, l.heading_rms_deg, f.vector_rms_nt, f.heading_rms_deg
                ), &v));
            } else if !(l.vector_rms_nt < f.vector_rms_nt)
                || l.heading_rms_deg > f.heading_rms_deg + NOT_BETTER_HEADING_DEG
            {
                reasons.push(reason("not_better_than_flown", Grade::Review, format!(
                    "as the firmware loads it, the file is not better than the calibration the vehicle flew with: {:.0} nT / {:.2}° against {:.0} nT / {:.2}°",
                    l.vector_rms_nt, l.heading_rms_deg, f.vector_rms_nt, f.heading_rms_deg
                ), &v));
            }
        }
        (_, None) => reasons.push(reason(
            "loss_not_measured",
            Grade::Review,
            "the file was not measured on a log (none given or readable): its loss against the model and the flown calibration is not known".into(),
            &[],
        )),
        (None, Some(_)) => {}
    }
    if let Some(l) = i.loadable {
        let h = l.heading_rms_deg;
        let grade = if h > HEADING_REFUSE_DEG {
            Some(Grade::DoNotLoad)
        } else if h > HEADING_REVIEW_DEG {
            Some(Grade::Review)
        } else {
            None
        };
        if let Some(g) = grade {
            reasons.push(reason(
                "heading_error_high",
                g,
                format!("as the firmware loads it, the file leaves {h:.2}° heading RMS on the log"),
                &[("loadable_heading_rms_deg", h)],
            ));
        }
    }
    if let Some(h) = i.model_heading_rms_deg.filter(|h| *h > NOT_FOLLOWING_DEG) {
        reasons.push(reason(
            "attitude_not_followed",
            Grade::DoNotLoad,
            format!("even the fitted model leaves {h:.1}° heading RMS: this magnetometer's field does not turn with the attitude (a wrong orientation, a disturbed or wrongly chosen magnetometer, or an attitude that is not this vehicle's)"),
            &[("model_heading_rms_deg", h)],
        ));
    }
    parameter_reasons(i, &mut reasons);
    let grade = reasons
        .iter()
        .map(Reason::grade)
        .max()
        .unwrap_or(Grade::Load);
    Verdict {
        grade,
        reasons,
        flown: i.flown.map(Scores::from),
        loadable: i.loadable.map(Scores::from),
        firmware: i.firmware.clone(),
        samples: i.samples.clone(),
    }
}

/// The verdict when no file can be written at all (a reflection, a singular matrix, a form the
/// firmware cannot hold): `do_not_load` with the reason.
pub fn refused(firmware: Option<FirmwareId>, message: String) -> Verdict {
    Verdict {
        grade: Grade::DoNotLoad,
        reasons: vec![reason("no_loadable_file", Grade::DoNotLoad, message, &[])],
        flown: None,
        loadable: None,
        firmware,
        samples: "none".into(),
    }
}

/// The arming limits and the plausibility bounds of the written parameters.
fn parameter_reasons(i: &Inputs<'_>, reasons: &mut Vec<Reason>) {
    let get = |suffix: &str| -> Vec<(&str, f64)> {
        i.params
            .iter()
            .filter(|p| p.name.contains(suffix))
            .map(|p| (p.name.as_str(), p.value))
            .collect()
    };
    match i.firmware_kind {
        Some(Firmware::ArduPilot) => {
            let ofs = get("COMPASS_OFS");
            let len = ofs.iter().map(|(_, v)| v * v).sum::<f64>().sqrt();
            let max = i
                .vehicle_parameters
                .get("COMPASS_OFFS_MAX")
                .copied()
                .unwrap_or(1800.0);
            if len > max {
                reasons.push(reason("beyond_arming_limit", Grade::DoNotLoad, format!(
                    "the offsets' length {len:.0} mGauss exceeds COMPASS_OFFS_MAX ({max:.0}): the vehicle will refuse to arm"
                ), &[("offset_length_mgauss", len), ("offs_max_mgauss", max)]));
            }
            let mut implausible = Vec::new();
            for (name, v) in get("COMPASS_") {
                let bad = if name.starts_with("COMPASS_DIA") {
                    !(0.8..=1.2).contains(&v)
                } else if name.starts_with("COMPASS_ODI") {
                    v.abs() > 0.2
                } else if name.starts_with("COMPASS_OFS") {
                    v.abs() > 1500.0
                } else if name.starts_with("COMPASS_SCALE") {
                    v != 0.0 && !(0.8..=1.2).contains(&v)
                } else {
                    false
                };
                if bad {
                    implausible.push((name, v));
                }
            }
            if !implausible.is_empty() {
                reasons.push(reason(
                    "implausible_parameter",
                    Grade::Review,
                    format!(
                        "{} outside what ArduPilot's MAGFit calls plausible (DIA 0.8–1.2, |ODI| ≤ 0.2, |OFS| ≤ 1500, SCALE 0.8–1.2)",
                        implausible
                            .iter()
                            .map(|(n, v)| format!("{n} = {v:.4}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    &implausible,
                ));
            }
        }
        Some(Firmware::Px4) => {
            let bad: Vec<(&str, f64)> = get("SCALE")
                .into_iter()
                .filter(|(_, v)| !(0.1..=3.0).contains(v))
                .collect();
            if !bad.is_empty() {
                reasons.push(reason(
                    "beyond_arming_limit",
                    Grade::DoNotLoad,
                    format!(
                        "{} outside 0.1–3.0, which PX4 does not accept",
                        bad.iter()
                            .map(|(n, v)| format!("{n} = {v:.4}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    &bad,
                ));
            }
        }
        None => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(v: f64, h: f64) -> ScoreRow {
        ScoreRow {
            kind: String::new(),
            label: String::new(),
            vector_rms_nt: v,
            magnitude_rms_nt: v / 2.0,
            heading_rms_deg: h,
            samples: 100,
        }
    }

    fn inputs<'a>(
        flown: Option<&'a ScoreRow>,
        loadable: Option<&'a ScoreRow>,
        params: &'a [Param],
        vehicle: &'a BTreeMap<String, f64>,
    ) -> Inputs<'a> {
        Inputs {
            firmware: None,
            firmware_kind: Some(Firmware::ArduPilot),
            flown,
            loadable,
            model_heading_rms_deg: Some(0.5),
            params,
            vehicle_parameters: vehicle,
            samples: String::new(),
        }
    }

    #[test]
    fn each_grade_is_reached_by_its_measured_reason() {
        let empty = BTreeMap::new();
        let (f, better, same, worse) = (
            row(1000.0, 1.0),
            row(500.0, 0.8),
            row(1000.0, 1.0),
            row(1200.0, 1.0),
        );
        let g = |fl, l, p: &[Param]| judge(&inputs(fl, l, p, &empty)).grade;
        assert_eq!(g(Some(&f), Some(&better), &[]), Grade::Load);
        assert_eq!(g(Some(&f), Some(&same), &[]), Grade::Review);
        assert_eq!(g(Some(&f), Some(&worse), &[]), Grade::DoNotLoad);
        assert_eq!(g(Some(&f), None, &[]), Grade::Review);
        let heading = row(500.0, 3.0);
        let flown_bad = row(1000.0, 2.5);
        assert_eq!(g(Some(&flown_bad), Some(&heading), &[]), Grade::Review);
        let big = [Param::real("COMPASS_OFS_X", 1900.0)];
        assert_eq!(g(Some(&f), Some(&better), &big), Grade::DoNotLoad);
        let odd = [Param::real("COMPASS_DIA_X", 1.3)];
        let v = judge(&inputs(Some(&f), Some(&better), &odd, &empty));
        assert_eq!(
            (v.grade, v.reasons[0].code.as_str()),
            (Grade::Review, "implausible_parameter")
        );
        let mut i = inputs(Some(&f), Some(&better), &[], &empty);
        i.model_heading_rms_deg = Some(18.5);
        assert_eq!(judge(&i).reasons[0].code, "attitude_not_followed");
        assert_eq!(judge(&i).grade, Grade::DoNotLoad);
    }
}
