//! ArduPilot: the firmware form as `COMPASS_*` parameters, and the `.param` file.
//!
//! `AP_Compass_Backend::correct_field` (after `rotate_field` has turned the chip vector into the
//! body frame with `COMPASS_ORIENTn` for an external compass) computes
//! `H_c = D · s · (m + OFS) + MOT · k` (ArduPilot ≥ 3.6; 3.3–3.5 add `MOT · k` before the matrix,
//! `H_c = D (m + OFS + MOT · k)`; before 3.3 there is no matrix; `COMPASS_SCALE` from 4.0; see
//! [`super::emulate`]). Only the parameters the vehicle's firmware has are written (the log's
//! parameter list says, else the version). With the form
//! `Ĥ = M (Q m − h) + w r` (see [`super`]):
//!
//! ```text
//! COMPASS_ORIENTn ← the enum (or custom rotation) of Q · R_orient
//! D · s = M          s = tr(M)/3 when the firmware has COMPASS_SCALE and 1/1.5 ≤ s ≤ 1.5
//! OFS = −h / 100     (mGauss)
//! MOT = w / 100      (≥ 3.6; mGauss per A or per full throttle), M⁻¹ w / 100 before
//! COMPASS_MOTCT = 2 (current) or 1 (throttle) when a regressor is exported
//! ```
//!
//! A custom rotation is `COMPASS_ORIENTn = 101` (Custom 1; 102 when the board's
//! `AHRS_ORIENTATION` already uses 101) with `CUST_ROT_ENABLE = 1`, `CUST_ROT1_ROLL/PITCH/YAW`
//! (degrees, Euler 3-2-1); firmware before 4.2 used `COMPASS_ORIENTn = 100` with
//! `COMPASS_CUS_ROLL/PIT/YAW`. The file is `NAME,value` lines after `#` comment lines, values
//! printed with [`super::format_f32`], ending with `COMPASS_MOTCT` as MAGFit's files do.
//!
//! Limits (warned, never clamped): `|OFS|` above `COMPASS_OFFS_MAX` (default 1800 mGauss) fails
//! arming; documented ranges OFS ±400, SCALE 0–1.3, MOT ±1000; the onboard calibrator accepts DIA
//! 0.2–5 and |ODI| < 1; MAGFit calls DIA outside 0.8–1.2, |ODI| > 0.2, |OFS| > 1500 and SCALE
//! outside 0.8–1.2 implausible.

use super::orientation::{self, ARDUPILOT_CUSTOM_1, ARDUPILOT_CUSTOM_2, ARDUPILOT_CUSTOM_OLD};
use super::params::ardupilot_suffix;
use super::{emulate, is_identity, FirmwareForm, Param, RegressorKind, Target, Written};
use crate::error::{Error, Result, Warning};
use crate::log::Firmware;
use nalgebra::Vector3;

const MILLIGAUSS_NT: f64 = 100.0;

/// The vehicle the file is for, to ask which parameters its firmware has.
fn vehicle(target: &Target) -> emulate::Vehicle<'_> {
    emulate::Vehicle {
        firmware: Firmware::ArduPilot,
        version: target.version,
        parameters: &target.parameters,
    }
}

/// Whether the firmware adds `MOT` after the matrix (from 3.6; an unknown version is current).
pub fn mot_after_matrix(version: Option<(u32, u32)>) -> bool {
    version.map(|v| v >= (3, 6)).unwrap_or(true)
}

fn check(warnings: &mut Vec<Warning>, name: &str, value: f64, lo: f64, hi: f64, what: &str) {
    if !(lo..=hi).contains(&value) {
        warnings.push(
            Warning::caution(
                "param_out_of_range",
                format!(
                    "{name} = {} lies outside {lo}…{hi}, {what}; it is written unchanged",
                    super::format_f32(value)
                ),
            )
            .at(name.to_string())
            .with("name", &name),
        );
    }
}

/// The parameters of `form` for `target` (ArduPilot).
pub fn write(form: &FirmwareForm, target: &Target) -> Result<Written> {
    let k = target.index;
    if k > 2 {
        return Err(Error::invalid(format!(
            "ArduPilot has compasses 1 to 3; compass {} does not exist",
            k + 1
        )));
    }
    let sfx = ardupilot_suffix(k);
    let mut params = Vec::new();
    let mut warnings = Vec::new();
    let mut notes = Vec::new();
    let vehicle = vehicle(target);
    let has_scale = vehicle.has(&format!("COMPASS_SCALE{sfx}"));
    let has_matrix = vehicle.has(&format!("COMPASS_DIA{sfx}_X"));
    let has_mot = vehicle.has(&format!("COMPASS_MOT{sfx}_X"));

    // Orientation.
    if !is_identity(&form.rotation) {
        if !target.external {
            return Err(Error::invalid(
                "an internal compass follows the board orientation, so its axes cannot be rotated; export without the rotation",
            ));
        }
        let total = form.rotation * target.orientation_matrix;
        let standard = orientation::values(Firmware::ArduPilot)
            .into_iter()
            .find(|v| {
                orientation::matrix(Firmware::ArduPilot, *v)
                    .map(|r| super::rotation_angle_rad(&(r.transpose() * total)) < 1e-6)
                    .unwrap_or(false)
            });
        let (roll, pitch, yaw) = orientation::euler_deg(&total);
        if let Some(v) = standard {
            params.push(Param::int(format!("COMPASS_ORIENT{sfx}"), v));
            notes.push(format!(
                "orientation: COMPASS_ORIENT{sfx} = {v} ({})",
                orientation::name(Firmware::ArduPilot, v)
            ));
        } else {
            let has_old = target.parameters.contains_key("COMPASS_CUS_ROLL");
            let old_firmware = target
                .version
                .map(|(a, b)| (a, b) < (4, 2))
                .unwrap_or(false);
            if has_old || (old_firmware && !target.parameters.contains_key("CUST_ROT_ENABLE")) {
                params.push(Param::int(
                    format!("COMPASS_ORIENT{sfx}"),
                    ARDUPILOT_CUSTOM_OLD,
                ));
                params.push(Param::real("COMPASS_CUS_ROLL", roll));
                params.push(Param::real("COMPASS_CUS_PIT", pitch));
                params.push(Param::real("COMPASS_CUS_YAW", yaw));
                notes.push(format!(
                    "orientation: custom (COMPASS_ORIENT{sfx} = 100, firmware before 4.2) roll {roll:.3}°, pitch {pitch:.3}°, yaw {yaw:.3}°; reboot after loading"
                ));
            } else {
                let board_uses_1 = target.parameters.get("AHRS_ORIENTATION").copied()
                    == Some(ARDUPILOT_CUSTOM_1 as f64);
                let (slot, value) = if board_uses_1 {
                    (2, ARDUPILOT_CUSTOM_2)
                } else {
                    (1, ARDUPILOT_CUSTOM_1)
                };
                params.push(Param::int(format!("COMPASS_ORIENT{sfx}"), value));
                params.push(Param::int("CUST_ROT_ENABLE", 1));
                params.push(Param::real(format!("CUST_ROT{slot}_ROLL"), roll));
                params.push(Param::real(format!("CUST_ROT{slot}_PITCH"), pitch));
                params.push(Param::real(format!("CUST_ROT{slot}_YAW"), yaw));
                notes.push(format!(
                    "orientation: custom rotation {slot} (COMPASS_ORIENT{sfx} = {value}) roll {roll:.3}°, pitch {pitch:.3}°, yaw {yaw:.3}°; reboot after loading"
                ));
            }
        }
    } else if target.external {
        params.push(Param::int(
            format!("COMPASS_ORIENT{sfx}"),
            target.orientation,
        ));
    }

    // Matrix and scale.
    let m = form.matrix;
    let s_mean = m.trace() / 3.0;
    let use_scale = has_scale
        && (1.0 / emulate::ARDUPILOT_SCALE_MAX..=emulate::ARDUPILOT_SCALE_MAX).contains(&s_mean);
    let scale = if use_scale { s_mean } else { 1.0 };
    let d = m / scale;
    let ofs = -form.offset_nt / MILLIGAUSS_NT;
    for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
        params.push(Param::real(format!("COMPASS_OFS{sfx}_{axis}"), ofs[i]));
    }
    if has_matrix {
        for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
            params.push(Param::real(format!("COMPASS_DIA{sfx}_{axis}"), d[(i, i)]));
        }
        for (axis, (i, j)) in [("X", (0, 1)), ("Y", (0, 2)), ("Z", (1, 2))] {
            params.push(Param::real(format!("COMPASS_ODI{sfx}_{axis}"), d[(i, j)]));
        }
    } else {
        if (m - nalgebra::Matrix3::identity()).abs().max() > 1e-12 {
            return Err(Error::invalid(format!(
                "this ArduPilot has no COMPASS_DIA{sfx}/ODI{sfx} (no matrix), so only offsets and MOT can be written; fit the offsets form"
            )));
        }
        notes.push(format!(
            "this firmware has no COMPASS_DIA{sfx}/ODI{sfx} (its parameter list has none): offsets and MOT only"
        ));
    }
    if has_scale {
        params.push(Param::real(
            format!("COMPASS_SCALE{sfx}"),
            if use_scale { scale } else { 0.0 },
        ));
        if !use_scale {
            notes.push(format!(
                "COMPASS_SCALE{sfx} = 0 (no scale): the mean scale {s_mean:.4} is outside 1/1.5…1.5, so all of it is in DIA/ODI"
            ));
        }
    } else if has_matrix {
        notes.push("this firmware has no COMPASS_SCALE: all of the matrix is in DIA/ODI".into());
    }

    // Interference.
    let mot = match &form.regressor {
        Some(reg) => {
            let w = if mot_after_matrix(target.version) {
                reg.coefficients_nt
            } else {
                m.try_inverse()
                    .map(|mi| mi * reg.coefficients_nt)
                    .unwrap_or(reg.coefficients_nt)
            };
            w / MILLIGAUSS_NT
        }
        None => Vector3::zeros(),
    };
    if has_mot {
        for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
            params.push(Param::real(format!("COMPASS_MOT{sfx}_{axis}"), mot[i]));
        }
    } else if form.regressor.is_some() {
        return Err(Error::invalid(format!(
            "this ArduPilot has no COMPASS_MOT{sfx}, so no interference term can be written; export without the regressor"
        )));
    }
    if let Some(reg) = &form.regressor {
        let motct = match reg.kind {
            RegressorKind::Throttle => 1,
            RegressorKind::Current => 2,
        };
        if k > 0 {
            warnings.push(Warning::caution("motct_shared", "COMPASS_MOTCT is one setting for all compasses: the other compasses' COMPASS_MOT values now act with this type too; check them").at("COMPASS_MOTCT"));
        }
        if target.parameters.contains_key("COMPASS_PMOT_EN")
            && k == 0
            && target.parameters.get("COMPASS_PMOT_EN") == Some(&1.0)
        {
            warnings.push(Warning::caution("pmot_enabled", "per-motor compensation is enabled and replaces COMPASS_MOT for compass 1; set COMPASS_PMOT_EN = 0 to use the exported MOT").at("COMPASS_PMOT_EN"));
        }
        params.push(Param::int("COMPASS_MOTCT", motct));
    }

    // Limits.
    let offs_max = target
        .parameters
        .get("COMPASS_OFFS_MAX")
        .copied()
        .unwrap_or(1800.0);
    let ofs_len = ofs.norm();
    if ofs_len > offs_max {
        warnings.push(Warning::fault("offsets_exceed_max", format!(
                "the offset length {ofs_len:.0} mGauss exceeds COMPASS_OFFS_MAX ({offs_max:.0}): arming will fail with this calibration (a magnet or steel near the compass?); it is written unchanged"
            )).at(format!("COMPASS_OFS{sfx}")).with("offset_mgauss", ofs_len).with("offs_max", offs_max));
    }
    for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
        let n = format!("COMPASS_OFS{sfx}_{axis}");
        check(
            &mut warnings,
            &n,
            ofs[i],
            -1500.0,
            1500.0,
            "which ArduPilot's MAGFit calls implausible",
        );
        if ofs[i].abs() <= 1500.0 {
            check(
                &mut warnings,
                &n,
                ofs[i],
                -400.0,
                400.0,
                "the documented range",
            );
        }
        let n = format!("COMPASS_DIA{sfx}_{axis}");
        check(
            &mut warnings,
            &n,
            d[(i, i)],
            0.2,
            5.0,
            "which the onboard calibrator refuses",
        );
        if (0.2..=5.0).contains(&d[(i, i)]) {
            check(
                &mut warnings,
                &n,
                d[(i, i)],
                0.8,
                1.2,
                "which ArduPilot's MAGFit calls implausible",
            );
        }
        let n = format!("COMPASS_MOT{sfx}_{axis}");
        check(
            &mut warnings,
            &n,
            mot[i],
            -1000.0,
            1000.0,
            "the documented range",
        );
    }
    for (axis, (i, j)) in [("X", (0, 1)), ("Y", (0, 2)), ("Z", (1, 2))] {
        let n = format!("COMPASS_ODI{sfx}_{axis}");
        check(
            &mut warnings,
            &n,
            d[(i, j)],
            -1.0,
            1.0,
            "which the onboard calibrator refuses",
        );
        if d[(i, j)].abs() <= 1.0 {
            check(
                &mut warnings,
                &n,
                d[(i, j)],
                -0.2,
                0.2,
                "which ArduPilot's MAGFit calls implausible",
            );
        }
    }
    if use_scale {
        let n = format!("COMPASS_SCALE{sfx}");
        check(&mut warnings, &n, scale, 0.0, 1.3, "the documented range");
        check(
            &mut warnings,
            &n,
            scale,
            0.8,
            1.2,
            "which ArduPilot's MAGFit calls implausible",
        );
    }
    // MAGFit ends its files with COMPASS_MOTCT; keep that order.
    if let Some(pos) = params.iter().position(|p| p.name == "COMPASS_MOTCT") {
        let p = params.remove(pos);
        params.push(p);
    }
    Ok(Written {
        params,
        warnings,
        notes,
    })
}

/// The `.param` text: the header as `#` lines, then `NAME,value` lines.
pub fn render(header: &[String], params: &[Param]) -> String {
    let mut out = String::new();
    for line in header {
        for l in line.lines() {
            out.push_str("# ");
            out.push_str(l);
            out.push('\n');
        }
    }
    for p in params {
        out.push_str(&p.name);
        out.push(',');
        out.push_str(&p.text());
        out.push('\n');
    }
    out
}
