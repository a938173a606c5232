//! Aircraft-current terms (`current:NAME`) in the survey fit: the columns a file offers, an
//! unknown name refused with the candidates, and on the simulated box with its strobe current
//! (seed 26, line 1001.01, [`CurrentTruth::strobe`]) the coupling recovered, the figures with
//! the term against those without, and apply reproducing the fit.
//!
//! Tolerances and their reasons are stated at each check; the figures are printed (run with
//! `--nocapture`) for the report and the README.

mod common;

use magcomp::error::Parsed;
use magcomp::pipeline::survey::{compensated_columns, fit_survey, SurveyOutcome, SurveyRequest};
use magcomp::pipeline::survey_columns::survey_columns;
use magcomp::pipeline::FitRequest;
use magcomp::reference::{ReferenceChoice, ReferenceSpec};
use magcomp::report::TollesLawsonJson;
use magcomp::simulate_survey::{
    simulate_survey, CurrentTruth, SurveyFormat, SurveyScenario, SurveySimulation,
};

/// The simulated survey (seed 26) with the strobe's current.
fn strobe_survey() -> SurveySimulation {
    simulate_survey(&SurveyScenario {
        seed: 26,
        currents: vec![CurrentTruth::strobe()],
        ..SurveyScenario::default()
    })
}

/// The fit request: the simulation's main field as the reference (the simulated file has no
/// UTC for IGRF), and series undecimated (8600 samples fit in 5000 buckets) so they hold every
/// compensated sample.
fn fit_request() -> FitRequest {
    FitRequest {
        reference: ReferenceSpec {
            choice: ReferenceChoice::ConstantNed {
                ned_nt: [17_600.0, -3_900.0, 51_300.0],
            },
            total_field_nt: None,
        },
        plot_buckets: Some(5000),
        ..FitRequest::default()
    }
}

const SCALARS: [&str; 3] = ["mag_1_uc", "mag_4_uc", "mag_5_uc"];

fn fit(text: &str, terms: &str) -> SurveyOutcome {
    fit_survey(
        text.as_bytes(),
        "strobe.xyz",
        &fit_request(),
        &request(&SCALARS, terms),
        &mut |_, _| {},
    )
    .unwrap_or_else(|e| panic!("{terms}: {}", e.message))
}

/// The FOM after and the improvement ratio of an entry.
fn figures(e: &TollesLawsonJson) -> (f64, f64, f64) {
    (
        e.before.fom_nt.expect("the box's manoeuvres are found"),
        e.after.fom_nt.expect("the box's manoeuvres are found"),
        e.improvement_ratio.expect("finite"),
    )
}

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
fn the_strobes_coupling_is_recovered_and_its_term_improves_the_figures() {
    let sim = strobe_survey();
    let text = sim.to_text(SurveyFormat::GeosoftXyz);
    let with = fit(&text, "16,current:cur_strb");
    let without = fit(&text, "16");
    let strobe = &sim.currents[0].truth;
    for (w, o) in with.tolles_lawson().iter().zip(without.tolles_lawson()) {
        let k_true = strobe.k_nt_per_a(&w.scalar);
        assert_eq!(w.terms.last().map(String::as_str), Some("current:cur_strb"));
        let k = *w.coefficients.last().unwrap();
        let (fom_b, fom_w, ir_w) = figures(w);
        let (_, fom_o, ir_o) = figures(o);
        println!(
            "{}: k {k:.5} nT/A (truth {k_true}); FOM {fom_b:.2} → {fom_w:.3} nT with the term, \
             {fom_o:.3} nT without; IR {ir_w:.1} with, {ir_o:.1} without",
            w.scalar
        );
        // Measured errors 0.0004, 0.0024 and 0.0007 nT/A. What limits them is the residual the
        // fit leaves (the fluxgate's 0.5 nT noise through the direction cosines, about 0.1 nT
        // in band) against the strobe's in-band swing (about 1 A) over the box's ~4000
        // samples: 0.1 / (1 · √4000) ≈ 0.002 nT/A; 0.01 nT/A is five of those.
        assert!(
            (k - k_true).abs() < 0.01,
            "{}: k {k}, truth {k_true}",
            w.scalar
        );
        if k_true != 0.0 {
            // The unmodelled strobe is most of what the 16 terms leave (FOM 11 and 20 nT
            // against 1.4 and 1.7 with the term): with it, at least three times better.
            assert!(fom_w < fom_o / 3.0 && ir_w > 3.0 * ir_o, "{}", w.scalar);
        } else {
            // Nothing to gain on the stinger, and nothing lost beyond 1 %.
            assert!(fom_w < 1.01 * fom_o && ir_w > 0.99 * ir_o, "{}", w.scalar);
        }
    }
}

#[test]
fn apply_rebuilds_the_current_column_and_reproduces_the_fit_and_a_missing_current_is_a_gap() {
    let sim = strobe_survey();
    let mut lines: Vec<String> = sim
        .to_text(SurveyFormat::GeosoftXyz)
        .lines()
        .map(str::to_string)
        .collect();
    // Three rows inside the box lose their current (`*`, the last column): they are a gap, as
    // a missing scalar is, in the fit and in apply.
    let header = 2;
    let gap = [1200, 1201, 2500];
    for k in gap {
        let l = &mut lines[header + 1 + k];
        let cut = l.trim_end().rfind(' ').unwrap();
        l.truncate(cut + 1);
        l.push('*');
    }
    let text = lines.join("\n") + "\n";
    let outcome = fit(&text, "16,current:cur_strb");
    let entries = outcome.tolles_lawson();
    let Parsed {
        value: (table, columns),
        ..
    } = compensated_columns(text.as_bytes(), "strobe.xyz", &fit_request(), entries).unwrap();
    assert_eq!(table.currents[0].column, "CUR_STRB");
    assert_eq!(outcome.tolles_lawson_series.len(), SCALARS.len());
    for series in &outcome.tolles_lawson_series {
        let name = format!("{}_comp_nt", series.scalar);
        let (_, applied) = columns.iter().find(|(n, _)| *n == name).unwrap();
        assert_eq!(series.t_s, table.time_s, "undecimated");
        assert_eq!(applied.len(), 8600);
        for k in 0..applied.len() {
            let (a, f) = (applied[k], series.comp_nt[k]);
            if gap.contains(&k) {
                assert!(a.is_nan() && f.is_nan(), "{name} {k}: {a} {f}");
            } else {
                // The same model on the same columns: equal but for the summation's rounding.
                assert!(
                    (a - f).abs() < 1e-9,
                    "{name} sample {k}: apply {a}, fit {f}"
                );
            }
        }
    }
    // The gap is also out of the fit: it cuts the box into three segments.
    let e = &entries[1];
    assert_eq!(
        e.calibration.segments_s.len(),
        3,
        "{:?}",
        e.calibration.segments_s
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
