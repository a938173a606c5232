//! The file summary behind `magcomp inspect` for this format: message or topic counts and
//! rates, the magnetometer and attitude candidates, calibration parameters, position and UTC,
//! the regressor streams and the units used.

use super::*;

/// The inspection of a ULog file: every topic with counts and rates, the candidates.
/// And the file's log, or why none can be made of it, from the same reading (which costs the
/// most): the reader's warnings go to `warnings` and with the log.
pub fn inspect_streams(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<(Inspection, Result<Parsed<Log>>)> {
    let (c, read) = crate::log::inspection::collect_and_build(
        warnings,
        |w| collect(bytes, w),
        |c, w| build_log(c, file_name, options, w),
    )?;
    let mut ins = Inspection::empty(file_name, Format::Ulog, bytes.len());
    let mut t_min = f64::INFINITY;
    let mut t_max = f64::NEG_INFINITY;
    for ((name, inst), (count, first, last, fields)) in &c.streams {
        let rate = if *count > 1 && last > first {
            Some((*count - 1) as f64 / (last - first))
        } else {
            None
        };
        if first.is_finite() {
            t_min = t_min.min(*first);
            t_max = t_max.max(*last);
        }
        ins.streams.push(Stream {
            name: format!("{name}:{inst}"),
            count: *count,
            rate_hz: rate,
            first_s: first.is_finite().then_some(*first),
            last_s: last.is_finite().then_some(*last),
            fields: fields.iter().take(40).cloned().collect(),
        });
    }
    if t_min.is_finite() {
        ins.time_span_s = Some([t_min, t_max]);
        ins.duration_s = Some(t_max - t_min);
    }
    let chosen = choose_mag(&c, options).ok();
    for m in mag_candidates(&c) {
        let s = &c.series[&(m.key.topic, m.key.instance)];
        ins.magnetometers.push(Source {
            id: m.label,
            description: m.description,
            samples: m.valid,
            rate_hz: align::rate_hz(&s.t_s),
            selected: chosen == Some(m.key),
        });
    }
    for ((k, inst), s) in &c.series {
        if *k == topic_index("vehicle_attitude") {
            ins.attitude_sources.push(Source {
                id: format!("vehicle_attitude:{inst}"),
                description: "estimator attitude q (FRD → NED)".into(),
                samples: s.t_s.len(),
                rate_hz: align::rate_hz(&s.t_s),
                selected: *inst == 0
                    && options
                        .attitude_source
                        .as_deref()
                        .map(|a| a == "vehicle_attitude" || a == "vehicle_attitude:0")
                        .unwrap_or(true),
            });
        }
    }
    for (k, v) in &c.params {
        if k.starts_with("CAL_MAG") || k == "SENS_BOARD_ROT" || k.starts_with("SENS_MAG") {
            ins.parameters.insert(k.clone(), *v);
        }
    }
    if let Some(g) = c.series.get(&(topic_index("vehicle_gps_position"), 0)) {
        let valid: Vec<usize> = (0..g.t_s.len()).filter(|&i| g.cols[5][i] >= 3.0).collect();
        if let Some(&i) = valid.first() {
            ins.position = Some(PositionSummary {
                lat_deg: g.cols[0][i] * 1e-7,
                lon_deg: g.cols[1][i] * 1e-7,
                height_m: if g.present[3] {
                    g.cols[3][i]
                } else {
                    g.cols[2][i]
                } * 1e-3,
                samples: valid.len(),
            });
            if g.cols[4][i] > 1e15 {
                ins.utc_start = Some(units::format_iso8601(
                    g.cols[4][i] * 1e-6 - g.t_s[i] + t_min,
                ));
            }
        }
    }
    let found = streams::find(&c);
    ins.notes.push(format!(
        "regressor streams: {}",
        if found.streams.is_empty() {
            "none".to_string()
        } else {
            found
                .streams
                .iter()
                .map(|s| format!("{} ({})", s.name, s.source))
                .collect::<Vec<_>>()
                .join(", ")
        }
    ));
    if !found.left_out.is_empty() {
        ins.notes.push(format!(
            "regressors left out: {}",
            found.left_out.join("; ")
        ));
    }
    ins.notes.push(UNITS_SENTENCE.to_string());
    if let Some(v) = c.ver_sw_release {
        ins.notes.push(format!(
            "PX4 {}{}",
            version_text(v),
            c.info
                .get("ver_hw")
                .map(|h| format!(" on {h}"))
                .unwrap_or_default()
        ));
    }
    Ok((ins, read))
}
