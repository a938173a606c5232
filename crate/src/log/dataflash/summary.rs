//! The file summary behind `magcomp inspect` for this format: message or topic counts and
//! rates, the magnetometer and attitude candidates, calibration parameters, position and UTC,
//! the regressor streams and the units used.

use super::*;

/// The inspection of a DataFlash file: message counts, the candidates, compass parameters.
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
    let mut ins = Inspection::empty(file_name, Format::Dataflash, bytes.len());
    let mut t_min = f64::INFINITY;
    let mut t_max = f64::NEG_INFINITY;
    for (name, count) in &c.counts {
        let series: Vec<&Series> = c
            .series
            .iter()
            .filter(|((n, _), _)| n == name)
            .map(|(_, s)| s)
            .collect();
        let (first, last, fields) = match series.first() {
            Some(s) => {
                let f = s
                    .t_s
                    .iter()
                    .copied()
                    .filter(|x| x.is_finite())
                    .fold(f64::INFINITY, f64::min);
                let l = s
                    .t_s
                    .iter()
                    .copied()
                    .filter(|x| x.is_finite())
                    .fold(f64::NEG_INFINITY, f64::max);
                (
                    f.is_finite().then_some(f),
                    l.is_finite().then_some(l),
                    s.labels.clone(),
                )
            }
            None => (None, None, Vec::new()),
        };
        if let (Some(f), Some(l)) = (first, last) {
            t_min = t_min.min(f);
            t_max = t_max.max(l);
        }
        let rate = match (first, last) {
            (Some(f), Some(l)) if l > f && *count > 1 => Some((*count - 1) as f64 / (l - f)),
            _ => None,
        };
        ins.streams.push(Stream {
            name: name.clone(),
            count: *count,
            rate_hz: rate,
            first_s: first,
            last_s: last,
            fields,
        });
    }
    if t_min.is_finite() {
        ins.time_span_s = Some([t_min, t_max]);
        ins.duration_s = Some(t_max - t_min);
    }
    let chosen = choose_mag(&c, options).ok();
    for m in mag_candidates(&c) {
        let s = &c.series[&m.key];
        ins.magnetometers.push(Source {
            id: m.label,
            description: m.description,
            samples: m.valid,
            rate_hz: align::rate_hz(&s.t_s),
            selected: chosen.as_ref() == Some(&m.key),
        });
    }
    let want = options
        .attitude_source
        .clone()
        .unwrap_or_else(|| "ATT".into())
        .to_ascii_uppercase();
    for ((n, i), s) in &c.series {
        if matches!(n.as_str(), "ATT" | "AHR2") || n.starts_with("NKQ") || n.starts_with("XKQ") {
            let id = if *i == 0 {
                n.clone()
            } else {
                format!("{n}:{i}")
            };
            ins.attitude_sources.push(Source {
                selected: id == want || (*i == 0 && *n == want),
                id,
                description: if s.col("Q1").is_some() {
                    "quaternion Q1..Q4".into()
                } else {
                    "Roll/Pitch/Yaw, degrees".into()
                },
                samples: s.t_s.len(),
                rate_hz: align::rate_hz(&s.t_s),
            });
        }
    }
    for (k, v) in &c.params {
        if k.starts_with("COMPASS_") || k == "AHRS_ORIENTATION" {
            ins.parameters.insert(k.clone(), *v);
        }
    }
    if let Some(g) = gps::fixes(&c) {
        ins.position = Some(PositionSummary {
            lat_deg: g.track.lat_rad[0].to_degrees(),
            lon_deg: g.track.lon_rad[0].to_degrees(),
            height_m: g.track.height_m[0],
            samples: g.track.t_s.len(),
        });
        if let Some(off) = g.utc_offset_s() {
            ins.utc_start = Some(units::format_iso8601(t_min + off));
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
    ins.notes.push(units_sentence(&c));
    if let Some(f) = &c.firmware {
        ins.notes.push(f.clone());
    }
    Ok((ins, read))
}
