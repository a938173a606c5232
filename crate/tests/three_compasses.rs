//! Three compasses in one ArduPilot log, fitted together and written to one file (issue 25
//! item 4): a simulated ArduPilot 4.x DataFlash log with `MAG` instances 0, 1 and 2, each with
//! its own hard and soft iron, flown uncalibrated (offsets 0, identity matrix). `magcomp fit`
//! fits every compass; the export writes `COMPASS_*`, `COMPASS_*2` and `COMPASS_*3` in one file.
//! Each compass's parameters are applied by ArduPilot's correction written here from its source
//! (`AP_Compass_Backend::correct_field`: offsets added, then the scale, then the DIA/ODI matrix;
//! milligauss),
//! independently of the crate's emulation, and must give that compass's true body field.

mod common;
mod readers_util;

use magcomp::firmware::compasses::{export_bytes, Choice};
use magcomp::log::Firmware;
use magcomp::pipeline::{fit_bytes, FitRequest};
use magcomp::reference::{ReferenceChoice, ReferenceSpec};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use readers_util::{Bytes, DataFlashWriter, XorShift};
use std::collections::BTreeMap;

const D: f64 = std::f64::consts::PI / 180.0;

/// The earth field, NED nT (about 45 600 nT dipping 58°).
fn h_ned() -> Vector3<f64> {
    Vector3::new(23900.0, -400.0, 38850.0)
}

/// Each compass's truth: raw = S·B_body + H (nT). The hard irons are thousands of nT apart, so a
/// compass's offsets written under another's names cannot pass for its own.
fn truths() -> [(Matrix3<f64>, Vector3<f64>); 3] {
    [
        (
            Matrix3::new(1.05, 0.02, -0.01, 0.02, 0.97, 0.015, -0.01, 0.015, 1.02),
            Vector3::new(6000.0, -3000.0, 4500.0),
        ),
        (
            Matrix3::new(0.96, -0.015, 0.01, -0.015, 1.04, 0.0, 0.01, 0.0, 0.99),
            Vector3::new(-8000.0, 2500.0, -1500.0),
        ),
        (
            Matrix3::new(1.01, 0.0, 0.02, 0.0, 1.03, -0.02, 0.02, -0.02, 0.95),
            Vector3::new(1500.0, 9000.0, -7000.0),
        ),
    ]
}

/// A 4.x log: ATT at 10 Hz through roll ±25°, pitch ±20° and two full turns, and after each ATT
/// one `MAG` per instance, in milligauss; the parameters say no calibration was flown.
fn three_compass_log(n: usize) -> (Vec<u8>, Vec<UnitQuaternion<f64>>, Vec<[Vector3<f64>; 3]>) {
    let mut w = DataFlashWriter::new();
    w.define(
        "MAG",
        "QBhhhhhhhhhBI",
        "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S",
        Some(("s#GGGGGGGGG-s", "F-CCCCCCCCC-F")),
    );
    w.define(
        "ATT",
        "QccccCCCC",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
        Some(("sddddhhdh", "FBBBBBBBB")),
    );
    for sfx in ["", "2", "3"] {
        for axis in ["X", "Y", "Z"] {
            w.param(&format!("COMPASS_OFS{sfx}_{axis}"), 0.0);
            w.param(&format!("COMPASS_DIA{sfx}_{axis}"), 1.0);
            w.param(&format!("COMPASS_ODI{sfx}_{axis}"), 0.0);
            w.param(&format!("COMPASS_MOT{sfx}_{axis}"), 0.0);
        }
        w.param(&format!("COMPASS_SCALE{sfx}"), 1.0);
        w.param(&format!("COMPASS_ORIENT{sfx}"), 0.0);
    }
    for ext in ["COMPASS_EXTERNAL", "COMPASS_EXTERN2", "COMPASS_EXTERN3"] {
        w.param(ext, 0.0);
    }
    w.param("COMPASS_MOTCT", 0.0);
    let truth = truths();
    let mut rng = XorShift(0x3c0_3a55);
    let (mut attitudes, mut raws) = (Vec::new(), Vec::new());
    for k in 0..n {
        let t = k as f64 / n as f64;
        let roll = 25.0 * (2.0 * std::f64::consts::PI * 5.0 * t).cos();
        let pitch = 20.0 * (2.0 * std::f64::consts::PI * 7.0 * t).sin();
        let yaw = (720.0 * t) % 360.0;
        let (r_cd, p_cd, y_cd) = (
            (roll * 100.0).round(),
            (pitch * 100.0).round(),
            (yaw * 100.0).round() % 36000.0,
        );
        let t_us = 1_000_000 + 100_000 * k as u64;
        let att = Bytes::new()
            .u64(t_us)
            .i16(0)
            .i16(r_cd as i16)
            .i16(0)
            .i16(p_cd as i16)
            .u16(0)
            .u16(y_cd as u16)
            .u16(0)
            .u16(0);
        w.write("ATT", &att);
        // The attitude as logged (centidegrees), so the body field is the one the log implies.
        let q =
            UnitQuaternion::from_euler_angles(r_cd / 100.0 * D, p_cd / 100.0 * D, y_cd / 100.0 * D);
        let body = q.inverse() * h_ned();
        let mut raw_mg = [Vector3::zeros(); 3];
        for (i, (s, hard)) in truth.iter().enumerate() {
            // 30 nT of sensor noise, then the milligauss the log holds.
            let noise = Vector3::from_fn(|_, _| 30.0 * (rng.uniform() - 0.5) * 12f64.sqrt());
            let raw = (s * body + hard + noise) / 100.0;
            raw_mg[i] = raw.map(|x| x.round());
            let m = Bytes::new()
                .u64(t_us + 500 + 100 * i as u64)
                .u8(i as u8)
                .i16(raw_mg[i].x as i16)
                .i16(raw_mg[i].y as i16)
                .i16(raw_mg[i].z as i16)
                .i16(0)
                .i16(0)
                .i16(0)
                .i16(0)
                .i16(0)
                .i16(0)
                .u8(1)
                .u32(0);
            w.write("MAG", &m);
        }
        attitudes.push(q);
        raws.push(raw_mg);
    }
    (w.buf, attitudes, raws)
}

/// ArduPilot's correction with compass `sfx`'s parameters, milligauss in and out:
/// `M·SCALE·(raw + OFS)`, `M` = [[DIA_X, ODI_X, ODI_Y], [ODI_X, DIA_Y, ODI_Z], [ODI_Y, ODI_Z,
/// DIA_Z]]; a `SCALE` outside 1/1.5…1.5 is not applied.
fn ardupilot_correct(p: &BTreeMap<String, f64>, sfx: &str, raw_mg: &Vector3<f64>) -> Vector3<f64> {
    let get = |name: &str, default: f64| {
        p.get(&format!("COMPASS_{name}"))
            .copied()
            .unwrap_or(default)
    };
    let ofs = Vector3::new(
        get(&format!("OFS{sfx}_X"), 0.0),
        get(&format!("OFS{sfx}_Y"), 0.0),
        get(&format!("OFS{sfx}_Z"), 0.0),
    );
    let (dx, dy, dz) = (
        get(&format!("DIA{sfx}_X"), 1.0),
        get(&format!("DIA{sfx}_Y"), 1.0),
        get(&format!("DIA{sfx}_Z"), 1.0),
    );
    let (ox, oy, oz) = (
        get(&format!("ODI{sfx}_X"), 0.0),
        get(&format!("ODI{sfx}_Y"), 0.0),
        get(&format!("ODI{sfx}_Z"), 0.0),
    );
    let scale = get(&format!("SCALE{sfx}"), 1.0);
    let scale = if (1.0 / 1.5..=1.5).contains(&scale) {
        scale
    } else {
        1.0
    };
    let m = Matrix3::new(dx, ox, oy, ox, dy, oz, oy, oz, dz);
    m * ((raw_mg + ofs) * scale)
}

#[test]
fn three_compasses_give_one_file_each_under_its_own_names() {
    let n = 900;
    let (bytes, attitudes, raws) = three_compass_log(n);
    let mut req = FitRequest::default();
    req.read.mag_instance = Some("all".into());
    req.reference = ReferenceSpec {
        choice: ReferenceChoice::ConstantNed {
            ned_nt: h_ned().into(),
        },
        total_field_nt: None,
    };
    let fitted = fit_bytes(&bytes, "three.bin", &req).unwrap();
    let ids: Vec<&str> = fitted
        .report
        .compasses
        .iter()
        .map(|c| c.mag_instance.as_str())
        .collect();
    assert_eq!(ids, ["MAG", "MAG:1", "MAG:2"], "every compass is fitted");
    let json = serde_json::to_string(&fitted.report).unwrap();
    let out = export_bytes(
        &json,
        Firmware::ArduPilot,
        &Choice::default(),
        Some((&bytes, "three.bin")),
        &req.read,
        &req.reference,
    )
    .unwrap()
    .value;
    assert!(
        out.text.contains("3 of 3 compasses in this file"),
        "{}",
        out.text
    );
    let p = common::parameter_file(&out.text);
    assert!(
        out.text.matches("\nCOMPASS_MOTCT,").count() <= 1,
        "one COMPASS_MOTCT for the file"
    );
    let truth = truths();
    for (i, sfx) in ["", "2", "3"].into_iter().enumerate() {
        // The offsets are −H (milligauss): to 3 mG, about ten times what 30 nT of noise and the
        // milligauss rounding leave on 900 samples; the other compasses' hard irons are
        // thousands of nT away.
        let ofs = Vector3::new(
            p[&format!("COMPASS_OFS{sfx}_X")],
            p[&format!("COMPASS_OFS{sfx}_Y")],
            p[&format!("COMPASS_OFS{sfx}_Z")],
        );
        for (j, (_, hard)) in truth.iter().enumerate() {
            let off = (ofs + hard / 100.0).amax();
            if i == j {
                assert!(
                    off < 3.0,
                    "compass {}: COMPASS_OFS{sfx} {ofs:?} against −H {:?}",
                    i + 1,
                    -hard / 100.0
                );
            } else {
                assert!(
                    off > 10.0,
                    "compass {}'s offsets look like compass {}'s",
                    i + 1,
                    j + 1
                );
            }
        }
        // The file as ArduPilot applies it gives the true body field: the vector RMS within
        // 80 nT, where noise (30 nT) and rounding (29 nT) per axis give about 72 nT over three
        // axes, against thousands uncorrected.
        let (mut sum, mut sum_raw) = (0.0, 0.0);
        for (q, raw) in attitudes.iter().zip(&raws) {
            let body_mg = (q.inverse() * h_ned()) / 100.0;
            sum += (ardupilot_correct(&p, sfx, &raw[i]) - body_mg).norm_squared();
            sum_raw += (raw[i] - body_mg).norm_squared();
        }
        let rms_nt = 100.0 * (sum / n as f64).sqrt();
        let raw_nt = 100.0 * (sum_raw / n as f64).sqrt();
        assert!(
            rms_nt < 80.0 && raw_nt > 3000.0,
            "compass {}: the file gives {rms_nt:.1} nT RMS (raw {raw_nt:.0} nT)",
            i + 1
        );
        let entry = &out.compasses[i];
        assert!(entry.included, "compass {}: {}", i + 1, entry.why);
    }
}
