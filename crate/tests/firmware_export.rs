//! The version-aware export on the real flights: only the parameters the vehicle's firmware
//! has are written, the file is for the compass the report was fitted on, and the "loadable"
//! score is the written file applied as that firmware applies it, recomputed here with plain
//! arithmetic from the file's text (not the crate's emulation).

mod common;

use magcomp::firmware::{self, export::ExportOutput};
use magcomp::log::{read_log, Firmware, Log, ReadOptions};
use magcomp::reference::{resolve, ReferenceSpec};
use nalgebra::Vector3;

/// A report with a small soft-iron matrix, offsets, and the first input's provenance.
fn report(provenance: &[String]) -> String {
    serde_json::json!({
        "a_sm": [[1.05, 0.02, 0.0], [0.02, 0.97, 0.01], [0.0, 0.01, 1.02]],
        "h_p": [3000.0, -2000.0, 1500.0],
        "inputs": [{"file_name": "x", "provenance": provenance}],
    })
    .to_string()
}

/// The vector RMS of `corrected(k)` against the reference in the body frame, over the samples
/// with a finite reference.
fn vector_rms(
    log: &Log,
    field: &magcomp::reference::ReferenceField,
    corrected: impl Fn(usize) -> Vector3<f64>,
) -> f64 {
    let (mut n, mut sum) = (0usize, 0.0);
    for k in 0..log.len() {
        if !field.is_finite_at(k) {
            continue;
        }
        let e = corrected(k) - log.q_ned_from_body[k].inverse_transform_vector(&field.at(k));
        if e.iter().all(|v| v.is_finite()) {
            n += 1;
            sum += e.norm_squared();
        }
    }
    (sum / n as f64).sqrt()
}

fn exported(
    file: &str,
    firmware: Firmware,
    instance: Option<&str>,
) -> Option<(Log, magcomp::reference::ReferenceField, ExportOutput)> {
    let bytes = common::shared_file(file)?;
    let options = ReadOptions {
        mag_instance: instance.map(str::to_string),
        ..Default::default()
    };
    let log = read_log(&bytes, file, &options).unwrap().value;
    let field = resolve(&log, &ReferenceSpec::default()).unwrap().value.0;
    let mut provenance = log.provenance.clone();
    if let Some(i) = instance {
        provenance.push(format!("magnetometer: {i} (as fitted)"));
    }
    let out = firmware::export_bytes(
        &report(&provenance),
        firmware,
        None,
        Some((&bytes, file)),
        &ReadOptions::default(),
        &ReferenceSpec::default(),
    )
    .unwrap()
    .value;
    Some((log, field, out))
}

/// The 2014 ArduPilot 3.3-dev flight: its parameter list has no `COMPASS_DIA`/`ODI`/`SCALE`, so
/// the file holds offsets (and MOT) only, and as loaded it is `x + OFS` (MOTCT = 0 there).
#[test]
fn the_2014_flight_gets_offsets_only_scored_as_the_firmware_adds_them() {
    let Some((log, field, out)) = exported(
        "flights/ap33dev_erle_2014-11-26.BIN",
        Firmware::ArduPilot,
        None,
    ) else {
        return;
    };
    let p = common::parameter_file(&out.text);
    assert!(
        p.keys()
            .all(|k| !k.contains("DIA") && !k.contains("ODI") && !k.contains("SCALE")),
        "{p:?}"
    );
    assert!(out
        .text
        .contains("for ArduPilot 3.3 (version from the log's version line"));
    let ofs = Vector3::new(p["COMPASS_OFS_X"], p["COMPASS_OFS_Y"], p["COMPASS_OFS_Z"]) * 100.0;
    let want = vector_rms(&log, &field, |k| log.mag_body_nt[k] + ofs);
    let got = out.loadable.as_ref().unwrap().vector_rms_nt;
    // The same samples and the same sums in another order: equal to rounding.
    assert!((got - want).abs() < 1e-6 * want, "{got} against {want}");
}

/// The PX4 1.9 flight: no `ODIAG`, `COMP` or `CAL_MAG_COMP_TYP` in 1.9, so the file holds offsets
/// and diagonal scales, applied to the external magnetometer (rotation 0, no level adjustment
/// before 1.12) as `S (x − OFF)`.
#[test]
fn the_px4_1_9_flight_gets_offsets_and_diagonal_scales() {
    let Some((log, field, out)) =
        exported("flights/px4_190_fmuv3_esc_status.ulg", Firmware::Px4, None)
    else {
        return;
    };
    let p = common::parameter_file(&out.text);
    assert!(
        p.keys()
            .all(|k| !k.contains("ODIAG") && !k.contains("COMP")),
        "{p:?}"
    );
    assert_eq!(p["CAL_MAG0_ROT"], 0.0);
    let off = Vector3::new(p["CAL_MAG0_XOFF"], p["CAL_MAG0_YOFF"], p["CAL_MAG0_ZOFF"]) * 1e5;
    let s = Vector3::new(
        p["CAL_MAG0_XSCALE"],
        p["CAL_MAG0_YSCALE"],
        p["CAL_MAG0_ZSCALE"],
    );
    let want = vector_rms(&log, &field, |k| {
        (log.mag_body_nt[k] - off).component_mul(&s)
    });
    let got = out.loadable.as_ref().unwrap().vector_rms_nt;
    assert!((got - want).abs() < 1e-6 * want, "{got} against {want}");
    // Loaded by 1.9 it must beat what the vehicle flew with, or the export says to keep that.
    let flown = out.flown.as_ref().unwrap().vector_rms_nt;
    assert_eq!(out.keep_flown, !(got < flown));
}

/// A report fitted on the 4.3.7 flight's second compass (`MAG:1`) is exported, with the log and
/// no flag, as compass 2's parameters scored on compass 2's data; asking for compass 1 instead
/// is refused.
#[test]
fn a_report_of_the_second_compass_writes_and_scores_compass_2() {
    let file = "flights/ap437_uob_auto_2023-07-06.bin";
    let Some((log, field, out)) = exported(file, Firmware::ArduPilot, Some("MAG:1")) else {
        return;
    };
    let p = common::parameter_file(&out.text);
    assert!(
        p.contains_key("COMPASS_OFS2_X") && !p.contains_key("COMPASS_OFS_X"),
        "{p:?}"
    );
    assert!(out.compass.contains("compass 2"));
    let raw = out.rows.iter().find(|r| r.kind == "raw").unwrap();
    let want = vector_rms(&log, &field, |k| log.mag_body_nt[k]);
    assert!(
        (raw.vector_rms_nt - want).abs() < 1e-6 * want,
        "scored on compass 2's data"
    );
    let bytes = common::shared_file(file).unwrap();
    let mut provenance = log.provenance.clone();
    provenance.push("magnetometer: MAG:1 (as fitted)".into());
    let e = firmware::export_bytes(
        &report(&provenance),
        Firmware::ArduPilot,
        Some(1),
        Some((&bytes, file)),
        &ReadOptions::default(),
        &ReferenceSpec::default(),
    )
    .unwrap_err();
    assert!(e.message.contains("fitted on compass 2"), "{}", e.message);
}

/// A log without firmware (the page's demo: a simulated flight with spikes and a 5 s crash) is
/// graded on the samples the robust fit kept, as a firmware log is: the crash it set aside must
/// not decide the grade. Scored over every sample, the compensated crash alone left 13.7°
/// heading RMS and graded the demo `do_not_load`.
#[test]
fn a_log_without_firmware_is_graded_on_the_samples_the_fit_kept() {
    let sim = magcomp::pipeline::simulate(&magcomp::pipeline::SimulateRequest {
        trajectory: Some("yaw_tilt".into()),
        tilt_deg: Some(20.0),
        rate_hz: Some(10.0),
        samples: Some(3000),
        seed: Some(3),
        time_lag_s: Some(0.04),
        current_k_nt_per_a: Some([25.0, -15.0, 40.0]),
        spike_fraction: Some(0.01),
        spike_nt: Some(3000.0),
        crash_s: Some([200.0, 5.0]),
        ..Default::default()
    })
    .unwrap();
    let out = magcomp::pipeline::fit_bytes(
        sim.csv.as_bytes(),
        &sim.file_name,
        &magcomp::pipeline::FitRequest::default(),
    )
    .unwrap();
    let v = out.report.verdict.as_ref().expect("a fit is judged");
    let loadable = v.loadable.expect("the model's compensated field is scored");
    let kept = loadable.samples;
    // The samples the fit used are those outside the excluded segments (the robust fit's).
    assert_eq!(
        kept, out.report.samples_used,
        "the verdict's samples are not the fitted ones (the excluded segments left out)"
    );
    assert!(v.samples.contains("outside the excluded segments"), "{v:?}");
    // 5 nT noise per axis and 0.01° attitude noise leave about 12 nT vector and 0.01° heading.
    let heading = loadable.heading_rms_deg;
    assert!(heading < 0.1, "heading RMS {heading}° on the kept samples");
    assert_eq!(v.grade, magcomp::firmware::verdict::Grade::Load, "{v:?}");
}
