//! The DataFlash streams offered as interference regressors, with their names and units.
//!
//! | regressor | unit | from |
//! | --- | --- | --- |
//! | `battery_current_a` | A | the first battery: `BAT` instance 0 (`BAT.Curr`), else `CURR.Curr` (centiamperes in logs before 3.4, see [`super::legacy`]) |
//! | `bat{N}_current_a` | A | battery N ≥ 2: `BAT` instance N−1, or the messages `BAT{N}` / `CURR{N}` of 3.5–3.6 logs |
//! | `throttle` | 0–1 | Copter `CTUN.ThO` (float, 3.3+), or the older `CTUN.ThrOut` (0…1000), else `CURR.ThrOut`/`CURR.Throttle` (0…1000) |
//! | `rcou_c{N}_us` | µs | `RCOU.C{N}` (older `Ch{N}`, `Chan{N}`): servo/ESC output pulse widths |
//! | `battery_voltage_v` | V | the first battery's `Volt`, only when `COMPASS_PMOT_EN = 1` (per-motor compensation multiplies it) |
//! | `esc{N}_current_a` | A | `ESC` instance N−1 (`ESC.Curr`, 4.0+), or the messages `ESC{N}` of 3.x |
//!
//! `battery_current_a` and `throttle` are the names the estimator looks for; they follow
//! [`Coverage::CutGaps`], every other stream [`Coverage::NanInGaps`] (see [`super::align`]).
//! Streams that [`align::screen`] finds of no use (constant over the log, a throttle outside
//! 0–1) are left out, and the provenance says so. Plane's `CTUN.ThrOut` is a percentage and is
//! not taken: only the Copter layouts of `CTUN` (with `ThI`/`ThrIn`) give `throttle`.

use super::{Collected, Series};
use crate::log::align::{self, Coverage, RegressorStream};
pub use crate::log::assemble::Found;

/// `("ESC", Some(3))` for `ESC3`, `("BAT", None)` for `BAT`.
fn split_number(name: &str) -> (&str, Option<usize>) {
    let k = name
        .find(|c: char| c.is_ascii_digit())
        .unwrap_or(name.len());
    (&name[..k], name[k..].parse().ok())
}

/// Whether a message type feeds a regressor (so the reader keeps its samples).
pub fn is_regressor_message(name: &str) -> bool {
    matches!(split_number(name).0, "BAT" | "CURR" | "ESC") || name == "CTUN" || name == "RCOU"
}

fn push(
    found: &mut Found,
    name: String,
    source: String,
    s: &Series,
    values: &[f64],
    coverage: Coverage,
) {
    let stream = RegressorStream {
        name,
        source,
        t_s: s.t_s.clone(),
        values: values.to_vec(),
        coverage,
    };
    match align::screen(&stream) {
        Some(why) => found.left_out.push(why),
        None => found.streams.push(stream),
    }
}

/// The regressor streams of a DataFlash log, primary ones first.
pub(super) fn find(c: &Collected) -> Found {
    let mut found = Found {
        streams: Vec::new(),
        left_out: Vec::new(),
    };
    // Batteries: (battery number from 1, source, series).
    let mut batteries: Vec<(usize, String, &Series)> = Vec::new();
    for ((name, inst), s) in &c.series {
        let (base, num) = split_number(name);
        if !matches!(base, "BAT" | "CURR") || s.col("Curr").is_none() {
            continue;
        }
        let n = match num {
            Some(k) => k,
            None => *inst as usize + 1,
        };
        let source = if num.is_none() && s.labels.iter().any(|l| l == "Instance" || l == "I") {
            format!("{name}[{inst}].Curr")
        } else {
            format!("{name}.Curr")
        };
        // BAT is preferred over CURR for the same battery.
        if batteries
            .iter()
            .any(|(k, src, _)| *k == n && src.starts_with("BAT"))
        {
            continue;
        }
        batteries.retain(|(k, _, _)| *k != n);
        batteries.push((n, source, s));
    }
    batteries.sort_by_key(|(n, _, _)| *n);
    // The first battery's voltage, which ArduPilot's per-motor compass compensation multiplies
    // (`Compass_PerMotor::scaled_output`); offered only when that compensation is enabled.
    if c.params.get("COMPASS_PMOT_EN") == Some(&1.0) {
        if let Some((_, source, s)) = batteries.first() {
            if let Some(v) = s.col_any(&["Volt", "Vcc"]) {
                let source = source.replace(".Curr", ".Volt");
                push(
                    &mut found,
                    "battery_voltage_v".into(),
                    source,
                    s,
                    v,
                    Coverage::NanInGaps,
                );
            }
        }
    }
    for (n, source, s) in &batteries {
        let name = if *n == 1 {
            "battery_current_a".to_string()
        } else {
            format!("bat{n}_current_a")
        };
        let coverage = if *n == 1 {
            Coverage::CutGaps
        } else {
            Coverage::NanInGaps
        };
        if let Some(v) = s.col("Curr") {
            push(&mut found, name, source.clone(), s, v, coverage);
        }
    }
    // Throttle: Copter's CTUN (ThI/ThrIn marks the Copter layout), else the old CURR.
    let ctun = c
        .series
        .get(&("CTUN".to_string(), 0))
        .filter(|s| s.col_any(&["ThI", "ThrIn"]).is_some());
    let throttle = ctun
        .and_then(|s| {
            ["ThO", "ThrOut"]
                .iter()
                .find_map(|l| s.col(l).map(|v| (s, format!("CTUN.{l}"), v)))
        })
        .or_else(|| {
            c.series.get(&("CURR".to_string(), 0)).and_then(|s| {
                ["ThrOut", "Throttle"]
                    .iter()
                    .find_map(|l| s.col(l).map(|v| (s, format!("CURR.{l}"), v)))
            })
        });
    if let Some((s, source, v)) = throttle {
        push(
            &mut found,
            "throttle".into(),
            source,
            s,
            v,
            Coverage::CutGaps,
        );
    }
    // Servo and ESC outputs.
    if let Some(s) = c.series.get(&("RCOU".to_string(), 0)) {
        for (k, label) in s.labels.iter().enumerate() {
            let ch = label
                .strip_prefix("Chan")
                .or_else(|| label.strip_prefix("Ch"))
                .or_else(|| label.strip_prefix('C'))
                .and_then(|n| n.parse::<usize>().ok());
            if let Some(ch) = ch {
                push(
                    &mut found,
                    format!("rcou_c{ch}_us"),
                    format!("RCOU.{label}"),
                    s,
                    &s.cols[k],
                    Coverage::NanInGaps,
                );
            }
        }
    }
    for ((name, inst), s) in &c.series {
        let (base, num) = split_number(name);
        if base != "ESC" {
            continue;
        }
        let Some(v) = s.col("Curr") else {
            continue;
        };
        let (n, source) = match num {
            Some(k) => (k, format!("{name}.Curr")),
            None => (*inst as usize + 1, format!("ESC[{inst}].Curr")),
        };
        push(
            &mut found,
            format!("esc{n}_current_a"),
            source,
            s,
            v,
            Coverage::NanInGaps,
        );
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(split_number("ESC3"), ("ESC", Some(3)));
        assert_eq!(split_number("BAT"), ("BAT", None));
        assert!(is_regressor_message("BAT2"));
        assert!(is_regressor_message("CURR"));
        assert!(!is_regressor_message("CTUNX"));
        assert!(!is_regressor_message("MAG"));
    }
}
