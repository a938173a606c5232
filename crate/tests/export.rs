//! Firmware export against independent re-implementations of each firmware's correction.
//!
//! The firmware formulas here are written from `FIRMWARE.md` (ArduPilot `correct_field` after
//! `rotate_field`; PX4 `Magnetometer::Correct`), not from the exporter: the exported file's text
//! is parsed here, its parameters are applied to raw sensor samples, and the result must be the
//! model's compensated field `L (m − H_p − K r)`.
//!
//! Tolerance for "exact": the file holds float32 values; a relative rounding of 6e-8 on a
//! matrix entry of ~1 times a field of ~5e4 nT, and on Euler angles of up to 180° (3e-7 rad,
//! 0.016 nT on 5e4 nT), stays below 0.05 nT, so every case must agree to 0.05 nT (1e-6 of the
//! field), where an error of any sign, order, unit or frame gives tens to thousands of nT.

mod common;

use std::collections::BTreeMap;

use magcomp::firmware::{self, params, ExportData};
use magcomp::log::{Firmware, Log, Regressor};
use magcomp::model::{Model, ModelJson, RegressorTerm, Rung};
use magcomp::reference::ReferenceField;
use magcomp::simulate::{simulate, Scenario, Trajectory};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde_json::json;

const EXACT_NT: f64 = 0.05;

// ---------- independent pieces, written from FIRMWARE.md and the firmware sources ----------

fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}
/// Euler 3-2-1 in degrees, applied as `v = R v` (ArduPilot `from_euler`, PX4 `Dcmf(Eulerf)`).
fn euler(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    rz(yaw.to_radians()) * ry(pitch.to_radians()) * rx(roll.to_radians())
}
/// The few standard enums these tests use, from `Vector3::rotate` / `rot_lookup`.
fn standard(value: i64) -> Matrix3<f64> {
    match value {
        0 => Matrix3::identity(),
        1 => rz(45f64.to_radians()), // ROTATION_YAW_45: x = (x − y)/√2; y = (x + y)/√2
        2 => Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0), // x = -y; y = x
        4 => Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0), // x = -x; y = -y
        8 => Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0), // y = -y; z = -z
        _ => panic!("the test knows no enum {value}"),
    }
}

/// ArduPilot ≥ 4.0, compass with suffix `sfx`: rotate (orientation), then
/// `D · s · (m + OFS) + MOT · k`, mGauss parameters.
fn ardupilot_apply(
    p: &BTreeMap<String, f64>,
    sfx: &str,
    m_sensor: &Vector3<f64>,
    k: f64,
) -> Vector3<f64> {
    let g = |n: &str| p.get(n).copied();
    let orient = g(&format!("COMPASS_ORIENT{sfx}")).unwrap_or(0.0) as i64;
    let r = match orient {
        101 | 102 => {
            let slot = orient - 100;
            assert_eq!(g("CUST_ROT_ENABLE"), Some(1.0));
            euler(
                g(&format!("CUST_ROT{slot}_ROLL")).unwrap(),
                g(&format!("CUST_ROT{slot}_PITCH")).unwrap(),
                g(&format!("CUST_ROT{slot}_YAW")).unwrap(),
            )
        }
        v => standard(v),
    };
    let mut mag = r * m_sensor;
    let v3 = |base: &str| {
        Vector3::new(
            g(&format!("{base}_X")).unwrap_or(0.0),
            g(&format!("{base}_Y")).unwrap_or(0.0),
            g(&format!("{base}_Z")).unwrap_or(0.0),
        )
    };
    mag += v3(&format!("COMPASS_OFS{sfx}")) * 100.0;
    let scale = g(&format!("COMPASS_SCALE{sfx}")).unwrap_or(0.0);
    if (1.0 / 1.5..=1.5).contains(&scale) {
        mag *= scale;
    }
    let dia = v3(&format!("COMPASS_DIA{sfx}"));
    let odi = v3(&format!("COMPASS_ODI{sfx}"));
    let d = Matrix3::new(
        dia.x, odi.x, odi.y, odi.x, dia.y, odi.z, odi.y, odi.z, dia.z,
    );
    mag = d * mag;
    if g("COMPASS_MOTCT").unwrap_or(0.0) != 0.0 {
        mag += v3(&format!("COMPASS_MOT{sfx}")) * 100.0 * k;
    }
    mag
}

/// PX4 slot `n`: `R · S · ((m_s + power · COMP) − OFF)`, gauss, power in kA or throttle.
fn px4_apply(
    p: &BTreeMap<String, f64>,
    n: usize,
    board: i64,
    m_sensor: &Vector3<f64>,
    current_a: f64,
    throttle: f64,
) -> Vector3<f64> {
    let g = |s: &str| p.get(&format!("CAL_MAG{n}_{s}")).copied().unwrap_or(0.0);
    let rot = p.get(&format!("CAL_MAG{n}_ROT")).copied().unwrap_or(-1.0) as i64;
    let r = match rot {
        -1 => standard(board),
        100 => euler(g("ROLL"), g("PITCH"), g("YAW")),
        v => standard(v),
    };
    let s = Matrix3::new(
        g("XSCALE"),
        g("XODIAG"),
        g("YODIAG"),
        g("XODIAG"),
        g("YSCALE"),
        g("ZODIAG"),
        g("YODIAG"),
        g("ZODIAG"),
        g("ZSCALE"),
    );
    let off = Vector3::new(g("XOFF"), g("YOFF"), g("ZOFF"));
    let comp = Vector3::new(g("XCOMP"), g("YCOMP"), g("ZCOMP"));
    let power = match p.get("CAL_MAG_COMP_TYP").copied().unwrap_or(0.0) as i64 {
        1 => throttle,
        2 => current_a * 0.001,
        _ => 0.0,
    };
    r * (s * ((m_sensor * 1e-5 + comp * power) - off)) * 1e5
}

// ---------- data ----------

/// A simulated flight with current and throttle regressors, and a model with the given rung
/// whose raw data the log holds (body frame `m = R_orient m_sensor`).
struct Case {
    log: Log,
    field: ReferenceField,
    model: Model,
}

fn case(rung: Rung, regressors: &[&str], lag_s: f64) -> Case {
    let deg = std::f64::consts::PI / 180.0;
    let mut s = Scenario {
        trajectory: Trajectory::PaperSweep,
        samples: 600,
        rate_hz: 10.0,
        mag_noise_nt: 0.0,
        attitude_noise_rad: 0.0,
        seed: 7,
        ..Scenario::default()
    };
    match rung {
        Rung::Offsets => {
            s.a_s = Matrix3::zeros();
            s.misalignment_rad = [0.0; 3];
        }
        Rung::Scale => {
            s.a_s = Matrix3::from_diagonal(&Vector3::new(0.05, -0.03, 0.08));
            s.misalignment_rad = [0.0; 3];
        }
        Rung::Symmetric => s.misalignment_rad = [0.0; 3],
        Rung::Full => s.misalignment_rad = [3.0 * deg, -1.5 * deg, 2.0 * deg],
    }
    let sim = simulate(&s);
    let mut log = sim.log;
    let n = log.len();
    let current: Vec<f64> = (0..n)
        .map(|k| 10.0 + 8.0 * (k as f64 * 0.05).sin())
        .collect();
    let throttle: Vec<f64> = (0..n)
        .map(|k| 0.5 + 0.3 * (k as f64 * 0.031).cos())
        .collect();
    let mut model = Model::affine(rung, s.a_sm(), s.h_p_nt).unwrap();
    for name in regressors {
        let (values, k_nt) = match *name {
            "battery_current_a" => (&current, [12.0, -6.0, 35.0]),
            _ => (&throttle, [250.0, 90.0, -400.0]),
        };
        for (m, r) in log.mag_body_nt.iter_mut().zip(values) {
            *m += Vector3::from(k_nt) * *r;
        }
        model.regressors.push(RegressorTerm {
            name: name.to_string(),
            unit: magcomp::model::regressor_unit(name).into(),
            coefficients_nt: k_nt,
        });
    }
    log.regressors = vec![
        Regressor {
            name: "battery_current_a".into(),
            values: current,
        },
        Regressor {
            name: "throttle".into(),
            values: throttle,
        },
    ];
    model.time_lag_s = lag_s;
    Case {
        log,
        field: ReferenceField::Constant(s.reference_ned_nt),
        model,
    }
}

fn report(
    model: &Model,
    firmware: &str,
    source: &str,
    orientation: i64,
    parameters: serde_json::Value,
    provenance: &str,
) -> String {
    json!({
        "schema": "magcomp-report/2",
        "model": ModelJson::from_model(model),
        "input": {
            "file_name": "flight.bin",
            "provenance": [provenance],
            "onboard_calibration": {
                "firmware": firmware,
                "source": source,
                "orientation": orientation,
                "parameters": parameters,
            },
        },
    })
    .to_string()
}

fn regressor_values(log: &Log, k: usize) -> (f64, f64) {
    (log.regressors[0].values[k], log.regressors[1].values[k])
}

fn model_values(model: &Model, log: &Log, k: usize) -> Vec<f64> {
    model
        .regressors
        .iter()
        .map(|t| {
            log.regressors
                .iter()
                .find(|r| r.name == t.name)
                .unwrap()
                .values[k]
        })
        .collect()
}

// ---------- exact cases ----------

/// ArduPilot, every rung and regressor, internal compass (rotation not changeable): exact for
/// the models without misalignment.
#[test]
fn ardupilot_internal_compass_reproduces_every_representable_model() {
    for (rung, regs) in [
        (Rung::Offsets, vec![]),
        (Rung::Scale, vec!["battery_current_a"]),
        (Rung::Symmetric, vec![]),
        (Rung::Symmetric, vec!["battery_current_a"]),
        (Rung::Symmetric, vec!["throttle"]),
    ] {
        let c = case(rung, &regs, 0.0);
        let json = report(
            &c.model,
            "ardu_pilot",
            "COMPASS_*",
            0,
            json!({"COMPASS_EXTERNAL": 0.0, "COMPASS_SCALE": 1.0}),
            "flight.bin: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
        );
        let out = firmware::export(&json, Firmware::ArduPilot, None, None)
            .unwrap()
            .value;
        assert_eq!(
            out.method, "exact",
            "{rung:?} {regs:?}: {:?}",
            out.not_representable
        );
        let p = common::parameter_file(&out.text);
        if let Some(r) = regs.first() {
            let want = if *r == "throttle" { 1.0 } else { 2.0 };
            assert_eq!(p["COMPASS_MOTCT"], want);
        }
        for k in (0..c.log.len()).step_by(7) {
            let (cur, thr) = regressor_values(&c.log, k);
            let kval = if p.get("COMPASS_MOTCT") == Some(&1.0) {
                thr
            } else {
                cur
            };
            let fw = ardupilot_apply(&p, "", &c.log.mag_body_nt[k], kval);
            let want = c
                .model
                .body(&c.log.mag_body_nt[k], &model_values(&c.model, &c.log, k));
            assert!(
                (fw - want).norm() < EXACT_NT,
                "{rung:?} {regs:?} sample {k}: {}",
                (fw - want).norm()
            );
        }
    }
}

/// ArduPilot compass 2, external, mounted Yaw90, full model with misalignment and current:
/// exact through a custom rotation.
#[test]
fn ardupilot_external_compass_takes_the_misalignment_as_a_custom_rotation() {
    let c = case(Rung::Full, &["battery_current_a"], 0.0);
    let r_old = standard(2);
    let json = report(
        &c.model,
        "ardu_pilot",
        "COMPASS_*2",
        2,
        json!({"COMPASS_EXTERN2": 1.0, "COMPASS_ORIENT2": 2.0}),
        "flight.bin: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
    );
    let out = firmware::export(&json, Firmware::ArduPilot, None, None)
        .unwrap()
        .value;
    assert_eq!(out.method, "exact");
    let p = common::parameter_file(&out.text);
    assert_eq!(p["COMPASS_ORIENT2"], 101.0);
    assert!(p.contains_key("COMPASS_OFS2_X") && !p.contains_key("COMPASS_OFS_X"));
    for k in (0..c.log.len()).step_by(5) {
        let m_sensor = r_old.transpose() * c.log.mag_body_nt[k];
        let fw = ardupilot_apply(&p, "2", &m_sensor, regressor_values(&c.log, k).0);
        let want = c
            .model
            .body(&c.log.mag_body_nt[k], &model_values(&c.model, &c.log, k));
        assert!(
            (fw - want).norm() < EXACT_NT,
            "sample {k}: {}",
            (fw - want).norm()
        );
    }
}

/// A compass whose misalignment is exactly a standard rotation gets that enum, exact.
#[test]
fn ardupilot_external_compass_mounted_roll_180_off_gets_the_standard_enum() {
    let mut c = case(Rung::Symmetric, &[], 0.0);
    // The raw data as a compass set to None but mounted upside down (Roll180) would record it.
    let flip = standard(8);
    for m in c.log.mag_body_nt.iter_mut() {
        *m = flip.transpose() * *m;
    }
    let (a_sm, h_p) = (
        flip.transpose() * c.model.a_sm,
        flip.transpose() * c.model.h_p_nt,
    );
    c.model = Model::affine(Rung::Full, a_sm, h_p).unwrap();
    let json = report(
        &c.model,
        "ardu_pilot",
        "COMPASS_*",
        0,
        json!({"COMPASS_EXTERNAL": 1.0, "COMPASS_ORIENT": 0.0}),
        "x: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
    );
    let out = firmware::export(&json, Firmware::ArduPilot, None, None)
        .unwrap()
        .value;
    let p = common::parameter_file(&out.text);
    assert_eq!(p["COMPASS_ORIENT"], 8.0);
    assert!(!p.contains_key("CUST_ROT_ENABLE"));
    let check = out
        .orientation_check
        .expect("a 180° misalignment is checked");
    assert_eq!(check.best, 8);
    for k in (0..c.log.len()).step_by(9) {
        let fw = ardupilot_apply(&p, "", &c.log.mag_body_nt[k], 0.0);
        let want = c.model.body(&c.log.mag_body_nt[k], &[]);
        assert!(
            (fw - want).norm() < EXACT_NT,
            "sample {k}: {}",
            (fw - want).norm()
        );
    }
}

/// PX4 internal magnetometer on a board rotated Yaw180, symmetric model with current: exact
/// in the sensor frame, COMP in gauss per kA.
#[test]
fn px4_internal_magnetometer_with_current_is_exact() {
    let c = case(Rung::Symmetric, &["battery_current_a"], 0.0);
    let board = 4;
    let json = report(
        &c.model,
        "px4",
        "CAL_MAG1_",
        board,
        json!({"CAL_MAG1_ROT": -1.0, "SENS_BOARD_ROT": 4.0, "CAL_MAG1_ID": 396809.0, "CAL_MAG1_XOFF": 0.0, "CAL_MAG1_YOFF": 0.0, "CAL_MAG1_ZOFF": 0.0}),
        "x.ulg: PX4 ULog, PX4 1.14.0, FMU",
    );
    let out = firmware::export(&json, Firmware::Px4, None, None)
        .unwrap()
        .value;
    assert_eq!(out.method, "exact");
    assert!(out
        .text
        .contains("# Vehicle-Id Component-Id Name Value Type"));
    let p = common::parameter_file(&out.text);
    assert_eq!(p["CAL_MAG_COMP_TYP"], 2.0);
    assert_eq!(p["CAL_MAG1_ID"], 396809.0);
    assert!(out.text.contains("\tCAL_MAG_COMP_TYP\t2\t6"));
    for k in (0..c.log.len()).step_by(7) {
        let m_sensor = standard(board).transpose() * c.log.mag_body_nt[k];
        let (cur, thr) = regressor_values(&c.log, k);
        let fw = px4_apply(&p, 1, board, &m_sensor, cur, thr);
        let want = c
            .model
            .body(&c.log.mag_body_nt[k], &model_values(&c.model, &c.log, k));
        assert!(
            (fw - want).norm() < EXACT_NT,
            "sample {k}: {}",
            (fw - want).norm()
        );
    }
}

/// PX4 ≥ 1.14 external magnetometer mounted Yaw90, full model with throttle: custom rotation.
#[test]
fn px4_external_magnetometer_takes_a_custom_rotation() {
    let c = case(Rung::Full, &["throttle"], 0.0);
    let json = report(
        &c.model,
        "px4",
        "CAL_MAG0_",
        2,
        json!({"CAL_MAG0_ROT": 2.0, "CAL_MAG0_XOFF": 0.01, "CAL_MAG0_YOFF": 0.0, "CAL_MAG0_ZOFF": 0.0}),
        "x.ulg: PX4 ULog, PX4 1.14.0, FMU",
    );
    let out = firmware::export(&json, Firmware::Px4, None, None)
        .unwrap()
        .value;
    assert_eq!(out.method, "exact");
    let p = common::parameter_file(&out.text);
    assert_eq!(p["CAL_MAG0_ROT"], 100.0);
    assert_eq!(p["CAL_MAG_COMP_TYP"], 1.0);
    for k in (0..c.log.len()).step_by(5) {
        let m_sensor = standard(2).transpose() * c.log.mag_body_nt[k];
        let (cur, thr) = regressor_values(&c.log, k);
        let fw = px4_apply(&p, 0, 0, &m_sensor, cur, thr);
        let want = c
            .model
            .body(&c.log.mag_body_nt[k], &model_values(&c.model, &c.log, k));
        assert!(
            (fw - want).norm() < EXACT_NT,
            "sample {k}: {}",
            (fw - want).norm()
        );
    }
}

/// PX4 1.10 (offsets and diagonal scales only, applied to the sensor's axes before
/// `CAL_MAGn_ROT`), external magnetometer mounted at 45° (`CAL_MAG0_ROT = 1`, Yaw45): the truth
/// is a diagonal in the SENSOR frame, `b = R₄₅ · diag(s) · (m_s − off)`, which in the body frame
/// has off-diagonals of (s₀ − s₁)/2 = 0.055. The file must hold that diagonal (the export used to
/// write the body frame's diagonal, with XSCALE = YSCALE, or refuse a fitted one), both when the
/// model is the truth (projection, exact) and when it is not (turned by a misalignment the
/// vehicle cannot take without a custom rotation, and off the truth: refit on the log). The
/// file is applied by `px4_apply` above with `R₄₅` written here, and by the crate's emulation
/// (`loadable`).
///
/// Tolerances: the log has 5 nT per axis of noise and 0.01° of attitude noise over 600
/// samples, which bound the least-squares error on a scale to about 1e-5 and on an offset to
/// a few nT; 2e-4 and 20 nT are ten times that, while a body-frame diagonal or a missed
/// rotation misses the scales by 0.05 and the offsets by hundreds of nT. The exact case holds
/// float32 values only (EXACT_NT on the field, 1e-6 on a scale).
#[test]
fn px4_1_10_external_compass_at_45_degrees_gets_its_sensor_frame_diagonal() {
    let deg = std::f64::consts::PI / 180.0;
    let r45 = standard(1);
    let s_truth = Vector3::new(1.06, 0.95, 1.03);
    let off_truth_g = Vector3::new(0.04, -0.025, 0.06);
    // The sensor reads m_s = diag(s)⁻¹ R₄₅ᵀ b + off; the reader's raw body field is R₄₅ m_s.
    let a_sm = r45 * Matrix3::from_diagonal(&s_truth.map(|v| 1.0 / v)) * r45.transpose();
    let scenario = Scenario {
        a_s: a_sm - Matrix3::identity(),
        misalignment_rad: [0.0; 3],
        h_p_nt: r45 * off_truth_g * 1e5,
        trajectory: Trajectory::PaperSweep,
        samples: 600,
        rate_hz: 10.0,
        mag_noise_nt: 5.0,
        seed: 11,
        ..Scenario::default()
    };
    let mut log = simulate(&scenario).log;
    let parameters: BTreeMap<String, f64> = [
        ("CAL_MAG0_ID", 73225.0),
        ("CAL_MAG0_ROT", 1.0),
        ("CAL_MAG0_XOFF", 0.0),
        ("CAL_MAG0_YOFF", 0.0),
        ("CAL_MAG0_ZOFF", 0.0),
        ("CAL_MAG0_XSCALE", 1.0),
        ("CAL_MAG0_YSCALE", 1.0),
        ("CAL_MAG0_ZSCALE", 1.0),
        ("SENS_BOARD_ROT", 0.0),
        ("SENS_BOARD_X_OFF", 0.0),
        ("SENS_BOARD_Y_OFF", 0.0),
        ("SENS_BOARD_Z_OFF", 0.0),
    ]
    .iter()
    .map(|(n, v)| (n.to_string(), *v))
    .collect();
    let provenance = "sim.ulg: PX4 ULog, PX4 1.10.0, PX4_FMU_V3";
    log.provenance = vec![provenance.into()];
    log.onboard_calibration = Some(magcomp::log::OnboardCalibration {
        firmware: Firmware::Px4,
        source: "CAL_MAG0_".into(),
        offsets_nt: [0.0; 3],
        matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        scale: 1.0,
        motor_compensation_removed: false,
        orientation: Some(1),
        parameters: parameters.clone(),
        online_bias_nt: None,
        offsets_in_flight_nt: Vec::new(),
    });
    let field = ReferenceField::Constant(scenario.reference_ned_nt);
    let truth = Model::affine(Rung::Symmetric, a_sm, scenario.h_p_nt).unwrap();
    // A model that is not the truth (another flight's, say): turned by 2° and 1°, its matrix
    // off by 0.02 and its offsets by a few hundred nT. Only a fit on the log finds the truth.
    let other = Matrix3::new(0.02, 0.01, 0.0, 0.01, -0.02, 0.0, 0.0, 0.0, 0.01);
    let tilted = Model::affine(
        Rung::Full,
        (a_sm + other) * rz(2.0 * deg) * rx(-1.0 * deg),
        scenario.h_p_nt + Vector3::new(300.0, -200.0, 150.0),
    )
    .unwrap();
    let fw_rms = |p: &BTreeMap<String, f64>| {
        let (mut sum, n) = (0.0, log.len());
        for k in 0..n {
            let m_sensor = r45.transpose() * log.mag_body_nt[k];
            let b = log.q_ned_from_body[k].inverse_transform_vector(&field.at(k));
            sum += (px4_apply(p, 0, 0, &m_sensor, 0.0, 0.0) - b).norm_squared();
        }
        (sum / n as f64).sqrt()
    };
    let truth_params: BTreeMap<String, f64> = [
        ("CAL_MAG0_ROT", 1.0),
        ("CAL_MAG0_XSCALE", s_truth.x),
        ("CAL_MAG0_YSCALE", s_truth.y),
        ("CAL_MAG0_ZSCALE", s_truth.z),
        ("CAL_MAG0_XOFF", off_truth_g.x),
        ("CAL_MAG0_YOFF", off_truth_g.y),
        ("CAL_MAG0_ZOFF", off_truth_g.z),
    ]
    .iter()
    .map(|(n, v)| (n.to_string(), *v))
    .collect();
    let truth_rms = fw_rms(&truth_params);
    for (model, method, scale_tol, off_tol_nt) in [
        (&truth, "exact", 1e-6, 0.05),
        (&tilted, "refit", 2e-4, 20.0),
    ] {
        let json = report(
            model,
            "px4",
            "CAL_MAG0_",
            1,
            serde_json::to_value(&parameters).unwrap(),
            provenance,
        );
        let out = firmware::export(
            &json,
            Firmware::Px4,
            None,
            Some(ExportData {
                log: &log,
                field: &field,
            }),
        )
        .unwrap_or_else(|e| panic!("{method}: the export refused: {}", e.message))
        .value;
        let p = common::parameter_file(&out.text);
        assert!(
            p.keys()
                .all(|k| !k.contains("ODIAG") && !k.contains("COMP")),
            "{method}: {p:?}"
        );
        assert_eq!(p["CAL_MAG0_ROT"], 1.0, "{method}");
        for (axis, i) in [("X", 0), ("Y", 1), ("Z", 2)] {
            let s = p[&format!("CAL_MAG0_{axis}SCALE")];
            let off = p[&format!("CAL_MAG0_{axis}OFF")];
            assert!(
                (s - s_truth[i]).abs() < scale_tol,
                "{method}: {axis}SCALE {s} against {}",
                s_truth[i]
            );
            assert!(
                (off - off_truth_g[i]).abs() * 1e5 < off_tol_nt,
                "{method}: {axis}OFF {off} G against {} G",
                off_truth_g[i]
            );
        }
        // Applied as PX4 1.10 applies it, the file is as good as the truth on the log, and the
        // crate's emulation scores it the same on the same samples.
        let rms = fw_rms(&p);
        assert!(
            rms < truth_rms + 0.5,
            "{method}: {rms} nT against the truth's {truth_rms} nT"
        );
        let loadable = out.loadable.as_ref().unwrap().vector_rms_nt;
        assert!(
            (loadable - rms).abs() < 1e-6 * rms,
            "{method}: emulated {loadable} against {rms}"
        );
        assert_eq!(out.method, method);
    }
}

// ---------- not representable: the reported loss is the measured one ----------

/// The body-frame field a firmware computes from sample `k` with the parameters `p`.
fn firmware_body(
    p: &BTreeMap<String, f64>,
    c: &Case,
    firmware: Firmware,
    k: usize,
) -> Vector3<f64> {
    let (cur, thr) = regressor_values(&c.log, k);
    let m = c.log.mag_body_nt[k];
    match firmware {
        Firmware::ArduPilot => {
            let kval = if p.get("COMPASS_MOTCT") == Some(&1.0) {
                thr
            } else {
                cur
            };
            ardupilot_apply(p, "", &m, kval)
        }
        Firmware::Px4 => px4_apply(p, 0, 0, &m, cur, thr),
    }
}

fn measured_loss(text: &str, c: &Case, firmware: Firmware) -> (f64, f64, f64) {
    let p = common::parameter_file(text);
    let bound = c.model.bind(&c.log).unwrap();
    let (mut n, mut sv, mut sf, mut nh, mut sh) = (0usize, 0.0, 0.0, 0usize, 0.0);
    for k in 0..c.log.len() {
        // The model is used with the attitude at t + τ (the model's own lag interpolation), the
        // firmware with the attitude at the time stamp.
        let Some(q_model) = bound.attitude(k) else {
            continue;
        };
        let fw = firmware_body(&p, c, firmware, k);
        let m = c.log.mag_body_nt[k];
        let full = c.model.body(&m, &model_values(&c.model, &c.log, k));
        let q: &UnitQuaternion<f64> = &c.log.q_ned_from_body[k];
        let (a, b) = (q * fw, q_model * full);
        n += 1;
        sv += (a - b).norm_squared();
        sf += (fw.norm() - full.norm()).powi(2);
        if b.xy().norm() >= 1000.0 {
            let mut dh = a.y.atan2(a.x) - b.y.atan2(b.x);
            dh = (dh + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            nh += 1;
            sh += dh * dh;
        }
    }
    (
        (sv / n as f64).sqrt(),
        (sf / n as f64).sqrt(),
        (sh / nh as f64).sqrt().to_degrees(),
    )
}

/// The vector RMS of a parameter file's output, rotated to NED with the time stamp's attitude,
/// against the reference field: how close the firmware brings the log to the reference.
fn measured_against_reference(text: &str, c: &Case, firmware: Firmware) -> f64 {
    let p = common::parameter_file(text);
    let sum: f64 = (0..c.log.len())
        .map(|k| {
            (c.log.q_ned_from_body[k] * firmware_body(&p, c, firmware, k) - c.field.at(k))
                .norm_squared()
        })
        .sum();
    (sum / c.log.len() as f64).sqrt()
}

/// A full model with a lag and two regressors on an internal compass: the firmware form is
/// fitted on the log, and the loss it reports is what the independent formula measures.
#[test]
fn non_representable_models_report_the_loss_the_file_really_has() {
    for firmware in [Firmware::ArduPilot, Firmware::Px4] {
        let c = case(Rung::Full, &["battery_current_a", "throttle"], 0.03);
        let json = match firmware {
            Firmware::ArduPilot => report(
                &c.model,
                "ardu_pilot",
                "COMPASS_*",
                0,
                json!({"COMPASS_EXTERNAL": 0.0, "COMPASS_SCALE": 1.0}),
                "x: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
            ),
            Firmware::Px4 => report(
                &c.model,
                "px4",
                "CAL_MAG0_",
                0,
                json!({"CAL_MAG0_ROT": -1.0, "SENS_BOARD_ROT": 0.0, "CAL_MAG0_XOFF": 0.0, "CAL_MAG0_YOFF": 0.0, "CAL_MAG0_ZOFF": 0.0}),
                "x.ulg: PX4 ULog, PX4 1.14.0, FMU",
            ),
        };
        let data = ExportData {
            log: &c.log,
            field: &c.field,
        };
        let out = firmware::export(&json, firmware, None, Some(data))
            .unwrap()
            .value;
        assert_eq!(out.method, "refit", "{firmware:?}");
        assert!(
            out.not_representable.len() >= 3,
            "{:?}",
            out.not_representable
        );
        let loss = out.loss.clone().unwrap();
        let (v, f, h) = measured_loss(&out.text, &c, firmware);
        // float32 rounding of the file's values moves the measured loss by far less than 0.01 nT.
        assert!(
            (loss.vector_rms_nt - v).abs() < 0.01 + 1e-4 * v,
            "{firmware:?}: {} vs {v}",
            loss.vector_rms_nt
        );
        assert!(
            (loss.magnitude_rms_nt - f).abs() < 0.01 + 1e-4 * f,
            "{firmware:?}: {} vs {f}",
            loss.magnitude_rms_nt
        );
        assert!(
            (loss.heading_rms_deg - h).abs() < 1e-4 + 1e-4 * h,
            "{firmware:?}: {} vs {h}",
            loss.heading_rms_deg
        );
        assert!(v > 1.0, "a 3.6° misalignment must cost something: {v}");
        // The refit is exported because it is at least as close to the reference as the
        // projection (the file written without the log), both measured with the firmware formulas
        // written here (1 472 against 2 658 nT on this case); and the projection's loss it
        // reports is the one that file really has.
        let projection = firmware::export(&json, firmware, None, None).unwrap().value;
        let refit_nt = measured_against_reference(&out.text, &c, firmware);
        let projection_nt = measured_against_reference(&projection.text, &c, firmware);
        assert!(
            refit_nt <= projection_nt,
            "{firmware:?}: refit {refit_nt} nT, projection {projection_nt} nT from the reference"
        );
        let proj = out.projection_loss.unwrap();
        let (pv, pf, _) = measured_loss(&projection.text, &c, firmware);
        assert!(
            (proj.vector_rms_nt - pv).abs() < 0.01 + 1e-4 * pv
                && (proj.magnitude_rms_nt - pf).abs() < 0.01 + 1e-4 * pf,
            "{firmware:?}: projection loss {} / {} nT reported, {pv} / {pf} nT measured",
            proj.vector_rms_nt,
            proj.magnitude_rms_nt
        );
        let firmware_row = out.rows.iter().find(|r| r.kind == "firmware").unwrap();
        let model_row = out.rows.iter().find(|r| r.kind == "model").unwrap();
        assert!(firmware_row.vector_rms_nt >= model_row.vector_rms_nt - 1e-6);
    }
}

#[test]
fn a_reflection_is_an_error_naming_the_wiring() {
    let a_sm = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
    let model = Model::affine(Rung::Full, a_sm, Vector3::zeros()).unwrap();
    let json = report(&model, "ardu_pilot", "COMPASS_*", 0, json!({}), "x");
    let e = firmware::export(&json, Firmware::ArduPilot, None, None).unwrap_err();
    assert!(
        e.message.contains("reflection") && e.message.contains("mis-wired"),
        "{}",
        e.message
    );
}

#[test]
fn values_beyond_the_firmware_limits_are_warned_and_written_unchanged() {
    let model = Model::affine(
        Rung::Offsets,
        Matrix3::identity(),
        Vector3::new(-250_000.0, 0.0, 0.0),
    )
    .unwrap();
    let json = report(
        &model,
        "ardu_pilot",
        "COMPASS_*",
        0,
        json!({"COMPASS_EXTERNAL": 0.0}),
        "x: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
    );
    let out = firmware::export(&json, Firmware::ArduPilot, None, None).unwrap();
    assert_eq!(
        common::parameter_file(&out.value.text)["COMPASS_OFS_X"],
        2500.0
    );
    let w: Vec<String> = out.warnings.iter().map(|w| w.to_string()).collect();
    assert!(
        w.iter()
            .any(|w| w.contains("COMPASS_OFFS_MAX (1800)") && w.contains("arming")),
        "{w:?}"
    );
    assert!(
        w.iter()
            .any(|w| w.starts_with("COMPASS_OFS_X") && w.contains("1500")),
        "{w:?}"
    );
}

// ---------- round trip through the readers' own parameter handling ----------

#[test]
fn exported_files_read_back_undo_to_the_same_raw_field() {
    // ArduPilot, external compass 2 with a custom rotation and current.
    let c = case(Rung::Full, &["battery_current_a"], 0.0);
    let json = report(
        &c.model,
        "ardu_pilot",
        "COMPASS_*2",
        0,
        json!({"COMPASS_EXTERN2": 1.0, "COMPASS_ORIENT2": 0.0}),
        "x: ArduPilot DataFlash (ArduCopter V4.5.1 (abc))",
    );
    let out = firmware::export(&json, Firmware::ArduPilot, None, None)
        .unwrap()
        .value;
    let read = params::read(out.text.as_bytes()).unwrap();
    assert!(read.warnings.is_empty(), "{:?}", read.warnings);
    let p = &read.value.values;
    let ours = common::parameter_file(&out.text);
    let r_new = euler(
        ours["CUST_ROT1_ROLL"],
        ours["CUST_ROT1_PITCH"],
        ours["CUST_ROT1_YAW"],
    );
    for k in (0..c.log.len()).step_by(11) {
        let cur = regressor_values(&c.log, k).0;
        let logged = ardupilot_apply(&ours, "2", &c.log.mag_body_nt[k], cur);
        let mot = Vector3::new(
            ours["COMPASS_MOT2_X"],
            ours["COMPASS_MOT2_Y"],
            ours["COMPASS_MOT2_Z"],
        ) * 100.0
            * cur;
        let raw = params::undo_ardupilot(p, 1, &logged, &mot).unwrap();
        // The reader keeps the (new) orientation applied: the raw field in the new body frame.
        let want = r_new * c.log.mag_body_nt[k];
        assert!(
            // The firmware formula above reads the printed values as float32, the reader as
            // f64: two readings of one decimal differ by float32 rounding, hence EXACT_NT.
            (raw - want).norm() < EXACT_NT,
            "sample {k}: {}",
            (raw - want).norm()
        );
    }
    // PX4, internal magnetometer on a Yaw180 board, no regressor (the reader does not undo COMP).
    let c = case(Rung::Symmetric, &[], 0.0);
    let json = report(
        &c.model,
        "px4",
        "CAL_MAG0_",
        4,
        json!({"CAL_MAG0_ROT": -1.0, "SENS_BOARD_ROT": 4.0, "CAL_MAG0_XOFF": 0.0, "CAL_MAG0_YOFF": 0.0, "CAL_MAG0_ZOFF": 0.0}),
        "x.ulg: PX4 ULog, PX4 1.14.0, FMU",
    );
    let out = firmware::export(&json, Firmware::Px4, None, None)
        .unwrap()
        .value;
    let mut read = params::read(out.text.as_bytes()).unwrap().value.values;
    assert_eq!(
        params::read(out.text.as_bytes()).unwrap().value.format,
        params::ParamFormat::Qgc
    );
    // The file leaves the rotation of an internal sensor to the board, as PX4 does.
    read.insert("CAL_MAG0_ROT".into(), -1.0);
    read.insert("SENS_BOARD_ROT".into(), 4.0);
    let ours = common::parameter_file(&out.text);
    for k in (0..c.log.len()).step_by(11) {
        let m_sensor = standard(4).transpose() * c.log.mag_body_nt[k];
        let calibrated = px4_apply(&ours, 0, 4, &m_sensor, 0.0, 0.0);
        let raw = params::undo_px4(&read, 0, &calibrated).unwrap();
        assert!((raw - c.log.mag_body_nt[k]).norm() < EXACT_NT, "sample {k}");
    }
}

// ---------- the real flights, when the shared data are present ----------

#[test]
fn the_px4_flight_exports_with_its_existing_calibration_scored() {
    let Some(bytes) = common::shared_file("flights/px4_190_fmuv3_esc_status.ulg") else {
        return;
    };
    let req = magcomp::pipeline::FitRequest::default();
    let fitted = magcomp::pipeline::fit_bytes(&bytes, "px4_190.ulg", &req).unwrap();
    let json = serde_json::to_string(&fitted.report).unwrap();
    let log = magcomp::log::read_log(&bytes, "px4_190.ulg", &req.read)
        .unwrap()
        .value;
    let field = magcomp::reference::resolve(&log, &req.reference)
        .unwrap()
        .value
        .0;
    let out = firmware::export(
        &json,
        Firmware::Px4,
        None,
        Some(ExportData {
            log: &log,
            field: &field,
        }),
    )
    .unwrap()
    .value;
    let kinds: Vec<&str> = out.rows.iter().map(|r| r.kind.as_str()).collect();
    assert_eq!(kinds, ["raw", "existing", "model", "firmware"]);
    let row = |k: &str| out.rows.iter().find(|r| r.kind == k).unwrap().vector_rms_nt;
    // The fit beats the calibration the vehicle flew with, which beats the raw data.
    assert!(row("model") < row("existing") && row("existing") < row("raw"));
    // PX4 1.9 has no custom rotation: the firmware form loses a little, never more than the fit gains.
    assert!(row("firmware") >= row("model") && row("firmware") < row("existing"));
}

// ---------- every compass of a log in one file ----------

/// The vector RMS of a compass's file applied by [`ardupilot_apply`] to that compass's raw body
/// field, against the reference, on the samples outside the compass's excluded segments.
/// The log's raw field is already in the body frame (the reader keeps the orientation applied),
/// so the file's `COMPASS_ORIENTn`, which must be the log's own (or absent), is not applied
/// again.
fn ardupilot_file_rms(
    p: &BTreeMap<String, f64>,
    sfx: &str,
    log: &Log,
    field: &ReferenceField,
    excluded: &[magcomp::report::SegmentJson],
) -> (f64, usize) {
    let orient = format!("COMPASS_ORIENT{sfx}");
    let flown = log
        .onboard_calibration
        .as_ref()
        .and_then(|c| c.parameters.get(&orient).copied());
    // An internal compass has no orientation written; an external one keeps the log's.
    assert!(
        p.get(&orient).is_none() || p.get(&orient).copied() == flown,
        "{orient} is the log's own"
    );
    let mut p = p.clone();
    p.remove(&orient);
    let current = log
        .regressors
        .iter()
        .find(|r| r.name == "battery_current_a")
        .expect("the flight logs its battery current");
    let (mut sum, mut n) = (0.0, 0usize);
    for k in 0..log.len() {
        let t = log.time_s[k];
        if excluded
            .iter()
            .any(|s| s.input == 0 && t >= s.start_s && t <= s.end_s)
        {
            continue;
        }
        let out = ardupilot_apply(&p, sfx, &log.mag_body_nt[k], current.values[k]);
        let truth = log.q_ned_from_body[k].inverse() * field.at(k);
        let e = (out - truth).norm_squared();
        if e.is_finite() {
            sum += e;
            n += 1;
        }
    }
    ((sum / n as f64).sqrt(), n)
}

#[test]
fn the_ap437_flight_gives_one_file_with_both_compasses_and_one_motct() {
    let name = "flights/ap437_uob_auto_2023-07-06.bin";
    let Some(bytes) = common::shared_file(name) else {
        return;
    };
    // A binary log fits every compass by default; `all` says so explicitly.
    let mut req = magcomp::pipeline::FitRequest::default();
    req.read.mag_instance = Some("all".into());
    let fitted = magcomp::pipeline::fit_bytes(&bytes, "ap437.bin", &req).unwrap();
    let r = &fitted.report;
    let ids: Vec<&str> = r
        .compasses
        .iter()
        .map(|c| c.mag_instance.as_str())
        .collect();
    assert_eq!(ids, ["MAG", "MAG:1"]);
    // The top-level fields are the first compass's.
    assert_eq!(r.model, r.compasses[0].model);
    assert_eq!(r.verdict, r.compasses[0].verdict);
    assert_ne!(r.compasses[0].model, r.compasses[1].model);
    let json = serde_json::to_string(r).unwrap();
    let export = |force: bool, compasses: Vec<usize>| {
        firmware::compasses::export_bytes(
            &json,
            Firmware::ArduPilot,
            &firmware::compasses::Choice {
                compasses,
                mag_instances: Vec::new(),
                force,
            },
            Some((&bytes, "ap437.bin")),
            &magcomp::log::ReadOptions::default(),
            &magcomp::reference::ReferenceSpec::default(),
        )
        .unwrap()
        .value
    };
    let forced = export(true, Vec::new());
    let p = common::parameter_file(&forced.text);
    assert_eq!(forced.compasses.len(), 2);
    assert!(forced.compasses.iter().all(|c| c.included));
    assert!(p.contains_key("COMPASS_OFS_X") && p.contains_key("COMPASS_OFS2_X"));
    // One COMPASS_MOTCT for both compasses, the current type both chose.
    assert_eq!(
        forced.text.matches("\nCOMPASS_MOTCT,").count(),
        1,
        "{}",
        forced.text
    );
    assert_eq!(p.get("COMPASS_MOTCT"), Some(&2.0));
    // Each compass's loadable score is its own data under its own parameters, as an
    // independent ArduPilot formula applies the file: to 0.5 nT (float32 parameters, and the
    // emulation's samples are the same ones).
    for (k, sfx) in [(0, ""), (1, "2")] {
        let c = &forced.compasses[k];
        let mut read = magcomp::log::ReadOptions::default();
        read.mag_instance = Some(c.mag_instance.clone());
        let log = magcomp::log::read_log(&bytes, "ap437.bin", &read)
            .unwrap()
            .value;
        let field = magcomp::reference::resolve(&log, &req.reference)
            .unwrap()
            .value
            .0;
        let (rms, n) = ardupilot_file_rms(&p, sfx, &log, &field, &r.compasses[k].excluded_segments);
        let loadable = c.export.as_ref().unwrap().loadable.clone().unwrap();
        assert_eq!(n, loadable.samples, "compass {}", k + 1);
        assert!(
            (rms - loadable.vector_rms_nt).abs() < 0.5,
            "compass {}: the file gives {rms:.2} nT, the export claims {:.2} nT",
            k + 1,
            loadable.vector_rms_nt
        );
    }
    // Unforced, the do_not_load compass 2 is left out and the header says so.
    let plain = export(false, Vec::new());
    let grades: Vec<_> = plain
        .compasses
        .iter()
        .map(|c| c.export.as_ref().unwrap().verdict.grade)
        .collect();
    use magcomp::firmware::verdict::Grade;
    assert_eq!(grades, [Grade::Review, Grade::DoNotLoad]);
    // The file's grade is the worst of the compasses in it: review without compass 2,
    // do_not_load once it is forced in.
    assert_eq!(plain.file_grade, Grade::Review);
    assert_eq!(forced.file_grade, Grade::DoNotLoad);
    let p = common::parameter_file(&plain.text);
    assert!(p.contains_key("COMPASS_OFS_X") && !p.contains_key("COMPASS_OFS2_X"));
    assert!(plain.text.contains("1 of 2 compasses in this file"));
    assert!(
        plain.text.contains("left out: graded do_not_load"),
        "{}",
        plain.text
    );
    // `--compass 2 --force` writes compass 2 alone.
    let second = export(true, vec![2]);
    let p = common::parameter_file(&second.text);
    assert!(!p.contains_key("COMPASS_OFS_X") && p.contains_key("COMPASS_OFS2_X"));
}

// ---------- the command line ----------

/// Writes `magcomp simulate`'s 800-sample paper trajectory to `path`.
fn write_simulated_csv(path: &std::path::Path) {
    let sim = std::process::Command::new(env!("CARGO_BIN_EXE_magcomp"))
        .args(["simulate", "--samples", "800", "--trajectory", "paper"])
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    std::fs::write(path, &sim.stdout).unwrap();
}

#[test]
fn the_cli_writes_the_file_to_stdout_and_the_summary_to_stderr() {
    let bin = env!("CARGO_BIN_EXE_magcomp");
    let dir = std::env::temp_dir().join(format!("magcomp-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("sim.csv");
    let report = dir.join("report.json");
    write_simulated_csv(&csv);
    let fit = std::process::Command::new(bin)
        .arg("fit")
        .arg(&csv)
        .arg("--out")
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        fit.status.success(),
        "{}",
        String::from_utf8_lossy(&fit.stderr)
    );
    let out = std::process::Command::new(bin)
        .args(["export", "--firmware", "ardupilot", "--model"])
        .arg(&report)
        .arg(&csv)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let p = common::parameter_file(&String::from_utf8(out.stdout).unwrap());
    assert!(p.contains_key("COMPASS_OFS_X") && p.contains_key("COMPASS_DIA_Z"));
    assert!(
        stderr.contains("magcomp export:") && stderr.contains("firmware"),
        "{stderr}"
    );
    let bad = std::process::Command::new(bin)
        .args([
            "export",
            "--firmware",
            "ardupilot",
            "--compass",
            "4",
            "--model",
        ])
        .arg(&report)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("1 to 3"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `magcomp export` without a log measures the file on the log the report was fitted on, found
/// where `magcomp fit` read it, even when the report is kept elsewhere and the command runs in
/// a third directory; once that log is gone, it says the loss is not measured and grades the
/// file `review` (issue 25 item 5).
#[test]
fn export_without_a_log_finds_the_one_the_report_was_fitted_on() {
    let bin = env!("CARGO_BIN_EXE_magcomp");
    let root = std::env::temp_dir().join(format!("magcomp-export-path-{}", std::process::id()));
    let (logs, reports, elsewhere) = (root.join("logs"), root.join("reports"), root.join("cwd"));
    for d in [&logs, &reports, &elsewhere] {
        std::fs::create_dir_all(d).unwrap();
    }
    let csv = logs.join("sim.csv");
    let report = reports.join("report.json");
    write_simulated_csv(&csv);
    // The log is given relative to its directory, as a user in that directory types it.
    let fit = std::process::Command::new(bin)
        .current_dir(&logs)
        .args(["fit", "sim.csv", "--out"])
        .arg(&report)
        .output()
        .unwrap();
    assert!(
        fit.status.success(),
        "{}",
        String::from_utf8_lossy(&fit.stderr)
    );
    let export = || {
        let out = std::process::Command::new(bin)
            .current_dir(&elsewhere)
            .args(["export", "--firmware", "ardupilot", "--model"])
            .arg(&report)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let measured = export();
    assert!(
        !measured.contains("loss_not_measured") && measured.contains("the file as ArduPilot"),
        "the log where fit read it was not used:\n{measured}"
    );
    std::fs::remove_file(&csv).unwrap();
    let unmeasured = export();
    assert!(
        unmeasured.contains("loss_not_measured") && unmeasured.contains("review"),
        "{unmeasured}"
    );
    std::fs::remove_dir_all(&root).ok();
}
