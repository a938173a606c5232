//! The simulation request: every setting of a simulated log in the units people type, the
//! scenario it builds, and the truth written beside the log (in the CSV's frames).

use crate::attitude::{enu_from_ned, ned_from_enu};
use crate::error::{Error, Result};
use crate::model::{mat3, matrix_from, vec3};
use crate::simulate::{self, Convention, Scenario, Trajectory};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Every setting of a simulation; absent fields take the default scenario's values.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulateRequest {
    /// `random`, `paper`, `yaw_only`, `yaw_tilt` or `headings`.
    pub trajectory: Option<String>,
    pub samples: Option<usize>,
    pub seed: Option<u64>,
    pub rate_hz: Option<f64>,
    pub mag_noise_nt: Option<f64>,
    pub attitude_noise_deg: Option<f64>,
    /// Tilt amplitude of `yaw_tilt` and `headings`, degrees (default 10).
    pub tilt_deg: Option<f64>,
    pub a_s: Option<[[f64; 3]; 3]>,
    /// `(α0, β0, γ0)` of eq. 2, degrees.
    pub misalignment_deg: Option<[f64; 3]>,
    pub h_p_nt: Option<[f64; 3]>,
    pub reference_enu_nt: Option<[f64; 3]>,
    /// How the CSV writes the attitude: `paper` (default), `aerospace` or `quaternion`.
    pub convention: Option<String>,
    /// Write per-sample reference columns (default true).
    pub reference_columns: Option<bool>,
    /// The magnetometer sees the attitude this much later, s (default 0).
    pub time_lag_s: Option<f64>,
    /// Battery-current interference `K`, nT per A (adds a `battery_current_a` column).
    pub current_k_nt_per_a: Option<[f64; 3]>,
    /// Fraction of samples with a spike, and its size in nT.
    pub spike_fraction: Option<f64>,
    pub spike_nt: Option<f64>,
    /// A crash `[start_s, duration_s]`: the vehicle tumbles while the attitude freezes.
    pub crash_s: Option<[f64; 2]>,
}

/// The truth behind a simulated log.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Truth {
    pub a_sm: [[f64; 3]; 3],
    pub h_p: [f64; 3],
    pub l: [[f64; 3]; 3],
    pub p: [f64; 3],
    pub a_s: [[f64; 3]; 3],
    pub misalignment_deg: [f64; 3],
    pub reference_ned_nt: [f64; 3],
    pub reference_enu_nt: [f64; 3],
    pub trajectory: String,
    pub samples: usize,
    pub rate_hz: f64,
    pub mag_noise_nt: f64,
    pub attitude_noise_deg: f64,
    pub seed: u64,
    pub convention: String,
    pub time_lag_s: f64,
    pub current_k_nt_per_a: Option<[f64; 3]>,
}

/// A simulated log as CSV text plus its truth.
#[derive(Debug, Clone, Serialize)]
pub struct SimulationOutput {
    pub file_name: String,
    pub csv: String,
    pub truth: Truth,
}

pub(super) fn check_positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(format!(
            "{name} must be a finite number ≥ 0, got {v}"
        )))
    }
}

/// The scenario a request describes.
pub fn scenario(req: &SimulateRequest) -> Result<Scenario> {
    let mut s = Scenario::default();
    let tilt_rad = req.tilt_deg.unwrap_or(10.0).to_radians();
    if let Some(name) = &req.trajectory {
        s.trajectory = Trajectory::from_name(name, tilt_rad).ok_or_else(|| {
            Error::invalid(format!(
                "unknown trajectory '{name}'; choose one of {}",
                Trajectory::NAMES.join(", ")
            ))
        })?;
    }
    if let Some(n) = req.samples {
        if n == 0 || n > 50_000_000 {
            return Err(Error::invalid(format!(
                "samples must be between 1 and 50 000 000, got {n}"
            )));
        }
        s.samples = n;
    }
    if let Some(seed) = req.seed {
        s.seed = seed;
    }
    if let Some(rate) = req.rate_hz {
        if !(rate.is_finite() && rate > 0.0) {
            return Err(Error::invalid(format!(
                "rate_hz must be positive, got {rate}"
            )));
        }
        s.rate_hz = rate;
    }
    if let Some(v) = req.mag_noise_nt {
        s.mag_noise_nt = check_positive("mag_noise_nt", v)?;
    }
    if let Some(v) = req.attitude_noise_deg {
        s.attitude_noise_rad = check_positive("attitude_noise_deg", v)?.to_radians();
    }
    if let Some(m) = &req.a_s {
        s.a_s = matrix_from(m);
    }
    if let Some([a, b, g]) = req.misalignment_deg {
        s.misalignment_rad = [a.to_radians(), b.to_radians(), g.to_radians()];
    }
    if let Some(h) = req.h_p_nt {
        s.h_p_nt = Vector3::from(h);
    }
    if let Some(r) = req.reference_enu_nt {
        s.reference_ned_nt = ned_from_enu(&Vector3::from(r));
    }
    if let Some(v) = req.time_lag_s {
        if !(v.is_finite() && v.abs() <= 10.0) {
            return Err(Error::invalid(format!(
                "time_lag_s must be within ±10 s, got {v}"
            )));
        }
        s.time_lag_s = v;
    }
    if let Some(k) = req.current_k_nt_per_a {
        s.current_k_nt_per_a = Some(Vector3::from(k));
    }
    if let Some(f) = req.spike_fraction {
        if !(0.0..=1.0).contains(&f) {
            return Err(Error::invalid(format!(
                "spike_fraction must be between 0 and 1, got {f}"
            )));
        }
        s.spike_fraction = f;
    }
    if let Some(v) = req.spike_nt {
        s.spike_nt = check_positive("spike_nt", v)?;
    }
    if let Some([start, dur]) = req.crash_s {
        s.crash_s = Some((start, check_positive("crash duration", dur)?));
    }
    let all = s
        .a_s
        .iter()
        .chain(s.h_p_nt.iter())
        .chain(s.reference_ned_nt.iter())
        .chain(s.misalignment_rad.iter());
    if !all.copied().all(f64::is_finite) {
        return Err(Error::invalid(
            "a_s, misalignment_deg, h_p_nt and reference_enu_nt must be finite numbers",
        ));
    }
    if s.a_sm().determinant().abs() < 1e-9 {
        return Err(Error::invalid("I + a_s is singular, so no magnetometer could measure this field; use coefficients well below 1"));
    }
    Ok(s)
}

/// The truth of a scenario.
pub fn truth(s: &Scenario, convention: &str) -> Truth {
    let a_sm = s.a_sm();
    let l = a_sm.try_inverse().unwrap_or_else(Matrix3::identity);
    Truth {
        a_sm: mat3(&a_sm),
        h_p: vec3(&s.h_p_nt),
        l: mat3(&l),
        p: vec3(&(l * s.h_p_nt)),
        a_s: mat3(&s.a_s),
        misalignment_deg: s.misalignment_rad.map(f64::to_degrees),
        reference_ned_nt: vec3(&s.reference_ned_nt),
        reference_enu_nt: vec3(&enu_from_ned(&s.reference_ned_nt)),
        trajectory: format!("{:?}", s.trajectory),
        samples: s.samples,
        rate_hz: s.rate_hz,
        mag_noise_nt: s.mag_noise_nt,
        attitude_noise_deg: s.attitude_noise_rad.to_degrees(),
        seed: s.seed,
        convention: convention.to_string(),
        time_lag_s: s.time_lag_s,
        current_k_nt_per_a: s.current_k_nt_per_a.map(|k| vec3(&k)),
    }
}

/// Simulates a log and writes it as the canonical CSV.
pub fn simulate(req: &SimulateRequest) -> Result<SimulationOutput> {
    let s = scenario(req)?;
    let convention_name = req.convention.as_deref().unwrap_or("paper");
    let convention = Convention::from_name(convention_name).ok_or_else(|| {
        Error::invalid(format!(
            "unknown convention '{convention_name}'; choose paper, aerospace or quaternion"
        ))
    })?;
    let sim = simulate::simulate(&s);
    Ok(SimulationOutput {
        file_name: format!(
            "magcomp-simulated-{}-seed{}.csv",
            req.trajectory.as_deref().unwrap_or("random"),
            s.seed
        ),
        csv: simulate::to_csv(&sim.log, convention, req.reference_columns.unwrap_or(true)),
        truth: truth(&s, convention_name),
    })
}
