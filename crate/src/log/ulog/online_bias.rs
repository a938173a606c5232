//! PX4's online magnetometer bias, recovered from a log that holds both the raw and the
//! published field of one sensor.
//!
//! From PX4 1.13 `VehicleMagnetometer::Run` publishes, per sensor,
//!
//! ```text
//! vehicle_magnetometer = Correct(sensor_mag) − b,     Correct(m) = R · S · ((m + p · COMP) − OFF)
//! ```
//!
//! where `b` (`_calibration_estimator_bias`, body frame) is the bias `mag_bias_estimator`
//! learns: it is taken from `magnetometer_bias_estimate` only while disarmed
//! (`UpdateMagBiasEstimate`) and held for the whole flight, and cleared when a calibration is
//! saved. No parameter holds it, and the log's `magnetometer_bias_estimate` is usually reset at
//! arming, so it is recovered here as
//!
//! ```text
//! b = median_k ( Correct(sensor_mag_k) − vehicle_magnetometer(t_k) )
//! ```
//!
//! per component, with `vehicle_magnetometer` of the same `device_id` interpolated linearly to
//! each `sensor_mag` sample's `timestamp_sample` (both are logged at their own, low rates, and a
//! published value averages the samples since the last one). The median keeps the pairs taken
//! during fast turns, where the interpolation is poor, from moving it; the spread (the median of
//! `|d_k − b|`) says how well the pairs agree. The power compensation `p · COMP` is part of
//! `Correct` as the caller gives it.
//!
//! Reference: PX4-Autopilot `src/modules/sensors/vehicle_magnetometer/VehicleMagnetometer.cpp`
//! (1.13, 1.14).

use nalgebra::Vector3;

use super::{topic_index, Collected, Series, GAUSS_TO_NT};
use crate::log::{align, units};

/// A `vehicle_magnetometer` value is paired with a `sensor_mag` sample only between published
/// values at most this far apart, s (2 Hz publications; a dropout longer than this is a gap).
const MAX_PAIR_GAP_S: f64 = 1.0;
/// Fewer pairs than this do not give a bias.
const MIN_PAIRS: usize = 5;

/// The recovered online bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct OnlineBias {
    /// `b`, body frame, nT.
    pub b_body_nt: Vector3<f64>,
    /// How many `sensor_mag` samples had a `vehicle_magnetometer` value around them.
    pub pairs: usize,
    /// The median of `|d_k − b|`, nT.
    pub spread_nt: f64,
}

/// The instance of `topic` whose `device_id` (column `id_col`) is `device_id`.
fn of_device<'a>(c: &'a Collected, topic: &str, device_id: f64) -> Option<&'a Series> {
    let t = topic_index(topic);
    c.series
        .iter()
        .find(|((k, _), s)| *k == t && s.cols.get(3).and_then(|d| d.first()) == Some(&device_id))
        .map(|(_, s)| s)
}

/// A series' finite vectors (gauss → nT) at `timestamp_sample` (column `ts_col`, µs) where it
/// is finite and positive, else at the publication time, in time order.
fn samples(s: &Series, ts_col: usize) -> (Vec<f64>, Vec<Vector3<f64>>) {
    let mut t = Vec::new();
    let mut v = Vec::new();
    for i in 0..s.t_s.len() {
        let x = Vector3::new(s.cols[0][i], s.cols[1][i], s.cols[2][i]) * GAUSS_TO_NT;
        let sampled = s
            .cols
            .get(ts_col)
            .filter(|_| s.present.get(ts_col).copied().unwrap_or(false))
            .map(|c| c[i] * 1e-6)
            .filter(|t| t.is_finite() && *t > 0.0);
        let ti = sampled.unwrap_or(s.t_s[i]);
        if ti.is_finite() && x.iter().all(|c| c.is_finite()) {
            t.push(ti);
            v.push(x);
        }
    }
    let keep = align::increasing_subsequence(&t);
    (align::pick(&t, &keep), align::pick(&v, &keep))
}

/// `b` for the sensor `device_id`, with `correct` the flown calibration of a `sensor_mag`
/// sample (sensor frame, nT) into the body frame; `None` when the log lacks either topic for
/// that device or has too few pairs.
pub(super) fn recover(
    c: &Collected,
    device_id: f64,
    correct: &dyn Fn(&Vector3<f64>) -> Vector3<f64>,
) -> Option<OnlineBias> {
    // Column layouts of `TOPICS`: vehicle_magnetometer [x, y, z, device_id, timestamp_sample],
    // sensor_mag [x, y, z, device_id, is_external, error_count, timestamp_sample].
    let (vm_t, vm) = samples(of_device(c, "vehicle_magnetometer", device_id)?, 4);
    let (sm_t, sm) = samples(of_device(c, "sensor_mag", device_id)?, 6);
    let axis = |k: usize| {
        let v: Vec<f64> = vm.iter().map(|x| x[k]).collect();
        align::interp_scalar(&vm_t, &v, &sm_t, MAX_PAIR_GAP_S)
    };
    let (px, py, pz) = (axis(0), axis(1), axis(2));
    let published: Vec<Option<Vector3<f64>>> = (0..sm_t.len())
        .map(|i| Some(Vector3::new(px[i]?, py[i]?, pz[i]?)))
        .collect();
    let d: Vec<Vector3<f64>> = sm
        .iter()
        .zip(&published)
        .filter_map(|(m, v)| Some(correct(m) - (*v)?))
        .collect();
    if d.len() < MIN_PAIRS {
        return None;
    }
    let component = |k: usize| units::median(&d.iter().map(|x| x[k]).collect::<Vec<_>>());
    let b = Vector3::new(component(0), component(1), component(2));
    let spread = units::median(&d.iter().map(|x| (x - b).norm()).collect::<Vec<_>>());
    Some(OnlineBias {
        b_body_nt: b,
        pairs: d.len(),
        spread_nt: spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::ulog::{Collected, Series};

    /// A series of `topic` with the given vectors (gauss) and times (s), in `TOPICS`' layout.
    fn series(width: usize, ts_col: usize, id: f64, t: &[f64], v: &[Vector3<f64>]) -> Series {
        let mut cols = vec![Vec::new(); width];
        for (ti, vi) in t.iter().zip(v) {
            for k in 0..3 {
                cols[k].push(vi[k]);
            }
            cols[3].push(id);
            cols[ts_col].push(ti * 1e6);
            for (j, col) in cols.iter_mut().enumerate() {
                if j > 3 && j != ts_col {
                    col.push(0.0);
                }
            }
        }
        Series {
            t_s: t.iter().map(|x| x + 0.02).collect(),
            cols,
            present: vec![true; width],
        }
    }

    #[test]
    fn the_bias_is_the_median_difference_of_the_paired_samples() {
        // A field turning at 0.3 rad/s, sensor_mag at 1 Hz, vehicle_magnetometer at 2 Hz with
        // its own calibration (a factor 1.1 and an offset) minus b; one pair spoiled.
        let field = |t: f64| Vector3::new(0.2 * (0.3 * t).cos(), 0.2 * (0.3 * t).sin(), 0.4);
        let b_g = Vector3::new(0.05, -0.08, 0.03);
        let off = Vector3::new(0.1, 0.0, -0.2);
        let correct_g = |m: &Vector3<f64>| (m - off) * 1.1;
        let sm_t: Vec<f64> = (1..40).map(|k| k as f64).collect();
        let sm: Vec<Vector3<f64>> = sm_t.iter().map(|t| field(*t) + off).collect();
        let vm_t: Vec<f64> = (0..80).map(|k| k as f64 * 0.5 + 0.01).collect();
        let mut vm: Vec<Vector3<f64>> = vm_t
            .iter()
            .map(|t| correct_g(&(field(*t) + off)) - b_g)
            .collect();
        vm[20] += Vector3::new(1.0, 1.0, 1.0);
        let mut c = Collected::default();
        c.series.insert(
            (topic_index("vehicle_magnetometer"), 0),
            series(5, 4, 7.0, &vm_t, &vm),
        );
        c.series.insert(
            (topic_index("sensor_mag"), 0),
            series(7, 6, 7.0, &sm_t, &sm),
        );
        let correct = |m: &Vector3<f64>| (m - off * GAUSS_TO_NT) * 1.1;
        let got = recover(&c, 7.0, &correct).unwrap();
        // The interpolation error of a 0.2 G field turning 0.15 rad between samples is below
        // 0.2 · 0.15² / 8 G ≈ 60 nT; the median keeps the spoiled pair out.
        assert!((got.b_body_nt - b_g * GAUSS_TO_NT).amax() < 60.0, "{got:?}");
        assert_eq!(got.pairs, 39);
        assert!(
            recover(&c, 8.0, &correct).is_none(),
            "another device has no bias"
        );
    }
}
