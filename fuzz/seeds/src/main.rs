//! Writes the seed corpora of the fuzz targets into `CORPUS/<target>/`:
//! `magcomp-fuzz-seeds CORPUS [SHARED_DATA]`. A reader's end-to-end target and its reader-only
//! twin (`dataflash` and `dataflash_read`, …) get the same seeds.
//!
//! Seeds are generated here (simulated CSVs in every attitude convention and several dialects,
//! a ULog and DataFlash fixture made with the test writers of `crate/tests/readers_util`, report
//! JSON from a real fit) and, when `SHARED_DATA` (`../shared/data`) is given and present, taken
//! from the real files there. Real logs are never copied whole (they are not ours to commit and
//! are megabytes long): each becomes a shortened but well-formed log of at most 64 KiB that keeps
//! every definition and parameter message and the first few messages of each data type, so the
//! fuzzer starts from inputs that reach deep into the readers. Files are named by content, so a
//! rerun rewrites the same names.

#[path = "../../../crate/tests/readers_util/mod.rs"]
mod readers_util;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use magcomp::pipeline::{self, FitRequest, SimulateRequest};
use nalgebra::{UnitQuaternion, Vector3};
use readers_util::{Bytes, DataFlashWriter};

/// The largest seed; scripts/fuzz.sh passes the same `-max_len`. Small inputs keep the fuzzer
/// fast: every input is read several times over (inspect, fit) under coverage instrumentation.
const MAX_SEED: usize = 16 * 1024;
/// Text seeds are cut to whole lines within this size.
const MAX_TEXT_SEED: usize = 8 * 1024;
/// Data messages kept per message type (DataFlash) or subscription (ULog) from a real log.
const PER_TYPE: usize = 12;
/// Parameter messages kept from a real log besides the magnetometer's own (`COMPASS_*`,
/// `CAL_MAG*`), which are always kept: the readers look those up by name.
const PARAMETERS: usize = 20;

/// Whether a parameter message is one the readers look up.
fn magnetometer_parameter(message: &[u8]) -> bool {
    message.windows(7).any(|w| w == b"COMPASS") || message.windows(7).any(|w| w == b"CAL_MAG")
}
/// The six control bytes of the delimited target that mean "guess everything".
const GUESS: [u8; 6] = [0; 6];

struct Corpus {
    root: PathBuf,
    written: BTreeMap<&'static str, usize>,
}

/// The reader-only targets and the end-to-end target whose input layout each shares: a seed of
/// the one is a seed of the other.
const TWINS: [(&str, &str); 3] = [
    ("dataflash", "dataflash_read"),
    ("ulog", "ulog_read"),
    ("delimited", "delimited_read"),
];

impl Corpus {
    /// Writes a seed of `target`, and of its reader-only twin when it has one.
    fn put(&mut self, target: &'static str, bytes: &[u8]) {
        self.put_one(target, bytes);
        if let Some(&(_, twin)) = TWINS.iter().find(|(t, _)| *t == target) {
            self.put_one(twin, bytes);
        }
    }

    fn put_one(&mut self, target: &'static str, bytes: &[u8]) {
        let dir = self.root.join(target);
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        // FNV-1a: a stable name for the same content.
        let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        });
        let path = dir.join(format!("seed-{hash:016x}"));
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        *self.written.entry(target).or_default() += 1;
    }

    fn delimited(&mut self, control: [u8; 6], text: &[u8]) {
        let mut input = control.to_vec();
        let mut end = text.len().min(MAX_TEXT_SEED);
        if end < text.len() {
            // Whole lines only, so that the last row is not a damaged one in every seed.
            end = text[..end]
                .iter()
                .rposition(|&b| b == b'\n')
                .map_or(end, |i| i + 1);
        }
        input.extend_from_slice(&text[..end]);
        self.put("delimited", &input);
    }
}

fn simulated(convention: &str, samples: usize, reference_columns: bool) -> String {
    pipeline::simulate(&SimulateRequest {
        samples: Some(samples),
        seed: Some(3),
        convention: Some(convention.into()),
        reference_columns: Some(reference_columns),
        ..SimulateRequest::default()
    })
    .expect("the simulator accepts its own options")
    .csv
}

fn delimited_seeds(corpus: &mut Corpus) -> String {
    let paper = simulated("paper", 40, true);
    for (convention, refs) in [("paper", false), ("aerospace", true), ("quaternion", false)] {
        corpus.delimited(GUESS, simulated(convention, 40, refs).as_bytes());
    }
    corpus.delimited(GUESS, paper.as_bytes());
    for separator in ["\t", ";", " ", "|"] {
        corpus.delimited(GUESS, paper.replace(',', separator).as_bytes());
    }
    // Survey-style names, CRLF line ends and a comment line.
    let body = &paper[paper.find('\n').unwrap_or(0)..];
    let survey =
        format!("# exported\r\nTime [s],Bx (nT),By (nT),Bz (nT),Alpha,Beta,Gamma,Hn,He,Hd{body}")
            .replace('\n', "\r\n");
    corpus.delimited(GUESS, survey.as_bytes());
    // The same file with explicit overrides: header, delimiter, convention, a mapping by index.
    corpus.delimited([0x09, 0x01, 3, 2, 4, 3], paper.as_bytes());
    corpus.delimited([0x41, 0x05, 0, 0, 0, 0], paper.as_bytes());
    paper
}

/// A DataFlash log the fit accepts: MAG, ATT and GPS (week and milliseconds) at Changsha, with
/// the onboard calibration parameters, and FMTU units when `with_units`.
fn dataflash_fixture(n: usize, with_units: bool) -> Vec<u8> {
    let mut w = DataFlashWriter::new();
    let units = |u: &'static str, m: &'static str| with_units.then_some((u, m));
    w.define(
        "MAG",
        "Qfffffffff",
        "TimeUS,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOfsX,MOfsY,MOfsZ",
        units("sGGGGGGGGG", "FCCCCCCCCC"),
    );
    w.define(
        "ATT",
        "QccccCCCC",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
        units("sddddhhdh", "FBBBBBBBB"),
    );
    w.define(
        "GPS",
        "QBIHBcLLefffB",
        "TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,U",
        units("s---SmDUmnhn-", "F---0BGGB000-"),
    );
    for (name, value) in [
        ("COMPASS_OFS_X", 12.0),
        ("COMPASS_OFS_Y", -30.0),
        ("COMPASS_OFS_Z", 5.0),
        ("COMPASS_DIA_X", 1.02),
        ("COMPASS_DIA_Y", 0.98),
        ("COMPASS_DIA_Z", 1.0),
        ("COMPASS_ODI_X", 0.01),
        ("COMPASS_ODI_Y", 0.0),
        ("COMPASS_ODI_Z", -0.01),
        ("COMPASS_SCALE", 1.0),
        ("COMPASS_ORIENT", 0.0),
    ] {
        w.param(name, value);
    }
    let h_mg = Vector3::new(351.867, -21.355, 332.659);
    for k in 0..n {
        let t = k as f64 / n as f64;
        let tau = std::f64::consts::TAU;
        let (roll, pitch, yaw) = (
            25.0 * (tau * 5.0 * t).cos(),
            20.0 * (tau * 7.0 * t).sin(),
            360.0 * t * 0.999,
        );
        let t_us = 10_000_000u64 + k as u64 * 100_000;
        let q = UnitQuaternion::from_euler_angles(
            roll.to_radians(),
            pitch.to_radians(),
            yaw.to_radians(),
        );
        let logged = q.inverse() * h_mg + Vector3::new(150.0, -80.0, 40.0);
        w.write(
            "ATT",
            &Bytes::new()
                .u64(t_us)
                .i16(0)
                .i16((roll * 100.0) as i16)
                .i16(0)
                .i16((pitch * 100.0) as i16)
                .u16(0)
                .u16((yaw * 100.0) as u16)
                .u16(0)
                .u16(0),
        );
        let mut mag = Bytes::new().u64(t_us + 10);
        for v in [
            logged.x, logged.y, logged.z, 12.0, -30.0, 5.0, 0.0, 0.0, 0.0,
        ] {
            mag = mag.f32(v as f32);
        }
        w.write("MAG", &mag);
        if k % 5 == 0 {
            w.write(
                "GPS",
                &Bytes::new()
                    .u64(t_us + 20)
                    .u8(3)
                    .u32(100_000 + k as u32 * 100)
                    .u16(2046)
                    .u8(12)
                    .i16(90)
                    .i32(282_000_000)
                    .i32(1_129_000_000)
                    .f32(50.0)
                    .f32(0.0)
                    .f32(0.0)
                    .f32(0.0)
                    .u8(1),
            );
        }
    }
    w.buf
}

/// Streams the readers use, by (a part of) their name: magnetometers, attitude, position and
/// time, the regressors, and logging dropouts. Only these survive the shortening of a real log.
const INTERESTING: [&str; 16] = [
    "MAG", "mag", "ATT", "att", "AHR", "NK", "XK", "GPS", "gps", "POS", "position", "BAT",
    "battery", "CURR", "CTUN", "RCOU",
];
const INTERESTING_TOO: [&str; 6] = ["ESC", "esc", "actuator", "thrust", "combined", "logging"];

fn interesting(name: &str) -> bool {
    INTERESTING
        .iter()
        .chain(&INTERESTING_TOO)
        .any(|part| name.contains(part))
}

/// A real DataFlash log shortened to a well-formed one: the FMT message of every type the
/// readers use and of the unit tables, those types' FMTU, every UNIT and MULT, the magnetometer's
/// PARM messages and [`PARAMETERS`] others, and the first [`PER_TYPE`] messages of each used type,
/// up to [`MAX_SEED`] bytes.
fn shorten_dataflash(bytes: &[u8]) -> Vec<u8> {
    // Pass 1: the framing (message lengths) and names of all types.
    let mut lengths: BTreeMap<u8, usize> = BTreeMap::from([(0x80, 89)]);
    let mut names: BTreeMap<u8, String> = BTreeMap::from([(0x80, "FMT".to_string())]);
    let mut messages: Vec<(u8, &[u8])> = Vec::new();
    let mut i = 0;
    while i + 3 <= bytes.len() {
        if bytes[i] != 0xA3 || bytes[i + 1] != 0x95 {
            i += 1;
            continue;
        }
        let ty = bytes[i + 2];
        let Some(&len) = lengths.get(&ty) else {
            i += 1;
            continue;
        };
        let Some(message) = bytes.get(i..i + len) else {
            break;
        };
        if ty == 0x80 && len >= 9 {
            lengths.insert(message[3], usize::from(message[4]).max(3));
            let name = String::from_utf8_lossy(&message[5..9]);
            names.insert(message[3], name.trim_end_matches('\0').to_string());
        }
        messages.push((ty, message));
        i += len;
    }
    let name_of = |ty: u8| names.get(&ty).map(String::as_str).unwrap_or("");
    let tables = ["FMT", "FMTU", "UNIT", "MULT", "PARM"];
    let keep_type = |ty: u8| tables.contains(&name_of(ty)) || interesting(name_of(ty));
    // Pass 2: what to keep.
    let mut kept: BTreeMap<u8, usize> = BTreeMap::new();
    let mut out = Vec::new();
    for (ty, message) in messages {
        let keep = match name_of(ty) {
            "FMT" => message.len() >= 4 && keep_type(message[3]),
            // FMTU: TimeUS (8 bytes) then the type it describes.
            "FMTU" => message.len() >= 12 && keep_type(message[11]),
            "UNIT" | "MULT" => true,
            "PARM" if magnetometer_parameter(message) => true,
            name => {
                let limit = if name == "PARM" { PARAMETERS } else { PER_TYPE };
                let count = kept.entry(ty).or_default();
                *count += 1;
                keep_type(ty) && *count <= limit
            }
        };
        if keep && out.len() + message.len() <= MAX_SEED {
            out.extend_from_slice(message);
        }
    }
    out
}

/// A real ULog shortened to a well-formed one: the header and flag bits, the info messages, the
/// formats and subscriptions of the topics the readers use (with the nested formats they
/// need), the magnetometer's parameters and [`PARAMETERS`] others, dropouts, and the first
/// [`PER_TYPE`] data messages of every kept subscription, up to [`MAX_SEED`] bytes.
fn shorten_ulog(bytes: &[u8]) -> Vec<u8> {
    let Some(header) = bytes.get(..16) else {
        return bytes.to_vec();
    };
    // Pass 1: framing, formats (name → field types) and subscriptions (msg id → topic).
    let mut messages: Vec<&[u8]> = Vec::new();
    let mut formats: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut i = 16;
    while i + 3 <= bytes.len() {
        let size = usize::from(u16::from_le_bytes([bytes[i], bytes[i + 1]]));
        let Some(message) = bytes.get(i..i + 3 + size) else {
            break;
        };
        let payload = &message[3..];
        match message[2] {
            b'F' => {
                let text = String::from_utf8_lossy(payload);
                if let Some((name, fields)) = text.split_once(':') {
                    let types = fields
                        .split(';')
                        .filter_map(|f| f.split_whitespace().next())
                        .map(|t| t.split('[').next().unwrap_or(t).to_string())
                        .collect();
                    formats.insert(name.to_string(), types);
                }
            }
            b'A' if payload.len() >= 3 => {
                let id = u16::from_le_bytes([payload[1], payload[2]]);
                topics.insert(id, String::from_utf8_lossy(&payload[3..]).to_string());
            }
            _ => {}
        }
        messages.push(message);
        i += 3 + size;
    }
    // The formats the kept topics need, nested ones included.
    let mut needed: Vec<String> = topics
        .values()
        .filter(|t| interesting(t))
        .cloned()
        .collect();
    let mut closure = std::collections::BTreeSet::new();
    while let Some(name) = needed.pop() {
        if closure.insert(name.clone()) {
            if let Some(types) = formats.get(&name) {
                needed.extend(types.iter().filter(|t| formats.contains_key(*t)).cloned());
            }
        }
    }
    // Pass 2: what to keep.
    let mut out = header.to_vec();
    let mut kept: BTreeMap<u16, usize> = BTreeMap::new();
    let mut parameters = 0;
    for message in messages {
        let payload = &message[3..];
        let keep = match message[2] {
            b'B' | b'O' => true,
            b'I' => payload.len() <= 256,
            b'F' => {
                let text = String::from_utf8_lossy(payload);
                text.split_once(':')
                    .is_some_and(|(name, _)| closure.contains(name))
            }
            b'A' => {
                payload.len() >= 3
                    && topics
                        .get(&u16::from_le_bytes([payload[1], payload[2]]))
                        .is_some_and(|t| interesting(t))
            }
            b'P' if magnetometer_parameter(message) => true,
            b'P' => {
                parameters += 1;
                parameters <= PARAMETERS
            }
            b'D' if payload.len() >= 2 => {
                let id = u16::from_le_bytes([payload[0], payload[1]]);
                let count = kept.entry(id).or_default();
                *count += 1;
                topics.get(&id).is_some_and(|t| interesting(t)) && *count <= PER_TYPE
            }
            _ => false,
        };
        if keep && out.len() + message.len() <= MAX_SEED {
            out.extend_from_slice(message);
        }
    }
    out
}

fn files_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files_under(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn real_seeds(corpus: &mut Corpus, shared: &Path) {
    let mut files = Vec::new();
    files_under(shared, &mut files);
    files.sort();
    for path in files {
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if bytes.starts_with(b"ULog") {
            corpus.put("ulog", &shorten_ulog(&bytes));
            corpus.put("ulog", &bytes[..bytes.len().min(MAX_SEED)]);
        } else if bytes.starts_with(&[0xA3, 0x95]) {
            corpus.put("dataflash", &shorten_dataflash(&bytes));
            corpus.put("dataflash", &bytes[..bytes.len().min(MAX_SEED)]);
        } else if ["csv", "txt", "xyz", "tsv", "dat"].contains(&ext.as_str())
            && !path.to_string_lossy().contains("LICENSE")
        {
            corpus.delimited(GUESS, &bytes);
        }
    }
}

fn report_seeds(corpus: &mut Corpus, csv: &str) {
    let outcome = pipeline::fit_bytes(csv.as_bytes(), "sim.csv", &FitRequest::default())
        .expect("the simulated log fits");
    let report = serde_json::to_string_pretty(&outcome.report).expect("the report serialises");
    corpus.put("report_model", report.as_bytes());
    corpus.put(
        "report_model",
        br#"{"a_sm": [[1.05, 0.03, 0.001], [-0.005, 0.97, 0.03], [-0.017, 0.0, 1.08]], "h_p": [2000, -1500, 3000]}"#,
    );
    corpus.put("report_model", br#"{"a_sm": [[1e308, 0, 0], [0, 1e-308, 0], [0, 0, -0.0]], "h_p": [1e300, -1e300, 5e-324]}"#);
    corpus.put("report_model", br#"{"a_sm": [[1, 2, 3], [2, 4, 6], [0, 0, 1]], "h_p": [0, 0, 0], "schema": "magcomp-report/1"}"#);
    // The exported parameter files of this report, for the parameter-file reader.
    for firmware in [
        magcomp::log::Firmware::ArduPilot,
        magcomp::log::Firmware::Px4,
    ] {
        if let Ok(out) = magcomp::firmware::export(&report, firmware, None, None) {
            corpus.put("params", out.value.text.as_bytes());
        }
    }
    corpus.put("params", b"COMPASS_OFS_X 1e38\nCOMPASS_DIA_X,0\nCOMPASS_DIA_Y,0\nCOMPASS_DIA_Z,0\nCOMPASS_SCALE,-1\n");
    corpus.put(
        "params",
        b"1\t1\tCAL_MAG0_XOFF\tnan\t9\n1\t1\tCAL_MAG0_ROT\t100\t6\n1\t1\tCAL_MAG0_XSCALE\t0\t9\n",
    );
}

/// HDF5 seeds: the h5py-written fixture of the tests (the C library's layout: symbol-table
/// groups, B-tree v1 chunk indexes, gzip and shuffle) and a short simulated survey as this crate
/// writes it, both under the 16 KiB the corpus keeps.
fn hdf5_seeds(corpus: &mut Corpus) {
    let fixture = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../crate/tests/data/magnav_h5py.h5"
    );
    if let Ok(bytes) = std::fs::read(fixture) {
        corpus.put("hdf5_read", &bytes);
    }
    let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.1).collect();
    let m: Vec<f64> = t.iter().map(|t| 52_000.0 + 30.0 * t.sin()).collect();
    let flux: Vec<Vec<f64>> = (0..3)
        .map(|i| t.iter().map(|t| 20_000.0 * (t + i as f64).cos()).collect())
        .collect();
    let names = [
        "tt",
        "mag_4_uc",
        "flux_b_x",
        "flux_b_y",
        "flux_b_z",
        "ins_roll",
        "ins_pitch",
        "ins_yaw",
    ];
    let values = [&t, &m, &flux[0], &flux[1], &flux[2], &t, &t, &m];
    let columns: Vec<magcomp::survey::xyz::Column<'_>> = names
        .iter()
        .zip(values)
        .map(|(name, values)| magcomp::survey::xyz::Column { name, values })
        .collect();
    if let Ok(bytes) = magcomp::log::hdf5::write(&columns) {
        corpus.put("hdf5_read", &bytes);
    }
}

fn main() {
    let mut args = std::env::args_os().skip(1);
    let Some(root) = args.next().map(PathBuf::from) else {
        eprintln!("usage: magcomp-fuzz-seeds CORPUS_DIR [SHARED_DATA_DIR]");
        std::process::exit(2);
    };
    let mut corpus = Corpus {
        root,
        written: BTreeMap::new(),
    };
    let csv = delimited_seeds(&mut corpus);
    corpus.put("ulog", &readers_util::bench_ulog(0.1));
    for with_units in [true, false] {
        corpus.put("dataflash", &dataflash_fixture(40, with_units));
    }
    report_seeds(&mut corpus, &csv);
    hdf5_seeds(&mut corpus);
    match args.next().map(PathBuf::from) {
        Some(shared) if shared.is_dir() => real_seeds(&mut corpus, &shared),
        Some(shared) => eprintln!(
            "[fuzz-seeds] {} is not there: generated seeds only",
            shared.display()
        ),
        None => {}
    }
    for (target, count) in &corpus.written {
        eprintln!("[fuzz-seeds] {target}: {count} seeds");
    }
}
