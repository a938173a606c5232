//! Test tools for the reader tests: a seeded PRNG and small ULog and DataFlash writers.
#![allow(dead_code)]

/// A xorshift64* generator: deterministic, good enough for fuzzing.
pub struct XorShift(pub u64);

impl XorShift {
    pub fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `0..n` (0 when n is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }

    pub fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Little-endian payload builder.
#[derive(Default, Clone)]
pub struct Bytes(pub Vec<u8>);

impl Bytes {
    pub fn new() -> Self {
        Bytes(Vec::new())
    }
    pub fn u8(mut self, v: u8) -> Self {
        self.0.push(v);
        self
    }
    pub fn u16(mut self, v: u16) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn i16(mut self, v: i16) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u32(mut self, v: u32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn i32(mut self, v: i32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u64(mut self, v: u64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f32(mut self, v: f32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f64(mut self, v: f64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn raw(mut self, b: &[u8]) -> Self {
        self.0.extend_from_slice(b);
        self
    }
    /// A fixed-size, NUL-padded string field.
    pub fn str_n(mut self, s: &str, n: usize) -> Self {
        let mut b = s.as_bytes().to_vec();
        b.resize(n, 0);
        self.0.extend_from_slice(&b[..n]);
        self
    }
}

/// A minimal ULog writer (format version 1). As PX4's logger does, data payloads leave out the
/// trailing `_padding` bytes of their format: header, flag bits, formats, info, parameters,
/// subscriptions and data messages.
pub struct ULogWriter {
    pub buf: Vec<u8>,
}

impl ULogWriter {
    pub fn new() -> Self {
        let mut buf = vec![0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35, 0x01];
        buf.extend_from_slice(&0u64.to_le_bytes());
        let mut w = ULogWriter { buf };
        w.message(b'B', &[0u8; 40]);
        w
    }
    pub fn message(&mut self, kind: u8, payload: &[u8]) {
        self.buf
            .extend_from_slice(&(payload.len() as u16).to_le_bytes());
        self.buf.push(kind);
        self.buf.extend_from_slice(payload);
    }
    /// `format("sensor_mag", "uint64_t timestamp;float x;...")`.
    pub fn format(&mut self, name: &str, fields: &str) {
        self.message(b'F', format!("{name}:{fields}").as_bytes());
    }
    pub fn info_str(&mut self, key: &str, value: &str) {
        let k = format!("char[{}] {key}", value.len());
        let mut p = vec![k.len() as u8];
        p.extend_from_slice(k.as_bytes());
        p.extend_from_slice(value.as_bytes());
        self.message(b'I', &p);
    }
    pub fn info_u32(&mut self, key: &str, value: u32) {
        let k = format!("uint32_t {key}");
        let mut p = vec![k.len() as u8];
        p.extend_from_slice(k.as_bytes());
        p.extend_from_slice(&value.to_le_bytes());
        self.message(b'I', &p);
    }
    pub fn param_f32(&mut self, name: &str, v: f32) {
        let k = format!("float {name}");
        let mut p = vec![k.len() as u8];
        p.extend_from_slice(k.as_bytes());
        p.extend_from_slice(&v.to_le_bytes());
        self.message(b'P', &p);
    }
    pub fn param_i32(&mut self, name: &str, v: i32) {
        let k = format!("int32_t {name}");
        let mut p = vec![k.len() as u8];
        p.extend_from_slice(k.as_bytes());
        p.extend_from_slice(&v.to_le_bytes());
        self.message(b'P', &p);
    }
    pub fn subscribe(&mut self, msg_id: u16, multi_id: u8, name: &str) {
        let mut p = vec![multi_id];
        p.extend_from_slice(&msg_id.to_le_bytes());
        p.extend_from_slice(name.as_bytes());
        self.message(b'A', &p);
    }
    pub fn data(&mut self, msg_id: u16, payload: &Bytes) {
        let mut p = msg_id.to_le_bytes().to_vec();
        p.extend_from_slice(&payload.0);
        self.message(b'D', &p);
    }
}

pub const SENSOR_MAG_FMT: &str = "uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float y;float z;float temperature;uint32_t error_count;bool is_external;uint8_t[7] _padding0";
pub const VEHICLE_MAG_FMT: &str = "uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float[3] magnetometer_ga;uint8_t calibration_count;uint8_t[3] _padding0";
pub const ATTITUDE_FMT: &str = "uint64_t timestamp;float[4] q;float[4] delta_q_reset;uint8_t quat_reset_counter;uint8_t[7] _padding0";
pub const GPS_FMT: &str = "uint64_t timestamp;uint64_t time_utc_usec;int32_t lat;int32_t lon;int32_t alt;int32_t alt_ellipsoid;float eph;uint8_t fix_type;uint8_t[3] _padding0";

/// A large synthetic ULog for the benchmark: vehicle_magnetometer at 100 Hz, vehicle_attitude
/// at 250 Hz and a filler topic at 500 Hz, for `seconds` of flight.
pub fn bench_ulog(seconds: f64) -> Vec<u8> {
    let mut w = ULogWriter::new();
    w.info_str("sys_name", "PX4");
    w.format("vehicle_magnetometer", VEHICLE_MAG_FMT);
    w.format("vehicle_attitude", ATTITUDE_FMT);
    w.format(
        "sensor_accel",
        "uint64_t timestamp;float x;float y;float z;float temperature",
    );
    w.subscribe(0, 0, "vehicle_magnetometer");
    w.subscribe(1, 0, "vehicle_attitude");
    w.subscribe(2, 0, "sensor_accel");
    let steps = (seconds * 500.0) as u64;
    for k in 0..steps {
        let t_us = 1_000_000 + k * 2000;
        let t = t_us as f64 * 1e-6;
        if k % 2 == 0 {
            let (r, p, y) = (0.3 * (0.7 * t).sin(), 0.2 * (0.5 * t).cos(), 0.1 * t);
            let q = nalgebra::UnitQuaternion::from_euler_angles(r, p, y).into_inner();
            let b = Bytes::new()
                .u64(t_us)
                .f32(q.w as f32)
                .f32(q.i as f32)
                .f32(q.j as f32)
                .f32(q.k as f32)
                .raw(&[0u8; 16])
                .u8(0);
            w.data(1, &b);
        }
        if k % 5 == 0 {
            let b = Bytes::new()
                .u64(t_us)
                .u64(t_us)
                .u32(1)
                .f32(0.2)
                .f32(0.01)
                .f32(0.45)
                .u8(0);
            w.data(0, &b);
        }
        let b = Bytes::new().u64(t_us).f32(0.1).f32(0.2).f32(-9.8).f32(25.0);
        w.data(2, &b);
    }
    w.buf
}

/// A minimal DataFlash writer: FMT (with the bootstrap FMT of FMT), FMTU, PARM and data.
pub struct DataFlashWriter {
    pub buf: Vec<u8>,
    next_type: u8,
    /// name → (type id, format)
    pub types: std::collections::BTreeMap<String, (u8, String)>,
}

fn df_size(c: char) -> usize {
    match c {
        'b' | 'B' | 'M' => 1,
        'h' | 'H' | 'c' | 'C' => 2,
        'i' | 'I' | 'e' | 'E' | 'f' | 'L' | 'n' => 4,
        'q' | 'Q' | 'd' => 8,
        'N' => 16,
        'Z' | 'a' => 64,
        _ => panic!("format char {c}"),
    }
}

impl DataFlashWriter {
    pub fn new() -> Self {
        let mut w = DataFlashWriter {
            buf: Vec::new(),
            next_type: 0x81,
            types: Default::default(),
        };
        w.fmt_raw(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Labels");
        w.define("FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", None);
        w.define("PARM", "QNf", "TimeUS,Name,Value", None);
        w
    }

    fn fmt_raw(&mut self, ty: u8, len: u8, name: &str, format: &str, labels: &str) {
        self.buf.extend_from_slice(&[0xA3, 0x95, 0x80]);
        let p = Bytes::new()
            .u8(ty)
            .u8(len)
            .str_n(name, 4)
            .str_n(format, 16)
            .str_n(labels, 64);
        self.buf.extend_from_slice(&p.0);
    }

    /// Define a message type; `units` = (unit ids, multiplier ids) writes an FMTU for it.
    pub fn define(
        &mut self,
        name: &str,
        format: &str,
        labels: &str,
        units: Option<(&str, &str)>,
    ) -> u8 {
        let ty = self.next_type;
        self.next_type += 1;
        let len = 3 + format.chars().map(df_size).sum::<usize>();
        self.fmt_raw(ty, len as u8, name, format, labels);
        self.types
            .insert(name.to_string(), (ty, format.to_string()));
        if let Some((u, m)) = units {
            let p = Bytes::new().u64(0).u8(ty).str_n(u, 16).str_n(m, 16);
            self.write("FMTU", &p);
        }
        ty
    }

    pub fn write(&mut self, name: &str, payload: &Bytes) {
        let (ty, format) = self.types[name].clone();
        let want: usize = format.chars().map(df_size).sum();
        assert_eq!(payload.0.len(), want, "payload of {name}");
        self.buf.extend_from_slice(&[0xA3, 0x95, ty]);
        self.buf.extend_from_slice(&payload.0);
    }

    pub fn param(&mut self, name: &str, value: f32) {
        let p = Bytes::new().u64(0).str_n(name, 16).f32(value);
        self.write("PARM", &p);
    }
}

impl ULogWriter {
    /// A logger dropout of `ms` milliseconds.
    pub fn dropout(&mut self, ms: u16) {
        self.message(b'O', &ms.to_le_bytes());
    }
    /// A sync message (the 8-byte magic of the ULog spec).
    pub fn sync(&mut self) {
        self.message(b'S', &[0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12]);
    }
    /// Points the flag-bits message's first appended-data offset at the current end of the file
    /// (the writer's `B` message is at byte 16; its offsets start 16 bytes into the payload).
    pub fn mark_appended_here(&mut self) {
        let at = self.buf.len() as u64;
        let o = 16 + 3 + 16;
        self.buf[o..o + 8].copy_from_slice(&at.to_le_bytes());
    }
}

impl DataFlashWriter {
    /// A writer without FMTU and PARM (ArduPilot before 3.6 defines PARM as `Nf`).
    pub fn new_old() -> Self {
        let mut w = DataFlashWriter {
            buf: Vec::new(),
            next_type: 0x81,
            types: Default::default(),
        };
        w.fmt_raw(0x80, 89, "FMT", "BBnNZ", "Type,Length,Name,Format,Labels");
        w.define("PARM", "Nf", "Name,Value", None);
        w
    }

    /// An old-style PARM (no time stamp).
    pub fn param_old(&mut self, name: &str, value: f32) {
        let p = Bytes::new().str_n(name, 16).f32(value);
        self.write("PARM", &p);
    }

    /// Writes an FMTU for a type defined earlier (ArduPilot 4.x writes them late).
    pub fn units_for(&mut self, name: &str, units: &str, mults: &str) {
        let ty = self.types[name].0;
        let p = Bytes::new().u64(0).u8(ty).str_n(units, 16).str_n(mults, 16);
        self.write("FMTU", &p);
    }

    /// Writes an FMT with a given (possibly impossible) length.
    pub fn raw_fmt(&mut self, ty: u8, len: u8, name: &str, format: &str, labels: &str) {
        self.fmt_raw(ty, len, name, format, labels);
    }
}
