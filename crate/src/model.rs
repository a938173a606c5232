//! The one compensation model: what the estimator produces and what apply, the report, the page
//! and the firmware export consume.
//!
//! ## Equation
//! Per magnetometer sample stamped `t` (body frame, nT):
//!
//! ```text
//! H_o(t) = A_sm · C_bn(t + τ) · R_D(ψ) · H_n(t) + H_p + Σ_j K_j r_j(t)
//! ```
//!
//! - `A_sm` the combined soft-iron and misalignment matrix; its form is the model's [`Rung`]:
//!   `offsets` (`A_sm = I`), `scale` (diagonal), `symmetric` or `full` (the paper's twelve
//!   parameters with `H_p`).
//! - `H_p` the hard-iron field.
//! - `K_j` the body-frame coefficient of interference regressor `r_j` (battery current in A,
//!   throttle 0–1, or any named column), nT per unit, with `r_j` at the magnetometer's time.
//! - `τ` the time lag: the attitude used for a sample stamped `t` is the attitude at `t + τ`,
//!   interpolated (slerp) between the log's attitude samples.
//! - `ψ` the reference rotation about the earth's down axis, positive clockwise seen from above
//!   (north turns toward east): it absorbs a declination error of the reference or a constant
//!   heading bias of the attitude, which the data cannot tell apart.
//!
//! The compensated body-frame field is `Ĥ_b = L (H_o − H_p − Σ_j K_j r_j)`, `L = A_sm⁻¹`; in
//! NED it is `C_bn(t + τ)ᵀ Ĥ_b`; it is compared with the reference actually used, `R_D(ψ) H_n`.
//!
//! ## Conventions
//! Internal units and frames as in the crate docs (nT, s, rad, body frame of the attitude, NED).
//! The JSON form ([`ModelJson`]) is an edge: degrees for `reference_yaw_deg`.

pub use crate::attitude::{rotation_exp, rotation_log, slerp};
use crate::error::{Error, ErrorKind, Result};
use crate::log::Log;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The largest time lag between magnetometer and attitude a model may carry, seconds (either
/// sign): far beyond any real sensor's delay, so a larger one is a wrong unit or a broken file.
pub const MAX_TIME_LAG_S: f64 = 60.0;

/// The form of `A_sm`, from the fewest parameters to the most.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rung {
    /// `A_sm = I`: hard iron only (3 parameters).
    Offsets,
    /// Diagonal `A_sm` (6 parameters with `H_p`).
    Scale,
    /// Symmetric `A_sm` (9 parameters with `H_p`), the form autopilot firmware holds.
    Symmetric,
    /// General `A_sm` (12 parameters with `H_p`), the paper's model.
    Full,
}

impl Rung {
    pub const ALL: [Rung; 4] = [Rung::Offsets, Rung::Scale, Rung::Symmetric, Rung::Full];

    pub fn name(self) -> &'static str {
        match self {
            Rung::Offsets => "offsets",
            Rung::Scale => "scale",
            Rung::Symmetric => "symmetric",
            Rung::Full => "full",
        }
    }

    pub fn from_name(name: &str) -> Option<Rung> {
        Rung::ALL.into_iter().find(|r| r.name() == name)
    }

    /// Free parameters of `A_sm` and `H_p` together.
    pub fn parameters(self) -> usize {
        match self {
            Rung::Offsets => 3,
            Rung::Scale => 6,
            Rung::Symmetric => 9,
            Rung::Full => 12,
        }
    }
}

/// One interference regressor term `K_j r_j` of the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegressorTerm {
    /// The regressor's name as the log carries it, e.g. `battery_current_a`, `throttle`.
    pub name: String,
    /// The unit of one regressor value, e.g. `A`, `1` (throttle 0–1).
    pub unit: String,
    /// `K_j`: body-frame field per unit of the regressor, nT.
    pub coefficients_nt: [f64; 3],
}

/// The unit of a regressor from its name's suffix (`_a` amperes, `_v` volts, …).
pub fn regressor_unit(name: &str) -> &'static str {
    let suffixes: [(&str, &str); 7] = [
        ("_a", "A"),
        ("_v", "V"),
        ("_us", "µs"),
        ("_pct", "%"),
        ("_w", "W"),
        ("_nt", "nT"),
        ("_deg", "deg"),
    ];
    suffixes
        .iter()
        .find(|(s, _)| name.ends_with(s))
        .map(|(_, u)| *u)
        .unwrap_or("1")
}

/// The compensation model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub rung: Rung,
    /// `A_sm` (identity for `offsets`, diagonal for `scale`, symmetric for `symmetric`).
    pub a_sm: Matrix3<f64>,
    /// Hard iron, body frame, nT.
    pub h_p_nt: Vector3<f64>,
    /// `L = A_sm⁻¹`.
    pub l: Matrix3<f64>,
    pub regressors: Vec<RegressorTerm>,
    /// `τ`: the attitude for a sample stamped `t` is taken at `t + τ`, s.
    pub time_lag_s: f64,
    /// `ψ`: the reference is turned by this angle about the down axis, radians.
    pub reference_yaw_rad: f64,
}

impl Model {
    /// The model `H_o = A_sm C_bn H_n + H_p` without regressors, lag or reference rotation, or
    /// an error when `A_sm` is singular or not finite.
    pub fn affine(rung: Rung, a_sm: Matrix3<f64>, h_p_nt: Vector3<f64>) -> Result<Model> {
        if !a_sm.iter().chain(h_p_nt.iter()).all(|v| v.is_finite()) {
            return Err(Error::invalid(
                "the model's a_sm or h_p contains a value that is not finite",
            ));
        }
        let l = a_sm
            .try_inverse()
            .filter(|l| l.iter().all(|v| v.is_finite()));
        let l = l.ok_or_else(|| {
            Error::new(
                ErrorKind::Singular,
                "the model's a_sm is singular, so it cannot be inverted to compensate data",
            )
        })?;
        Ok(Model {
            rung,
            a_sm,
            h_p_nt,
            l,
            regressors: Vec::new(),
            time_lag_s: 0.0,
            reference_yaw_rad: 0.0,
        })
    }

    /// `P = L H_p`, the offset of the inverse form `L H_o − P`.
    pub fn p_nt(&self) -> Vector3<f64> {
        self.l * self.h_p_nt
    }

    /// The compensated body-frame field `L (H_o − H_p − Σ K_j r_j)` of one sample, with the
    /// regressor values in the order of [`Model::regressors`].
    #[inline]
    pub fn body(&self, mag_body_nt: &Vector3<f64>, regressor_values: &[f64]) -> Vector3<f64> {
        let mut v = mag_body_nt - self.h_p_nt;
        for (term, r) in self.regressors.iter().zip(regressor_values) {
            v -= Vector3::from(term.coefficients_nt) * *r;
        }
        self.l * v
    }

    /// The predicted measurement `A_sm b + H_p + Σ K_j r_j` for a body-frame reference `b`.
    pub fn forward(&self, b_body_nt: &Vector3<f64>, regressor_values: &[f64]) -> Vector3<f64> {
        let mut v = self.a_sm * b_body_nt + self.h_p_nt;
        for (term, r) in self.regressors.iter().zip(regressor_values) {
            v += Vector3::from(term.coefficients_nt) * *r;
        }
        v
    }

    /// The reference actually used: `H_n` turned by `ψ` about the down axis.
    #[inline]
    pub fn rotate_reference(&self, reference_ned_nt: &Vector3<f64>) -> Vector3<f64> {
        rotate_about_down(reference_ned_nt, self.reference_yaw_rad)
    }

    /// Binds the model to a log: finds each regressor by name and prepares the lagged attitude.
    pub fn bind<'a>(&'a self, log: &'a Log) -> Result<BoundModel<'a>> {
        let mut columns = Vec::with_capacity(self.regressors.len());
        for term in &self.regressors {
            let found = log.regressors.iter().find(|r| r.name == term.name);
            let found = found.ok_or_else(|| {
                let have: Vec<&str> = log.regressors.iter().map(|r| r.name.as_str()).collect();
                Error::invalid(format!(
                    "the model uses the regressor '{}' but the log has {}; read a log that records it (or map a column to it), or fit a model without it",
                    term.name,
                    if have.is_empty() { "no regressors".to_string() } else { format!("only {}", have.join(", ")) }
                ))
            })?;
            if found.values.len() != log.len() {
                return Err(Error::invalid(format!(
                    "the regressor '{}' has {} values for {} samples",
                    term.name,
                    found.values.len(),
                    log.len()
                )));
            }
            columns.push(found.values.as_slice());
        }
        Ok(BoundModel {
            model: self,
            log,
            columns,
            gap_s: crate::attitude::max_gap_s(&log.time_s),
        })
    }
}

/// A model bound to one log: per-sample compensation with the log's regressors and lag.
pub struct BoundModel<'a> {
    pub model: &'a Model,
    pub log: &'a Log,
    columns: Vec<&'a [f64]>,
    gap_s: f64,
}

impl BoundModel<'_> {
    /// The regressor values of sample `k`, in the model's order, into `out`.
    #[inline]
    pub fn regressor_values(&self, k: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.columns.iter().map(|c| c[k]));
    }

    /// The attitude the model uses for sample `k` (at `t + τ`), or `None` when `t + τ` falls
    /// outside the log or inside a gap.
    #[inline]
    pub fn attitude(&self, k: usize) -> Option<UnitQuaternion<f64>> {
        lagged_attitude(
            &self.log.time_s,
            &self.log.q_ned_from_body,
            k,
            self.model.time_lag_s,
            self.gap_s,
        )
    }

    /// The compensated body-frame field of sample `k`.
    #[inline]
    pub fn body(&self, k: usize, scratch: &mut Vec<f64>) -> Vector3<f64> {
        self.regressor_values(k, scratch);
        self.model.body(&self.log.mag_body_nt[k], scratch)
    }
}

/// Rotation of an NED vector about the down axis by `psi_rad`, positive clockwise seen from
/// above (north toward east).
#[inline]
pub fn rotate_about_down(v_ned: &Vector3<f64>, psi_rad: f64) -> Vector3<f64> {
    if psi_rad == 0.0 {
        return *v_ned;
    }
    let (s, c) = psi_rad.sin_cos();
    Vector3::new(
        c * v_ned.x - s * v_ned.y,
        s * v_ned.x + c * v_ned.y,
        v_ned.z,
    )
}

/// The attitude at `time_s[k] + lag_s`, slerped between the neighbouring samples of the log's
/// (magnetometer-aligned) attitude sequence. `None` when the time falls outside the log or the
/// two neighbours are further apart than `gap_s` (a gap the reader cut, see [`crate::attitude::max_gap_s`]).
#[inline]
pub fn lagged_attitude(
    time_s: &[f64],
    q: &[UnitQuaternion<f64>],
    k: usize,
    lag_s: f64,
    gap_s: f64,
) -> Option<UnitQuaternion<f64>> {
    if lag_s == 0.0 {
        return q.get(k).copied();
    }
    let n = time_s.len().min(q.len());
    let t = time_s.get(k)? + lag_s;
    let j = interval_at(time_s, n, k, t);
    if j + 1 >= n || time_s[j] > t {
        return None;
    }
    let (t0, t1) = (time_s[j], time_s[j + 1]);
    let dt = t1 - t0;
    if !(dt > 0.0) || dt > gap_s {
        return if dt == 0.0 && t == t0 {
            Some(q[j])
        } else {
            None
        };
    }
    let u = ((t - t0) / dt).clamp(0.0, 1.0);
    Some(slerp(&q[j], &q[j + 1], u))
}

/// The sample `j` whose interval `[t_j, t_(j+1)]` holds `target`, found from sample `k`: a guess
/// from the local spacing (so a lag of many samples costs no walk on an evenly sampled log),
/// then a walk down while `t_j > target` and up while `t_(j+1) < target`. When `target` lies
/// outside the log, `j` is the first or the last sample; the caller checks.
#[inline]
pub fn interval_at(time_s: &[f64], n: usize, k: usize, target: f64) -> usize {
    let n = n.min(time_s.len());
    if k >= n {
        return k;
    }
    let mut j = k;
    if k + 1 < n {
        let dt = time_s[k + 1] - time_s[k];
        let steps = ((target - time_s[k]) / dt).floor();
        if dt > 0.0 && steps.is_finite() {
            j = (k as f64 + steps).clamp(0.0, (n - 1) as f64) as usize;
        }
    }
    while j > 0 && time_s[j] > target {
        j -= 1;
    }
    while j + 1 < n && time_s[j + 1] < target {
        j += 1;
    }
    j
}

/// Samples per batch of [`batched`].
pub const ATTITUDE_BATCH: usize = 64;

/// Calls `each(k, attitude(k))` for every `k` in `start..end`, in order, with the attitudes
/// computed [`ATTITUDE_BATCH`] at a time in a loop of their own. An interpolated attitude is one
/// long chain of dependent steps (a square root, `atan2`, `sin_cos`, divisions); apart from the
/// rest of a sample's work, the processor overlaps the chains of consecutive samples. The passes
/// over every sample (the estimator's and the scoring pass) go through this.
#[inline(always)]
pub fn batched<A: Copy + Default>(
    start: usize,
    end: usize,
    attitude: impl Fn(usize) -> A,
    mut each: impl FnMut(usize, A),
) {
    let mut batch = [A::default(); ATTITUDE_BATCH];
    let mut k0 = start;
    while k0 < end {
        let m = (end - k0).min(ATTITUDE_BATCH);
        fill(&mut batch[..m], k0, &attitude);
        for (j, &a) in batch[..m].iter().enumerate() {
            each(k0 + j, a);
        }
        k0 += m;
    }
}

/// `out[j] = attitude(k0 + j)`: a function of its own, so that the interpolations form one
/// short loop rather than sharing registers with the work on each sample.
#[inline(never)]
fn fill<A>(out: &mut [A], k0: usize, attitude: &impl Fn(usize) -> A) {
    for (j, a) in out.iter_mut().enumerate() {
        *a = attitude(k0 + j);
    }
}

/// A 3×3 matrix as JSON writes it: row-major, `m[row][column]`.
pub type Mat3 = [[f64; 3]; 3];

/// A matrix in the JSON layout.
pub fn mat3(m: &Matrix3<f64>) -> Mat3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

/// A vector in the JSON layout.
pub fn vec3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A matrix from the JSON layout.
pub fn matrix_from(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[i][j])
}

/// The model as the report writes it and `apply` reads it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelJson {
    /// `offsets`, `scale`, `symmetric` or `full`.
    pub kind: Rung,
    pub a_sm: [[f64; 3]; 3],
    pub h_p: [f64; 3],
    #[serde(default)]
    pub regressors: Vec<RegressorTerm>,
    #[serde(default)]
    pub time_lag_s: f64,
    #[serde(default)]
    pub reference_yaw_deg: f64,
}

impl ModelJson {
    pub fn from_model(m: &Model) -> ModelJson {
        ModelJson {
            kind: m.rung,
            a_sm: mat3(&m.a_sm),
            h_p: vec3(&m.h_p_nt),
            regressors: m.regressors.clone(),
            time_lag_s: m.time_lag_s,
            reference_yaw_deg: m.reference_yaw_rad.to_degrees(),
        }
    }

    pub fn to_model(&self) -> Result<Model> {
        let mut m = Model::affine(self.kind, matrix_from(&self.a_sm), Vector3::from(self.h_p))?;
        for r in &self.regressors {
            if !r.coefficients_nt.iter().all(|v| v.is_finite()) || r.name.is_empty() {
                return Err(Error::invalid(format!(
                    "the model's regressor '{}' has a missing name or a coefficient that is not finite",
                    r.name
                )));
            }
        }
        if !(self.time_lag_s.is_finite() && self.time_lag_s.abs() <= MAX_TIME_LAG_S) {
            return Err(Error::invalid(format!(
                "the model's time_lag_s ({}) must be a finite number of seconds within ±{MAX_TIME_LAG_S}",
                self.time_lag_s
            )));
        }
        if !self.reference_yaw_deg.is_finite() {
            return Err(Error::invalid(
                "the model's reference_yaw_deg is not a finite number",
            ));
        }
        m.regressors = self.regressors.clone();
        m.time_lag_s = self.time_lag_s;
        m.reference_yaw_rad = self.reference_yaw_deg.to_radians();
        Ok(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::Regressor;

    #[test]
    fn body_inverts_forward_with_regressors() {
        let a_sm = Matrix3::new(1.05, 0.03, 0.001, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let mut m = Model::affine(Rung::Full, a_sm, Vector3::new(2000.0, -1500.0, 3000.0)).unwrap();
        m.regressors.push(RegressorTerm {
            name: "battery_current_a".into(),
            unit: "A".into(),
            coefficients_nt: [12.0, -3.0, 40.0],
        });
        let b = Vector3::new(20000.0, -1000.0, 40000.0);
        let h = m.forward(&b, &[17.5]);
        assert!((m.body(&h, &[17.5]) - b).norm() < 1e-9);
        assert!((m.p_nt() - m.l * m.h_p_nt).norm() == 0.0);
    }

    #[test]
    fn rotation_about_down_turns_north_toward_east() {
        let v = rotate_about_down(&Vector3::new(1.0, 0.0, 0.5), 90f64.to_radians());
        assert!((v - Vector3::new(0.0, 1.0, 0.5)).norm() < 1e-15);
    }

    #[test]
    fn lagged_attitude_interpolates_and_refuses_outside() {
        let time_s = [0.0, 0.1, 0.2, 0.3];
        let q: Vec<_> = (0..4)
            .map(|k| UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * k as f64))
            .collect();
        let at = lagged_attitude(&time_s, &q, 1, 0.025, 0.5).unwrap();
        assert!((at.euler_angles().2 - 0.125).abs() < 1e-12);
        let back = lagged_attitude(&time_s, &q, 2, -0.15, 0.5).unwrap();
        assert!((back.euler_angles().2 - 0.05).abs() < 1e-12);
        assert!(lagged_attitude(&time_s, &q, 3, 0.01, 0.5).is_none());
        assert!(lagged_attitude(&time_s, &q, 0, -0.01, 0.5).is_none());
    }

    #[test]
    fn binding_names_a_missing_regressor() {
        let mut m = Model::affine(Rung::Offsets, Matrix3::identity(), Vector3::zeros()).unwrap();
        m.regressors.push(RegressorTerm {
            name: "throttle".into(),
            unit: "1".into(),
            coefficients_nt: [1.0, 0.0, 0.0],
        });
        let mut log = Log::default();
        log.regressors.push(Regressor {
            name: "battery_current_a".into(),
            values: vec![],
        });
        let err = m.bind(&log).err().unwrap();
        assert!(err.message.contains("'throttle'") && err.message.contains("battery_current_a"));
    }

    #[test]
    fn json_round_trip_and_old_reports() {
        let a_sm = Matrix3::new(1.05, 0.0, 0.0, 0.0, 0.97, 0.0, 0.0, 0.0, 1.08);
        let mut m = Model::affine(Rung::Scale, a_sm, Vector3::new(1.0, 2.0, 3.0)).unwrap();
        m.time_lag_s = 0.025;
        m.reference_yaw_rad = 0.01;
        let json = serde_json::to_string(&ModelJson::from_model(&m)).unwrap();
        let back: ModelJson = serde_json::from_str(&json).unwrap();
        let back = back.to_model().unwrap();
        assert_eq!(back.rung, Rung::Scale);
        assert!((back.reference_yaw_rad - 0.01).abs() < 1e-15);
        assert_eq!(back.time_lag_s, 0.025);
    }

    #[test]
    fn interval_at_agrees_with_a_linear_search() {
        // Uneven spacing, a repeated time and a gap; targets on, between and beyond samples.
        let t = [0.0, 0.1, 0.2, 0.2, 0.35, 0.4, 2.0, 2.01, 2.02];
        let n = t.len();
        for k in 0..n {
            for step in -30..=30 {
                let target = t[k] + step as f64 * 0.05;
                let j = interval_at(&t, n, k, target);
                if target < t[0] {
                    assert_eq!(j, 0);
                } else if target > t[n - 1] {
                    assert_eq!(j, n - 1);
                } else {
                    assert!(
                        t[j] <= target && (j + 1 == n || target <= t[j + 1]),
                        "k {k} target {target}: j {j}"
                    );
                }
            }
        }
    }
}
