//! The survey fit end to end: `magcomp simulate --trajectory survey` → `magcomp fit --scalar …`
//! → `magcomp apply`, checked against the simulation's truth; a file without attitude; bad
//! inputs; the real SGL sample.
//!
//! Tolerances and their reasons are stated at each check. The figures are printed (run with
//! `--nocapture`) for the README and the note.

mod common;

use common::{magcomp, temp_dir};
use magcomp::pipeline::survey::{fit_survey, SurveyRequest};
use magcomp::pipeline::FitRequest;
use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "magcomp failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The one line a refusal writes on stderr.
fn refusal(out: &Output) -> String {
    assert!(!out.status.success(), "magcomp should refuse");
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(text.trim_end().lines().count(), 1, "one line: {text}");
    text
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Simulates the default survey (seed 26) as `format` into `dir`: the flight and its truth.
fn simulate(dir: &Path, format: &str) -> (PathBuf, serde_json::Value) {
    let (file, truth) = (dir.join(format!("sim.{format}")), dir.join("truth.json"));
    let out = magcomp(&[
        "simulate",
        "--trajectory",
        "survey",
        "--survey-format",
        format,
        "--seed",
        "26",
        "--truth",
        truth.to_str().unwrap(),
    ]);
    ok(&out);
    // The bytes as written (HDF5 is binary).
    std::fs::write(&file, &out.stdout).unwrap();
    (file, json(&truth))
}

const SCALARS: [&str; 3] = ["mag_1_uc", "mag_4_uc", "mag_5_uc"];

/// The simulation's main field, the vector fit's reference direction (the simulated file has no
/// UTC for IGRF).
const MAIN_FIELD: &str = "17600,-3900,51300";

/// A column of a delimited text by header name (`sep` `None`: whitespace).
fn column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    let header: Vec<&str> = if header.len() == 1 {
        header[0].split(',').collect()
    } else {
        header.into_iter().filter(|h| *h != "/").collect()
    };
    let j = header.iter().position(|h| *h == name).unwrap_or_else(|| {
        panic!("no column {name} in {header:?}");
    });
    lines
        .map(|l| {
            let fields: Vec<&str> = if l.contains(',') {
                l.split(',').collect()
            } else {
                l.split_whitespace().collect()
            };
            fields[j].parse::<f64>().unwrap_or(f64::NAN)
        })
        .collect()
}

/// Per survey line, the std of `x − truth` after removing the line's mean, written here apart
/// from the crate's metrics.
fn line_std(x: &[f64], truth: &[f64], line: &[f64], which: f64) -> f64 {
    let d: Vec<f64> = (0..x.len())
        .filter(|&k| (line[k] - which).abs() < 1e-6)
        .map(|k| x[k] - truth[k])
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
}

/// The 16 identifiable truth coefficients (all but induced zz and eddy zz, which the simulation
/// sets to zero and 16 terms leave out).
fn identifiable(truth: &serde_json::Value) -> Vec<f64> {
    truth
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 8 && *i != 17)
        .map(|(_, c)| c.as_f64().unwrap())
        .collect()
}

#[test]
fn the_cli_fits_every_sensor_on_the_box_and_apply_compensates_the_lines() {
    let dir = temp_dir("box");
    let (xyz, truth) = simulate(&dir, "xyz");
    let report = dir.join("report.json");
    let mut args = vec!["fit", xyz.to_str().unwrap()];
    for s in SCALARS {
        args.extend(["--scalar", s]);
    }
    args.extend([
        "--lines",
        "1001.01",
        "--tl-terms",
        "16",
        "--reference-ned",
        MAIN_FIELD,
        "--out",
        report.to_str().unwrap(),
    ]);
    let summary = ok(&magcomp(&args));
    println!("{summary}");
    assert!(summary.contains("Tolles–Lawson") && summary.contains("FOM"));
    let r = json(&report);
    // The vector fit ran (attitude and a reference), so the report is the full one with its
    // vector model, and the cosines are the compensated fluxgate's.
    assert!(r["model"]["a_sm"].is_array());
    let entries = r["tolles_lawson"].as_array().unwrap();
    assert_eq!(entries.len(), 3);
    for (e, t) in entries.iter().zip(truth["scalars"].as_array().unwrap()) {
        let name = e["scalar"].as_str().unwrap();
        assert_eq!(name, t["name"].as_str().unwrap());
        assert_eq!(e["cosine_source"], "compensated_fluxgate");
        assert!(e["vector_model"]["a_sm"].is_array());
        assert_eq!(e["terms"].as_array().unwrap().len(), 16);
        let truth = identifiable(&t["coefficients"]);
        let scale = truth.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let errors: Vec<f64> = e["coefficients"]
            .as_array()
            .unwrap()
            .iter()
            .zip(&truth)
            .map(|(c, t)| c.as_f64().unwrap() - t)
            .collect();
        let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        let (fb, fa) = (
            e["before"]["fom_nt"].as_f64().unwrap(),
            e["after"]["fom_nt"].as_f64().unwrap(),
        );
        println!(
            "{name}: FOM {fb:.2} → {fa:.3} nT, IR {:.0}, noise {:.4} → {:.4} nT, λ {:e} ({}), largest coefficient error {worst:.2} nT of {scale} nT",
            e["improvement_ratio"].as_f64().unwrap(),
            e["before"]["noise_nt"].as_f64().unwrap(),
            e["after"]["noise_nt"].as_f64().unwrap(),
            e["lambda"].as_f64().unwrap(),
            e["lambda_chosen_by"].as_str().unwrap(),
        );
        // As in survey_truth.rs: with the compensated fluxgate's directions the coefficients
        // come back to 1 % of the largest plus 2 nT (the sensor noise, the diurnal and the few
        // nT of anomaly left at 3000 m leak into the band a little).
        for (j, err) in errors.iter().enumerate() {
            assert!(
                err.abs() < 0.01 * scale + 2.0,
                "{name} term {j}: error {err} nT"
            );
        }
        // The box: 12 manoeuvres found; at least 95 % of the signature removed and the
        // band-passed std cut by 50 or more (measured: ≥ 98 %, IR ≥ 66).
        assert_eq!(e["manoeuvres"].as_array().unwrap().len(), 12);
        assert!(fa < 0.05 * fb, "{name}: FOM {fb} → {fa}");
        assert!(e["improvement_ratio"].as_f64().unwrap() > 50.0);
        assert_eq!(e["grade"], "use");
        assert_eq!(e["calibration"]["lines"][0], 1001.01);
    }
    // Apply: the input's rows with the vector columns and one compensated column per sensor.
    let out = ok(&magcomp(&[
        "apply",
        "--model",
        report.to_str().unwrap(),
        xyz.to_str().unwrap(),
    ]));
    let header = out.lines().next().unwrap();
    assert!(header.contains("comp_f_nt"), "{header}");
    // The same as Geosoft XYZ in the input's layout: every input line, the columns appended.
    let xyz_out = dir.join("compensated.xyz");
    ok(&magcomp(&[
        "apply",
        "--model",
        report.to_str().unwrap(),
        xyz.to_str().unwrap(),
        "--xyz-out",
        xyz_out.to_str().unwrap(),
    ]));
    let written = std::fs::read_to_string(&xyz_out).unwrap();
    let input = std::fs::read_to_string(&xyz).unwrap();
    assert_eq!(written.lines().count(), input.lines().count());
    let names = written.lines().nth(2).unwrap();
    assert!(
        names.contains("comp_f_nt") && names.contains("mag_5_uc_comp_nt"),
        "{names}"
    );
    let truth_nt = column(&out, "COMPMAG1");
    let line = column(&out, "LINE");
    for (s, t) in SCALARS.iter().zip(truth["scalars"].as_array().unwrap()) {
        let comp = column(&out, &format!("{s}_comp_nt"));
        let noise = t["noise_nt"].as_f64().unwrap();
        for l in [1002.01, 1003.01] {
            // The survey lines are flown straight at 400 m over the anomaly: what is left of
            // (compensated − earth's total field) about the line mean is the sensor's noise,
            // within 1.5 σ + 0.005 nT (measured: 0.020, 0.049, 0.037 nT).
            let std = line_std(&comp, &truth_nt, &line, l);
            println!("{s} line {l}: compensated − truth, std about the line mean {std:.4} nT");
            assert!(std < 1.5 * noise + 0.005, "{s} line {l}: {std} nT");
        }
    }
}

#[test]
fn an_hdf5_survey_fits_and_applies_as_its_geosoft_xyz() {
    // The same simulated flight as MagNav.jl's HDF5 and as Geosoft XYZ: both writers keep every
    // value's shortest round-trip text or its bits, so the same fit gives the same models to
    // the last bit, and apply the same compensated values (tolerance: none).
    let dir = temp_dir("hdf5");
    let (h5, _) = simulate(&dir, "hdf5");
    let (xyz, _) = simulate(&dir, "xyz");
    let fit = |file: &Path, report: &Path| {
        ok(&magcomp(&[
            "fit",
            file.to_str().unwrap(),
            "--scalar",
            "mag_4_uc",
            "--scalar",
            "mag_5_uc",
            "--lines",
            "1001.01",
            "--reference-ned",
            MAIN_FIELD,
            "--out",
            report.to_str().unwrap(),
        ]));
        json(report)
    };
    let (from_h5, from_xyz) = (
        fit(&h5, &dir.join("h5.json")),
        fit(&xyz, &dir.join("xyz.json")),
    );
    assert!(from_h5["model"]["a_sm"].is_array(), "the vector fit ran");
    assert_eq!(from_h5["model"], from_xyz["model"]);
    let (a, b) = (&from_h5["tolles_lawson"], &from_xyz["tolles_lawson"]);
    assert_eq!(a.as_array().unwrap().len(), 2);
    for (ea, eb) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
        assert_eq!(ea["coefficients"], eb["coefficients"], "{}", ea["scalar"]);
        assert_eq!(ea["improvement_ratio"], eb["improvement_ratio"]);
        assert_eq!(ea["manoeuvres"].as_array().unwrap().len(), 12);
    }
    // Apply on the HDF5 file: CSV with every dataset as a column and the compensated columns.
    let apply = |file: &Path, report: &Path| {
        ok(&magcomp(&[
            "apply",
            "--model",
            report.to_str().unwrap(),
            file.to_str().unwrap(),
        ]))
    };
    let csv = apply(&h5, &dir.join("h5.json"));
    let text = apply(&xyz, &dir.join("xyz.json"));
    let header = csv.lines().next().unwrap();
    assert!(
        header.starts_with("line,tt,") && header.ends_with("mag_4_uc_comp_nt,mag_5_uc_comp_nt"),
        "{header}"
    );
    for name in ["mag_4_uc_comp_nt", "mag_5_uc_comp_nt", "comp_f_nt"] {
        let (x, y) = (column(&csv, name), column(&text, name));
        assert_eq!(x.len(), 8600);
        assert!(x.iter().zip(&y).all(|(x, y)| x == y), "{name}");
    }
    // Geosoft XYZ output needs Geosoft XYZ input: refused, saying what to do (after the
    // reader's warnings, so the error is the last line).
    let out = magcomp(&[
        "apply",
        "--model",
        dir.join("h5.json").to_str().unwrap(),
        h5.to_str().unwrap(),
        "--xyz-out",
        dir.join("out.xyz").to_str().unwrap(),
    ]);
    assert!(!out.status.success() && !dir.join("out.xyz").exists());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let e = stderr.trim_end().lines().last().unwrap();
    assert!(
        e.starts_with("magcomp: error: --xyz-out")
            && e.contains("is not Geosoft XYZ")
            && e.contains("use the CSV"),
        "{e}"
    );
}

fn request(scalars: &[&str]) -> SurveyRequest {
    SurveyRequest {
        scalars: scalars.iter().map(|s| s.to_string()).collect(),
        lines: Some(vec![1001.01]),
        ..SurveyRequest::default()
    }
}

#[test]
fn a_file_without_attitude_still_gets_its_tolles_lawson_report() {
    let dir = temp_dir("no-attitude");
    let (csv, _) = simulate(&dir, "csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    // Drop ins_roll, ins_pitch, ins_yaw (columns 6–8).
    let cut: String = text
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            [&f[..5], &f[8..]].concat().join(",") + "\n"
        })
        .collect();
    assert!(!cut.contains("ins_roll"));
    let file = dir.join("no-attitude.csv");
    std::fs::write(&file, &cut).unwrap();
    let outcome = fit_survey(
        cut.as_bytes(),
        "no-attitude.csv",
        &FitRequest::default(),
        &request(&["mag_4_uc"]),
    )
    .unwrap();
    assert!(outcome.vector.is_none());
    let r = outcome.tl_only.as_ref().unwrap();
    assert!(r
        .diagnostics
        .iter()
        .any(|d| d.code == "survey_vector_fit_skipped"));
    let e = &r.tolles_lawson[0];
    assert_eq!(e.cosine_source, "fluxgate");
    // No attitude, so no manoeuvres and no FOM; the IR still shows the box's interference
    // removed (measured 677 with the raw fluxgate's directions).
    assert!(e.manoeuvres.is_empty() && e.before.fom_nt.is_none());
    assert!(
        e.improvement_ratio.unwrap() > 50.0,
        "{:?}",
        e.improvement_ratio
    );
    assert_eq!(e.grade, "review");
    assert_eq!(outcome.tolles_lawson_series[0].scalar, "mag_4_uc");
    assert!(outcome.tolles_lawson_series[0].t_s.len() <= 3000);
    // Through the CLI: the report and apply's added column.
    let report = dir.join("tl.json");
    ok(&magcomp(&[
        "fit",
        file.to_str().unwrap(),
        "--scalar",
        "mag_4_uc",
        "--lines",
        "1001.01",
        "--out",
        report.to_str().unwrap(),
    ]));
    assert_eq!(json(&report)["schema"], "magcomp-report-tl/1");
    let out = ok(&magcomp(&[
        "apply",
        "--model",
        report.to_str().unwrap(),
        file.to_str().unwrap(),
    ]));
    let comp = column(&out, "mag_4_uc_comp_nt");
    assert_eq!(comp.len(), 8600);
    assert!(comp.iter().all(|v| v.is_finite()));
}

#[test]
fn bad_survey_inputs_say_what_where_and_what_to_do() {
    let dir = temp_dir("bad");
    let (xyz, _) = simulate(&dir, "xyz");
    let f = xyz.to_str().unwrap();
    let e = refusal(&magcomp(&["fit", f, "--scalar", "mag_9_uc"]));
    assert!(
        e.contains("mag_9_uc") && e.contains("UNCOMPMAG4") && e.contains("--scalar"),
        "{e}"
    );
    let e = refusal(&magcomp(&[
        "fit", f, "--scalar", "mag_4_uc", "--lines", "1006.04",
    ]));
    assert!(
        e.contains("1006.04") && e.contains("1001.01, 1002.01, 1003.01"),
        "{e}"
    );
    let e = refusal(&magcomp(&[
        "fit",
        f,
        "--scalar",
        "mag_4_uc",
        "--tl-band",
        "0.1,6",
    ]));
    assert!(
        e.contains("Nyquist frequency 5 Hz") && e.contains("--tl-band"),
        "{e}"
    );
    let e = refusal(&magcomp(&[
        "fit",
        f,
        "--scalar",
        "mag_4_uc",
        "--tl-vector",
        "flux_q",
    ]));
    assert!(
        e.contains("flux_q") && e.contains("stems found: FLUXB"),
        "{e}"
    );
    let e = refusal(&magcomp(&["fit", f, "--lines", "1001.01"]));
    assert!(e.contains("--scalar"), "{e}");
    let e = refusal(&magcomp(&[
        "fit",
        f,
        "--scalar",
        "mag_4_uc",
        "--tl-window",
        "5000,6000",
    ]));
    assert!(
        e.contains("holds no sample") && e.contains("0..859.9"),
        "{e}"
    );
}

#[test]
fn the_sgl_sample_delivers_its_survey_columns_and_its_nine_rows_are_refused_in_words() {
    let Some(bytes) = common::shared_file("survey/sgl2020_flt1003_sample.xyz") else {
        return;
    };
    use magcomp::log::delimited::survey::{read_survey, SurveyColumns};
    let scalars: Vec<String> = (1..=5).map(|i| format!("mag_{i}_uc")).collect();
    let t = read_survey(
        &bytes,
        "sgl2020_flt1003_sample.xyz",
        &Default::default(),
        &SurveyColumns {
            scalars: scalars.clone(),
            vectors: vec!["flux_d".into()],
            total_field: None,
        },
    )
    .unwrap();
    let w = t.warnings;
    let t = t.value;
    assert_eq!(t.len(), 9);
    assert_eq!(t.scalars[3].column, "UNCOMPMAG4");
    assert_eq!(t.vectors[0].columns[0], "FLUXD_X");
    assert_eq!(t.line.as_ref().unwrap().values[0], 1003.01);
    assert_eq!(t.total_field_nt.as_ref().unwrap().column, "COMPMAG1");
    assert!(t.diurnal_nt.is_some());
    let h = w.iter().find(|w| w.code == "survey_height_column").unwrap();
    println!("SGL sample: height from {}", h.values["column"]);
    for s in &t.scalars {
        println!(
            "SGL sample {} ({}): first {} nT",
            s.name, s.column, s.values[0]
        );
    }
    // Nine rows minutes apart are no calibration box: the fit refuses, saying how long the
    // longest run is and what to change.
    let req = FitRequest::default();
    let e = fit_survey(
        &bytes,
        "sgl2020_flt1003_sample.xyz",
        &req,
        &SurveyRequest {
            scalars,
            vectors: vec!["flux_d".into()],
            ..SurveyRequest::default()
        },
    )
    .unwrap_err();
    println!("SGL sample fit: {}", e.message);
    assert!(e.message.contains("the longest 9 samples"), "{}", e.message);
}
