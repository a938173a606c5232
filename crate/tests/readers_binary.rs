//! Binary reader tests (issue 10): old DataFlash layouts (TimeMS clocks, GPS Week/TimeMS, units
//! without FMTU), FMTU written late, a type defined again mid-log, damaged and truncated files
//! that are read past the damage, impossible definitions, regressor streams of both formats, and
//! PX4 coverage (appended data, sensor_combined, vehicle_global_position, dropouts, several
//! magnetometers matched to CAL_MAGn_ID). Fixtures come from the small writers in
//! `readers_util`; the real 2014 log in `../../shared/data` is checked against IGRF when present
//! (its absence is a visible skip, and a failure under CI: `common::shared_file`).

mod common;
mod readers_util;

use magcomp::log::{read_log, Log, ReadOptions};
use magcomp::reference::{self, ReferenceSpec};
use nalgebra::{UnitQuaternion, Vector3};
use readers_util::*;

const D: f64 = std::f64::consts::PI / 180.0;

/// A field of about 45 600 nT dipping 58° (northern Spain, 2014), NED.
fn h_ned() -> Vector3<f64> {
    Vector3::new(23900.0, -400.0, 38850.0)
}

fn opts() -> ReadOptions {
    ReadOptions::default()
}

/// Roll ±25°, pitch ±20°, yaw through a full turn (degrees), as the reader tests use.
fn attitudes(n: usize) -> Vec<(f64, f64, f64)> {
    (0..n)
        .map(|k| {
            let t = k as f64 / n as f64;
            (
                25.0 * (2.0 * std::f64::consts::PI * 5.0 * t).cos(),
                20.0 * (2.0 * std::f64::consts::PI * 7.0 * t).sin(),
                -180.0 + 360.0 * t * 0.999,
            )
        })
        .collect()
}

fn regressor<'a>(log: &'a Log, name: &str) -> Option<&'a Vec<f64>> {
    log.regressors
        .iter()
        .find(|r| r.name == name)
        .map(|r| &r.values)
}

/// GPS week 1820 started on Sunday 2014-11-23; Wednesday 17:51:59 UTC is 323 535 s into it with
/// the 16 leap seconds of 2014 (GPS − UTC).
const WEEK: u16 = 1820;
const TOW0_MS: u32 = 323_535_000;
const LEAP_2014_S: f64 = 16.0;

fn unix_of(week: u16, tow_ms: u32) -> f64 {
    315_964_800.0 + week as f64 * 604_800.0 + tow_ms as f64 * 1e-3 - LEAP_2014_S
}

/// Current (A), throttle (0–1) and servo output (µs) at sample `k`.
fn current_a(k: usize) -> f64 {
    15.0 + 10.0 * (k as f64 * 0.05).sin()
}
fn throttle(k: usize) -> f64 {
    0.5 + 0.3 * (k as f64 * 0.03).cos()
}

/// An ArduCopter 3.2/3.3-dev log: `TimeMS` clocks, the old GPS layout, no FMTU, CURR in
/// centiamperes, CTUN.ThrOut 0…1000, MAG with MOfsX.. (motor compensation proportional to the
/// current). Returns the bytes and the raw body field (nT) per MAG sample.
fn old_dataflash(n: usize) -> (Vec<u8>, Vec<Vector3<f64>>) {
    let mut w = DataFlashWriter::new_old();
    w.define(
        "MAG",
        "Ihhhhhhhhh",
        "TimeMS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ",
        None,
    );
    w.define(
        "ATT",
        "IccccCCCC",
        "TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
        None,
    );
    w.define(
        "GPS",
        "BIHBcLLeeEefI",
        "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T",
        None,
    );
    w.define(
        "CURR",
        "IhIhhhf",
        "TimeMS,ThrOut,ThrInt,Volt,Curr,Vcc,CurrTot",
        None,
    );
    w.define(
        "CTUN",
        "Ihhhffecchh",
        "TimeMS,ThrIn,AngBst,ThrOut,DAlt,Alt,BarAlt,DSAlt,SAlt,DCRt,CRt",
        None,
    );
    w.define(
        "RCOU",
        "Ihhhhhhhh",
        "TimeMS,Ch1,Ch2,Ch3,Ch4,Ch5,Ch6,Ch7,Ch8",
        None,
    );
    let ofs = [-36i16, 1, -56];
    for (k, v) in ["X", "Y", "Z"].iter().zip(ofs) {
        w.param_old(&format!("COMPASS_OFS_{k}"), v as f32);
    }
    let mut raw = Vec::new();
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let t_ms = 30_000 + 100 * k as u32;
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
        let yaw_cd = ((y + 360.0) % 360.0 * 100.0).round() as u16;
        w.write("ATT", &att_fields(Bytes::new().u32(t_ms), r, p, yaw_cd));
        // The attitude as logged (centidegrees), so the field is exact to the mG rounding.
        let q_logged = UnitQuaternion::from_euler_angles(
            ((r * 100.0).round() / 100.0) * D,
            ((p * 100.0).round() / 100.0) * D,
            (yaw_cd as f64 / 100.0) * D,
        );
        let _ = q;
        let body_mg = (q_logged.inverse() * h_ned()) / 100.0 + Vector3::new(40.0, -20.0, 60.0);
        let body_mg = body_mg.map(|x| x.round());
        let mot = Vector3::new(0.8, -0.5, 0.3) * current_a(k);
        let mot = mot.map(|x| x.round());
        let logged = body_mg + Vector3::new(ofs[0] as f64, ofs[1] as f64, ofs[2] as f64) + mot;
        raw.push(body_mg * 100.0);
        let mag = Bytes::new()
            .u32(t_ms)
            .i16(logged.x as i16)
            .i16(logged.y as i16)
            .i16(logged.z as i16)
            .i16(ofs[0])
            .i16(ofs[1])
            .i16(ofs[2])
            .i16(mot.x as i16)
            .i16(mot.y as i16)
            .i16(mot.z as i16);
        w.write("MAG", &mag);
        let curr = Bytes::new()
            .u32(t_ms)
            .i16((throttle(k) * 1000.0).round() as i16)
            .u32(0)
            .i16(1480)
            .i16((current_a(k) * 100.0).round() as i16)
            .i16(5000)
            .f32(0.0);
        w.write("CURR", &curr);
        let ctun = Bytes::new()
            .u32(t_ms)
            .i16(0)
            .i16(0)
            .i16((throttle(k) * 1000.0).round() as i16)
            .f32(0.0)
            .f32(0.0)
            .i32(0)
            .i16(0)
            .i16(0)
            .i16(0)
            .i16(0);
        w.write("CTUN", &ctun);
        let mut rc = Bytes::new().u32(t_ms);
        for ch in 0..8 {
            let v = if ch < 4 {
                1500.0 + 300.0 * throttle(k + ch)
            } else {
                1500.0
            };
            rc = rc.i16(v as i16);
        }
        w.write("RCOU", &rc);
        if k % 2 == 0 {
            let gps = Bytes::new()
                .u8(3)
                .u32(TOW0_MS + 100 * k as u32)
                .u16(WEEK)
                .u8(9)
                .i16(150)
                .i32(428_500_000 + 10 * k as i32)
                .i32(-26_500_000)
                .i32(1500)
                .i32(51_800)
                .u32(0)
                .u32(0)
                .f32(0.0)
                .u32(t_ms + 20);
            w.write("GPS", &gps);
        }
    }
    (w.buf, raw)
}

#[test]
fn old_dataflash_layout_gives_position_utc_units_and_regressors() {
    let n = 300;
    let (bytes, raw) = old_dataflash(n);
    let p = read_log(&bytes, "old.bin", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= n - 2, "{} {:?}", log.len(), p.warnings);
    // The calibration undone (offsets and per-sample motor compensation): exact to rounding.
    for i in 0..log.len() {
        let k = ((log.time_s[i] - 30.0) / 0.1).round() as usize;
        assert!(
            (log.mag_body_nt[i] - raw[k]).norm() < 1e-6,
            "sample {i}: {:?} vs {:?}",
            log.mag_body_nt[i],
            raw[k]
        );
    }
    // Position from the old GPS layout: degrees × 1e7 and centimetres.
    let pos = log.position.as_ref().expect("position");
    assert!((pos[0].lat_rad / D - 42.85).abs() < 1e-4, "{:?}", pos[0]);
    assert!((pos[0].lon_rad / D + 2.65).abs() < 1e-6);
    assert!((pos[0].height_m - 518.0).abs() < 1e-9);
    // UTC from Week + TimeMS with boot time from T: the fix at k was logged at 30 s + 0.1 k + 0.02.
    let utc = log.utc_unix_s.as_ref().expect("UTC");
    for i in [0, log.len() / 2, log.len() - 1] {
        let boot = log.time_s[i];
        let want = unix_of(WEEK, TOW0_MS) + (boot - 30.02);
        assert!(
            (utc[i] - want).abs() < 1e-6,
            "sample {i}: {} vs {want}",
            utc[i]
        );
    }
    // Units without FMTU: centiamperes and throttle 0…1000 scaled.
    let cur = regressor(log, "battery_current_a").expect("battery current");
    let thr = regressor(log, "throttle").expect("throttle");
    for i in 0..log.len() {
        let k = ((log.time_s[i] - 30.0) / 0.1).round() as usize;
        assert!((cur[i] - current_a(k)).abs() <= 0.005 + 1e-9, "{}", cur[i]);
        assert!((thr[i] - throttle(k)).abs() <= 0.0005 + 1e-9, "{}", thr[i]);
    }
    for ch in 1..=4 {
        assert!(regressor(log, &format!("rcou_c{ch}_us")).is_some(), "{ch}");
    }
    assert!(
        regressor(log, "rcou_c5_us").is_none(),
        "a constant channel is left out"
    );
    let prov = log.provenance.join("\n");
    assert!(prov.contains("GPS.TimeMS/Week"), "{prov}");
    assert!(
        prov.contains("CURR.Curr (A)") && prov.contains("no FMTU"),
        "{prov}"
    );
    assert!(prov.contains("from the old layout's T"), "{prov}");
    // The reference resolves to IGRF along the track with no options.
    let r = reference::resolve(log, &ReferenceSpec::default()).unwrap();
    assert_eq!(r.value.1.kind, "igrf_track");
}

/// ArduPilot 4.x's `MAG` layout (instanced by `I`, motor compensation in `MOX`..).
const MAG_FORMAT: &str = "QBhhhhhhhhhBI";
const MAG_LABELS: &str = "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S";

/// Defines ArduPilot 4.x's `MAG` (with `mag_units` as its FMTU, when given) and `ATT` (with its
/// FMTU); returns the type of `MAG`.
fn define_mag_att(w: &mut DataFlashWriter, mag_units: Option<(&str, &str)>) -> u8 {
    let mag = w.define("MAG", MAG_FORMAT, MAG_LABELS, mag_units);
    w.define(
        "ATT",
        "QccccCCCC",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
        Some(("sddddhhdh", "FBBBBBBBB")),
    );
    mag
}

/// An `ATT` payload after its time stamp (`ccccCCCC`): roll and pitch in degrees, yaw in
/// centidegrees, the desired angles and errors zero.
fn att_fields(stamp: Bytes, roll_deg: f64, pitch_deg: f64, yaw_cd: u16) -> Bytes {
    stamp
        .i16(0)
        .i16((roll_deg * 100.0).round() as i16)
        .i16(0)
        .i16((pitch_deg * 100.0).round() as i16)
        .u16(0)
        .u16(yaw_cd)
        .u16(0)
        .u16(0)
}

/// An ArduPilot 4.x `MAG` payload of instance 0 (`QBhhhhhhhhhBI`): the logged field and the motor
/// compensation in milligauss, no offsets, healthy.
fn mag_message(t_us: u64, logged_mg: &Vector3<f64>, mot_mg: &Vector3<f64>) -> Bytes {
    Bytes::new()
        .u64(t_us)
        .u8(0)
        .i16(logged_mg.x as i16)
        .i16(logged_mg.y as i16)
        .i16(logged_mg.z as i16)
        .i16(0)
        .i16(0)
        .i16(0)
        .i16(mot_mg.x as i16)
        .i16(mot_mg.y as i16)
        .i16(mot_mg.z as i16)
        .u8(1)
        .u32(0)
}

#[test]
fn fmtu_written_after_the_first_samples_and_new_field_names() {
    // ArduPilot 4.x: MAG with `I` and MOX.., the FMTU of MAG after its first messages.
    let mut w = DataFlashWriter::new();
    define_mag_att(&mut w, None);
    let n = 100;
    let mut raw = Vec::new();
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let t_us = 1_000_000 + 100_000 * k as u64;
        if k == 5 {
            w.units_for("MAG", "s#GGGGGGGGG-s", "F-CCCCCCCCC-F");
        }
        let yaw_cd = ((y + 360.0) % 360.0 * 100.0).round() as u16;
        w.write("ATT", &att_fields(Bytes::new().u64(t_us), r, p, yaw_cd));
        let q = UnitQuaternion::from_euler_angles(
            ((r * 100.0).round() / 100.0) * D,
            ((p * 100.0).round() / 100.0) * D,
            (yaw_cd as f64 / 100.0) * D,
        );
        let body_mg = ((q.inverse() * h_ned()) / 100.0).map(|x| x.round());
        let mot = Vector3::new(7.0, -4.0, 3.0);
        raw.push(body_mg * 100.0);
        let logged = body_mg + mot;
        w.write("MAG", &mag_message(t_us + 500, &logged, &mot));
    }
    let p = read_log(&w.buf, "late_fmtu.bin", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= n - 2, "{}", log.len());
    // Every sample in the same unit (the first five came before their FMTU), and MOX removed.
    for i in 0..log.len() {
        let k = ((log.time_s[i] - 1.0005) / 0.1).round() as usize;
        assert!(
            (log.mag_body_nt[i] - raw[k]).norm() < 1e-6,
            "sample {i}: {:?} vs {:?}",
            log.mag_body_nt[i],
            raw[k]
        );
    }
    assert!(log.provenance.iter().any(|s| s.contains("FMTU/MULT")));
    assert!(!p.warnings.iter().any(|w| w.message.contains("no FMTU")));
}

#[test]
fn a_type_defined_again_mid_log_keeps_its_series_and_counts() {
    // The reader works out each message type's decoding once per FMT; a second FMT of the same
    // type (the same layout here) starts a new plan, which must feed the same series and add to
    // the same counts.
    let mut w = DataFlashWriter::new();
    let mag_ty = define_mag_att(&mut w, Some(("s#GGGGGGGGG-s", "F-CCCCCCCCC-F")));
    let n = 120;
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        if k == n / 2 {
            w.raw_fmt(mag_ty, 3 + 32, "MAG", MAG_FORMAT, MAG_LABELS);
        }
        let t_us = 1_000_000 + 100_000 * k as u64;
        let yaw_cd = ((y + 360.0) % 360.0 * 100.0).round() as u16;
        w.write("ATT", &att_fields(Bytes::new().u64(t_us), r, p, yaw_cd));
        let logged = Vector3::new(200.0, -30.0, 400.0 + k as f64);
        w.write("MAG", &mag_message(t_us + 500, &logged, &Vector3::zeros()));
    }
    let p = read_log(&w.buf, "refmt.bin", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= n - 2, "{}", log.len());
    // Milligauss scaled by the FMTU multiplier on both sides of the second FMT.
    let last = log.len() - 1;
    let k_last = ((log.time_s[last] - 1.0005) / 0.1).round() as i16;
    assert!((log.mag_body_nt[last].z - (400 + k_last) as f64 * 100.0).abs() < 1e-6);
    let inspection = magcomp::log::inspect::inspect(&w.buf, "refmt.bin", &opts())
        .unwrap()
        .value;
    let mag = inspection.streams.iter().find(|s| s.name == "MAG").unwrap();
    assert_eq!(mag.count, n);
}

#[test]
fn damaged_dataflash_is_read_past_the_damage() {
    let (bytes, _) = old_dataflash(300);
    let whole = read_log(&bytes, "old.bin", &opts()).unwrap().value.len();
    let mut rng = XorShift(0x5eed_0010);
    // Overwrite 700 bytes in the middle, and insert 333 bytes of noise further on.
    let mut damaged = bytes.clone();
    let at = damaged.len() / 3;
    for b in &mut damaged[at..at + 700] {
        *b = rng.next() as u8;
    }
    let ins = damaged.len() * 2 / 3;
    let noise: Vec<u8> = (0..333).map(|_| rng.next() as u8).collect();
    damaged.splice(ins..ins, noise);
    let p = read_log(&damaged, "damaged.bin", &opts()).unwrap();
    let log = &p.value;
    // 700 bytes hold about 5 samples of all seven messages (132 bytes a sample); the insertion
    // costs at most the one message it lands in. Allow 10 lost samples.
    assert!(log.len() + 10 >= whole, "{} of {whole}", log.len());
    assert!(log.time_s.last().unwrap() > &59.0, "read past the damage");
    let w = p
        .warnings
        .iter()
        .find(|w| w.message.contains("damaged region"))
        .unwrap_or_else(|| panic!("{:?}", p.warnings));
    assert!(w.message.contains("2 damaged region(s)"), "{}", w.message);
    let loc = w.location.as_deref().unwrap_or("");
    let first: usize = loc.trim_start_matches("byte ").parse().unwrap();
    assert!(first >= at && first < at + 200, "{loc} vs {at}");
    // A truncated file: the warning says the file ends inside a message.
    let cut = &bytes[..bytes.len() - 5];
    let p = read_log(cut, "cut.bin", &opts()).unwrap();
    assert!(
        p.warnings.iter().any(|w| w.message.contains("ends inside")),
        "{:?}",
        p.warnings
    );
}

#[test]
fn impossible_fmt_definitions_are_refused_with_a_warning() {
    let (bytes, _) = old_dataflash(100);
    let mut w = DataFlashWriter::new_old();
    w.raw_fmt(0xF0, 2, "SHRT", "I", "A");
    w.raw_fmt(0xF1, 200, "LONG", "I", "A");
    w.raw_fmt(0xF2, 7, "UNKN", "xy", "A,B");
    w.raw_fmt(0x80, 12, "FMT", "B", "A");
    let mut data = w.buf;
    // The rest of a valid log after the bad definitions (its own FMT bootstrap included).
    data.extend_from_slice(&bytes);
    let p = read_log(&data, "badfmt.bin", &opts()).unwrap();
    assert!(p.value.len() >= 98);
    let w = p
        .warnings
        .iter()
        .find(|w| w.message.contains("FMT definition"))
        .unwrap_or_else(|| panic!("{:?}", p.warnings));
    assert!(w.message.starts_with("4 FMT"), "{}", w.message);
    assert!(w.message.contains("disagrees with its format"));
    assert!(w.message.contains("a character ArduPilot does not define"));
    assert!(w.message.contains("shorter than the 3-byte header"));
    assert!(w.message.contains("redefines FMT"));
}

// ---------------------------------------------------------------------------------------------
// ULog.

const ESC_REPORT_FMT: &str =
    "uint32_t esc_errorcount;int32_t esc_rpm;float esc_voltage;float esc_current";
const ESC_STATUS_FMT: &str =
    "uint64_t timestamp;uint16_t counter;uint8_t esc_count;uint8_t esc_connectiontype;esc_report[8] esc";
const BATTERY_FMT: &str = "uint64_t timestamp;float voltage_v;float current_a";
const OUTPUTS_FMT: &str = "uint64_t timestamp;uint32_t noutputs;float[16] output";
const THRUST_FMT: &str = "uint64_t timestamp;uint64_t timestamp_sample;float[3] xyz";
const GLOBAL_POS_FMT: &str =
    "uint64_t timestamp;double lat;double lon;float alt;float alt_ellipsoid";
const SENSOR_COMBINED_FMT: &str =
    "uint64_t timestamp;float[3] gyro_rad;float[3] accelerometer_m_s2;float[3] magnetometer_ga";

/// The body field (gauss) at attitude `q`.
fn body_g(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.inverse() * h_ned() * 1e-5
}

fn attitude_msg(t_us: u64, q: &UnitQuaternion<f64>) -> Bytes {
    let c = q.into_inner();
    Bytes::new()
        .u64(t_us)
        .f32(c.w as f32)
        .f32(c.i as f32)
        .f32(c.j as f32)
        .f32(c.k as f32)
        .raw(&[0; 16])
        .u8(0)
}

fn vehicle_mag_msg(t_us: u64, m: &Vector3<f64>) -> Bytes {
    Bytes::new()
        .u64(t_us)
        .u64(t_us)
        .u32(0)
        .f32(m.x as f32)
        .f32(m.y as f32)
        .f32(m.z as f32)
        .u8(0)
}

/// A PX4 log with vehicle_magnetometer (id 0) at 50 Hz and vehicle_attitude (id 1), no
/// calibration parameters; `each(w, k, t_us)` adds more per sample. Samples `skip` are not
/// written (a gap).
fn px4_log(
    n: usize,
    setup: impl FnOnce(&mut ULogWriter),
    mut each: impl FnMut(&mut ULogWriter, usize, u64),
    skip: std::ops::Range<usize>,
) -> Vec<u8> {
    let mut w = ULogWriter::new();
    w.info_str("sys_name", "PX4");
    w.info_u32("ver_sw_release", 0x010e_0000 | 0xff);
    w.format("vehicle_magnetometer", VEHICLE_MAG_FMT);
    w.format("vehicle_attitude", ATTITUDE_FMT);
    setup(&mut w);
    w.subscribe(0, 0, "vehicle_magnetometer");
    w.subscribe(1, 0, "vehicle_attitude");
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        if skip.contains(&k) {
            continue;
        }
        let t_us = 2_000_000 + 20_000 * k as u64;
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
        w.data(1, &attitude_msg(t_us, &q));
        w.data(0, &vehicle_mag_msg(t_us, &body_g(&q)));
        each(&mut w, k, t_us);
    }
    w.buf
}

fn check_field(log: &Log) {
    for i in 0..log.len() {
        let ned = log.q_ned_from_body[i] * log.mag_body_nt[i];
        assert!(
            (ned - h_ned()).norm() < 2.0,
            "sample {i}: {ned:?} (float32 gauss and slerp)"
        );
    }
}

#[test]
fn ulog_damage_is_skipped_with_and_without_sync_messages() {
    for with_sync in [true, false] {
        let n = 400;
        let bytes = px4_log(
            n,
            |_| {},
            |w, k, _| {
                if with_sync && k % 25 == 0 {
                    w.sync();
                }
            },
            0..0,
        );
        let whole = read_log(&bytes, "a.ulg", &opts()).unwrap().value.len();
        let mut damaged = bytes.clone();
        let mut rng = XorShift(0x5eed_0011);
        let at = damaged.len() / 3;
        for b in &mut damaged[at..at + 300] {
            *b = rng.next() as u8;
        }
        let p = read_log(&damaged, "damaged.ulg", &opts()).unwrap();
        // 300 bytes are about 2.5 samples (122 bytes a sample, with the sync messages); resuming
        // at the next sync message costs up to 25 samples more.
        let lost = whole - p.value.len();
        assert!(
            lost <= if with_sync { 30 } else { 6 },
            "lost {lost} (sync {with_sync})"
        );
        assert!(*p.value.time_s.last().unwrap() > 9.0);
        // The messages whose header lies before the damage and whose payload inside it cannot
        // be told from sound ones (ULog has no checksums): at most one magnetometer and one
        // attitude sample, which also bends the slerp of the samples beside it.
        let log = &p.value;
        let bad = (0..log.len())
            .filter(|&i| ((log.q_ned_from_body[i] * log.mag_body_nt[i]) - h_ned()).norm() > 2.0)
            .count();
        assert!(bad <= 3, "{bad} samples off the field (sync {with_sync})");
        let w = p
            .warnings
            .iter()
            .find(|w| w.message.contains("skipped"))
            .unwrap_or_else(|| panic!("{:?}", p.warnings));
        let first: usize = w
            .location
            .as_deref()
            .unwrap()
            .trim_start_matches("byte ")
            .parse()
            .unwrap();
        assert!(first >= at - 130 && first <= at + 300, "{first} vs {at}");
    }
}

#[test]
fn ulog_dropouts_are_reported_with_their_time() {
    let bytes = px4_log(
        300,
        |_| {},
        |w, k, _| {
            if k == 149 {
                w.dropout(1200);
            }
        },
        150..210,
    );
    let p = read_log(&bytes, "drop.ulg", &opts()).unwrap();
    let w = p
        .warnings
        .iter()
        .find(|w| w.message.contains("dropout"))
        .unwrap_or_else(|| panic!("{:?}", p.warnings));
    // Sample 149 is at 2 s + 149 × 20 ms = 4.98 s.
    assert!(
        w.message.contains("1200 ms after t = 4.980 s"),
        "{}",
        w.message
    );
    assert_eq!(p.value.len(), 240);
}

#[test]
fn ulog_appended_data_is_read() {
    let n = 200;
    let mut second_half = Vec::new();
    let mut cut_at = 0usize;
    let bytes = px4_log(
        n,
        |_| {},
        |w, k, _| {
            if k == 99 {
                // A message cut off by a crash, then the appended section.
                let keep = w.buf.len();
                w.data(0, &vehicle_mag_msg(0, &Vector3::zeros()));
                w.buf.truncate(keep + 10);
                cut_at = keep;
                w.mark_appended_here();
            }
            if k >= 100 {
                second_half.push(k);
            }
        },
        0..0,
    );
    let p = read_log(&bytes, "appended.ulg", &opts()).unwrap();
    assert!(p.value.len() >= n - 1, "{} {:?}", p.value.len(), p.warnings);
    check_field(&p.value);
    assert!(
        p.warnings
            .iter()
            .any(|w| w.message.contains("appended-data section")
                && w.location.as_deref() == Some(&format!("byte {cut_at}"))),
        "{:?}",
        p.warnings
    );
}

#[test]
fn ulog_sensor_combined_and_global_position() {
    let bytes = {
        let mut w = ULogWriter::new();
        w.info_str("sys_name", "PX4");
        w.format("sensor_combined", SENSOR_COMBINED_FMT);
        w.format("vehicle_attitude", ATTITUDE_FMT);
        w.format("vehicle_global_position", GLOBAL_POS_FMT);
        w.subscribe(0, 0, "sensor_combined");
        w.subscribe(1, 0, "vehicle_attitude");
        w.subscribe(2, 0, "vehicle_global_position");
        for (k, (r, p, y)) in attitudes(200).into_iter().enumerate() {
            let t_us = 1_000_000 + 20_000 * k as u64;
            let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
            w.data(1, &attitude_msg(t_us, &q));
            let m = body_g(&q);
            let sc = Bytes::new()
                .u64(t_us)
                .raw(&[0; 24])
                .f32(m.x as f32)
                .f32(m.y as f32)
                .f32(m.z as f32);
            w.data(0, &sc);
            if k % 5 == 0 {
                let gp = Bytes::new()
                    .u64(t_us)
                    .f64(47.3566)
                    .f64(8.5189)
                    .f32(470.0)
                    .f32(518.0);
                w.data(2, &gp);
            }
        }
        w.buf
    };
    let p = read_log(&bytes, "old_px4.ulg", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= 198);
    check_field(log);
    assert!(log.provenance.iter().any(|s| s.contains("sensor_combined")));
    let pos = log
        .position
        .as_ref()
        .expect("position from vehicle_global_position");
    assert!((pos[0].lat_rad / D - 47.3566).abs() < 1e-9);
    assert!((pos[0].height_m - 518.0).abs() < 1e-9, "ellipsoid height");
}

#[test]
fn ulog_magnetometers_are_matched_to_cal_mag_by_device_id() {
    // PX4 1.11: sensor_mag is offset-corrected; two sensors whose CAL_MAGn order is the reverse
    // of their instance order.
    let offsets = [Vector3::new(0.1, -0.2, 0.05), Vector3::new(-0.3, 0.15, 0.2)];
    let devices = [111u32, 222];
    let bytes = {
        let mut w = ULogWriter::new();
        w.info_str("sys_name", "PX4");
        w.info_u32("ver_sw_release", 0x010b_0200 | 0xff);
        w.format("sensor_mag", SENSOR_MAG_FMT);
        w.format("vehicle_attitude", ATTITUDE_FMT);
        // CAL_MAG0 is device 222 (instance 1), CAL_MAG1 device 111 (instance 0).
        for (cal, inst) in [(0usize, 1usize), (1, 0)] {
            w.param_i32(&format!("CAL_MAG{cal}_ID"), devices[inst] as i32);
            w.param_i32(&format!("CAL_MAG{cal}_ROT"), 0);
            for (axis, v) in ["X", "Y", "Z"].iter().zip(offsets[inst].iter()) {
                w.param_f32(&format!("CAL_MAG{cal}_{axis}OFF"), *v as f32);
            }
        }
        w.subscribe(0, 0, "sensor_mag");
        w.subscribe(1, 1, "sensor_mag");
        w.subscribe(2, 0, "vehicle_attitude");
        for (k, (r, p, y)) in attitudes(200).into_iter().enumerate() {
            let t_us = 1_000_000 + 20_000 * k as u64;
            let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
            w.data(2, &attitude_msg(t_us, &q));
            for inst in 0..2 {
                // The raw sensor sees the field plus the hard iron the offsets describe.
                let raw = body_g(&q) + offsets[inst];
                let c = raw - offsets[inst];
                let sm = Bytes::new()
                    .u64(t_us + 10)
                    .u64(t_us + 10)
                    .u32(devices[inst])
                    .f32(c.x as f32)
                    .f32(c.y as f32)
                    .f32(c.z as f32)
                    .f32(30.0)
                    .u32(0)
                    .u8(u8::from(inst == 0));
                w.data(inst as u16, &sm);
            }
        }
        w.buf
    };
    for (inst, cal) in [(0usize, 1usize), (1, 0)] {
        let mut o = opts();
        o.mag_instance = Some(format!("sensor_mag:{inst}"));
        let log = read_log(&bytes, "two_mags.ulg", &o).unwrap().value;
        let oc = log
            .onboard_calibration
            .as_ref()
            .expect("calibration undone");
        assert_eq!(oc.source, format!("CAL_MAG{cal}_"), "instance {inst}");
        // The raw field is the true one plus this sensor's hard iron.
        let mean: Vector3<f64> = (0..log.len())
            .map(|i| log.mag_body_nt[i] - log.q_ned_from_body[i].inverse() * h_ned())
            .sum::<Vector3<f64>>()
            / log.len() as f64;
        assert!(
            (mean - offsets[inst] * 1e5).norm() < 5.0,
            "instance {inst}: {mean:?}"
        );
    }
}

#[test]
fn ulog_regressor_streams() {
    let bytes = px4_log(
        300,
        |w| {
            w.format("battery_status", BATTERY_FMT);
            w.format("esc_report", ESC_REPORT_FMT);
            w.format("esc_status", ESC_STATUS_FMT);
            w.format("actuator_outputs", OUTPUTS_FMT);
            w.format("vehicle_thrust_setpoint", THRUST_FMT);
            w.subscribe(2, 0, "battery_status");
            w.subscribe(3, 1, "battery_status");
            w.subscribe(4, 0, "esc_status");
            w.subscribe(5, 0, "actuator_outputs");
            w.subscribe(6, 0, "vehicle_thrust_setpoint");
        },
        |w, k, t_us| {
            let x = k as f64;
            if k % 5 == 0 {
                for (id, scale) in [(2u16, 1.0), (3, 0.5)] {
                    let b = Bytes::new()
                        .u64(t_us + 3000)
                        .f32(16.0)
                        .f32((scale * (10.0 + 0.1 * x)) as f32);
                    w.data(id, &b);
                }
                let mut e = Bytes::new().u64(t_us + 4000).u16(k as u16).u8(2).u8(1);
                for esc in 0..8 {
                    e = e.u32(0).i32(5000).f32(16.0).f32(if esc < 2 {
                        (esc as f64 + 1.0 + 0.01 * x) as f32
                    } else {
                        0.0
                    });
                }
                w.data(4, &e);
                let mut o = Bytes::new().u64(t_us + 5000).u32(4);
                for ch in 0..16 {
                    o = o.f32(if ch < 4 {
                        1100.0 + ch as f32 + x as f32
                    } else {
                        900.0
                    });
                }
                w.data(5, &o);
            }
            let th = Bytes::new()
                .u64(t_us + 6000)
                .u64(t_us + 6000)
                .f32(0.0)
                .f32(0.0)
                .f32((-0.3 - 0.001 * x) as f32);
            w.data(6, &th);
        },
        0..0,
    );
    let p = read_log(&bytes, "streams.ulg", &opts()).unwrap();
    let log = &p.value;
    let names: Vec<&str> = log.regressors.iter().map(|r| r.name.as_str()).collect();
    for want in [
        "battery_current_a",
        "bat2_current_a",
        "throttle",
        "thrust_z",
        "esc1_current_a",
        "esc2_current_a",
        "actuator_output_1",
        "actuator_output_4",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    // Zero and unused streams are left out: thrust x/y, ESC 3..8, outputs 5..16 (noutputs 4).
    for absent in ["thrust_x", "esc3_current_a", "actuator_output_5"] {
        assert!(!names.contains(&absent), "{absent} in {names:?}");
    }
    // Linear signals interpolate exactly (to float32) at the magnetometer times.
    let cur = regressor(log, "battery_current_a").unwrap();
    let bat2 = regressor(log, "bat2_current_a").unwrap();
    let thr = regressor(log, "throttle").unwrap();
    let esc2 = regressor(log, "esc2_current_a").unwrap();
    for i in 0..log.len() {
        // Sample k is at 2 s + 20 ms k; the battery at the same k is 3 ms later.
        let x = (log.time_s[i] - 2.0) / 0.02;
        let xb = (log.time_s[i] - 2.003) / 0.02;
        if cur[i].is_finite() {
            assert!((cur[i] - (10.0 + 0.1 * xb)).abs() < 1e-4, "{i}: {}", cur[i]);
        }
        if bat2[i].is_finite() {
            assert!((bat2[i] - 0.5 * (10.0 + 0.1 * xb)).abs() < 1e-4);
        }
        let xt = (log.time_s[i] - 2.006) / 0.02;
        if thr[i].is_finite() {
            assert!(
                (thr[i] - (0.3 + 0.001 * xt)).abs() < 1e-5,
                "{i}: {} {x}",
                thr[i]
            );
        }
        let xe = (log.time_s[i] - 2.004) / 0.02;
        if esc2[i].is_finite() {
            assert!((esc2[i] - (2.0 + 0.01 * xe)).abs() < 1e-4);
        }
    }
    // Only the edges lack values (no extrapolation).
    assert!(
        cur.iter().filter(|v| v.is_nan()).count() == 0,
        "cut, not NaN"
    );
    assert!(esc2.iter().filter(|v| v.is_nan()).count() <= 5);
}

#[test]
fn ulog_huge_claims_are_refused_not_allocated() {
    // A nested array of 100 000 messages; a data message that claims 65 535 bytes.
    let base = px4_log(50, |_| {}, |_, _, _| {}, 0..0);
    let mut w = ULogWriter { buf: Vec::new() };
    w.format("bomb", "big[100000] x");
    for (tail, says) in [
        (w.buf.clone(), "oversized array of nested messages"),
        (
            vec![0xff, 0xff, b'D', 0, 0, 1, 2, 3],
            "65535 bytes runs past the end",
        ),
    ] {
        let mut bytes = base.clone();
        bytes.extend_from_slice(&tail);
        let p = read_log(&bytes, "huge.ulg", &opts()).unwrap();
        assert_eq!(p.value.len(), 50);
        let w = p
            .warnings
            .iter()
            .find(|w| w.message.contains(says))
            .unwrap_or_else(|| panic!("{says}: {:?}", p.warnings));
        assert_eq!(
            w.location.as_deref(),
            Some(format!("byte {}", base.len()).as_str())
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The real 2014 log.

#[test]
fn real_2014_copter_log_resolves_igrf_along_its_track() {
    let Some(bytes) = common::shared_file("flights/ap33dev_erle_2014-11-26.BIN") else {
        return;
    };
    let p = read_log(&bytes, "ap33dev_erle_2014-11-26.BIN", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() > 1200, "{}", log.len());
    let pos = log.position.as_ref().expect("position");
    let utc = log.utc_unix_s.as_ref().expect("UTC");
    assert!((pos[0].lat_rad / D - 42.85).abs() < 0.05 && (pos[0].lon_rad / D + 2.69).abs() < 0.05);
    // 2014-11-26 between 17:00 and 19:00 UTC.
    assert!(
        utc[0] > 1_417_021_200.0 && utc[0] < 1_417_028_400.0,
        "{}",
        utc[0]
    );
    let (field, record) = reference::resolve(log, &ReferenceSpec::default())
        .unwrap()
        .value;
    assert_eq!(record.kind, "igrf_track");
    // The measured field against IGRF: the raw magnetometer still carries the vehicle's
    // interference (the fit's job), a few thousand nT on a small copter, so |B| within 10 % and
    // the inclination within 5° of IGRF (measured: 43 000 nT and 61.2° against 45 730 nT, 58.1°).
    let mut f = Vec::new();
    let mut inc = Vec::new();
    let mut igrf_f = Vec::new();
    let mut igrf_inc = Vec::new();
    for i in 0..log.len() {
        let ned = log.q_ned_from_body[i] * log.mag_body_nt[i];
        f.push(ned.norm());
        inc.push((ned.z / ned.xy().norm()).atan() / D);
        let r = field.at(i);
        igrf_f.push(r.norm());
        igrf_inc.push((r.z / r.xy().norm()).atan() / D);
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (f, inc, igrf_f, igrf_inc) = (
        med(&mut f),
        med(&mut inc),
        med(&mut igrf_f),
        med(&mut igrf_inc),
    );
    assert!((igrf_f - 45_730.0).abs() < 100.0, "IGRF {igrf_f}");
    assert!((f / igrf_f - 1.0).abs() < 0.10, "|B| {f} vs IGRF {igrf_f}");
    assert!(
        (inc - igrf_inc).abs() < 5.0,
        "inclination {inc} vs IGRF {igrf_inc}"
    );
    // CURR is all zero in this log (no power module): no battery regressor, and a warning.
    assert!(regressor(log, "battery_current_a").is_none());
    assert!(regressor(log, "throttle").is_some());
    assert!(p
        .warnings
        .iter()
        .any(|w| w.message.contains("CURR.Curr is constant at 0")));
}

#[test]
fn mutated_binary_logs_never_panic_and_keep_most_samples() {
    // Random byte flips, deletions and insertions in the data of both fixtures: the readers
    // must return a log (never panic, never give up) and, with five damaged places, keep 80 %
    // of the samples: the point of resynchronising. Fixed seed; 150 mutants per format.
    let (df, _) = old_dataflash(200);
    let ul = px4_log(200, |w| w.sync(), |_, _, _| {}, 0..0);
    // Where the data start: after the last FMT (DataFlash), at the first data message (ULog).
    // Damage to the definitions before them legitimately loses whole streams.
    let df_data = df
        .windows(3)
        .rposition(|w| w == [0xA3, 0x95, 0x80])
        .unwrap()
        + 89;
    let mut ul_data = 16;
    while ul[ul_data + 2] != b'D' {
        ul_data += 3 + u16::from_le_bytes([ul[ul_data], ul[ul_data + 1]]) as usize;
    }
    let mut rng = XorShift(0x5eed_0012);
    for (name, base, data_start) in [("m.bin", &df, df_data), ("m.ulg", &ul, ul_data)] {
        let whole = read_log(base, name, &opts()).unwrap().value.len();
        let mut kept_most = 0;
        let trials = 150;
        for _ in 0..trials {
            let mut b = base.clone();
            for _ in 0..5 {
                let at = data_start + rng.below(b.len() - data_start);
                match rng.below(3) {
                    0 => b[at] = rng.next() as u8,
                    1 => {
                        b.remove(at);
                    }
                    _ => b.insert(at, rng.next() as u8),
                }
            }
            match read_log(&b, name, &opts()) {
                Ok(p) if p.value.len() * 10 >= whole * 8 => kept_most += 1,
                Ok(p) => eprintln!(
                    "lost: {name} {} of {whole}: {:?}",
                    p.value.len(),
                    p.warnings
                ),
                Err(e) => eprintln!("lost: {name}: {e}"),
            }
        }
        // Five damaged places in the data cost a few samples each.
        assert!(
            kept_most == trials,
            "{name}: only {kept_most} of {trials} mutants kept 80 % of the samples"
        );
    }
}

/// ArduPilot learning offsets in flight (`COMPASS_LEARN`): `MAG.OfsX..` change mid-log while
/// `COMPASS_OFS` keep their value. ArduPilot 4.x logs `MAG = raw + OfsX..` (diagonal 1, scale 1,
/// no motor term: `correct_field`), so the raw field is `MAG − OfsX..` of each sample, and the
/// flown calibration must give every logged sample back with the offsets of its own time, not
/// the parameters'. The offsets jump by (40, 30, −20) mG at the middle: 5385 nT.
#[test]
fn offsets_learned_in_flight_are_undone_and_flown_per_sample() {
    let mut w = DataFlashWriter::new();
    for (name, v) in [
        ("COMPASS_OFS_X", 100.0),
        ("COMPASS_OFS_Y", -50.0),
        ("COMPASS_OFS_Z", 30.0),
        ("COMPASS_DIA_X", 1.0),
        ("COMPASS_DIA_Y", 1.0),
        ("COMPASS_DIA_Z", 1.0),
        ("COMPASS_MOT_X", 0.0),
        ("COMPASS_LEARN", 3.0),
    ] {
        w.param(name, v);
    }
    define_mag_att(&mut w, Some(("s#GGGGGGGGG-s", "F-CCCCCCCCC-F")));
    let n = 100;
    let (first, learned) = (
        Vector3::new(100.0, -50.0, 30.0),
        Vector3::new(140.0, -20.0, 10.0),
    );
    let mut raw_nt = Vec::new();
    let mut logged_nt = Vec::new();
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let t_us = 1_000_000 + 100_000 * k as u64;
        let yaw_cd = ((y + 360.0) % 360.0 * 100.0).round() as u16;
        w.write("ATT", &att_fields(Bytes::new().u64(t_us), r, p, yaw_cd));
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, yaw_cd as f64 / 100.0 * D);
        let raw_mg = ((q.inverse() * h_ned()) / 100.0).map(|x| x.round());
        let ofs = if k < n / 2 { first } else { learned };
        let logged = raw_mg + ofs;
        raw_nt.push(raw_mg * 100.0);
        logged_nt.push(logged * 100.0);
        let msg = Bytes::new()
            .u64(t_us + 500)
            .u8(0)
            .i16(logged.x as i16)
            .i16(logged.y as i16)
            .i16(logged.z as i16)
            .i16(ofs.x as i16)
            .i16(ofs.y as i16)
            .i16(ofs.z as i16)
            .i16(0)
            .i16(0)
            .i16(0)
            .u8(1)
            .u32(0);
        w.write("MAG", &msg);
    }
    let p = read_log(&w.buf, "learned.bin", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= n - 2, "{}", log.len());
    let sample = |i: usize| ((log.time_s[i] - 1.0005) / 0.1).round() as usize;
    for i in 0..log.len() {
        assert!(
            (log.mag_body_nt[i] - raw_nt[sample(i)]).norm() < 1e-6,
            "sample {i}: {:?} vs {:?}",
            log.mag_body_nt[i],
            raw_nt[sample(i)]
        );
    }
    let w_learned = p
        .warnings
        .iter()
        .find(|w| w.code == "compass_offsets_learned")
        .expect("a compass_offsets_learned diagnostic");
    let max_change = w_learned.values["max_change_nt"].as_f64().unwrap();
    assert!(
        (max_change - (learned - first).norm() * 100.0).abs() < 1e-6,
        "{max_change}"
    );
    assert_eq!(w_learned.values["changes"], 1);
    let cal = log.onboard_calibration.as_ref().unwrap();
    assert_eq!(cal.offsets_in_flight_nt.len(), 2);
    let flown = magcomp::firmware::params::OnboardApply::new(cal, log);
    for i in 0..log.len() {
        let got = flown.apply(i, &log.mag_body_nt[i]);
        assert!(
            (got - logged_nt[sample(i)]).norm() < 1e-6,
            "sample {i} (t = {}): flown {got:?}, logged {:?}",
            log.time_s[i],
            logged_nt[sample(i)]
        );
    }
}
