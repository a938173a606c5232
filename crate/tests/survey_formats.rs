//! Survey text in and out: the simulated survey written as Geosoft XYZ and CSV reads back through
//! the ordinary readers with its heights (`MSL-Z` / `alt`), and the real SGL sample's height
//! column is the GPS height above sea level.

mod common;

use magcomp::log::{read_log, ReadOptions};
use magcomp::simulate_survey::{simulate_survey, SurveyFormat, SurveyScenario};

#[test]
fn the_simulated_survey_reads_back_with_its_heights() {
    let sim = simulate_survey(&SurveyScenario::default());
    for (format, name) in [
        (SurveyFormat::GeosoftXyz, "survey.xyz"),
        (SurveyFormat::Csv, "survey.csv"),
    ] {
        let text = sim.to_text(format);
        let log = read_log(text.as_bytes(), name, &ReadOptions::default())
            .unwrap()
            .value;
        assert_eq!(log.len(), sim.time_s.len(), "{name}");
        let pos = log.position.as_ref().expect("a position");
        // The box at 3000 m, the lines at 400 m: the height column is taken (the bug:
        // `MSL-Z` was not, and 0 m was assumed).
        assert_eq!(pos[0].height_m, 3000.0, "{name}");
        assert_eq!(pos[pos.len() - 1].height_m, 400.0, "{name}");
        // The fluxgate comes back as written (shortest round-trip text).
        assert_eq!(log.mag_body_nt[1234], sim.fluxgate_nt[1234], "{name}");
    }
}

#[test]
fn the_sgl_sample_without_ins_height_takes_msl_z() {
    let Some(bytes) = common::shared_file("survey/sgl2020_flt1003_sample.xyz") else {
        return;
    };
    let text = String::from_utf8_lossy(&bytes);
    // With `INS_HGT` the sample's height is the INS's (readers_text.rs pins that); without it, a
    // flight as the issue describes, the height must come from `MSL-Z`, not be taken as 0 m: the
    // column is renamed to a name that is not a height.
    let text = text.replace("INS_HGT", "INS_FLAGS");
    let log = read_log(text.as_bytes(), "sgl.xyz", &ReadOptions::default())
        .unwrap()
        .value;
    let header: Vec<&str> = text
        .lines()
        .find(|l| l.contains("MSL-Z"))
        .unwrap()
        .trim_start_matches('/')
        .split_whitespace()
        .collect();
    let column = header.iter().position(|h| *h == "MSL-Z").unwrap();
    let first_row: Vec<&str> = text
        .lines()
        .find(|l| !l.starts_with('/') && !l.trim().is_empty())
        .unwrap()
        .split_whitespace()
        .collect();
    let msl: f64 = first_row[column].parse().unwrap();
    assert!(msl > 100.0, "{msl}");
    assert_eq!(log.position.as_ref().unwrap()[0].height_m, msl);
    assert!(
        log.provenance
            .iter()
            .any(|p| p.contains("'MSL-Z' → height")),
        "{:?}",
        log.provenance
    );
}
