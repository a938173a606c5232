//! Deterministic synthetic logs with known truth.
//!
//! A scenario fixes the interference (`A_s`, misalignment angles, `H_p`), the reference field,
//! a trajectory, noise levels and a seed; the generator produces
//!
//! ```text
//! H_o,k = A_sm C_bn(q(t_k + τ)) H_n + H_p + K I_k + ε_k + s_k,   ε_k ~ N(0, σ_m² I)
//! q̃_k  = q(t_k) · exp(δ_k / 2),                δ_k ~ N(0, σ_att² I)   (recorded attitude)
//! A_sm = (I + A_s) A_m,  A_m = R_x(γ0) R_y(β0) R_z(α0)
//! ```
//!
//! Optional disturbances, all off by default: a time lag `τ` between magnetometer and attitude
//! (the continuous trajectories are evaluated at the lagged time; `random` and `headings` have no
//! motion between samples to lag), a battery current `I_k` (written as the regressor
//! `battery_current_a`) with coefficient `K` nT/A, spikes `s_k` of a given size in a random
//! direction on a fraction of the samples, and a crash: for a stretch of time the vehicle tumbles
//! (random true attitudes) while the recorded attitude stays frozen at the crash's start.
//!
//! The default is the Changsha scenario of the domain brief: site 28.2° N, 112.9° E, IGRF-14 at
//! 2015.0 `H_n = [−2135.5, 35186.7, −33265.9]` nT ENU, `A_s` symmetric with entries up to 0.08,
//! misalignment (1.0, −0.5, 0.8)°, `H_p = [2000, −1500, 3000]` nT. Trajectories are written in the
//! paper's angles (eq. 1) over a normalised time `t = k / N ∈ [0, 1)`.

use crate::attitude::{self, ned_from_enu, paper_a_g};
use crate::log::Log;
use crate::rng::Rng;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::f64::consts::TAU;
use std::fmt::Write as _;

/// How the simulated vehicle moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory {
    /// Uniformly random attitudes (Shoemake's method).
    Random,
    /// The paper-like sweep: yaw 3 × 360°, pitch 30° sin(2π·7t), roll 30° cos(2π·5t).
    PaperSweep,
    /// Two full turns in yaw, level: rotation about one axis, which the fit must refuse.
    YawOnly,
    /// Two turns in yaw with pitch `tilt sin(2π·7t)` and roll `tilt cos(2π·5t)`.
    YawTilt { tilt_rad: f64 },
    /// A compass swing: 8 headings × {level, pitched by `tilt`, rolled by `tilt`}, held still.
    Headings { tilt_rad: f64 },
}

impl Trajectory {
    /// Parses a trajectory name as used by the CLI and the page.
    pub fn from_name(name: &str, tilt_rad: f64) -> Option<Trajectory> {
        Some(match name {
            "random" => Trajectory::Random,
            "paper" | "paper_sweep" => Trajectory::PaperSweep,
            "yaw_only" => Trajectory::YawOnly,
            "yaw_tilt" => Trajectory::YawTilt { tilt_rad },
            "headings" => Trajectory::Headings { tilt_rad },
            _ => return None,
        })
    }

    /// The names [`Trajectory::from_name`] accepts.
    pub const NAMES: &'static [&'static str] =
        &["random", "paper", "yaw_only", "yaw_tilt", "headings"];
}

/// Everything that determines a simulated log.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub a_s: Matrix3<f64>,
    /// Misalignment `(α0, β0, γ0)` of eq. 2, radians.
    pub misalignment_rad: [f64; 3],
    pub h_p_nt: Vector3<f64>,
    pub reference_ned_nt: Vector3<f64>,
    pub trajectory: Trajectory,
    pub samples: usize,
    pub rate_hz: f64,
    pub mag_noise_nt: f64,
    pub attitude_noise_rad: f64,
    pub seed: u64,
    /// The magnetometer sees the attitude at `t + time_lag_s`.
    pub time_lag_s: f64,
    /// Battery-current interference, nT per A, body frame (`None`: no current regressor).
    pub current_k_nt_per_a: Option<Vector3<f64>>,
    /// Peak-to-peak swing of the simulated battery current around 15 A, A.
    pub current_swing_a: f64,
    /// Fraction of samples with a spike, and the spike's size, nT.
    pub spike_fraction: f64,
    pub spike_nt: f64,
    /// A crash: start and duration, s.
    pub crash_s: Option<(f64, f64)>,
}

impl Default for Scenario {
    fn default() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        Scenario {
            a_s: Matrix3::new(
                0.050, 0.012, -0.008, 0.012, -0.030, 0.015, -0.008, 0.015, 0.080,
            ),
            misalignment_rad: [1.0 * deg, -0.5 * deg, 0.8 * deg],
            h_p_nt: Vector3::new(2000.0, -1500.0, 3000.0),
            reference_ned_nt: ned_from_enu(&Vector3::new(-2135.5, 35186.7, -33265.9)),
            trajectory: Trajectory::Random,
            samples: 1000,
            rate_hz: 100.0,
            mag_noise_nt: 5.0,
            attitude_noise_rad: 0.01 * deg,
            seed: 1,
            time_lag_s: 0.0,
            current_k_nt_per_a: None,
            current_swing_a: 20.0,
            spike_fraction: 0.0,
            spike_nt: 0.0,
            crash_s: None,
        }
    }
}

impl Scenario {
    /// `A_m = R_x(γ0) R_y(β0) R_z(α0)`.
    pub fn a_m(&self) -> Matrix3<f64> {
        let [a, b, g] = self.misalignment_rad;
        paper_a_g(a, b, g)
    }

    /// `A_sm = (I + A_s) A_m`.
    pub fn a_sm(&self) -> Matrix3<f64> {
        (Matrix3::identity() + self.a_s) * self.a_m()
    }
}

/// A simulated log with the attitudes it was generated from.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The log as an instrument would record it: noisy magnetometer and noisy attitude, with the
    /// reference per sample.
    pub log: Log,
    /// The noise-free attitudes.
    pub true_q_ned_from_body: Vec<UnitQuaternion<f64>>,
    pub scenario: Scenario,
}

/// The true attitude of sample `k` of `n`.
pub fn true_attitude(
    trajectory: Trajectory,
    k: usize,
    n: usize,
    rng: &mut Rng,
) -> UnitQuaternion<f64> {
    true_attitude_at(trajectory, k as f64, k, n, rng)
}

/// The true attitude at the fractional sample position `pos` (continuous trajectories), or of
/// sample `k` (the others, which do not move between samples).
fn true_attitude_at(
    trajectory: Trajectory,
    pos: f64,
    k: usize,
    n: usize,
    rng: &mut Rng,
) -> UnitQuaternion<f64> {
    let t = pos / n.max(1) as f64;
    let deg30 = 30f64.to_radians();
    match trajectory {
        Trajectory::Random => {
            // Shoemake (1992): a uniformly distributed unit quaternion from three uniforms.
            let (u1, u2, u3) = (rng.uniform(), rng.uniform(), rng.uniform());
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let q = nalgebra::Quaternion::new(
                b * (TAU * u3).cos(),
                a * (TAU * u2).sin(),
                a * (TAU * u2).cos(),
                b * (TAU * u3).sin(),
            );
            UnitQuaternion::from_quaternion(q)
        }
        Trajectory::PaperSweep => attitude::q_from_paper(
            3.0 * TAU * t,
            deg30 * (TAU * 7.0 * t).sin(),
            deg30 * (TAU * 5.0 * t).cos(),
        ),
        Trajectory::YawOnly => attitude::q_from_paper(2.0 * TAU * t, 0.0, 0.0),
        Trajectory::YawTilt { tilt_rad } => attitude::q_from_paper(
            2.0 * TAU * t,
            tilt_rad * (TAU * 7.0 * t).sin(),
            tilt_rad * (TAU * 5.0 * t).cos(),
        ),
        Trajectory::Headings { tilt_rad } => {
            let pose = (k * 24 / n.max(1)).min(23);
            let heading = (pose / 3) as f64 * TAU / 8.0;
            let (beta, gamma) = match pose % 3 {
                0 => (0.0, 0.0),
                1 => (tilt_rad, 0.0),
                _ => (0.0, tilt_rad),
            };
            attitude::q_from_paper(heading, beta, gamma)
        }
    }
}

/// Generates the log of a scenario. The same scenario always gives the same log.
pub fn simulate(scenario: &Scenario) -> Simulation {
    let mut rng_attitude = Rng::new(scenario.seed);
    let mut rng_noise = Rng::new(scenario.seed ^ 0x5EED_0F_A771_7DE5);
    let a_sm = scenario.a_sm();
    let n = scenario.samples;
    let mut log = Log {
        time_s: Vec::with_capacity(n),
        mag_body_nt: Vec::with_capacity(n),
        q_ned_from_body: Vec::with_capacity(n),
        reference_ned_nt: Some(vec![scenario.reference_ned_nt; n]),
        provenance: vec![format!(
            "simulated: {:?} trajectory, {n} samples, seed {}",
            scenario.trajectory, scenario.seed
        )],
        ..Log::default()
    };
    let mut truth = Vec::with_capacity(n);
    let mut rng_extra = Rng::new(scenario.seed ^ 0xC0FF_EE00_D15C_0001);
    let mut current = Vec::new();
    let mut frozen: Option<UnitQuaternion<f64>> = None;
    let lag_samples = scenario.time_lag_s * scenario.rate_hz;
    for k in 0..n {
        let time_s = k as f64 / scenario.rate_hz;
        let q = true_attitude(scenario.trajectory, k, n, &mut rng_attitude);
        let q_seen = if lag_samples != 0.0 {
            // The random draws of `random`/`headings` are not repeated: those trajectories are
            // constant between samples, so the lag has no effect on them.
            let mut no_draw = Rng::new(0);
            match scenario.trajectory {
                Trajectory::Random | Trajectory::Headings { .. } => q,
                t => true_attitude_at(t, k as f64 + lag_samples, k, n, &mut no_draw),
            }
        } else {
            q
        };
        let in_crash = scenario
            .crash_s
            .is_some_and(|(start, dur)| time_s >= start && time_s < start + dur);
        let q_seen = if in_crash {
            true_attitude(Trajectory::Random, k, n, &mut rng_extra)
        } else {
            q_seen
        };
        let noise = Vector3::new(rng_noise.normal(), rng_noise.normal(), rng_noise.normal());
        let mut h_o = a_sm * q_seen.inverse_transform_vector(&scenario.reference_ned_nt)
            + scenario.h_p_nt
            + noise * scenario.mag_noise_nt;
        let delta = Vector3::new(rng_noise.normal(), rng_noise.normal(), rng_noise.normal())
            * scenario.attitude_noise_rad;
        let mut q_recorded = q * UnitQuaternion::from_scaled_axis(delta);
        if in_crash {
            q_recorded = *frozen.get_or_insert(q_recorded);
        }
        if let Some(kc) = scenario.current_k_nt_per_a {
            let u = k as f64 / n.max(1) as f64;
            let tau = std::f64::consts::TAU;
            let shape = ((tau * 13.7 * u).sin() + 0.5 * (tau * 29.3 * u + 1.0).sin()) / 1.5;
            let amps = 15.0 + 0.5 * scenario.current_swing_a * shape;
            h_o += kc * amps;
            current.push(amps);
        }
        if scenario.spike_fraction > 0.0 && rng_extra.uniform() < scenario.spike_fraction {
            let dir = Vector3::new(rng_extra.normal(), rng_extra.normal(), rng_extra.normal());
            h_o += dir.normalize() * scenario.spike_nt;
        }
        log.time_s.push(time_s);
        log.mag_body_nt.push(h_o);
        log.q_ned_from_body.push(q_recorded);
        truth.push(q);
    }
    if scenario.current_k_nt_per_a.is_some() {
        log.regressors.push(crate::log::Regressor {
            name: "battery_current_a".into(),
            values: current,
        });
    }
    Simulation {
        log,
        true_q_ned_from_body: truth,
        scenario: scenario.clone(),
    }
}

/// How attitude and reference columns are written to CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convention {
    /// `alpha_deg, beta_deg, gamma_deg` (eq. 1) with the reference in ENU.
    Paper,
    /// `roll_deg, pitch_deg, yaw_deg` with the reference in NED.
    Aerospace,
    /// `qw, qx, qy, qz` (body to NED) with the reference in NED.
    Quaternion,
}

impl Convention {
    pub fn from_name(name: &str) -> Option<Convention> {
        Some(match name {
            "paper" => Convention::Paper,
            "aerospace" => Convention::Aerospace,
            "quaternion" => Convention::Quaternion,
            _ => return None,
        })
    }
}

/// Writes a log as the canonical CSV: `time_s, mag_x_nt, mag_y_nt, mag_z_nt`, the attitude group
/// of `convention`, and the per-sample reference columns when the log has them and
/// `with_reference` is set. Numbers are written in their shortest round-trip form.
pub fn to_csv(log: &Log, convention: Convention, with_reference: bool) -> String {
    let reference = log.reference_ned_nt.as_ref().filter(|_| with_reference);
    let mut out = String::with_capacity(log.len() * 160 + 200);
    out.push_str("time_s,mag_x_nt,mag_y_nt,mag_z_nt,");
    out.push_str(match convention {
        Convention::Paper => "alpha_deg,beta_deg,gamma_deg",
        Convention::Aerospace => "roll_deg,pitch_deg,yaw_deg",
        Convention::Quaternion => "qw,qx,qy,qz",
    });
    if reference.is_some() {
        out.push_str(match convention {
            Convention::Paper => ",ref_e_nt,ref_n_nt,ref_u_nt",
            _ => ",ref_n_nt,ref_e_nt,ref_d_nt",
        });
    }
    for r in &log.regressors {
        out.push(',');
        out.push_str(&r.name);
    }
    out.push('\n');
    for k in 0..log.len() {
        let m = &log.mag_body_nt[k];
        let q = &log.q_ned_from_body[k];
        let _ = write!(out, "{},{},{},{}", log.time_s[k], m.x, m.y, m.z);
        let _ = match convention {
            Convention::Paper => {
                let (a, b, g) = attitude::paper_from_q(q);
                write!(
                    out,
                    ",{},{},{}",
                    a.to_degrees(),
                    b.to_degrees(),
                    g.to_degrees()
                )
            }
            Convention::Aerospace => {
                let (r, p, y) = attitude::aerospace_from_q(q);
                write!(
                    out,
                    ",{},{},{}",
                    r.to_degrees(),
                    p.to_degrees(),
                    y.to_degrees()
                )
            }
            Convention::Quaternion => write!(out, ",{},{},{},{}", q.w, q.i, q.j, q.k),
        };
        if let Some(r) = reference {
            let v = if convention == Convention::Paper {
                attitude::enu_from_ned(&r[k])
            } else {
                r[k]
            };
            let _ = write!(out, ",{},{},{}", v.x, v.y, v.z);
        }
        for r in &log.regressors {
            let _ = write!(out, ",{}", r.values[k]);
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scenario_reference_values() {
        let s = Scenario::default();
        let printed = Matrix3::new(
            1.0496570803,
            0.0304342050,
            0.0013314865,
            -0.0051748471,
            0.9697534002,
            0.0286454844,
            -0.0174212018,
            -0.0003847174,
            1.0799932193,
        );
        assert!((s.a_sm() - printed).abs().max() < 1e-9);
        // DOMAIN §4: H_o at A_g(30°, 10°, −20°) with the 2015 field, printed to 1e-10 nT.
        let q = attitude::q_from_paper(
            30f64.to_radians(),
            10f64.to_radians(),
            (-20f64).to_radians(),
        );
        let h_o = s.a_sm() * q.inverse_transform_vector(&s.reference_ned_nt) + s.h_p_nt;
        let expected = Vector3::new(25529.458427677, 36591.4662185617, -16208.6044795368);
        assert!((h_o - expected).abs().max() < 1e-8, "{h_o}");
    }

    #[test]
    fn deterministic_and_noise_free_when_asked() {
        let mut s = Scenario {
            samples: 50,
            ..Scenario::default()
        };
        let a = simulate(&s);
        let b = simulate(&s);
        assert_eq!(a.log, b.log);
        s.mag_noise_nt = 0.0;
        s.attitude_noise_rad = 0.0;
        let c = simulate(&s);
        for k in 0..50 {
            let q = c.log.q_ned_from_body[k];
            let model = s.a_sm() * q.inverse_transform_vector(&s.reference_ned_nt) + s.h_p_nt;
            assert!((model - c.log.mag_body_nt[k]).norm() < 1e-9);
        }
    }

    #[test]
    fn headings_cover_24_poses() {
        let mut rng = Rng::new(0);
        let poses: std::collections::BTreeSet<String> = (0..240)
            .map(|k| {
                format!(
                    "{:.6}",
                    true_attitude(Trajectory::Headings { tilt_rad: 0.5 }, k, 240, &mut rng).coords
                )
            })
            .collect();
        assert_eq!(poses.len(), 24);
    }
}
