//! The sanity verdict of one input: is the field the magnetometer measured the earth's field, in
//! the unit and the frame the reader assumed?
//!
//! Three checks, each on the raw field rotated into NED with the attitude (`C_nb H_o`) against
//! the reference `H_n` the fit uses (or, before a fit, the field the site should have):
//!
//! - **unit:** the field ratio `ρ = median |C_nb H_o| / median |H_n|`. A wrong unit is a factor of
//!   10 or more (1 mG = 100 nT, 1 µT = 1000 nT, 1 G = 100 000 nT), so `ρ` outside
//!   `[1/UNIT_RATIO_FAULT, UNIT_RATIO_FAULT]` is a fault. Without a reference the median
//!   intensity is compared with the earth's range instead.
//! - **inclination gap:** `|I_measured − I_reference|`, with `I = atan2(B_down, |B_horizontal|)`
//!   the median inclination. A wrong mounting rotation or attitude convention turns the field by
//!   tens of degrees (fault past [`INCLINATION_FAULT_DEG`]); hard and soft iron of the size real
//!   flights show move it by less (caution past [`INCLINATION_CAUTION_DEG`]).
//! - **field ratio:** `ρ` outside `[1/FIELD_RATIO_CAUTION, FIELD_RATIO_CAUTION]` but within the
//!   unit's bounds is strong interference or a wrong reference (caution).
//!
//! The grade is the worst of the three: `ok`, `caution` or `fault`. This module holds the one set
//! of constants: the report's `inputs[i].sanity`, the fit's `inclination_mismatch` warning, the
//! inspection's note and the page's sanity line (before a fit, through the wasm `sanity` call) all
//! come from [`judge`].

use crate::error::Warning;
use crate::log::Log;
use crate::reference::ReferenceField;
use nalgebra::Vector3;
use serde::Serialize;

/// A field ratio past which (or below whose inverse) the unit is taken as wrong: the nearest
/// wrong unit is a factor of 10 away, the strongest interference on a real flight well under 3.
pub const UNIT_RATIO_FAULT: f64 = 3.0;
/// A field ratio past which (or below whose inverse) the interference is strong or the
/// reference wrong: more than the 20 % hard and soft iron the fits find on real flights.
pub const FIELD_RATIO_CAUTION: f64 = 1.25;
/// The inclination gap, degrees, past which the axes or the attitude do not belong together:
/// larger than the dipole approximation's error and than any real local anomaly, far smaller
/// than a wrong mounting rotation (a multiple of 45° or 90°).
pub const INCLINATION_FAULT_DEG: f64 = 20.0;
/// The inclination gap, degrees, past which the page says so: hard iron of 15 % of the field
/// turns the raw field by up to `asin 0.15 ≈ 8.6°`, so a larger gap is worth a look (a tilted
/// mounting, a strong magnetised part), although the fit may well absorb it.
pub const INCLINATION_CAUTION_DEG: f64 = 10.0;
/// The earth's field at the surface lies between about 22 000 and 67 000 nT; with a margin, the
/// range a median intensity read in the right unit falls in when there is no reference.
pub const EARTH_FIELD_NT: [f64; 2] = [20_000.0, 70_000.0];
/// The samples the medians are taken over: an even subsample of at most this many (the count the
/// fit's former inclination check used), which fixes a median direction to far better than the
/// degrees this check looks for.
pub const SANITY_SAMPLES: usize = 50_000;

/// `ok`, `caution` or `fault`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Grade {
    Ok,
    Caution,
    Fault,
}

/// What was measured: the median intensity and inclination of the raw field in NED.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, Default)]
pub struct Measured {
    pub intensity_nt: f64,
    pub inclination_deg: f64,
}

/// The sanity verdict of one input (the report's `inputs[i].sanity`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Sanity {
    pub grade: Grade,
    /// Whether the intensity is the earth's in the unit read.
    pub unit_ok: bool,
    /// `|I_measured − I_reference|`, degrees (`None` without a reference).
    pub inclination_gap_deg: Option<f64>,
    /// `median |C_nb H_o| / median |H_n|` (`None` without a reference).
    pub field_ratio: Option<f64>,
    pub measured: Measured,
    /// The reference's median intensity and inclination (`None` without a reference).
    pub expected: Option<Measured>,
    /// The verdict in one or two sentences, for the page and the CLI alike.
    pub message: String,
}

impl Sanity {
    /// The fit's warning when the axes and the attitude do not belong together (a fault-sized
    /// inclination gap), coded `inclination_mismatch`.
    pub fn inclination_warning(&self) -> Option<Warning> {
        let (gap, expected) = (self.inclination_gap_deg?, self.expected?);
        (gap > INCLINATION_FAULT_DEG).then(|| {
            let (i_raw, i_ref) = (self.measured.inclination_deg, expected.inclination_deg);
            Warning::fault("inclination_mismatch", format!(
                "the raw magnetometer rotated with the attitude has a median inclination of {i_raw:.1}° where the reference has {i_ref:.1}°: the magnetometer's axes or mounting rotation do not match the attitude (or the unit/frame mapping is wrong); the fit absorbs a fixed rotation into A_sm, but check the sensor orientation"
            ))
            .with("inclination_raw_deg", i_raw)
            .with("inclination_reference_deg", i_ref)
            .with("inclination_gap_deg", gap)
        })
    }
}

/// The inclination of a NED vector, degrees (positive down).
fn inclination_deg(v: &Vector3<f64>) -> f64 {
    v.z.atan2(v.x.hypot(v.y)).to_degrees()
}

/// The medians of a log's raw field in NED and of its reference, over an even subsample of at
/// most [`SANITY_SAMPLES`] samples with both finite.
pub fn measure(log: &Log, field: &ReferenceField) -> (Measured, Option<Measured>) {
    let len = log.mag_body_nt.len().min(log.q_ned_from_body.len());
    let step = len.div_ceil(SANITY_SAMPLES).max(1);
    let (mut fm, mut im, mut fr, mut ir) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for k in (0..len).step_by(step) {
        let raw = log.q_ned_from_body[k] * log.mag_body_nt[k];
        if !raw.iter().all(|v| v.is_finite()) || raw.norm() == 0.0 {
            continue;
        }
        fm.push(raw.norm());
        im.push(inclination_deg(&raw));
        let r = field.at(k);
        if r.iter().all(|v| v.is_finite()) && r.norm() > 0.0 {
            fr.push(r.norm());
            ir.push(inclination_deg(&r));
        }
    }
    let median = crate::log::units::median;
    let measured = Measured {
        intensity_nt: median(&fm),
        inclination_deg: median(&im),
    };
    let expected = (!fr.is_empty()).then(|| Measured {
        intensity_nt: median(&fr),
        inclination_deg: median(&ir),
    });
    (measured, expected)
}

/// The verdict of a log against its reference.
pub fn of_log(log: &Log, field: &ReferenceField) -> Sanity {
    let (measured, expected) = measure(log, field);
    judge(measured, expected)
}

/// The verdict on a measured field against the expected one (`None`: no reference known).
pub fn judge(measured: Measured, expected: Option<Measured>) -> Sanity {
    let f = measured.intensity_nt;
    let Some(e) = expected.filter(|e| e.intensity_nt > 0.0 && e.intensity_nt.is_finite()) else {
        let unit_ok = f >= EARTH_FIELD_NT[0] && f <= EARTH_FIELD_NT[1];
        let message = if !f.is_finite() {
            "No sample has a finite field and attitude, so the unit cannot be checked.".to_string()
        } else if unit_ok {
            format!("The median intensity, {f:.0} nT, is within the earth's range (about 22 000 to 67 000 nT); without a reference the inclination is not checked.")
        } else {
            format!("The median intensity, {f:.0} nT, is outside the earth's range (about 22 000 to 67 000 nT): the magnetometer unit is probably wrong (1 mG = 100 nT, 1 µT = 1000 nT, 1 G = 100 000 nT).")
        };
        return Sanity {
            grade: if unit_ok { Grade::Ok } else { Grade::Fault },
            unit_ok,
            inclination_gap_deg: None,
            field_ratio: None,
            measured,
            expected: None,
            message,
        };
    };
    let ratio = f / e.intensity_nt;
    let gap = (measured.inclination_deg - e.inclination_deg).abs();
    let unit_ok = ratio.is_finite() && (1.0 / UNIT_RATIO_FAULT..=UNIT_RATIO_FAULT).contains(&ratio);
    let strong = !(1.0 / FIELD_RATIO_CAUTION..=FIELD_RATIO_CAUTION).contains(&ratio);
    let (grade, message) = if !unit_ok {
        (Grade::Fault, format!("The measured field is {ratio:.2} times the expected one: the magnetometer unit is probably wrong (1 mG = 100 nT, 1 µT = 1000 nT, 1 G = 100 000 nT)."))
    } else if gap > INCLINATION_FAULT_DEG {
        (Grade::Fault, format!("The measured field dips {gap:.1}° away from the expected inclination: the magnetometer's axes or mounting rotation, or the attitude convention, probably do not match."))
    } else if gap > INCLINATION_CAUTION_DEG {
        (Grade::Caution, format!("The measured field dips {gap:.1}° away from the expected inclination: more than hard and soft iron usually turn it (up to about {INCLINATION_CAUTION_DEG:.0}°), so check the magnetometer's mounting rotation; a fit can absorb a fixed tilt, but it needs varied attitudes to do so."))
    } else if strong {
        (Grade::Caution, format!("The measured field is {ratio:.2} times the expected one, more than 25 % off: strong interference, or a wrong unit or reference."))
    } else {
        (Grade::Ok, format!("The measured field matches the expected one: {ratio:.2} times its intensity, inclination {gap:.1}° apart."))
    };
    Sanity {
        grade,
        unit_ok,
        inclination_gap_deg: Some(gap),
        field_ratio: Some(ratio),
        measured,
        expected: Some(e),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(intensity_nt: f64, inclination_deg: f64) -> Measured {
        Measured {
            intensity_nt,
            inclination_deg,
        }
    }

    #[test]
    fn grades_follow_the_constants() {
        let e = Some(m(50_000.0, 60.0));
        assert_eq!(judge(m(51_000.0, 62.0), e).grade, Grade::Ok);
        // The case: a 17.6° gap must not read "matches".
        let s = judge(m(50_000.0, 77.6), e);
        assert_eq!(s.grade, Grade::Caution);
        assert!(!s.message.contains("matches"), "{}", s.message);
        assert!((s.inclination_gap_deg.unwrap() - 17.6).abs() < 1e-9);
        assert_eq!(judge(m(50_000.0, 85.0), e).grade, Grade::Fault);
        assert!(judge(m(50_000.0, 85.0), e).inclination_warning().is_some());
        assert!(judge(m(50_000.0, 77.6), e).inclination_warning().is_none());
        // A unit of µT read as nT: a thousandth of the field.
        let unit = judge(m(50.0, 60.0), e);
        assert_eq!((unit.grade, unit.unit_ok), (Grade::Fault, false));
        assert_eq!(judge(m(65_000.0, 60.0), e).grade, Grade::Caution);
        // Without a reference: the earth's range only.
        assert_eq!(judge(m(48_000.0, 10.0), None).grade, Grade::Ok);
        assert_eq!(judge(m(480.0, 10.0), None).grade, Grade::Fault);
    }

    #[test]
    fn a_log_is_measured_in_ned() {
        // A level vehicle turning: the raw field is the reference in the body frame, so the
        // medians are the reference's and the verdict is ok.
        let r = Vector3::new(20_000.0, 1_000.0, 45_000.0);
        let n = 1_000;
        let q: Vec<_> = (0..n)
            .map(|k| nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.1, k as f64 * 0.01))
            .collect();
        let log = Log {
            time_s: (0..n).map(|k| k as f64).collect(),
            mag_body_nt: q.iter().map(|q| q.inverse_transform_vector(&r)).collect(),
            q_ned_from_body: q,
            ..Default::default()
        };
        let s = of_log(&log, &ReferenceField::Constant(r));
        assert_eq!(s.grade, Grade::Ok);
        assert!(s.inclination_gap_deg.unwrap() < 1e-9);
        assert!((s.field_ratio.unwrap() - 1.0).abs() < 1e-12);
        assert!((s.measured.inclination_deg - inclination_deg(&r)).abs() < 1e-9);
    }
}
