//! Tolles–Lawson on the simulated survey (`simulate_survey`): fitted on the calibration box,
//! applied to the whole flight, checked against the known interference and coefficients.
//!
//! Tolerances and their reasons are stated at each check. The figures are printed (run with
//! `--nocapture`) for the README and the note.

use magcomp::fit::{fit, FitOptions, Reference};
use magcomp::simulate_survey::{simulate_survey, SurveyScenario, SurveySimulation};
use magcomp::survey::boxes;
use magcomp::survey::metrics;
use magcomp::survey::tl::TermSet;
use magcomp::survey::{self, CosineSource, TlSettings};
use nalgebra::Vector3;

/// The body-frame vectors each direction-cosine source gives.
fn cosines(sim: &SurveySimulation, source: CosineSource) -> Vec<Vector3<f64>> {
    match source {
        CosineSource::Fluxgate => sim.fluxgate_nt.clone(),
        CosineSource::CompensatedFluxgate => {
            let r = sim.box_range.clone();
            let f = fit(
                &sim.fluxgate_nt[r.clone()],
                &sim.q_ins[r],
                Reference::Constant(sim.scenario.main_field_ned_nt),
                &FitOptions::default(),
            )
            .expect("the box excites the vector fit");
            sim.fluxgate_nt.iter().map(|h| f.l * h - f.p_nt).collect()
        }
        CosineSource::Attitude => sim.reference_body_nt(),
    }
}

struct Outcome {
    /// Per line std of (compensated − earth total) after removing the line mean, nT.
    per_line: Vec<metrics::LineStd>,
    metrics: survey::TlMetrics,
    coefficients: Vec<f64>,
    lambda: f64,
}

fn run(
    sim: &SurveySimulation,
    sensor: usize,
    source: CosineSource,
    settings: &TlSettings,
) -> Outcome {
    let b = cosines(sim, source);
    let r = sim.box_range.clone();
    let scalar = &sim.scalars[sensor];
    let model = survey::fit(&b[r.clone()], &scalar.values_nt[r.clone()], &[], settings)
        .expect("the box fits")
        .value;
    let comp = model.compensate(&b, &scalar.values_nt, &[]).unwrap();
    let lines: Vec<usize> = (0..sim.time_s.len())
        .filter(|&k| sim.line[k] > 1001.5)
        .collect();
    let per_line = metrics::per_line_std(
        &lines.iter().map(|&k| comp[k]).collect::<Vec<_>>(),
        &lines
            .iter()
            .map(|&k| sim.earth_total_nt[k])
            .collect::<Vec<_>>(),
        &lines.iter().map(|&k| sim.line[k]).collect::<Vec<_>>(),
    );
    let (roll, pitch, yaw) = sim.ins_rpy_rad();
    let found = boxes::detect(&roll[r.clone()], &pitch[r.clone()], &yaw[r.clone()], 10.0);
    let m = survey::evaluate(
        &model,
        &scalar.values_nt[r.clone()],
        &comp[r],
        &found.ranges(),
    )
    .unwrap();
    Outcome {
        per_line,
        metrics: m,
        coefficients: model.coefficients,
        lambda: model.lambda,
    }
}

#[test]
fn the_box_has_twelve_manoeuvres_on_four_headings() {
    let sim = simulate_survey(&SurveyScenario::default());
    let r = sim.box_range.clone();
    let (roll, pitch, yaw) = sim.ins_rpy_rad();
    let found = boxes::detect(&roll[r.clone()], &pitch[r.clone()], &yaw[r], 10.0);
    assert_eq!(found.legs.len(), 4, "{:?}", found.legs);
    assert_eq!(found.manoeuvres.len(), 12, "{:?}", found.manoeuvres);
    assert!(found.is_complete());
    for (i, m) in found.manoeuvres.iter().enumerate() {
        let want = [boxes::Axis::Roll, boxes::Axis::Pitch, boxes::Axis::Yaw][i % 3];
        assert_eq!(m.axis, want, "manoeuvre {i}: {m:?}");
        // Each manoeuvre lasts 15 s; the 3 s RMS window widens or narrows it by up to 3 s.
        let len_s = (m.end - m.start) as f64 / 10.0;
        assert!(
            (12.0..=18.5).contains(&len_s),
            "manoeuvre {i} lasts {len_s} s"
        );
    }
}

/// The 16 identifiable truth coefficients (all but induced zz, index 8, and eddy zz, index 17,
/// which the simulation sets to zero).
fn identifiable(truth: &[f64]) -> Vec<f64> {
    truth
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 8 && *i != 17)
        .map(|(_, c)| *c)
        .collect()
}

fn print_row(name: &str, label: &str, o: &Outcome) {
    let m = &o.metrics;
    println!(
        "{name:9} {label:26} FOM {:7.2} → {:5.3} nT  IR {:7.1}  noise {:.4} → {:.4} nT  per line {}  λ {:e}",
        m.fom_before_nt.unwrap_or(f64::NAN),
        m.fom_after_nt.unwrap_or(f64::NAN),
        m.improvement_ratio,
        m.noise_before_nt,
        m.noise_after_nt,
        o.per_line.iter().map(|l| format!("{:.3}", l.std_nt)).collect::<Vec<_>>().join(" / "),
        o.lambda,
    );
}

#[test]
fn each_sensor_is_compensated_and_its_coefficients_recovered() {
    let sim = simulate_survey(&SurveyScenario::default());
    let sixteen = TlSettings {
        terms: TermSet::parse("16").unwrap(),
        ..TlSettings::default()
    };
    let sources = [
        CosineSource::Fluxgate,
        CosineSource::CompensatedFluxgate,
        CosineSource::Attitude,
    ];
    for (sensor, series) in sim.scalars.iter().enumerate() {
        let name = series.truth.name.as_str();
        let noise = series.truth.noise_nt;
        let truth = identifiable(&series.truth.coefficients);
        let scale = truth.iter().fold(0.0f64, |m, t| m.max(t.abs()));
        let outcomes: Vec<Outcome> = sources
            .iter()
            .map(|s| run(&sim, sensor, *s, &sixteen))
            .collect();
        for (source, o) in sources.iter().zip(&outcomes) {
            print_row(name, &format!("16 terms, {}", source.name()), o);
            let errors: Vec<f64> = o
                .coefficients
                .iter()
                .zip(&truth)
                .map(|(c, t)| c - t)
                .collect();
            let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
            println!("          largest coefficient error {worst:.2} nT (largest coefficient {scale} nT)");
            if *source == CosineSource::CompensatedFluxgate {
                // With the true directions (up to the vector fit's residual) the coefficients
                // come back to 1 % of the largest plus 2 nT: the sensor noise, the diurnal and
                // the few nT of anomaly left at 3000 m leak into the band a little.
                for (j, e) in errors.iter().enumerate() {
                    assert!(
                        e.abs() < 0.01 * scale + 2.0,
                        "{name} term {j}: error {e} nT"
                    );
                }
            }
            let m = &o.metrics;
            assert_eq!(m.manoeuvres, 12);
            let (before, after) = (m.fom_before_nt.unwrap(), m.fom_after_nt.unwrap());
            // Every source removes at least 95 % of the box's signature and cuts the band-passed
            // std by 50 or more (measured: ≥ 98 %, IR ≥ 64).
            assert!(
                after < 0.05 * before,
                "{name} {}: FOM {before} → {after}",
                source.name()
            );
            assert!(
                m.improvement_ratio > 50.0,
                "{name}: IR {}",
                m.improvement_ratio
            );
        }
        // The fluxgate sources leave the survey lines at the sensor's own noise (per-line std
        // within 1.5 σ + 0.005 nT, and the fourth-difference noise no worse than the raw
        // reading's): the lines are flown straight, so what is left is the noise.
        for o in &outcomes[..2] {
            for l in &o.per_line {
                assert!(
                    l.std_nt < 1.5 * noise + 0.005,
                    "{name} line {}: {} nT",
                    l.line,
                    l.std_nt
                );
            }
            assert!(o.metrics.noise_after_nt <= o.metrics.noise_before_nt * 1.001);
        }
        // The compensated fluxgate gives the smallest FOM of the three sources.
        let fom = |o: &Outcome| o.metrics.fom_after_nt.unwrap();
        assert!(fom(&outcomes[1]) <= fom(&outcomes[0]) * 1.01, "{name}");
        assert!(fom(&outcomes[1]) <= fom(&outcomes[2]) * 1.01, "{name}");
        // MagNav.jl's 18 terms: λ chosen by validation against MagNav.jl's fixed 0.025.
        let auto18 = run(&sim, sensor, CosineSource::Fluxgate, &TlSettings::default());
        let magnav = run(&sim, sensor, CosineSource::Fluxgate, &TlSettings::magnav());
        print_row(name, "18 terms, fluxgate, auto λ", &auto18);
        print_row(name, "18 terms, fluxgate, λ 0.025", &magnav);
        assert!(
            fom(&auto18) <= fom(&magnav) * 1.01,
            "{name}: {} vs {}",
            fom(&auto18),
            fom(&magnav)
        );
    }
}
