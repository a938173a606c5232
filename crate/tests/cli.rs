//! The `magcomp` binary end to end: simulate → fit → apply, IGRF, and refusals with one clear
//! line on stderr and a non-zero exit.

mod common;

use common::{magcomp, temp_dir};

use std::process::Output;

fn stderr_line(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        text.trim_end().lines().count(),
        1,
        "one line on stderr, got: {text}"
    );
    text
}

#[test]
fn simulate_fit_apply_round_trip() {
    let dir = temp_dir("round-trip");
    let (csv, truth, report) = (
        dir.join("sim.csv"),
        dir.join("truth.json"),
        dir.join("report.json"),
    );
    let out = magcomp(&[
        "simulate",
        "--samples",
        "3000",
        "--seed",
        "7",
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(&csv, &out.stdout).unwrap();

    let out = magcomp(&[
        "fit",
        csv.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("A_sm") && summary.contains("ellipsoid baseline"),
        "{summary}"
    );

    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(&truth).unwrap()).unwrap();
    assert_eq!(report["schema"], "magcomp-report/2");
    assert_eq!(report["model"]["kind"], "full");
    for i in 0..3 {
        for j in 0..3 {
            let (fitted, true_value) = (
                report["a_sm"][i][j].as_f64().unwrap(),
                truth["a_sm"][i][j].as_f64().unwrap(),
            );
            // 5 nT noise on N = 3000 samples: the brief's 1.8e-5 at N = 1000 scaled by √(1/3), ×3 margin.
            assert!(
                (fitted - true_value).abs() < 3e-5,
                "a_sm[{i}][{j}] {fitted} vs {true_value}"
            );
        }
        let (fitted, true_value) = (
            report["h_p"][i].as_f64().unwrap(),
            truth["h_p"][i].as_f64().unwrap(),
        );
        assert!(
            (fitted - true_value).abs() < 1.5,
            "h_p[{i}] {fitted} vs {true_value}"
        );
    }
    for key in [
        "residual_rms_nt",
        "condition_number",
        "excitation",
        "samples_used",
        "warnings",
        "decomposition",
        "baseline",
        "metrics",
        "std_errors",
        "reference",
    ] {
        assert!(report.get(key).is_some(), "report lacks {key}");
    }
    let after = report["metrics"]["after"]["magnitude"]["rms"]
        .as_f64()
        .unwrap();
    assert!(after < 6.0, "magnitude RMS after {after}");

    let out = magcomp(&[
        "apply",
        "--model",
        dir.join("report.json").to_str().unwrap(),
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("time_s,mag_x_nt,mag_y_nt,mag_z_nt,alpha_deg"),
        "input columns kept: {header}"
    );
    assert!(
        header.ends_with("comp_x_nt,comp_y_nt,comp_z_nt,comp_n_nt,comp_e_nt,comp_d_nt,comp_f_nt"),
        "{header}"
    );
    assert_eq!(lines.count(), 3000);
}

#[test]
fn constant_reference_flags_and_conventions_agree() {
    let dir = temp_dir("conventions");
    let mut reports = Vec::new();
    for convention in ["paper", "aerospace", "quaternion"] {
        let out = magcomp(&[
            "simulate",
            "--samples",
            "500",
            "--convention",
            convention,
            "--no-reference-columns",
        ]);
        assert!(out.status.success());
        let csv = dir.join(format!("{convention}.csv"));
        std::fs::write(&csv, &out.stdout).unwrap();
        let report = dir.join(format!("{convention}.json"));
        let out = magcomp(&[
            "fit",
            csv.to_str().unwrap(),
            "--reference-enu",
            "-2135.5,35186.7,-33265.9",
            "--out",
            report.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{convention}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
        reports.push(json);
    }
    // The same simulated log written three ways fits to the same parameters (text round-trip of
    // the angles costs ~1e-13).
    for r in &reports[1..] {
        for i in 0..3 {
            let d = (r["h_p"][i].as_f64().unwrap() - reports[0]["h_p"][i].as_f64().unwrap()).abs();
            assert!(d < 1e-6, "h_p differs by {d} nT between conventions");
        }
    }
}

#[test]
fn refusals_exit_non_zero_with_one_line() {
    let dir = temp_dir("refusals");
    let yaw = dir.join("yaw.csv");
    std::fs::write(
        &yaw,
        magcomp(&["simulate", "--trajectory", "yaw_only", "--samples", "400"]).stdout,
    )
    .unwrap();
    // Yaw-only data determine a smaller rung, never the full model: auto gives that rung, a
    // forced full model is refused with the excitation advice.
    let out = magcomp(&["fit", yaw.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(!summary.contains("model: full"), "{summary}");
    let out = magcomp(&["fit", yaw.to_str().unwrap(), "--model", "full"]);
    assert!(!out.status.success());
    assert!(
        stderr_line(&out).contains("insufficient excitation"),
        "{}",
        stderr_line(&out)
    );

    let three = dir.join("three.csv");
    std::fs::write(&three, magcomp(&["simulate", "--samples", "3"]).stdout).unwrap();
    let out = magcomp(&["fit", three.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(stderr_line(&out).contains("at least 4"));

    let out = magcomp(&["fit", dir.join("missing.csv").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(stderr_line(&out).contains("cannot read"));

    let out = magcomp(&["simulate", "--trajectory", "loop"]);
    assert!(!out.status.success());
    assert!(stderr_line(&out).contains("unknown trajectory"));
}

#[test]
fn igrf_json_matches_the_domain_reference() {
    let out = magcomp(&[
        "igrf",
        "--lat",
        "28.2",
        "--lon",
        "112.9",
        "--height-m",
        "50",
        "--time",
        "2015.0",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let enu = &json["enu_nt"];
    // The brief's ENU at 2015.0, printed to 0.1 nT, so the bound is half a printed digit.
    let expected = [-2135.5, 35186.7, -33265.9];
    for i in 0..3 {
        assert!(
            (enu[i].as_f64().unwrap() - expected[i]).abs() < 0.06,
            "{text}"
        );
    }
}

#[test]
fn simulate_overrides_reach_the_truth_and_argument_errors_are_one_line() {
    let dir = temp_dir("overrides");
    let truth = dir.join("truth.json");
    let out = magcomp(&[
        "simulate",
        "--samples",
        "5",
        "--a-s",
        "-0.05,0,0,0,0.01,0,0,0,0.02",
        "--h-p-nt",
        "1,-2,3",
        "--misalignment-deg",
        "-1,0.5,0",
        "--reference-enu",
        "0,20000,-40000",
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t: serde_json::Value = serde_json::from_slice(&std::fs::read(&truth).unwrap()).unwrap();
    assert_eq!(t["h_p"], serde_json::json!([1.0, -2.0, 3.0]));
    assert_eq!(t["a_s"][0][0], -0.05);
    assert_eq!(t["misalignment_deg"][0], -1.0);
    assert_eq!(t["reference_enu_nt"][2], -40000.0);
    for args in [
        &["fit"][..],
        &["simulate", "--h-p-nt", "1,2"][..],
        &["fitt"][..],
    ] {
        let out = magcomp(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            stderr_line(&out).starts_with("magcomp: error: "),
            "{args:?}"
        );
    }
}
