//! An expect test of the report's key layout (`magcomp-report/2`): every key path of the report of
//! a simulated fit, with its JSON type, against `crate/tests/data/report-2.keys`. Fields are only
//! ever added to the schema: a key that disappears or changes type fails here, and so does a new
//! one until it is added to the file, so that every change of the layout is a reviewed line.
//! `UPDATE_EXPECT=1 cargo test --test report_layout` rewrites the file with the layout of today.
//! Diagnostics' `values` (the numbers each message cites) are data and are not descended into.

use std::collections::BTreeSet;

use magcomp::pipeline::{self, FitRequest, SimulateRequest};
use serde_json::Value;

/// `path: type` for every key under `value`; array elements share the path `name[]`.
fn layout(path: &str, value: &Value, out: &mut BTreeSet<String>) {
    let kind = match value {
        Value::Null => "null",
        Value::Bool(_) => "bool",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    };
    if !path.is_empty() {
        out.insert(format!("{path}: {kind}"));
    }
    match value {
        Value::Array(items) => {
            for item in items {
                layout(&format!("{path}[]"), item, out);
            }
        }
        Value::Object(map) => {
            for (key, item) in map {
                // A diagnostic's `values` are the numbers its message cites, by name: data, not
                // layout.
                if key == "values" {
                    out.insert(format!("{path}.values: object"));
                    continue;
                }
                let child = if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                layout(&child, item, out);
            }
        }
        _ => {}
    }
}

#[test]
fn the_report_keeps_its_key_layout() {
    // The demo's kind of flight: a lag, battery current, spikes and a crash, so that the lag,
    // regressor, excluded-segment and warning parts of the report are all present.
    let sim = pipeline::simulate(&SimulateRequest {
        trajectory: Some("yaw_tilt".into()),
        tilt_deg: Some(20.0),
        rate_hz: Some(10.0),
        samples: Some(3000),
        seed: Some(3),
        time_lag_s: Some(0.04),
        current_k_nt_per_a: Some([25.0, -15.0, 40.0]),
        spike_fraction: Some(0.01),
        spike_nt: Some(3000.0),
        ..SimulateRequest::default()
    })
    .unwrap();
    let outcome =
        pipeline::fit_bytes(sim.csv.as_bytes(), "demo.csv", &FitRequest::default()).unwrap();
    let report = serde_json::to_value(&outcome.report).unwrap();
    let mut keys = BTreeSet::new();
    layout("", &report, &mut keys);
    let got: String = keys.iter().map(|line| format!("{line}\n")).collect();
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/report-2.keys");
    if std::env::var("UPDATE_EXPECT").is_ok_and(|v| v == "1") {
        std::fs::write(&file, &got).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&file).unwrap_or_default();
    let want: BTreeSet<&str> = want.lines().collect();
    let got: BTreeSet<&str> = got.lines().collect();
    let gone: Vec<&&str> = want.difference(&got).collect();
    let new: Vec<&&str> = got.difference(&want).collect();
    assert!(
        gone.is_empty() && new.is_empty(),
        "the report's layout differs from {}:\n  gone or changed: {gone:?}\n  new: {new:?}\n\
         (a key that went is a break of magcomp-report/2; a new one is added with UPDATE_EXPECT=1)",
        file.display()
    );
}
