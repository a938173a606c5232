//! A throughput benchmark of the delimited reader that runs alike natively
//! (`examples/bench_read.rs`) and in WebAssembly (`bench_read_csv` in `wasm.rs`, printed by
//! `scripts/bench-wasm.mjs`): a generated CSV like the reference file of issue 11 (7 columns,
//! about 9 significant digits, units in the names) parsed into a [`Log`](crate::log::Log) from
//! bytes in memory, best of a few repeats, timed with the caller's clock.

use serde::Serialize;

use crate::error::Result;
use crate::log::{read_log, ReadOptions};

/// Timing of [`bench_read`].
#[derive(Debug, Clone, Serialize)]
pub struct BenchRead {
    /// The rows of the generated text (for the DataFlash benchmark, its messages).
    pub rows: usize,
    /// The size of the generated text.
    pub bytes: usize,
    pub repeats: usize,
    /// The fastest of the repeats, milliseconds.
    pub best_ms: f64,
    /// Megabytes (10⁶ bytes) of text per second in the fastest repeat.
    pub mb_per_s: f64,
    /// The samples of the log read.
    pub samples: usize,
}

/// A CSV of `rows` rows, `time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg`: a
/// 100 Hz clock, field components of up to ±60 000 nT with 4 decimals, angles with 6 decimals;
/// the same bytes for the same `rows` on every platform.
pub fn bench_csv(rows: usize) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = move || {
        // xorshift64*, top 53 bits.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut text = String::with_capacity(rows * 80 + 64);
    text.push_str("time_s,mag_x_nt,mag_y_nt,mag_z_nt,roll_deg,pitch_deg,yaw_deg\n");
    for k in 0..rows {
        let t = k as f64 * 0.01;
        let b: [f64; 3] = [
            (uniform() - 0.5) * 120_000.0,
            (uniform() - 0.5) * 120_000.0,
            (uniform() - 0.5) * 120_000.0,
        ];
        let roll = (uniform() - 0.5) * 180.0;
        let pitch = (uniform() - 0.5) * 120.0;
        let yaw = (uniform() - 0.5) * 360.0;
        let _ = writeln!(
            text,
            "{t:.2},{:.4},{:.4},{:.4},{roll:.6},{pitch:.6},{yaw:.6}",
            b[0], b[1], b[2]
        );
    }
    text.into_bytes()
}

/// Read [`bench_csv`]`(rows)` from memory `repeats` times; the fastest run.
pub fn bench_read(rows: usize, repeats: usize, now_ms: &dyn Fn() -> f64) -> Result<BenchRead> {
    timed_read(&bench_csv(rows), "bench.csv", rows, repeats, now_ms)
}

/// Read `bytes` (a log named `file_name`, of `rows` rows or messages) from memory `repeats`
/// times with [`read_log`]; the fastest run.
pub fn timed_read(
    bytes: &[u8],
    file_name: &str,
    rows: usize,
    repeats: usize,
    now_ms: &dyn Fn() -> f64,
) -> Result<BenchRead> {
    let mut best_ms = f64::INFINITY;
    let mut samples = 0;
    for _ in 0..repeats.max(1) {
        let t0 = now_ms();
        let parsed = read_log(bytes, file_name, &ReadOptions::default())?;
        best_ms = best_ms.min(now_ms() - t0);
        samples = parsed.value.len();
    }
    Ok(BenchRead {
        rows,
        bytes: bytes.len(),
        repeats: repeats.max(1),
        best_ms,
        mb_per_s: bytes.len() as f64 / 1e6 / (best_ms / 1e3),
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bench_file_reads_whole() {
        let bytes = bench_csv(1000);
        let text = std::str::from_utf8(&bytes).unwrap();
        assert_eq!(text.lines().count(), 1001);
        let log = read_log(&bytes, "bench.csv", &ReadOptions::default())
            .unwrap()
            .value;
        assert_eq!(log.len(), 1000);
        let clock = std::time::Instant::now();
        let now = || clock.elapsed().as_secs_f64() * 1e3;
        let r = bench_read(1000, 2, &now).unwrap();
        assert_eq!((r.samples, r.bytes, r.repeats), (1000, bytes.len(), 2));
        assert!(r.best_ms >= 0.0 && r.mb_per_s > 0.0);
    }
}
