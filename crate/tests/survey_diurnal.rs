//! The diurnal column of a survey file on the simulated box (`simulate_survey`, seed 26): the
//! vector fit's reference gains it when no total field is measured, apply writes the
//! diurnal-corrected `<scalar>_dc_nt`, the per-line figures gain `std_after_dc_nt`, and apply
//! says each reader note once.
//!
//! The truth is the simulation's: the diurnal `d` (`diurnal_nt(t)`), the earth's total field
//! `|F| + anomaly + d` and the true body field. Every expected value is computed here from those
//! series by formulas written in this file, not by the crate's functions. Tolerances and their
//! reasons are stated at each check; the figures are printed (`--nocapture`) for the report.
//! The sign convention itself is read off the real SGL sample (`../shared/data/survey`).

mod common;

use magcomp::pipeline::survey::{apply_survey, compensated_columns, fit_survey, SurveyRequest};
use magcomp::pipeline::FitRequest;
use magcomp::reference::{ReferenceChoice, ReferenceSpec};
use magcomp::simulate_survey::{simulate_survey, SurveyFormat, SurveyScenario, SurveySimulation};
use magcomp::survey::xyz::{to_csv, Column};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The simulated flight as CSV (MagNav.jl's names) without the columns named in `drop`.
fn csv_without(sim: &SurveySimulation, drop: &[&str]) -> String {
    let table = sim.table();
    let columns: Vec<Column<'_>> = table
        .iter()
        .filter(|(_, name, _)| !drop.contains(&name.as_str()))
        .map(|(_, name, values)| Column { name, values })
        .collect();
    to_csv(&columns)
}

/// The request against the simulation's main field (the simulated file has no UTC for IGRF).
fn against_main_field(sim: &SurveySimulation) -> FitRequest {
    FitRequest {
        reference: ReferenceSpec {
            choice: ReferenceChoice::ConstantNed {
                ned_nt: sim.scenario.main_field_ned_nt.into(),
            },
            total_field_nt: None,
        },
        ..FitRequest::default()
    }
}

/// Calibrated on the box (line 1001.01) with the 16 identifiable terms.
fn box_request(scalars: &[&str]) -> SurveyRequest {
    SurveyRequest {
        scalars: scalars.iter().map(|s| s.to_string()).collect(),
        lines: Some(vec![1001.01]),
        terms: Some("16".into()),
        ..SurveyRequest::default()
    }
}

/// The population standard deviation.
fn std(x: &[f64]) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
}

/// The samples of the survey lines (1002.01, 1003.01).
fn line_samples(sim: &SurveySimulation, line: f64) -> Vec<usize> {
    (0..sim.line.len())
        .filter(|&k| (sim.line[k] - line).abs() < 1e-6)
        .collect()
}

const LINES: [f64; 2] = [1002.01, 1003.01];

#[test]
fn the_vector_fit_reference_adds_the_diurnal_unless_a_total_field_is_measured() {
    let sim = simulate_survey(&SurveyScenario::default());
    let req = against_main_field(&sim);
    let survey = box_request(&["mag_4_uc"]);
    // The fluxgate flux_b's compensated field L (H_o − H_p) against the true body field turned
    // by the INS boresight (which the fit cannot tell from a mounting rotation, see
    // survey_pipeline.rs), RMS over every sample.
    let boresight = UnitQuaternion::from_scaled_axis(sim.scenario.ins_boresight_rad);
    let fit = |drop: &[&str]| {
        let csv = csv_without(&sim, drop);
        let outcome = fit_survey(csv.as_bytes(), "sim.csv", &req, &survey, &mut |_, _| {}).unwrap();
        let report = outcome.vector.expect("the vector fit ran").report;
        let m = &report.model;
        let l = Matrix3::from_fn(|r, c| m.a_sm[r][c]).try_inverse().unwrap();
        let h_p = Vector3::from(m.h_p);
        let sq: f64 = (0..sim.fluxgate_nt.len())
            .map(|k| {
                let truth = boresight.inverse_transform_vector(&sim.b_body_true_nt[k]);
                (l * (sim.fluxgate_nt[k] - h_p) - truth).norm_squared()
            })
            .sum();
        let codes: Vec<(String, Option<String>)> = report
            .diagnostics
            .iter()
            .map(|d| {
                let column = d.values.get("column").and_then(|v| v.as_str());
                (d.code.clone(), column.map(str::to_string))
            })
            .collect();
        ((sq / sim.fluxgate_nt.len() as f64).sqrt(), codes)
    };
    let has = |codes: &[(String, Option<String>)], code: &str| {
        codes
            .iter()
            .find(|(c, _)| c == code)
            .map(|(_, col)| col.clone())
    };
    let (with, codes_with) = fit(&["mag_1_c"]);
    let (without, codes_without) = fit(&["mag_1_c", "diurnal"]);
    let (measured, codes_measured) = fit(&[]);
    println!(
        "vector fit of flux_b, compensated field against truth (RMS): {with:.3} nT with the \
         diurnal in the reference, {without:.3} nT without, {measured:.3} nT with the measured \
         total field"
    );
    assert_eq!(
        has(&codes_with, "survey_reference_diurnal"),
        Some(Some("diurnal".into()))
    );
    assert_eq!(has(&codes_without, "survey_reference_diurnal"), None);
    // The measured total field already holds the diurnal: it is the reference, nothing added.
    assert_eq!(has(&codes_measured, "survey_reference_diurnal"), None);
    assert!(has(&codes_measured, "survey_reference_total_field").is_some());
    // The fluxgate's noise (0.5 nT per axis) leaves √3 · 0.5 = 0.87 nT per sample in the RMS and
    // moves the fitted model by far less (8600 samples); a diurnal missing from the reference
    // (15 nT over 30 min, 3 nT over 5 min, met on different headings at different times)
    // biases the hard iron and scale instead (measured: 1.39 against 10.27 nT). With it the
    // error must be lower by more than 2 nT, more than twice the noise's whole share.
    assert!(with < without - 2.0, "{with} vs {without}");
    // With the diurnal the reference misses only the anomaly (tens of nT on the lines at
    // 400 m, a few at the box), which the measured total field holds: within 1 nT of its error
    // (measured 0.94 nT).
    assert!(with < measured + 1.0, "{with} vs {measured}");
}

#[test]
fn the_diurnal_corrected_column_and_line_figures_remove_the_diurnal() {
    let sim = simulate_survey(&SurveyScenario::default());
    let req = against_main_field(&sim);
    let scalars = ["mag_1_uc", "mag_4_uc", "mag_5_uc"];
    let survey = box_request(&scalars);
    // With the measured total field mag_1_c (the per-line truth) and without it (no truth).
    let csv = csv_without(&sim, &[]);
    let no_truth = csv_without(&sim, &["mag_1_c"]);
    let outcome = fit_survey(csv.as_bytes(), "sim.csv", &req, &survey, &mut |_, _| {}).unwrap();
    let plain = fit_survey(
        no_truth.as_bytes(),
        "sim.csv",
        &req,
        &survey,
        &mut |_, _| {},
    )
    .unwrap();
    let codes: Vec<&str> = outcome.warnings.iter().map(|w| w.code).collect();
    assert_eq!(
        codes
            .iter()
            .filter(|c| **c == "survey_diurnal_column")
            .count(),
        1,
        "once per fit: {codes:?}"
    );
    // The columns apply writes: each sensor's compensated value, then its diurnal-corrected one.
    let apply = |text: &str, fitted: &magcomp::pipeline::survey::SurveyOutcome| {
        let entries = fitted.tolles_lawson();
        let req = FitRequest::default();
        compensated_columns(text.as_bytes(), "sim.csv", &req, entries)
            .unwrap()
            .value
            .1
    };
    let (columns, bare_columns) = (apply(&csv, &outcome), apply(&no_truth, &plain));
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "mag_1_uc_comp_nt",
            "mag_1_uc_dc_nt",
            "mag_4_uc_comp_nt",
            "mag_4_uc_dc_nt",
            "mag_5_uc_comp_nt",
            "mag_5_uc_dc_nt"
        ]
    );
    for (i, (entry, bare)) in outcome
        .tolles_lawson()
        .iter()
        .zip(plain.tolles_lawson())
        .enumerate()
    {
        let name = scalars[i];
        assert_eq!(entry.diurnal_column.as_deref(), Some("diurnal"));
        let (comp, dc) = (&columns[2 * i].1, &columns[2 * i + 1].1);
        let noise = sim.scenario.scalars[i].noise_nt;
        for l in LINES {
            let on = line_samples(&sim, l);
            // The truth of the diurnal-corrected value: the earth's field without the diurnal,
            // |F| + anomaly (the simulated diurnal lies along F, so |B_e| − d is exactly that).
            let truth: Vec<f64> = on
                .iter()
                .map(|&k| sim.scenario.main_field_ned_nt.norm() + sim.anomaly_nt[k])
                .collect();
            let err = |x: &[f64]| {
                std(&on
                    .iter()
                    .zip(&truth)
                    .map(|(&k, t)| x[k] - t)
                    .collect::<Vec<_>>())
            };
            let (e_dc, e_comp) = (err(dc), err(comp));
            println!(
                "{name} line {l}: std of (x − (|F| + anomaly)) {e_comp:.3} nT compensated, \
                 {e_dc:.4} nT diurnal-corrected"
            );
            // Corrected, what is left is the sensor's noise: within 1.5 σ + 0.005 nT (as the
            // compensated column against the measured total field in survey_pipeline.rs);
            // uncorrected, the diurnal's spread over the 150 s line (1–3 nT here) remains.
            assert!(e_dc < 1.5 * noise + 0.005, "{name} line {l}: {e_dc} nT");
            assert!(e_comp > 10.0 * e_dc, "{name} line {l}: {e_comp} vs {e_dc}");
            // The per-line figures. Against the measured total field, which holds the diurnal,
            // the corrected figure is the compensated one (the diurnal cancels; to rounding).
            let fig = entry.per_line.iter().find(|f| f.line == l).unwrap();
            let (after, after_dc) = (fig.std_after_nt.unwrap(), fig.std_after_dc_nt.unwrap());
            assert!((after - after_dc).abs() < 1e-9, "{after} vs {after_dc}");
            // Without a truth the figures are the line's own spread about its mean: corrected,
            // the spread of dc, as computed here from the column, which is the anomaly's spread
            // along the line up to the noise; uncorrected, the diurnal's change along the line
            // is mixed in (and may add to the anomaly's spread or cancel part of it).
            let fig = bare.per_line.iter().find(|f| f.line == l).unwrap();
            let (after, after_dc) = (fig.std_after_nt.unwrap(), fig.std_after_dc_nt.unwrap());
            let bare_dc = &bare_columns[2 * i + 1].1;
            let own = std(&on.iter().map(|&k| bare_dc[k]).collect::<Vec<_>>());
            let anomaly = std(&on.iter().map(|&k| sim.anomaly_nt[k]).collect::<Vec<_>>());
            println!(
                "{name} line {l} without a truth: spread about the line mean {after:.3} nT, \
                 diurnal-corrected {after_dc:.3} nT (from the column: {own:.3} nT; the \
                 anomaly's: {anomaly:.3} nT)"
            );
            // The same values summed in another order: 1e-9 nT.
            assert!((after_dc - own).abs() < 1e-9, "{after_dc} vs {own}");
            // |std(a) − std(b)| ≤ std(a − b): within the noise bound above of the anomaly's.
            assert!(
                (after_dc - anomaly).abs() < 1.5 * noise + 0.005,
                "{name} line {l}: {after_dc} vs {anomaly}"
            );
            // Uncorrected it misses the anomaly's spread by more than 0.5 nT (measured 0.6–0.7
            // nT: the diurnal changes by 1–3 nT over each 150 s line).
            assert!(
                (after - anomaly).abs() > 0.5,
                "{name} line {l}: {after} vs {anomaly}"
            );
        }
    }
}

#[test]
fn apply_on_a_geosoft_xyz_survey_says_each_reader_note_once_and_adds_the_corrected_columns() {
    let sim = simulate_survey(&SurveyScenario::default());
    let xyz = sim.to_text(SurveyFormat::GeosoftXyz);
    let survey = box_request(&["mag_1_uc", "mag_4_uc", "mag_5_uc"]);
    let req = against_main_field(&sim);
    let outcome = fit_survey(xyz.as_bytes(), "sim.xyz", &req, &survey, &mut |_, _| {}).unwrap();
    let report = serde_json::to_string(&outcome.report_json().unwrap()).unwrap();
    let applied = apply_survey(xyz.as_bytes(), "sim.xyz", &report, &FitRequest::default()).unwrap();
    let texts: Vec<String> = applied.warnings.iter().map(|w| w.to_string()).collect();
    println!("apply's warnings: {texts:#?}");
    // The time-unit note is read by the table reader, the log reader of each of the three
    // sensors' fluxgate and the vector apply, and said once.
    assert!(applied
        .warnings
        .iter()
        .any(|w| w.code == "time_unit_guessed"));
    for (i, w) in applied.warnings.iter().enumerate() {
        let same = |v: &&magcomp::error::Warning| {
            v.code == w.code && v.message == w.message && v.location == w.location
        };
        assert_eq!(
            applied.warnings.iter().filter(same).count(),
            1,
            "warning {i}: {w}"
        );
    }
    // The CSV and the XYZ in the input's layout both carry the corrected columns.
    let header = applied.csv.lines().next().unwrap();
    let names = applied
        .xyz
        .as_ref()
        .unwrap()
        .lines()
        .nth(2)
        .unwrap()
        .to_string();
    for s in ["mag_1_uc", "mag_4_uc", "mag_5_uc"] {
        let (comp, dc) = (format!("{s}_comp_nt"), format!("{s}_dc_nt"));
        for text in [header, names.as_str()] {
            let cols: Vec<&str> = text.split_whitespace().collect();
            let at = cols
                .iter()
                .position(|c| *c == comp)
                .expect("the compensated column");
            assert_eq!(cols.get(at + 1), Some(&dc.as_str()), "{text}");
        }
    }
}

#[test]
fn the_sgl_sample_subtracts_the_diurnal_from_the_lag_corrected_stinger() {
    let Some(bytes) = common::shared_file("survey/sgl2020_flt1003_sample.xyz") else {
        return;
    };
    use magcomp::log::delimited::survey::{read_survey, SurveyColumns};
    let names = [
        "LAGMAG1", "DCMAG1", "COMPMAG1", "IGRFMAG1", "LAT", "LONG", "MSL-Z", "YEAR",
    ];
    let more = ["DOY", "TIME"];
    let t = read_survey(
        &bytes,
        "sgl2020_flt1003_sample.xyz",
        &Default::default(),
        &SurveyColumns {
            scalars: names.iter().chain(&more).map(|s| s.to_string()).collect(),
            ..SurveyColumns::default()
        },
    )
    .unwrap()
    .value;
    let col = |i: usize| &t.scalars[i].values;
    let (lag, dc, comp, igrf_anomaly) = (col(0), col(1), col(2), col(3));
    let d = &t
        .diurnal_nt
        .as_ref()
        .expect("the sample has DIURNAL")
        .values;
    let mut igrf_gap = Vec::new();
    for k in 0..t.len() {
        // The file prints three decimals: each value is within 0.0005 nT of its print, so a sum
        // of three is within 0.0015 nT.
        let residual = dc[k] - (lag[k] - d[k]);
        assert!(
            residual.abs() <= 0.0015,
            "row {k}: DCMAG1 − (LAGMAG1 − DIURNAL) = {residual}"
        );
        // COMPMAG1 is before the lag correction (1.1–1.8 nT on these rows), so it is not the
        // one DCMAG1 comes from.
        assert!((dc[k] - (comp[k] - d[k])).abs() > 0.5, "row {k}");
        // IGRFMAG1 = DCMAG1 − |IGRF|: against our IGRF-14 at the MSL-Z height and the row's
        // decimal year (2020 has 366 days), the gap is one constant of the model version.
        let (year, doy, time) = (col(7)[k], col(8)[k], col(9)[k]);
        let decimal_year = year + ((doy - 1.0) * 86_400.0 + time) / (366.0 * 86_400.0);
        let f =
            magcomp::igrf::igrf_report(col(4)[k], col(5)[k], col(6)[k], &decimal_year.to_string())
                .unwrap()
                .f_nt;
        igrf_gap.push(dc[k] - igrf_anomaly[k] - f);
    }
    println!("SGL sample: DCMAG1 − IGRFMAG1 − |IGRF-14| per row, nT: {igrf_gap:.3?}");
    // Nine rows over 80 minutes and 60 km: the gap holds to 0.05 nT (the prints' 0.001 nT and the
    // height datum's change along the track, a few metres at 0.02 nT/m).
    let (lo, hi) = igrf_gap
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    assert!(hi - lo < 0.05, "{igrf_gap:?}");
}
