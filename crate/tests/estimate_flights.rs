//! The estimator on the real logs in `../shared/data`: every log with a reference gets a model
//! (or a refusal naming a real cause), and the four ordinary flights get a model whose
//! cross-validated vector error is below the raw error.

mod common;

use magcomp::pipeline::{self, FitRequest};

/// The outcome of `magcomp fit FILE` with no flags.
fn fit(relative: &str) -> Option<Result<pipeline::FitOutcome, magcomp::Error>> {
    let bytes = common::shared_file(relative)?;
    Some(pipeline::fit_bytes(
        &bytes,
        relative,
        &FitRequest::default(),
    ))
}

#[test]
fn the_four_flights_get_a_model_better_than_raw() {
    for name in [
        "flights/ap437_uob_auto_2023-07-06.bin",
        "flights/ap33dev_erle_2014-11-26.BIN",
        "flights/px4_190_fmuv3_esc_status.ulg",
        "flights/px4_1140_fmuv6c_2023-06-23.ulg",
    ] {
        let Some(outcome) = fit(name) else { continue };
        let r = outcome
            .unwrap_or_else(|e| panic!("{name}: refused: {}", e.message))
            .report;
        let chosen = r
            .candidates
            .iter()
            .find(|c| c.verdict == "chosen")
            .expect("one candidate is chosen");
        let validated = chosen.validation.expect("the chosen model is validated");
        // The criterion: a validated error lower than the raw error on the same samples.
        assert!(
            validated.vector_rms_nt < r.validation.raw.vector_rms_nt,
            "{name}: validated {} nT vs raw {} nT",
            validated.vector_rms_nt,
            r.validation.raw.vector_rms_nt
        );
        eprintln!(
            "{name}: {} validated {:.0} nT (raw {:.0} nT), heading {:.2}° (raw {:.2}°)",
            chosen.id,
            validated.vector_rms_nt,
            r.validation.raw.vector_rms_nt,
            validated.heading_rms_deg.unwrap_or(f64::NAN),
            r.validation.raw.heading_rms_deg.unwrap_or(f64::NAN)
        );
    }
}

#[test]
fn the_2014_log_excites_the_full_model() {
    // Large tilts and all headings (data README): the full rung must be determined.
    let Some(outcome) = fit("flights/ap33dev_erle_2014-11-26.BIN") else {
        return;
    };
    let r = outcome.unwrap().report;
    let full = r
        .candidates
        .iter()
        .find(|c| c.kind == magcomp::model::Rung::Full && c.regressors.is_empty() && !c.time_lag)
        .unwrap();
    assert_ne!(full.verdict, "not_determined", "{}", full.reason);
}

#[test]
fn every_sample_log_gets_the_offsets_model() {
    // These logs barely move (on the ground, or barely leaving it: data/README.md): their
    // motion determines the offsets and nothing more, so each gets the offsets model, and no
    // refusal; a full model would be a fit to noise.
    for name in [
        "ulog/sample_log_small.ulg",
        "dataflash/sample_ac364.bin",
        "dataflash/test.BIN",
    ] {
        let Some(outcome) = fit(name) else { continue };
        let r = outcome
            .unwrap_or_else(|e| panic!("{name}: refused ({:?}): {}", e.kind, e.message))
            .report;
        let chosen = r
            .candidates
            .iter()
            .find(|c| c.verdict == "chosen")
            .expect("one candidate is chosen");
        assert_eq!(
            r.model.kind,
            magcomp::model::Rung::Offsets,
            "{name}: chose {}",
            chosen.id
        );
    }
}

#[test]
fn the_recorded_calibration_is_scored_beside_the_new_fit() {
    let Some(outcome) = fit("flights/px4_190_fmuv3_esc_status.ulg") else {
        return;
    };
    let r = outcome.unwrap().report;
    let rows = r.calibration_scores.as_array().expect("score rows");
    let get = |kind: &str| {
        rows.iter()
            .find(|row| row["kind"] == kind)
            .and_then(|row| row["vector_rms_nt"].as_f64())
            .unwrap_or_else(|| panic!("no {kind} row in {rows:?}"))
    };
    // The three rows score the same samples; the new fit beats what the vehicle flew with,
    // which in turn beats the raw sensor.
    let (raw, existing, model) = (get("raw"), get("existing"), get("model"));
    assert!(
        model < existing && existing < raw,
        "{raw} {existing} {model}"
    );
}
