//! Reader tests: delimited text (dialects, mapping guesses, units, broken files), ULog and
//! DataFlash fixtures written by the small writers in `readers_util`, the real files in
//! `../../shared/data` when present, and never-panic properties on random and truncated bytes.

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

#[test]
fn zz_debug_ulog() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/ulog/sample_log_small.ulg");
    let Ok(bytes) = std::fs::read(path) else { return };
    for inst in ["vehicle_magnetometer", "sensor_mag:0", "sensor_mag:1"] {
        for keep in [true, false] {
            let mut o = opts();
            o.mag_instance = Some(inst.into());
            o.keep_onboard_calibration = keep;
            let p = read_log(&bytes, "x.ulg", &o).unwrap();
            let l = &p.value;
            println!("{inst} keep={keep}");
            for i in [0, l.len() / 2, l.len() - 1] {
                println!("  t={:.3} {:?} ned={:?}", l.time_s[i], l.mag_body_nt[i].as_slice(), (l.q_ned_from_body[i] * l.mag_body_nt[i]).as_slice());
            }
        }
    }
}
