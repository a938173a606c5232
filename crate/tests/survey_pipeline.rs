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
        header.starts_with("line,tt,")
            && header.ends_with("mag_4_uc_comp_nt,mag_4_uc_dc_nt,mag_5_uc_comp_nt,mag_5_uc_dc_nt"),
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
        &mut |_, _| {},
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
            ..Default::default()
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
        &mut |_, _| {},
    )
    .unwrap_err();
    println!("SGL sample fit: {}", e.message);
    assert!(e.message.contains("the longest 9 samples"), "{}", e.message);
}

/// A survey fit of the simulated flight (CSV, MagNav.jl's names) against the simulation's main
/// field, through the library.
fn fit_simulated(
    sim: &magcomp::simulate_survey::SurveySimulation,
    survey: &SurveyRequest,
) -> magcomp::pipeline::survey::SurveyOutcome {
    use magcomp::reference::{ReferenceChoice, ReferenceSpec};
    let csv = sim.to_text(magcomp::simulate_survey::SurveyFormat::Csv);
    let req = FitRequest {
        reference: ReferenceSpec {
            choice: ReferenceChoice::ConstantNed {
                ned_nt: sim.scenario.main_field_ned_nt.into(),
            },
            total_field_nt: None,
        },
        ..FitRequest::default()
    };
    fit_survey(csv.as_bytes(), "sim.csv", &req, survey, &mut |_, _| {}).unwrap()
}

#[test]
fn each_fluxgate_keeps_its_own_model_and_a_scalar_takes_the_fluxgate_it_is_paired_with() {
    use magcomp::model::ModelJson;
    use magcomp::simulate_survey::{simulate_survey, SurveyScenario};
    use nalgebra::{Matrix3, Vector3};
    let sim = simulate_survey(&SurveyScenario::default());
    let sixteen = |scalars: &[&str]| SurveyRequest {
        terms: Some("16".into()),
        ..request(scalars)
    };
    // Unpaired: the first fluxgate (the reader's pick, flux_b) alone. Paired with the cabin's
    // flux_c: both fluxgates fitted, the scalars' cosines from flux_c.
    let plain = fit_simulated(&sim, &sixteen(&["mag_4_uc", "mag_5_uc"]));
    let paired = fit_simulated(&sim, &sixteen(&["mag_4_uc@flux_c", "mag_5_uc@flux_c"]));
    let report = &paired.vector.as_ref().expect("the vector fits ran").report;
    let stems: Vec<&str> = report
        .compasses
        .iter()
        .map(|c| c.mag_instance.as_str())
        .collect();
    assert_eq!(stems, ["flux_b", "flux_c"]);
    assert_eq!(
        report.model, report.compasses[0].model,
        "the top level is the first's"
    );
    // Each fluxgate's model against its truth. The fit sees the field in the INS's body frame,
    // which the boresight error (0.27°) turns away from the true body frame: the fit cannot tell
    // that turn from a mounting rotation of the fluxgate, so A_sm absorbs it (4.7e-3 at most per
    // entry), and the compensated field is compared with the true field turned by the boresight
    // (without the INS's per-sample noise, which is no error of the model).
    let truths = std::iter::once((
        sim.scenario.fluxgate_a_sm,
        sim.scenario.fluxgate_h_p_nt,
        sim.scenario.fluxgate_noise_nt,
        &sim.fluxgate_nt,
    ))
    .chain(
        sim.extra_fluxgates
            .iter()
            .map(|f| (f.truth.a_sm, f.truth.h_p_nt, f.truth.noise_nt, &f.values_nt)),
    );
    let boresight = nalgebra::UnitQuaternion::from_scaled_axis(sim.scenario.ins_boresight_rad);
    for (c, (a_sm, h_p, noise, readings)) in report.compasses.iter().zip(truths) {
        let m: &ModelJson = &c.model;
        let fitted = Matrix3::from_fn(|r, k| m.a_sm[r][k]);
        let worst_a = (fitted - a_sm).abs().max();
        let l = fitted.try_inverse().unwrap();
        let h = Vector3::from(m.h_p);
        let sq: f64 = (0..readings.len())
            .map(|k| {
                let truth_ins = boresight.inverse_transform_vector(&sim.b_body_true_nt[k]);
                (l * (readings[k] - h) - truth_ins).norm_squared()
            })
            .sum();
        let rms = (sq / readings.len() as f64).sqrt();
        println!(
            "{}: largest A_sm error {worst_a:.2e}, H_p error {:.1?} nT, compensated field {rms:.2} nT RMS from truth (noise {noise} nT per axis)",
            c.mag_instance,
            (h - h_p).as_slice()
        );
        // The boresight's 4.7e-3 plus the noise's share.
        assert!(worst_a < 6e-3, "{}: {worst_a}", c.mag_instance);
        // Three axes of noise (√3 σ) plus 2 nT: H_p_z trades against A_zz on a box flown
        // near level, which leaves a few nT of H_p error but little in the field.
        assert!(
            rms < 3f64.sqrt() * noise + 2.0,
            "{}: {rms} nT",
            c.mag_instance
        );
    }
    // The pairing: each entry names its fluxgate and carries that fluxgate's model.
    let fom = |o: &magcomp::pipeline::survey::SurveyOutcome, i: usize| {
        let e = &o.tolles_lawson()[i];
        (e.before.fom_nt.unwrap(), e.after.fom_nt.unwrap())
    };
    for (i, name) in ["mag_4_uc", "mag_5_uc"].iter().enumerate() {
        let (p, q) = (&plain.tolles_lawson()[i], &paired.tolles_lawson()[i]);
        assert_eq!((p.vector.as_str(), q.vector.as_str()), ("flux_b", "flux_c"));
        assert_eq!(q.vector_model.as_ref(), Some(&report.compasses[1].model));
        let ((before, with_b), (_, with_c)) = (fom(&plain, i), fom(&paired, i));
        println!(
            "{name}: FOM {before:.2} nT → {with_b:.3} nT with flux_b's cosines, {with_c:.3} nT with flux_c's (IR {:.0} / {:.0})",
            p.improvement_ratio.unwrap(),
            q.improvement_ratio.unwrap()
        );
        // Both remove at least 95 % of the box's signature; the tail's cleaner fluxgate (0.5
        // against 1.5 nT noise, which enters the eddy columns' differences) leaves less.
        assert!(with_c < 0.05 * before, "{name}: {before} → {with_c}");
        assert!(with_b < with_c, "{name}: {with_b} vs {with_c}");
    }
    // Apply rebuilds each entry with its own fluxgate.
    let csv = sim.to_text(magcomp::simulate_survey::SurveyFormat::Csv);
    let cols = magcomp::pipeline::survey::compensated_columns(
        csv.as_bytes(),
        "sim.csv",
        &FitRequest::default(),
        paired.tolles_lawson(),
    )
    .unwrap()
    .value
    .1;
    let flux_c_noise = sim.extra_fluxgates[0].truth.noise_nt;
    // Each compensated column (the diurnal-corrected ones beside them are survey_diurnal.rs's).
    let compensated = cols.iter().filter(|(name, _)| name.ends_with("_comp_nt"));
    for (i, (name, values)) in compensated.enumerate() {
        let truth = &sim.scalars[i + 1].truth;
        for l in [1002.01, 1003.01] {
            let std = line_std(values, &sim.earth_total_nt, &sim.line, l);
            // What is left is the sensor's noise and flux_c's noise through the eddy columns
            // `u_i Ḃ_j / S` (S = 50 000 nT, Ḃ a central difference: σ_f/√2 per axis): with ū
            // the line's mean direction, σ² + Σ_j (Σ_i c_ij ū_i)² σ_f² / (2 S²).
            let on_line: Vec<usize> = (0..sim.line.len()).filter(|&k| sim.line[k] == l).collect();
            let u = on_line
                .iter()
                .map(|&k| sim.b_body_true_nt[k].normalize())
                .sum::<Vector3<f64>>()
                .normalize();
            let eddy: f64 = (0..3)
                .map(|j| {
                    (0..3)
                        .map(|i| truth.coefficients[9 + 3 * i + j] * u[i])
                        .sum::<f64>()
                        .powi(2)
                })
                .sum();
            let expected = (truth.noise_nt.powi(2)
                + eddy * flux_c_noise.powi(2) / (2.0 * 50_000f64.powi(2)))
            .sqrt();
            println!(
                "{name} (flux_c) line {l}: std about the line mean {std:.4} nT (noise expected {expected:.4} nT)"
            );
            // Within 20 % of that plus 0.005 nT (the fitted coefficients are not the truth's).
            assert!(std < 1.2 * expected + 0.005, "{name} line {l}: {std} nT");
        }
    }
    // A pairing that names nothing, or no fluxgate of the file, is refused in words.
    let csv = sim.to_text(magcomp::simulate_survey::SurveyFormat::Csv);
    let e = fit_survey(
        csv.as_bytes(),
        "sim.csv",
        &FitRequest::default(),
        &request(&["mag_4_uc@"]),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(e.message.contains("NAME@FLUXGATE"), "{}", e.message);
    let e = fit_survey(
        csv.as_bytes(),
        "sim.csv",
        &FitRequest::default(),
        &request(&["mag_4_uc@flux_q"]),
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(
        e.message.contains("flux_q") && e.message.contains("stems found: flux_b, flux_c"),
        "{}",
        e.message
    );
}

#[test]
fn a_box_without_a_reference_still_has_its_manoeuvres_and_figure_of_merit() {
    use magcomp::simulate_survey::{simulate_survey, SurveyScenario};
    let sim = simulate_survey(&SurveyScenario::default());
    let csv = sim.to_text(magcomp::simulate_survey::SurveyFormat::Csv);
    let raw_cosines = SurveyRequest {
        cosines: Some("fluxgate".into()),
        ..request(&["mag_4_uc"])
    };
    // No reference: the simulated file has a position but no UTC time, so the vector fit is
    // skipped, while the attitude is in the file.
    let alone = fit_survey(
        csv.as_bytes(),
        "sim.csv",
        &FitRequest::default(),
        &raw_cosines,
        &mut |_, _| {},
    )
    .unwrap();
    assert!(
        alone.vector.is_none(),
        "a vector fit ran without a reference"
    );
    let e = &alone.tolles_lawson()[0];
    assert_eq!(e.manoeuvres.len(), 12, "{:?}", e.manoeuvres);
    // The same cosines (the raw fluxgate) with a reference give the same figures: the
    // reference changes neither the manoeuvres found nor the Tolles–Lawson fit.
    let referenced = fit_simulated(&sim, &raw_cosines);
    let r = &referenced.tolles_lawson()[0];
    assert_eq!(r.cosine_source, "fluxgate");
    assert_eq!(e.before.fom_nt, r.before.fom_nt);
    assert_eq!(e.after.fom_nt, r.after.fom_nt);
    assert!(e.after.fom_nt.unwrap() < 5.0, "{:?}", e.after.fom_nt);
}
