//! Reader tests: delimited text (dialects, mapping guesses, units, broken files), ULog and
//! DataFlash fixtures written by the small writers in `readers_util`, the real files in
//! `../../shared/data` when present, and never-panic properties on random and truncated bytes.

mod common;
mod readers_util;

use magcomp::log::{read_log, Convention, MagUnit, ReadOptions};
use nalgebra::{UnitQuaternion, Vector3};
use readers_util::*;

const D: f64 = std::f64::consts::PI / 180.0;

/// The default scenario's field (DOMAIN §4, 2015), NED.
fn h_ned() -> Vector3<f64> {
    Vector3::new(35186.7, -2135.5, 33265.9)
}

fn opts() -> ReadOptions {
    ReadOptions::default()
}

fn read(text: &str) -> magcomp::Parsed<magcomp::log::Log> {
    match read_log(text.as_bytes(), "test.csv", &opts()) {
        Ok(p) => p,
        Err(e) => panic!("read failed: {e}"),
    }
}

/// Attitudes for tests: a deterministic wobble through all headings.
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

#[test]
fn canonical_paper_csv() {
    let n = 50;
    let mut text = String::from("time_s,mag_x_nt,mag_y_nt,mag_z_nt,alpha_deg,beta_deg,gamma_deg,ref_e_nt,ref_n_nt,ref_u_nt\n");
    let h_enu = magcomp::attitude::enu_from_ned(&h_ned());
    let mut truth = Vec::new();
    for (k, (a, b, g)) in attitudes(n).into_iter().enumerate() {
        let a_g = magcomp::attitude::paper_a_g(a * D, b * D, g * D);
        let h_o = a_g * h_enu;
        truth.push(h_o);
        text += &format!(
            "{},{},{},{},{a},{b},{g},{},{},{}\n",
            k as f64 * 0.1,
            h_o.x,
            h_o.y,
            h_o.z,
            h_enu.x,
            h_enu.y,
            h_enu.z
        );
    }
    let p = read(&text);
    let log = &p.value;
    assert_eq!(log.len(), n);
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
    for k in 0..n {
        assert!((log.mag_body_nt[k] - truth[k]).norm() < 1e-6);
        // The attitude maps the NED reference onto the measured body vector.
        let body = log.q_ned_from_body[k].inverse() * h_ned();
        assert!((body - truth[k]).norm() < 1e-6, "row {k}");
        let r = log.reference_ned_nt.as_ref().unwrap()[k];
        assert!((r - h_ned()).norm() < 1e-9);
        assert_eq!(log.source_rows.as_ref().unwrap()[k], k + 1);
    }
    assert!((log.time_s[10] - 1.0).abs() < 1e-12);
}

#[test]
fn canonical_aerospace_and_quaternion_csv() {
    let n = 40;
    let mut aero = String::from("time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg,ref_n_nt,ref_e_nt,ref_d_nt,lat_deg,lon_deg,height_m,time_utc\n");
    let mut quat = String::from("time_s,mag_x_nt,mag_y_nt,mag_z_nt,qw,qx,qy,qz\n");
    let mut expect = Vec::new();
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
        let b = q.inverse() * h_ned();
        expect.push((q, b));
        aero += &format!(
            "{},{},{},{},{r},{p},{y},{},{},{},28.2,112.9,50,2015-01-01T00:00:{:02}.000Z\n",
            k,
            b.x,
            b.y,
            b.z,
            h_ned().x,
            h_ned().y,
            h_ned().z,
            k
        );
        let c = q.into_inner();
        quat += &format!(
            "{},{},{},{},{},{},{},{}\n",
            k, b.x, b.y, b.z, c.w, c.i, c.j, c.k
        );
    }
    for text in [&aero, &quat] {
        let p = read(text);
        assert!(p.warnings.is_empty(), "{:?}", p.warnings);
        let log = p.value;
        assert_eq!(log.len(), n);
        for k in 0..n {
            assert!((log.mag_body_nt[k] - expect[k].1).norm() < 1e-6);
            assert!(log.q_ned_from_body[k].angle_to(&expect[k].0) < 1e-9);
        }
    }
    let log = read(&aero).value;
    let pos = log.position.unwrap();
    assert!((pos[0].lat_rad - 28.2 * D).abs() < 1e-12 && (pos[0].height_m - 50.0).abs() < 1e-12);
    let utc = log.utc_unix_s.unwrap();
    assert_eq!(utc[0], 1_420_070_400.0);
    assert_eq!(utc[3], 1_420_070_403.0);
}

/// A small synthetic table in a given unit and dialect.
fn table(names: &[&str], sep: &str, unit_scale: f64, n: usize, decimal_comma: bool) -> String {
    let mut s = names.join(sep) + "\n";
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
        let b = q.inverse() * h_ned() / unit_scale;
        let cells = [k as f64 * 0.01, b.x, b.y, b.z, r, p, y];
        let row: Vec<String> = cells
            .iter()
            .map(|v| {
                let t = format!("{v}");
                if decimal_comma {
                    t.replace('.', ",")
                } else {
                    t
                }
            })
            .collect();
        s += &(row.join(sep) + "\n");
    }
    s
}

fn check_field(log: &magcomp::log::Log) {
    for k in 0..log.len() {
        let ned = log.q_ned_from_body[k] * log.mag_body_nt[k];
        assert!((ned - h_ned()).norm() < 0.5, "sample {k}: {ned:?}");
    }
}

#[test]
fn dialects_and_names() {
    let cases: Vec<(Vec<&str>, &str, f64, bool)> = vec![
        (
            vec![
                "time [s]",
                "mag_x [uT]",
                "mag_y [uT]",
                "mag_z [uT]",
                "roll (deg)",
                "pitch (deg)",
                "yaw (deg)",
            ],
            ",",
            1e3,
            false,
        ),
        (
            vec!["time", "MagX", "MagY", "MagZ", "Roll", "Pitch", "Yaw"],
            ",",
            1.0,
            false,
        ),
        (
            vec!["t", "Bx", "By", "Bz", "ins_roll", "ins_pitch", "heading"],
            "\t",
            1e3,
            false,
        ),
        (
            vec![
                "time_ms", "flux_b_x", "flux_b_y", "flux_b_z", "roll", "pitch", "azimuth",
            ],
            ";",
            100.0,
            true,
        ),
        (
            vec![
                "time",
                "mag_x[uT]",
                "mag_y[uT]",
                "mag_z[uT]",
                "roll(deg)",
                "pitch(deg)",
                "yaw(deg)",
            ],
            " ",
            1e3,
            false,
        ),
        (
            vec![
                "\"time s\"",
                "\"mag x\"",
                "\"mag y\"",
                "\"mag z\"",
                "\"roll\"",
                "\"pitch\"",
                "\"yaw\"",
            ],
            ",",
            1e5,
            false,
        ),
        (
            vec!["timestamp", "mx", "my", "mz", "phi", "theta", "psi"],
            "|",
            1e9,
            false,
        ),
    ];
    for (names, sep, scale, dc) in cases {
        let text = table(&names, sep, scale, 60, dc);
        let p = read(&text);
        assert_eq!(p.value.len(), 60, "{names:?}");
        check_field(&p.value);
    }
    // CRLF, a BOM, comments and a commented header.
    let text = table(
        &["time", "mag_x", "mag_y", "mag_z", "roll", "pitch", "yaw"],
        ",",
        1.0,
        20,
        false,
    );
    let mut lines: Vec<&str> = text.lines().collect();
    let header = format!("# {}", lines.remove(0));
    let body = lines.join("\r\n");
    let text = format!("\u{feff}# exported by a survey system\n{header}\r\n{body}\r\n# end\r\n");
    let p = read(&text);
    assert_eq!(p.value.len(), 20);
    check_field(&p.value);
    // Row numbers point at the physical lines.
    assert_eq!(p.value.source_rows.as_ref().unwrap()[0], 2);
}

#[test]
fn headerless_guess() {
    let text = table(&["a", "b", "c", "d", "e", "f", "g"], ",", 1.0, 100, false);
    let text: String = text.lines().skip(1).collect::<Vec<_>>().join("\n");
    let p = read(&text);
    assert_eq!(p.value.len(), 100);
    check_field(&p.value);
    assert!(p.warnings.iter().any(|w| w.message.contains("no header")));
}

#[test]
fn unit_guess_and_overrides() {
    for (scale, unit) in [
        (1.0, MagUnit::Nt),
        (1e3, MagUnit::Ut),
        (100.0, MagUnit::Mg),
        (1e5, MagUnit::G),
        (1e9, MagUnit::T),
    ] {
        let text = table(
            &["time", "mag_x", "mag_y", "mag_z", "roll", "pitch", "yaw"],
            ",",
            scale,
            30,
            false,
        );
        let p = read(&text);
        check_field(&p.value);
        assert!(p
            .value
            .provenance
            .iter()
            .any(|l| l.contains(&format!("unit {} guessed", unit.symbol()))));
        // Forcing the unit is obeyed.
        let mut o = opts();
        o.mag_unit = Some(MagUnit::Nt);
        let forced = read_log(text.as_bytes(), "x.csv", &o).unwrap().value;
        assert!((forced.mag_body_nt[0] * scale - p.value.mag_body_nt[0]).norm() < 1e-3);
    }
    // Mapping override by name and by index; convention override.
    let text = table(
        &["c1", "c2", "c3", "c4", "c5", "c6", "c7"],
        ",",
        1.0,
        10,
        false,
    );
    let mut o = opts();
    for (role, col) in [
        ("time", "c1"),
        ("mag_x", "#2"),
        ("mag_y", "c3"),
        ("mag_z", "C4"),
        ("roll", "c5"),
        ("pitch", "c6"),
        ("yaw", "c7"),
    ] {
        o.columns.insert(role.into(), col.into());
    }
    let p = read_log(text.as_bytes(), "x.csv", &o).unwrap();
    check_field(&p.value);
    o.convention = Some(Convention::Paper);
    let e = read_log(text.as_bytes(), "x.csv", &o).unwrap_err();
    assert!(e.message.contains("alpha"), "{e}");
}

#[test]
fn ambiguous_unit_warns() {
    // |B| ≈ 130 file units: 130 µT (too strong) or 130 mG (too weak).
    let text = table(
        &["time", "mag_x", "mag_y", "mag_z", "roll", "pitch", "yaw"],
        ",",
        48469.0 / 130.0,
        10,
        false,
    );
    let p = read(&text);
    assert!(
        p.warnings.iter().any(|w| w.message.contains("ambiguous")),
        "{:?}",
        p.warnings
    );
}

#[test]
fn broken_files_say_what_and_where() {
    // No magnetometer column: the message lists the columns and the flag.
    let e = read_log(
        b"time,roll,pitch,yaw,a,b\n0,1,2,3,4,5\n1,1,2,3,4,5\n",
        "x.csv",
        &opts(),
    )
    .unwrap_err();
    assert!(
        e.message
            .contains("columns are: time, roll, pitch, yaw, a, b"),
        "{e}"
    );
    assert!(e.message.contains("--map mag_x="), "{e}");
    // No attitude.
    let e = read_log(
        b"time,mag_x,mag_y,mag_z\n0,1,2,3\n1,1,2,3\n",
        "x.csv",
        &opts(),
    )
    .unwrap_err();
    assert!(e.message.contains("no attitude"), "{e}");
    // A non-numeric cell, an empty cell, NaN, and a truncated last line: rows dropped, located.
    let good = table(
        &["time", "mag_x", "mag_y", "mag_z", "roll", "pitch", "yaw"],
        ",",
        1.0,
        10,
        false,
    );
    let mut lines: Vec<String> = good.lines().map(|s| s.to_string()).collect();
    lines[3] = {
        let mut f: Vec<&str> = lines[3].split(',').collect();
        f[2] = "abc";
        f.join(",")
    };
    lines[5] = {
        let mut f: Vec<&str> = lines[5].split(',').collect();
        f[4] = "";
        f.join(",")
    };
    lines[7] = {
        let mut f: Vec<&str> = lines[7].split(',').collect();
        f[1] = "NaN";
        f.join(",")
    };
    let last = lines.len() - 1;
    lines[last] = lines[last][..lines[last].len() / 2].to_string();
    let text = lines.join("\n");
    let p = read(&text);
    assert_eq!(p.value.len(), 6);
    let w = p
        .warnings
        .iter()
        .find(|w| w.message.contains("dropped"))
        .expect("a drop warning");
    assert!(w.message.contains("line 4, column 3"), "{w}");
    assert!(w.message.contains("'abc' is not a number"), "{w}");
    assert!(w.message.contains("line 6, column 5"), "{w}");
    assert!(w.message.contains("line 8: NaN"), "{w}");
    // Time going backwards is sorted and reported.
    let mut lines: Vec<String> = good.lines().map(|s| s.to_string()).collect();
    lines.swap(4, 6);
    let p = read(&lines.join("\n"));
    assert!(p.value.time_s.windows(2).all(|w| w[1] >= w[0]));
    assert!(p.warnings.iter().any(|w| w.message.contains("backwards")));
    // Empty and comment-only files.
    assert!(read_log(b"", "x.csv", &opts()).is_err());
    assert!(read_log(b"# nothing\n\n", "x.csv", &opts()).is_err());
    // A window outside the data names the span.
    let mut o = opts();
    o.window_s = Some([100.0, 200.0]);
    let e = read_log(good.as_bytes(), "x.csv", &o).unwrap_err();
    assert!(e.message.contains("spans"), "{e}");
    o.window_s = Some([0.02, 0.05]);
    assert_eq!(
        read_log(good.as_bytes(), "x.csv", &o).unwrap().value.len(),
        4
    );
}

#[test]
fn random_and_truncated_text_never_panics() {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let good = table(
        &["time", "mag_x", "mag_y", "mag_z", "roll", "pitch", "yaw"],
        ",",
        1.0,
        30,
        false,
    );
    let alphabet = b"0123456789.,;-+eE \t\n\r\"#abcxyzNaN";
    for round in 0..400 {
        let bytes: Vec<u8> = match round % 4 {
            0 => (0..rng.below(300))
                .map(|_| alphabet[rng.below(alphabet.len())])
                .collect(),
            1 => good.as_bytes()[..rng.below(good.len())].to_vec(),
            2 => {
                let mut b = good.as_bytes().to_vec();
                for _ in 0..1 + rng.below(10) {
                    let i = rng.below(b.len());
                    b[i] = alphabet[rng.below(alphabet.len())];
                }
                b
            }
            _ => (0..rng.below(200)).map(|_| rng.next() as u8).collect(),
        };
        let _ = read_log(&bytes, "fuzz.csv", &opts());
        let _ = magcomp::log::inspect(&bytes, "fuzz.csv", &opts());
    }
}

/// A symmetric soft-iron matrix and the rest of a known ArduPilot calibration.
struct ApCal {
    ofs_mg: Vector3<f64>,
    dia: Vector3<f64>,
    odi: Vector3<f64>,
    scale: f64,
}

/// A DataFlash log whose MAG is the known raw field `r` (FRD, mG) after the known calibration:
/// logged = M · s · (r + ofs) + mot.
fn dataflash_fixture(n: usize, cal: &ApCal, with_fmtu: bool) -> (Vec<u8>, Vec<Vector3<f64>>) {
    let mut w = DataFlashWriter::new();
    let u = |a: &'static str, b: &'static str| if with_fmtu { Some((a, b)) } else { None };
    w.define(
        "MAG",
        "Qfffffffff",
        "TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ",
        u("sGGGGGGGGG", "FCCCCCCCCC"),
    );
    w.define(
        "ATT",
        "QccccCCCC",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
        u("sddddhhdh", "FBBBBBBBB"),
    );
    w.define(
        "GPS",
        "QBIHBcLLefffB",
        "TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,U",
        u("s---SmDUmnhn-", "F---0BGGB000-"),
    );
    for (axis, v) in ["X", "Y", "Z"].iter().zip(cal.ofs_mg.iter()) {
        w.param(&format!("COMPASS_OFS_{axis}"), *v as f32);
    }
    for (axis, v) in ["X", "Y", "Z"].iter().zip(cal.dia.iter()) {
        w.param(&format!("COMPASS_DIA_{axis}"), *v as f32);
    }
    for (axis, v) in ["X", "Y", "Z"].iter().zip(cal.odi.iter()) {
        w.param(&format!("COMPASS_ODI_{axis}"), *v as f32);
    }
    w.param("COMPASS_SCALE", cal.scale as f32);
    w.param("COMPASS_ORIENT", 0.0);
    // The parameters as the log stores them (float32).
    let f = |x: f64| x as f32 as f64;
    let m = nalgebra::Matrix3::new(
        f(cal.dia.x),
        f(cal.odi.x),
        f(cal.odi.y),
        f(cal.odi.x),
        f(cal.dia.y),
        f(cal.odi.z),
        f(cal.odi.y),
        f(cal.odi.z),
        f(cal.dia.z),
    );
    let ofs = cal.ofs_mg.map(f);
    let mut raw = Vec::new();
    let h_mg = h_ned() / 100.0;
    for (k, (r, p, y)) in attitudes(n).into_iter().enumerate() {
        let t_us = 10_000_000u64 + k as u64 * 100_000;
        let (r, p, y) = (
            (r * 100.0).round() / 100.0,
            (p * 100.0).round() / 100.0,
            ((y + 360.0) % 360.0 * 100.0).round() / 100.0,
        );
        let q = UnitQuaternion::from_euler_angles(r * D, p * D, y * D);
        let body = q.inverse() * h_mg + Vector3::new(150.0, -80.0, 40.0); // a hard iron the fit will see
        let mot = Vector3::new(1.0, -2.0, 0.5) * (k % 7) as f64;
        let logged = m * (f(cal.scale) * (body + ofs)) + mot;
        raw.push(body * 100.0);
        let att = Bytes::new()
            .u64(t_us)
            .i16(0)
            .i16((r * 100.0) as i16)
            .i16(0)
            .i16((p * 100.0) as i16)
            .u16(0)
            .u16((y * 100.0) as u16)
            .u16(0)
            .u16(0);
        w.write("ATT", &att);
        let mut mag = Bytes::new().u64(t_us + 10);
        for v in [
            logged.x, logged.y, logged.z, ofs.x, ofs.y, ofs.z, mot.x, mot.y, mot.z,
        ] {
            mag = mag.f32(v as f32);
        }
        w.write("MAG", &mag);
        if k % 5 == 0 {
            let gps = Bytes::new()
                .u64(t_us + 20)
                .u8(3)
                .u32(100_000 + k as u32 * 100)
                .u16(2046)
                .u8(12)
                .i16(80)
                .i32(282_000_000)
                .i32(1_129_000_000)
                .i32(5000)
                .f32(0.0)
                .f32(0.0)
                .f32(0.0)
                .u8(1);
            w.write("GPS", &gps);
        }
    }
    (w.buf, raw)
}

#[test]
fn dataflash_undo_calibration() {
    let cal = ApCal {
        ofs_mg: Vector3::new(44.1, -42.9, 95.1),
        dia: Vector3::new(0.98, 1.02, 1.05),
        odi: Vector3::new(0.03, -0.04, 0.02),
        scale: 1.01,
    };
    for with_fmtu in [true, false] {
        let (bytes, raw) = dataflash_fixture(60, &cal, with_fmtu);
        let p = read_log(&bytes, "fixture.bin", &opts()).unwrap();
        let log = &p.value;
        assert!(log.len() >= 58, "{}", log.len());
        let oc = log
            .onboard_calibration
            .as_ref()
            .expect("calibration reported");
        assert!(
            (oc.offsets_nt[0] - 4410.0).abs() < 0.01,
            "{:?}",
            oc.offsets_nt
        );
        assert!((oc.scale - 1.01).abs() < 1e-6 && oc.motor_compensation_removed);
        assert!(log
            .provenance
            .iter()
            .any(|l| l.contains("calibration undone")));
        // Each sample is the raw field (float32 rounding only).
        for i in 0..log.len() {
            let k = ((log.time_s[i] - 10.0) / 0.1).round() as usize;
            assert!(
                (log.mag_body_nt[i] - raw[k]).norm() < 0.05,
                "sample {i}: {:?} vs {:?}",
                log.mag_body_nt[i],
                raw[k]
            );
        }
        // The attitude (centidegrees) maps the field to within the raw hard iron.
        let q = log.q_ned_from_body[5];
        let expected_body = q.inverse() * h_ned() + Vector3::new(15000.0, -8000.0, 4000.0);
        assert!((log.mag_body_nt[5] - expected_body).norm() < 20.0);
        // Position and UTC from GPS: week 2046 + 100 s, minus 18 leap seconds.
        let pos = log.position.as_ref().unwrap();
        assert!((pos[0].lat_rad.to_degrees() - 28.2).abs() < 1e-6);
        let utc = log.utc_unix_s.as_ref().unwrap();
        let want = 315_964_800.0 + 2046.0 * 604_800.0 + 100.0 - 18.0 + (log.time_s[0] - 10.00002);
        assert!((utc[0] - want).abs() < 1e-3, "{} vs {want}", utc[0]);
        // Keeping the calibration gives the logged values back.
        let mut o = opts();
        o.keep_onboard_calibration = true;
        let kept = read_log(&bytes, "fixture.bin", &o).unwrap().value;
        assert!(kept.onboard_calibration.is_none());
        assert!((kept.mag_body_nt[0] - log.mag_body_nt[0]).norm() > 1000.0);
    }
}

/// A ULog whose vehicle_magnetometer is `c = R S (m − o)` for a known raw `m`, with `R` the
/// rotation of CAL_MAG0_ROT = 2 (yaw 90°), and two sensor_mag instances.
fn ulog_fixture(n: usize) -> (Vec<u8>, Vec<Vector3<f64>>) {
    let mut w = ULogWriter::new();
    w.info_str("sys_name", "PX4");
    w.info_u32("ver_sw_release", 0x010c_0000 | 0xff);
    w.format("vehicle_magnetometer", VEHICLE_MAG_FMT);
    w.format("sensor_mag", SENSOR_MAG_FMT);
    w.format("vehicle_attitude", ATTITUDE_FMT);
    w.format("vehicle_gps_position", GPS_FMT);
    let (off, diag, od) = (
        Vector3::new(0.05, -0.12, 0.2),
        Vector3::new(1.02, 0.97, 1.01),
        Vector3::new(0.01, -0.02, 0.015),
    );
    w.param_i32("CAL_MAG0_ID", 12345);
    w.param_i32("CAL_MAG0_ROT", 2);
    for (k, v) in [
        ("XOFF", off.x),
        ("YOFF", off.y),
        ("ZOFF", off.z),
        ("XSCALE", diag.x),
        ("YSCALE", diag.y),
        ("ZSCALE", diag.z),
        ("XODIAG", od.x),
        ("YODIAG", od.y),
        ("ZODIAG", od.z),
    ] {
        w.param_f32(&format!("CAL_MAG0_{k}"), v as f32);
    }
    w.subscribe(0, 0, "vehicle_magnetometer");
    w.subscribe(1, 0, "vehicle_attitude");
    w.subscribe(2, 0, "sensor_mag");
    w.subscribe(3, 1, "sensor_mag");
    w.subscribe(4, 0, "vehicle_gps_position");
    let f = |x: f64| x as f32 as f64;
    let s = nalgebra::Matrix3::new(
        f(diag.x),
        f(od.x),
        f(od.y),
        f(od.x),
        f(diag.y),
        f(od.z),
        f(od.y),
        f(od.z),
        f(diag.z),
    );
    let r = nalgebra::Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let mut raw_body = Vec::new();
    for (k, (ro, pi, ya)) in attitudes(n).into_iter().enumerate() {
        let t_us = 5_000_000u64 + k as u64 * 20_000;
        let q = UnitQuaternion::from_euler_angles(ro * D, pi * D, ya * D);
        let qc = q.into_inner();
        let att = Bytes::new()
            .u64(t_us)
            .f32(qc.w as f32)
            .f32(qc.i as f32)
            .f32(qc.j as f32)
            .f32(qc.k as f32)
            .raw(&[0; 16])
            .u8(0);
        w.data(1, &att);
        // Raw in the sensor frame: the body field rotated back, plus a hard iron, in gauss.
        let body_g = q.inverse() * h_ned() * 1e-5 + Vector3::new(0.1, 0.05, -0.02);
        let m = r.transpose() * body_g;
        let m = m.map(f);
        let c = r * (s * (m - off.map(f)));
        raw_body.push(r * m * 1e5);
        let vm = Bytes::new()
            .u64(t_us + 100)
            .u64(t_us + 100)
            .u32(12345)
            .f32(c.x as f32)
            .f32(c.y as f32)
            .f32(c.z as f32)
            .u8(1);
        w.data(0, &vm);
        if k % 10 == 0 {
            for (id, inst, dev) in [(2u16, 0u8, 12345u32), (3, 1, 777)] {
                let sm = Bytes::new()
                    .u64(t_us + 200)
                    .u64(t_us + 200)
                    .u32(dev)
                    .f32(m.x as f32)
                    .f32(m.y as f32)
                    .f32(m.z as f32)
                    .f32(30.0)
                    .u32(0)
                    .u8(u8::from(inst == 0));
                w.data(id, &sm);
            }
            let gps = Bytes::new()
                .u64(t_us + 300)
                .u64(1_618_986_638_000_000 + k as u64 * 20_000)
                .i32(634_170_000)
                .i32(104_080_000)
                .i32(100_000)
                .i32(140_000)
                .f32(1.0)
                .u8(3);
            w.data(4, &gps);
        }
    }
    (w.buf, raw_body)
}

#[test]
fn ulog_undo_calibration_and_instances() {
    let (bytes, raw) = ulog_fixture(200);
    let p = read_log(&bytes, "fixture.ulg", &opts()).unwrap();
    let log = &p.value;
    assert!(log.len() >= 198, "{} {:?}", log.len(), p.warnings);
    let oc = log
        .onboard_calibration
        .as_ref()
        .expect("calibration reported");
    assert_eq!(oc.orientation, Some(2));
    assert!((oc.offsets_nt[1] + 12000.0).abs() < 0.01);
    for i in 0..log.len() {
        let k = ((log.time_s[i] - 5.0001) / 0.02).round() as usize;
        assert!(
            (log.mag_body_nt[i] - raw[k]).norm() < 0.2,
            "sample {i}: {:?} vs {:?}",
            log.mag_body_nt[i],
            raw[k]
        );
    }
    let pos = log.position.as_ref().unwrap();
    assert!(
        (pos[0].height_m - 140.0).abs() < 1e-6,
        "ellipsoid height is used"
    );
    let utc = log.utc_unix_s.as_ref().unwrap();
    assert!((utc[0] - (1_618_986_638.0 + (log.time_s[0] - 5.0003))).abs() < 1e-3);
    // sensor_mag instances: 0 is the calibrated device (rotated into the body frame), 1 is not.
    let mut o = opts();
    o.mag_instance = Some("sensor_mag:0".into());
    let l0 = read_log(&bytes, "fixture.ulg", &o).unwrap().value;
    assert_eq!(l0.len(), 20);
    assert!((l0.mag_body_nt[0] - raw[0]).norm() < 0.2);
    o.mag_instance = Some("sensor_mag:7".into());
    let e = read_log(&bytes, "fixture.ulg", &o).unwrap_err();
    assert!(e.message.contains("sensor_mag:1"), "{e}");
    // The attitude source must exist.
    let mut o = opts();
    o.attitude_source = Some("vehicle_attitude:3".into());
    assert!(read_log(&bytes, "fixture.ulg", &o).is_err());
    // Inspection lists both sensor_mag instances.
    let ins = magcomp::log::inspect(&bytes, "fixture.ulg", &opts())
        .unwrap()
        .value;
    assert_eq!(ins.magnetometers.len(), 3);
    assert!(ins.magnetometers[0].selected);
}

#[test]
fn truncated_binary_logs_read_what_is_intact() {
    let (bytes, _) = ulog_fixture(200);
    let cut = &bytes[..bytes.len() * 2 / 3 + 7];
    let p = read_log(cut, "cut.ulg", &opts()).unwrap();
    assert!(
        p.value.len() > 100 && p.value.len() < 150,
        "{}",
        p.value.len()
    );
    assert!(
        p.warnings.iter().any(|w| w.message.contains("truncated")),
        "{:?}",
        p.warnings
    );
    let cal = ApCal {
        ofs_mg: Vector3::zeros(),
        dia: Vector3::new(1.0, 1.0, 1.0),
        odi: Vector3::zeros(),
        scale: 1.0,
    };
    let (bytes, _) = dataflash_fixture(60, &cal, true);
    let p = read_log(&bytes[..bytes.len() / 2 + 3], "cut.bin", &opts()).unwrap();
    assert!(
        p.value.len() > 20 && p.value.len() < 40,
        "{}",
        p.value.len()
    );
}

#[test]
fn random_and_truncated_binary_never_panics() {
    let mut rng = XorShift(0xDEAD_BEEF_1234_5678);
    let (ulog, _) = ulog_fixture(60);
    let cal = ApCal {
        ofs_mg: Vector3::new(1.0, 2.0, 3.0),
        dia: Vector3::new(1.0, 1.0, 1.0),
        odi: Vector3::zeros(),
        scale: 1.0,
    };
    let (df, _) = dataflash_fixture(40, &cal, true);
    for round in 0..600 {
        let base = if round % 2 == 0 { &ulog } else { &df };
        let name = if round % 2 == 0 { "f.ulg" } else { "f.bin" };
        let bytes: Vec<u8> = match (round / 2) % 4 {
            0 => base[..rng.below(base.len())].to_vec(),
            1 => {
                let mut b = base.clone();
                for _ in 0..1 + rng.below(20) {
                    let i = rng.below(b.len());
                    b[i] = rng.next() as u8;
                }
                b
            }
            2 => {
                let mut b = base[..16.min(base.len())].to_vec();
                b.extend((0..rng.below(2000)).map(|_| rng.next() as u8));
                b
            }
            _ => {
                // Garbage with valid-looking headers.
                let mut b = base[..3].to_vec();
                for _ in 0..rng.below(200) {
                    if rng.below(4) == 0 {
                        b.extend_from_slice(&[0xA3, 0x95, 0x80]);
                    }
                    b.push(rng.next() as u8);
                }
                b
            }
        };
        let _ = read_log(&bytes, name, &opts());
        let _ = magcomp::log::inspect(&bytes, name, &opts());
    }
}

/// A real file from `../shared/data`; a missing one is a visible skip, and a failure under CI.
fn shared(path: &str) -> Option<Vec<u8>> {
    common::shared_file(path)
}

fn stream_count(ins: &magcomp::log::Inspection, name: &str) -> usize {
    ins.streams
        .iter()
        .find(|s| s.name == name)
        .map(|s| s.count)
        .unwrap_or(0)
}

#[test]
fn real_ulog_cubeorange() {
    let Some(bytes) = shared("ulog/sample_log_small.ulg") else {
        return;
    };
    let ins = magcomp::pipeline::inspect(&bytes, "sample_log_small.ulg", &opts())
        .unwrap()
        .value;
    assert_eq!(stream_count(&ins, "vehicle_magnetometer:0"), 319);
    assert_eq!(stream_count(&ins, "sensor_mag:0"), 6);
    assert_eq!(stream_count(&ins, "sensor_mag:1"), 6);
    assert_eq!(stream_count(&ins, "vehicle_attitude:0"), 1298);
    assert_eq!(stream_count(&ins, "vehicle_gps_position:0"), 32);
    assert_eq!(stream_count(&ins, "battery_status:0"), 21);
    let p = ins.position.as_ref().unwrap();
    assert!((p.lat_deg - 63.417).abs() < 0.01 && (p.lon_deg - 10.408).abs() < 0.01);
    // The known oddity is made visible: the calibrated field dips about −8° where IGRF says +75°.
    let cal = ins.onboard_calibrated_log.as_ref().unwrap();
    assert!(
        (cal.median_inclination_deg + 7.7).abs() < 1.5,
        "{}",
        cal.median_inclination_deg
    );
    assert!((ins.igrf.as_ref().unwrap().inclination_deg - 74.9).abs() < 0.5);
    assert!(
        ins.notes.iter().any(|n| n.contains("orientation")),
        "{:?}",
        ins.notes
    );
    // The primary magnetometer is CAL_MAG1 (external, CAL_MAG_PRIME), and undoing it lands the
    // raw samples on the sensor's 150 nT (1.5 mG) grid. PX4 1.11 applies no board level
    // adjustment to an external magnetometer (SENS_BOARD_X/Y_OFF are 0.76° and −2.94° here;
    // with the adjustment in the undo the grid is lost), so the body frame is the sensor's.
    let log = read_log(&bytes, "x.ulg", &opts()).unwrap().value;
    assert_eq!(
        log.onboard_calibration.as_ref().unwrap().source,
        "CAL_MAG1_"
    );
    // battery_status (3.3 Hz) is interpolated onto every kept magnetometer sample.
    let current = log
        .regressors
        .iter()
        .find(|r| r.name == "battery_current_a")
        .expect("the battery current regressor");
    assert_eq!(current.values.len(), log.len());
    assert!(current.values.iter().all(|v| v.is_finite()));
    let p = &log.onboard_calibration.as_ref().unwrap().parameters;
    assert!(
        p["SENS_BOARD_Y_OFF"].abs() > 1.0,
        "the log has a level adjustment"
    );
    for v in &log.mag_body_nt {
        for c in v.iter() {
            assert!((c / 150.0 - (c / 150.0).round()).abs() < 1e-3, "{c}");
        }
    }
}

#[test]
fn real_dataflash_files() {
    if let Some(bytes) = shared("dataflash/sample_ac364.bin") {
        let ins = magcomp::pipeline::inspect(&bytes, "sample_ac364.bin", &opts())
            .unwrap()
            .value;
        for (name, count) in [
            ("MAG", 728),
            ("MAG2", 728),
            ("ATT", 728),
            ("NKQ1", 728),
            ("NKQ2", 728),
            ("GPS", 365),
            ("POS", 728),
            ("PARM", 843),
        ] {
            assert_eq!(stream_count(&ins, name), count, "{name}");
        }
        let p = ins.position.as_ref().unwrap();
        assert!((p.lat_deg - 42.29).abs() < 0.01 && (p.lon_deg + 71.37).abs() < 0.01);
        assert!(ins.utc_start.as_ref().unwrap().starts_with("2019-03-27"));
        let log = read_log(&bytes, "sample_ac364.bin", &opts()).unwrap().value;
        let oc = log.onboard_calibration.as_ref().unwrap();
        assert!(
            (oc.offsets_nt[0] - 4410.7).abs() < 0.1,
            "{:?}",
            oc.offsets_nt
        );
        // As calibrated onboard the field agrees with IGRF to a few degrees of inclination.
        let cal = ins.onboard_calibrated_log.as_ref().unwrap();
        assert!(
            (cal.median_inclination_deg - ins.igrf.as_ref().unwrap().inclination_deg).abs() < 5.0
        );
        // NKQ1 and ATT give the same attitude (to the EKF/AHRS difference).
        let mut o = opts();
        o.attitude_source = Some("NKQ1".into());
        let nkq = read_log(&bytes, "x.bin", &o).unwrap().value;
        let n = log.len().min(nkq.len());
        let worst = (0..n)
            .map(|i| log.q_ned_from_body[i].angle_to(&nkq.q_ned_from_body[i]))
            .fold(0.0, f64::max);
        assert!(worst.to_degrees() < 3.0, "{}", worst.to_degrees());
    }
    if let Some(bytes) = shared("dataflash/test.BIN") {
        let ins = magcomp::pipeline::inspect(&bytes, "test.BIN", &opts())
            .unwrap()
            .value;
        for (name, count) in [("MAG", 8), ("MAG2", 8), ("MAG3", 8), ("PARM", 809)] {
            assert_eq!(stream_count(&ins, name), count, "{name}");
        }
        assert_eq!(ins.magnetometers.len(), 3);
        let mut o = opts();
        o.mag_instance = Some("MAG3".into());
        let log = read_log(&bytes, "test.BIN", &o).unwrap().value;
        assert_eq!(
            log.onboard_calibration.as_ref().unwrap().source,
            "COMPASS_*3"
        );
    }
}

#[test]
fn large_csv_parallel_chunks_keep_lines_and_order() {
    // Over 8 MB, so the native reader splits the rows across threads.
    let n = 130_000;
    let mut text = String::from("time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg\n");
    for k in 0..n {
        let bad = k == 100_000;
        text += &format!(
            "{:.4},{},{:.3},{:.3},{:.5},{:.5},{:.5}\n",
            k as f64 * 0.01,
            if bad {
                "oops".to_string()
            } else {
                format!("{:.3}", 20000.0 + (k % 1000) as f64)
            },
            -1500.5 + (k % 77) as f64,
            43000.25,
            (k % 30) as f64 - 15.0,
            (k % 20) as f64 - 10.0,
            (k % 360) as f64
        );
    }
    assert!(text.len() > 8 << 20);
    let p = read(&text);
    let log = &p.value;
    assert_eq!(log.len(), n - 1);
    let rows = log.source_rows.as_ref().unwrap();
    assert!(rows.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(rows[99_999], 100_000);
    assert_eq!(rows[100_000], 100_002);
    assert!((log.time_s[100_000] - 1000.01).abs() < 1e-9);
    let w = p
        .warnings
        .iter()
        .find(|w| w.message.contains("dropped"))
        .unwrap();
    assert!(w.message.contains("line 100002, column 2"), "{w}");
}

#[test]
fn source_lines_give_header_and_rows() {
    let text = "# note\ntime_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg,extra\r\n0,30000,1000,40000,1,2,3,a\n\n1,30000,1000,40000,1,2,30,b\n";
    let log = read(text).value;
    let (dialect, lines) = magcomp::log::delimited::source_lines(text.as_bytes(), &opts()).unwrap();
    assert_eq!(
        lines[dialect.header_line.unwrap()],
        b"time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg,extra"
    );
    let rows = log.source_rows.unwrap();
    assert_eq!(lines[rows[0]], b"0,30000,1000,40000,1,2,3,a");
    assert_eq!(lines[rows[1]], b"1,30000,1000,40000,1,2,30,b");
}

/// Fuzzing finding `fuzz/regressions/delimited/mapping-ragged-columns`: a one-column header line
/// followed by a row of three values made the magnetometer guess index past a short column.
#[test]
fn ragged_columns_are_an_error_not_a_panic() {
    let opts = magcomp::log::ReadOptions::default();
    let bytes = b"2\n0 3 2";
    let _ = magcomp::log::inspect(bytes, "ragged.txt", &opts);
    let _ = magcomp::log::read_log(bytes, "ragged.txt", &opts);
}

/// Fuzzing finding `fuzz/regressions/delimited/mapping-ragged-quaternion` (`delimited_read`, a
/// 4.8 kB Geosoft-like text): the quaternion guess of a headerless file checked the unit norm
/// over the rows of the first of four columns and indexed past the shorter others. This is the
/// same shape in three rows; the file reads (the short row is dropped and counted) instead.
#[test]
fn ragged_quaternion_columns_are_read_not_a_panic() {
    let opts = magcomp::log::ReadOptions::default();
    let bytes =
        b"40000 1000 1000 0.5 0.5 0.5 0.5\n40000 1000 1000 0.5\n40000 1000 1000 0.5 0.5 0.5 0.5\n";
    magcomp::log::inspect(bytes, "ragged.txt", &opts).unwrap();
    let read = magcomp::log::read_log(bytes, "ragged.txt", &opts);
    if let Ok(parsed) = read {
        assert_eq!(parsed.value.len(), 2);
    }
}
