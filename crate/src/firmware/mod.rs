//! The fitted model as autopilot firmware parameters: the mapping, what it loses, and the files.
//!
//! ## The firmware form
//! ArduPilot and PX4 both hold a calibration of the same shape (see `FIRMWARE.md` beside the
//! project for the sources): a rotation of the sensor axes, then a **symmetric** matrix applied
//! to the offset-corrected field, plus **one** interference term. Written in our body frame (the
//! frame the log's attitude and [`crate::log::Log::mag_body_nt`] use, nT) every exportable
//! calibration is a [`FirmwareForm`]
//!
//! ```text
//! Ĥ = M · (Q · m − h) + w · r
//! ```
//!
//! with `Q` a rotation the firmware applies before the correction (identity unless an external
//! compass gets a new orientation), `M` symmetric positive definite, `h` the offset, `w` the
//! output-side coefficient of one regressor `r` (battery current in A or throttle 0–1). Our model
//! compensates as `L (m − H_p − Σ K_j r_j)`, `L = A_sm⁻¹`.
//!
//! ## The mapping (polar decomposition)
//! `L = U · P = S · U` with `P`, `S` symmetric positive definite and `U` a rotation (the same `U`
//! in both; computed from the SVD `L = W Σ Vᵀ` as `U = W Vᵀ`, `P = V Σ Vᵀ`, `S = W Σ Wᵀ`):
//!
//! - **with the rotation** (an external compass): `Q = U`, `M = S`, `h = U H_p`, `w = −L K`.
//!   Then `M (Q m − h) + w r = S U (m − H_p) − L K r = L (m − H_p − K r)`: exact.
//! - **without** (an internal compass, whose axes follow the board): `Q = I`, `M = P`, `h = H_p`,
//!   `w = −P K`. The output is `Uᵀ` times the model's: magnitude exact, a fixed rotation of
//!   `θ = acos((tr U − 1)/2)` left over.
//!
//! What the form can never hold: a reflection (`det L < 0`, refused: the axes are mis-wired or the
//! orientation is wrong), a time lag, a second regressor, a regressor other than current or
//! throttle, and the reference rotation `ψ` (a property of the reference or the attitude's
//! heading, not of the magnetometer). Where the model needs any of these, [`refit`] fits the best
//! form directly on the log and [`score`] measures the difference.
//!
//! ## Submodules
//! - [`orientation`]: the firmwares' rotation enums and the orientation check.
//! - [`ardupilot`]: the `.param` writer; [`px4`]: the QGroundControl `.params` writer.
//! - [`params`]: reading both files back, undoing them with the readers' own parameter handling.
//! - [`refit`]: the least-squares fit of the firmware form; [`score`]: metrics and loss.
//! - [`export`](mod@export): the entry point the CLI and the page call.

use crate::error::{Error, ErrorKind, Result};
use crate::model::Model;
use nalgebra::{Matrix3, Vector3};

pub use crate::attitude::rotation_angle_rad;

pub mod ardupilot;
pub mod compasses;
pub mod emulate;
pub mod export;
pub mod orientation;
pub mod params;
pub mod px4;
pub mod refit;
pub mod score;
pub mod verdict;

pub use export::{export, export_bytes, firmware_from_name, ExportData, ExportOutput};

/// The ArduPilot parameter suffix of compass index `k` (0-based): `""`, `"2"`, `"3"`.
pub fn ardupilot_suffix(k: usize) -> String {
    if k == 0 {
        String::new()
    } else {
        (k + 1).to_string()
    }
}

/// The firmware version `(major, minor)` in a provenance line such as
/// `… (ArduCopter V4.3.7 (…))`, `PX4 v1.14.0` or `PX4 ULog, PX4 1.9.0`.
pub fn version_from(provenance: &[String]) -> Option<(u32, u32)> {
    let parse = |rest: &str| -> Option<(u32, u32)> {
        let mut parts = rest.split(|c: char| !c.is_ascii_digit());
        let a = parts.next()?;
        let b = parts.next()?;
        if a.is_empty() || b.is_empty() || !rest[a.len()..].starts_with('.') {
            return None;
        }
        Some((a.parse().ok()?, b.parse().ok()?))
    };
    for line in provenance.iter().take(3) {
        for (i, c) in line.char_indices() {
            let boundary = line[..i]
                .chars()
                .next_back()
                .map(|p| !p.is_ascii_alphanumeric())
                .unwrap_or(true);
            if (c == 'V' || c == 'v') && boundary {
                if let Some(v) = parse(&line[i + 1..]) {
                    return Some(v);
                }
            }
            if line[i..].starts_with("PX4 ") {
                if let Some(v) = parse(&line[i + 4..]) {
                    return Some(v);
                }
            }
        }
    }
    None
}

/// The regressors firmware can take, by the names the readers give them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RegressorKind {
    /// Battery current, A (`battery_current_a`).
    Current,
    /// Throttle, 0–1 (`throttle`).
    Throttle,
}

impl RegressorKind {
    /// The kind of a regressor name, or `None` when no firmware can take it.
    pub fn from_name(name: &str) -> Option<RegressorKind> {
        match name {
            "battery_current_a" => Some(RegressorKind::Current),
            "throttle" => Some(RegressorKind::Throttle),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            RegressorKind::Current => "battery_current_a",
            RegressorKind::Throttle => "throttle",
        }
    }
}

/// The one interference term of a [`FirmwareForm`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FormRegressor {
    pub kind: RegressorKind,
    /// `w`: output-side field per unit of the regressor (per A, or per full throttle), body, nT.
    pub coefficients_nt: Vector3<f64>,
}

/// A calibration the firmware can hold, in our body frame: `Ĥ = M (Q m − h) + w r`.
#[derive(Debug, Clone, PartialEq)]
pub struct FirmwareForm {
    /// `Q`: the extra rotation of the sensor axes (identity when the orientation is kept).
    pub rotation: Matrix3<f64>,
    /// `M`: symmetric positive definite.
    pub matrix: Matrix3<f64>,
    /// `h`: the offset subtracted after the rotation, nT.
    pub offset_nt: Vector3<f64>,
    pub regressor: Option<FormRegressor>,
}

impl FirmwareForm {
    /// The corrected field of one raw body-frame sample with regressor value `r` (ignored
    /// without a regressor).
    #[inline]
    pub fn apply(&self, mag_body_nt: &Vector3<f64>, r: f64) -> Vector3<f64> {
        let mut v = self.matrix * (self.rotation * mag_body_nt - self.offset_nt);
        if let Some(reg) = &self.regressor {
            v += reg.coefficients_nt * r;
        }
        v
    }

    /// The rotation angle of `Q`, radians.
    pub fn rotation_angle_rad(&self) -> f64 {
        rotation_angle_rad(&self.rotation)
    }
}

/// One parameter of an exported file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Param {
    pub name: String,
    pub value: f64,
    /// An integer parameter (an enum or a type), printed without decimals.
    pub integer: bool,
}

impl Param {
    pub fn real(name: impl Into<String>, value: f64) -> Param {
        Param {
            name: name.into(),
            value,
            integer: false,
        }
    }

    pub fn int(name: impl Into<String>, value: i64) -> Param {
        Param {
            name: name.into(),
            value: value as f64,
            integer: true,
        }
    }

    /// The value as the file prints it.
    pub fn text(&self) -> String {
        if self.integer {
            format!("{}", self.value.round() as i64)
        } else {
            format_f32(self.value)
        }
    }
}

/// The compass an export is for, as the log (or the user) says.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub firmware: crate::log::Firmware,
    /// ArduPilot: the 0-based compass index (`COMPASS_`, `COMPASS_*2`, `COMPASS_*3`); PX4: the
    /// calibration slot `n` of `CAL_MAGn_`.
    pub index: usize,
    /// Whether the compass is external (its orientation parameter may change).
    pub external: bool,
    /// The orientation enum in effect (ArduPilot `COMPASS_ORIENTn` for an external compass;
    /// PX4 `CAL_MAGn_ROT`, or the board rotation for an internal one).
    pub orientation: i64,
    /// The rotation `v_body = R v_sensor` in effect (the enum's, or a custom one).
    pub orientation_matrix: Matrix3<f64>,
    /// The log's parameters, by name (empty when unknown).
    pub parameters: std::collections::BTreeMap<String, f64>,
    /// The firmware version `(major, minor)` when the log says it.
    pub version: Option<(u32, u32)>,
}

/// A written parameter set with its warnings and the notes for the file's header.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub params: Vec<Param>,
    pub warnings: Vec<crate::error::Warning>,
    pub notes: Vec<String>,
}

/// Whether a matrix is (to rounding) the identity.
pub fn is_identity(r: &Matrix3<f64>) -> bool {
    (r - Matrix3::identity()).abs().max() < 1e-12
}

/// The polar decomposition `L = U P = S U`.
#[derive(Debug, Clone, PartialEq)]
pub struct Polar {
    pub u: Matrix3<f64>,
    pub p: Matrix3<f64>,
    pub s: Matrix3<f64>,
}

/// The polar decomposition of `L`, or an error for a reflection or a singular matrix.
pub fn polar(l: &Matrix3<f64>) -> Result<Polar> {
    if !l.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(
            "the model's matrix contains a value that is not finite",
        ));
    }
    let det = l.determinant();
    if det < 0.0 {
        return Err(Error::invalid(format!(
            "the fitted matrix is a reflection (det A_sm = {:.4} < 0): no rotation turns the magnetometer's axes into the attitude's, so one axis is mis-wired or the orientation setting mirrors it; check the compass orientation (COMPASS_ORIENT / CAL_MAGn_ROT) and the axis mapping, then fit again. No firmware can hold a reflection",
            1.0 / det
        )));
    }
    let svd = l.svd(true, true);
    let (Some(w), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(Error::new(
            ErrorKind::Singular,
            "the model's matrix could not be decomposed",
        ));
    };
    let sigma = svd.singular_values;
    if !(sigma.min() > 1e-9 * sigma.max()) {
        return Err(Error::new(
            ErrorKind::Singular,
            "the model's matrix is singular, so no firmware calibration reproduces it",
        ));
    }
    let sig = Matrix3::from_diagonal(&sigma);
    let u = w * v_t;
    Ok(Polar {
        u,
        p: v_t.transpose() * sig * v_t,
        s: w * sig * w.transpose(),
    })
}

/// The firmware form of a model by projection, with what was dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct Projection {
    pub form: FirmwareForm,
    /// The rotation between the form's output and the model's (`Uᵀ` without the rotation,
    /// identity with it), as its angle in radians.
    pub residual_rotation_rad: f64,
    /// What the form cannot hold, in sentences.
    pub dropped: Vec<String>,
}

/// Projects `model` onto the firmware form: with `with_rotation` the misalignment becomes the
/// form's rotation `Q` (exact), without it it is left over. At most one regressor is kept: the
/// one named by `keep` when given, else the first current or throttle term of the model.
pub fn project(
    model: &Model,
    with_rotation: bool,
    keep: Option<RegressorKind>,
) -> Result<Projection> {
    let pol = polar(&model.l)?;
    let mut dropped = Vec::new();
    let kept = model
        .regressors
        .iter()
        .filter_map(|t| RegressorKind::from_name(&t.name).map(|k| (k, t)))
        .find(|(k, _)| keep.map(|want| want == *k).unwrap_or(true));
    for t in &model.regressors {
        let is_kept = kept.map(|(_, k)| std::ptr::eq(k, t)).unwrap_or(false);
        if !is_kept {
            dropped.push(match RegressorKind::from_name(&t.name) {
                Some(_) => format!(
                    "the regressor '{}' (the firmware takes one interference term, and another is exported)",
                    t.name
                ),
                None => format!("the regressor '{}' (no firmware takes it)", t.name),
            });
        }
    }
    if model.time_lag_s != 0.0 {
        dropped.push(format!(
            "the time lag of {:.1} ms (firmware uses the attitude at the magnetometer's time stamp)",
            model.time_lag_s * 1e3
        ));
    }
    if model.reference_yaw_rad != 0.0 {
        dropped.push(format!(
            "the reference rotation of {:.2}° (a declination or heading bias of the reference, not a magnetometer parameter)",
            model.reference_yaw_rad.to_degrees()
        ));
    }
    let (rotation, matrix, offset, out_side) = if with_rotation {
        (pol.u, pol.s, pol.u * model.h_p_nt, model.l)
    } else {
        (Matrix3::identity(), pol.p, model.h_p_nt, pol.p)
    };
    let residual = if with_rotation {
        0.0
    } else {
        rotation_angle_rad(&pol.u)
    };
    if !with_rotation && residual > 0.0 {
        dropped.push(format!(
            "the misalignment rotation of {:.3}° (the compass keeps its orientation setting)",
            residual.to_degrees()
        ));
    }
    let regressor = kept.map(|(kind, t)| FormRegressor {
        kind,
        coefficients_nt: -(out_side * Vector3::from(t.coefficients_nt)),
    });
    Ok(Projection {
        form: FirmwareForm {
            rotation,
            matrix: symmetrize(&matrix),
            offset_nt: offset,
            regressor,
        },
        residual_rotation_rad: residual,
        dropped,
    })
}

/// `(A + Aᵀ)/2`, removing rounding asymmetry.
pub fn symmetrize(a: &Matrix3<f64>) -> Matrix3<f64> {
    (a + a.transpose()) * 0.5
}

/// Formats a value with the fewest of 7, 8 or 9 significant digits that read back as the same
/// float32, in plain decimal notation (no exponent), as ArduPilot's MAGFit writes parameters.
pub fn format_f32(value: f64) -> String {
    let v = value as f32;
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() {
            "0".into()
        } else {
            format!("{v}")
        };
    }
    let magnitude = (v.abs() as f64).log10().floor() as i32;
    let mut last = String::new();
    for digits in 7..=9 {
        let decimals = (digits - 1 - magnitude).max(0) as usize;
        let mut s = format!("{:.*}", decimals, v as f64);
        if s.contains('.') {
            while s.ends_with('0') {
                s.pop();
            }
            if s.ends_with('.') {
                s.pop();
            }
        }
        if s.parse::<f32>().ok() == Some(v) {
            return s;
        }
        last = s;
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{RegressorTerm, Rung};

    fn model() -> Model {
        let a_sm = Matrix3::new(1.05, 0.03, 0.001, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let mut m = Model::affine(Rung::Full, a_sm, Vector3::new(2000.0, -1500.0, 3000.0)).unwrap();
        m.regressors.push(RegressorTerm {
            name: "battery_current_a".into(),
            unit: "A".into(),
            coefficients_nt: [12.0, -3.0, 40.0],
        });
        m
    }

    #[test]
    fn polar_factors_reassemble_the_matrix() {
        let m = model();
        let p = polar(&m.l).unwrap();
        assert!((p.u * p.p - m.l).abs().max() < 1e-14);
        assert!((p.s * p.u - m.l).abs().max() < 1e-14);
        assert!((p.u * p.u.transpose() - Matrix3::identity()).abs().max() < 1e-14);
        assert!(p.u.determinant() > 0.0);
    }

    #[test]
    fn projection_with_rotation_is_exact_and_without_leaves_the_rotation() {
        let m = model();
        let raw = Vector3::new(21000.0, -3000.0, 41000.0);
        let exact = m.body(&raw, &[17.0]);
        let with = project(&m, true, None).unwrap();
        assert!((with.form.apply(&raw, 17.0) - exact).norm() < 1e-9);
        let without = project(&m, false, None).unwrap();
        let out = without.form.apply(&raw, 17.0);
        // The output is Uᵀ times the exact one: same magnitude, rotated by θ.
        assert!((out.norm() - exact.norm()).abs() < 1e-9);
        let angle = (out.dot(&exact) / (out.norm() * exact.norm()))
            .clamp(-1.0, 1.0)
            .acos();
        assert!(angle <= without.residual_rotation_rad + 1e-12);
        let u = polar(&m.l).unwrap().u;
        assert!((u * out - exact).norm() < 1e-9);
    }

    #[test]
    fn a_reflection_is_refused_as_a_wiring_error() {
        let a_sm = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        let m = Model::affine(Rung::Full, a_sm, Vector3::zeros()).unwrap();
        let e = project(&m, true, None).unwrap_err();
        assert!(e.message.contains("reflection") && e.message.contains("mis-wired"));
    }

    #[test]
    fn float32_printing_round_trips_with_few_digits() {
        for v in [
            0.1,
            -1234.5678,
            1.0 / 3.0,
            1e-7,
            123456789.0,
            0.99999994,
            -0.0,
        ] {
            let s = format_f32(v);
            assert_eq!(s.parse::<f32>().unwrap(), v as f32, "{v} → {s}");
            assert!(!s.contains('e'));
        }
        assert_eq!(format_f32(0.1), "0.1");
        assert_eq!(format_f32(-12.5), "-12.5");
        // 0.3333333 reads back as a different float32; eight digits are needed.
        assert_eq!(format_f32(1.0 / 3.0), "0.33333334");
        assert_eq!(format_f32(1800.0), "1800");
    }
}
