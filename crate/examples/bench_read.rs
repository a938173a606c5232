//! Reader throughput: a generated 1e6-row, 7-column CSV (about 76 MB) and a large generated ULog,
//! each written to a temporary file, read back and parsed with `magcomp::log::read_log`.
//!
//! Run with `cargo run --release --example bench_read [-- ROWS [csv]]` (`csv`: skip the ULog). Prints MB/s for the parse alone
//! (bytes already in memory, including dialect sniffing, the mapping guess, unit guesses and the
//! conversion into the internal frames) and for file read plus parse.

#[path = "../tests/readers_util/mod.rs"]
mod readers_util;

use std::io::Write as _;
use std::time::Instant;

use magcomp::log::{read_log, ReadOptions};

/// CPU seconds used by this process so far (user + system, from /proc; `None` elsewhere). On a
/// shared machine wall-clock throughput depends on the load, CPU-time throughput much less.
fn cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/stat").ok()?;
    let after = text.rsplit_once(')')?.1;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn main() {
    let rows: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let dir = std::env::temp_dir();

    // The CSV: time, three field components in nT, roll/pitch/yaw in degrees.
    let path = dir.join(format!("magcomp_bench_{}.csv", std::process::id()));
    {
        let mut rng = readers_util::XorShift(42);
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path).expect("temp file"));
        writeln!(out, "time,mag_x,mag_y,mag_z,roll,pitch,yaw").unwrap();
        for k in 0..rows {
            let t = k as f64 * 0.01;
            let r = (rng.uniform() - 0.5) * 60.0;
            let p = (rng.uniform() - 0.5) * 60.0;
            let y = (rng.uniform() - 0.5) * 360.0;
            let bx = 20000.0 + (rng.uniform() - 0.5) * 40000.0;
            let by = (rng.uniform() - 0.5) * 40000.0;
            let bz = 33000.0 + (rng.uniform() - 0.5) * 20000.0;
            writeln!(out, "{t:.6},{bx:.3},{by:.3},{bz:.3},{r:.6},{p:.6},{y:.6}").unwrap();
        }
    }
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
    let mut best_parse = f64::INFINITY;
    let mut best_total = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let mut samples = 0;
    for _ in 0..5 {
        let t0 = Instant::now();
        let bytes = std::fs::read(&path).expect("read back");
        let t1 = Instant::now();
        let c1 = cpu_s();
        let parsed = read_log(&bytes, "bench.csv", &ReadOptions::default()).expect("parse");
        let t2 = Instant::now();
        if let (Some(a), Some(b)) = (c1, cpu_s()) {
            best_cpu = best_cpu.min(b - a);
        }
        samples = parsed.value.len();
        best_parse = best_parse.min((t2 - t1).as_secs_f64());
        best_total = best_total.min((t2 - t0).as_secs_f64());
    }
    let _ = std::fs::remove_file(&path);
    println!(
        "csv   {rows} rows x 7 columns, {size:.1} MB: parse {:.0} MB/s ({:.3} s), read+parse {:.0} MB/s ({:.3} s), parse per CPU second {:.0} MB/s, {samples} samples",
        size / best_parse,
        best_parse,
        size / best_total,
        best_total,
        size / best_cpu
    );

    if std::env::args().nth(2).as_deref() == Some("csv") {
        return;
    }

    // The ULog: vehicle_magnetometer at 100 Hz, vehicle_attitude at 250 Hz, plus filler topics.
    let path = dir.join(format!("magcomp_bench_{}.ulg", std::process::id()));
    let seconds = (rows as f64 / 100.0).max(10.0);
    let bytes = readers_util::bench_ulog(seconds);
    std::fs::write(&path, &bytes).expect("temp file");
    let size = bytes.len() as f64 / 1e6;
    drop(bytes);
    let mut best_parse = f64::INFINITY;
    for _ in 0..3 {
        let bytes = std::fs::read(&path).expect("read back");
        let t1 = Instant::now();
        let parsed = read_log(&bytes, "bench.ulg", &ReadOptions::default()).expect("parse");
        best_parse = best_parse.min(t1.elapsed().as_secs_f64());
        samples = parsed.value.len();
    }
    let _ = std::fs::remove_file(&path);
    println!(
        "ulog  {seconds:.0} s of flight, {size:.1} MB: parse {:.0} MB/s ({:.3} s), {samples} samples",
        size / best_parse,
        best_parse
    );
}
