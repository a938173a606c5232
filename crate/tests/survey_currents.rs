//! Aircraft-current terms (`current:NAME`) in the survey fit: the columns a file offers and an
//! unknown name refused with the candidates.
//!
//! Tolerances and their reasons are stated at each check; the figures are printed (run with
//! `--nocapture`) for the report and the README.

mod common;

use magcomp::pipeline::survey::{fit_survey, SurveyRequest};
use magcomp::pipeline::survey_columns::survey_columns;
use magcomp::pipeline::FitRequest;
use magcomp::simulate_survey::{simulate_survey, SurveyFormat, SurveyScenario};

/// A Tolles–Lawson request for `scalars` on the box (line 1001.01) with `terms`.
fn request(scalars: &[&str], terms: &str) -> SurveyRequest {
    SurveyRequest {
        scalars: scalars.iter().map(|s| s.to_string()).collect(),
        terms: Some(terms.to_string()),
        lines: Some(vec![1001.01]),
        ..SurveyRequest::default()
    }
}

#[test]
fn an_unknown_current_is_refused_with_the_files_candidates() {
    // The default simulated survey has no current column: the candidates are its numeric
    // columns, and the message says what to do.
    let text = simulate_survey(&SurveyScenario::default()).to_text(SurveyFormat::GeosoftXyz);
    let e = fit_survey(
        text.as_bytes(),
        "box.xyz",
        &FitRequest::default(),
        &request(&["mag_4_uc"], "18,current:cur_heater"),
        &mut |_, _| {},
    )
    .err()
    .expect("an unknown current is refused");
    assert!(
        e.message.contains("'cur_heater'")
            && e.message.contains("numeric columns are: LINE, TIME, LAT")
            && e.message.contains("--tl-terms"),
        "{}",
        e.message
    );
}

#[test]
fn the_sgl_sample_offers_its_current_and_voltage_columns() {
    let Some(bytes) = common::shared_file("survey/sgl2020_flt1003_sample.xyz") else {
        return;
    };
    let c = survey_columns(&bytes, "sgl2020_flt1003_sample.xyz", &Default::default())
        .unwrap()
        .value;
    println!("SGL sample currents: {}", c.currents.join(" "));
    // The header as the data README lists it: 14 CUR_* columns, then 17 V_* columns.
    let header = String::from_utf8_lossy(&bytes)
        .lines()
        .find(|l| l.contains("CUR_STRB"))
        .unwrap()
        .to_string();
    let want: Vec<&str> = header
        .split_whitespace()
        .filter(|n| n.starts_with("CUR_") || n.starts_with("V_"))
        .collect();
    assert_eq!(c.currents, want);
    assert_eq!(c.currents.len(), 31);
    assert_eq!(c.currents[5], "CUR_STRB");
}
