//! The ULog topics offered as interference regressors, with their names and units.
//!
//! | regressor | unit | from |
//! | --- | --- | --- |
//! | `battery_current_a` | A | `battery_status:0.current_a` |
//! | `bat{N}_current_a` | A | `battery_status:{N−1}.current_a`, N ≥ 2 |
//! | `throttle` | 0–1 | `actuator_controls_0.control[3]` (PX4 ≤ 1.13), else `−vehicle_thrust_setpoint.xyz[2]` (multicopter thrust points up, −z in FRD) |
//! | `thrust_x`, `thrust_y`, `thrust_z` | normalised, −1…1 | `vehicle_thrust_setpoint.xyz[0..2]` (FRD body) |
//! | `actuator_motor_{N}` | normalised, 0…1 | `actuator_motors.control[N−1]` (PX4 ≥ 1.14 control allocation) |
//! | `actuator_output_{N}` | as PX4 logs it (PWM µs for PWM outputs) | `actuator_outputs:0.output[N−1]`, N ≤ `noutputs`; instance `i` > 0 gives `actuator_output{i}_{N}` |
//! | `esc{N}_current_a` | A | `esc_status.esc[N−1].esc_current`, N ≤ `esc_count` |
//!
//! Numbering is 1-based, as ArduPilot's `RCOU.C{N}` and PX4's parameter names
//! (`PWM_MAIN_FUNC{N}`) count outputs. `battery_current_a` and `throttle` are the names the
//! estimator looks for and follow [`Coverage::CutGaps`]; the others [`Coverage::NanInGaps`].
//! Streams that [`align::screen`] finds of no use (constant, a throttle outside 0–1) are left
//! out, and the provenance says so.

use super::{topic_index, Collected, Series, TOPICS};
use crate::log::align::{self, Coverage, RegressorStream};
pub use crate::log::assemble::Found;

/// A field of a topic's series, when the topic's format had it.
fn col<'a>(s: &'a Series, topic: &str, field: &str) -> Option<&'a Vec<f64>> {
    let fields = TOPICS.iter().find(|(t, _)| *t == topic)?.1;
    let k = fields.iter().position(|f| *f == field)?;
    s.present
        .get(k)
        .copied()
        .unwrap_or(false)
        .then(|| &s.cols[k])
}

/// The instances of a topic, in order.
fn instances<'a>(c: &'a Collected, topic: &str) -> Vec<(u8, &'a Series)> {
    let t = topic_index(topic);
    c.series
        .iter()
        .filter(|((k, _), _)| *k == t)
        .map(|((_, i), s)| (*i, s))
        .collect()
}

/// The largest finite value of a count field (`noutputs`, `esc_count`), if any.
fn max_count(s: &Series, topic: &str, field: &str) -> Option<usize> {
    col(s, topic, field)?
        .iter()
        .copied()
        .filter(|v| v.is_finite() && *v >= 0.0)
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        .map(|v| v as usize)
}

struct Adder<'a> {
    found: &'a mut Found,
}

impl Adder<'_> {
    fn add(&mut self, name: String, source: String, s: &Series, v: Vec<f64>, cov: Coverage) {
        let stream = RegressorStream {
            name,
            source,
            t_s: s.t_s.clone(),
            values: v,
            coverage: cov,
        };
        match align::screen(&stream) {
            Some(why) => self.found.left_out.push(why),
            None => self.found.streams.push(stream),
        }
    }
}

/// The regressor streams of a ULog, primary ones first.
pub(super) fn find(c: &Collected) -> Found {
    let mut found = Found {
        streams: Vec::new(),
        left_out: Vec::new(),
    };
    let mut a = Adder { found: &mut found };
    for (i, s) in instances(c, "battery_status") {
        if let Some(v) = col(s, "battery_status", "current_a") {
            let (name, cov) = if i == 0 {
                ("battery_current_a".to_string(), Coverage::CutGaps)
            } else {
                (
                    format!("bat{}_current_a", i as usize + 1),
                    Coverage::NanInGaps,
                )
            };
            a.add(
                name,
                format!("battery_status:{i}.current_a"),
                s,
                v.clone(),
                cov,
            );
        }
    }
    // Throttle: the old actuator controls, else the thrust setpoint.
    let controls = instances(c, "actuator_controls_0")
        .into_iter()
        .find(|(i, _)| *i == 0)
        .and_then(|(_, s)| col(s, "actuator_controls_0", "control[3]").map(|v| (s, v)));
    let thrust = instances(c, "vehicle_thrust_setpoint")
        .into_iter()
        .find(|(i, _)| *i == 0)
        .map(|(_, s)| s);
    if let Some((s, v)) = controls {
        a.add(
            "throttle".into(),
            "actuator_controls_0.control[3]".into(),
            s,
            v.clone(),
            Coverage::CutGaps,
        );
    } else if let Some(s) = thrust {
        if let Some(z) = col(s, "vehicle_thrust_setpoint", "xyz[2]") {
            a.add(
                "throttle".into(),
                "−vehicle_thrust_setpoint.xyz[2]".into(),
                s,
                z.iter().map(|x| -x).collect(),
                Coverage::CutGaps,
            );
        }
    }
    if let Some(s) = thrust {
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let field = format!("xyz[{k}]");
            if let Some(v) = col(s, "vehicle_thrust_setpoint", &field) {
                a.add(
                    format!("thrust_{axis}"),
                    format!("vehicle_thrust_setpoint.{field}"),
                    s,
                    v.clone(),
                    Coverage::NanInGaps,
                );
            }
        }
    }
    for (i, s) in instances(c, "actuator_motors") {
        for k in 0..12 {
            let field = format!("control[{k}]");
            if let Some(v) = col(s, "actuator_motors", &field) {
                // Unused motors are logged as NaN throughout; `screen` leaves them out.
                if v.iter().all(|x| x.is_nan()) {
                    continue;
                }
                let name = if i == 0 {
                    format!("actuator_motor_{}", k + 1)
                } else {
                    format!("actuator_motor{i}_{}", k + 1)
                };
                a.add(
                    name,
                    format!("actuator_motors:{i}.{field}"),
                    s,
                    v.clone(),
                    Coverage::NanInGaps,
                );
            }
        }
    }
    for (i, s) in instances(c, "actuator_outputs") {
        let n = max_count(s, "actuator_outputs", "noutputs")
            .unwrap_or(16)
            .min(16);
        for k in 0..n {
            let field = format!("output[{k}]");
            if let Some(v) = col(s, "actuator_outputs", &field) {
                let name = if i == 0 {
                    format!("actuator_output_{}", k + 1)
                } else {
                    format!("actuator_output{i}_{}", k + 1)
                };
                a.add(
                    name,
                    format!("actuator_outputs:{i}.{field}"),
                    s,
                    v.clone(),
                    Coverage::NanInGaps,
                );
            }
        }
    }
    for (i, s) in instances(c, "esc_status") {
        if i != 0 {
            continue;
        }
        let n = max_count(s, "esc_status", "esc_count").unwrap_or(8).min(8);
        for k in 0..n {
            let field = format!("esc[{k}].esc_current");
            if let Some(v) = col(s, "esc_status", &field) {
                a.add(
                    format!("esc{}_current_a", k + 1),
                    format!("esc_status.{field}"),
                    s,
                    v.clone(),
                    Coverage::NanInGaps,
                );
            }
        }
    }
    found
}
