//! ArduPilot DataFlash (`.bin`): our own framing ([`frame`]), the payloads decoded by the
//! `ardupilot-binlog` crate, the units and multipliers of `FMTU`/`MULT` applied here (the crate
//! does not), the conventions of logs without `FMTU` ([`legacy`]), and the onboard compass
//! calibration undone.
//!
//! Messages used:
//! - magnetometer: `MAG` (instanced by `I` in newer logs), `MAG2`, `MAG3` (older logs); fields
//!   `MagX/Y/Z` (milligauss: unit `G` × multiplier `C`), `OfsX/Y/Z`, `MOfsX/Y/Z` (named
//!   `MOX/MOY/MOZ` since 4.0), `Health`;
//! - attitude: `ATT` (Roll, Pitch, Yaw in degrees; the default), `AHR2` (Q1..Q4 when present,
//!   else Roll/Pitch/Yaw), `NKQ1`/`NKQ2`/`XKQ*` (Q1..Q4: Hamilton w, x, y, z, body → NED);
//! - position: `GPS` (Status ≥ 3, Lat/Lng, Alt above mean sea level) in every historical
//!   layout (see [`legacy`]), else `POS`, else `ORGN`; UTC from the GPS week and milliseconds
//!   of week (`GWk`/`GMS`, or `Week`/`TimeMS` in 2013–2015 logs) with the leap seconds removed;
//! - regressors ([`streams`]): `CTUN.ThO` (or `ThrOut`), `RCOU` channels, `BAT`/`CURR` of every
//!   instance, `ESC` currents;
//! - parameters: `PARM`.
//!
//! Time. Messages stamped `TimeUS` (µs) or `TimeMS` (ms) use their own clock; see
//! [`legacy`] for the messages that have none.
//!
//! Calibration. `AP_Compass` rotates the raw sample into the body frame (driver rotation,
//! `COMPASS_ORIENTn` for external compasses, `AHRS_ORIENTATION` for internal ones), then corrects
//! it: `logged = M · s · (r + ofs) + mot`, with `ofs` the offsets (`COMPASS_OFSn_*`, also logged
//! per sample as `OfsX..`), `s` the scale (`COMPASS_SCALEn`, 1 when absent or 0), `M` the symmetric
//! matrix of `COMPASS_DIAn_*` (diagonal; 1 when all zero) and `COMPASS_ODIn_*` (off-diagonal),
//! and `mot` the motor compensation (logged per sample as `MOfsX..`). The reader undoes it as
//! `r = M⁻¹ (logged − mot) / s − ofs`, keeping the orientation applied so the body frame stays
//! the vehicle's FRD, and reports the parameters in [`Log::onboard_calibration`] and the
//! provenance. Instance `n` uses parameter suffix `""`, `2`, `3` for instances 0, 1, 2.
//!
//! Speed. Each message type's decoding and scaling is worked out once, from its `FMT`
//! ([`plan`]); a message then costs the decoding of its fields, and a message the reader does not
//! keep only that of its clock. The values are the crate's `decode_fields` to the bit.
//!
//! Bad input: see [`frame`]. Damaged regions are skipped and the reader resumes at the next
//! valid header; a warning says how many bytes were skipped, in how many places, and where the
//! first ones are; impossible `FMT` definitions are refused with a warning.
//!
//! Reference: ArduPilot `libraries/AP_Compass/AP_Compass_Backend.cpp` (`rotate_field`,
//! `correct_field`) and `libraries/AP_Logger/LogStructure.h` (units and multipliers).

#[cfg(feature = "bench")]
pub mod bench;
mod calibration;
pub mod frame;
pub mod gps;
pub mod legacy;
mod plan;
pub mod streams;
mod summary;

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};

use super::assemble::{self, choice, choice::Candidate, undo::ArduPilotUndo, Attitude};
use super::inspection::{Inspection, PositionSummary, Source, Stream};
use super::{align, frames, units, Format, Geodetic, Log, OnboardCalibration, ReadOptions};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use calibration::compass_index;
pub(crate) use calibration::{ardupilot_calibration, SCALE_MAX};
use plan::{Plan, Scale};
pub use summary::inspect_streams;

const MILLIGAUSS_NT: f64 = 100.0;

/// The default multipliers of ArduPilot's `MULT` ids.
fn default_multiplier(id: char) -> Option<f64> {
    Some(match id {
        '2' => 1e2,
        '1' => 1e1,
        '0' => 1.0,
        'A' => 1e-1,
        'B' => 1e-2,
        'C' => 1e-3,
        'D' => 1e-4,
        'E' => 1e-5,
        'F' => 1e-6,
        'G' => 1e-7,
        'I' => 1e-9,
        '!' => 3.6,
        '/' => 3600.0,
        _ => return None,
    })
}

/// A message type's decoded columns.
#[derive(Debug, Default, Clone)]
struct Series {
    labels: Vec<String>,
    /// The format characters, one per label.
    format: Vec<char>,
    t_s: Vec<f64>,
    /// Values per label, scaled by FMTU multipliers where known.
    cols: Vec<Vec<f64>>,
}

impl Series {
    fn col(&self, label: &str) -> Option<&Vec<f64>> {
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| &self.cols[i])
    }

    /// The first of several alternative labels that is present (old and new field names).
    fn col_any(&self, labels: &[&str]) -> Option<&Vec<f64>> {
        labels.iter().find_map(|l| self.col(l))
    }
}

#[derive(Default)]
struct Collected {
    /// By message name and instance (`I` field, 0 when absent).
    series: BTreeMap<(String, u8), Series>,
    counts: BTreeMap<String, usize>,
    params: BTreeMap<String, f64>,
    param_changes: Vec<String>,
    /// Multiplier ids per message type id.
    fmtu: BTreeMap<u8, (String, String)>,
    mult: BTreeMap<char, f64>,
    /// Message types that did not have units when their first sample came.
    no_units: Vec<String>,
    /// `message.field (unit)` of every legacy scaling applied (logs without FMTU).
    legacy_units: Vec<String>,
    /// Messages without a clock that took the time of the message before them, by name.
    borrowed_time: BTreeMap<String, usize>,
    messages: usize,
    firmware: Option<String>,
}

/// The message types decoded into series (everything is counted).
fn wanted(name: &str) -> bool {
    matches!(
        name,
        "MAG"
            | "MAG2"
            | "MAG3"
            | "ATT"
            | "AHR2"
            | "NKQ1"
            | "NKQ2"
            | "NKQ"
            | "XKQ"
            | "XKQ1"
            | "XKQ2"
            | "XKQ3"
            | "GPS"
            | "GPS2"
            | "POS"
            | "ORGN"
            | "CTUN"
            | "RCOU"
            | "ESC"
    ) || streams::is_regressor_message(name)
}

/// Up to `n` entries of a list, with "and K more".
fn first_few<T: std::fmt::Display>(items: &[T], n: usize) -> String {
    let mut s: Vec<String> = items.iter().take(n).map(|x| x.to_string()).collect();
    if items.len() > n {
        s.push(format!("and {} more", items.len() - n));
    }
    s.join("; ")
}

fn collect(bytes: &[u8], warnings: &mut Vec<Warning>) -> Result<Collected> {
    if bytes.len() < 3 || bytes[0] != frame::MAGIC[0] || bytes[1] != frame::MAGIC[1] {
        return Err(Error::new(
            ErrorKind::Format,
            "not a DataFlash log: the file does not start with the bytes A3 95",
        ));
    }
    let mut c = Collected::default();
    // First pass: the units. ArduPilot 4.x writes a message type's FMTU only some time after
    // its first messages (in a 2023 log the first MAG is at byte 27 439, its FMTU at 58 516),
    // so the units must be known before any sample is scaled.
    for m in frame::Framer::new(bytes).into_units() {
        match m {
            frame::Units::Fmtu(ty, units, mults) => {
                c.fmtu.insert(ty, (units, mults));
            }
            frame::Units::Mult(id, mu) => {
                c.mult.insert(id, mu);
            }
        }
    }
    let mut framer = frame::Framer::new(bytes);
    let mut undecodable: BTreeMap<String, usize> = BTreeMap::new();
    let mut last_t = f64::NAN;
    // One plan per message type, made when its first message comes ([`plan`]); the series in
    // the order they were first seen, found by name and instance through `index`.
    let mut plans: Vec<Option<Plan>> = (0..256).map(|_| None).collect();
    let mut store: Vec<Series> = Vec::new();
    let mut index: BTreeMap<(String, u8), usize> = BTreeMap::new();
    let mut raw: Vec<f64> = Vec::new();
    while let Some(m) = framer.next() {
        let Some(def) = framer.definition(m.msg_type) else {
            continue;
        };
        let slot = &mut plans[m.msg_type as usize];
        if !slot
            .as_ref()
            .is_some_and(|p| Arc::ptr_eq(&p.format, &def.format))
        {
            if let Some(old) = slot.take() {
                retire(old, &mut c.counts, &mut undecodable);
            }
            *slot = Some(Plan::new(
                def.format.clone(),
                def.decodable,
                wanted(&def.format.name),
            ));
        }
        let Some(plan) = slot.as_mut() else {
            continue;
        };
        c.messages += 1;
        plan.count += 1;
        if !plan.decodable {
            plan.undecodable += 1;
            continue;
        }
        match plan.kind {
            // FMT is the framer's; the units were read in the first pass.
            plan::Kind::Framing => continue,
            plan::Kind::Text => {
                if !text_message(&plan.format, m.payload, &mut c, &index) {
                    plan.undecodable += 1;
                }
                continue;
            }
            plan::Kind::Numbers => {}
        }
        let own = plan.own_time_s(m.payload);
        if let Some(t) = own {
            last_t = t;
        }
        if !plan.wanted {
            continue;
        }
        let t = match own {
            Some(t) => t,
            None => {
                *c.borrowed_time.entry(plan.format.name.clone()).or_insert(0) += 1;
                last_t
            }
        };
        plan.values_into(m.payload, &mut raw);
        let instance = plan
            .instance
            .map(|k| raw[k])
            .filter(|v| (0.0..16.0).contains(v))
            .unwrap_or(0.0) as u8;
        let feed = match plan.feeds.iter().position(|(i, _, _)| *i == instance) {
            Some(k) => k,
            None => {
                // The first message of this type and instance: find or start its series.
                let f = plan.format.clone();
                let fmtu = c.fmtu.get(&m.msg_type).cloned();
                let si = *index.entry((f.name.clone(), instance)).or_insert_with(|| {
                    let labels: &[String] = &f.labels;
                    if fmtu.is_none() {
                        c.no_units.push(f.name.clone());
                        if !f.name.starts_with("MAG") {
                            for (k, l) in labels.iter().enumerate() {
                                let ch = f.format.chars().nth(k).unwrap_or(' ');
                                if let Some((_, unit)) =
                                    legacy::scale_without_fmtu(&f.name, labels, l, ch)
                                {
                                    c.legacy_units.push(format!("{}.{l} ({unit})", f.name));
                                }
                            }
                        }
                    }
                    store.push(Series {
                        labels: labels.to_vec(),
                        format: f.format.chars().collect(),
                        cols: vec![Vec::new(); labels.len()],
                        ..Series::default()
                    });
                    store.len() - 1
                });
                let scales = field_scales(&f.name, &store[si], fmtu.as_ref(), &c.mult);
                plan.feeds.push((instance, si, scales));
                plan.feeds.len() - 1
            }
        };
        let (_, si, scales) = &plan.feeds[feed];
        let s = &mut store[*si];
        if s.cols.len() != raw.len() {
            continue;
        }
        s.t_s.push(t);
        for ((col, &x), scale) in s.cols.iter_mut().zip(&raw).zip(scales) {
            col.push(scale.apply(x));
        }
    }
    for old in plans.into_iter().flatten() {
        retire(old, &mut c.counts, &mut undecodable);
    }
    c.series = index
        .into_iter()
        .map(|(key, si)| (key, std::mem::take(&mut store[si])))
        .collect();
    if c.messages == 0 {
        return Err(Error::new(
            ErrorKind::Format,
            "the DataFlash file holds no readable message (no FMT definitions were found)",
        ));
    }
    if !framer.bad_definitions.is_empty() {
        let list: Vec<String> = framer
            .bad_definitions
            .iter()
            .map(|b| format!("byte {}: {}", b.offset, b.why))
            .collect();
        warnings.push(
            Warning::caution(
                "impossible_formats",
                format!(
                    "{} FMT definition(s) are impossible (a damaged file?): {}",
                    list.len(),
                    first_few(&list, 5)
                ),
            )
            .at(format!("byte {}", framer.bad_definitions[0].offset))
            .with("count", list.len()),
        );
    }
    if !framer.skipped.is_empty() {
        let total: usize = framer.skipped.iter().map(|s| s.bytes).sum();
        let list: Vec<String> = framer
            .skipped
            .iter()
            .map(|s| format!("{} bytes at byte {} ({})", s.bytes, s.offset, s.why))
            .collect();
        warnings.push(
            Warning::caution(
                "damaged_regions_skipped",
                format!(
                    "{total} bytes ({:.2} % of the file) in {} damaged region(s) were skipped and \
                 reading resumed at the next valid message header: {}",
                    100.0 * total as f64 / bytes.len() as f64,
                    list.len(),
                    first_few(&list, 5)
                ),
            )
            .at(format!("byte {}", framer.skipped[0].offset))
            .with("bytes", total)
            .with("regions", list.len()),
        );
    }
    if !undecodable.is_empty() {
        let n: usize = undecodable.values().sum();
        warnings.push(
            Warning::caution(
                "undecodable_messages",
                format!(
                    "{n} DataFlash messages could not be decoded and were skipped ({})",
                    undecodable
                        .iter()
                        .map(|(k, v)| format!("{k}: {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
            .with("messages", n),
        );
    }
    if !c.param_changes.is_empty() {
        warnings.push(
            Warning::caution(
                "calibration_params_changed",
                format!(
                    "compass parameters changed during the log ({}); the first values are used",
                    c.param_changes.join(", ")
                ),
            )
            .with("changes", &c.param_changes),
        );
    }
    Ok(c)
}

/// Adds a retired plan's message counts to the counts by name.
fn retire(
    plan: Plan,
    counts: &mut BTreeMap<String, usize>,
    undecodable: &mut BTreeMap<String, usize>,
) {
    let name = &plan.format.name;
    *counts.entry(name.clone()).or_insert(0) += plan.count;
    if plan.undecodable > 0 {
        *undecodable.entry(name.clone()).or_insert(0) += plan.undecodable;
    }
}

/// A `PARM` or `MSG` message: the parameters (first values; compass parameters that change once
/// the magnetometer is logging are noted) and the firmware's version line. False when the
/// payload could not be decoded (which a payload of a decodable type, whose length is the sum of
/// its fields' sizes, always can).
fn text_message(
    f: &ardupilot_binlog::MessageFormat,
    payload: &[u8],
    c: &mut Collected,
    index: &BTreeMap<(String, u8), usize>,
) -> bool {
    let Ok(values) = f.decode_fields(payload) else {
        return false;
    };
    let get = |l: &str| {
        f.labels
            .iter()
            .position(|x| x == l)
            .and_then(|k| values.get(k))
    };
    let get_f64 = |l: &str| get(l).and_then(|v| v.as_f64());
    let get_str = |l: &str| get(l).and_then(|v| v.as_str()).map(str::to_string);
    if f.name == "PARM" {
        if let (Some(n), Some(v)) = (get_str("Name"), get_f64("Value")) {
            match c.params.get(&n) {
                Some(old) if *old != v => {
                    if n.starts_with("COMPASS_") && index.contains_key(&("MAG".to_string(), 0)) {
                        c.param_changes.push(format!("{n} {old} → {v}"));
                    }
                }
                Some(_) => {}
                None => {
                    c.params.insert(n, v);
                }
            }
        }
    } else if c.firmware.is_none() {
        if let Some(msg) = get_str("Message") {
            if msg.starts_with("Ardu") || msg.contains(" V") {
                c.firmware = Some(msg);
            }
        }
    }
    true
}

/// How each field of a message type feeding `series` is scaled: by the type's FMTU multipliers
/// (the standard ids are exact decimals; `MULT` messages carry them as float32, 0.0099999998, so
/// they are used only for other ids; `-`, `?` and a multiplier of 0 mean none; `c`/`C`/`e`/`E`
/// arrive from the decoder divided by 100 already), or, without FMTU, by the firmware's
/// conventions (not for the magnetometer, whose unit the reader settles itself).
fn field_scales(
    name: &str,
    series: &Series,
    fmtu: Option<&(String, String)>,
    mult: &BTreeMap<char, f64>,
) -> Vec<Scale> {
    (0..series.cols.len())
        .map(|k| {
            let ch = series.format.get(k).copied().unwrap_or(' ');
            if let Some((_, mults)) = fmtu {
                let mu = mults.chars().nth(k).and_then(|id| {
                    default_multiplier(id)
                        .or_else(|| mult.get(&id).copied())
                        .filter(|mu| *mu != 0.0 && id != '-' && id != '?')
                });
                match mu {
                    Some(mu) if matches!(ch, 'c' | 'C' | 'e' | 'E') => Scale::Centi(mu),
                    Some(mu) => Scale::Mul(mu),
                    None => Scale::None,
                }
            } else if !series.labels[k].is_empty() && !name.starts_with("MAG") {
                legacy::scale_without_fmtu(name, &series.labels, &series.labels[k], ch)
                    .map_or(Scale::None, |(scale, _)| Scale::Legacy(scale))
            } else {
                Scale::None
            }
        })
        .collect()
}

/// Which units the reader used, for the provenance: the log's FMTU, or the firmware's
/// conventions for logs without it (with the fields that were scaled).
fn units_sentence(c: &Collected) -> String {
    if c.fmtu.is_empty() {
        format!(
            "units: the log has no FMTU (ArduPilot before 3.6), so the firmware's conventions are \
             used: MAG in milligauss, c/C/e/E fields in hundredths, L fields degrees × 1e7{}",
            if c.legacy_units.is_empty() {
                String::new()
            } else {
                format!(
                    ", and integer fields scaled by layout: {}",
                    c.legacy_units.join(", ")
                )
            }
        )
    } else {
        let missing: Vec<&String> = c.no_units.iter().filter(|n| n.starts_with("MAG")).collect();
        format!(
            "units: from the log's FMTU/MULT for {} message types{}",
            c.fmtu.len(),
            if missing.is_empty() {
                String::new()
            } else {
                format!(
                    "; without FMTU, by the firmware's conventions: {}",
                    missing
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        )
    }
}

/// Magnetometer candidates, keyed by (message, instance), in that order; usable when some of
/// the valid samples are healthy.
fn mag_candidates(c: &Collected) -> Vec<Candidate<(String, u8)>> {
    let mut out = Vec::new();
    for ((name, inst), s) in &c.series {
        if !name.starts_with("MAG") {
            continue;
        }
        let (Some(x), Some(y), Some(z)) = (s.col("MagX"), s.col("MagY"), s.col("MagZ")) else {
            continue;
        };
        let health = s.col("Health");
        let valid = (0..x.len())
            .filter(|&i| {
                x[i].is_finite()
                    && y[i].is_finite()
                    && z[i].is_finite()
                    && (x[i] != 0.0 || y[i] != 0.0 || z[i] != 0.0)
            })
            .count();
        let healthy = health
            .map(|h| h.iter().filter(|v| **v != 0.0).count())
            .unwrap_or(valid)
            .min(valid);
        out.push(Candidate {
            key: (name.clone(), *inst),
            label: if *inst == 0 {
                name.clone()
            } else {
                format!("{name}:{inst}")
            },
            description: format!("{healthy} of {} samples healthy", x.len()),
            valid,
            usable: valid > 0 && healthy > 0,
        });
    }
    out
}

/// The magnetometer `--mag-instance` names (`MAG:1`, `MAG2`, or a bare instance number: `MAG:n`
/// in new logs, `MAG`/`MAG2`/`MAG3` in old ones), else the first healthy one.
fn choose_mag(c: &Collected, options: &ReadOptions) -> Result<(String, u8)> {
    let cands = mag_candidates(c);
    let Some(first) = choice::default(&cands) else {
        return Err(Error::invalid(format!(
            "the DataFlash log has no MAG messages with MagX/MagY/MagZ; it has: {}",
            c.counts
                .iter()
                .map(|(n, k)| format!("{n} ({k})"))
                .collect::<Vec<_>>()
                .join(", ")
        )));
    };
    let Some(want) = options.mag_instance.as_deref().map(str::trim) else {
        return Ok(first);
    };
    let (name, inst) = match want.split_once(':') {
        Some((n, i)) => (n.to_ascii_uppercase(), i.parse::<u8>().ok()),
        None => match want.parse::<u8>() {
            Ok(i) if cands.iter().any(|c| c.key == ("MAG".to_string(), i)) => {
                ("MAG".to_string(), Some(i))
            }
            Ok(0) => ("MAG".to_string(), Some(0)),
            Ok(i) => (format!("MAG{}", i + 1), Some(0)),
            Err(_) => (want.to_ascii_uppercase(), None),
        },
    };
    choice::find(&cands, want, |c| {
        c.key.0 == name && inst.map(|k| k == c.key.1).unwrap_or(true)
    })
}

/// Every compass of the file (every MAG instance), each its own [`Log`], from one reading of the file.
pub fn read_each(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<Vec<(String, Result<Parsed<Log>>)>> {
    let mut warnings = Vec::new();
    let c = collect(bytes, &mut warnings)?;
    let compasses = choice::compasses(&mag_candidates(&c), |_, _| true);
    Ok(choice::build_each(
        &c,
        compasses,
        options,
        &warnings,
        |c, o, w| build_log(c, file_name, o, w),
    ))
}

/// Read a DataFlash file into a [`Log`].
pub fn read(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Log>> {
    let mut warnings = Vec::new();
    let c = collect(bytes, &mut warnings)?;
    let log = build_log(&c, file_name, options, &mut warnings)?;
    Ok(Parsed {
        value: log,
        warnings,
    })
}

/// Attitude samples (time, q) from the chosen source.
fn attitude(c: &Collected, options: &ReadOptions) -> Result<(String, Attitude)> {
    let available: Vec<String> = c
        .series
        .keys()
        .filter(|(n, _)| {
            matches!(n.as_str(), "ATT" | "AHR2") || n.starts_with("NKQ") || n.starts_with("XKQ")
        })
        .map(|(n, i)| {
            if *i == 0 {
                n.clone()
            } else {
                format!("{n}:{i}")
            }
        })
        .collect();
    let want = options
        .attitude_source
        .clone()
        .unwrap_or_else(|| "ATT".to_string());
    let (name, inst) = match want.split_once(':') {
        Some((n, i)) => (n.to_ascii_uppercase(), i.parse::<u8>().unwrap_or(0)),
        None => (want.to_ascii_uppercase(), 0),
    };
    let s = c.series.get(&(name.clone(), inst)).ok_or_else(|| {
        Error::invalid(format!(
            "the DataFlash log has no {want} messages for the attitude; attitude sources in it: {}; choose one with --attitude-source",
            if available.is_empty() { "none".to_string() } else { available.join(", ") }
        ))
    })?;
    let d = std::f64::consts::PI / 180.0;
    let mut t = Vec::new();
    let mut q = Vec::new();
    let quat = [s.col("Q1"), s.col("Q2"), s.col("Q3"), s.col("Q4")];
    let euler = [s.col("Roll"), s.col("Pitch"), s.col("Yaw")];
    for i in 0..s.t_s.len() {
        let qi = if let [Some(a), Some(b), Some(cc), Some(dd)] = quat {
            frames::q_from_components(a[i], b[i], cc[i], dd[i])
        } else if let [Some(r), Some(p), Some(y)] = euler {
            (r[i].is_finite() && p[i].is_finite() && y[i].is_finite())
                .then(|| frames::q_from_aerospace(r[i] * d, p[i] * d, y[i] * d))
        } else {
            None
        };
        if let Some(qi) = qi {
            t.push(s.t_s[i]);
            q.push(qi);
        }
    }
    let (att, dropped) = Attitude::in_time_order(t, q);
    let mut what = if quat.iter().all(|x| x.is_some()) {
        format!("{name}.Q1..Q4 (Hamilton w, x, y, z, body → NED)")
    } else {
        format!("{name}.Roll/Pitch/Yaw (degrees, z-y-x, NED)")
    };
    if dropped > 0 {
        what += &format!(" ({dropped} samples out of time order, damaged time stamps, dropped)");
    }
    Ok((what, att))
}

/// The chosen magnetometer's samples in the body frame, nT, with the onboard calibration
/// undone unless asked to keep it ([`assemble::undo`]; the parent module's docs say how), in
/// time order; the calibration undone, for [`Log::onboard_calibration`].
struct Magnetometer {
    t_s: Vec<f64>,
    body_nt: Vec<Vector3<f64>>,
    onboard: Option<OnboardCalibration>,
}

fn magnetometer(
    c: &Collected,
    (name, inst): (&str, u8),
    options: &ReadOptions,
    provenance: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> Result<Magnetometer> {
    let s = &c.series[&(name.to_string(), inst)];
    let (Some(mx), Some(my), Some(mz)) = (s.col("MagX"), s.col("MagY"), s.col("MagZ")) else {
        return Err(Error::invalid(format!(
            "message {name} has no MagX/MagY/MagZ fields"
        )));
    };
    // With FMTU, MagX is in gauss after the multiplier; without, in milligauss.
    let fmtu_applied = !c.no_units.iter().any(|n| n == name);
    let to_nt = if fmtu_applied { 1e5 } else { MILLIGAUSS_NT };
    let ofs_cols = [s.col("OfsX"), s.col("OfsY"), s.col("OfsZ")];
    // The motor compensation is `MOfsX..` before ArduPilot 4.0 and `MOX..` since.
    let mofs_cols = [
        s.col_any(&["MOfsX", "MOX"]),
        s.col_any(&["MOfsY", "MOY"]),
        s.col_any(&["MOfsZ", "MOZ"]),
    ];
    let k = compass_index(name, inst);
    let (mut cal, m, scale, ofs_param) = ardupilot_calibration(&c.params, k);
    let m_inv = m.try_inverse().unwrap_or_else(|| {
        warnings.push(Warning::caution(
            "calibration_matrix_singular",
            format!(
                "the compass matrix {} is singular; it is not undone",
                cal.source
            ),
        ));
        Matrix3::identity()
    });
    let undo = !options.keep_onboard_calibration;
    let sfx = if k == 0 {
        String::new()
    } else {
        (k + 1).to_string()
    };
    let has_ofs_params = c.params.contains_key(&format!("COMPASS_OFS{sfx}_X"));
    // ArduPilot 3.3 to 3.5 add the motor compensation before the matrix (`apply_corrections`:
    // logged = M (raw + ofs + mot)); from 3.6 after it (logged = M s (raw + ofs) + mot).
    let mot_before_matrix = c
        .firmware
        .as_deref()
        .and_then(calibration::version_of)
        .is_some_and(|v| ((3, 3)..(3, 6)).contains(&v));
    let inverse = ArduPilotUndo {
        m_inv,
        scale,
        mot_before_matrix,
    };
    let mut t = Vec::new();
    let mut mag = Vec::new();
    let mut mot_removed = false;
    let mut logged_ofs_used = false;
    // The offsets in force from each time on, where they change.
    let mut schedule: Vec<(f64, Vector3<f64>)> = Vec::new();
    for i in 0..s.t_s.len() {
        let v = Vector3::new(mx[i], my[i], mz[i]) * to_nt;
        if !(v.iter().all(|x| x.is_finite()) && s.t_s[i].is_finite()) || v == Vector3::zeros() {
            continue;
        }
        let out = if undo {
            let mot = match mofs_cols {
                [Some(a), Some(b), Some(cc)] => {
                    mot_removed = true;
                    Vector3::new(a[i], b[i], cc[i]) * to_nt
                }
                _ => Vector3::zeros(),
            };
            // The logged offsets are truncated to whole milligauss; the parameters are exact. The parameters
            // are used unless the logged ones differ by more than the truncation (a calibration
            // changed during the log).
            let ofs = match ofs_cols {
                [Some(a), Some(b), Some(cc)] => {
                    let logged = Vector3::new(a[i], b[i], cc[i]) * to_nt;
                    let param = ofs_param * MILLIGAUSS_NT;
                    if has_ofs_params && (logged - param).amax() <= 1.01 * MILLIGAUSS_NT {
                        param
                    } else {
                        logged_ofs_used = true;
                        logged
                    }
                }
                _ => ofs_param * MILLIGAUSS_NT,
            };
            if schedule.last().is_none_or(|(_, o)| *o != ofs) {
                schedule.push((s.t_s[i], ofs));
            }
            inverse.raw(&v, &mot, &ofs)
        } else {
            v
        };
        t.push(s.t_s[i]);
        mag.push(out);
    }
    // MAG messages are written in time order: a sample out of it has a damaged time stamp.
    let (keep, dropped) = align::keep_time_ordered(&mut t);
    let mag: Vec<Vector3<f64>> = align::pick(&mag, &keep);
    if dropped > 0 {
        warnings.push(
            Warning::caution(
                "samples_out_of_order",
                format!("{dropped} samples out of time order (damaged time stamps) are dropped"),
            )
            .at(format!("message {name}"))
            .with("dropped", dropped),
        );
    }
    let mut onboard = None;
    if undo {
        cal.motor_compensation_removed = mot_removed;
        if schedule.len() > 1 {
            warnings
                .push(offsets_learned(&schedule, &sfx, &c.params).at(format!("message {name}")));
            cal.offsets_in_flight_nt = schedule
                .iter()
                .map(|(t, o)| (*t, [o.x, o.y, o.z]))
                .collect();
        }
        if let ([Some(a), Some(b), Some(cc)], true) = (ofs_cols, logged_ofs_used || !has_ofs_params)
        {
            // Report the logged offsets when they are what was applied.
            let last = a.len().saturating_sub(1);
            if !a.is_empty() {
                cal.offsets_nt = [a[last] * to_nt, b[last] * to_nt, cc[last] * to_nt];
            }
        }
        provenance.push(format!(
            "magnetometer: {name}{} (logged after the onboard calibration) with the calibration undone: raw = {}, offsets {:.0}, {:.0}, {:.0} nT ({}), M diagonal {:.4}, {:.4}, {:.4}, off-diagonal {:.4}, {:.4}, {:.4} ({}DIA/ODI), scale {:.4}, motor compensation {}; orientation {} stays applied (body = FRD)",
            if inst > 0 { format!(":{inst}") } else { String::new() },
            if mot_before_matrix { "M⁻¹ logged − motor − offsets (ArduPilot 3.3–3.5: motor before the matrix)" } else { "M⁻¹ (logged − motor) / scale − offsets" },
            cal.offsets_nt[0], cal.offsets_nt[1], cal.offsets_nt[2],
            if logged_ofs_used { "logged OfsX/Y/Z per sample, as they differ from the parameters" } else { "COMPASS_OFS parameters, matching the logged OfsX/Y/Z" },
            m[(0, 0)], m[(1, 1)], m[(2, 2)], m[(0, 1)], m[(0, 2)], m[(1, 2)],
            cal.source.trim_end_matches('*').replace('*', ""),
            cal.scale,
            if mot_removed { "removed per sample (logged MOfsX/Y/Z)" } else { "not logged, not removed" },
            cal.orientation.map(|o| o.to_string()).unwrap_or_else(|| "(parameter not logged)".into())
        ));
        onboard = Some(cal);
    } else {
        provenance.push(format!(
            "magnetometer: {name} with the onboard calibration kept (as asked)"
        ));
    }
    provenance.push(format!(
        "magnetometer samples: {} at {:.2} Hz",
        t.len(),
        align::rate_hz(&t).unwrap_or(f64::NAN)
    ));
    Ok(Magnetometer {
        t_s: t,
        body_nt: mag,
        onboard,
    })
}

/// The coded `compass_offsets_learned` info: the offsets in use changed during the log
/// (`schedule`: from each time on), by how much at most from the first, and `COMPASS_LEARN`.
fn offsets_learned(
    schedule: &[(f64, Vector3<f64>)],
    sfx: &str,
    params: &BTreeMap<String, f64>,
) -> Warning {
    let first = schedule[0].1;
    let last = schedule[schedule.len() - 1].1;
    let max_change = schedule
        .iter()
        .map(|(_, o)| (o - first).norm())
        .fold(0.0, f64::max);
    let learn = params.get("COMPASS_LEARN").copied();
    Warning::info(
        "compass_offsets_learned",
        format!(
            "the compass offsets in use changed {} times during the log{} (learned in flight): from {:.0}, {:.0}, {:.0} nT at t = {:.1} s to {:.0}, {:.0}, {:.0} nT, by up to {max_change:.0} nT; the calibration is undone, and the flown calibration applied, with the offsets logged with each sample (MAG.OfsX..), not COMPASS_OFS{sfx}",
            schedule.len() - 1,
            learn.map(|l| format!(" (COMPASS_LEARN = {l})")).unwrap_or_default(),
            first.x, first.y, first.z, schedule[0].0,
            last.x, last.y, last.z,
        ),
    )
    .with("changes", schedule.len() - 1)
    .with("max_change_nt", max_change)
    .with("first_offsets_nt", [first.x, first.y, first.z])
    .with("last_offsets_nt", [last.x, last.y, last.z])
    .with("compass_learn", learn)
}

/// Position and UTC on the magnetometer times: the GPS track (with UTC from its week and
/// milliseconds of week), else the first valid `POS` or `ORGN` held for the whole log.
fn position_and_utc(
    c: &Collected,
    t: &[f64],
    options: &ReadOptions,
    provenance: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> (Option<Vec<Geodetic>>, Option<Vec<f64>>) {
    if let Some(g) = gps::fixes(c) {
        let position = assemble::position_along(&g.track, t, options, warnings);
        provenance.push(format!(
            "position: GPS, {} fixes with 3D lock (Lat/Lng degrees, Alt metres above mean sea level: 2–3 nT from the ellipsoid height){}",
            g.track.t_s.len(),
            if g.boot_time_from_t { "; boot time from the old layout's T (ms)" } else { "" }
        ));
        let utc = g.utc_offset_s().map(|off| {
            let start = t.first().copied().unwrap_or(0.0) + off;
            provenance.push(format!(
                "UTC from GPS week and milliseconds of week ({}, {} fixes; {} leap seconds removed): start {}",
                g.utc_fields.as_deref().unwrap_or("GPS"),
                g.utc_minus_boot_s.len(),
                units::leap_seconds_at_unix(start),
                units::format_iso8601(start)
            ));
            assemble::utc_along(t, off)
        });
        return (Some(position), utc);
    }
    for src in ["POS", "ORGN"] {
        let Some(p) = c.series.get(&(src.to_string(), 0)) else {
            continue;
        };
        let (Some(lat), Some(lng), Some(alt)) = (p.col("Lat"), p.col("Lng"), p.col("Alt")) else {
            continue;
        };
        if let Some(i) =
            (0..lat.len()).find(|&i| lat[i] != 0.0 && lat[i].abs() <= 90.0 && lng[i].abs() <= 360.0)
        {
            let g = Geodetic {
                lat_rad: lat[i].to_radians(),
                lon_rad: lng[i].to_radians(),
                height_m: alt[i],
            };
            provenance.push(format!(
                "position: {src} (first valid), held for the whole log"
            ));
            return (Some(vec![g; t.len()]), None);
        }
    }
    (None, None)
}

fn build_log(
    c: &Collected,
    file_name: &str,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<Log> {
    let (name, inst) = choose_mag(c, options)?;
    let mut provenance = vec![format!(
        "{file_name}: ArduPilot DataFlash{}, {} messages",
        c.firmware
            .as_ref()
            .map(|f| format!(" ({f})"))
            .unwrap_or_default(),
        c.messages
    )];
    if c.no_units.iter().any(|n| n.starts_with("MAG")) {
        warnings.push(Warning::info("mag_unit_assumed", "the log has no FMTU units for the magnetometer; MagX/Y/Z are read as milligauss (ArduPilot's unit)").at(format!("message {name}")).with("unit", "mG"));
    }
    provenance.push(units_sentence(c));
    if !c.borrowed_time.is_empty() {
        provenance.push(format!(
            "time: messages without a clock of their own took the time of the message before \
             them: {}",
            c.borrowed_time
                .iter()
                .map(|(k, v)| format!("{k} ({v})"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let mag = magnetometer(c, (&name, inst), options, &mut provenance, warnings)?;
    let (what, att) = attitude(c, options)?;
    provenance.push(att.sentence(&what));
    let (q_at, mut keep) = assemble::attitude_at(&att, &mag.t_s, options, warnings);
    let (position, utc) = position_and_utc(c, &mag.t_s, options, &mut provenance, warnings);
    let found = streams::find(c);
    let regressors = assemble::regressors(&found, &mag.t_s, options, &mut keep, &mut provenance);
    if let Some(why) = found
        .left_out
        .iter()
        .find(|w| w.contains("battery_current_a"))
    {
        warnings.push(Warning::info(
            "no_battery_current",
            format!("{why} (no current sensor?); the fit cannot use battery current"),
        ));
    }
    assemble::finish(
        assemble::Parts {
            time_s: mag.t_s,
            mag_body_nt: mag.body_nt,
            q_at,
            keep,
            position,
            utc_unix_s: utc,
            regressors,
            provenance,
            onboard_calibration: mag.onboard,
        },
        options,
        warnings,
    )
}
