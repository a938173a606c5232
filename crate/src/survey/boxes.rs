//! Finding a calibration box's manoeuvres in the attitude.
//!
//! A box is flown on four headings; on each, the pilot rolls (about ±10°), pitches (±5°) and yaws
//! (±5°) for a few periods of 4–5 s. From the INS roll, pitch and yaw (radians) at `rate_hz`:
//!
//! 1. **Legs:** a sample is turning when the heading changes by more than 20° across a 10 s
//!    window centred on it; the straight runs between turns that last at least 30 s are legs,
//!    each with its circular-mean heading.
//! 2. **Manoeuvres:** on a leg, the deviations from the leg's median roll, median pitch and mean
//!    heading are measured by their RMS over a 3 s window centred on each sample, divided by a
//!    threshold per axis (roll 2°, pitch 1°, yaw 1°). A sample belongs to the axis with the largest
//!    ratio when that ratio exceeds 1. Runs of one axis separated by less than 1 s are joined;
//!    runs of at least 4 s are manoeuvres.
//!
//! The result lists the manoeuvres in time order with their leg's heading. The figure of merit
//! ([`super::metrics::figure_of_merit`]) sums over them; a full box has 12.

/// Which axis a manoeuvre moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    Roll,
    Pitch,
    Yaw,
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Roll => "roll",
            Axis::Pitch => "pitch",
            Axis::Yaw => "yaw",
        }
    }
}

/// One manoeuvre of a box.
#[derive(Debug, Clone, PartialEq)]
pub struct Manoeuvre {
    pub axis: Axis,
    /// The leg's heading, radians clockwise from north in `[0, 2π)`.
    pub heading_rad: f64,
    /// Sample indices `start..end`.
    pub start: usize,
    pub end: usize,
    /// The peak-to-peak swing of the manoeuvring angle, radians.
    pub swing_rad: f64,
}

/// The detected legs and manoeuvres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoxSurvey {
    /// Straight legs as `(start, end, heading_rad)`.
    pub legs: Vec<(usize, usize, f64)>,
    pub manoeuvres: Vec<Manoeuvre>,
}

impl BoxSurvey {
    /// The manoeuvres' sample ranges.
    pub fn ranges(&self) -> Vec<std::ops::Range<usize>> {
        self.manoeuvres.iter().map(|m| m.start..m.end).collect()
    }

    /// Whether every leg of four has one manoeuvre per axis (a complete box).
    pub fn is_complete(&self) -> bool {
        self.legs.len() >= 4
            && self.manoeuvres.len() >= 12
            && [Axis::Roll, Axis::Pitch, Axis::Yaw]
                .iter()
                .all(|a| self.manoeuvres.iter().filter(|m| m.axis == *a).count() >= 4)
    }
}

fn wrap_pi(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if r.is_finite() {
        r
    } else {
        0.0
    }
}

fn median(x: &mut [f64]) -> f64 {
    x.sort_by(f64::total_cmp);
    x.get(x.len() / 2).copied().unwrap_or(0.0)
}

/// Runs of `true` at least `min_len` long, as `start..end`.
fn runs(flags: &[bool], min_len: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &f) in flags.iter().chain(std::iter::once(&false)).enumerate() {
        match (f, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                if k - s >= min_len {
                    out.push((s, k));
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Finds the legs and manoeuvres of a box from roll, pitch and yaw (radians) at `rate_hz`.
pub fn detect(roll_rad: &[f64], pitch_rad: &[f64], yaw_rad: &[f64], rate_hz: f64) -> BoxSurvey {
    let n = yaw_rad.len().min(roll_rad.len()).min(pitch_rad.len());
    if n == 0 || !(rate_hz > 0.0) {
        return BoxSurvey::default();
    }
    let samples = |s: f64| ((s * rate_hz).round() as usize).max(1);
    let half_turn = samples(5.0);
    let turning: Vec<bool> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(half_turn), (k + half_turn).min(n - 1));
            wrap_pi(yaw_rad[b] - yaw_rad[a]).abs() > 20f64.to_radians()
        })
        .collect();
    let straight: Vec<bool> = turning.iter().map(|t| !t).collect();
    let mut result = BoxSurvey::default();
    for (s, e) in runs(&straight, samples(30.0)) {
        let (sx, cx) = (s..e).fold((0.0, 0.0), |(a, b), k| {
            (a + yaw_rad[k].sin(), b + yaw_rad[k].cos())
        });
        let heading = sx.atan2(cx).rem_euclid(std::f64::consts::TAU);
        result.legs.push((s, e, heading));
        let roll0 = median(&mut roll_rad[s..e].to_vec());
        let pitch0 = median(&mut pitch_rad[s..e].to_vec());
        let dev = [
            (s..e).map(|k| roll_rad[k] - roll0).collect::<Vec<f64>>(),
            (s..e).map(|k| pitch_rad[k] - pitch0).collect(),
            (s..e).map(|k| wrap_pi(yaw_rad[k] - heading)).collect(),
        ];
        let thresholds = [2f64.to_radians(), 1f64.to_radians(), 1f64.to_radians()];
        let half = samples(1.5);
        let len = e - s;
        // The moving RMS by prefix sums of squares.
        let label: Vec<Option<usize>> = {
            let prefix: Vec<Vec<f64>> = dev
                .iter()
                .map(|d| {
                    let mut p = vec![0.0; len + 1];
                    for k in 0..len {
                        p[k + 1] = p[k] + d[k] * d[k];
                    }
                    p
                })
                .collect();
            (0..len)
                .map(|k| {
                    let (a, b) = (k.saturating_sub(half), (k + half + 1).min(len));
                    let ratio = |i: usize| {
                        ((prefix[i][b] - prefix[i][a]) / (b - a) as f64).sqrt() / thresholds[i]
                    };
                    let (best, r) = (0..3)
                        .map(|i| (i, ratio(i)))
                        .max_by(|x, y| x.1.total_cmp(&y.1))
                        .unwrap_or((0, 0.0));
                    (r > 1.0).then_some(best)
                })
                .collect()
        };
        for (axis_index, axis) in [Axis::Roll, Axis::Pitch, Axis::Yaw].into_iter().enumerate() {
            let mut flags: Vec<bool> = label.iter().map(|l| *l == Some(axis_index)).collect();
            // Join runs separated by less than a second.
            let gap = samples(1.0);
            let mut last_true: Option<usize> = None;
            for k in 0..len {
                if flags[k] {
                    if let Some(l) = last_true {
                        if k - l > 1 && k - l <= gap {
                            flags[l..k].iter_mut().for_each(|f| *f = true);
                        }
                    }
                    last_true = Some(k);
                }
            }
            for (a, b) in runs(&flags, samples(4.0)) {
                let d = &dev[axis_index][a..b];
                let swing = super::metrics::peak_to_peak(d, 0..d.len());
                result.manoeuvres.push(Manoeuvre {
                    axis,
                    heading_rad: heading,
                    start: s + a,
                    end: s + b,
                    swing_rad: swing,
                });
            }
        }
    }
    result.manoeuvres.sort_by_key(|m| m.start);
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_synthetic_leg_gives_roll_pitch_yaw_in_order() {
        let rate = 10.0;
        let (mut r, mut p, mut y) = (Vec::new(), Vec::new(), Vec::new());
        let deg = 1f64.to_radians();
        for k in 0..800 {
            let t = k as f64 / rate;
            let osc = |a: f64, t0: f64| {
                if t >= t0 && t < t0 + 15.0 {
                    a * (std::f64::consts::TAU * (t - t0) / 5.0).sin()
                } else {
                    0.0
                }
            };
            r.push(osc(10.0 * deg, 10.0));
            p.push(osc(5.0 * deg, 30.0));
            y.push(90.0 * deg + osc(5.0 * deg, 50.0));
        }
        let b = detect(&r, &p, &y, rate);
        assert_eq!(b.legs.len(), 1);
        let axes: Vec<Axis> = b.manoeuvres.iter().map(|m| m.axis).collect();
        assert_eq!(axes, [Axis::Roll, Axis::Pitch, Axis::Yaw]);
        assert!((b.legs[0].2 - 90.0 * deg).abs() < 1e-9);
        let m = &b.manoeuvres[0];
        assert!(
            m.start >= 80 && m.start <= 110 && m.end >= 240 && m.end <= 270,
            "{m:?}"
        );
        assert!(detect(&[], &[], &[], 10.0).manoeuvres.is_empty());
    }
}
