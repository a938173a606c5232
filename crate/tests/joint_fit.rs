//! Several logs of one vehicle fitted together: each log is checked against its own fit
//! (`pipeline::joint`). Two simulated flights of one vehicle agree; two whose hard iron differs
//! (a payload changed between them) cannot share one model, and the report says which log
//! disagrees and why.
//!
//! The simulations: 2000 samples of random attitudes each, 5 nT noise per axis (the
//! simulator's default), so a shared model fits each log to within its validation noise; a hard
//! iron 8000 nT apart is 1600 times that noise.

use magcomp::pipeline::{self, FitRequest, SimulateRequest};

fn flight(seed: u64, h_p_nt: [f64; 3]) -> (String, String) {
    let sim = pipeline::simulate(&SimulateRequest {
        samples: Some(2000),
        seed: Some(seed),
        h_p_nt: Some(h_p_nt),
        ..Default::default()
    })
    .unwrap();
    (format!("flight{seed}.csv"), sim.csv)
}

fn joint(a: &(String, String), b: &(String, String)) -> magcomp::report::Report {
    let files = [
        (a.1.as_bytes(), a.0.as_str()),
        (b.1.as_bytes(), b.0.as_str()),
    ];
    pipeline::fit_files_with_progress(&files, &FitRequest::default(), &mut |_, _| {})
        .unwrap()
        .report
}

#[test]
fn two_flights_of_one_vehicle_agree_with_their_own_fits() {
    let h_p = [2000.0, -1500.0, 3000.0];
    let r = joint(&flight(1, h_p), &flight(2, h_p));
    for input in &r.inputs {
        let solo = input.solo.as_ref().expect("each log is fitted alone");
        assert!(!solo.disagrees, "{}: {solo:?}", input.file_name);
    }
    assert!(
        !r.diagnostics
            .iter()
            .any(|d| d.code == "joint_fit_log_disagrees"),
        "{:?}",
        r.warnings
    );
}

#[test]
fn a_flight_with_another_hard_iron_is_named_with_the_reason() {
    let r = joint(
        &flight(1, [2000.0, -1500.0, 3000.0]),
        &flight(2, [10000.0, -1500.0, 3000.0]),
    );
    let flagged: Vec<_> = r
        .diagnostics
        .iter()
        .filter(|d| d.code == "joint_fit_log_disagrees")
        .collect();
    assert!(!flagged.is_empty(), "{:?}", r.warnings);
    for d in &flagged {
        assert!(d.message.contains("hard iron"), "{}", d.message);
        let joint = d.values["joint_vector_rms_nt"].as_f64().unwrap();
        let solo = d.values["solo_vector_rms_nt"].as_f64().unwrap();
        assert!(joint > solo + d.values["vector_noise_nt"].as_f64().unwrap());
    }
    assert!(r
        .inputs
        .iter()
        .any(|i| i.solo.as_ref().is_some_and(|s| s.disagrees)));
}
