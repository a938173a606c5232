//! Reading parameter files back, and applying or undoing a calibration from parameters with the
//! log readers' own parameter handling.
//!
//! Formats:
//! - ArduPilot `.param` (MAVProxy, Mission Planner): one `NAME,value` or `NAME value` (space or
//!   tab) per line, `#` comment lines, blank lines ignored.
//! - QGroundControl `.params`: `#` header lines, then tab-separated rows
//!   `vehicle-id  component-id  NAME  value  type`.
//!
//! [`read`] detects the format per line (five fields with two leading integers are a QGC row),
//! so mixed or hand-edited files read too; every line it cannot read is a warning with its line
//! number, never a panic; a file without a single parameter is an error.
//!
//! The calibration a parameter map describes is interpreted by the readers' functions
//! ([`crate::log::dataflash`]'s `ardupilot_calibration`, [`crate::log::ulog`]'s
//! `px4_calibration`: names, defaults, the all-zero `DIA` reset, the scale, the rotation enum and
//! internal/external rule), and applied or undone with the readers' formulas:
//! ArduPilot `logged = M s (r + ofs) + mot`, undone `r = M⁻¹ (logged − mot) / s − ofs`;
//! PX4 `c = R S (Rᵀ r − off)`, undone `r = R (S⁻¹ Rᵀ c + off)` (`r` the raw field in the body
//! frame the reader keeps, nT).

use std::collections::BTreeMap;

pub use super::ardupilot_suffix;
use super::emulate;
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use crate::log::assemble::undo::{ArduPilotUndo, Px4Undo};
use crate::log::{dataflash, ulog, Firmware, Log, OnboardCalibration};
use nalgebra::{Matrix3, Vector3};

const MILLIGAUSS_NT: f64 = 100.0;
const GAUSS_NT: f64 = 1e5;

/// Which layout a parameter file had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamFormat {
    /// `NAME,value` lines.
    ArduPilot,
    /// QGroundControl tab-separated rows.
    Qgc,
}

/// A parameter file: values by name, in file order of first appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamFile {
    pub format: ParamFormat,
    pub values: BTreeMap<String, f64>,
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
}

/// Reads a `.param` or `.params` file.
pub fn read(bytes: &[u8]) -> Result<Parsed<ParamFile>> {
    let text = String::from_utf8_lossy(bytes);
    let mut values = BTreeMap::new();
    let mut warnings = Vec::new();
    let (mut qgc_rows, mut ap_rows) = (0usize, 0usize);
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim().trim_start_matches('\u{feff}');
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = format!("line {}", i + 1);
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let qgc = fields.len() == 5
            && fields[0].parse::<u32>().is_ok()
            && fields[1].parse::<u32>().is_ok();
        let (name, value) = if qgc {
            (fields[2], fields[3])
        } else if fields.len() == 2 {
            (fields[0], fields[1])
        } else {
            warnings.push(Warning::caution("param_line_unreadable", format!(
                    "'{}' is neither NAME,value nor a QGroundControl row (vehicle, component, NAME, value, type); the line is skipped",
                    truncate(line)
                )).at(at));
            continue;
        };
        if !valid_name(name) {
            warnings.push(
                Warning::caution(
                    "param_name_invalid",
                    format!(
                        "'{}' is not a parameter name; the line is skipped",
                        truncate(name)
                    ),
                )
                .at(at),
            );
            continue;
        }
        let Some(v) = value.parse::<f64>().ok().filter(|v| v.is_finite()) else {
            warnings.push(
                Warning::caution(
                    "param_value_invalid",
                    format!(
                        "the value '{}' of {name} is not a finite number; the line is skipped",
                        truncate(value)
                    ),
                )
                .at(at),
            );
            continue;
        };
        if qgc {
            qgc_rows += 1;
        } else {
            ap_rows += 1;
        }
        if let Some(old) = values.insert(name.to_string(), v) {
            if old != v {
                warnings.push(
                    Warning::info(
                        "param_repeated",
                        format!(
                            "{name} appears again ({old} before, {v} here); the last value is used"
                        ),
                    )
                    .at(at)
                    .with("name", &name),
                );
            }
        }
    }
    if values.is_empty() {
        return Err(Error::new(
            ErrorKind::Format,
            "no parameter found: the file has no NAME,value line (ArduPilot .param) and no tab-separated row vehicle, component, NAME, value, type (QGroundControl .params)",
        ));
    }
    Ok(Parsed {
        value: ParamFile {
            format: if qgc_rows > ap_rows {
                ParamFormat::Qgc
            } else {
                ParamFormat::ArduPilot
            },
            values,
        },
        warnings,
    })
}

fn truncate(s: &str) -> String {
    s.chars().take(60).collect()
}

/// ArduPilot compass `k` (0-based) as the DataFlash reader reads its parameters: the matrix
/// `M`, the scale `s` and the offsets in nT.
pub fn ardupilot_calibration(
    params: &BTreeMap<String, f64>,
    k: usize,
) -> (Matrix3<f64>, f64, Vector3<f64>) {
    let (_, m, scale, ofs_mgauss) = dataflash::ardupilot_calibration(params, k);
    (m, scale, ofs_mgauss * MILLIGAUSS_NT)
}

/// Undoes ArduPilot compass `k`'s calibration of one logged sample (`motor_nt` the logged motor
/// compensation), as the DataFlash reader does.
pub fn undo_ardupilot(
    params: &BTreeMap<String, f64>,
    k: usize,
    logged_nt: &Vector3<f64>,
    motor_nt: &Vector3<f64>,
) -> Result<Vector3<f64>> {
    let (m, scale, ofs) = ardupilot_calibration(params, k);
    let m_inv = m.try_inverse().ok_or_else(|| {
        Error::new(
            ErrorKind::Singular,
            "the compass matrix DIA/ODI is singular",
        )
    })?;
    let undo = ArduPilotUndo {
        m_inv,
        scale,
        mot_before_matrix: false,
    };
    Ok(undo.raw(logged_nt, motor_nt, &ofs))
}

/// PX4 slot `k` as the ULog reader reads its parameters: `S`, `R` and the offsets in nT.
pub fn px4_calibration(
    params: &BTreeMap<String, f64>,
    k: usize,
) -> Result<(Matrix3<f64>, Matrix3<f64>, Vector3<f64>)> {
    let (_, s, r, off) = ulog::px4_calibration(params, k, None, true).ok_or_else(|| {
        Error::invalid(format!(
            "the parameters have no CAL_MAG{k}_XOFF/YOFF/ZOFF, so they hold no calibration of slot {k}"
        ))
    })?;
    Ok((s, r, off * GAUSS_NT))
}

/// PX4 slot `k`'s rotation `R` (sensor → body) as the firmware version uses it: the board level
/// adjustment applies to an external magnetometer from 1.12 (an unknown version is current).
pub fn px4_rotation(
    params: &BTreeMap<String, f64>,
    k: usize,
    version: Option<(u32, u32)>,
) -> Option<Matrix3<f64>> {
    let level_external = version.map(|v| v >= (1, 12)).unwrap_or(true);
    ulog::px4_calibration(params, k, None, level_external).map(|(_, _, r, _)| r)
}

/// Undoes PX4 slot `k`'s calibration of one calibrated body-frame sample, as the ULog reader
/// does (the power compensation is not undone, as in the reader).
pub fn undo_px4(
    params: &BTreeMap<String, f64>,
    k: usize,
    calibrated_nt: &Vector3<f64>,
) -> Result<Vector3<f64>> {
    let (s, r, off) = px4_calibration(params, k)?;
    let s_inv = s.try_inverse().ok_or_else(|| {
        Error::new(
            ErrorKind::Singular,
            format!("CAL_MAG{k}_ scale matrix is singular"),
        )
    })?;
    Ok(Px4Undo {
        r,
        s_inv,
        off_nt: off,
    }
    .raw(calibrated_nt))
}

/// The index a calibration's `source` names: `COMPASS_*2` → 1, `CAL_MAG2_` → 2.
pub fn source_index(cal: &OnboardCalibration) -> usize {
    let digits: String = cal.source.chars().filter(|c| c.is_ascii_digit()).collect();
    let n = digits.parse::<usize>().unwrap_or(match cal.firmware {
        Firmware::ArduPilot => 1,
        Firmware::Px4 => 0,
    });
    match cal.firmware {
        Firmware::ArduPilot => n.saturating_sub(1).min(2),
        Firmware::Px4 => n,
    }
}

/// The calibration a log was recorded with, applied again to the log's raw samples as the
/// firmware applies it ([`super::emulate`], loaded with no file: the vehicle's own parameters).
pub struct OnboardApply<'a> {
    bound: Option<emulate::Bound<'a>>,
    /// ArduPilot offsets learned in flight: per sample, the offsets in force minus the
    /// parameters' (added to the raw field before the correction, which adds the offsets first).
    learned_nt: Option<Vec<Vector3<f64>>>,
    note: String,
}

impl<'a> OnboardApply<'a> {
    pub fn new(cal: &OnboardCalibration, log: &'a Log) -> OnboardApply<'a> {
        let k = source_index(cal);
        if cal.firmware == Firmware::Px4 && px4_calibration(&cal.parameters, k).is_err() {
            return OnboardApply {
                bound: None,
                learned_nt: None,
                note: " (its parameters are incomplete; shown as raw)".into(),
            };
        }
        let vehicle = emulate::Vehicle {
            firmware: cal.firmware,
            version: super::version_from(&log.provenance),
            parameters: &cal.parameters,
        };
        let mut loaded = emulate::load(&vehicle, &BTreeMap::new(), k);
        if let Some(b) = cal.online_bias_nt {
            loaded = loaded.with_online_bias(Vector3::from(b));
        }
        let bound = emulate::Bound::new(loaded, log);
        let mut note = match bound.loaded.regressor {
            None if bound.regressor_missing() => {
                " (without its per-motor compensation: the log has no motor outputs or battery voltage for it)".to_string()
            }
            Some(kind) if bound.regressor_missing() => format!(
                " (without its {} compensation: the log has no {} column)",
                match cal.firmware {
                    Firmware::ArduPilot => "motor",
                    Firmware::Px4 => "power",
                },
                kind.name()
            ),
            Some(kind) => format!(
                " (with its {} compensation × {})",
                match cal.firmware {
                    Firmware::ArduPilot => "motor",
                    Firmware::Px4 => "power",
                },
                kind.name()
            ),
            None => String::new(),
        };
        for n in &bound.loaded.notes {
            note.push_str(&format!("; {n}"));
        }
        if let Some(b) = cal.online_bias_nt {
            note.push_str(&format!(
                "; less the online bias {:.0}, {:.0}, {:.0} nT PX4 subtracted in flight",
                b[0], b[1], b[2]
            ));
        }
        let learned_nt = learned_offsets(cal, k, log);
        if learned_nt.is_some() {
            note.push_str(
                "; with the offsets logged with each sample, as they were learned in flight",
            );
        }
        OnboardApply {
            bound: Some(bound),
            learned_nt,
            note,
        }
    }

    /// The calibrated field of raw sample `k`.
    #[inline]
    pub fn apply(&self, k: usize, raw_nt: &Vector3<f64>) -> Vector3<f64> {
        match (&self.bound, &self.learned_nt) {
            (Some(b), Some(d)) => b.apply(k, &(raw_nt + d[k])),
            (Some(b), None) => b.apply(k, raw_nt),
            (None, _) => *raw_nt,
        }
    }

    /// What the application includes or leaves out, for the row's label.
    pub fn note(&self) -> &str {
        &self.note
    }
}

/// Per sample of `log`, the ArduPilot offsets in force (the last of
/// [`OnboardCalibration::offsets_in_flight_nt`] at or before the sample's time) minus compass
/// `k`'s `COMPASS_OFS` parameters; `None` when they never changed.
fn learned_offsets(cal: &OnboardCalibration, k: usize, log: &Log) -> Option<Vec<Vector3<f64>>> {
    let schedule = &cal.offsets_in_flight_nt;
    if cal.firmware != Firmware::ArduPilot || schedule.is_empty() {
        return None;
    }
    let (_, _, param_nt) = ardupilot_calibration(&cal.parameters, k);
    Some(
        log.time_s
            .iter()
            .map(|t| {
                let at = schedule.partition_point(|(from, _)| from <= t).max(1) - 1;
                Vector3::from(schedule[at].1) - param_nt
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_layouts_and_bad_lines() {
        let text = b"# header\nCOMPASS_OFS_X,12.5\nCOMPASS_DIA_X 1.01\n1\t1\tCAL_MAG0_XOFF\t0.0123\t9\nbad line here x\nNAME,notanumber\nna-me,1\n\n";
        let p = read(text).unwrap();
        assert_eq!(p.value.values["COMPASS_OFS_X"], 12.5);
        assert_eq!(p.value.values["COMPASS_DIA_X"], 1.01);
        assert_eq!(p.value.values["CAL_MAG0_XOFF"], 0.0123);
        assert_eq!(p.warnings.len(), 3);
        assert_eq!(p.warnings[0].location.as_deref(), Some("line 5"));
        assert!(read(b"# only comments\n").is_err());
        assert!(read(&[0xff, 0xfe, 0x00]).is_err());
    }

    #[test]
    fn random_bytes_and_mutated_files_never_panic() {
        let mut rng = crate::rng::Rng::new(11);
        let seed = b"# c\nCOMPASS_OFS_X,12.5\n1\t1\tCAL_MAG0_XOFF\t0.01\t9\n".to_vec();
        for round in 0..2000 {
            let mut bytes = if round % 2 == 0 {
                seed.clone()
            } else {
                Vec::new()
            };
            let n = (rng.uniform() * 64.0) as usize;
            for _ in 0..n {
                let b = (rng.uniform() * 256.0) as u8;
                let at = (rng.uniform() * (bytes.len() + 1) as f64) as usize;
                bytes.insert(at.min(bytes.len()), b);
            }
            // Either parameters with warnings or an error; never a panic.
            if let Ok(p) = read(&bytes) {
                assert!(!p.value.values.is_empty());
            }
        }
    }

    #[test]
    fn ardupilot_undo_inverts_the_firmware_formula() {
        let mut p = BTreeMap::new();
        for (n, v) in [
            ("COMPASS_OFS2_X", 120.0),
            ("COMPASS_OFS2_Y", -40.0),
            ("COMPASS_OFS2_Z", 7.0),
            ("COMPASS_DIA2_X", 1.02),
            ("COMPASS_DIA2_Y", 0.97),
            ("COMPASS_DIA2_Z", 1.0),
            ("COMPASS_ODI2_X", 0.01),
            ("COMPASS_ODI2_Y", -0.02),
            ("COMPASS_ODI2_Z", 0.005),
            ("COMPASS_SCALE2", 1.1),
        ] {
            p.insert(n.to_string(), v);
        }
        let raw = Vector3::new(20000.0, -3000.0, 40000.0);
        let (m, s, ofs) = ardupilot_calibration(&p, 1);
        let mot = Vector3::new(30.0, -10.0, 5.0);
        let logged = m * ((raw + ofs) * s) + mot;
        assert!((undo_ardupilot(&p, 1, &logged, &mot).unwrap() - raw).norm() < 1e-9);
        assert_eq!(ofs, Vector3::new(12000.0, -4000.0, 700.0));
    }
}
