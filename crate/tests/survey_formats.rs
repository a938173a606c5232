//! Survey files in and out: the simulated survey written as Geosoft XYZ and CSV reads back through
//! the ordinary readers with its heights (`MSL-Z` / `alt`), and the real SGL sample's height
//! column is the GPS height above sea level. MagNav.jl's HDF5 layout: a file written by the HDF5
//! C library (h5py, `tests/data/make_magnav_h5py.py`) reads bit for bit, the simulated survey as
//! HDF5 gives the same log as the same survey as CSV, and damaged HDF5 bytes never panic. `apply`
//! writes a Geosoft XYZ input back in its own layout (every input line kept byte for byte, the
//! compensated columns appended) with the same values as its CSV.

mod common;

use magcomp::log::hdf5::read_table;
use magcomp::log::{read_log, Format, ReadOptions};
use magcomp::simulate_survey::{simulate_survey, SurveyFormat, SurveyScenario};

#[test]
fn the_simulated_survey_reads_back_with_its_heights() {
    let sim = simulate_survey(&SurveyScenario::default());
    for (format, name) in [
        (SurveyFormat::GeosoftXyz, "survey.xyz"),
        (SurveyFormat::Csv, "survey.csv"),
    ] {
        let text = sim.to_text(format);
        let log = read_log(text.as_bytes(), name, &ReadOptions::default())
            .unwrap()
            .value;
        assert_eq!(log.len(), sim.time_s.len(), "{name}");
        let pos = log.position.as_ref().expect("a position");
        // The box at 3000 m, the lines at 400 m: the height column is taken (the issue's bug:
        // `MSL-Z` was not, and 0 m was assumed).
        assert_eq!(pos[0].height_m, 3000.0, "{name}");
        assert_eq!(pos[pos.len() - 1].height_m, 400.0, "{name}");
        // The fluxgate comes back as written (shortest round-trip text).
        assert_eq!(log.mag_body_nt[1234], sim.fluxgate_nt[1234], "{name}");
    }
}

#[test]
fn the_sgl_sample_without_ins_height_takes_msl_z() {
    let Some(bytes) = common::shared_file("survey/sgl2020_flt1003_sample.xyz") else {
        return;
    };
    let text = String::from_utf8_lossy(&bytes);
    // With `INS_HGT` the sample's height is the INS's (readers_text.rs pins that); without it, a
    // flight as the issue describes, the height must come from `MSL-Z`, not be taken as 0 m: the
    // column is renamed to a name that is not a height.
    let text = text.replace("INS_HGT", "INS_FLAGS");
    let log = read_log(text.as_bytes(), "sgl.xyz", &ReadOptions::default())
        .unwrap()
        .value;
    let header: Vec<&str> = text
        .lines()
        .find(|l| l.contains("MSL-Z"))
        .unwrap()
        .trim_start_matches('/')
        .split_whitespace()
        .collect();
    let column = header.iter().position(|h| *h == "MSL-Z").unwrap();
    let first_row: Vec<&str> = text
        .lines()
        .find(|l| !l.starts_with('/') && !l.trim().is_empty())
        .unwrap()
        .split_whitespace()
        .collect();
    let msl: f64 = first_row[column].parse().unwrap();
    assert!(msl > 100.0, "{msl}");
    assert_eq!(log.position.as_ref().unwrap()[0].height_m, msl);
    assert!(
        log.provenance
            .iter()
            .any(|p| p.contains("'MSL-Z' → height")),
        "{:?}",
        log.provenance
    );
}

fn h5py_fixture() -> Vec<u8> {
    std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/magnav_h5py.h5"
    ))
    .unwrap()
}

#[test]
fn an_h5py_file_reads_bit_for_bit_and_names_what_it_skips() {
    // The values are exact in binary or one correctly rounded product, so they are recomputed
    // here as the script computed them and compared bit for bit (tolerance: none).
    let bytes = h5py_fixture();
    let table = read_table(&bytes, "magnav.h5", &ReadOptions::default()).unwrap();
    let col = |name: &str| {
        let k = table.value.names.iter().position(|n| n == name).unwrap();
        &table.value.columns[k]
    };
    for k in 0..300 {
        let kf = k as f64;
        assert_eq!(col("tt")[k], kf * 0.1);
        assert_eq!(col("flux_b_y")[k], -3000.0 + 0.25 * (kf % 40.0));
        assert_eq!(col("alt")[k], 3000.0 + 0.5 * kf, "float32");
        assert_eq!(col("line")[k], 1001.0, "int32");
        assert_eq!(col("mag_4_uc")[k], 52000.0 + 0.25 * kf, "big-endian");
    }
    let skipped = &table.warnings[0];
    assert_eq!(skipped.code, "hdf5_dataset_skipped");
    assert_eq!(
        skipped.values["datasets"],
        serde_json::json!(["grid", "note", "short"])
    );
    // Through the log dispatcher (by the signature, whatever the name), as the CSV would read.
    let log = read_log(&bytes, "flight.dat", &ReadOptions::default())
        .unwrap()
        .value;
    assert_eq!(log.len(), 300);
    assert!(log.provenance[0].starts_with("HDF5 file: 12 one-dimensional datasets of 300"));
    for k in [0, 151, 299] {
        let kf = k as f64;
        assert_eq!(log.time_s[k], kf * 0.1);
        let b = log.mag_body_nt[k];
        assert_eq!(
            [b.x, b.y, b.z],
            [
                20000.0 + 0.5 * kf,
                -3000.0 + 0.25 * (kf % 40.0),
                45000.0 - 0.75 * kf
            ]
        );
        assert_eq!(
            log.position.as_ref().unwrap()[k].height_m,
            3000.0 + 0.5 * kf
        );
    }
}

#[test]
fn the_simulated_survey_as_hdf5_reads_as_its_csv() {
    let sim = simulate_survey(&SurveyScenario::default());
    let h5 = sim.to_hdf5().unwrap();
    assert_eq!(
        magcomp::log::detect_format(&h5, "s", &ReadOptions::default()),
        Format::Hdf5
    );
    let csv = sim.to_text(SurveyFormat::Csv);
    let mut from_h5 = read_log(&h5, "survey.h5", &ReadOptions::default())
        .unwrap()
        .value;
    let from_csv = read_log(csv.as_bytes(), "survey.csv", &ReadOptions::default())
        .unwrap()
        .value;
    assert!(from_h5.provenance.remove(0).starts_with("HDF5 file:"));
    // Everything equal, to the bit: samples, attitude, position, regressors, source rows. (Named
    // field by field, since a whole log is too long to print.)
    let (a, b) = (&from_h5, &from_csv);
    assert!(a.time_s == b.time_s && a.utc_unix_s == b.utc_unix_s, "time");
    assert!(a.mag_body_nt == b.mag_body_nt, "magnetometer");
    assert!(a.q_ned_from_body == b.q_ned_from_body, "attitude");
    assert!(a.position == b.position, "position");
    assert!(a.reference_ned_nt == b.reference_ned_nt, "reference");
    assert!(a.regressors == b.regressors, "regressors");
    assert!(a.source_rows == b.source_rows, "source rows");
    assert_eq!(
        a.provenance,
        b.provenance[1..],
        "the CSV's dialect sentence aside"
    );
}

#[test]
fn damaged_hdf5_bytes_never_panic() {
    // Byte flips, deletions, insertions and truncations of the h5py fixture and of a file this
    // crate wrote: every read and inspection returns (a log or an error), never panics. Fixed
    // seed; 300 mutants per file.
    let sim = simulate_survey(&SurveyScenario::default());
    let ours = sim.to_hdf5().unwrap();
    let mut state: u64 = 0x5eed_0026;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for base in [h5py_fixture(), ours] {
        // The metadata is where damage matters: most of it lies in the first kilobytes.
        let hot = base.len().min(8192);
        for trial in 0..300 {
            let mut b = base.clone();
            for _ in 0..1 + trial % 4 {
                let at = (next() as usize)
                    % if trial % 2 == 0 {
                        hot.min(b.len())
                    } else {
                        b.len()
                    };
                match next() % 4 {
                    0 => b[at] = next() as u8,
                    1 => {
                        b.remove(at);
                    }
                    2 => b.insert(at, next() as u8),
                    _ => b.truncate(at.max(8)),
                }
            }
            let _ = read_log(&b, "m.h5", &ReadOptions::default());
            let _ = magcomp::log::inspect(&b, "m.h5", &ReadOptions::default());
        }
    }
}

#[test]
fn the_cli_simulates_an_hdf5_survey_and_inspects_it() {
    let dir = std::env::temp_dir().join(format!("magcomp-h5-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("survey.h5");
    let bin = env!("CARGO_BIN_EXE_magcomp");
    let out = std::process::Command::new(bin)
        .args([
            "simulate",
            "--trajectory",
            "survey",
            "--survey-format",
            "hdf5",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&file, &out.stdout).unwrap();
    let out = std::process::Command::new(bin)
        .arg("inspect")
        .arg(&file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("HDF5"), "{text}");
    assert!(text.contains("flux_b_x"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The simulated survey as SGL exports it: a second comment line and a `Line` record before each
/// line's rows (the writer puts all rows in one block).
fn sgl_like_xyz() -> String {
    let sim = simulate_survey(&SurveyScenario::default());
    let text = sim.to_text(SurveyFormat::GeosoftXyz);
    let mut out = String::from("/ exported by magcomp's simulator, as Oasis montaj would\n");
    let mut line = String::new();
    for l in text.lines() {
        if !l.starts_with('/') {
            let label = l.split_whitespace().next().unwrap().to_string();
            // Rows between lines (turns) have no line number (`*`): no record for them.
            if label != line && label != "*" {
                out.push_str(&format!("Line {label}\n"));
                line = label;
            }
        }
        out.push_str(l);
        out.push('\n');
    }
    out
}

#[test]
fn apply_writes_geosoft_xyz_back_in_its_own_layout() {
    use magcomp::pipeline::{apply_bytes, FitRequest};
    let input = sgl_like_xyz();
    assert!(
        input.matches("\nLine ").count() >= 3,
        "the box, the survey lines, the turns"
    );
    // A hand-written model (2 % scale, an offset): the values are checked against the CSV's,
    // not against truth.
    let model = r#"{"a_sm": [[1.02,0,0],[0,0.98,0.01],[0,0,1]], "h_p": [100,-50,25]}"#;
    let out = apply_bytes(
        input.as_bytes(),
        "survey.xyz",
        model,
        &FitRequest::default(),
    )
    .unwrap();
    let xyz = out.xyz.expect("XYZ input gives XYZ output");
    assert_eq!(out.xyz_file_name.as_deref(), Some("survey-compensated.xyz"));
    // Every input line is there, in order, byte for byte, as the start of its output line; the
    // header and the data rows gain the seven columns, the comments and `Line` records nothing.
    let (ins, outs): (Vec<&str>, Vec<&str>) = (input.lines().collect(), xyz.lines().collect());
    assert_eq!(ins.len(), outs.len());
    for (i, o) in ins.iter().zip(&outs) {
        assert!(o.starts_with(i), "{i:?} → {o:?}");
        let added = o[i.len()..].split_whitespace().count();
        let expected = if i.starts_with("/ ") && !i.contains("LINE") || i.starts_with("Line") {
            0
        } else {
            7
        };
        assert_eq!(added, expected, "{o:?}");
    }
    // The added values are the CSV's, text for text (shortest round-trip: the same f64).
    let csv_rows: Vec<Vec<&str>> = out
        .csv
        .lines()
        .skip(1)
        .map(|l| l.split(' ').filter(|f| !f.is_empty()).collect())
        .collect();
    let xyz_rows: Vec<Vec<&str>> = outs
        .iter()
        .filter(|l| !l.starts_with('/') && !l.starts_with("Line"))
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(csv_rows.len(), xyz_rows.len());
    for (c, x) in csv_rows.iter().zip(&xyz_rows) {
        assert_eq!(c[c.len() - 7..], x[x.len() - 7..]);
    }
    // Read back, the file gives the input's log: the added columns change nothing read.
    let opts = ReadOptions {
        mag_instance: Some("FLUXB".into()),
        ..ReadOptions::default()
    };
    let before = read_log(input.as_bytes(), "in.xyz", &opts).unwrap().value;
    let after = read_log(xyz.as_bytes(), "out.xyz", &opts).unwrap().value;
    assert!(before.time_s == after.time_s && before.mag_body_nt == after.mag_body_nt);
    assert!(before.q_ned_from_body == after.q_ned_from_body && before.position == after.position);
    assert!(before.source_rows == after.source_rows);
    // A CSV input has no XYZ layout.
    let csv_in = simulate_survey(&SurveyScenario::default()).to_text(SurveyFormat::Csv);
    let out = apply_bytes(csv_in.as_bytes(), "s.csv", model, &FitRequest::default()).unwrap();
    assert!(out.xyz.is_none() && out.xyz_file_name.is_none());
}
