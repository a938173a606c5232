//! What the report says of each input (issue 28 item 3, issue 27 items 4 and 5), so that the page
//! derives none of it: each input's own model and sanity verdict, each input read with its own
//! span when several logs are fitted together, and the flown and loadable lines of the plots of a
//! real flight, the loadable one being the exported file as the firmware emulation applies it.

mod common;

use magcomp::firmware::{emulate, export, params};
use magcomp::pipeline::{self, FitRequest, InputSpans, SimulateRequest};
use magcomp::sanity::Grade;

fn simulated(seed: u64, samples: usize) -> pipeline::SimulationOutput {
    pipeline::simulate(&SimulateRequest {
        seed: Some(seed),
        samples: Some(samples),
        ..SimulateRequest::default()
    })
    .unwrap()
}

#[test]
fn each_input_has_its_own_model_sanity_and_span() {
    // Two simulated logs at 100 Hz: 1500 samples (0 to 14.99 s) and 800 (0 to 7.99 s); the second
    // is read over 2 to 6 s only, the first whole.
    let (a, b) = (simulated(11, 1500), simulated(12, 800));
    let req = FitRequest {
        inputs: vec![
            InputSpans::default(),
            InputSpans {
                window_s: Some([2.0, 6.0]),
                ..InputSpans::default()
            },
        ],
        ..FitRequest::default()
    };
    let files = [
        (a.csv.as_bytes(), a.file_name.as_str()),
        (b.csv.as_bytes(), "second.csv"),
    ];
    let out = pipeline::fit_files_with_progress(&files, &req, &mut |_, _| {}).unwrap();
    let inputs = &out.report.inputs;
    assert_eq!(inputs[0].samples, 1500, "the first log is read whole");
    let span = inputs[1].time_span_s.unwrap();
    assert!(
        span[0] >= 2.0 - 1e-9 && span[1] <= 6.0 + 1e-9,
        "second log read over {span:?}"
    );
    // 4 s at 100 Hz, both ends included.
    assert!(
        (399..=401).contains(&inputs[1].samples),
        "{} samples",
        inputs[1].samples
    );
    for (i, input) in inputs.iter().enumerate() {
        // The shared model with this input's own lag, nothing else changed.
        let model = input.model.as_ref().expect("every input has its model");
        assert_eq!(
            model.time_lag_s, input.time_lag_s,
            "input {i}'s model has another lag"
        );
        let mut shared = out.report.model.clone();
        shared.time_lag_s = input.time_lag_s;
        assert_eq!(
            serde_json::to_value(model).unwrap(),
            serde_json::to_value(&shared).unwrap(),
            "input {i}'s model is not the shared model with its lag"
        );
        // The simulation's raw field is the reference distorted by hard and soft iron of a few
        // per cent, in nT and in the attitude's frame: the right unit, a small inclination gap.
        let sanity = input
            .sanity
            .as_ref()
            .expect("every input has its sanity verdict");
        assert_eq!(sanity.grade, Grade::Ok, "input {i}: {}", sanity.message);
        assert!(sanity.unit_ok);
        let ratio = sanity.field_ratio.unwrap();
        assert!(
            (0.8..1.25).contains(&ratio),
            "input {i}: field ratio {ratio}"
        );
        assert!(sanity.inclination_gap_deg.unwrap() < 10.0);
    }
    // The model of the second input is what `apply` reads for that log.
    let json = serde_json::json!({ "model": inputs[1].model }).to_string();
    let model = magcomp::report::model_from_json(&json).unwrap();
    assert_eq!(model.time_lag_s, inputs[1].time_lag_s);
}

#[test]
fn a_wrong_unit_is_a_fault_of_the_inputs_sanity() {
    // The simulated log read as µT: a thousand times the earth's field.
    let sim = simulated(11, 1500);
    let mut req = FitRequest::default();
    req.read.mag_unit = Some(magcomp::log::units::MagUnit::Ut);
    match pipeline::fit_bytes(sim.csv.as_bytes(), &sim.file_name, &req) {
        Ok(out) => {
            let sanity = out.report.inputs[0].sanity.as_ref().unwrap();
            assert_eq!(
                (sanity.grade, sanity.unit_ok),
                (Grade::Fault, false),
                "{}",
                sanity.message
            );
        }
        // A fit that refuses the unit outright says so too.
        Err(e) => assert!(e.message.contains("unit"), "{}", e.message),
    }
}

#[test]
fn a_real_flights_plots_carry_the_flown_calibration_and_the_loadable_file() {
    let Some(bytes) = common::shared_file("flights/ap437_uob_auto_2023-07-06.bin") else {
        return;
    };
    let name = "ap437_uob_auto_2023-07-06.bin";
    // 1040 samples: with 1000 buckets (2000 points) the series are every sample, undecimated,
    // so each point can be checked against the emulation of the exported file.
    let req = FitRequest {
        plot_buckets: Some(1000),
        ..FitRequest::default()
    };
    let out = pipeline::fit_bytes(&bytes, name, &req).unwrap();
    let s = &out.series;
    assert!(!s.decimated);
    let loadable = s
        .loadable_body_nt
        .as_ref()
        .expect("a firmware log's loadable line");
    assert_eq!(loadable[0].len(), s.time_s.len());
    assert!(s.heading_error_loadable_deg.is_some() && s.magnitude_error_loadable_nt.is_some());
    let differs = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (*x - *y).abs() > 1.0)
            .count()
            > a.len() / 2
    };
    assert!(
        differs(&s.flown_body_nt[0], &s.raw_body_nt[0]),
        "flown is the raw field"
    );
    // The file holds the model's offsets and current term exactly (an offsets model), so its
    // field is the model's; the lag is not in the file, so its heading error, measured with the
    // attitude at the time stamp, is not the model's.
    let heading = s.heading_error_loadable_deg.as_ref().unwrap();
    assert!(
        heading
            .iter()
            .zip(&s.heading_error_after_deg)
            .any(|(a, b)| (a - b).abs() > 1e-3),
        "the loadable heading error is the model's"
    );

    // The independent chain: the report exported as the CLI does, the file's text read back as
    // a parameter file, loaded onto the log's vehicle and applied to the raw field.
    let loaded_log = pipeline::load_log(&bytes, name, &req).unwrap().value;
    let log = &loaded_log.log;
    let json = serde_json::to_string(&out.report).unwrap();
    let cal = log.onboard_calibration.as_ref().unwrap();
    let data = export::ExportData {
        log,
        field: &loaded_log.field,
    };
    let file = export::export(&json, cal.firmware, None, Some(data))
        .unwrap()
        .value;
    let values = params::read(file.text.as_bytes()).unwrap().value.values;
    let vehicle = emulate::Vehicle {
        firmware: cal.firmware,
        version: magcomp::firmware::version_from(&log.provenance),
        parameters: &cal.parameters,
    };
    let bound = emulate::Bound::new(
        emulate::load(&vehicle, &values, params::source_index(cal)),
        log,
    );
    let flown = params::OnboardApply::new(cal, log);
    assert_eq!(s.time_s.len(), log.len());
    for k in (0..log.len()).step_by(7) {
        let want = bound.apply(k, &log.mag_body_nt[k]);
        let flew = flown.apply(k, &log.mag_body_nt[k]);
        for axis in 0..3 {
            // The file's text holds values to float precision; both chains read the same text.
            assert!(
                (loadable[axis][k] - want[axis]).abs() < 1e-6,
                "sample {k} axis {axis}: {} against {}",
                loadable[axis][k],
                want[axis]
            );
            assert!(
                (s.flown_body_nt[axis][k] - flew[axis]).abs() < 1e-6,
                "flown, sample {k} axis {axis}"
            );
        }
    }
}
