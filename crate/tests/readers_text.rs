//! Text readers: resource limits of delimited text, the Geosoft XYZ survey format (comment and
//! column-name lines, `*` for missing values, UTC from YEAR + DOY + TIME, several fluxgates, INS
//! positions in radians), date and time-of-day columns, and the units the reader reports.
//!
//! Fixtures are generated here from [`magcomp::simulate`] with known truth; the real survey
//! sample is read from `../../shared/data/survey/` (required: the test fails when it is missing,
//! rather than passing silently).

use magcomp::log::delimited::dialect::{MAX_COLUMNS, MAX_LINE_BYTES};
use magcomp::log::{read_log, ReadOptions};
use magcomp::ErrorKind;

fn opts() -> ReadOptions {
    ReadOptions::default()
}

/// A CSV whose first line has `columns` fields (the canonical columns first, then fillers).
fn wide_csv(columns: usize, rows: usize) -> String {
    let mut head = vec![
        "time_s".to_string(),
        "mag_x_nt".into(),
        "mag_y_nt".into(),
        "mag_z_nt".into(),
        "roll_deg".into(),
        "pitch_deg".into(),
        "yaw_deg".into(),
    ];
    while head.len() < columns {
        head.push(format!("extra_{}", head.len()));
    }
    let mut text = head.join(",") + "\n";
    for k in 0..rows {
        let mut row = vec![
            format!("{}", k as f64 * 0.1),
            "20000".into(),
            "1000".into(),
            "43000".into(),
            format!("{}", (k % 7) as f64),
            format!("{}", (k % 5) as f64),
            format!("{}", (k * 37 % 360) as f64),
        ];
        while row.len() < columns {
            row.push("0".into());
        }
        text += &(row.join(",") + "\n");
    }
    text
}

#[test]
fn a_million_columns_is_a_clear_error() {
    // One million one-digit fields: 2 MB on one line, past the line limit first.
    let line = "1,".repeat(1_000_000);
    let text = format!("{line}\n{line}\n");
    let err = read_log(text.as_bytes(), "wide.csv", &opts()).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Format);
    assert!(
        err.message.contains("line 1 is 2000000 bytes long"),
        "{err}"
    );
    assert!(err.message.contains(&MAX_LINE_BYTES.to_string()), "{err}");
    // Just over the column limit, on short lines: the column limit speaks.
    let text = wide_csv(MAX_COLUMNS + 1, 3);
    let err = read_log(text.as_bytes(), "wide.csv", &opts()).unwrap_err();
    assert_eq!(err.kind, ErrorKind::Format);
    assert!(
        err.message
            .contains(&format!("has {} fields", MAX_COLUMNS + 1))
            && err
                .message
                .contains(&format!("at most {MAX_COLUMNS} columns")),
        "{err}"
    );
}

#[test]
fn the_column_limit_itself_is_accepted() {
    let text = wide_csv(MAX_COLUMNS, 20);
    let log = read_log(text.as_bytes(), "wide.csv", &opts())
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(log.len(), 20);
}

#[test]
fn an_absurd_line_length_is_a_clear_error() {
    // 3 MB of digits and no newline at all; then a long line after a normal header.
    let text = "7".repeat(3_000_000);
    let err = read_log(text.as_bytes(), "long.txt", &opts()).unwrap_err();
    assert!(
        err.message.contains("line 1 is 3000000 bytes long"),
        "{err}"
    );
    let text = format!("time_s,mag_x_nt\n0,{}\n", "9".repeat(MAX_LINE_BYTES));
    let err = read_log(text.as_bytes(), "long.csv", &opts()).unwrap_err();
    assert!(err.message.contains("line 2 is"), "{err}");
    // A comment line that long is refused too (it is examined as a possible header).
    let text = format!("# {}\n{}", "x".repeat(MAX_LINE_BYTES), wide_csv(7, 5));
    let err = read_log(text.as_bytes(), "long.csv", &opts()).unwrap_err();
    assert!(err.message.contains("line 1 is"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Geosoft XYZ survey exports.

use magcomp::geodetic::Geodetic;
use magcomp::log::units::UnitSource;
use magcomp::pipeline::{self, FitRequest};
use magcomp::simulate::{self, Scenario, Trajectory};
use nalgebra::Vector3;

const SITE_LAT_DEG: f64 = 45.3147665;
const SITE_LON_DEG: f64 = -75.6633086;
const SITE_HEIGHT_M: f64 = 190.0;
/// 2020-06-29T23:59:10Z (day 181 of 2020): the generated flights cross midnight after 50 s.
const UTC0: f64 = 1_593_475_150.0;

fn shared_file(path: &str) -> Vec<u8> {
    let full = format!("{}/../../shared/data/{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&full).unwrap_or_else(|e| {
        panic!("{full}: {e}; this test needs the shared data set (../shared/data)")
    })
}

/// The IGRF-14 field at the test site at `UTC0`, NED.
fn site_field() -> Vector3<f64> {
    let p = Geodetic {
        lat_rad: SITE_LAT_DEG.to_radians(),
        lon_rad: SITE_LON_DEG.to_radians(),
        height_m: SITE_HEIGHT_M,
    };
    let year = magcomp::igrf::decimal_year_from_unix_s(UTC0);
    magcomp::igrf::igrf(&p, year).unwrap().value.b_ned_nt
}

/// A simulated survey flight at the test site, 10 Hz, with the IGRF field as the truth's
/// reference so that a fit with IGRF along the track must recover the truth.
fn survey_simulation() -> simulate::Simulation {
    simulate::simulate(&Scenario {
        trajectory: Trajectory::PaperSweep,
        samples: 3000,
        rate_hz: 10.0,
        mag_noise_nt: 1.0,
        attitude_noise_rad: 0.001f64.to_radians(),
        reference_ned_nt: site_field(),
        seed: 7,
        ..Scenario::default()
    })
}

/// What the generated XYZ file contains besides the fluxgates.
struct XyzShape {
    /// Write LAT/LONG in degrees besides INS_LAT/INS_LON in radians.
    degrees: bool,
    /// Every this many rows FLUXA_X is `*` (0: never).
    missing_every: usize,
}

/// The simulation as a Geosoft XYZ export: `/` comments, the `/` column-name line, `Line`
/// markers, whitespace-separated values, `*` for missing (DRAPE always). FLUXA is the simulated
/// magnetometer; FLUXB is FLUXA + (1000, −2000, 500) nT so that picking it is visible.
fn survey_xyz(sim: &simulate::Simulation, shape: &XyzShape) -> String {
    let mut out = String::from(
        "/ ------------------------------------------------------------------\n\
         / XYZ EXPORT [06/29/2020]\n\
         / DATABASE   [synthetic.gdb]\n\
         /\n",
    );
    let mut names = vec!["LINE", "YEAR", "DOY", "TIME"];
    if shape.degrees {
        names.extend(["LAT", "LONG"]);
    }
    names.extend([
        "INS_LAT",
        "INS_LON",
        "INS_HGT",
        "ROLL",
        "PITCH",
        "AZIMUTH",
        "FLUXA_X",
        "FLUXA_Y",
        "FLUXA_Z",
        "FLUXA_TOT",
        "FLUXB_X",
        "FLUXB_Y",
        "FLUXB_Z",
        "DRAPE",
    ]);
    out += &format!("/ {}\n", names.join("  "));
    let jan1 = 18_262.0 * 86_400.0; // 2020-01-01T00:00:00Z
    let log = &sim.log;
    for k in 0..log.len() {
        if k % 1000 == 0 {
            out += &format!("Line {}.01\n", 1001 + k / 1000);
        }
        let utc = UTC0 + log.time_s[k];
        let day = (utc / 86_400.0).floor();
        let doy = day - jan1 / 86_400.0 + 1.0;
        let tod = utc - day * 86_400.0;
        let (roll, pitch, yaw) = log.q_ned_from_body[k].euler_angles();
        let b = log.mag_body_nt[k];
        let fb = b + Vector3::new(1000.0, -2000.0, 500.0);
        let mut row = vec![
            format!("{}.01", 1001 + k / 1000),
            "2020".into(),
            format!("{doy}"),
            format!("{tod:.2}"),
        ];
        if shape.degrees {
            row.push(format!("{SITE_LAT_DEG:.7}"));
            row.push(format!("{SITE_LON_DEG:.7}"));
        }
        let fx = if shape.missing_every > 0 && k % shape.missing_every == 3 {
            "*".to_string()
        } else {
            format!("{:.3}", b.x)
        };
        row.extend([
            format!("{:.10}", SITE_LAT_DEG.to_radians()),
            format!("{:.10}", SITE_LON_DEG.to_radians()),
            format!("{SITE_HEIGHT_M:.2}"),
            format!("{:.6}", roll.to_degrees()),
            format!("{:.6}", pitch.to_degrees()),
            format!("{:.6}", yaw.to_degrees().rem_euclid(360.0)),
            fx,
            format!("{:.3}", b.y),
            format!("{:.3}", b.z),
            format!("{:.3}", b.norm()),
            format!("{:.3}", fb.x),
            format!("{:.3}", fb.y),
            format!("{:.3}", fb.z),
            "*".into(),
        ]);
        out += &format!("  {}\n", row.join("  "));
    }
    out
}

#[test]
fn survey_sample_inspect_maps_time_position_attitude_and_all_fluxgates() {
    let bytes = shared_file("survey/sgl2020_flt1003_sample.xyz");
    let parsed = pipeline::inspect(&bytes, "sgl2020_flt1003_sample.xyz", &opts())
        .unwrap_or_else(|e| panic!("{e}"));
    let ins = &parsed.value;
    let layout = ins.layout.as_ref().expect("a delimited layout");
    assert_eq!(layout.columns.len(), 98);
    assert_eq!(layout.dialect.header_line, Some(2));
    let mapped = |role: &str| {
        layout
            .mapping
            .assignments
            .iter()
            .find(|a| a.role.name() == role)
            .map(|a| a.column_name.as_str())
    };
    for (role, column) in [
        ("time", "TIME"),
        ("year", "YEAR"),
        ("doy", "DOY"),
        ("lat", "LAT"),
        ("lon", "LONG"),
        ("height", "INS_HGT"),
        ("roll", "ROLL"),
        ("pitch", "PITCH"),
        ("yaw", "AZIMUTH"),
        ("mag_x", "FLUXA_X"),
        ("mag_y", "FLUXA_Y"),
        ("mag_z", "FLUXA_Z"),
    ] {
        assert_eq!(mapped(role), Some(column), "{role}");
    }
    let ids: Vec<&str> = ins.magnetometers.iter().map(|m| m.id.as_str()).collect();
    assert_eq!(ids, ["FLUXA", "FLUXB", "FLUXC", "FLUXD"]);
    assert!(ins.magnetometers[0].selected && !ins.magnetometers[1].selected);
    // Day 181 of 2020 is 29 June; TIME 49820.00 s past midnight is 13:50:20.
    assert_eq!(ins.utc_start.as_deref(), Some("2020-06-29T13:50:20.000Z"));
    let p = ins.position.as_ref().expect("a position");
    assert!((p.lat_deg - 45.3147665).abs() < 1e-9 && (p.lon_deg + 75.6633086).abs() < 1e-9);
    let log = ins.log.as_ref().expect("the log reads");
    assert_eq!(
        log.samples, 9,
        "no row is dropped: the `*` cells are in unused columns"
    );
    assert!(log.has_utc && log.has_position);
    let units = ins.units.as_ref().expect("units reported");
    let mag = units.mag_unit.as_ref().unwrap();
    assert_eq!((mag.unit.as_str(), mag.source), ("nt", UnitSource::Guessed));
    assert!(mag.evidence.starts_with("median |B| 5"), "{}", mag.evidence);
    assert_eq!(units.angle_unit.as_ref().unwrap().unit, "deg");
    assert_eq!(units.position_unit.as_ref().unwrap().unit, "deg");
    assert!(log
        .provenance
        .iter()
        .any(|l| l.starts_with("magnetometer unit nT guessed")));
    assert!(log
        .provenance
        .iter()
        .any(|l| l.starts_with("UTC from YEAR + DOY (the date) + TIME")));
    // The IGRF comparison ran above the readers.
    assert!(ins.igrf.is_some());
}

#[test]
fn survey_sample_mag_instance_by_name_and_number() {
    let bytes = shared_file("survey/sgl2020_flt1003_sample.xyz");
    // First data row: FLUXB = (40991.107, 31304.540, 11463.397), FLUXC = (-49905.846, …).
    for (pick, first_x) in [
        ("FLUXB", 40991.107),
        ("fluxb", 40991.107),
        ("2", -49905.846),
    ] {
        let options = ReadOptions {
            mag_instance: Some(pick.into()),
            ..opts()
        };
        let log = read_log(&bytes, "s.xyz", &options)
            .unwrap_or_else(|e| panic!("{pick}: {e}"))
            .value;
        assert_eq!(log.mag_body_nt[0].x, first_x, "{pick}");
    }
    let options = ReadOptions {
        mag_instance: Some("FLUXE".into()),
        ..opts()
    };
    let err = read_log(&bytes, "s.xyz", &options).unwrap_err();
    assert!(
        err.message.contains("no such magnetometer") && err.message.contains("3: FLUXD"),
        "{err}"
    );
}

/// The fit of a generated XYZ file recovers the simulated truth within five standard errors
/// (plus 1e-6 for the three decimals the file keeps), with IGRF along the track from the file's
/// position and UTC.
fn assert_fit_recovers_truth(text: &str, sim: &simulate::Simulation, skipped: usize) {
    let out = pipeline::fit_bytes(text.as_bytes(), "survey.xyz", &FitRequest::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let r = &out.report;
    assert_eq!(r.samples_skipped, skipped);
    assert_eq!(r.samples_used, sim.log.len() - skipped);
    let se = r.std_errors.as_ref().expect("standard errors");
    let a_sm = sim.scenario.a_sm();
    for i in 0..3 {
        for j in 0..3 {
            let err = (r.a_sm[i][j] - a_sm[(i, j)]).abs();
            assert!(
                err < 5.0 * se.a_sm[i][j] + 1e-6,
                "a_sm[{i}][{j}] off by {err}"
            );
        }
        let err = (r.h_p[i] - sim.scenario.h_p_nt[i]).abs();
        assert!(err < 5.0 * se.h_p[i] + 1e-3, "h_p[{i}] off by {err}");
    }
    assert!(r
        .reference
        .to_string()
        .to_ascii_lowercase()
        .contains("track"));
}

#[test]
fn generated_survey_xyz_reads_and_fits_across_midnight() {
    let sim = survey_simulation();
    let text = survey_xyz(
        &sim,
        &XyzShape {
            degrees: true,
            missing_every: 0,
        },
    );
    let parsed = read_log(text.as_bytes(), "survey.xyz", &opts()).unwrap_or_else(|e| panic!("{e}"));
    let log = &parsed.value;
    assert_eq!(log.len(), sim.log.len());
    // The log clock counts from 00:00 UTC of the first day and runs on past midnight.
    let utc = log.utc_unix_s.as_ref().unwrap();
    for k in [0, 49, 50, 51, 2999] {
        assert!(
            (utc[k] - (UTC0 + sim.log.time_s[k])).abs() < 1e-6,
            "row {k}"
        );
        assert!((log.time_s[k] - (86_350.0 + sim.log.time_s[k])).abs() < 1e-6);
    }
    // LAT/LONG in degrees are preferred over INS_LAT/INS_LON in radians.
    let p = log.position.as_ref().unwrap()[0];
    assert!((p.lat_rad.to_degrees() - SITE_LAT_DEG).abs() < 1e-9);
    assert!(log
        .provenance
        .iter()
        .any(|l| l.contains("column 'LAT' → lat")));
    assert_fit_recovers_truth(&text, &sim, 0);
}

#[test]
fn generated_survey_xyz_with_radian_positions_and_missing_values() {
    let sim = survey_simulation();
    let text = survey_xyz(
        &sim,
        &XyzShape {
            degrees: false,
            missing_every: 97,
        },
    );
    let parsed = read_log(text.as_bytes(), "survey.xyz", &opts()).unwrap_or_else(|e| panic!("{e}"));
    let log = &parsed.value;
    // Rows with `*` in FLUXA_X are kept with NaN there, and said so.
    let missing = (0..sim.log.len()).filter(|k| k % 97 == 3).count();
    assert_eq!(log.len(), sim.log.len());
    assert_eq!(
        log.mag_body_nt.iter().filter(|b| b.x.is_nan()).count(),
        missing
    );
    assert!(parsed.warnings.iter().any(|w| w
        .message
        .contains(&format!("{missing} of 3000 rows have a missing value (*)"))));
    // INS_LAT/INS_LON are radians by range.
    let p = log.position.as_ref().unwrap()[0];
    assert!((p.lat_rad.to_degrees() - SITE_LAT_DEG).abs() < 1e-7);
    assert!((p.lon_rad.to_degrees() - SITE_LON_DEG).abs() < 1e-7);
    assert!(log
        .provenance
        .iter()
        .any(|l| l.starts_with("position unit rad guessed")));
    assert_fit_recovers_truth(&text, &sim, missing);
    // The same file with the magnetometer picked by name reads FLUXB.
    let options = ReadOptions {
        mag_instance: Some("FLUXB".into()),
        ..opts()
    };
    let b = read_log(text.as_bytes(), "survey.xyz", &options)
        .unwrap()
        .value;
    let d = b.mag_body_nt[0] - sim.log.mag_body_nt[0];
    assert!((d - Vector3::new(1000.0, -2000.0, 500.0)).norm() < 2e-3);
}

#[test]
fn csv_with_date_and_time_of_day_columns() {
    let mut text = String::from("date,time,mag_x,mag_y,mag_z,roll,pitch,yaw\n");
    for k in 0..40 {
        let t = 86_390.0 + k as f64 * 0.5; // 23:59:50 on, past midnight
        let (day, tod) = if t >= 86_400.0 {
            ("2020/06/30", t - 86_400.0)
        } else {
            ("2020/06/29", t)
        };
        let clock = format!(
            "{:02}:{:02}:{:04.1}",
            (tod / 3600.0) as u32,
            ((tod % 3600.0) / 60.0) as u32,
            tod % 60.0
        );
        text += &format!(
            "{day},{clock},20000,1000,43000,{},{},{}\n",
            (k % 7) as f64,
            (k % 5) as f64,
            (k * 37 % 360) as f64
        );
    }
    let parsed = read_log(text.as_bytes(), "dated.csv", &opts()).unwrap_or_else(|e| panic!("{e}"));
    let log = &parsed.value;
    assert_eq!(log.len(), 40);
    let utc = log.utc_unix_s.as_ref().unwrap();
    let midnight = 18_442.0 * 86_400.0; // 2020-06-29T00:00:00Z
    for k in 0..40 {
        let want = midnight + 86_390.0 + k as f64 * 0.5;
        assert!(
            (utc[k] - want).abs() < 1e-6,
            "row {k}: {} vs {want}",
            utc[k]
        );
        assert!((log.time_s[k] - (86_390.0 + k as f64 * 0.5)).abs() < 1e-6);
    }
    // Numeric YYYYMMDD dates with seconds past midnight work too.
    let text = text
        .replace("2020/06/29", "20200629")
        .replace("2020/06/30", "20200630");
    assert!(read_log(text.as_bytes(), "dated.csv", &opts()).is_ok());
}

#[test]
fn units_are_reported_given_named_and_guessed() {
    let sim = survey_simulation();
    let mut csv = simulate::to_csv(&sim.log, simulate::Convention::Aerospace, false);
    // Gauss without unit names: guessed from the median |B|.
    let mut g = String::from("time_s,mx,my,mz,roll_deg,pitch_deg,yaw_deg\n");
    for line in csv.lines().skip(1).take(200) {
        let f: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        g += &format!(
            "{},{},{},{},{},{},{}\n",
            f[0],
            f[1] * 1e-5,
            f[2] * 1e-5,
            f[3] * 1e-5,
            f[4],
            f[5],
            f[6]
        );
    }
    let ins = pipeline::inspect(g.as_bytes(), "g.csv", &opts())
        .unwrap()
        .value;
    let u = ins.units.unwrap();
    let mag = u.mag_unit.unwrap();
    assert_eq!((mag.unit.as_str(), mag.source), ("g", UnitSource::Guessed));
    assert!(
        mag.evidence.starts_with("median |B| 0."),
        "{}",
        mag.evidence
    );
    let angle = u.angle_unit.unwrap();
    assert_eq!(
        (angle.unit.as_str(), angle.source),
        ("deg", UnitSource::Named)
    );
    // Given units say so.
    let options = ReadOptions {
        mag_unit: Some(magcomp::log::MagUnit::G),
        ..opts()
    };
    let ins = pipeline::inspect(g.as_bytes(), "g.csv", &options)
        .unwrap()
        .value;
    assert_eq!(
        ins.units.unwrap().mag_unit.unwrap().source,
        UnitSource::Given
    );
    let log = ins.log.unwrap();
    assert!(log
        .provenance
        .iter()
        .any(|l| l == "magnetometer unit G (given)"));
    // The canonical CSV names its units.
    csv.truncate(csv.len().min(20_000));
    let csv = &csv[..csv.rfind('\n').unwrap() + 1];
    let ins = pipeline::inspect(csv.as_bytes(), "c.csv", &opts())
        .unwrap()
        .value;
    let u = ins.units.unwrap();
    assert_eq!(u.mag_unit.unwrap().source, UnitSource::Named);
    assert_eq!(u.time_unit.unwrap().source, UnitSource::Named);
}

#[test]
fn damaged_survey_text_never_panics() {
    // Byte flips, insertions of the characters the survey format gives meaning to, and cuts of
    // a generated XYZ file and of the real sample: every outcome is a log or an error.
    let sim = simulate::simulate(&Scenario {
        samples: 60,
        ..Scenario::default()
    });
    let generated = survey_xyz(
        &sim,
        &XyzShape {
            degrees: true,
            missing_every: 7,
        },
    );
    let real = shared_file("survey/sgl2020_flt1003_sample.xyz");
    let alphabet = b"/* \t\n-.:0123456789LineTieFLUXAB_XYZ\xc3\xa9";
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for base in [generated.as_bytes(), real.as_slice()] {
        for round in 0..150 {
            let mut bytes = base.to_vec();
            for _ in 0..1 + next() % 8 {
                let at = (next() as usize) % bytes.len();
                let c = alphabet[(next() as usize) % alphabet.len()];
                match next() % 3 {
                    0 => bytes[at] = c,
                    1 => bytes.insert(at, c),
                    _ => {
                        bytes.remove(at);
                    }
                }
            }
            if round % 10 == 0 {
                bytes.truncate((next() as usize) % bytes.len());
            }
            for options in [
                opts(),
                ReadOptions {
                    mag_instance: Some("1".into()),
                    ..opts()
                },
            ] {
                let _ = read_log(&bytes, "damaged.xyz", &options);
                let _ = pipeline::inspect(&bytes, "damaged.xyz", &options);
            }
        }
    }
}
