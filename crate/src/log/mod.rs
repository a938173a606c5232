//! The one input representation every reader produces and the fit consumes, and the readers.
//!
//! A [`Log`] holds magnetometer samples with their attitude, already converted to the crate's
//! internal frame and units (see the crate docs): nanotesla, radians, seconds, NED earth frame,
//! attitude as the unit quaternion that rotates body vectors into NED. Readers for each file
//! format live in the submodules and convert at the edge; nothing downstream knows which format
//! a log came from except through [`Log::provenance`] and [`Log::onboard_calibration`].
//!
//! Entry points: [`read_log`] turns the bytes of a file into a [`Log`], [`inspect`] describes a
//! file without committing to a fit. Both dispatch on content first and the file name second:
//! ULog files start with the bytes `ULog`, DataFlash files with `0xA3 0x95`, HDF5 files with
//! `\x89HDF\r\n\x1a\n` (at offset 0 or after a user block), anything else is read as
//! delimited text. Every guess a reader makes (delimiter, header, column roles, units,
//! attitude convention, magnetometer instance, attitude source) can be overridden through
//! [`ReadOptions`].
//!
//! Submodules:
//! - [`delimited`]: CSV, TSV, semicolon- and whitespace-separated text and Geosoft XYZ survey
//!   exports; dialect sniffing, tokenising, an exact fast number parser, the row parser, the
//!   canonical CSV of the core issue.
//! - [`mapping`]: guessing which column plays which role from header names and values.
//! - [`units`]: magnetometer, angle and time units; ISO 8601 date-times.
//! - [`frames`]: the attitude conventions accepted at the edge (paper eq. 1 ENU, aerospace NED,
//!   Hamilton quaternions).
//! - [`align`]: putting attitude, position and regressors on the magnetometer time stamps
//!   (slerp, unwrapped angles, gap cutting, windows).
//! - [`assemble`]: the stages both binary readers build a [`Log`] from (magnetometer choice,
//!   calibration undo, attitude, position and UTC, regressors, the finished log).
//! - [`ulog`]: PX4 ULog through the `px4-ulog` crate, with our own framing walk
//!   (resynchronisation, appended data) and the regressor topics.
//! - [`dataflash`]: ArduPilot DataFlash `.bin`: our own framing (resynchronisation), payloads
//!   decoded by the `ardupilot-binlog` crate, FMTU multipliers and the units of old logs applied
//!   here, the onboard calibration undone, the regressor messages.
//! - [`hdf5`]: MagNav.jl's HDF5 survey files (flat datasets per field), read as the CSV table
//!   MagNav.jl exports, through the delimited reader.
//! - [`inspect`](mod@inspect): the file summary behind `magcomp inspect`.
//!
//! References: PX4 ULog file format (docs.px4.io, "ULog File Format"); ArduPilot DataFlash log
//! messages (ardupilot.org, "Onboard Message Log Messages"); ArduPilot `AP_Compass`
//! `correct_field` for the order of the onboard correction.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{Error, ErrorKind, Parsed, Result};

pub mod align;
pub mod assemble;
pub mod dataflash;
pub mod delimited;
pub mod frames;
pub mod hdf5;
pub mod inspect;
pub mod inspection;
pub mod mapping;
pub mod ulog;
pub mod units;

pub use inspection::Inspection;

/// The geodetic position type, kept here under its old path for compatibility.
pub use crate::geodetic::Geodetic;

/// An extra interference regressor sampled at the magnetometer times (battery current, throttle).
///
/// `battery_current_a` (A) and `throttle` (0–1) are the primary ones: samples in their gaps are
/// dropped from the log. Any other regressor (`bat2_current_a`, `rcou_c3_us`,
/// `actuator_output_5`, `esc1_current_a`, `thrust_z`, …) is NaN at the samples that fall in a
/// gap of its stream. The binary readers' tables of names and units are in
/// `log::dataflash::streams` and `log::ulog::streams`.
#[derive(Debug, Clone, PartialEq)]
pub struct Regressor {
    /// A name with its unit, for example `battery_current_a`.
    pub name: String,
    pub values: Vec<f64>,
}

/// Which firmware wrote an onboard calibration that a reader undid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Firmware {
    ArduPilot,
    Px4,
}

/// The onboard calibration a reader removed so that [`Log::mag_body_nt`] is raw data in the body
/// frame, with the parameters it used. All vectors in nT in the body frame (FRD).
///
/// ArduPilot (`AP_Compass::correct_field`): `logged = M · s · (r + ofs) + mot`, with `r` the raw
/// field already rotated by the orientation into the body frame, `M` the symmetric matrix of
/// `DIA`/`ODI`, `s` the scale (`COMPASS_SCALE`, 1 when absent), `ofs` the offsets and `mot` the
/// motor compensation logged per sample (`MOfs`). Undone as `r = (M⁻¹ (logged − mot)) / s − ofs`.
///
/// PX4 (`CAL_MAGn_*`, sensors module): `calibrated = R · (S · (raw − off))` with `S` the
/// symmetric matrix of `XSCALE..`/`XOFF..` and `R` the rotation `CAL_MAGn_ROT`. Undone as
/// `raw_body = R · (S⁻¹ · R⁻¹ · calibrated) ...`; see [`ulog`] for exactly which frame is kept.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OnboardCalibration {
    pub firmware: Firmware,
    /// The parameter prefix or message the values came from, e.g. `COMPASS_` / `MAG2`.
    pub source: String,
    pub offsets_nt: [f64; 3],
    /// The symmetric soft-iron matrix, row-major (identity when the firmware had none).
    pub matrix: [[f64; 3]; 3],
    pub scale: f64,
    /// Whether a per-sample motor compensation was subtracted (ArduPilot `MOfs`).
    pub motor_compensation_removed: bool,
    /// The orientation enum that stays applied (the body frame is the firmware's body frame).
    pub orientation: Option<i64>,
    /// The raw parameter values used, by name.
    pub parameters: BTreeMap<String, f64>,
    /// PX4 ≥ 1.13: the online bias `b` the firmware subtracted after the calibration
    /// (`vehicle_magnetometer = Correct(sensor_mag) − b`), body frame, nT, when the reader
    /// recovered it from `sensor_mag`; part of the calibration the vehicle flew with.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub online_bias_nt: Option<[f64; 3]>,
    /// ArduPilot: when the offsets in use changed during the log (learned in flight,
    /// `COMPASS_LEARN`), each `(t_s, offsets_nt)` from which on they were in force, from the
    /// offsets logged with each sample (`MAG.OfsX..`); empty when they stayed the parameters'.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub offsets_in_flight_nt: Vec<(f64, [f64; 3])>,
}

/// Magnetometer samples with attitude and optional position, time and reference, all aligned to
/// the magnetometer timestamps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Log {
    /// Sample times on the log's own clock, seconds, non-decreasing.
    pub time_s: Vec<f64>,
    /// Magnetometer vectors in the body frame of the attitude, nT.
    pub mag_body_nt: Vec<Vector3<f64>>,
    /// Attitude per sample: the rotation taking body vectors into NED (`v_ned = q * v_body`).
    pub q_ned_from_body: Vec<UnitQuaternion<f64>>,
    /// A per-sample reference field from the file itself, NED, nT.
    pub reference_ned_nt: Option<Vec<Vector3<f64>>>,
    /// Per-sample position, when the log carries one.
    pub position: Option<Vec<Geodetic>>,
    /// Per-sample UTC as Unix seconds, when the log carries absolute time.
    pub utc_unix_s: Option<Vec<f64>>,
    /// Extra regressors, each with one value per sample.
    pub regressors: Vec<Regressor>,
    /// What the reader found and did, in sentences: source format, streams used, calibration undone.
    pub provenance: Vec<String>,
    /// For delimited text: per sample, the 0-based physical line index in the file of the row it
    /// came from (lines split at `\n`, see [`delimited::lines`]; [`delimited::source_lines`] gives
    /// the lines and the header's index). `None` for binary logs.
    pub source_rows: Option<Vec<usize>>,
    /// The onboard calibration that was undone, when the reader undid one.
    pub onboard_calibration: Option<OnboardCalibration>,
}

impl Log {
    /// Number of magnetometer samples.
    pub fn len(&self) -> usize {
        self.mag_body_nt.len()
    }

    pub fn is_empty(&self) -> bool {
        self.mag_body_nt.is_empty()
    }
}

/// The file formats the readers understand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// CSV, TSV, semicolon- or whitespace-separated text.
    Delimited,
    /// PX4 ULog (`.ulg`).
    Ulog,
    /// ArduPilot DataFlash (`.bin`).
    Dataflash,
    /// HDF5 (`.h5`, `.hdf5`) with MagNav.jl's flat datasets.
    Hdf5,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Delimited => "delimited text",
            Format::Ulog => "PX4 ULog",
            Format::Dataflash => "ArduPilot DataFlash",
            Format::Hdf5 => "HDF5",
        }
    }
}

/// How the attitude columns of a delimited file are to be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Convention {
    /// The paper's eq. 1: `alpha, beta, gamma`, `A_g = R_x(γ) R_y(β) R_z(α)` maps ENU to body.
    Paper,
    /// Roll, pitch, yaw (z-y-x), NED earth frame, FRD body, yaw clockwise from north.
    Aerospace,
    /// A Hamilton quaternion rotating body vectors into NED.
    Quaternion,
}

/// The order of quaternion components in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QuatOrder {
    /// Scalar first: `w, x, y, z` (PX4, ArduPilot, most INS).
    #[default]
    Wxyz,
    /// Scalar last: `x, y, z, w` (ROS, Eigen's storage order).
    Xyzw,
}

pub use units::{AngleUnit, MagUnit, TimeUnit};

/// A span `[start_s, end_s]` of the log's clock (seconds, ends included) to fit (`include`) or
/// to leave out.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
pub struct TimeRange {
    pub start_s: f64,
    pub end_s: f64,
    #[serde(default = "included")]
    pub include: bool,
}

fn included() -> bool {
    true
}

/// Every override a caller can give the readers. `Default` means "guess everything".
#[derive(Debug, Clone, Default, serde::Deserialize, serde::Serialize)]
#[serde(default)]
pub struct ReadOptions {
    /// The file format; guessed from the content and the file name when absent.
    pub format: Option<Format>,
    /// Delimited text: the field separator (`,`, `\t`, `;`, `|`, or ` ` for runs of whitespace).
    pub delimiter: Option<char>,
    /// Delimited text: whether the first non-comment line is a header.
    pub header: Option<bool>,
    /// Delimited text: role → column, overriding the guess. Roles: `time`, `time_utc`,
    /// `mag_x mag_y mag_z`, `alpha beta gamma`, `roll pitch yaw`, `qw qx qy qz`,
    /// `ref_n ref_e ref_d` or `ref_e ref_n ref_u`, `lat lon height`, `current`, `throttle`,
    /// `year doy` or `date` (the day of each row; `time` is then the time of day).
    /// A column is a header name or a 1-based index written `#3`. The value `none` unmaps a role.
    pub columns: BTreeMap<String, String>,
    /// The magnetometer unit; guessed from names and the median |B| when absent.
    pub mag_unit: Option<MagUnit>,
    /// The angle unit of Euler angle columns; guessed from names and ranges when absent.
    pub angle_unit: Option<AngleUnit>,
    /// The unit of a numeric time column; guessed from names and values when absent.
    pub time_unit: Option<TimeUnit>,
    /// Delimited text: the unit of latitude and longitude columns; from the names, else radians
    /// when every value lies within ±π/2 and ±π, else degrees.
    pub position_unit: Option<AngleUnit>,
    /// Delimited text: how to read the attitude columns.
    pub convention: Option<Convention>,
    /// Delimited text: the order of the quaternion columns when names do not say.
    pub quat_order: Option<QuatOrder>,
    /// Which magnetometer. ULog: `vehicle_magnetometer`, `sensor_mag`, `sensor_mag:1`,
    /// `sensor_combined`, or an instance number. DataFlash: `MAG`, `MAG2`, `MAG:1`, or an
    /// instance number. Delimited text with several triples (`FLUXA_X..Z`, `FLUXB_X..Z`): the
    /// stem (`FLUXB`) or the 0-based position among them (`inspect` lists them).
    pub mag_instance: Option<String>,
    /// Binary logs: which attitude estimate. ULog: `vehicle_attitude` (also `vehicle_attitude:1`).
    /// DataFlash: `ATT`, `AHR2`, `NKQ1`, `NKQ2`, `XKQ`, `XKQ1`, ….
    pub attitude_source: Option<String>,
    /// Keep only samples with `t0 <= time_s <= t1` (seconds on the log's clock).
    pub window_s: Option<[f64; 2]>,
    /// Spans of the log's clock to fit or to leave out, applied after `window_s`: a sample is
    /// kept when it lies in any `include` range (every sample, when there is none) and in no
    /// excluded one ([`align::apply_ranges`]).
    pub ranges_s: Vec<TimeRange>,
    /// The longest gap in attitude (or position) that interpolation may bridge; samples inside a
    /// longer gap are dropped. Default: 0.5 s, or 10 times the attitude's median interval when
    /// that is longer.
    pub max_gap_s: Option<f64>,
    /// The expected field intensity at the site, nT, for the unit guess (default: 20 000–70 000).
    pub reference_intensity_nt: Option<f64>,
    /// Binary logs: keep the onboard calibration instead of undoing it.
    pub keep_onboard_calibration: bool,
}

/// Decide the format from the options, the first bytes and the file name.
pub fn detect_format(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Format {
    if let Some(format) = options.format {
        return format;
    }
    if bytes.starts_with(b"ULog") {
        return Format::Ulog;
    }
    if bytes.len() >= 2 && bytes[0] == 0xA3 && bytes[1] == 0x95 {
        return Format::Dataflash;
    }
    if hdf5::is_hdf5(bytes) {
        return Format::Hdf5;
    }
    let lower = file_name.to_ascii_lowercase();
    if lower.ends_with(".ulg") {
        Format::Ulog
    } else if lower.ends_with(".bin") {
        Format::Dataflash
    } else if [".h5", ".hdf5", ".he5"].iter().any(|e| lower.ends_with(e)) {
        Format::Hdf5
    } else {
        Format::Delimited
    }
}

/// Read a log from the bytes of a file, converting everything into the crate's frames and units.
///
/// `file_name` is used for the format guess and in messages only. The result's warnings say what
/// was guessed with less than certainty, what was dropped and where.
pub fn read_log(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Log>> {
    let format = detect_format(bytes, file_name, options);
    let parsed = match format {
        Format::Delimited => delimited::read(bytes, file_name, options)?,
        Format::Ulog => ulog::read(bytes, file_name, options)?,
        Format::Dataflash => dataflash::read(bytes, file_name, options)?,
        Format::Hdf5 => hdf5::read(bytes, file_name, options)?,
    };
    require_samples(&parsed.value, file_name, format)?;
    Ok(parsed)
}

/// Every compass of an autopilot log (DataFlash, ULog), each read into its own [`Log`] from one
/// decoding of the file, by the name `mag_instance` takes; `None` for other formats.
pub fn read_each_magnetometer(
    bytes: &[u8],
    file_name: &str,
    options: &ReadOptions,
) -> Option<Result<Vec<(String, Result<Parsed<Log>>)>>> {
    let format = detect_format(bytes, file_name, options);
    let each = match format {
        Format::Ulog => ulog::read_each(bytes, file_name, options),
        Format::Dataflash => dataflash::read_each(bytes, file_name, options),
        _ => return None,
    };
    Some(each.map(|logs| {
        logs.into_iter()
            .map(|(id, log)| {
                let log = log.and_then(|p| require_samples(&p.value, file_name, format).map(|_| p));
                (id, log)
            })
            .collect()
    }))
}

/// [`read_log`] from a stream (an open file, standard input): the same log and warnings, with
/// less memory. Delimited text is read in chunks of [`delimited::CHUNK_BYTES`] and never held
/// whole; ULog, DataFlash and HDF5 (detected from the first bytes, the options or the name, as
/// [`detect_format`] does) are read whole first.
pub fn read_log_from(
    mut reader: impl std::io::Read,
    file_name: &str,
    options: &ReadOptions,
) -> Result<Parsed<Log>> {
    use std::io::Read as _;
    let io =
        |e: std::io::Error| Error::new(ErrorKind::Io, format!("{file_name}: reading failed: {e}"));
    let mut head = Vec::new();
    (&mut reader)
        .take(4096)
        .read_to_end(&mut head)
        .map_err(io)?;
    let format = detect_format(&head, file_name, options);
    if format != Format::Delimited {
        reader.read_to_end(&mut head).map_err(io)?;
        return read_log(&head, file_name, options);
    }
    let parsed = delimited::read_from(reader, head, file_name, options, delimited::CHUNK_BYTES)?;
    require_samples(&parsed.value, file_name, format)?;
    Ok(parsed)
}

/// Refuse a log without samples, saying how to look into the file.
pub(crate) fn require_samples(log: &Log, file_name: &str, format: Format) -> Result<()> {
    if log.is_empty() {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{file_name}: no usable magnetometer sample with attitude was found ({}); run \
                 `magcomp inspect {file_name}` to see what the file contains",
                format.name()
            ),
        ));
    }
    Ok(())
}

/// Describe what a file contains: streams, rates, duration, time span, position, the mapping
/// guess and the magnetometer and attitude sources a fit would use.
pub fn inspect(bytes: &[u8], file_name: &str, options: &ReadOptions) -> Result<Parsed<Inspection>> {
    inspect::inspect(bytes, file_name, options)
}

pub use inspect::inspect_read;
