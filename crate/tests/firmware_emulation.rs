//! The firmware emulation against formulas written here from `FIRMWARE.md` (plain arithmetic on
//! arrays, none of the crate's formulas), on synthetic cases per firmware era and on the real
//! flights in `../shared/data/`.
//!
//! Oracle chain: the firmware's own output is in the logs (read with the onboard calibration
//! kept); the reader undoes it into a raw field; the emulation, loading the vehicle's own
//! parameters, must give the logged output back. Synthetic cases pin each era's order, range
//! check and unit.

mod common;

use std::collections::BTreeMap;

use magcomp::firmware::emulate::{load, Vehicle};
use magcomp::log::{read_log, Firmware, ReadOptions};
use nalgebra::Vector3;

type V = [f64; 3];

fn params(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
    pairs.iter().map(|(n, v)| (n.to_string(), *v)).collect()
}

/// `m · v` with `m` given by rows.
fn mul(m: [[f64; 3]; 3], v: V) -> V {
    [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scaled(a: V, s: f64) -> V {
    a.map(|x| x * s)
}

fn assert_close(got: Vector3<f64>, want: V, tol: f64, what: &str) {
    let d =
        ((got.x - want[0]).powi(2) + (got.y - want[1]).powi(2) + (got.z - want[2]).powi(2)).sqrt();
    assert!(d <= tol, "{what}: got {got:?}, want {want:?} (|d| = {d})");
}

const X: V = [21_000.0, -3_500.0, 41_000.0];

/// A full ArduPilot compass-1 set in mGauss, per A for MOT.
fn ardupilot_set(scale: f64, dia: V) -> BTreeMap<String, f64> {
    params(&[
        ("COMPASS_OFS_X", 120.0),
        ("COMPASS_OFS_Y", -45.0),
        ("COMPASS_OFS_Z", 300.0),
        ("COMPASS_DIA_X", dia[0]),
        ("COMPASS_DIA_Y", dia[1]),
        ("COMPASS_DIA_Z", dia[2]),
        ("COMPASS_ODI_X", 0.02),
        ("COMPASS_ODI_Y", -0.01),
        ("COMPASS_ODI_Z", 0.03),
        ("COMPASS_SCALE", scale),
        ("COMPASS_MOT_X", 2.0),
        ("COMPASS_MOT_Y", -1.0),
        ("COMPASS_MOT_Z", 4.0),
        ("COMPASS_MOTCT", 2.0),
        ("COMPASS_EXTERNAL", 0.0),
    ])
}

/// ArduPilot from 3.6: `H = D · s · (x + OFS) + MOT · I` (FIRMWARE.md), nT = 100 × mGauss.
fn ardupilot_after(dia: V, s: f64, amps: f64) -> V {
    let d = [
        [dia[0], 0.02, -0.01],
        [0.02, dia[1], 0.03],
        [-0.01, 0.03, dia[2]],
    ];
    let ofs = [12_000.0, -4_500.0, 30_000.0];
    let mot = [200.0, -100.0, 400.0];
    add(mul(d, scaled(add(X, ofs), s)), scaled(mot, amps))
}

#[test]
fn ardupilot_from_3_6_applies_mot_after_the_matrix_and_checks_the_scale_range() {
    let amps = 17.5;
    let dia = [1.02, 0.97, 1.05];
    for (scale, applied) in [(1.2, 1.2), (1.6, 1.0), (0.5, 1.0), (0.0, 1.0)] {
        let vehicle = ardupilot_set(scale, dia);
        let v = Vehicle {
            firmware: Firmware::ArduPilot,
            version: Some((4, 5)),
            parameters: &vehicle,
        };
        let l = load(&v, &BTreeMap::new(), 0);
        assert_close(
            l.apply(&Vector3::from(X), amps),
            ardupilot_after(dia, applied, amps),
            1e-6,
            &format!("COMPASS_SCALE {scale}"),
        );
    }
}

#[test]
fn ardupilot_resets_an_all_zero_diagonal_except_in_4_3() {
    let vehicle = ardupilot_set(0.0, [0.0, 0.0, 0.0]);
    for (version, dia) in [((4, 5), [1.0, 1.0, 1.0]), ((4, 3), [0.0, 0.0, 0.0])] {
        let v = Vehicle {
            firmware: Firmware::ArduPilot,
            version: Some(version),
            parameters: &vehicle,
        };
        let l = load(&v, &BTreeMap::new(), 0);
        assert_close(
            l.apply(&Vector3::from(X), 3.0),
            ardupilot_after(dia, 1.0, 3.0),
            1e-6,
            &format!("{version:?}"),
        );
    }
}

#[test]
fn ardupilot_3_3_to_3_5_adds_mot_before_the_matrix() {
    let mut vehicle = ardupilot_set(0.0, [1.02, 0.97, 1.05]);
    vehicle.remove("COMPASS_SCALE");
    let v = Vehicle {
        firmware: Firmware::ArduPilot,
        version: Some((3, 4)),
        parameters: &vehicle,
    };
    let amps = 9.0;
    let d = [[1.02, 0.02, -0.01], [0.02, 0.97, 0.03], [-0.01, 0.03, 1.05]];
    let want = mul(
        d,
        add(
            add(X, [12_000.0, -4_500.0, 30_000.0]),
            scaled([200.0, -100.0, 400.0], amps),
        ),
    );
    assert_close(
        load(&v, &BTreeMap::new(), 0).apply(&Vector3::from(X), amps),
        want,
        1e-6,
        "3.4",
    );
}

#[test]
fn ardupilot_without_dia_in_its_list_drops_the_matrix_of_a_file() {
    // The 2014 firmware: offsets and MOT only, throttle as the regressor.
    let vehicle = params(&[
        ("COMPASS_OFS_X", 10.0),
        ("COMPASS_OFS_Y", 20.0),
        ("COMPASS_OFS_Z", -30.0),
        ("COMPASS_MOT_X", 0.0),
        ("COMPASS_MOT_Y", 0.0),
        ("COMPASS_MOT_Z", 0.0),
        ("COMPASS_MOTCT", 1.0),
    ]);
    let v = Vehicle {
        firmware: Firmware::ArduPilot,
        version: Some((3, 3)),
        parameters: &vehicle,
    };
    let file = params(&[
        ("COMPASS_OFS_X", 100.0),
        ("COMPASS_DIA_X", 1.6),
        ("COMPASS_ODI_X", 0.1),
        ("COMPASS_MOT_Z", 50.0),
    ]);
    let l = load(&v, &file, 0);
    assert_eq!(l.dropped, vec!["COMPASS_DIA_X", "COMPASS_ODI_X"]);
    let throttle = 0.6;
    let want = add(
        add(X, [10_000.0, 2_000.0, -3_000.0]),
        [0.0, 0.0, 5_000.0 * throttle],
    );
    assert_close(l.apply(&Vector3::from(X), throttle), want, 1e-6, "2014");
}

/// PX4 slot 0 set with a level adjustment, an external rotation and current compensation.
fn px4_set(version_has_new: bool) -> BTreeMap<String, f64> {
    let mut p = params(&[
        ("CAL_MAG0_ID", 123.0),
        ("CAL_MAG0_ROT", 2.0),
        ("CAL_MAG0_XOFF", 0.05),
        ("CAL_MAG0_YOFF", -0.02),
        ("CAL_MAG0_ZOFF", 0.1),
        ("CAL_MAG0_XSCALE", 1.03),
        ("CAL_MAG0_YSCALE", 0.98),
        ("CAL_MAG0_ZSCALE", 1.01),
        ("SENS_BOARD_X_OFF", 0.0),
        ("SENS_BOARD_Y_OFF", 0.0),
        ("SENS_BOARD_Z_OFF", 90.0),
    ]);
    if version_has_new {
        for (n, v) in [
            ("CAL_MAG0_XODIAG", 0.01),
            ("CAL_MAG0_YODIAG", -0.02),
            ("CAL_MAG0_ZODIAG", 0.015),
            ("CAL_MAG0_XCOMP", 0.3),
            ("CAL_MAG0_YCOMP", -0.1),
            ("CAL_MAG0_ZCOMP", 0.2),
            ("CAL_MAG_COMP_TYP", 2.0),
        ] {
            p.insert(n.into(), v);
        }
    }
    p
}

/// `R_z(90°)`: ROTATION_YAW_90 and the 90° level adjustment about z; rows.
const YAW_90: [[f64; 3]; 3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];

fn transpose(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]])
}

#[test]
fn px4_1_14_applies_level_adjustment_rotation_and_power_in_ka() {
    let vehicle = px4_set(true);
    let v = Vehicle {
        firmware: Firmware::Px4,
        version: Some((1, 14)),
        parameters: &vehicle,
    };
    let amps = 20.0;
    // The reader's raw body field is R m with R = level · rot = R_z(180°).
    let r = mul3(YAW_90, YAW_90);
    let m = mul(transpose(r), X);
    let s = [
        [1.03, 0.01, -0.02],
        [0.01, 0.98, 0.015],
        [-0.02, 0.015, 1.01],
    ];
    // COMP in gauss per kA, the current in kA: 0.3 G/kA × 0.02 kA = 0.006 G = 600 nT.
    let power = scaled([0.3e5, -0.1e5, 0.2e5], amps * 1e-3);
    let inner = add(add(m, power), [-5_000.0, 2_000.0, -10_000.0]);
    let want = mul(r, mul(s, inner));
    assert_close(
        load(&v, &BTreeMap::new(), 0).apply(&Vector3::from(X), amps),
        want,
        1e-6,
        "1.14",
    );
}

fn mul3(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

#[test]
fn px4_1_9_drops_odiag_and_comp_and_has_no_level_adjustment_for_an_external_magnetometer() {
    let vehicle = px4_set(false);
    let v = Vehicle {
        firmware: Firmware::Px4,
        version: Some((1, 9)),
        parameters: &vehicle,
    };
    let file = params(&[
        ("CAL_MAG0_XOFF", 0.06),
        ("CAL_MAG0_XODIAG", 0.2),
        ("CAL_MAG0_XCOMP", 1.0),
        ("CAL_MAG_COMP_TYP", 2.0),
    ]);
    let l = load(&v, &file, 0);
    assert_eq!(
        l.dropped,
        vec!["CAL_MAG0_XCOMP", "CAL_MAG0_XODIAG", "CAL_MAG_COMP_TYP"]
    );
    let m = mul(transpose(YAW_90), X);
    let inner = add(m, [-6_000.0, 2_000.0, -10_000.0]);
    let s = [[1.03, 0.0, 0.0], [0.0, 0.98, 0.0], [0.0, 0.0, 1.01]];
    let want = mul(YAW_90, mul(s, inner));
    assert_close(l.apply(&Vector3::from(X), 50.0), want, 1e-6, "1.9");
}

/// The real flights: the emulation of the vehicle's own parameters on the reader's raw field
/// gives back what the firmware logged (read with the calibration kept), through the version's
/// order, scale range, level adjustment (`SENS_BOARD_X/Y_OFF` are 0.76°/−2.94° and
/// −0.85°/−0.53° in the two newer PX4 logs) and rotation. Every one of these logs has
/// `COMPASS_MOTCT = 0` / `CAL_MAG_COMP_TYP = 0`, so no motor term enters and the emulation must
/// reproduce the logged field to rounding: the median difference below 1 nT (a wrong order, a
/// missing level adjustment or a scale applied out of range moves it by hundreds of nT).
#[test]
fn the_flown_calibration_reproduces_what_each_real_flight_logged() {
    for (file, instance, tolerance_nt) in [
        ("flights/ap437_uob_auto_2023-07-06.bin", None, 1.0),
        ("flights/ap437_uob_auto_2023-07-06.bin", Some("MAG:1"), 1.0),
        ("flights/ap33dev_erle_2014-11-26.BIN", None, 1.0),
        ("dataflash/sample_ac364.bin", None, 1.0),
        // vehicle_magnetometer, undone with the recovered online bias added back: the flown
        // calibration (with that bias) must give the published field back.
        (
            "flights/px4_1140_fmuv6c_2023-06-23.ulg",
            Some("vehicle_magnetometer:0"),
            1.0,
        ),
        ("flights/px4_190_fmuv3_esc_status.ulg", None, 1.0),
        ("ulog/sample_log_small.ulg", None, 1.0),
    ] {
        let Some(bytes) = common::shared_file(file) else {
            continue;
        };
        let mut options = ReadOptions {
            mag_instance: instance.map(str::to_string),
            ..Default::default()
        };
        let raw = read_log(&bytes, file, &options).unwrap().value;
        options.keep_onboard_calibration = true;
        let logged = read_log(&bytes, file, &options).unwrap().value;
        let Some(cal) = raw.onboard_calibration.as_ref() else {
            panic!("{file}: no onboard calibration read");
        };
        assert_eq!(raw.time_s, logged.time_s, "{file}: the same samples");
        let version = magcomp::firmware::export::version_from(&raw.provenance);
        let vehicle = Vehicle {
            firmware: cal.firmware,
            version,
            parameters: &cal.parameters,
        };
        let index = magcomp::firmware::params::source_index(cal);
        let mut loaded = load(&vehicle, &BTreeMap::new(), index);
        if let Some(b) = cal.online_bias_nt {
            loaded = loaded.with_online_bias(Vector3::from(b));
        }
        let flown = magcomp::firmware::emulate::Bound::new(loaded, &raw);
        let mut d: Vec<f64> = (0..raw.len())
            .map(|k| (flown.apply(k, &raw.mag_body_nt[k]) - logged.mag_body_nt[k]).norm())
            .filter(|v| v.is_finite())
            .collect();
        d.sort_by(f64::total_cmp);
        let median = d[d.len() / 2];
        eprintln!(
            "{file} {instance:?}: median |flown − logged| = {median:.2} nT over {} samples",
            d.len()
        );
        assert!(
            median < tolerance_nt,
            "{file} {instance:?}: median {median} nT"
        );
    }
}

/// The online bias PX4 1.14 logged in `magnetometer_bias_estimate` at t = 1964.027 s, while
/// disarmed (valid and stable; the vehicle armed at 1964.11 s), as decoded from the file by a
/// ULog decoder written apart from the crate (Python, `struct` on the `D` messages): the bias
/// the firmware then held for the flight, body frame, nT, per device.
const PX4_1140_LOGGED_BIAS_NT: [(&str, f64, [f64; 3]); 2] = [
    ("sensor_mag:0", 396321.0, [-1587.2, 2577.9, 25328.6]),
    ("sensor_mag:1", 396817.0, [702.7, -346.8, 729.4]),
];

/// Linear interpolation of `(t, v)` at `at` (`t` increasing), `None` outside or across a gap
/// longer than `max_gap_s`.
fn interpolate(t: &[f64], v: &[Vector3<f64>], at: f64, max_gap_s: f64) -> Option<Vector3<f64>> {
    let k = t.iter().position(|x| *x >= at)?;
    if k == 0 {
        return (t[0] == at).then_some(v[0]);
    }
    let (t0, t1) = (t[k - 1], t[k]);
    if t1 - t0 > max_gap_s {
        return None;
    }
    let f = (at - t0) / (t1 - t0);
    Some(v[k - 1] + (v[k] - v[k - 1]) * f)
}

/// PX4 1.14 publishes `vehicle_magnetometer = Correct(sensor_mag) − b` (FIRMWARE.md). The
/// reader takes the raw field from `sensor_mag` of the device `vehicle_magnetometer` publishes
/// first and recovers `b` from the two; it must match what the firmware logged as its estimate
/// before arming (both devices: 25.4 µT on the internal one, 1.1 µT on the external one), and
/// the flown calibration, which includes `b`, must give the published field back where the
/// same calibration without `b` misses it by |b|.
///
/// Tolerances: `b` within 500 nT per component (the pairs interpolate a 2 Hz published field
/// to each 1 Hz raw sample during turns; their spread is about 1.3 µT, so the median of 49
/// has a standard error near 250 nT); the flown field within 2 µT of the published one in
/// the median (the same interpolation, per sample), against 25 µT without `b`.
#[test]
fn px4_1_14_online_bias_is_recovered_from_sensor_mag_and_the_flown_calibration_includes_it() {
    let file = "flights/px4_1140_fmuv6c_2023-06-23.ulg";
    let Some(bytes) = common::shared_file(file) else {
        return;
    };
    for (k, (instance, device, logged_b)) in PX4_1140_LOGGED_BIAS_NT.iter().enumerate() {
        let options = ReadOptions {
            mag_instance: (k > 0).then(|| instance.to_string()),
            ..Default::default()
        };
        let raw = read_log(&bytes, file, &options).unwrap().value;
        assert!(
            raw.provenance
                .iter()
                .any(|p| p.starts_with(&format!("magnetometer: {instance} (raw)"))),
            "{instance}: {:?}",
            raw.provenance
        );
        let cal = raw
            .onboard_calibration
            .as_ref()
            .expect("the flown calibration");
        assert_eq!(cal.parameters[&format!("CAL_MAG{k}_ID")], *device);
        let b = cal.online_bias_nt.expect("b recovered");
        for c in 0..3 {
            assert!(
                (b[c] - logged_b[c]).abs() < 500.0,
                "{instance}: b = {b:?}, the firmware logged {logged_b:?}"
            );
        }
        // The published field of the same device, as logged.
        let published = read_log(
            &bytes,
            file,
            &ReadOptions {
                mag_instance: Some(format!("vehicle_magnetometer:{k}")),
                keep_onboard_calibration: true,
                ..Default::default()
            },
        )
        .unwrap()
        .value;
        let vehicle = Vehicle {
            firmware: Firmware::Px4,
            version: Some((1, 14)),
            parameters: &cal.parameters,
        };
        let without_b = load(&vehicle, &BTreeMap::new(), k);
        let with_b = without_b.clone().with_online_bias(Vector3::from(b));
        let (mut d_with, mut d_without) = (Vec::new(), Vec::new());
        for (i, t) in raw.time_s.iter().enumerate() {
            let Some(p) = interpolate(&published.time_s, &published.mag_body_nt, *t, 1.0) else {
                continue;
            };
            d_with.push((with_b.apply(&raw.mag_body_nt[i], 0.0) - p).norm());
            d_without.push((without_b.apply(&raw.mag_body_nt[i], 0.0) - p).norm());
        }
        let median = |d: &mut Vec<f64>| {
            d.sort_by(f64::total_cmp);
            d[d.len() / 2]
        };
        let (m_with, m_without) = (median(&mut d_with), median(&mut d_without));
        let b_norm = Vector3::from(b).norm();
        eprintln!(
            "{instance}: |b| = {b_norm:.0} nT; median |flown − published| {m_with:.0} nT with b, {m_without:.0} nT without, over {} samples",
            d_with.len()
        );
        assert!(d_with.len() >= 40, "{instance}: {} pairs", d_with.len());
        assert!(m_with < 2000.0, "{instance}: {m_with} nT with b");
        if b_norm > 10_000.0 {
            assert!(
                m_without > 0.8 * b_norm,
                "{instance}: {m_without} nT without b"
            );
        }
    }
}

/// ArduPilot's per-motor compensation, written here from `Compass_PerMotor.cpp`
/// (`scaled_output`, `compensate`) and `AP_Compass_Backend.cpp` (`correct_field`: it replaces
/// `MOT · k` for compass 1, added after the matrix from 3.6): per motor `i`,
/// `u = (pwm − MOT_PWM_MIN) / (MOT_PWM_MAX − MOT_PWM_MIN)`, nothing when `u ≤ 0`, else
/// `PMOTi · (u · V)^EXP`. No log in `../shared/data` has `COMPASS_PMOT_EN = 1`, so the log here
/// is simulated: four motors on shuffled channels (SERVO1 is motor 3, …), one stopped, a
/// battery current that `COMPASS_MOT`/`MOTCT = 2` would use and the firmware ignores.
#[test]
fn ardupilot_per_motor_compensation_as_compass_per_motor_computes_it() {
    let mut p = params(&[
        ("COMPASS_OFS_X", 10.0),
        ("COMPASS_OFS_Y", -20.0),
        ("COMPASS_OFS_Z", 5.0),
        ("COMPASS_DIA_X", 1.02),
        ("COMPASS_DIA_Y", 0.98),
        ("COMPASS_DIA_Z", 1.0),
        ("COMPASS_ODI_X", 0.01),
        ("COMPASS_ODI_Y", 0.0),
        ("COMPASS_ODI_Z", -0.02),
        ("COMPASS_MOT_X", 50.0),
        ("COMPASS_MOT_Y", 0.0),
        ("COMPASS_MOT_Z", 0.0),
        ("COMPASS_MOTCT", 2.0),
        ("COMPASS_PMOT_EN", 1.0),
        ("COMPASS_PMOT_EXP", 0.65),
        ("MOT_PWM_MIN", 1100.0),
        ("MOT_PWM_MAX", 1900.0),
    ]);
    // Motor i's compensation, mGauss per unit of scaled output.
    let pmot: [V; 4] = [
        [12.0, -3.0, 40.0],
        [-8.0, 5.0, 22.0],
        [3.0, 9.0, -15.0],
        [0.5, -6.0, 30.0],
    ];
    for (i, c) in pmot.iter().enumerate() {
        for (axis, v) in ["X", "Y", "Z"].iter().zip(c) {
            p.insert(format!("COMPASS_PMOT{}_{axis}", i + 1), *v);
        }
    }
    // SERVOn_FUNCTION 33 + i is motor i + 1.
    let servo_of_motor = [2, 4, 1, 3];
    for (i, ch) in servo_of_motor.iter().enumerate() {
        p.insert(format!("SERVO{ch}_FUNCTION"), 33.0 + i as f64);
    }
    let n = 20;
    let pwm = |ch: usize, k: usize| 1050.0 + 40.0 * k as f64 + 25.0 * ch as f64;
    let volts = |k: usize| 16.8 - 0.05 * k as f64;
    let raw: Vec<V> = (0..n)
        .map(|k| [X[0] + 100.0 * k as f64, X[1], X[2] - 50.0 * k as f64])
        .collect();
    let mut log = magcomp::log::Log {
        time_s: (0..n).map(|k| k as f64 * 0.1).collect(),
        mag_body_nt: raw.iter().map(|v| Vector3::from(*v)).collect(),
        ..Default::default()
    };
    for ch in 1..=4 {
        log.regressors.push(magcomp::log::Regressor {
            name: format!("rcou_c{ch}_us"),
            values: (0..n).map(|k| pwm(ch, k)).collect(),
        });
    }
    log.regressors.push(magcomp::log::Regressor {
        name: "battery_current_a".into(),
        values: vec![20.0; n],
    });
    let without_voltage = log.clone();
    log.regressors.push(magcomp::log::Regressor {
        name: "battery_voltage_v".into(),
        values: (0..n).map(volts).collect(),
    });
    let vehicle = Vehicle {
        firmware: Firmware::ArduPilot,
        version: Some((4, 5)),
        parameters: &p,
    };
    let d = [[1.02, 0.01, 0.0], [0.01, 0.98, -0.02], [0.0, -0.02, 1.0]];
    let ofs = [1000.0, -2000.0, 500.0];
    let loaded = load(&vehicle, &BTreeMap::new(), 0);
    let bound = magcomp::firmware::emulate::Bound::new(loaded.clone(), &log);
    assert!(!bound.regressor_missing());
    let mut stopped = 0;
    for k in 0..n {
        let mut motor = [0.0; 3];
        for (i, ch) in servo_of_motor.iter().enumerate() {
            let u = (pwm(*ch, k) - 1100.0) / 800.0;
            if u <= 0.0 {
                stopped += 1;
                continue;
            }
            motor = add(motor, scaled(pmot[i], 100.0 * (u * volts(k)).powf(0.65)));
        }
        let want = add(mul(d, add(raw[k], ofs)), motor);
        assert_close(
            bound.apply(k, &log.mag_body_nt[k]),
            want,
            1e-6,
            &format!("sample {k}"),
        );
    }
    assert!(stopped > 0, "a stopped motor is exercised");
    // Without the voltage the firmware's input is missing: no motor term, and it says so.
    let bare = magcomp::firmware::emulate::Bound::new(loaded, &without_voltage);
    assert!(bare.regressor_missing());
    assert_close(
        bare.apply(3, &without_voltage.mag_body_nt[3]),
        mul(d, add(raw[3], ofs)),
        1e-6,
        "no voltage",
    );
    // Compass 2 has no per-motor compensation: COMPASS_MOT2 × current applies.
    let mut p2 = p.clone();
    for (n2, v) in [
        ("COMPASS_OFS2_X", 0.0),
        ("COMPASS_OFS2_Y", 0.0),
        ("COMPASS_OFS2_Z", 0.0),
        ("COMPASS_DIA2_X", 1.0),
        ("COMPASS_DIA2_Y", 1.0),
        ("COMPASS_DIA2_Z", 1.0),
        ("COMPASS_MOT2_X", 7.0),
        ("COMPASS_MOT2_Y", 0.0),
        ("COMPASS_MOT2_Z", 0.0),
    ] {
        p2.insert(n2.into(), v);
    }
    let v2 = Vehicle {
        parameters: &p2,
        ..vehicle
    };
    let second = magcomp::firmware::emulate::Bound::new(load(&v2, &BTreeMap::new(), 1), &log);
    assert_close(
        second.apply(0, &log.mag_body_nt[0]),
        add(raw[0], [700.0 * 20.0, 0.0, 0.0]),
        1e-6,
        "compass 2",
    );
}

/// PX4 up to 1.11 scales each axis in the sensor frame, before the rotation
/// (`((raw · range_scale) − x_offset) · x_scale` in the driver, then `CAL_MAGn_ROT` in the
/// sensors module; FIRMWARE.md): with a 45° mounting (`ROTATION_YAW_45`) the diagonal scales are
/// not diagonal in the body frame. Written here: `c = R₄₅ · diag(s) · (R₄₅ᵀ x − off)`, with
/// `R₄₅` the yaw rotation by +45° and no level adjustment of an external magnetometer before
/// 1.12; a file's `ODIAG` is dropped.
#[test]
fn px4_1_10_diagonal_scales_apply_in_the_sensor_frame_before_a_45_degree_rotation() {
    let p = params(&[
        ("CAL_MAG0_ID", 7.0),
        ("CAL_MAG0_ROT", 1.0),
        ("CAL_MAG0_XOFF", 0.01),
        ("CAL_MAG0_YOFF", -0.02),
        ("CAL_MAG0_ZOFF", 0.03),
        ("CAL_MAG0_XSCALE", 1.0),
        ("CAL_MAG0_YSCALE", 1.0),
        ("CAL_MAG0_ZSCALE", 1.0),
        ("SENS_BOARD_ROT", 0.0),
        ("SENS_BOARD_X_OFF", 2.0),
    ]);
    let vehicle = Vehicle {
        firmware: Firmware::Px4,
        version: Some((1, 10)),
        parameters: &p,
    };
    let file = params(&[
        ("CAL_MAG0_XOFF", 0.05),
        ("CAL_MAG0_YOFF", 0.0),
        ("CAL_MAG0_ZOFF", -0.01),
        ("CAL_MAG0_XSCALE", 1.2),
        ("CAL_MAG0_YSCALE", 0.9),
        ("CAL_MAG0_ZSCALE", 1.05),
        ("CAL_MAG0_XODIAG", 0.1),
    ]);
    let loaded = load(&vehicle, &file, 0);
    assert_eq!(loaded.dropped, vec!["CAL_MAG0_XODIAG".to_string()]);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let r45 = [[h, -h, 0.0], [h, h, 0.0], [0.0, 0.0, 1.0]];
    let m_s = mul(transpose(r45), X);
    let off = [5000.0, 0.0, -1000.0];
    let scaled_s = [
        1.2 * (m_s[0] - off[0]),
        0.9 * (m_s[1] - off[1]),
        1.05 * (m_s[2] - off[2]),
    ];
    assert_close(
        loaded.apply(&Vector3::from(X), 0.0),
        mul(r45, scaled_s),
        1e-6,
        "1.10, 45°",
    );
}
