//! PX4 ULog (`.ulg`) through the `px4-ulog` crate's streaming parser.
//!
//! Streams used (topic field names as PX4 logs them):
//! - magnetometer: `vehicle_magnetometer.magnetometer_ga[0..2]` (calibrated, body frame; the
//!   default), `sensor_mag.{x,y,z}` per instance with `device_id` and `is_external`, or older
//!   logs' `sensor_combined.magnetometer_ga[0..2]`; gauss, converted to nT (1 G = 1e5 nT);
//! - attitude: `vehicle_attitude.q[0..3]`, Hamilton `w, x, y, z`, FRD body → NED;
//! - position and UTC: `vehicle_gps_position` (`lat`, `lon` × 1e-7 deg, `alt_ellipsoid` mm,
//!   `time_utc_usec`) or `vehicle_global_position` (`lat`, `lon` deg, `alt` m);
//! - regressors ([`streams`]): `battery_status.current_a` of every instance,
//!   `vehicle_thrust_setpoint.xyz`, `actuator_controls_0.control[3]`, `actuator_motors.control`,
//!   `actuator_outputs.output`, `esc_status.esc[k].esc_current`;
//! - parameters: `CAL_MAGn_ID`, `_ROT`, `_XOFF.._ZOFF`, `_XSCALE.._ZSCALE`, `_XODIAG.._ZODIAG`.
//!
//! Calibration. PX4 corrects a magnetometer as `c = R · S · (m − o)` (PX4 ≥ 1.12
//! `calibration::Magnetometer::Correct`; in 1.11 the driver subtracts `o` and scales by the
//! diagonal of `S`, and the sensors module rotates by `R`, the same composition), with `o` the
//! offsets, `S` the symmetric scale matrix of `XSCALE..`/`XODIAG..` and `R` the rotation
//! `CAL_MAGn_ROT` (the board rotation for internal sensors). To fit raw data in the body frame,
//! a calibrated topic is undone as `R (S⁻¹ Rᵀ c + o)`: the rotation stays applied, so the body
//! frame is FRD as the attitude expects and a wrong `CAL_MAGn_ROT` shows up as a disagreement
//! between the field and the attitude (see [`super::inspect`](mod@super::inspect)). `sensor_mag` samples are rotated
//! by `R` into the body frame; for PX4 < 1.12 they are already offset-corrected and are undone
//! the same way.
//!
//! Online bias. From PX4 1.13 `vehicle_magnetometer = Correct(sensor_mag) − b` ([`online_bias`]).
//! By default such a log is read from `sensor_mag` of the device `vehicle_magnetometer:0`
//! publishes (the raw field, without `b`), `b` is recovered from the two and kept with the
//! calibration the vehicle flew ([`OnboardCalibration::online_bias_nt`]); a
//! `vehicle_magnetometer` asked for is undone with `b` added back, `R (S⁻¹ Rᵀ (c + b) + o)`. Where
//! no `sensor_mag` of the device is logged, `b` stays in the raw field and a coded caution says
//! so.
//!
//! Bad input: the byte stream is first walked message by message; the walk stops at a truncated
//! or malformed message (a warning says at which byte and how much was lost), and only the intact
//! part is handed to the parser, which keeps the parser's own assumptions from ever panicking.
//!
//! Reference: PX4 User Guide, "ULog File Format"; PX4-Autopilot `src/lib/sensor_calibration`.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use px4_ulog::stream_parser::model::{DataMessage, FlattenedFieldType, ParameterMessage};
use px4_ulog::stream_parser::LogParser;

use super::assemble::{self, choice, choice::Candidate, undo::Px4Undo, Attitude, Track};
use super::inspection::{Inspection, PositionSummary, Source, Stream};
use super::{align, frames, units, Format, Geodetic, Log, OnboardCalibration, ReadOptions};
use crate::error::{Error, ErrorKind, Parsed, Result, Warning};

mod calibration;
mod online_bias;
pub mod streams;
mod summary;
pub mod walk;

use calibration::cal_index;
pub(crate) use calibration::px4_calibration;
pub use calibration::rotation_matrix;
pub use summary::inspect_streams;

use walk::{Skipped, Walker};

pub(crate) const MAGIC: [u8; 7] = [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35];
const GAUSS_TO_NT: f64 = 1e5;
/// The units the reader applies: ULog fields have the units of their uORB message definitions,
/// so nothing is guessed.
const UNITS_SENTENCE: &str = "units: fixed by the uORB message definitions (nothing guessed): \
    magnetometer gauss (× 1e5 → nT), vehicle_gps_position lat/lon degrees × 1e7 and altitudes mm, \
    vehicle_global_position lat/lon degrees and altitudes m, time stamps µs since boot, \
    time_utc_usec µs since 1970, currents A";

/// The largest magnetometer reading taken as a measurement, gauss.
const MAX_PLAUSIBLE_GAUSS: f64 = 100.0;

/// The fields read from each topic of interest.
const TOPICS: &[(&str, &[&str])] = &[
    (
        "vehicle_magnetometer",
        &[
            "magnetometer_ga[0]",
            "magnetometer_ga[1]",
            "magnetometer_ga[2]",
            "device_id",
            "timestamp_sample",
        ],
    ),
    (
        "sensor_mag",
        &[
            "x",
            "y",
            "z",
            "device_id",
            "is_external",
            "error_count",
            "timestamp_sample",
        ],
    ),
    (
        "sensor_combined",
        &[
            "magnetometer_ga[0]",
            "magnetometer_ga[1]",
            "magnetometer_ga[2]",
        ],
    ),
    ("vehicle_attitude", &["q[0]", "q[1]", "q[2]", "q[3]"]),
    (
        "vehicle_gps_position",
        &[
            "lat",
            "lon",
            "alt",
            "alt_ellipsoid",
            "time_utc_usec",
            "fix_type",
        ],
    ),
    (
        "vehicle_global_position",
        &["lat", "lon", "alt", "alt_ellipsoid"],
    ),
    ("battery_status", &["current_a"]),
    ("sensor_selection", &["mag_device_id"]),
    ("vehicle_thrust_setpoint", &["xyz[0]", "xyz[1]", "xyz[2]"]),
    ("actuator_controls_0", &["control[3]"]),
    (
        "actuator_motors",
        &[
            "control[0]",
            "control[1]",
            "control[2]",
            "control[3]",
            "control[4]",
            "control[5]",
            "control[6]",
            "control[7]",
            "control[8]",
            "control[9]",
            "control[10]",
            "control[11]",
        ],
    ),
    (
        "actuator_outputs",
        &[
            "output[0]",
            "output[1]",
            "output[2]",
            "output[3]",
            "output[4]",
            "output[5]",
            "output[6]",
            "output[7]",
            "output[8]",
            "output[9]",
            "output[10]",
            "output[11]",
            "output[12]",
            "output[13]",
            "output[14]",
            "output[15]",
            "noutputs",
        ],
    ),
    (
        "esc_status",
        &[
            "esc[0].esc_current",
            "esc[1].esc_current",
            "esc[2].esc_current",
            "esc[3].esc_current",
            "esc[4].esc_current",
            "esc[5].esc_current",
            "esc[6].esc_current",
            "esc[7].esc_current",
            "esc_count",
        ],
    ),
];

/// One topic instance's samples: time in seconds and the requested fields (NaN when absent).
#[derive(Debug, Default, Clone)]
struct Series {
    t_s: Vec<f64>,
    cols: Vec<Vec<f64>>,
    present: Vec<bool>,
}

/// Per registered msg_id: what to decode.
struct Decoder {
    series_key: Option<(usize, u8)>,
    fields: Vec<Option<(usize, FlattenedFieldType)>>,
    ts: Option<usize>,
    /// The topic instance, its field names, and its count and first and last times so far.
    stream_key: (String, u8),
    field_names: Vec<String>,
    count: usize,
    first_s: f64,
    last_s: f64,
}

/// Everything collected from one pass over the file.
#[derive(Default)]
struct Collected {
    series: BTreeMap<(usize, u8), Series>,
    /// Counts, first and last timestamps and field names of every topic instance.
    streams: BTreeMap<(String, u8), (usize, f64, f64, Vec<String>)>,
    params: BTreeMap<String, f64>,
    param_changes: Vec<String>,
    info: BTreeMap<String, String>,
    ver_sw_release: Option<u32>,
    /// Logger dropouts: (time of the last data message before it, duration in ms).
    dropouts: Vec<(f64, u16)>,
}

fn read_value(data: &[u8], offset: usize, t: &FlattenedFieldType) -> f64 {
    let get = |n: usize| data.get(offset..offset + n);
    macro_rules! le {
        ($ty:ty, $n:expr) => {
            get($n)
                .and_then(|b| b.try_into().ok())
                .map(|a: [u8; $n]| <$ty>::from_le_bytes(a) as f64)
                .unwrap_or(f64::NAN)
        };
    }
    match t {
        FlattenedFieldType::Int8 => le!(i8, 1),
        FlattenedFieldType::UInt8 | FlattenedFieldType::Char => le!(u8, 1),
        FlattenedFieldType::Bool => le!(u8, 1),
        FlattenedFieldType::Int16 => le!(i16, 2),
        FlattenedFieldType::UInt16 => le!(u16, 2),
        FlattenedFieldType::Int32 => le!(i32, 4),
        FlattenedFieldType::UInt32 => le!(u32, 4),
        FlattenedFieldType::Int64 => le!(i64, 8),
        FlattenedFieldType::UInt64 => le!(u64, 8),
        FlattenedFieldType::Float => le!(f32, 4),
        FlattenedFieldType::Double => le!(f64, 8),
    }
}

pub(crate) fn is_primitive(t: &str) -> bool {
    matches!(
        t,
        "int8_t"
            | "uint8_t"
            | "int16_t"
            | "uint16_t"
            | "int32_t"
            | "uint32_t"
            | "int64_t"
            | "uint64_t"
            | "float"
            | "double"
            | "bool"
            | "char"
    )
}

/// One pass over the file collecting the topics of interest and per-topic statistics.
fn collect(bytes: &[u8], warnings: &mut Vec<Warning>) -> Result<Collected> {
    if bytes.len() < 16 || bytes[..7] != MAGIC {
        return Err(Error::new(
            ErrorKind::Format,
            "not a ULog file: the first bytes are not the ULog magic 'ULog\\x01\\x12\\x35'",
        ));
    }
    let mut c = Collected::default();
    let mut decoders: Vec<Option<Decoder>> = Vec::new();
    let mut parse_error: Option<(usize, String)> = None;
    let mut refused = 0usize;
    let skipped: Vec<Skipped>;
    let mut bad_formats: Vec<String> = Vec::new();
    // The time of the last data message, where a dropout happened.
    let last_t = std::cell::Cell::new(f64::NAN);
    {
        let series = &mut c.series;
        let mut on_data = |m: &DataMessage| {
            let id = m.msg_id as usize;
            if id >= decoders.len() {
                decoders.resize_with(id + 1, || None);
            }
            if decoders[id].is_none() {
                let name = m.flattened_format.message_name();
                let topic = TOPICS.iter().position(|(t, _)| *t == name);
                let lookup = |field: &str| {
                    m.flattened_format
                        .fields
                        .iter()
                        .find(|f| f.flattened_field_name == field)
                        .map(|f| (f.offset as usize, f.field_type.clone()))
                };
                let fields = match topic {
                    Some(k) => TOPICS[k].1.iter().map(|f| lookup(f)).collect(),
                    None => Vec::new(),
                };
                let ts = m
                    .flattened_format
                    .timestamp_field
                    .as_ref()
                    .map(|t| t.offset as usize);
                decoders[id] = Some(Decoder {
                    series_key: topic.map(|k| (k, m.multi_id.value())),
                    fields,
                    ts,
                    stream_key: (name.to_string(), m.multi_id.value()),
                    field_names: m
                        .flattened_format
                        .fields
                        .iter()
                        .map(|f| f.flattened_field_name.clone())
                        .filter(|f| !f.starts_with("_padding"))
                        .collect(),
                    count: 0,
                    first_s: f64::NAN,
                    last_s: f64::NAN,
                });
            }
            let Some(d) = decoders[id].as_mut() else {
                return;
            };
            let t_s = match d.ts {
                Some(o) => read_value(m.data, o, &FlattenedFieldType::UInt64) * 1e-6,
                None => f64::NAN,
            };
            d.count += 1;
            if d.count == 1 {
                d.first_s = t_s;
            }
            d.last_s = t_s;
            if t_s.is_finite() {
                last_t.set(t_s);
            }
            if let Some(key) = d.series_key {
                let s = series.entry(key).or_insert_with(|| Series {
                    cols: vec![Vec::new(); d.fields.len()],
                    present: d.fields.iter().map(|f| f.is_some()).collect(),
                    ..Series::default()
                });
                if s.cols.len() != d.fields.len() {
                    return;
                }
                s.t_s.push(t_s);
                for (k, f) in d.fields.iter().enumerate() {
                    s.cols[k].push(match f {
                        Some((o, ty)) => read_value(m.data, *o, ty),
                        None => f64::NAN,
                    });
                }
            }
        };
        let params = &mut c.params;
        let changes = &mut c.param_changes;
        let mut on_param = |p: &ParameterMessage| {
            let (name, value, stage) = match p {
                ParameterMessage::Float(n, v, s) => (*n, *v as f64, s),
                ParameterMessage::Int32(n, v, s) => (*n, *v as f64, s),
            };
            if *stage == px4_ulog::stream_parser::LogStage::Data {
                if name.starts_with("CAL_MAG") && params.get(name) != Some(&value) {
                    changes.push(format!("{name} = {value}"));
                }
                // The first value stays: it is the one the data before the change was made with.
                params.entry(name.to_string()).or_insert(value);
            } else {
                params.insert(name.to_string(), value);
            }
        };
        let info = &mut c.info;
        let ver = &mut c.ver_sw_release;
        let mut on_info = |m: &px4_ulog::stream_parser::model::InfoMessage| {
            if m.type_str.starts_with("char") {
                info.insert(
                    m.key.to_string(),
                    String::from_utf8_lossy(m.value).to_string(),
                );
            } else if m.key == "ver_sw_release" && m.value.len() >= 4 {
                *ver = Some(u32::from_le_bytes([
                    m.value[0], m.value[1], m.value[2], m.value[3],
                ]));
            } else if m.key == "time_ref_utc" && m.value.len() >= 4 {
                let v = i32::from_le_bytes([m.value[0], m.value[1], m.value[2], m.value[3]]);
                info.insert("time_ref_utc".into(), v.to_string());
            }
        };
        let dropouts = &mut c.dropouts;
        let last_t = &last_t;
        let mut on_dropout = |d: &px4_ulog::stream_parser::model::DropoutMessage| {
            dropouts.push((last_t.get(), d.duration_ms));
        };
        let mut parser = LogParser::default();
        parser.set_data_message_callback(&mut on_data);
        parser.set_parameter_message_callback(&mut on_param);
        parser.set_info_message_callback(&mut on_info);
        parser.set_dropout_message_callback(&mut on_dropout);
        // Each sound message is handed to the parser on its own, so that one it refuses (a
        // data message of the wrong size, say) costs only that message.
        if let Err(e) = parser.consume_bytes(&bytes[..16]) {
            return Err(Error::new(
                ErrorKind::Format,
                format!("the ULog header could not be parsed: {}", e.description),
            ));
        }
        let mut walker = Walker::new(bytes);
        // Format definitions wait until the definitions section ends, so that the ones the
        // parser could not flatten (which would fail the whole file) are held back.
        let mut pending: Vec<(usize, usize)> = Vec::new();
        let mut flushed = false;
        let mut feed = |at: usize, len: usize, parser: &mut LogParser| {
            if let Err(e) = parser.consume_bytes(&bytes[at..at + len]) {
                parser.clear_leftover();
                refused += 1;
                if parse_error.is_none() {
                    // The parser's messages can carry a whole format dump: keep the start.
                    let d: String = e.description.chars().take(160).collect();
                    parse_error = Some((at, d));
                }
            }
        };
        let mut flush =
            |pending: &mut Vec<(usize, usize)>,
             parser: &mut LogParser,
             feed: &mut dyn FnMut(usize, usize, &mut LogParser)| {
                let payloads: Vec<&[u8]> = pending
                    .iter()
                    .map(|&(at, len)| &bytes[at + 3..at + len])
                    .collect();
                for ((at, len), why) in pending.iter().zip(walk::check_formats(&payloads)) {
                    match why {
                        None => feed(*at, *len, parser),
                        Some(why) => bad_formats.push(format!(
                            "byte {at}: {:?} {why}",
                            String::from_utf8_lossy(&bytes[at + 3..(at + len).min(at + 3 + 40)])
                        )),
                    }
                }
                pending.clear();
            };
        while let Some((at, len)) = walker.next_message() {
            let kind = bytes[at + 2];
            if !flushed {
                if kind == b'F' {
                    pending.push((at, len));
                    continue;
                }
                if b"ADLCORS".contains(&kind) {
                    flush(&mut pending, &mut parser, &mut feed);
                    flushed = true;
                }
            }
            feed(at, len, &mut parser);
        }
        if !flushed {
            flush(&mut pending, &mut parser, &mut feed);
        }
        skipped = walker.skipped;
    }
    for d in decoders.into_iter().flatten() {
        let e = c
            .streams
            .entry(d.stream_key)
            .or_insert((0, d.first_s, d.last_s, d.field_names));
        e.0 += d.count;
        e.2 = d.last_s;
    }
    if let Some((at, e)) = &parse_error {
        if c.streams.is_empty() && c.params.is_empty() {
            return Err(Error::new(
                ErrorKind::Format,
                format!("the ULog file could not be parsed: {e} (byte {at})"),
            ));
        }
        warnings.push(
            Warning::caution(
                "messages_refused",
                format!(
                    "the ULog parser refused {refused} message(s), the first here ({e}); they are \
                 skipped and the rest is used"
                ),
            )
            .at(format!("byte {at}"))
            .with("messages", refused),
        );
    }
    if !bad_formats.is_empty() {
        warnings.push(
            Warning::caution(
                "formats_unreadable",
                format!(
                    "{} format definition(s) cannot be read and their topics are skipped: {}",
                    bad_formats.len(),
                    bad_formats.join("; ")
                ),
            )
            .with("count", bad_formats.len()),
        );
    }
    if !skipped.is_empty() {
        let total: usize = skipped.iter().map(|s| s.bytes).sum();
        let mut list: Vec<String> = skipped
            .iter()
            .take(5)
            .map(|s| format!("{} bytes at byte {} ({})", s.bytes, s.offset, s.why))
            .collect();
        if skipped.len() > 5 {
            list.push(format!("and {} more", skipped.len() - 5));
        }
        warnings.push(
            Warning::caution(
                "damaged_regions_skipped",
                format!(
                "{total} bytes ({:.2} % of the file) in {} damaged or truncated region(s) were \
                 skipped; reading resumed at the next sound message (a sync message where there \
                 is one): {}",
                100.0 * total as f64 / bytes.len() as f64,
                skipped.len(),
                list.join("; ")
            ),
            )
            .at(format!("byte {}", skipped[0].offset))
            .with("bytes", total)
            .with("regions", skipped.len()),
        );
    }
    if !c.param_changes.is_empty() {
        warnings.push(
            Warning::caution(
                "calibration_params_changed",
                format!(
            "magnetometer calibration parameters changed during the log ({}); the values at the \
             start are used to undo the calibration",
            c.param_changes.join(", ")
        ),
            )
            .with("changes", &c.param_changes),
        );
    }
    if !c.dropouts.is_empty() {
        let total: u64 = c.dropouts.iter().map(|d| d.1 as u64).sum();
        let mut list: Vec<String> = c
            .dropouts
            .iter()
            .take(8)
            .map(|(t, ms)| {
                if t.is_finite() {
                    format!("{ms} ms after t = {t:.3} s")
                } else {
                    format!("{ms} ms before the first data")
                }
            })
            .collect();
        if c.dropouts.len() > 8 {
            list.push(format!("and {} more", c.dropouts.len() - 8));
        }
        warnings.push(
            Warning::caution(
                "logger_dropouts",
                format!(
            "the logger reported {} dropout(s), {total} ms of lost data in all: {}; streams have \
             gaps there, and samples inside a gap longer than the allowed one are dropped",
            c.dropouts.len(),
            list.join(", ")
        ),
            )
            .with("dropouts", c.dropouts.len())
            .with("lost_ms", total),
        );
    }
    Ok(c)
}

fn topic_index(name: &str) -> usize {
    TOPICS
        .iter()
        .position(|(t, _)| *t == name)
        .unwrap_or(usize::MAX)
}

/// The magnetometer choice: topic index, instance.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MagChoice {
    topic: usize,
    instance: u8,
}

/// Magnetometer candidates in the order vehicle_magnetometer, sensor_mag, sensor_combined,
/// each by instance; only those with valid samples.
fn mag_candidates(c: &Collected) -> Vec<Candidate<MagChoice>> {
    let mut out = Vec::new();
    for name in ["vehicle_magnetometer", "sensor_mag", "sensor_combined"] {
        let t = topic_index(name);
        for ((k, inst), s) in &c.series {
            if *k != t {
                continue;
            }
            let valid = (0..s.t_s.len())
                .filter(|&i| {
                    s.cols[0][i].is_finite()
                        && s.cols[1][i].is_finite()
                        && s.cols[2][i].is_finite()
                        && (s.cols[0][i] != 0.0 || s.cols[1][i] != 0.0 || s.cols[2][i] != 0.0)
                })
                .count();
            if valid == 0 {
                continue;
            }
            let mut desc = match name {
                "vehicle_magnetometer" => {
                    "calibrated, body frame (the estimator's input)".to_string()
                }
                "sensor_mag" => "raw, per sensor".to_string(),
                _ => "calibrated, body frame (old logs)".to_string(),
            };
            if name == "sensor_mag" {
                if let Some(id) = s.cols[3].first().filter(|v| v.is_finite()) {
                    desc += &format!(", device_id {id}");
                }
                if let Some(e) = s.cols[4].first().filter(|v| v.is_finite()) {
                    desc += if *e != 0.0 {
                        ", external"
                    } else {
                        ", internal"
                    };
                }
            }
            out.push(Candidate {
                key: MagChoice {
                    topic: t,
                    instance: *inst,
                },
                label: format!("{name}:{inst}"),
                description: desc,
                valid,
                usable: true,
            });
        }
    }
    out
}

/// The magnetometer `--mag-instance` names (`topic:N`, a topic, or a bare number for
/// `sensor_mag:N`), else the first candidate.
fn choose_mag(c: &Collected, options: &ReadOptions) -> Result<MagChoice> {
    let cands = mag_candidates(c);
    let Some(first) = choice::default(&cands) else {
        let topics: Vec<String> = c.streams.keys().map(|(n, i)| format!("{n}:{i}")).collect();
        return Err(Error::invalid(format!(
            "the ULog has no magnetometer data (looked for vehicle_magnetometer, sensor_mag, \
             sensor_combined.magnetometer_ga); topics are: {}",
            topics.join(", ")
        )));
    };
    let Some(want) = options.mag_instance.as_deref().map(str::trim) else {
        return Ok(raw_of_same_device(c, &cands, first).unwrap_or(first));
    };
    let (name, inst): (&str, Option<u8>) = match want.split_once(':') {
        Some((n, i)) => (n, i.parse().ok()),
        None => match want.parse::<u8>() {
            Ok(i) => ("sensor_mag", Some(i)),
            Err(_) => (want, None),
        },
    };
    let t = topic_index(name);
    choice::find(&cands, want, |m| {
        m.key.topic == t && inst.map(|i| i == m.key.instance).unwrap_or(true)
    })
}

/// Every compass of the file, each its own [`Log`], from one reading of the file: every instance
/// of the default topic (`vehicle_magnetometer:0`, `:1`; `sensor_mag` is the same compass again),
/// read on PX4 ≥ 1.13 from the `sensor_mag` of the same device.
pub fn read_each(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Result<Vec<(String, Result<Parsed<Log>>)>> {
    let mut warnings = Vec::new();
    let c = collect(bytes, &mut warnings)?;
    let cands = mag_candidates(&c);
    // On PX4 ≥ 1.13 each compass is read from the `sensor_mag` of its device, as the single
    // compass read is (`raw_of_same_device`), so that no compass carries the online bias.
    let compasses = choice::compasses(&cands, |a, b| a.topic == b.topic)
        .into_iter()
        .map(|label| {
            cands
                .iter()
                .find(|m| m.label == label)
                .and_then(|m| raw_of_same_device(&c, &cands, m.key))
                .and_then(|raw| cands.iter().find(|m| m.key == raw))
                .map_or(label, |m| m.label.clone())
        })
        .collect();
    Ok(choice::build_each(
        &c,
        compasses,
        options,
        &warnings,
        |c, o, w| build_log(c, file_name, o, w),
    ))
}

/// PX4 ≥ 1.13 only: the `sensor_mag` candidate of the same device as the default
/// `vehicle_magnetometer` one, whose field has no online bias in it ([`online_bias`]).
fn raw_of_same_device(
    c: &Collected,
    cands: &[Candidate<MagChoice>],
    first: MagChoice,
) -> Option<MagChoice> {
    if first.topic != topic_index("vehicle_magnetometer")
        || !px4_version(c).is_some_and(|v| v >= (1, 13))
    {
        return None;
    }
    let device = |m: &MagChoice| {
        c.series[&(m.topic, m.instance)].cols[3]
            .first()
            .copied()
            .filter(|d| d.is_finite() && *d != 0.0)
    };
    let id = device(&first)?;
    let sensor_mag = topic_index("sensor_mag");
    cands
        .iter()
        .map(|m| m.key)
        .find(|m| m.topic == sensor_mag && device(m) == Some(id))
}

/// Read a ULog file into a [`Log`].
pub fn read(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Log>> {
    let mut warnings = Vec::new();
    let c = collect(bytes, &mut warnings)?;
    let log = build_log(&c, file_name, options, &mut warnings)?;
    Ok(Parsed {
        value: log,
        warnings,
    })
}

fn version_text(v: u32) -> String {
    format!("{}.{}.{}", v >> 24, (v >> 16) & 0xff, (v >> 8) & 0xff)
}

fn build_log(
    c: &Collected,
    file_name: &str,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<Log> {
    let choice = choose_mag(c, options)?;
    let mut provenance = vec![format!(
        "{file_name}: PX4 ULog{}{}",
        c.ver_sw_release
            .map(|v| format!(", PX4 {}", version_text(v)))
            .unwrap_or_default(),
        c.info
            .get("ver_hw")
            .map(|h| format!(", {h}"))
            .unwrap_or_default()
    )];
    provenance.push(UNITS_SENTENCE.to_string());
    let (what, att) = attitude(c, options, warnings)?;
    provenance.push(att.sentence(&what));
    let mag = magnetometer(c, choice, options, &mut provenance, warnings);
    let (q_at, mut keep) = assemble::attitude_at(&att, &mag.t_s, options, warnings);
    let (position, utc) = position_and_utc(c, &mag.t_s, options, &mut provenance, warnings);
    let found = streams::find(c);
    let regressors = assemble::regressors(&found, &mag.t_s, options, &mut keep, &mut provenance);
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

/// The attitude samples of `vehicle_attitude` (or the instance asked for), in time order, and
/// what they are for the provenance.
fn attitude(
    c: &Collected,
    options: &ReadOptions,
    warnings: &mut Vec<Warning>,
) -> Result<(String, Attitude)> {
    let att_name = options
        .attitude_source
        .as_deref()
        .unwrap_or("vehicle_attitude");
    let (att_topic, att_inst) = match att_name.split_once(':') {
        Some((n, i)) => (n, i.parse::<u8>().unwrap_or(0)),
        None => (att_name, 0),
    };
    if att_topic != "vehicle_attitude" {
        return Err(Error::invalid(format!(
            "--attitude-source {att_name}: a ULog attitude comes from vehicle_attitude (or \
             vehicle_attitude:N for another instance)"
        )));
    }
    let att = c
        .series
        .get(&(topic_index("vehicle_attitude"), att_inst))
        .ok_or_else(|| {
            let topics: Vec<String> = c.streams.keys().map(|(n, i)| format!("{n}:{i}")).collect();
            Error::invalid(format!(
            "the ULog has no vehicle_attitude:{att_inst} messages, so there is no attitude to fit \
             against; topics are: {}",
            topics.join(", ")
        ))
        })?;
    let mut att_t = Vec::with_capacity(att.t_s.len());
    let mut att_q = Vec::with_capacity(att.t_s.len());
    for i in 0..att.t_s.len() {
        if let Some(q) = frames::q_from_components(
            att.cols[0][i],
            att.cols[1][i],
            att.cols[2][i],
            att.cols[3][i],
        ) {
            att_t.push(att.t_s[i]);
            att_q.push(q);
        }
    }
    // Topics are written in time order: a sample out of it has a damaged time stamp.
    let (ordered, dropped) = Attitude::in_time_order(att_t, att_q);
    if dropped > 0 {
        warnings.push(
            Warning::caution(
                "samples_out_of_order",
                format!(
            "{dropped} vehicle_attitude samples out of time order (damaged time stamps) are dropped"
        ),
            )
            .with("dropped", dropped),
        );
    }
    Ok((
        format!("vehicle_attitude:{att_inst}.q (Hamilton w, x, y, z, FRD → NED)"),
        ordered,
    ))
}

/// The chosen magnetometer's samples in the body frame, nT, with the onboard calibration
/// undone unless asked to keep it ([`assemble::undo`]; the module docs say how), on their
/// sample times; the calibration the vehicle flew with, for [`Log::onboard_calibration`].
struct Magnetometer {
    t_s: Vec<f64>,
    body_nt: Vec<Vector3<f64>>,
    onboard: Option<OnboardCalibration>,
}

/// The PX4 version `(major, minor)` the log names.
fn px4_version(c: &Collected) -> Option<(u32, u32)> {
    c.ver_sw_release.map(|v| (v >> 24, (v >> 16) & 0xff))
}

/// The indices of a magnetometer series' sound samples: finite, plausible, in time order.
fn sound_samples(mag: &Series, topic_name: &str, warnings: &mut Vec<Warning>) -> Vec<usize> {
    // Samples in gauss, time-sorted and finite.
    let mut idx: Vec<usize> = (0..mag.t_s.len())
        .filter(|&i| mag.t_s[i].is_finite() && (0..3).all(|k| mag.cols[k][i].is_finite()))
        .collect();
    // No magnetometer reads 100 G (vehicle sensors saturate below 20 G): such a sample is a
    // damaged message that the framing could not tell from a sound one.
    let before = idx.len();
    idx.retain(|&i| {
        let g = Vector3::new(mag.cols[0][i], mag.cols[1][i], mag.cols[2][i]);
        g.norm() <= MAX_PLAUSIBLE_GAUSS
    });
    if idx.len() < before {
        warnings.push(
            Warning::caution(
                "mag_implausible_dropped",
                format!(
                    "{} {topic_name} samples read more than {MAX_PLAUSIBLE_GAUSS} G, which no \
             magnetometer measures (damaged messages?), and are dropped",
                    before - idx.len()
                ),
            )
            .with("dropped", before - idx.len()),
        );
    }
    let idx_t: Vec<f64> = idx.iter().map(|&i| mag.t_s[i]).collect();
    let in_order = align::increasing_subsequence(&idx_t);
    if in_order.len() < idx.len() {
        warnings.push(
            Warning::caution(
                "samples_out_of_order",
                format!(
                    "{} {topic_name} samples out of time order (damaged time stamps) are dropped",
                    idx.len() - in_order.len()
                ),
            )
            .with("dropped", idx.len() - in_order.len()),
        );
    }
    in_order.into_iter().map(|k| idx[k]).collect()
}

/// A magnetometer series' device id, whether it is external (`sensor_mag.is_external`, when
/// logged), and the `CAL_MAGn` slot that calibrates it.
fn device_and_slot(
    c: &Collected,
    mag: &Series,
    topic_name: &str,
    instance: u8,
) -> (Option<f64>, Option<bool>, usize) {
    let device_id = if mag.present.get(3).copied().unwrap_or(false) {
        mag.cols[3].first().copied()
    } else {
        None
    };
    let external = if topic_name == "sensor_mag" && mag.present.get(4).copied().unwrap_or(false) {
        mag.cols[4].first().map(|v| *v != 0.0)
    } else {
        None
    };
    // Which CAL_MAGn: by device id; vehicle_magnetometer without a device id is the primary
    // sensor, taken as the instance with the highest priority or CAL_MAG0.
    // PX4 1.11's vehicle_magnetometer has no device id: the primary magnetometer is named by
    // sensor_selection.mag_device_id or the parameter CAL_MAG_PRIME.
    let device_id = device_id
        .filter(|d| d.is_finite() && *d != 0.0)
        .or_else(|| {
            if topic_name == "sensor_mag" {
                return None;
            }
            c.series
                .get(&(topic_index("sensor_selection"), 0))
                .and_then(|s| {
                    s.cols[0]
                        .iter()
                        .rev()
                        .copied()
                        .find(|v| v.is_finite() && *v != 0.0)
                })
                .or_else(|| c.params.get("CAL_MAG_PRIME").copied().filter(|v| *v != 0.0))
        });
    let cal_k = cal_index(
        &c.params,
        device_id,
        if topic_name == "sensor_mag" {
            instance as usize
        } else {
            0
        },
    );
    (device_id, external, cal_k)
}

fn magnetometer(
    c: &Collected,
    choice: MagChoice,
    options: &ReadOptions,
    provenance: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> Magnetometer {
    let mag = &c.series[&(choice.topic, choice.instance)];
    let topic_name = TOPICS[choice.topic].0;
    let idx = sound_samples(mag, topic_name, warnings);
    let (device_id, external, cal_k) = device_and_slot(c, mag, topic_name, choice.instance);
    let version = px4_version(c);
    // Before PX4 1.12 the drivers published sensor_mag with the offsets and scales applied.
    let calibrated = topic_name != "sensor_mag" || version.is_some_and(|v| v.0 == 1 && v.1 < 12);
    // The level adjustment applies to external magnetometers from PX4 1.12 on
    // (`Magnetometer::Correct`); the 1.11 sample log's external raw field lies on its sensor's
    // grid only without it.
    let level_external = version.map(|v| v >= (1, 12)).unwrap_or(true);
    let mut mag_body: Vec<Vector3<f64>> = idx
        .iter()
        .map(|&i| Vector3::new(mag.cols[0][i], mag.cols[1][i], mag.cols[2][i]) * GAUSS_TO_NT)
        .collect();
    let mag_t = |provenance: &mut Vec<String>| {
        let t = sample_times(mag, topic_name, &idx, provenance);
        provenance.push(format!(
            "magnetometer samples: {} at {:.1} Hz",
            t.len(),
            align::rate_hz(&t).unwrap_or(f64::NAN)
        ));
        t
    };
    let Some((mut cal, s, r, off)) = px4_calibration(&c.params, cal_k, external, level_external)
    else {
        if calibrated && !options.keep_onboard_calibration {
            warnings.push(Warning::caution("calibration_not_undone", format!(
                "no CAL_MAG{cal_k}_* parameters in the log, so the onboard calibration of {topic_name} cannot be undone; the fit sees calibrated data"
            )).with("topic", &topic_name));
        }
        provenance.push(format!(
            "magnetometer: {topic_name}:{} as logged (gauss → nT)",
            choice.instance
        ));
        return Magnetometer {
            t_s: mag_t(provenance),
            body_nt: mag_body,
            onboard: None,
        };
    };
    let off_nt = off * GAUSS_TO_NT;
    // From PX4 1.13 `vehicle_magnetometer` also subtracts the online bias of
    // `mag_bias_estimator` ([`online_bias`]), which no parameter holds.
    let bias_applies = version.is_some_and(|v| v >= (1, 13));
    let bias = device_id
        .filter(|_| bias_applies && !options.keep_onboard_calibration)
        .and_then(|d| online_bias::recover(c, d, &|m| r * (s * (m - off_nt))));
    if let Some(b) = &bias {
        cal.online_bias_nt = Some([b.b_body_nt.x, b.b_body_nt.y, b.b_body_nt.z]);
        warnings.push(
            Warning::info(
                "px4_online_bias_recovered",
                format!(
                    "PX4 subtracted an online bias b = ({:.0}, {:.0}, {:.0}) nT (|b| = {:.0} nT) from {}'s field in flight (vehicle_magnetometer = Correct(sensor_mag) − b), recovered from {} sensor_mag samples (spread {:.0} nT); the raw field is without it, the flown calibration includes it, and a loaded file is scored without it, as PX4 learns the bias again after a calibration",
                    b.b_body_nt.x, b.b_body_nt.y, b.b_body_nt.z, b.b_body_nt.norm(), cal.source, b.pairs, b.spread_nt
                ),
            )
            .with("b_body_nt", [b.b_body_nt.x, b.b_body_nt.y, b.b_body_nt.z])
            .with("b_norm_nt", b.b_body_nt.norm())
            .with("pairs", b.pairs)
            .with("spread_nt", b.spread_nt)
            .with("cal_slot", cal_k),
        );
    }
    if topic_name == "sensor_mag" && !calibrated {
        for v in mag_body.iter_mut() {
            *v = r * *v;
        }
        if options.mag_instance.is_none() {
            provenance.push(format!(
                "magnetometer choice: sensor_mag:{}, the raw field of the device vehicle_magnetometer publishes first, as PX4 1.13 and later subtract an online bias from vehicle_magnetometer",
                choice.instance
            ));
        }
        provenance.push(format!(
            "magnetometer: sensor_mag:{} (raw), rotated into the body frame by rotation {} ({}); no calibration to undo, {} in force as flown{}",
            choice.instance,
            cal.orientation.unwrap_or(0),
            cal.source,
            cal.source,
            bias.map(|b| format!(" with the online bias {:.0}, {:.0}, {:.0} nT", b.b_body_nt.x, b.b_body_nt.y, b.b_body_nt.z)).unwrap_or_default()
        ));
        return Magnetometer {
            t_s: mag_t(provenance),
            body_nt: mag_body,
            onboard: (!options.keep_onboard_calibration).then_some(cal),
        };
    }
    if options.keep_onboard_calibration {
        if topic_name == "sensor_mag" {
            for v in mag_body.iter_mut() {
                *v = r * *v;
            }
        }
        provenance.push(format!(
            "magnetometer: {topic_name}:{} with the onboard calibration kept (as asked)",
            choice.instance
        ));
        return Magnetometer {
            t_s: mag_t(provenance),
            body_nt: mag_body,
            onboard: None,
        };
    }
    let s_inv = s.try_inverse().unwrap_or_else(|| {
        warnings.push(Warning::caution(
            "calibration_matrix_singular",
            format!(
                "{}XSCALE.. matrix is singular; only the offsets are undone",
                cal.source
            ),
        ));
        Matrix3::identity()
    });
    let inverse = Px4Undo { r, s_inv, off_nt };
    // What the firmware subtracted after its correction, added back before undoing it.
    let b_nt = bias.map(|b| b.b_body_nt).unwrap_or_else(Vector3::zeros);
    for v in mag_body.iter_mut() {
        let c_body = if topic_name == "sensor_mag" {
            r * *v
        } else {
            *v + b_nt
        };
        *v = inverse.raw(&c_body);
    }
    provenance.push(format!(
        "magnetometer: {topic_name}:{} (calibrated) with the onboard calibration {} undone: raw_body = R (S⁻¹ Rᵀ {} + offsets), offsets {:.0}, {:.0}, {:.0} nT, scale diagonal {:.4}, {:.4}, {:.4}, off-diagonal {:.4}, {:.4}, {:.4}; rotation {} stays applied (body = FRD)",
        choice.instance,
        cal.source,
        if bias.is_some() { "(c + b)" } else { "c" },
        off_nt.x, off_nt.y, off_nt.z,
        s[(0, 0)], s[(1, 1)], s[(2, 2)], s[(0, 1)], s[(0, 2)], s[(1, 2)],
        cal.orientation.unwrap_or(0)
    ));
    if topic_name == "vehicle_magnetometer" && bias_applies && bias.is_none() {
        warnings.push(
            Warning::caution(
                "px4_online_bias_unknown",
                "PX4 1.13 and later publish vehicle_magnetometer = Correct(sensor_mag) − b, with b the online bias mag_bias_estimator learns while disarmed (often 8–10 µT on an internal magnetometer); undoing CAL_MAGn alone leaves −S⁻¹ b in the raw field, so the fitted offsets absorb b and a file's offsets are off by it. The log holds no sensor_mag of this device to recover b from: the offsets written are the sensor's plus S⁻¹ b, which PX4 learns away again while disarmed after loading, but the file's figures here include it",
            )
            .with("cal_slot", cal_k),
        );
    }
    Magnetometer {
        t_s: mag_t(provenance),
        body_nt: mag_body,
        onboard: Some(cal),
    }
}

/// Position and UTC on the magnetometer times: `vehicle_gps_position` (3D fixes, UTC from
/// `time_utc_usec`), else the nearest `vehicle_global_position` estimate.
fn position_and_utc(
    c: &Collected,
    mag_t: &[f64],
    options: &ReadOptions,
    provenance: &mut Vec<String>,
    warnings: &mut Vec<Warning>,
) -> (Option<Vec<Geodetic>>, Option<Vec<f64>>) {
    let mut position = None;
    let mut utc = None;
    if let Some(g) = c.series.get(&(topic_index("vehicle_gps_position"), 0)) {
        let mut t = Vec::new();
        let mut lat = Vec::new();
        let mut lon = Vec::new();
        let mut h = Vec::new();
        let mut ut = Vec::new();
        let use_ell = g.present[3];
        for i in 0..g.t_s.len() {
            let fix = g.cols[5][i];
            if !(fix >= 3.0 || (!g.present[5] && g.cols[0][i] != 0.0)) || !g.t_s[i].is_finite() {
                continue;
            }

            t.push(g.t_s[i]);
            lat.push(g.cols[0][i] * 1e-7 * std::f64::consts::PI / 180.0);
            lon.push(g.cols[1][i] * 1e-7 * std::f64::consts::PI / 180.0);
            h.push(if use_ell { g.cols[3][i] } else { g.cols[2][i] } * 1e-3);
            ut.push(g.cols[4][i]);
        }
        let (keep, _) = align::keep_time_ordered(&mut t);
        let track = Track {
            t_s: t,
            lat_rad: align::pick(&lat, &keep),
            lon_rad: align::pick(&lon, &keep),
            height_m: align::pick(&h, &keep),
        };
        let (t, ut) = (&track.t_s, align::pick(&ut, &keep));
        if !t.is_empty() {
            let pos = assemble::position_along(&track, mag_t, options, warnings);
            position = Some(pos);
            provenance.push(format!(
                "position: vehicle_gps_position, {} fixes (3D), height {}",
                t.len(),
                if use_ell {
                    "above the ellipsoid (alt_ellipsoid)"
                } else {
                    "above mean sea level (alt; 2–3 nT difference)"
                }
            ));
            // UTC: the offset between GPS UTC and the boot clock, from the fixes that have it.
            let offsets: Vec<f64> = (0..t.len())
                .filter(|&k| ut[k] > 1e15)
                .map(|k| ut[k] * 1e-6 - t[k])
                .collect();
            if !offsets.is_empty() {
                let off = units::median(&offsets);
                utc = Some(assemble::utc_along(mag_t, off));
                provenance.push(format!(
                    "UTC from vehicle_gps_position.time_utc_usec: start {}",
                    units::format_iso8601(mag_t.first().copied().unwrap_or(0.0) + off)
                ));
            }
        }
    }
    if position.is_none() {
        if let Some(g) = c.series.get(&(topic_index("vehicle_global_position"), 0)) {
            let idx: Vec<usize> = (0..g.t_s.len())
                .filter(|&i| {
                    g.t_s[i].is_finite() && g.cols[0][i].is_finite() && g.cols[0][i] != 0.0
                })
                .collect();
            if !idx.is_empty() {
                let pos = mag_t
                    .iter()
                    .map(|tm| {
                        let k = idx[nearest_idx(&g.t_s, &idx, *tm)];
                        let h = if g.present[3] && g.cols[3][k].is_finite() {
                            g.cols[3][k]
                        } else {
                            g.cols[2][k]
                        };
                        Geodetic {
                            lat_rad: g.cols[0][k].to_radians(),
                            lon_rad: g.cols[1][k].to_radians(),
                            height_m: h,
                        }
                    })
                    .collect();
                position = Some(pos);
                provenance.push("position: vehicle_global_position (nearest estimate)".into());
            }
        }
    }
    (position, utc)
}

/// The magnetometer's sample times, s: `timestamp_sample` (the mean time of the samples a
/// published value averages, PX4 ≥ 1.11) where the topic has it and it is in time order, else
/// `timestamp` (the publication, 18–30 ms later on average in PX4 1.14 logs: a lag that is not
/// the sensor's). Which one, and the mean difference, goes into the provenance.
fn sample_times(
    mag: &Series,
    topic_name: &str,
    idx: &[usize],
    provenance: &mut Vec<String>,
) -> Vec<f64> {
    let published: Vec<f64> = idx.iter().map(|&i| mag.t_s[i]).collect();
    let column = match topic_name {
        "vehicle_magnetometer" => 4,
        "sensor_mag" => 6,
        _ => return published,
    };
    if !mag.present.get(column).copied().unwrap_or(false) {
        return published;
    }
    let sampled: Vec<f64> = idx.iter().map(|&i| mag.cols[column][i] * 1e-6).collect();
    let usable = sampled.iter().all(|t| t.is_finite() && *t > 0.0)
        && sampled.windows(2).all(|w| w[1] >= w[0]);
    if !usable || sampled.is_empty() {
        provenance.push(format!(
            "magnetometer times: {topic_name}.timestamp (its timestamp_sample is missing or out of order)"
        ));
        return published;
    }
    let lags: Vec<f64> = published.iter().zip(&sampled).map(|(p, s)| p - s).collect();
    let mean = lags.iter().sum::<f64>() / lags.len() as f64;
    let max = lags.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    provenance.push(format!(
        "magnetometer times: {topic_name}.timestamp_sample (the mean sample time); the published timestamp is {:.1} ms later on average, {:.1} ms at most",
        mean * 1e3,
        max * 1e3
    ));
    sampled
}

fn nearest_idx(t: &[f64], idx: &[usize], x: f64) -> usize {
    let times: Vec<f64> = idx.iter().map(|&i| t[i]).collect();
    align::nearest(&times, x)
}
