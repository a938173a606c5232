//! A throughput benchmark of the DataFlash reader that runs alike natively
//! (`examples/bench_read.rs`) and in WebAssembly (`bench_read_dataflash` in `wasm.rs`, printed by
//! `scripts/bench-wasm.mjs`): a generated ArduPilot 4.x log with the message mix of a real flight
//! (`ap437` in `../shared/data/flights`: per 100 ms two `MAG` instances, `ATT`, `BAT`, `RATE`,
//! eight `IMU` and three each of `XKF1`…`XKF4`, and `GPS` every 200 ms; all with `FMTU`), read
//! into a [`Log`](crate::log::Log) from bytes in memory, best of a few repeats, timed with the
//! caller's clock.

use crate::error::Result;
use crate::log::delimited::bench::{timed_read, BenchRead};

/// The message types of the generated log, as `ap437` defines them: name, format, labels, FMTU
/// unit and multiplier ids.
const TYPES: [(&str, &str, &str, &str, &str); 10] = [
    (
        "MAG",
        "QBhhhhhhhhhBI",
        "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S",
        "s#GGGGGGGGG-s",
        "F-CCCCCCCCC-F",
    ),
    (
        "ATT",
        "QccccCCCCB",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF",
        "sddddhhdh-",
        "FBBBBBBBB-",
    ),
    (
        "BAT",
        "QBfffffcfB",
        "TimeUS,Instance,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct",
        "s#vvAaXOw%",
        "F-000C0?00",
    ),
    (
        "GPS",
        "QBBIHBcLLeffffB",
        "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
        "s#---SmDUmnhnh-",
        "F----0BGGB000--",
    ),
    (
        "IMU",
        "QBffffffIIfBBHH",
        "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
        "s#EEEooo--O--zz",
        "F-000000-----00",
    ),
    (
        "RATE",
        "Qffffffffffff",
        "TimeUS,RDes,R,ROut,PDes,P,POut,YDes,Y,YOut,ADes,A,AOut",
        "skk-kk-kk-oo-",
        "F?????????BB-",
    ),
    (
        "XKF1",
        "QBccCfffffffccce",
        "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
        "s#ddhnnnnmmmkkkm",
        "F-BBB0000000BBBB",
    ),
    (
        "XKF2",
        "QBccccchhhhhhfff",
        "TimeUS,C,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,IDX,IDY,IS",
        "s#---nnGGGGGGoor",
        "F----BBCCCCCC000",
    ),
    (
        "XKF3",
        "QBcccccchhhccff",
        "TimeUS,C,IVN,IVE,IVD,IPN,IPE,IPD,IMX,IMY,IMZ,IYAW,IVT,RErr,ErSc",
        "s#nnnmmmGGGd?--",
        "F-BBBBBBCCCBB00",
    ),
    (
        "XKF4",
        "QBcccccfffHBIHb",
        "TimeUS,C,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI",
        "s#------mm-----",
        "F-------??-----",
    ),
];

/// Appends one message: the header and the payload.
fn message(out: &mut Vec<u8>, msg_type: u8, payload: &[u8]) {
    out.extend_from_slice(&[0xA3, 0x95, msg_type]);
    out.extend_from_slice(payload);
}

/// `text` as a NUL-padded field of `n` bytes.
fn text(out: &mut Vec<u8>, text: &str, n: usize) {
    let bytes = text.as_bytes();
    out.extend((0..n).map(|k| bytes.get(k).copied().unwrap_or(0)));
}

/// A payload of `format`: each field from `value(k)`, converted to the field's type (integer
/// fields rounded; centi formats multiplied by 100, as ArduPilot stores them).
fn payload(format: &str, value: impl Fn(usize) -> f64) -> Vec<u8> {
    let mut p = Vec::new();
    for (k, c) in format.chars().enumerate() {
        let v = value(k);
        match c {
            'B' | 'M' => p.push(v as u8),
            'b' => p.push(v as i8 as u8),
            'h' => p.extend_from_slice(&(v as i16).to_le_bytes()),
            'H' => p.extend_from_slice(&(v as u16).to_le_bytes()),
            'c' => p.extend_from_slice(&((v * 100.0) as i16).to_le_bytes()),
            'C' => p.extend_from_slice(&((v * 100.0) as u16).to_le_bytes()),
            'e' => p.extend_from_slice(&((v * 100.0) as i32).to_le_bytes()),
            'i' | 'L' => p.extend_from_slice(&(v as i32).to_le_bytes()),
            'I' => p.extend_from_slice(&(v as u32).to_le_bytes()),
            'Q' => p.extend_from_slice(&(v as u64).to_le_bytes()),
            'f' => p.extend_from_slice(&(v as f32).to_le_bytes()),
            _ => unreachable!("the generated formats use no other character"),
        }
    }
    p
}

/// A DataFlash log of `seconds` of flight (see the module docs); the same bytes for the same
/// `seconds` on every platform.
pub fn bench_bin(seconds: f64) -> Vec<u8> {
    let mut out = Vec::new();
    let fmt = |out: &mut Vec<u8>, ty: u8, name: &str, format: &str, labels: &str| {
        let size: usize = format
            .chars()
            .map(|c| super::frame::field_size(c).unwrap_or(0))
            .sum();
        let mut p = vec![ty, (size + 3) as u8];
        text(&mut p, name, 4);
        text(&mut p, format, 16);
        text(&mut p, labels, 64);
        message(out, super::frame::FMT_TYPE, &p);
    };
    fmt(
        &mut out,
        0x80,
        "FMT",
        "BBnNZ",
        "Type,Length,Name,Format,Labels",
    );
    fmt(
        &mut out,
        0x81,
        "FMTU",
        "QBNN",
        "TimeUS,FmtType,UnitIds,MultIds",
    );
    for (k, (name, format, labels, _, _)) in TYPES.iter().enumerate() {
        fmt(&mut out, 0x82 + k as u8, name, format, labels);
    }
    for (k, (_, _, _, units, mults)) in TYPES.iter().enumerate() {
        let mut p = 0u64.to_le_bytes().to_vec();
        p.push(0x82 + k as u8);
        text(&mut p, units, 16);
        text(&mut p, mults, 16);
        message(&mut out, 0x81, &p);
    }
    let ty = |name: &str| 0x82 + TYPES.iter().position(|t| t.0 == name).unwrap_or(0) as u8;
    let format = |name: &str| TYPES.iter().find(|t| t.0 == name).map_or("", |t| t.1);
    // Steps of 12.5 ms: IMU at 80 Hz, MAG (two instances) at 10 Hz each, the rest as listed.
    let steps = (seconds * 80.0) as u64;
    for k in 0..steps {
        let t_us = 60_000_000 + k * 12_500;
        let t = t_us as f64 * 1e-6;
        let (roll, pitch, yaw) = (
            20.0 * (0.7 * t).sin(),
            10.0 * (0.5 * t).cos(),
            (9.0 * t) % 360.0,
        );
        let imu = payload(format("IMU"), |f| match f {
            0 => t_us as f64,
            2..=4 => 0.01 * (t + f as f64).sin(),
            7 => -9.8,
            10 => 40.0,
            13 | 14 => 1000.0,
            _ => 0.0,
        });
        message(&mut out, ty("IMU"), &imu);
        if k % 8 == 0 {
            for instance in 0..2 {
                // Milligauss, a field of about 500 mG turning with the heading.
                let (s, c) = (yaw.to_radians().sin(), yaw.to_radians().cos());
                let mag = payload(format("MAG"), |f| match f {
                    0 => t_us as f64,
                    1 => instance as f64,
                    2 => 200.0 * c + 15.0,
                    3 => -200.0 * s - 40.0,
                    4 => 420.0 + 5.0 * (t * 3.0).sin(),
                    5..=7 => 10.0,
                    11 => 1.0,
                    12 => t_us as f64,
                    _ => 0.0,
                });
                message(&mut out, ty("MAG"), &mag);
            }
            let att = payload(format("ATT"), |f| match f {
                0 => t_us as f64,
                1 | 2 => roll,
                3 | 4 => pitch,
                5 | 6 => yaw,
                _ => 0.0,
            });
            message(&mut out, ty("ATT"), &att);
            let bat = payload(format("BAT"), |f| match f {
                0 => t_us as f64,
                2 | 3 => 15.8,
                4 => 12.0 + 6.0 * (0.2 * t).sin(),
                7 => 31.0,
                _ => 0.0,
            });
            message(&mut out, ty("BAT"), &bat);
            let rate = payload(format("RATE"), |f| if f == 0 { t_us as f64 } else { 0.1 });
            message(&mut out, ty("RATE"), &rate);
            for _ in 0..3 {
                for name in ["XKF1", "XKF2", "XKF3", "XKF4"] {
                    let xkf = payload(format(name), |f| match f {
                        0 => t_us as f64,
                        2 => roll,
                        3 => pitch,
                        4 => yaw,
                        _ => 0.1,
                    });
                    message(&mut out, ty(name), &xkf);
                }
            }
        }
        if k % 16 == 0 {
            // GPS week 2269 (July 2023), 3D fix near Bristol.
            let gps = payload(format("GPS"), |f| match f {
                0 => t_us as f64,
                2 => 3.0,
                3 => 378_000_000.0 + t * 1e3,
                4 => 2269.0,
                5 => 14.0,
                6 => 0.8,
                7 => 515_000_000.0 + 100.0 * (0.1 * t).sin(),
                8 => -25_000_000.0 + 100.0 * (0.1 * t).cos(),
                9 => 60.0,
                _ => 0.0,
            });
            message(&mut out, ty("GPS"), &gps);
        }
    }
    out
}

/// Read [`bench_bin`]`(seconds)` from memory `repeats` times; the fastest run. `rows` is the
/// number of messages of the generated log.
pub fn bench_read(seconds: f64, repeats: usize, now_ms: &dyn Fn() -> f64) -> Result<BenchRead> {
    let bytes = bench_bin(seconds);
    let messages = super::frame::Framer::new(&bytes).count();
    timed_read(&bytes, "bench.bin", messages, repeats, now_ms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{read_log, ReadOptions};

    #[test]
    fn the_bench_log_reads_whole() {
        let bytes = bench_bin(60.0);
        let parsed = read_log(&bytes, "bench.bin", &ReadOptions::default()).unwrap();
        // MAG instance 0 at 10 Hz for 60 s (the reader's default magnetometer).
        assert_eq!(parsed.value.len(), 600);
        assert!(parsed.value.position.is_some() && parsed.value.utc_unix_s.is_some());
        let clock = std::time::Instant::now();
        let now = || clock.elapsed().as_secs_f64() * 1e3;
        let r = bench_read(60.0, 2, &now).unwrap();
        // 4800 IMU; 600 times 2 MAG, ATT, BAT, RATE and 12 XKF; 300 GPS; 12 FMT and 10 FMTU.
        assert_eq!(
            (r.samples, r.bytes, r.rows),
            (600, bytes.len(), 4800 + 600 * 17 + 300 + 22)
        );
        assert!(r.best_ms >= 0.0 && r.mb_per_s > 0.0);
    }
}
