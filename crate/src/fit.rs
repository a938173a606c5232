//! The inverse-form least-squares estimator of Zhang, Pang & Wan (2016), eqs. 8–14, corrected.
//!
//! ## Model
//! The magnetometer measures `H_o = A_sm · C_bn · H_n + H_p + noise` (eq. 7 with its `+ H_p`),
//! where `C_bn` takes the earth-frame reference `H_n` into the body frame. With `L = A_sm⁻¹` and
//! `P = L H_p` (eq. 11 with `H_p`, not `H_n`) the inverse form is, per sample `k`,
//!
//! ```text
//! b_k := C_bn,k H_n,k = L H_o,k − P        (3 equations, 12 unknowns θ = [vec_row(L), −P])
//! ```
//!
//! which is the paper's `H_n = D L H_o − D P = X θ` multiplied by the orthogonal `D⁻¹ = A_g`: the
//! geographic-frame least squares of eq. 12 and this body-frame one have the same minimiser. The
//! stacked system `A x = B` with `A` the `3N × 12` matrix of rows `[D_k ⊗ H_o,kᵀ | D_k]` splits
//! into three 4-parameter regressions sharing one normal matrix:
//!
//! ```text
//! [L | −P] = (Σ b_k z_kᵀ)(Σ z_k z_kᵀ)⁻¹,   z_k = [H_o,k; 1]
//! ```
//!
//! ## Numerics
//! The accumulation streams over the samples with O(1) state (a 4×4 and a 3×4 matrix), so the
//! memory for a fit does not grow with N. The magnetometer columns are centred on the first usable
//! sample before accumulating and the 4×4 system is solved after scaling it to unit diagonal
//! (raw field columns are ~5e4 nT and the offset column is 1). A second pass computes the
//! residuals of that solution and applies one step of iterative refinement, so the result is
//! accurate to rounding even when the normal matrix is poorly conditioned. The same pass sums the
//! residual products, from which those of the refined solution follow algebraically, so two
//! passes over the data suffice. Standard errors come from the residual covariance; when they
//! show that the data do not determine the parameters the fit is refused as well.
//!
//! ## Identifiability
//! Judged by [`crate::estimate::identifiability`] from the attitude alone (`λ_min` of the
//! covariance of the unit reference directions in the body frame).
//!
//! ## References
//! Q. Zhang, H. Pang, C. Wan, Measurement 91 (2016); the corrections are those of the project's
//! domain brief (eq. 7 ends in `+ H_p`, eq. 11 is `P = A_sm⁻¹ H_p`, eq. 13 row 1 uses `d13`).

use crate::error::{Error, ErrorKind, Result, Warning};
use crate::estimate::identifiability::{
    condition_number, excitation_from_moments, excitation_message, excitation_warning,
};
pub use crate::estimate::identifiability::{
    Excitation, EXCITATION_REJECT_FLOOR, EXCITATION_WARN_BELOW,
};
use nalgebra::{Matrix3, Matrix3x4, Matrix4, SMatrix, UnitQuaternion, Vector3, Vector4};

/// Settings of the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// The attitude noise (one sigma per axis) assumed when judging excitation, radians.
    pub attitude_sigma_rad: f64,
}

impl Default for FitOptions {
    /// Assumes 0.1° of attitude noise, a conservative figure for a tactical INS or an autopilot
    /// at rest; the rejection threshold is then 10 σ² = 3.0e-5.
    fn default() -> Self {
        FitOptions {
            attitude_sigma_rad: 0.1_f64.to_radians(),
        }
    }
}

/// The reference field for each sample, earth frame NED, nT.
#[derive(Debug, Clone, Copy)]
pub enum Reference<'a> {
    Constant(Vector3<f64>),
    PerSample(&'a [Vector3<f64>]),
}

impl Reference<'_> {
    #[inline]
    pub fn at(&self, k: usize) -> Vector3<f64> {
        match self {
            Reference::Constant(v) => *v,
            Reference::PerSample(v) => v[k],
        }
    }
}

/// One-sigma standard errors of the parameters, from the residual covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct StdErrors {
    pub l: Matrix3<f64>,
    pub p_nt: Vector3<f64>,
    pub a_sm: Matrix3<f64>,
    pub h_p_nt: Vector3<f64>,
}

/// The fitted model and its diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// Combined soft-iron and misalignment matrix, `H_o = A_sm C_bn H_n + H_p`.
    pub a_sm: Matrix3<f64>,
    /// Hard-iron field in the body frame, nT.
    pub h_p_nt: Vector3<f64>,
    /// `L = A_sm⁻¹`.
    pub l: Matrix3<f64>,
    /// `P = L H_p`, nT.
    pub p_nt: Vector3<f64>,
    /// RMS of `L H_o − P − C_bn H_n` per body axis, nT.
    pub residual_rms_body_nt: Vector3<f64>,
    /// RMS of `|L H_o − P| − |H_n|`, nT.
    pub residual_rms_magnitude_nt: f64,
    /// Condition number of the column-scaled regression matrix `[H_o | 1]`.
    pub condition_number: f64,
    pub excitation: Excitation,
    /// `None` when no degrees of freedom are left (exactly four samples).
    pub std_errors: Option<StdErrors>,
    pub samples_used: usize,
    /// Samples with a non-finite magnetometer, attitude or reference value.
    pub samples_skipped: usize,
    pub warnings: Vec<Warning>,
}

/// The fit is refused when any standard error of `A_sm` exceeds this (a 5 % scale error).
pub const MAX_STD_ERROR_A_SM: f64 = 0.05;
/// The fit is refused when any standard error of `H_p` exceeds this fraction of the field.
pub const MAX_STD_ERROR_H_P_OF_F: f64 = 0.02;

/// The mean reference magnitude, nT, over the finite entries.
fn mean_reference_nt(reference: &Reference<'_>, n: usize) -> f64 {
    match reference {
        Reference::Constant(v) => v.norm(),
        Reference::PerSample(values) => {
            let (sum, count) = values[..n]
                .iter()
                .map(|v| v.norm())
                .filter(|f| f.is_finite() && *f > 0.0)
                .fold((0.0, 0usize), |(s, c), f| (s + f, c + 1));
            sum / count.max(1) as f64
        }
    }
}

/// Running sums of the first pass.
struct Normal {
    n: usize,
    centre: Vector3<f64>,
    s_zz: Matrix4<f64>,
    s_bz: Matrix3x4<f64>,
    // Shifted moments of the unit directions for the excitation measure.
    dir_shift: Vector3<f64>,
    s_d: Vector3<f64>,
    s_dd: Matrix3<f64>,
}

#[inline]
fn z_of(h: &Vector3<f64>, centre: &Vector3<f64>) -> Vector4<f64> {
    let d = h - centre;
    Vector4::new(d.x, d.y, d.z, 1.0)
}

#[inline]
fn usable(h: &Vector3<f64>, q: &UnitQuaternion<f64>, r: &Vector3<f64>) -> bool {
    let plausible = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite() && c.abs() < IMPLAUSIBLE_NT);
    plausible(h) && q.coords.iter().all(|v| v.is_finite()) && plausible(r) && r.norm_squared() > 0.0
}

/// Field components at or above this size (1 T) are no magnetometer reading: the sample is skipped.
const IMPLAUSIBLE_NT: f64 = 1e9;

/// Fits `A_sm` and `H_p` to body-frame magnetometer samples, attitudes and a reference field.
///
/// Non-finite samples are skipped and counted. Refuses with an error that says what to do when
/// fewer than four samples are usable, when the motion does not excite all twelve parameters, or
/// when the solution is singular.
pub fn fit(
    mag_body_nt: &[Vector3<f64>],
    q_ned_from_body: &[UnitQuaternion<f64>],
    reference: Reference<'_>,
    options: &FitOptions,
) -> Result<Fit> {
    let n_total = mag_body_nt.len();
    if q_ned_from_body.len() != n_total {
        return Err(Error::invalid(format!(
            "{} magnetometer samples but {} attitudes; every sample needs one attitude",
            n_total,
            q_ned_from_body.len()
        )));
    }
    if let Reference::PerSample(r) = reference {
        if r.len() != n_total {
            return Err(Error::invalid(format!(
                "{} magnetometer samples but {} reference vectors; give one reference per sample or a constant one",
                n_total,
                r.len()
            )));
        }
    }
    let sums = accumulate(mag_body_nt, q_ned_from_body, &reference);
    let skipped = n_total - sums.n;
    let mut warnings = Vec::new();
    if skipped > 0 {
        warnings.push(
            Warning::info(
                "samples_skipped",
                format!(
                    "{skipped} of {n_total} samples were skipped because a magnetometer, attitude or reference value is not finite, is zero (reference) or exceeds 1e9 nT"
                ),
            )
            .with("skipped", skipped)
            .with("samples", n_total),
        );
    }
    if sums.n < 4 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "only {} usable samples (of {n_total}{}); the fit needs at least 4, and in practice several hundred spread over many attitudes",
                sums.n,
                if skipped > 0 { format!(", {skipped} skipped as non-finite, zero or implausible") } else { String::new() }
            ),
        ));
    }

    let excitation = excitation_of(&sums, options);
    if excitation.lambda_min < excitation.reject_below {
        return Err(Error::new(
            ErrorKind::InsufficientExcitation,
            excitation_message(&excitation, true),
        ));
    }
    if excitation.lambda_min < excitation.warn_below {
        warnings.push(excitation_warning(&excitation));
    }

    // Solve the scaled 4×4 system, then refine once with the residuals of a second pass. The
    // same pass scores the first solution; the refined residual sums follow algebraically.
    let solver = ScaledSolver::new(&sums.s_zz, mag_body_nt)?;
    let mut theta = solver.solve_rows(&sums.s_bz);
    let second = second_pass(
        mag_body_nt,
        q_ned_from_body,
        &reference,
        &sums.centre,
        &theta,
    );
    let delta = solver.solve_rows(&second.cross);
    theta += delta;
    // With e₀ = θ₀z − b and δ S = C (C = Σ (b − θ₀z) zᵀ): Σ e₁e₁ᵀ = Σ e₀e₀ᵀ − δ Cᵀ.
    let sum_rr = second.sum_rr - delta * second.cross.transpose();
    let sum_rr = (sum_rr + sum_rr.transpose()) * 0.5;

    // θ acts on z = [H_o − centre; 1]: b = M (H_o − c) + t, so L = M and P = M c − t.
    let l: Matrix3<f64> = theta.fixed_view::<3, 3>(0, 0).into_owned();
    let t = theta.column(3).into_owned();
    let p_nt = l * sums.centre - t;
    let det = l.determinant();
    let scale = l.norm() / 3f64.sqrt();
    if !det.is_finite() || det.abs() < 1e-9 * scale.powi(3) {
        return Err(Error::new(
            ErrorKind::Singular,
            format!(
                "the fitted inverse matrix L is singular (det = {det:.3e}); the magnetometer output does not follow the field in all three axes; check for a dead or saturated axis and that the magnetometer and attitude belong to the same vehicle"
            ),
        ));
    }
    let a_sm = l.try_inverse().ok_or_else(|| {
        Error::new(
            ErrorKind::Singular,
            "the fitted matrix L cannot be inverted; check for a dead magnetometer axis",
        )
    })?;
    let h_p_nt = a_sm * p_nt;
    if a_sm.determinant() < 0.0 {
        warnings.push(left_handed_warning());
    }

    let n = sums.n;
    let residual_rms_body_nt = sum_rr.diagonal().map(|s| (s.max(0.0) / n as f64).sqrt());
    let residual_rms_magnitude_nt = (second.sum_mag2 / n as f64).sqrt();

    // Covariance of the uncentred rows [L_i, −P_i]: Σ_res ⊗ (T S⁻¹ Tᵀ), T = [[I, 0], [−cᵀ, 1]],
    // because the centred regressor is z = Tᵀ [H_o; 1].
    let mut t_map = Matrix4::identity();
    for j in 0..3 {
        t_map[(3, j)] = -sums.centre[j];
    }
    let s_inv = solver.inverse();
    let v = t_map * s_inv * t_map.transpose();
    let std_errors = if n > 4 {
        let sigma = sum_rr / (n - 4) as f64;
        let se = std_errors(&sigma, &v, &a_sm, &h_p_nt);
        // Attitude noise itself raises λ_min, so data that rotate about one axis can pass the
        // excitation test when the real noise exceeds the assumed one. Parameters this uncertain
        // are not a calibration: refuse them with the excitation advice.
        let f_nt = mean_reference_nt(&reference, n_total);
        if se.a_sm.max() > MAX_STD_ERROR_A_SM || se.h_p_nt.max() > MAX_STD_ERROR_H_P_OF_F * f_nt {
            return Err(Error::new(
                ErrorKind::InsufficientExcitation,
                format!(
                    "the twelve parameters are not determined by these data: standard errors up to {:.3} in A_sm (limit {MAX_STD_ERROR_A_SM}) and {:.0} nT in H_p (limit {:.0} nT, 2 % of F), although the excitation λ_min = {:.2e} passes its threshold {:.1e}: the attitude noise is larger than assumed or the motion is nearly about one axis. Add pitch and roll of ±10° or more while turning, or fit a smaller model",
                    se.a_sm.max(),
                    se.h_p_nt.max(),
                    MAX_STD_ERROR_H_P_OF_F * f_nt,
                    excitation.lambda_min,
                    excitation.reject_below
                ),
            ));
        }
        Some(se)
    } else {
        warnings.push(Warning::caution("no_degrees_of_freedom", "exactly 4 samples: no degrees of freedom are left, so standard errors are not available"));
        None
    };

    let condition_number = condition_number(&sums.s_zz, &sums.centre);
    if condition_number > 1e6 {
        warnings.push(
            Warning::caution(
                "ill_conditioned",
                format!(
                    "the scaled condition number is {condition_number:.2e}: the solution is sensitive to noise; more varied attitudes will help"
                ),
            )
            .with("condition_number", condition_number),
        );
    }

    Ok(Fit {
        a_sm,
        h_p_nt,
        l,
        p_nt,
        residual_rms_body_nt,
        residual_rms_magnitude_nt,
        condition_number,
        excitation,
        std_errors,
        samples_used: n,
        samples_skipped: skipped,
        warnings,
    })
}

fn accumulate(
    mag: &[Vector3<f64>],
    att: &[UnitQuaternion<f64>],
    reference: &Reference<'_>,
) -> Normal {
    let mut s = Normal {
        n: 0,
        centre: Vector3::zeros(),
        s_zz: Matrix4::zeros(),
        s_bz: Matrix3x4::zeros(),
        dir_shift: Vector3::zeros(),
        s_d: Vector3::zeros(),
        s_dd: Matrix3::zeros(),
    };
    for k in 0..mag.len() {
        let (h, q, r) = (&mag[k], &att[k], reference.at(k));
        if !usable(h, q, &r) {
            continue;
        }
        let b = q.inverse_transform_vector(&r);
        let b_norm = b.norm();
        if !(b_norm > 0.0) {
            continue;
        }
        let dir = b / b_norm;
        if s.n == 0 {
            s.centre = *h;
            s.dir_shift = dir;
        }
        let z = z_of(h, &s.centre);
        s.s_zz += z * z.transpose();
        s.s_bz += b * z.transpose();
        let d = dir - s.dir_shift;
        s.s_d += d;
        s.s_dd += d * d.transpose();
        s.n += 1;
    }
    s
}

/// The sums of the second pass over the first solution `θ₀`.
struct SecondPass {
    /// `Σ (b_k − θ₀ z_k) z_kᵀ`, the right-hand side of the refinement step.
    cross: Matrix3x4<f64>,
    /// `Σ e_k e_kᵀ` with `e_k = θ₀ z_k − b_k`.
    sum_rr: Matrix3<f64>,
    /// `Σ (|θ₀ z_k| − |H_n,k|)²`. The refinement changes θ by a relative 1e-9 at most on
    /// any data the fit accepts, far below what this score resolves, so it is not re-evaluated.
    sum_mag2: f64,
}

fn second_pass(
    mag: &[Vector3<f64>],
    att: &[UnitQuaternion<f64>],
    reference: &Reference<'_>,
    centre: &Vector3<f64>,
    theta: &Matrix3x4<f64>,
) -> SecondPass {
    let mut out = SecondPass {
        cross: Matrix3x4::zeros(),
        sum_rr: Matrix3::zeros(),
        sum_mag2: 0.0,
    };
    for k in 0..mag.len() {
        let (h, q, r) = (&mag[k], &att[k], reference.at(k));
        if !usable(h, q, &r) {
            continue;
        }
        let b = q.inverse_transform_vector(&r);
        let r_norm = r.norm();
        if !(r_norm > 0.0) {
            continue;
        }
        let z = z_of(h, centre);
        let comp = theta * z;
        let e = comp - b;
        out.cross -= e * z.transpose();
        out.sum_rr += e * e.transpose();
        let de = comp.norm() - r_norm;
        out.sum_mag2 += de * de;
    }
    out
}

/// Solves `X S = R` for `X` with `S` symmetric positive definite, after scaling `S` to unit diagonal.
struct ScaledSolver {
    d: Vector4<f64>,
    chol: nalgebra::Cholesky<f64, nalgebra::U4>,
}

impl ScaledSolver {
    fn new(s_zz: &Matrix4<f64>, mag: &[Vector3<f64>]) -> Result<Self> {
        let d = s_zz
            .diagonal()
            .map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
        if let Some(axis) = (0..3).find(|&i| d[i] == 0.0 || !(s_zz[(i, i)] * d[3] * d[3] > 1e-20)) {
            return Err(dead_axis(axis, mag));
        }
        let scaled = Matrix4::from_fn(|i, j| s_zz[(i, j)] * d[i] * d[j]);
        let chol = nalgebra::Cholesky::new(scaled).ok_or_else(|| {
            Error::new(
                ErrorKind::Singular,
                "the magnetometer samples lie in one plane, so the 4×4 normal matrix is singular; check for a dead axis or a log with a constant magnetometer",
            )
        })?;
        Ok(ScaledSolver { d, chol })
    }

    /// Solves each row `x_i` of `x S = r`.
    fn solve_rows(&self, r: &Matrix3x4<f64>) -> Matrix3x4<f64> {
        // x S = r  ⇔  S xᵀ = rᵀ; with S = D⁻¹ S̃ D⁻¹: xᵀ = D S̃⁻¹ D rᵀ.
        let mut rhs = r.transpose();
        for i in 0..4 {
            for j in 0..3 {
                rhs[(i, j)] *= self.d[i];
            }
        }
        let mut sol = self.chol.solve(&rhs);
        for i in 0..4 {
            for j in 0..3 {
                sol[(i, j)] *= self.d[i];
            }
        }
        sol.transpose()
    }

    fn inverse(&self) -> Matrix4<f64> {
        let inv = self.chol.inverse();
        Matrix4::from_fn(|i, j| inv[(i, j)] * self.d[i] * self.d[j])
    }
}

fn dead_axis(axis: usize, mag: &[Vector3<f64>]) -> Error {
    let value = mag
        .iter()
        .map(|v| v[axis])
        .find(|v| v.is_finite())
        .unwrap_or(f64::NAN);
    Error::new(
        ErrorKind::Singular,
        format!(
            "magnetometer axis {} does not vary (constant at {value:.6e} nT): the axis is dead, saturated or not mapped; check the column mapping and the sensor",
            ["x", "y", "z"][axis]
        ),
    )
}

fn excitation_of(s: &Normal, options: &FitOptions) -> Excitation {
    excitation_from_moments(s.n as f64, &s.s_d, &s.s_dd, options.attitude_sigma_rad)
}

/// The warning for a fitted `A_sm` with a negative determinant.
pub(crate) fn left_handed_warning() -> Warning {
    Warning::fault("left_handed_axes", "det(A_sm) is negative: the magnetometer axes form a left-handed set relative to the attitude's body frame; check the sign and order of the magnetometer axes (or the mounting rotation)")
}

/// Standard errors of L, P and, by linear propagation, of A_sm = L⁻¹ and H_p = L⁻¹ P.
fn std_errors(
    sigma: &Matrix3<f64>,
    v: &Matrix4<f64>,
    a: &Matrix3<f64>,
    h_p: &Vector3<f64>,
) -> StdErrors {
    // Parameter p = 4 i + j: j < 3 is L_ij, j = 3 is −P_i. Cov[(i,j),(k,l)] = Σ_ik V_jl.
    let cov = SMatrix::<f64, 12, 12>::from_fn(|p, q| sigma[(p / 4, q / 4)] * v[(p % 4, q % 4)]);
    // Jacobian of [vec_row(A_sm), H_p] with respect to θ: dA = −A dL A, dH_p = −A dL H_p + A dP.
    let mut jac = SMatrix::<f64, 12, 12>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                for l in 0..3 {
                    jac[(3 * i + j, 4 * k + l)] = -a[(i, k)] * a[(l, j)];
                }
            }
        }
        for k in 0..3 {
            for l in 0..3 {
                jac[(9 + i, 4 * k + l)] = -a[(i, k)] * h_p[l];
            }
            // θ holds −P_k, and ∂H_p,i/∂P_k = A_ik.
            jac[(9 + i, 4 * k + 3)] = -a[(i, k)];
        }
    }
    let cov_out = jac * cov * jac.transpose();
    StdErrors {
        l: Matrix3::from_fn(|i, j| cov[(4 * i + j, 4 * i + j)].max(0.0).sqrt()),
        p_nt: Vector3::from_fn(|i, _| cov[(4 * i + 3, 4 * i + 3)].max(0.0).sqrt()),
        a_sm: Matrix3::from_fn(|i, j| cov_out[(3 * i + j, 3 * i + j)].max(0.0).sqrt()),
        h_p_nt: Vector3::from_fn(|i, _| cov_out[(9 + i, 9 + i)].max(0.0).sqrt()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::q_from_aerospace;

    fn synthetic(
        n: usize,
        a_sm: &Matrix3<f64>,
        h_p: &Vector3<f64>,
        h_ned: &Vector3<f64>,
    ) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
        let mut mag = Vec::new();
        let mut att = Vec::new();
        for k in 0..n {
            let t = k as f64 / n as f64;
            let q = q_from_aerospace(
                0.5 * (std::f64::consts::TAU * 5.0 * t).cos(),
                0.5 * (std::f64::consts::TAU * 7.0 * t).sin(),
                std::f64::consts::TAU * 3.0 * t,
            );
            mag.push(a_sm * q.inverse_transform_vector(h_ned) + h_p);
            att.push(q);
        }
        (mag, att)
    }

    #[test]
    fn recovers_parameters_exactly_without_noise() {
        let a_sm = Matrix3::new(1.05, 0.03, 0.001, -0.005, 0.97, 0.03, -0.017, 0.0, 1.08);
        let h_p = Vector3::new(2000.0, -1500.0, 3000.0);
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let (mag, att) = synthetic(200, &a_sm, &h_p, &h_ned);
        let fit = fit(
            &mag,
            &att,
            Reference::Constant(h_ned),
            &FitOptions::default(),
        )
        .unwrap();
        assert!((fit.a_sm - a_sm).abs().max() < 1e-12);
        assert!((fit.h_p_nt - h_p).abs().max() < 1e-9);
        assert!(fit.residual_rms_body_nt.max() < 1e-8);
        assert_eq!(fit.samples_used, 200);
        assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
    }

    #[test]
    fn skips_non_finite_samples_and_refuses_too_few() {
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let (mut mag, att) = synthetic(20, &Matrix3::identity(), &Vector3::zeros(), &h_ned);
        mag[3].x = f64::NAN;
        let ok = fit(
            &mag,
            &att,
            Reference::Constant(h_ned),
            &FitOptions::default(),
        )
        .unwrap();
        assert_eq!((ok.samples_used, ok.samples_skipped), (19, 1));
        assert!(ok.warnings[0]
            .message
            .contains("1 of 20 samples were skipped"));
        let err = fit(
            &mag[..4],
            &att[..4],
            Reference::Constant(h_ned),
            &FitOptions::default(),
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::TooFewSamples);
        assert!(
            err.message.contains("only 3 usable samples"),
            "{}",
            err.message
        );
    }

    #[test]
    fn mismatched_lengths_are_an_error_not_a_panic() {
        let err = fit(
            &[Vector3::zeros(); 5],
            &[UnitQuaternion::identity(); 4],
            Reference::Constant(Vector3::x()),
            &FitOptions::default(),
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::InvalidInput);
        let err = fit(
            &[Vector3::zeros(); 5],
            &[UnitQuaternion::identity(); 5],
            Reference::PerSample(&[Vector3::x(); 2]),
            &FitOptions::default(),
        )
        .unwrap_err();
        assert!(err.message.contains("2 reference vectors"));
    }

    #[test]
    fn dead_axis_is_named() {
        let h_ned = Vector3::new(35186.7, -2135.5, 33265.9);
        let (mut mag, att) = synthetic(100, &Matrix3::identity(), &Vector3::zeros(), &h_ned);
        for m in &mut mag {
            m.y = 123.0;
        }
        let err = fit(
            &mag,
            &att,
            Reference::Constant(h_ned),
            &FitOptions::default(),
        )
        .unwrap_err();
        assert_eq!(err.kind, ErrorKind::Singular);
        assert!(
            err.message.contains("axis y does not vary"),
            "{}",
            err.message
        );
    }
}
