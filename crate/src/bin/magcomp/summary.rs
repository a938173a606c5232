//! The readable summary `magcomp fit` prints: the chosen model and why, its parameters with
//! standard errors, the ladder of candidates, excluded segments, and the scores before and
//! after (vector, magnitude, heading) in sample and cross-validated.

use magcomp::firmware::verdict::Verdict;
use magcomp::report::Report;
use std::fmt::Write as _;

/// The verdict first: the grade with its reasons, then flown → loadable on the same samples.
pub fn verdict(s: &mut String, heading: &str, v: &Verdict) {
    let firmware = v
        .firmware
        .as_ref()
        .map(|f| {
            format!(
                " ({} {})",
                f.name,
                f.version.as_deref().unwrap_or("of unknown version")
            )
        })
        .unwrap_or_default();
    let _ = writeln!(s, "{heading}{firmware}: {}", v.grade.as_str());
    for r in &v.reasons {
        let _ = writeln!(s, "  {}: {}", r.code, r.message);
    }
    if let (Some(f), Some(l)) = (&v.flown, &v.loadable) {
        let _ = writeln!(
            s,
            "  flown → loadable: vector {:.0} → {:.0} nT, heading {:.2}° → {:.2}° RMS ({} samples: {})",
            f.vector_rms_nt, l.vector_rms_nt, f.heading_rms_deg, l.heading_rms_deg, l.samples, v.samples
        );
    }
}

/// The summary of a report.
pub fn summary(r: &Report) -> String {
    let mut s = String::new();
    let se = r.std_errors.as_ref();
    let names: Vec<&str> = r.inputs.iter().map(|i| i.file_name.as_str()).collect();
    let _ = writeln!(
        s,
        "magcomp {} — vector compensation of {}",
        r.magcomp_version,
        names.join(", ")
    );
    if r.compasses.len() > 1 {
        for c in &r.compasses {
            if let Some(v) = &c.verdict {
                verdict(&mut s, &format!("{}: verdict", c.label), v);
            }
        }
        let _ = writeln!(
            s,
            "(the details below are {}'s; the other compasses' models follow at the end)",
            r.compasses[0].label
        );
        s.push('\n');
    } else if let Some(v) = &r.verdict {
        verdict(&mut s, "verdict", v);
        s.push('\n');
    }
    if r.inputs.iter().any(|i| i.solo.is_some()) {
        let _ = writeln!(s, "the joint fit against each log alone (all samples):");
        for i in &r.inputs {
            if let Some(solo) = &i.solo {
                let _ = writeln!(
                    s,
                    "  {}: vector {:.0} nT joint, {:.0} alone; heading {:.2}° joint, {:.2}° alone{}",
                    i.file_name,
                    solo.joint_vector_rms_nt,
                    solo.vector_rms_nt,
                    solo.joint_heading_rms_deg,
                    solo.heading_rms_deg,
                    if solo.disagrees {
                        ": DISAGREES beyond validation noise (joint_fit_log_disagrees below says why)"
                    } else {
                        ""
                    }
                );
            }
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "samples: {} used, {} skipped, {} excluded as outliers",
        r.samples_used, r.samples_skipped, r.robust.rejected_samples
    );
    let chosen = r.candidates.iter().find(|c| c.verdict == "chosen");
    let _ = writeln!(
        s,
        "\nmodel: {} ({}; {})",
        chosen.map(|c| c.id.as_str()).unwrap_or("?"),
        chosen.map(|c| c.reason.as_str()).unwrap_or(""),
        r.validation.rule
    );
    let _ = writeln!(s, "\nA_sm (± 1σ):");
    for i in 0..3 {
        let _ = write!(s, "  ");
        for j in 0..3 {
            let e = se
                .map(|e| format!(" ± {:.1e}", e.a_sm[i][j]))
                .unwrap_or_default();
            // A value that rounds to zero is printed as 0, not as a signed −0.000000000.
            let v = r.a_sm[i][j];
            let v = if v.abs() < 5e-10 { 0.0 } else { v };
            let _ = write!(s, "{v:>13.9}{e:<11}");
        }
        s.push('\n');
    }
    let _ = write!(s, "H_p (nT):\n  ");
    for i in 0..3 {
        let e = se
            .map(|e| format!(" ± {:.2}", e.h_p[i]))
            .unwrap_or_default();
        let _ = write!(s, "{:>11.2}{e:<10}", r.h_p[i]);
    }
    s.push('\n');
    for (j, t) in r.model.regressors.iter().enumerate() {
        let e = se.and_then(|e| e.regressors_nt.get(j));
        let c = t.coefficients_nt;
        let _ = writeln!(
            s,
            "K {} (nT per {}): {:.3}, {:.3}, {:.3}{}",
            t.name,
            t.unit,
            c[0],
            c[1],
            c[2],
            e.map(|e| format!("  (± {:.3}, {:.3}, {:.3})", e[0], e[1], e[2]))
                .unwrap_or_default()
        );
    }
    for (i, input) in r.inputs.iter().enumerate() {
        if input.time_lag_s != 0.0 || chosen.is_some_and(|c| c.time_lag) {
            let e = se
                .and_then(|e| e.time_lags_s.get(i))
                .copied()
                .unwrap_or(0.0);
            let _ = writeln!(
                s,
                "time lag{}: {:+.2} ms ± {:.2} ms (attitude taken at t + lag)",
                if r.inputs.len() > 1 {
                    format!(" of {}", input.file_name)
                } else {
                    String::new()
                },
                input.time_lag_s * 1e3,
                e * 1e3
            );
        }
    }
    if r.model.reference_yaw_deg != 0.0 {
        let _ = writeln!(
            s,
            "reference rotation: {:+.3}° about down (declination error or heading bias)",
            r.model.reference_yaw_deg
        );
    }
    let res = &r.residual_rms_nt;
    let cond = r
        .condition_number
        .map(|c| format!("{c:.1}"))
        .unwrap_or_else(|| "infinite".into());
    let _ = writeln!(
        s,
        "\nresidual RMS (nT): x {:.2}, y {:.2}, z {:.2}, magnitude {:.2}",
        res.x, res.y, res.z, res.magnitude
    );
    let _ = writeln!(
        s,
        "excitation λ_min {:.2e} ({}), scaled condition number {cond}",
        r.excitation.lambda_min, r.excitation.verdict
    );
    if let Some(p) = &r.passes {
        let _ = writeln!(
            s,
            "passes over the data: {} over every sample, {} over bounded subsamples",
            p.over_all_samples, p.over_subsamples
        );
    }

    let _ = writeln!(
        s,
        "\ncandidates ({}; validated = cross-validated over {} blocks):",
        "vector / magnitude RMS nT, heading RMS °", r.validation.blocks
    );
    let _ = writeln!(
        s,
        "  {:<44} {:>22} {:>22}  verdict",
        "model", "in sample", "validated"
    );
    let fmt = |v: &Option<magcomp::report::ScoresJson>| match v {
        Some(v) => format!(
            "{:.1} / {:.1} / {}",
            v.vector_rms_nt,
            v.magnitude_rms_nt,
            v.heading_rms_deg
                .map(|h| format!("{h:.2}"))
                .unwrap_or_else(|| "–".into())
        ),
        None => "–".into(),
    };
    for c in &r.candidates {
        let _ = writeln!(
            s,
            "  {:<44} {:>22} {:>22}  {}{}",
            c.id,
            fmt(&c.fit),
            fmt(&c.validation),
            c.verdict,
            if c.verdict == "not_determined" || c.verdict == "not_validated" {
                format!(": {}", c.reason)
            } else {
                String::new()
            }
        );
    }

    let m = &r.metrics;
    let _ = writeln!(
        s,
        "\nagainst the reference        vector RMS   magnitude RMS (nT)   heading RMS (°)"
    );
    let row = |s: &mut String, name: &str, v: f64, mag: f64, h: Option<f64>| {
        let _ = writeln!(
            s,
            "  {name:<24} {v:>10.2}   {mag:>10.2}           {}",
            h.map(|h| format!("{h:>8.3}"))
                .unwrap_or_else(|| "       –".into())
        );
    };
    let raw = &r.validation.raw;
    row(
        &mut s,
        "raw, all samples",
        m.before.vector_rms,
        m.before.magnitude.rms,
        Some(r.heading.before_rms_deg),
    );
    row(
        &mut s,
        "  without excluded",
        raw.vector_rms_nt,
        raw.magnitude_rms_nt,
        raw.heading_rms_deg,
    );
    row(
        &mut s,
        "compensated, all samples",
        m.after.vector_rms,
        m.after.magnitude.rms,
        Some(r.heading.after_rms_deg),
    );
    if let Some(f) = chosen.and_then(|c| c.fit.as_ref()) {
        row(
            &mut s,
            "  without excluded",
            f.vector_rms_nt,
            f.magnitude_rms_nt,
            f.heading_rms_deg,
        );
    }
    if let Some(v) = &r.validation.chosen {
        row(
            &mut s,
            "compensated, validated",
            v.vector_rms_nt,
            v.magnitude_rms_nt,
            v.heading_rms_deg,
        );
    }
    match &r.baseline.metrics {
        Some(b) => {
            row(
                &mut s,
                "ellipsoid baseline",
                b.vector_rms,
                b.magnitude.rms,
                Some(b.heading_deg.rms),
            );
            // A long log's baseline is scored on an even subsample (`scoring::BASELINE_SAMPLES`).
            if let Some(n) = r.baseline.scored_every.filter(|&n| n > 1) {
                let _ = writeln!(s, "    (on one sample in {n}, {} of them)", b.samples);
            }
        }
        None => {
            let _ = writeln!(
                s,
                "  ellipsoid baseline: {}",
                r.baseline.error.as_deref().unwrap_or("not fitted")
            );
        }
    }
    if let Some(rows) = r.calibration_scores.as_array() {
        if rows.iter().any(|row| row["kind"] == "existing") {
            let _ = writeln!(
                s,
                "\nthe log's own calibration against the new fit (all samples)   vector RMS   magnitude RMS (nT)   heading RMS (°)"
            );
            for row in rows {
                let v = |k: &str| row[k].as_f64().unwrap_or(f64::NAN);
                let _ = writeln!(
                    s,
                    "  {:<60} {:>10.2}   {:>10.2}           {:>8.3}",
                    row["label"].as_str().unwrap_or(""),
                    v("vector_rms_nt"),
                    v("magnitude_rms_nt"),
                    v("heading_rms_deg")
                );
            }
        }
    }
    if !r.excluded_segments.is_empty() {
        let _ = writeln!(
            s,
            "\nexcluded segments ({} in all, {} samples; robust scale {:.1} nT):",
            r.excluded_segments_total,
            r.robust.rejected_samples,
            r.robust.scale_nt.unwrap_or(0.0)
        );
        let mut longest: Vec<_> = r.excluded_segments.iter().collect();
        longest.sort_by(|a, b| b.samples.cmp(&a.samples));
        for seg in longest.iter().take(8) {
            let _ = writeln!(
                s,
                "  {}{:.2}–{:.2} s: {} samples, {}",
                if r.inputs.len() > 1 {
                    format!("{}: ", r.inputs[seg.input].file_name)
                } else {
                    String::new()
                },
                seg.start_s,
                seg.end_s,
                seg.samples,
                seg.reason
            );
        }
    }
    if let Some(d) = &r.decomposition {
        let a = &d.misalignment_deg;
        let _ = writeln!(
            s,
            "\nmisalignment (α0, β0, γ0) = ({:.3}°, {:.3}°, {:.3}°), {:.3}° in all\n  ({})",
            a.alpha0, a.beta0, a.gamma0, d.misalignment_angle_deg, d.assumption
        );
    }
    if let Some(d) = r.reference.get("description").and_then(|v| v.as_str()) {
        let _ = writeln!(s, "\nreference: {d}");
    }
    for w in &r.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    for c in r.compasses.iter().skip(1) {
        other_compass(&mut s, c);
    }
    s
}

/// A further compass of the report: its model and its figures, before and after.
fn other_compass(s: &mut String, c: &magcomp::report::CompassJson) {
    let m = &c.model;
    let _ = writeln!(
        s,
        "\n{}: model {}{}{}, {} samples used",
        c.label,
        m.kind.name(),
        m.regressors
            .iter()
            .map(|r| format!("+{}", r.name))
            .collect::<String>(),
        if m.time_lag_s != 0.0 {
            format!(", time lag {:.2} ms", 1e3 * m.time_lag_s)
        } else {
            String::new()
        },
        c.samples_used
    );
    let _ = writeln!(
        s,
        "  raw → compensated, all samples: vector {:.2} → {:.2} nT, magnitude {:.2} → {:.2} nT, heading {:.3}° → {:.3}° RMS",
        c.metrics.before.vector_rms,
        c.metrics.after.vector_rms,
        c.metrics.before.magnitude.rms,
        c.metrics.after.magnitude.rms,
        c.heading.before_rms_deg,
        c.heading.after_rms_deg
    );
    if let Some(v) = &c.validation {
        let _ = writeln!(
            s,
            "  compensated, validated: vector {:.2} nT, magnitude {:.2} nT, heading {} RMS",
            v.vector_rms_nt,
            v.magnitude_rms_nt,
            v.heading_rms_deg
                .map(|h| format!("{h:.3}°"))
                .unwrap_or_else(|| "–".into())
        );
    }
    for d in &c.diagnostics {
        let _ = writeln!(s, "  warning: {}", d.message);
    }
}
