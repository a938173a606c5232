//! The shared pipeline (what the CLI and the page call) on simulated logs.

use magcomp::pipeline::{self, FitRequest, IgrfRequest, SimulateRequest};
use magcomp::reference::{ReferenceChoice, ReferenceSpec};
use magcomp::ErrorKind;

#[test]
fn a_log_simulated_with_igrf_at_a_site_fits_with_the_same_site_and_time() {
    let site = IgrfRequest {
        lat_deg: 63.4,
        lon_deg: 10.4,
        height_m: 120.0,
        time: "2026-05-01T12:00Z".into(),
    };
    let field = pipeline::igrf(&site).unwrap();
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(2000),
        reference_enu_nt: Some(field.enu_nt),
        reference_columns: Some(false),
        mag_noise_nt: Some(0.0),
        attitude_noise_deg: Some(0.0),
        ..SimulateRequest::default()
    })
    .unwrap();
    let req = FitRequest {
        reference: ReferenceSpec {
            choice: ReferenceChoice::IgrfSite {
                lat_deg: 63.4,
                lon_deg: 10.4,
                height_m: 120.0,
                time: "2026-05-01T12:00Z".into(),
            },
            total_field_nt: None,
        },
        ..FitRequest::default()
    };
    let out = pipeline::fit_bytes(sim.csv.as_bytes(), &sim.file_name, &req).unwrap();
    for i in 0..3 {
        for j in 0..3 {
            // Noise-free: only the CSV's shortest round-trip decimal text (~1e-16) separates them.
            assert!((out.report.a_sm[i][j] - sim.truth.a_sm[i][j]).abs() < 1e-10);
        }
        assert!((out.report.h_p[i] - sim.truth.h_p[i]).abs() < 1e-6);
    }
    assert_eq!(out.report.reference["kind"], "igrf_site");
    assert_eq!(out.report.reference["model"], "IGRF-14");
}

#[test]
fn report_survives_json_and_apply_reproduces_the_metrics() {
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(1500),
        seed: Some(11),
        ..SimulateRequest::default()
    })
    .unwrap();
    let out =
        pipeline::fit_bytes(sim.csv.as_bytes(), &sim.file_name, &FitRequest::default()).unwrap();
    let json = serde_json::to_string(&out.report).unwrap();
    let back: magcomp::report::Report = serde_json::from_str(&json).unwrap();
    assert_eq!(back.a_sm, out.report.a_sm);
    let applied = pipeline::apply_bytes(
        sim.csv.as_bytes(),
        &sim.file_name,
        &json,
        &FitRequest::default(),
    )
    .unwrap();
    let m = applied.metrics.unwrap();
    // The same model on the same samples and reference gives the same scores, to rounding.
    assert!((m.after.vector_rms - out.report.metrics.after.vector_rms).abs() < 1e-9);
    assert_eq!(applied.csv.lines().count(), 1501);
    // 1500 samples fit in the default 1500 buckets, so the series are the samples themselves.
    assert!(!out.series.decimated);
    assert_eq!(out.series.time_s.len(), 1500);
    assert_eq!(out.series.histogram.x.iter().sum::<u32>() as usize, 1500);
    // With 100 buckets they are decimated to two points per bucket.
    let req = FitRequest {
        plot_buckets: Some(100),
        inputs: Vec::new(),
        ..FitRequest::default()
    };
    let small = pipeline::fit_bytes(sim.csv.as_bytes(), &sim.file_name, &req).unwrap();
    assert!(small.series.decimated);
    assert_eq!(small.series.time_s.len(), 200);
}

#[test]
fn preview_ignores_the_window_and_progress_reports_stages() {
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(5000),
        ..SimulateRequest::default()
    })
    .unwrap();
    let mut read = magcomp::log::ReadOptions::default();
    read.window_s = Some([1.0, 2.0]);
    let preview = pipeline::preview(sim.csv.as_bytes(), &sim.file_name, &read, 200)
        .unwrap()
        .value;
    assert_eq!(preview.samples, 5000);
    assert!(preview.decimated && preview.time_s.len() == 400);
    let mut stages = Vec::new();
    let req = FitRequest {
        read,
        ..FitRequest::default()
    };
    let out =
        pipeline::fit_bytes_with_progress(sim.csv.as_bytes(), &sim.file_name, &req, &mut |s, f| {
            stages.push((s.to_string(), f))
        })
        .unwrap();
    // The window keeps samples with 1.0 ≤ t ≤ 2.0 s at 100 Hz.
    let r = &out.report;
    assert_eq!(
        r.samples_used + r.robust.rejected_samples,
        101,
        "chosen {:?}, rejected {}",
        r.model.kind,
        r.robust.rejected_samples
    );
    assert_eq!(stages.first().unwrap().0, "reading");
    assert_eq!(stages.last().unwrap(), &("done".to_string(), 1.0));
}

#[test]
fn bad_requests_are_errors_with_reasons() {
    let e = pipeline::simulate(&SimulateRequest {
        trajectory: Some("circle".into()),
        ..SimulateRequest::default()
    })
    .unwrap_err();
    assert!(e.message.contains("unknown trajectory 'circle'"));
    let e = pipeline::fit_bytes(b"", "empty.csv", &FitRequest::default()).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Format, "{}", e.message);
    assert_eq!(
        e.message,
        "the file has no data lines (it is empty, or every line is blank or a comment)"
    );
    let e = pipeline::apply_bytes(b"a,b\n1,2\n", "x.csv", "not json", &FitRequest::default())
        .unwrap_err();
    assert!(e.message.contains("not a magcomp report"));
}

#[test]
fn apply_keeps_the_readers_header_and_separator() {
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(300),
        ..SimulateRequest::default()
    })
    .unwrap();
    let fitted =
        pipeline::fit_bytes(sim.csv.as_bytes(), &sim.file_name, &FitRequest::default()).unwrap();
    let model = serde_json::to_string(&fitted.report).unwrap();
    // The same log as semicolon-separated text behind a comment line.
    let text = format!(
        "% exported by a survey logger\n{}",
        sim.csv.replace(',', ";")
    );
    let out = pipeline::apply_bytes(
        text.as_bytes(),
        "survey.txt",
        &model,
        &FitRequest::default(),
    )
    .unwrap();
    let mut lines = out.csv.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("time_s;mag_x_nt;"), "{header}");
    assert!(header.ends_with(";comp_f_nt"), "{header}");
    let first = lines.next().unwrap();
    assert_eq!(
        first.matches(';').count(),
        header.matches(';').count(),
        "{first}"
    );
    assert!(!first.contains(','), "{first}");
    assert_eq!(out.csv.lines().count(), 301);
}

#[test]
fn the_report_codes_every_warning_beside_its_text() {
    // A 30° misalignment (a fault: the orientation is probably wrong) and one damaged row (a
    // caution from the reader, located at its line).
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(1500),
        seed: Some(5),
        misalignment_deg: Some([30.0, 0.0, 0.0]),
        ..SimulateRequest::default()
    })
    .unwrap();
    let mut lines: Vec<String> = sim.csv.lines().map(str::to_string).collect();
    let (first, rest) = lines[10].split_once(',').unwrap();
    lines[10] = format!("{first},abc{}", &rest[rest.find(',').unwrap()..]);
    let csv = lines.join("\n");
    let out = pipeline::fit_bytes(csv.as_bytes(), &sim.file_name, &FitRequest::default()).unwrap();
    let r = &out.report;
    assert_eq!(r.diagnostics.len(), r.warnings.len(), "{:?}", r.warnings);
    for (d, text) in r.diagnostics.iter().zip(&r.warnings) {
        let located = match &d.location {
            Some(l) => format!("{l}: {}", d.message),
            None => d.message.clone(),
        };
        assert_eq!(&located, text);
        assert!(
            ["info", "caution", "fault"].contains(&d.kind.as_str()),
            "{d:?}"
        );
        assert!(
            !d.code.is_empty() && d.code.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
            "{d:?}"
        );
    }
    let find = |code: &str| r.diagnostics.iter().find(|d| d.code == code);
    let dropped = find("rows_dropped").unwrap_or_else(|| panic!("{:?}", r.diagnostics));
    assert_eq!(dropped.kind, "caution");
    assert_eq!(dropped.values["dropped"], 1);
    assert!(
        dropped.location.as_deref().unwrap().starts_with("line 11,"),
        "{dropped:?}"
    );
    let tilted = find("misalignment_large").unwrap_or_else(|| panic!("{:?}", r.diagnostics));
    assert_eq!(tilted.kind, "fault");
    // The fitted misalignment is the simulated one to well within a degree (5 nT noise).
    let deg = tilted.values["misalignment_deg"].as_f64().unwrap();
    assert!((deg - 30.0).abs() < 1.0, "{deg}");
    // The JSON round trip keeps them.
    let back: magcomp::report::Report =
        serde_json::from_str(&serde_json::to_string(r).unwrap()).unwrap();
    assert_eq!(back.diagnostics, r.diagnostics);
}

mod common;

/// A binary log has no columns of its own: its compensated CSV carries the log's time, UTC,
/// position, reference field and regressors. The reference written is IGRF-14 at the row's own
/// position and time, evaluated here through `pipeline::igrf` from the written columns; 2 nT
/// covers the decimal year taken from Unix seconds with a mean year (under a day off, about
/// 0.3 nT of secular change) and the six digits of a printed latitude.
#[test]
fn apply_to_a_binary_log_writes_its_time_position_reference_and_regressors() {
    let name = "flights/px4_190_fmuv3_esc_status.ulg";
    let Some(bytes) = common::shared_file(name) else {
        return;
    };
    let fitted = pipeline::fit_bytes(&bytes, name, &FitRequest::default()).unwrap();
    let model = serde_json::to_string(&fitted.report).unwrap();
    let out = pipeline::apply_bytes(&bytes, name, &model, &FitRequest::default()).unwrap();
    let mut lines = out.csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
    };
    let report = serde_json::to_value(&fitted.report).unwrap();
    let regressors = report["inputs"][0]["regressors"].as_array().unwrap();
    assert!(
        !regressors.is_empty(),
        "the log's regressors: {regressors:?}"
    );
    for r in regressors {
        column(r.as_str().unwrap());
    }
    let [utc, lat, lon, height, n, e, d] = [
        "utc_unix_s",
        "lat_deg",
        "lon_deg",
        "height_m",
        "ref_n_nt",
        "ref_e_nt",
        "ref_d_nt",
    ]
    .map(column);
    let rows: Vec<Vec<f64>> = lines
        .map(|line| {
            line.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    assert!(rows.len() > 100 && rows.iter().all(|r| r.len() == header.len()));
    for row in rows.iter().step_by(rows.len() / 7) {
        let year = 1970.0 + row[utc] / (365.2425 * 86_400.0);
        let want = pipeline::igrf(&IgrfRequest {
            lat_deg: row[lat],
            lon_deg: row[lon],
            height_m: row[height],
            time: format!("{year}"),
        })
        .unwrap()
        .ned_nt;
        for (got, want) in [row[n], row[e], row[d]].iter().zip(want) {
            assert!(
                (got - want).abs() < 2.0,
                "reference {got} nT against IGRF {want} nT at {row:?}"
            );
        }
    }
}

/// The preview of a real flight carries the height and the throttle beside the field, to find
/// take-off and landing in; it ignores the chosen ranges like the window. The flight climbs more
/// than 2 m and its throttle moves (both are facts of the log, read here from the fit's inputs).
#[test]
fn the_preview_of_a_flight_has_its_height_and_throttle_and_ignores_the_ranges() {
    let name = "flights/px4_190_fmuv3_esc_status.ulg";
    let Some(bytes) = common::shared_file(name) else {
        return;
    };
    let mut read = magcomp::log::ReadOptions::default();
    read.ranges_s = vec![magcomp::log::TimeRange {
        start_s: 0.0,
        end_s: 0.0,
        include: true,
    }];
    let preview = pipeline::preview(&bytes, name, &read, 500).unwrap().value;
    let all = pipeline::preview(&bytes, name, &Default::default(), 500)
        .unwrap()
        .value;
    assert_eq!(preview.samples, all.samples);
    let height = preview.height_m.as_ref().expect("no height in the preview");
    let span = |v: &[f64]| {
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    assert_eq!(height.len(), preview.time_s.len());
    assert!(
        span(height) > 2.0,
        "the flight's height spans {} m",
        span(height)
    );
    let activity = preview
        .activity
        .as_ref()
        .expect("no throttle in the preview");
    assert_eq!(activity.name, "throttle");
    assert!(
        span(&activity.values) > 0.1,
        "the throttle spans {}",
        span(&activity.values)
    );
}
