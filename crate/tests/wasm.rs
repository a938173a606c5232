//! The JavaScript bindings (`magcomp::wasm`), run under Node by
//! `wasm-pack test --node --release -- --test wasm`.
//!
//! Requests are built the way the page builds them, as JS objects from JSON text, and results
//! are read back as JSON values. The checks are about the boundary: every operation answers with
//! the pipeline's result, unchanged; options are read with their defaults; and every refusal
//! arrives as a JS `Error` whose message is the crate's message, with the error kind attached.
//! The numerical accuracy of the fit is tested natively; here a simulated fit only has to land
//! near the truth (1e-3 relative, far above its noise-induced error of about 1e-5).
#![cfg(target_arch = "wasm32")]

use js_sys::{Error as JsError, Reflect, JSON};
use magcomp::pipeline;
use magcomp::wasm;
use serde_json::Value;
use wasm_bindgen::{JsCast, JsValue};
use wasm_bindgen_test::wasm_bindgen_test;

fn js(json: &str) -> JsValue {
    JSON::parse(json).expect("test JSON parses")
}

fn value(js: JsValue) -> Value {
    serde_wasm_bindgen::from_value(js).expect("result converts to JSON")
}

/// The message and `kind` of a JS Error, failing the test for anything else.
fn error_of(result: Result<JsValue, JsValue>) -> (String, String) {
    let error = result.expect_err("the call should fail");
    assert!(
        error.is_instance_of::<JsError>(),
        "not a JS Error: {error:?}"
    );
    let error: JsError = error.dyn_into().unwrap();
    let kind = Reflect::get(&error, &JsValue::from_str("kind"))
        .unwrap()
        .as_string()
        .unwrap_or_default();
    (String::from(error.message()), kind)
}

fn simulated(request: &str) -> (Value, Vec<u8>) {
    let sim = value(wasm::simulate(js(request)).expect("simulate succeeds"));
    let csv = sim["csv"].as_str().unwrap().as_bytes().to_vec();
    (sim, csv)
}

fn close(a: &Value, b: &Value, tolerance: f64) -> bool {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q, tolerance))
        }
        (Value::Number(p), Value::Number(q)) => {
            let (p, q) = (p.as_f64().unwrap(), q.as_f64().unwrap());
            (p - q).abs() <= tolerance * q.abs().max(1.0)
        }
        _ => false,
    }
}

#[wasm_bindgen_test]
fn simulate_matches_the_pipeline_and_accepts_empty_options() {
    let (sim, csv) = simulated("{}");
    let native = pipeline::simulate(&Default::default()).unwrap();
    assert_eq!(
        csv,
        native.csv.as_bytes(),
        "the CSV crosses the boundary unchanged"
    );
    assert_eq!(sim["file_name"], native.file_name);
    assert_eq!(
        sim["truth"]["a_sm"],
        serde_json::to_value(native.truth.a_sm).unwrap()
    );
    // `undefined` means the same as `{}`.
    let again = value(wasm::simulate(JsValue::UNDEFINED).unwrap());
    assert_eq!(again["csv"], sim["csv"]);
}

#[wasm_bindgen_test]
fn fit_returns_the_report_series_and_the_cli_report_text() {
    let (sim, csv) = simulated(r#"{"samples": 600, "seed": 7}"#);
    let outcome = value(wasm::fit(&csv, "sim.csv", js("{}"), None).expect("fit succeeds"));
    let report = &outcome["report"];
    assert!(
        close(&report["a_sm"], &sim["truth"]["a_sm"], 1e-3),
        "a_sm {} vs {}",
        report["a_sm"],
        sim["truth"]["a_sm"]
    );
    assert!(
        close(&report["h_p"], &sim["truth"]["h_p"], 1e-3),
        "h_p {} vs {}",
        report["h_p"],
        sim["truth"]["h_p"]
    );
    assert_eq!(report["samples_used"], 600);
    for key in [
        "std_errors",
        "residual_rms_nt",
        "condition_number",
        "excitation",
        "warnings",
        "decomposition",
        "baseline",
        "metrics",
        "reference",
        "input",
    ] {
        assert!(report.get(key).is_some(), "report has {key}");
    }
    assert!(outcome["series"]["time_s"]
        .as_array()
        .is_some_and(|t| !t.is_empty()));
    assert!(outcome["warnings"].is_array());

    // `report_json` is the CLI's `--out` text: the same as serde_json writes for the native fit.
    let native = pipeline::fit_bytes(&csv, "sim.csv", &Default::default()).unwrap();
    let text = outcome["report_json"].as_str().unwrap();
    assert_eq!(text, serde_json::to_string_pretty(&native.report).unwrap());
    let parsed: Value = serde_json::from_str(text).unwrap();
    assert_eq!(
        &parsed["a_sm"], &report["a_sm"],
        "the object and the text carry the same numbers"
    );
}

#[wasm_bindgen_test]
fn fit_reads_its_options() {
    let (_, csv) = simulated(r#"{"samples": 400, "seed": 3}"#);
    let windowed = value(
        wasm::fit(
            &csv,
            "sim.csv",
            js(r#"{"read": {"window_s": [0.0, 1.995]}, "plot_buckets": 50}"#),
            None,
        )
        .unwrap(),
    );
    assert_eq!(
        windowed["report"]["samples_used"], 200,
        "the window keeps 2 s of 100 Hz samples"
    );
    let truth =
        js(r#"{"reference": {"kind": "constant_enu", "enu_nt": [-2135.5, 35186.7, -33265.9]}}"#);
    let constant = value(wasm::fit(&csv, "sim.csv", truth, None).unwrap());
    assert_eq!(constant["report"]["reference"]["kind"], "constant_enu");
}

#[wasm_bindgen_test]
fn fit_reports_progress_and_preview_covers_the_whole_log() {
    let (_, csv) = simulated(r#"{"samples": 3000, "seed": 9}"#);
    let stages = js_sys::Array::new();
    let record = js_sys::Function::new_with_args("stage, fraction", "this.push([stage, fraction])");
    let record: js_sys::Function = record.bind0(&stages);
    wasm::fit(&csv, "sim.csv", js("{}"), Some(record)).expect("fit succeeds");
    let seen: Value = serde_wasm_bindgen::from_value(stages.into()).unwrap();
    let mut names: Vec<&str> = seen
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s[0].as_str().unwrap())
        .collect();
    // The fit reports `fitting` once per candidate; the stages come in this order.
    names.dedup();
    assert_eq!(names, ["reading", "reference", "fitting", "done"]);
    let last = seen.as_array().unwrap().last().unwrap();
    assert_eq!(last[0], "done");
    assert_eq!(last[1], 1.0);

    // A progress callback that throws does not break the fit.
    let throwing = js_sys::Function::new_with_args("", "throw new Error('ignored')");
    assert!(wasm::fit(&csv, "sim.csv", js("{}"), Some(throwing)).is_ok());

    let result = value(
        wasm::preview(&csv, "sim.csv", js(r#"{"window_s": [0, 1]}"#), Some(100))
            .expect("preview succeeds"),
    );
    let preview = &result["preview"];
    assert_eq!(preview["samples"], 3000, "the preview ignores the window");
    assert_eq!(preview["decimated"], true);
    assert_eq!(preview["time_s"].as_array().unwrap().len(), 200);
    assert_eq!(preview["mag_body_nt"].as_array().unwrap().len(), 3);
}

/// Runs `f` with the host's `performance` replaced by one whose `now()` returns `times_ms` in
/// turn (then the last one again), and puts the host's back.
#[cfg(feature = "bench")]
fn with_clock<T>(times_ms: &[f64], f: impl FnOnce() -> T) -> T {
    let global = js_sys::global();
    let key = JsValue::from_str("performance");
    let host = Reflect::get(&global, &key).unwrap();
    let times = js_sys::Array::new();
    for &t in times_ms {
        times.push(&JsValue::from_f64(t));
    }
    let clock = js_sys::Function::new_with_args(
        "times",
        "let i = 0; return { now: () => times[Math.min(i++, times.length - 1)] };",
    )
    .call1(&JsValue::NULL, &times)
    .unwrap();
    assert!(
        Reflect::set(&global, &key, &clock).unwrap(),
        "the host's performance cannot be replaced"
    );
    let out = f();
    Reflect::set(&global, &key, &host).unwrap();
    out
}

#[cfg(feature = "bench")]
#[wasm_bindgen_test]
fn bench_fit_reports_the_fastest_repeat_on_the_hosts_clock() {
    // Three repeats read the clock before and after each: they take 5, 3 and 4 ms by it. The
    // report is the fastest, 3 ms, and 2000 samples in 3 ms are 666 666.7 samples per second.
    let scripted = with_clock(&[0.0, 5.0, 10.0, 13.0, 20.0, 24.0], || {
        value(wasm::bench_fit(2000, 3).expect("bench runs"))
    });
    assert_eq!(scripted["samples"], 2000);
    assert_eq!(scripted["repeats"], 3);
    assert_eq!(scripted["best_ms"].as_f64(), Some(3.0), "{scripted}");
    let rate = scripted["samples_per_s"].as_f64().unwrap();
    assert!((rate - 2000.0 / 0.003).abs() < 1e-6, "samples_per_s {rate}");
    // On the host's own clock (`performance.now()`, sub-microsecond under Node) a fit of 2000
    // samples takes a measurable, finite time; a missing or frozen clock gives 0.
    let real = value(wasm::bench_fit(2000, 1).expect("bench runs"));
    let real_ms = real["best_ms"].as_f64().unwrap();
    assert!(real_ms > 0.0 && real_ms.is_finite(), "best_ms {real_ms}");
    // Too few samples to fit is the crate's error, not a time.
    let (message, kind) = error_of(wasm::bench_fit(3, 1));
    assert_eq!(kind, "too_few_samples", "{message}");
}

#[wasm_bindgen_test]
fn apply_adds_the_compensated_columns() {
    let (_, csv) = simulated(r#"{"samples": 300, "seed": 5}"#);
    let fit = value(wasm::fit(&csv, "sim.csv", js("{}"), None).unwrap());
    let model = fit["report_json"].as_str().unwrap();
    let applied = value(wasm::apply(&csv, "sim.csv", model, js("{}")).expect("apply succeeds"));
    let text = applied["csv"].as_str().unwrap();
    let header = text.lines().next().unwrap();
    for column in pipeline::COMPENSATED_COLUMNS {
        assert!(header.contains(column), "{column} in {header}");
    }
    assert_eq!(text.lines().count(), 301);
    assert_eq!(applied["file_name"], "sim-compensated.csv");
    let after = applied["metrics"]["after"]["vector_rms"].as_f64().unwrap();
    let before = applied["metrics"]["before"]["vector_rms"].as_f64().unwrap();
    assert!(
        after < before / 50.0,
        "after {after} nT, before {before} nT"
    );
}

#[wasm_bindgen_test]
fn inspect_describes_the_columns_and_the_guess() {
    let (_, csv) = simulated(r#"{"samples": 200}"#);
    let result = value(wasm::inspect(&csv, "sim.csv", JsValue::NULL).expect("inspect succeeds"));
    let inspection = &result["inspection"];
    assert_eq!(inspection["format"], "delimited");
    assert_eq!(inspection["log"]["samples"], 200);
    let roles: Vec<&str> = inspection["layout"]["mapping"]["assignments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["role"].as_str().unwrap())
        .collect();
    for role in ["time", "mag_x", "mag_y", "mag_z", "alpha", "beta", "gamma"] {
        assert!(roles.contains(&role), "{role} guessed in {roles:?}");
    }
    assert!(result["warnings"].is_array());
    // An override is honoured: unmapping the magnetometer leaves nothing to fit.
    let unmapped =
        value(wasm::inspect(&csv, "sim.csv", js(r#"{"columns": {"mag_x": "none"}}"#)).unwrap());
    assert!(unmapped["inspection"]["log"].is_null());
    assert!(unmapped["inspection"]["log_error"].is_string());
}

#[wasm_bindgen_test]
fn igrf_evaluates_the_model() {
    // The domain brief's §4 values for Changsha (28.2° N, 112.9° E, 50 m), ENU, nT, printed to
    // 0.1 nT: the tolerance is that rounding plus the implementation's 0.02 nT agreement with the
    // official test vectors.
    for (time, enu_nt, f_nt) in [
        ("2015.0", [-2135.5, 35186.7, -33265.9], Some(48469.4)),
        ("2025.0", [-2515.9, 35088.5, -34021.3], None),
    ] {
        let request =
            format!(r#"{{"lat_deg": 28.2, "lon_deg": 112.9, "height_m": 50, "time": "{time}"}}"#);
        let result = value(wasm::igrf(js(&request)).expect("igrf succeeds"));
        assert_eq!(result["model"], "IGRF-14");
        let got: Vec<f64> = result["enu_nt"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        for (axis, (g, want)) in got.iter().zip(enu_nt).enumerate() {
            assert!(
                (g - want).abs() < 0.07,
                "{time} ENU[{axis}]: {g} nT, brief {want} nT"
            );
        }
        let ned: Vec<f64> = result["ned_nt"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(
            ned,
            [got[1], got[0], -got[2]],
            "{time}: NED is ENU reordered"
        );
        let f = result["f_nt"].as_f64().unwrap();
        let norm = got.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((f - norm).abs() < 1e-6, "{time}: F {f} vs |B| {norm}");
        if let Some(f_nt) = f_nt {
            assert!((f - f_nt).abs() < 0.07, "{time}: F {f} nT, brief {f_nt} nT");
        }
    }
}

#[wasm_bindgen_test]
fn errors_arrive_as_js_errors_with_the_crate_message() {
    // A file that is not a log.
    let garbage = b"this is not a log\nat all\n";
    let native = pipeline::fit_bytes(garbage, "notes.txt", &Default::default()).unwrap_err();
    let (message, kind) = error_of(wasm::fit(garbage, "notes.txt", js("{}"), None));
    assert_eq!(message, native.message);
    assert_eq!(
        kind,
        serde_json::to_value(native.kind).unwrap().as_str().unwrap()
    );

    // The full model forced on yaw-only motion is refused for lack of excitation, with the
    // crate's explanation (unforced, the page gets the offsets the motion determines).
    let (_, yaw) = simulated(r#"{"trajectory": "yaw_only", "samples": 400}"#);
    let forced = r#"{"fit": {"model": "full"}}"#;
    let request: pipeline::FitRequest = serde_json::from_str(forced).unwrap();
    let native = pipeline::fit_bytes(&yaw, "yaw.csv", &request).unwrap_err();
    let (message, kind) = error_of(wasm::fit(&yaw, "yaw.csv", js(forced), None));
    assert_eq!(message, native.message);
    assert_eq!(kind, "insufficient_excitation");

    // Options of the wrong shape, and values the pipeline rejects.
    let (message, kind) = error_of(wasm::simulate(js(r#"{"samples": "many"}"#)));
    assert!(
        message.starts_with("the simulation options are not valid"),
        "{message}"
    );
    assert_eq!(kind, "invalid_input");
    let (message, _) = error_of(wasm::simulate(js(r#"{"trajectory": "loop"}"#)));
    assert_eq!(
        message,
        pipeline::simulate(&pipeline::SimulateRequest {
            trajectory: Some("loop".into()),
            ..Default::default()
        })
        .unwrap_err()
        .message
    );
    let (message, _) = error_of(wasm::apply(b"time_s\n", "x.csv", "{}", JsValue::UNDEFINED));
    assert!(message.contains("not a magcomp report"), "{message}");
    let (_, kind) = error_of(wasm::igrf(js(
        r#"{"lat_deg": 95, "lon_deg": 0, "time": "2020"}"#,
    )));
    assert_eq!(kind, "invalid_input");
    let (message, _) = error_of(wasm::igrf(JsValue::UNDEFINED));
    assert!(
        message.starts_with("the IGRF options are not valid"),
        "{message}"
    );
}

#[wasm_bindgen_test]
fn export_writes_the_native_file_with_its_loss_and_rows() {
    let (_, csv) = simulated(r#"{"samples": 600, "seed": 11}"#);
    let fit = value(wasm::fit(&csv, "sim.csv", js("{}"), None).unwrap());
    let report = fit["report_json"].as_str().unwrap();
    let request = js("{}");
    let out = value(
        wasm::export_firmware(
            report,
            "ardupilot",
            None,
            Some(csv.clone()),
            Some("sim.csv".into()),
            request,
        )
        .expect("export succeeds"),
    );
    // The same file and numbers as the native call the CLI makes.
    let native = magcomp::firmware::export_bytes(
        report,
        magcomp::log::Firmware::ArduPilot,
        None,
        Some((&csv, "sim.csv")),
        &Default::default(),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(out["text"], native.value.text.as_str());
    assert_eq!(out["file_name"], native.value.file_name.as_str());
    assert!(out["text"].as_str().unwrap().contains("COMPASS_OFS_X,"));
    assert_eq!(
        out["rows"],
        serde_json::to_value(&native.value.rows).unwrap()
    );
    assert!(out["rows"]
        .as_array()
        .is_some_and(|r| r.iter().any(|row| row["kind"] == "firmware")));
    assert!(out["warnings"].is_array());
    assert!(
        out.get("loss").is_some(),
        "the loss is a field (null when exact)"
    );

    // PX4 with a chosen slot, and without the log: no rows, the file still written.
    let px4 = value(
        wasm::export_firmware(report, "px4", Some(2), None, None, JsValue::UNDEFINED).unwrap(),
    );
    let text = px4["text"].as_str().unwrap();
    assert!(text.contains("\tCAL_MAG2_XOFF\t"), "{text}");
    assert_eq!(px4["rows"].as_array().map(Vec::len), Some(0));
    assert!(px4["loss"].is_null());
}

#[wasm_bindgen_test]
fn export_refusals_arrive_with_their_kind() {
    let (message, kind) = error_of(wasm::export_firmware(
        r#"{"a_sm": [[1,0,0],[0,1,0],[0,0,1]], "h_p": [0,0,0]}"#,
        "betaflight",
        None,
        None,
        None,
        JsValue::UNDEFINED,
    ));
    assert_eq!(kind, "invalid_input");
    assert!(message.contains("ardupilot or px4"), "{message}");
    let (message, _) = error_of(wasm::export_firmware(
        r#"{"a_sm": [[1,0,0],[0,1,0],[0,0,1]], "h_p": [0,0,0]}"#,
        "ardupilot",
        Some(0),
        None,
        None,
        JsValue::UNDEFINED,
    ));
    assert!(message.contains("1 to 3"), "{message}");
}

/// A `FileBytes` holding `bytes`, written the way the worker writes a file: through its pointer
/// into wasm memory.
fn file_bytes(bytes: &[u8], name: &str) -> wasm::FileBytes {
    let mut file = wasm::FileBytes::new(bytes.len(), name.to_string()).unwrap();
    file.grow_to(bytes.len()).unwrap();
    // SAFETY: `ptr()` points at `len()` bytes owned by `file`, which nothing else reads or
    // writes while this copy runs (the page's worker writes them the same way from JavaScript).
    unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), file.ptr() as *mut u8, bytes.len()) };
    file
}

#[wasm_bindgen_test]
fn a_file_grows_in_place_up_to_the_size_it_was_opened_with() {
    let mut file = wasm::FileBytes::new(100, "grow.csv".to_string()).unwrap();
    assert_eq!(file.len(), 0);
    let ptr = file.ptr();
    file.grow_to(40).unwrap();
    file.grow_to(10).unwrap();
    assert_eq!(file.len(), 40, "a file never shrinks");
    file.grow_to(100).unwrap();
    assert_eq!(
        (file.len(), file.ptr()),
        (100, ptr),
        "the bytes do not move"
    );
    let (message, kind) = error_of(file.grow_to(101).map(|()| JsValue::UNDEFINED));
    assert_eq!(kind, "invalid_input");
    assert!(
        message.contains("grow.csv") && message.contains("open it again"),
        "{message}"
    );
}

#[wasm_bindgen_test]
fn a_log_parsed_while_it_arrives_fits_like_the_whole_file() {
    let (_, csv) = simulated(r#"{"samples": 3000, "seed": 5}"#);
    let file = file_bytes(&csv, "sim.csv");
    let whole = value(wasm::fit_file(&file, js("{}"), None).expect("fit succeeds"));
    let pushed = |step: usize, describe: Option<bool>| {
        let mut stream = wasm::LogStream::new(csv.len(), "sim.csv".into(), js("{}")).unwrap();
        for chunk in csv.chunks(step) {
            assert!(stream.push(chunk).unwrap(), "delimited text");
        }
        wasm::fit_stream(stream, None, describe)
    };
    // Chunks shorter than a line, chunks that cut lines anywhere, and one chunk of the file.
    for step in [100, 7_000, 50_000, csv.len()] {
        let streamed = value(pushed(step, None).expect("fit succeeds"));
        assert_eq!(
            streamed["report_json"], whole["report_json"],
            "steps of {step}"
        );
        assert_eq!(streamed["series"], whole["series"], "steps of {step}");
        assert!(
            streamed.get("described").is_none(),
            "described only when asked"
        );
    }
    // Asked to, it describes the file as `inspect_file` does, from the rows it read.
    let streamed = value(pushed(7_000, Some(true)).unwrap());
    let inspected = value(wasm::inspect_file(&file, js("{}")).unwrap());
    assert_eq!(streamed["described"], inspected);
    assert_eq!(streamed["report_json"], whole["report_json"]);
    // A refusal arrives as from `fit_file`.
    let bad_csv = b"time_s,a,b\n1,2,3\n";
    let bad = file_bytes(bad_csv, "bad.csv");
    let mut stream = wasm::LogStream::new(bad_csv.len(), "bad.csv".into(), js("{}")).unwrap();
    stream.push(bad_csv).unwrap();
    assert_eq!(
        error_of(wasm::fit_stream(stream, None, Some(true))),
        error_of(wasm::fit_file(&bad, js("{}"), None))
    );
    // A file that changed size while it was read, and a binary log, are refused.
    let mut stream = wasm::LogStream::new(csv.len() + 1, "sim.csv".into(), js("{}")).unwrap();
    stream.push(&csv).unwrap();
    let (message, kind) = error_of(wasm::fit_stream(stream, None, None));
    assert!(
        message.contains("open it again") && kind == "invalid_input",
        "{message}"
    );
    let mut ulog = b"ULog\x01\x12\x35".to_vec();
    ulog.extend_from_slice(&[1, 0, 0, 0, 0, 0, 0, 0]);
    let mut stream = wasm::LogStream::new(ulog.len(), "x.ulg".into(), js("{}")).unwrap();
    assert!(!stream.push(&ulog).unwrap(), "a ULog is not delimited text");
    assert!(error_of(wasm::fit_stream(stream, None, None))
        .0
        .contains("not delimited"));
}

#[wasm_bindgen_test]
fn a_log_parsed_in_pieces_by_a_helper_fits_like_the_whole_file() {
    let (_, csv) = simulated(r#"{"samples": 3000, "seed": 5}"#);
    let file = file_bytes(&csv, "sim.csv");
    let whole = value(wasm::fit_file(&file, js("{}"), None).expect("fit succeeds"));
    let mut stream = wasm::LogStream::new(csv.len(), "sim.csv".into(), js("{}")).unwrap();
    assert!(stream.push(&csv[..60_000]).unwrap(), "delimited text");
    let start = stream
        .start_bytes()
        .expect("the first chunk fixes the layout");
    let helper = wasm::PieceParser::new("sim.csv".into(), js("{}"), &csv[..start]).unwrap();
    // As the worker does: each chunk pushed up to its first line end, its whole lines parsed
    // by the helper or by the stream itself into a piece, and its cut last line pushed.
    for (k, chunk) in csv[60_000..].chunks(40_000).enumerate() {
        let head = chunk.iter().position(|&b| b == b'\n').unwrap() + 1;
        let tail = chunk.iter().rposition(|&b| b == b'\n').unwrap() + 1;
        stream.push(&chunk[..head]).unwrap();
        if k % 2 == 0 {
            let encoded = helper.parse(&chunk[head..tail]).unwrap();
            stream.append_encoded(&encoded).unwrap();
        } else {
            let piece = stream.parse_piece(&chunk[head..tail]).unwrap();
            stream.append_piece(piece).unwrap();
        }
        stream.push(&chunk[tail..]).unwrap();
    }
    let pieced = value(wasm::fit_stream(stream, None, None).expect("fit succeeds"));
    assert_eq!(pieced["report_json"], whole["report_json"]);
    assert_eq!(pieced["series"], whole["series"]);
    // A helper given other first bytes than the stream's, and damaged bytes, are refused.
    let (message, _) = error_of(
        wasm::PieceParser::new("sim.csv".into(), js("{}"), &csv[..start - 1])
            .map(|_| JsValue::NULL),
    );
    assert!(message.contains("start_bytes"), "{message}");
    let mut stream = wasm::LogStream::new(csv.len(), "sim.csv".into(), js("{}")).unwrap();
    stream.push(&csv[..start]).unwrap();
    let (message, kind) = error_of(stream.append_encoded(b"MCP1").map(|_| JsValue::NULL));
    assert!(
        message.contains("could not be read") && kind == "invalid_input",
        "{message}"
    );
}

/// The simulated survey box (seed 26) as Geosoft XYZ, as `magcomp simulate --trajectory survey`
/// writes it.
fn survey_box() -> Vec<u8> {
    use magcomp::simulate_survey::{simulate_survey, SurveyFormat, SurveyScenario};
    let sim = simulate_survey(&SurveyScenario {
        seed: 26,
        ..SurveyScenario::default()
    });
    sim.to_text(SurveyFormat::GeosoftXyz).into_bytes()
}

/// The page's survey request: two sensors on the box line, 16 terms, the simulation's main field
/// as the reference (the simulated file has no UTC for IGRF).
const SURVEY_REQUEST: &str = r#"{"reference": {"kind": "constant_ned", "ned_nt": [17600, -3900, 51300]},
    "survey": {"scalars": ["mag_4_uc", "mag_5_uc"], "lines": [1001.01], "terms": "16"}}"#;

#[wasm_bindgen_test]
fn a_survey_fit_is_the_fit_call_with_a_survey_request_and_gives_the_cli_report() {
    let xyz = survey_box();
    let stages = js_sys::Array::new();
    let record = js_sys::Function::new_with_args("stage, fraction", "this.push([stage, fraction])");
    let record: js_sys::Function = record.bind0(&stages);
    let outcome = value(
        wasm::fit(&xyz, "box.xyz", js(SURVEY_REQUEST), Some(record)).expect("survey fit succeeds"),
    );
    // The progress callback hears every stage of the survey fit, in order, with the fraction
    // never going back: the table, the fluxgate's vector fit, each scalar's calibration.
    let seen: Value = serde_wasm_bindgen::from_value(stages.into()).unwrap();
    let seen = seen.as_array().unwrap();
    let mut names: Vec<&str> = seen.iter().map(|s| s[0].as_str().unwrap()).collect();
    names.dedup();
    assert_eq!(
        names,
        [
            "reading",
            "vector_fit:FLUXB",
            "tolles_lawson:mag_4_uc",
            "tolles_lawson:mag_5_uc",
            "done"
        ]
    );
    let fractions: Vec<f64> = seen.iter().map(|s| s[1].as_f64().unwrap()).collect();
    assert!(
        fractions.windows(2).all(|w| w[0] <= w[1]) && fractions.last() == Some(&1.0),
        "{fractions:?}"
    );
    assert!(
        fractions.iter().filter(|f| **f > 0.05 && **f < 0.8).count() > 2,
        "the vector fit's own progress is heard inside its share: {fractions:?}"
    );
    let entries = outcome["report"]["tolles_lawson"].as_array().unwrap();
    let scalars: Vec<&str> = entries
        .iter()
        .map(|e| e["scalar"].as_str().unwrap())
        .collect();
    assert_eq!(scalars, ["mag_4_uc", "mag_5_uc"]);
    assert!(
        outcome["report"]["model"]["a_sm"].is_array(),
        "the vector fit ran"
    );
    let series = outcome["series"]["tolles_lawson"].as_array().unwrap();
    assert_eq!(series.len(), 2);
    assert!(series[0]["comp_nt"]
        .as_array()
        .is_some_and(|v| !v.is_empty()));
    // The report text is the CLI's `--out` of the same fit (`report_json()` written pretty).
    let request: pipeline::FitRequest =
        serde_json::from_value(serde_json::from_str::<Value>(SURVEY_REQUEST).unwrap()).unwrap();
    let survey: pipeline::survey::SurveyRequest = serde_json::from_value(
        serde_json::from_str::<Value>(SURVEY_REQUEST).unwrap()["survey"].clone(),
    )
    .unwrap();
    let native =
        pipeline::survey::fit_survey(&xyz, "box.xyz", &request, &survey, &mut |_, _| {}).unwrap();
    let text = outcome["report_json"].as_str().unwrap();
    assert_eq!(
        text,
        serde_json::to_string_pretty(&native.report_json().unwrap()).unwrap()
    );
    assert_eq!(
        outcome["report"]["tolles_lawson"][0]["after"]["fom_nt"],
        serde_json::to_value(native.tolles_lawson()[0].after.fom_nt).unwrap()
    );

    // Applied, the report gives `magcomp apply`'s CSV and `--xyz-out` text.
    let applied =
        value(wasm::apply(&xyz, "box.xyz", text, js(SURVEY_REQUEST)).expect("apply succeeds"));
    let cli = pipeline::survey::apply_survey(&xyz, "box.xyz", text, &request).unwrap();
    assert_eq!(applied["csv"], cli.csv);
    assert_eq!(applied["xyz"], cli.xyz.clone().unwrap());
    assert_eq!(applied["xyz_file_name"], "box-compensated.xyz");
    let header: Vec<&str> = cli.csv.lines().next().unwrap().split_whitespace().collect();
    // Each scalar's compensated column, then its diurnal-corrected one (the box has DIURNAL).
    assert_eq!(
        header[header.len() - 4..],
        [
            "mag_4_uc_comp_nt",
            "mag_4_uc_dc_nt",
            "mag_5_uc_comp_nt",
            "mag_5_uc_dc_nt"
        ],
        "{header:?}"
    );
}

#[wasm_bindgen_test]
fn survey_columns_proposes_the_uncompensated_scalars_the_fluxgate_and_the_lines() {
    let xyz = survey_box();
    let found = value(wasm::survey_columns(&xyz, "box.xyz", JsValue::UNDEFINED).unwrap());
    let c = &found["candidates"];
    let proposed: Vec<&str> = c["scalars"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["proposed"] == true)
        .map(|s| s["column"].as_str().unwrap())
        .collect();
    assert_eq!(proposed, ["UNCOMPMAG1", "UNCOMPMAG4", "UNCOMPMAG5"]);
    assert_eq!(c["proposed_fluxgate"], "FLUXB");
    assert_eq!(c["total_field"], "COMPMAG1");
    assert_eq!(c["lines"][0], 1001.01);
    assert_eq!(c["defaults"]["terms"], "18");
    // A log without scalar columns offers none.
    let (_, csv) = simulated(r#"{"samples": 100}"#);
    let none = value(wasm::survey_columns(&csv, "sim.csv", JsValue::UNDEFINED).unwrap());
    assert_eq!(none["candidates"]["scalars"], serde_json::json!([]));
}

/// A mistyped option from JavaScript is refused by name, at the top of the request, in `fit`
/// and in `survey`, with the known fields listed, instead of being ignored.
#[wasm_bindgen_test]
fn a_mistyped_fit_or_survey_option_is_refused_by_name() {
    let xyz = survey_box();
    let refused = |request: &str| {
        let (message, kind) = error_of(wasm::fit(&xyz, "box.xyz", js(request), None));
        assert_eq!(kind, "invalid_input", "{message}");
        message
    };
    let m = refused(r#"{"survey": {"scalar": ["mag_4_uc"]}}"#);
    assert!(
        m.contains("request's `survey` has no field `scalar`;") && m.contains("`scalars`"),
        "{m}"
    );
    let m = refused(r#"{"survey": {"scalars": ["mag_4_uc"], "lamda": "0.1"}}"#);
    assert!(m.contains("`lamda`") && m.contains("`lambda`"), "{m}");
    let m = refused(r#"{"surveys": {"scalars": ["mag_4_uc"]}}"#);
    assert!(
        m.contains("request has no field `surveys`;") && m.contains("`survey`"),
        "{m}"
    );
    let (_, csv) = simulated(r#"{"samples": 300}"#);
    let (m, _) = error_of(wasm::fit(
        &csv,
        "sim.csv",
        js(r#"{"plot_bucket": 64}"#),
        None,
    ));
    assert!(
        m.contains("`plot_bucket`") && m.contains("`plot_buckets`"),
        "{m}"
    );
    let (m, _) = error_of(wasm::fit(
        &csv,
        "sim.csv",
        js(r#"{"fit": {"robus": false}}"#),
        None,
    ));
    assert!(
        m.contains("`fit` has no field `robus`") && m.contains("`robust`"),
        "{m}"
    );
    // The fields the page sends are all known.
    assert!(wasm::fit(
        &csv,
        "sim.csv",
        js(
            r#"{"read": {}, "reference": {"kind": "constant_ned", "ned_nt": [20000, 0, 45000]},
            "fit": {}, "plot_buckets": 64, "inputs": []}"#
        ),
        None
    )
    .is_ok());
}

#[wasm_bindgen_test]
fn survey_refusals_arrive_as_js_errors_with_the_crate_message() {
    let xyz = survey_box();
    let (message, kind) = error_of(wasm::fit(
        &xyz,
        "box.xyz",
        js(r#"{"survey": {"scalars": ["mag_9_uc"]}}"#),
        None,
    ));
    assert_eq!(kind, "invalid_input");
    assert!(
        message.contains("mag_9_uc") && message.contains("UNCOMPMAG4"),
        "{message}"
    );
    let (message, kind) = error_of(wasm::fit(
        &xyz,
        "box.xyz",
        js(r#"{"survey": {"scalars": ["mag_4_uc"], "band_hz": "0.1,6"}}"#),
        None,
    ));
    assert_eq!(kind, "invalid_input");
    assert!(message.contains("Nyquist frequency 5 Hz"), "{message}");
    let many = js_sys::Array::new();
    for name in ["a.xyz", "b.xyz"] {
        let f = js_sys::Object::new();
        Reflect::set(&f, &"name".into(), &name.into()).unwrap();
        Reflect::set(
            &f,
            &"bytes".into(),
            &js_sys::Uint8Array::from(&xyz[..]).into(),
        )
        .unwrap();
        many.push(&f);
    }
    let (message, _) = error_of(wasm::fit_many(many, js(SURVEY_REQUEST), None));
    assert!(message.contains("one file"), "{message}");
    let stream = wasm::LogStream::new(xyz.len(), "box.xyz".into(), js(SURVEY_REQUEST));
    let (message, _) = error_of(stream.map(|_| JsValue::NULL));
    assert!(message.contains("fit_file"), "{message}");
}
