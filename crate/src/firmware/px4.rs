//! PX4: the firmware form as `CAL_MAGn_*` parameters, and the QGroundControl `.params` file.
//!
//! `calibration::Magnetometer::Correct` computes, in the sensor frame before the rotation,
//! `c = R · S · ((m_s + p · COMP) − OFF)`, with `R` the rotation in use (`CAL_MAGn_ROT` for an
//! external magnetometer, the board rotation for an internal one) and `p` the throttle or the
//! battery current in kA. The reader's raw body field is `m = R_fw m_s`. With the form
//! `Ĥ = M (Q m − h) + w r` (see [`super`]) and the new rotation `R' = Q R_fw`:
//!
//! ```text
//! S   = R_fwᵀ Qᵀ M Q R_fw          (CAL_MAGn_XSCALE.. diagonal, XODIAG = S₀₁, YODIAG = S₀₂, ZODIAG = S₁₂)
//! OFF = R_fwᵀ Qᵀ h · 1e-5           (gauss)
//! COMP = R_fwᵀ Qᵀ M⁻¹ w · 1e-2      (current: G per kA from nT per A) or · 1e-5 (throttle: G)
//! CAL_MAGn_ROT ← the enum of R' (or 100 with CAL_MAGn_ROLL/PITCH/YAW), external only
//! CAL_MAG_COMP_TYP = 2 (current, battery 0) or 1 (throttle) when a regressor is exported
//! ```
//!
//! The file is QGroundControl's: `#` header lines ending with
//! `# Vehicle-Id Component-Id Name Value Type`, then tab-separated rows with type 9 (REAL32) or
//! 6 (INT32). The vehicle id is the log's `MAV_SYS_ID` (1 when unknown); QGroundControl refuses a
//! file whose vehicle id is not the connected vehicle's. Limits (warned, never clamped): the
//! scale diagonal must lie in 0.1–3.0.

use super::orientation::{self, PX4_CUSTOM};
use super::{emulate, is_identity, FirmwareForm, Param, RegressorKind, Target, Written};
use crate::error::{Error, Result, Warning};
use crate::log::Firmware;
use nalgebra::Vector3;

const NT_TO_GAUSS: f64 = 1e-5;

/// The parameters of `form` for `target` (PX4).
pub fn write(form: &FirmwareForm, target: &Target) -> Result<Written> {
    let k = target.index;
    if k > 3 {
        return Err(Error::invalid(format!(
            "PX4 has calibration slots CAL_MAG0 to CAL_MAG3; slot {k} does not exist"
        )));
    }
    let pre = format!("CAL_MAG{k}_");
    let mut params = Vec::new();
    let mut warnings = Vec::new();
    let mut notes = Vec::new();
    if let Some(id) = target.parameters.get(&format!("{pre}ID")) {
        params.push(Param::int(format!("{pre}ID"), *id as i64));
    }
    let r_fw = target.orientation_matrix;
    let q = form.rotation;
    if !is_identity(&q) {
        if !target.external {
            return Err(Error::invalid(
                "an internal magnetometer follows SENS_BOARD_ROT, so its axes cannot be rotated; export without the rotation",
            ));
        }
        // `R = level · rot` (the level adjustment applies to external magnetometers from 1.12),
        // so the rotation parameter is `rot = levelᵀ Q R_fw`.
        let level = if target.version.map(|v| v >= (1, 12)).unwrap_or(true) {
            emulate::level_adjustment(&|n| target.parameters.get(n).copied())
        } else {
            nalgebra::Matrix3::identity()
        };
        let total = level.transpose() * q * r_fw;
        let standard = orientation::values(Firmware::Px4).into_iter().find(|v| {
            orientation::matrix(Firmware::Px4, *v)
                .map(|r| super::rotation_angle_rad(&(r.transpose() * total)) < 1e-6)
                .unwrap_or(false)
        });
        match standard {
            Some(v) => {
                params.push(Param::int(format!("{pre}ROT"), v));
                notes.push(format!(
                    "orientation: {pre}ROT = {v} ({})",
                    orientation::name(Firmware::Px4, v)
                ));
            }
            None => {
                let (roll, pitch, yaw) = orientation::euler_deg(&total);
                params.push(Param::int(format!("{pre}ROT"), PX4_CUSTOM));
                params.push(Param::real(format!("{pre}ROLL"), roll));
                params.push(Param::real(format!("{pre}PITCH"), pitch));
                params.push(Param::real(format!("{pre}YAW"), yaw));
                notes.push(format!(
                    "orientation: custom ({pre}ROT = 100, PX4 ≥ 1.14) roll {roll:.3}°, pitch {pitch:.3}°, yaw {yaw:.3}°"
                ));
            }
        }
    } else if target.external {
        params.push(Param::int(format!("{pre}ROT"), target.orientation));
    }
    let rt = (q * r_fw).transpose();
    let s = super::symmetrize(&(rt * form.matrix * rt.transpose()));
    let off = rt * form.offset_nt * NT_TO_GAUSS;
    for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
        params.push(Param::real(format!("{pre}{axis}OFF"), off[i]));
    }
    for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
        let name = format!("{pre}{axis}SCALE");
        if !(0.1..=3.0).contains(&s[(i, i)]) {
            warnings.push(
                Warning::caution(
                    "param_out_of_range",
                    format!(
                    "{name} = {} lies outside 0.1…3.0, which PX4 accepts; it is written unchanged",
                    super::format_f32(s[(i, i)])
                ),
                )
                .at(name.clone())
                .with("name", &name),
            );
        }
        params.push(Param::real(name, s[(i, i)]));
    }
    let vehicle = emulate::Vehicle {
        firmware: Firmware::Px4,
        version: target.version,
        parameters: &target.parameters,
    };
    if vehicle.has(&format!("{pre}XODIAG")) {
        for (axis, (i, j)) in [("X", (0, 1)), ("Y", (0, 2)), ("Z", (1, 2))] {
            params.push(Param::real(format!("{pre}{axis}ODIAG"), s[(i, j)]));
        }
    } else {
        if [s[(0, 1)], s[(0, 2)], s[(1, 2)]]
            .iter()
            .any(|v| v.abs() > 1e-12)
        {
            return Err(Error::invalid(format!(
                "this PX4 has no {pre}XODIAG (diagonal scales only), so the matrix cannot be written; fit the scale form"
            )));
        }
        notes.push(format!(
            "this firmware has no {pre}XODIAG/YODIAG/ZODIAG: offsets and diagonal scales only"
        ));
    }
    let has_comp = vehicle.has(&format!("{pre}XCOMP")) && vehicle.has("CAL_MAG_COMP_TYP");
    if form.regressor.is_some() && !has_comp {
        return Err(Error::invalid(format!(
            "this PX4 has no {pre}XCOMP or CAL_MAG_COMP_TYP, so no power compensation can be written; export without the regressor"
        )));
    }
    let comp = match &form.regressor {
        Some(reg) => {
            let m_inv = form
                .matrix
                .try_inverse()
                .ok_or_else(|| Error::invalid("the firmware matrix is singular"))?;
            let per_unit = match reg.kind {
                RegressorKind::Current => 1e-2,
                RegressorKind::Throttle => NT_TO_GAUSS,
            };
            rt * m_inv * reg.coefficients_nt * per_unit
        }
        None => Vector3::zeros(),
    };
    if has_comp {
        for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
            params.push(Param::real(format!("{pre}{axis}COMP"), comp[i]));
        }
    }
    if let Some(reg) = &form.regressor {
        let typ = match reg.kind {
            RegressorKind::Throttle => 1,
            RegressorKind::Current => 2,
        };
        params.push(Param::int("CAL_MAG_COMP_TYP", typ));
        notes.push(format!(
            "CAL_MAG_COMP_TYP = {typ} ({}); it is one setting for all magnetometers",
            if typ == 1 {
                "throttle"
            } else {
                "current of battery 0, COMP in gauss per kA"
            }
        ));
    }
    Ok(Written {
        params,
        warnings,
        notes,
    })
}

/// The vehicle id the rows carry.
pub fn vehicle_id(target: &Target) -> i64 {
    target
        .parameters
        .get("MAV_SYS_ID")
        .copied()
        .filter(|v| *v >= 1.0 && *v <= 255.0)
        .map(|v| v as i64)
        .unwrap_or(1)
}

/// The `.params` text: the header as `#` lines, QGroundControl's column line, then the rows.
pub fn render(header: &[String], params: &[Param], vehicle_id: i64) -> String {
    let mut out = String::new();
    for line in header {
        for l in line.lines() {
            out.push_str("# ");
            out.push_str(l);
            out.push('\n');
        }
    }
    out.push_str("#\n# Vehicle-Id Component-Id Name Value Type\n");
    for p in params {
        out.push_str(&format!(
            "{vehicle_id}\t1\t{}\t{}\t{}\n",
            p.name,
            p.text(),
            if p.integer { 6 } else { 9 }
        ));
    }
    out
}
