//! Fitting the firmware form directly on a log: the best calibration a firmware can hold.
//!
//! Projecting a full model onto the firmware form leaves its misalignment over; the least-squares
//! optimum among firmware forms is found by fitting that form itself. In the inverse form of the
//! estimator (attitude noise in the response, so unbiased), per usable sample `k`
//!
//! ```text
//! b_k = C_bn,k H_n,k  ≈  M (Q m_k) + c + w r_k,     h = −M⁻¹ c
//! ```
//!
//! with `Q` fixed (identity for an internal compass, the model's misalignment for an external one
//! that gets it as its orientation), `M` identity (`offsets`), diagonal (`scale`) or symmetric
//! (`symmetric`), and at most one regressor `r`. A diagonal is diagonal in a given frame `F`
//! (a rotation, sensor → the rotated body frame): `M = F D Fᵀ`, `D` diagonal. `F` is the identity
//! for a firmware that scales in the body frame (ArduPilot); PX4 up to 1.11 scales each axis in
//! the sensor frame before `CAL_MAGn_ROT`, so there `F = Q R_fw` with `R_fw` the mounting
//! rotation in use, and a compass mounted at 45° gets the form its firmware holds. With
//! `s = Fᵀ Q m`, `M Q m = Σᵢ dᵢ sᵢ Fᵢ` (`Fᵢ` the columns of `F`): still linear in the unknowns. The unknowns enter linearly; the normal equations
//! are accumulated in one pass (memory independent of N) on centred, scaled columns and solved by
//! SVD. A candidate whose scaled normal matrix has a condition number above 1e10 is undetermined
//! and refused with that reason.
//!
//! [`fit_robust`] fits the same form with the estimator ([`crate::estimate`]) forced to the
//! candidate (the rung, the one regressor or none, lag 0, no reference rotation), so the robust
//! weights that keep spikes and crashes out of the model also keep them out of the firmware form;
//! the export uses it first and falls back to [`fit`] when the estimator refuses.

use super::{symmetrize, FirmwareForm, FormRegressor, RegressorKind};
use crate::error::{Error, ErrorKind, Result};
use crate::log::Log;
use crate::model::Rung;
use crate::reference::ReferenceField;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// What to fit.
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    /// `offsets`, `scale` or `symmetric` (`full` is not a firmware form and is refused).
    pub rung: Rung,
    pub rotation: Matrix3<f64>,
    /// `F`: for the `scale` rung, the frame in which `M` is diagonal (`M = F D Fᵀ`); the
    /// identity for a diagonal in the (rotated) body frame. Ignored by the other rungs.
    pub diagonal_frame: Matrix3<f64>,
    /// The regressor and its values (one per log sample).
    pub regressor: Option<(RegressorKind, &'a [f64])>,
}

/// `F D Fᵀ` with `D = diag(d)`.
fn diagonal_in(frame: &Matrix3<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    symmetrize(&(frame * Matrix3::from_diagonal(d) * frame.transpose()))
}

/// The design row block of one sample: the 3×p matrix `A_k` with `M Q m + c + w r = A_k θ`
/// (plus `Q m` for `offsets`, whose `M` is fixed to the identity); `frame` is the `scale`
/// rung's `F`.
fn design(rung: Rung, qm: &Vector3<f64>, r: Option<f64>, frame: &Matrix3<f64>) -> DMatrix<f64> {
    let n_m = match rung {
        Rung::Offsets => 0,
        Rung::Scale => 3,
        _ => 6,
    };
    let p = n_m + 3 + if r.is_some() { 3 } else { 0 };
    let mut a = DMatrix::zeros(3, p);
    match rung {
        Rung::Offsets => {}
        Rung::Scale => {
            // Column i is sᵢ Fᵢ with s = Fᵀ Q m (for F = I: qmᵢ on the diagonal).
            let s = frame.transpose() * qm;
            for i in 0..3 {
                for j in 0..3 {
                    a[(j, i)] = s[i] * frame[(j, i)];
                }
            }
        }
        _ => {
            // θ_M = [m11, m22, m33, m12, m13, m23].
            for i in 0..3 {
                a[(i, i)] = qm[i];
            }
            a[(0, 3)] = qm.y;
            a[(1, 3)] = qm.x;
            a[(0, 4)] = qm.z;
            a[(2, 4)] = qm.x;
            a[(1, 5)] = qm.z;
            a[(2, 5)] = qm.y;
        }
    }
    for i in 0..3 {
        a[(i, n_m + i)] = 1.0;
    }
    if let Some(r) = r {
        for i in 0..3 {
            a[(i, n_m + 3 + i)] = r;
        }
    }
    a
}

/// Fits `candidate` on the samples of `log` where `use_sample` is true and the reference is finite.
pub fn fit(
    log: &Log,
    field: &ReferenceField,
    use_sample: &dyn Fn(usize) -> bool,
    candidate: &Candidate,
) -> Result<FirmwareForm> {
    if candidate.rung == Rung::Full {
        return Err(Error::invalid(
            "the full rung is not a firmware form; fit offsets, scale or symmetric",
        ));
    }
    let q = candidate.rotation;
    let n = log.len();
    let ok = |k: usize| {
        use_sample(k)
            && field.is_finite_at(k)
            && log.mag_body_nt[k].iter().all(|v| v.is_finite())
            && candidate
                .regressor
                .map(|(_, v)| v[k].is_finite())
                .unwrap_or(true)
    };
    // Pass 1: means, for centring.
    let (mut mean_m, mut mean_r, mut count) = (Vector3::zeros(), 0.0, 0usize);
    for k in (0..n).filter(|&k| ok(k)) {
        mean_m += q * log.mag_body_nt[k];
        mean_r += candidate.regressor.map(|(_, v)| v[k]).unwrap_or(0.0);
        count += 1;
    }
    let need = match candidate.rung {
        Rung::Offsets => 1,
        Rung::Scale => 2,
        _ => 3,
    } + usize::from(candidate.regressor.is_some());
    if count < need + 1 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{count} usable samples are too few to fit the firmware form ({} with {} regressor)",
                candidate.rung.name(),
                if candidate.regressor.is_some() { "one" } else { "no" }
            ),
        ));
    }
    mean_m /= count as f64;
    mean_r /= count as f64;
    // Pass 2: normal equations on centred regressors. θ is in centred coordinates: the offset
    // column absorbs M m̄ + w r̄.
    let r_of = |k: usize| candidate.regressor.map(|(_, v)| v[k] - mean_r);
    let frame = candidate.diagonal_frame;
    let p = design(candidate.rung, &Vector3::zeros(), r_of(0), &frame).ncols();
    let mut ata = DMatrix::<f64>::zeros(p, p);
    let mut atb = DVector::<f64>::zeros(p);
    for k in (0..n).filter(|&k| ok(k)) {
        let qm = q * log.mag_body_nt[k] - mean_m;
        let a = design(candidate.rung, &qm, r_of(k), &frame);
        let b_body = log.q_ned_from_body[k].inverse_transform_vector(&field.at(k));
        let mut y = b_body;
        if candidate.rung == Rung::Offsets {
            y -= qm;
        }
        let y = DVector::from_column_slice(y.as_slice());
        ata += a.transpose() * &a;
        atb += a.transpose() * y;
    }
    // Scale to unit diagonal and solve by SVD.
    let d: DVector<f64> = ata
        .diagonal()
        .map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
    let scaled = DMatrix::from_fn(p, p, |i, j| ata[(i, j)] * d[i] * d[j]);
    let rhs = DVector::from_fn(p, |i, _| atb[i] * d[i]);
    let svd = scaled.clone().svd(true, true);
    let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
    if !(smin > 1e-10 * smax) || d.iter().any(|v| *v == 0.0) {
        return Err(Error::new(
            ErrorKind::InsufficientExcitation,
            format!(
                "the data do not determine the firmware form ({} {}): scaled condition number {:.1e}",
                candidate.rung.name(),
                if candidate.regressor.is_some() { "with a regressor" } else { "without a regressor" },
                smax / smin.max(f64::MIN_POSITIVE)
            ),
        ));
    }
    let z = svd.solve(&rhs, 0.0).map_err(|e| {
        Error::new(
            ErrorKind::Singular,
            format!("the firmware-form fit failed: {e}"),
        )
    })?;
    let theta = DVector::from_fn(p, |i, _| z[i] * d[i]);
    let (matrix, n_m) = match candidate.rung {
        Rung::Offsets => (Matrix3::identity(), 0),
        Rung::Scale => (
            diagonal_in(&frame, &Vector3::new(theta[0], theta[1], theta[2])),
            3,
        ),
        _ => (
            Matrix3::new(
                theta[0], theta[3], theta[4], theta[3], theta[1], theta[5], theta[4], theta[5],
                theta[2],
            ),
            6,
        ),
    };
    let c_centred = Vector3::new(theta[n_m], theta[n_m + 1], theta[n_m + 2]);
    let w = candidate
        .regressor
        .map(|_| Vector3::new(theta[n_m + 3], theta[n_m + 4], theta[n_m + 5]));
    // Uncentre: M (Q m − m̄) + c' + w (r − r̄) = M Q m + (c' − M m̄ − w r̄).
    let c = c_centred - matrix * mean_m - w.unwrap_or_else(Vector3::zeros) * mean_r;
    let m_inv = matrix.try_inverse().ok_or_else(|| {
        Error::new(
            ErrorKind::Singular,
            "the fitted firmware matrix is singular",
        )
    })?;
    if matrix.symmetric_eigenvalues().min() <= 0.0 {
        return Err(Error::new(
            ErrorKind::Singular,
            "the fitted firmware matrix is not positive definite (the data flip an axis)",
        ));
    }
    Ok(FirmwareForm {
        rotation: q,
        matrix: symmetrize(&matrix),
        offset_nt: -(m_inv * c),
        regressor: candidate.regressor.map(|(kind, _)| FormRegressor {
            kind,
            coefficients_nt: w.unwrap_or_else(Vector3::zeros),
        }),
    })
}

/// The firmware form fitted by the estimator forced to `candidate`, on the log's raw data turned
/// by the candidate's rotation `Q` (so the fitted symmetric `L` is the form's `M`).
pub fn fit_robust(
    log: &Log,
    field: &ReferenceField,
    candidate: &Candidate,
) -> Result<FirmwareForm> {
    use crate::estimate::{self, LagChoice, ModelChoice, RegressorChoice, YawChoice};
    if candidate.rung == Rung::Full {
        return Err(Error::invalid(
            "the full rung is not a firmware form; fit offsets, scale or symmetric",
        ));
    }
    let q = candidate.rotation;
    // The estimator fits a diagonal in the frame of its data: for a diagonal in `F`, its data
    // are `Fᵀ Q m` with the attitude of the `F` frame (`v_ned = q_ned_from_body F v_F`), and the
    // result is turned back: `M = F L Fᵀ`, `h = F H_p`, `w = −F L K`.
    let frame = if candidate.rung == Rung::Scale {
        candidate.diagonal_frame
    } else {
        Matrix3::identity()
    };
    let rotated;
    let log = if super::is_identity(&q) && super::is_identity(&frame) {
        log
    } else {
        let to_frame = frame.transpose() * q;
        let mut l = log.clone();
        for m in l.mag_body_nt.iter_mut() {
            *m = to_frame * *m;
        }
        if !super::is_identity(&frame) {
            let f = nalgebra::UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix(&frame),
            );
            for a in l.q_ned_from_body.iter_mut() {
                *a *= f;
            }
        }
        rotated = l;
        &rotated
    };
    let options = estimate::Options {
        model: ModelChoice::Only(candidate.rung),
        regressors: match candidate.regressor {
            Some((kind, _)) => RegressorChoice::Named(vec![kind.name().to_string()]),
            None => RegressorChoice::None,
        },
        lag: LagChoice::Fixed(0.0),
        yaw: YawChoice::Off,
        robust: true,
        ..estimate::Options::default()
    };
    let input = estimate::Input {
        log,
        reference: crate::reference::fit_reference(field),
        name: "log",
    };
    let e = estimate::estimate(&[input], &options)?;
    let m = &e.model;
    let wanted = candidate.regressor.map(|(k, _)| k.name());
    let found = m.regressors.first().map(|t| t.name.as_str());
    if m.rung > candidate.rung || m.regressors.len() > 1 || m.time_lag_s != 0.0 || found != wanted {
        return Err(Error::invalid(format!(
            "the estimator returned {} instead of the forced firmware candidate",
            m.rung.name()
        )));
    }
    let pol = super::polar(&m.l)?;
    if super::rotation_angle_rad(&pol.u) > 1e-9 {
        return Err(Error::invalid(
            "the estimator's forced candidate is not symmetric",
        ));
    }
    Ok(FirmwareForm {
        rotation: q,
        matrix: symmetrize(&(frame * m.l * frame.transpose())),
        offset_nt: frame * m.h_p_nt,
        regressor: candidate.regressor.map(|(kind, _)| FormRegressor {
            kind,
            coefficients_nt: -(frame * m.l * Vector3::from(m.regressors[0].coefficients_nt)),
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{simulate, Scenario};

    #[test]
    fn a_symmetric_truth_is_recovered_noise_free() {
        let mut s = Scenario {
            mag_noise_nt: 0.0,
            attitude_noise_rad: 0.0,
            misalignment_rad: [0.0; 3],
            samples: 400,
            ..Scenario::default()
        };
        s.seed = 3;
        let sim = simulate(&s);
        let field = ReferenceField::Constant(s.reference_ned_nt);
        let cand = Candidate {
            rung: Rung::Symmetric,
            rotation: Matrix3::identity(),
            diagonal_frame: Matrix3::identity(),
            regressor: None,
        };
        let form = fit(&sim.log, &field, &|_| true, &cand).unwrap();
        let l = s.a_sm().try_inverse().unwrap();
        assert!((form.matrix - l).abs().max() < 1e-10);
        assert!((form.offset_nt - s.h_p_nt).abs().max() < 1e-6);
        let offsets = fit(
            &sim.log,
            &field,
            &|_| true,
            &Candidate {
                rung: Rung::Offsets,
                ..cand
            },
        )
        .unwrap();
        assert_eq!(offsets.matrix, Matrix3::identity());
        // The estimator's forced candidate agrees with the one-pass fit on clean data.
        let robust = fit_robust(&sim.log, &field, &cand).unwrap();
        assert!((robust.matrix - form.matrix).abs().max() < 1e-8);
        assert!((robust.offset_nt - form.offset_nt).abs().max() < 1e-4);
    }

    /// PX4 up to 1.11 scales the sensor's axes: a diagonal in a frame turned 45° about z is not
    /// diagonal in the body frame, and both fits recover it given that frame.
    #[test]
    fn a_diagonal_in_a_turned_sensor_frame_is_recovered_noise_free() {
        let (s45, c45) = std::f64::consts::FRAC_PI_4.sin_cos();
        let frame = Matrix3::new(c45, -s45, 0.0, s45, c45, 0.0, 0.0, 0.0, 1.0);
        let d = Vector3::new(1.06, 0.95, 1.03);
        let l = diagonal_in(&frame, &d);
        let mut s = Scenario {
            a_s: l.try_inverse().unwrap() - Matrix3::identity(),
            mag_noise_nt: 0.0,
            attitude_noise_rad: 0.0,
            misalignment_rad: [0.0; 3],
            samples: 400,
            ..Scenario::default()
        };
        s.seed = 5;
        let sim = simulate(&s);
        let field = ReferenceField::Constant(s.reference_ned_nt);
        let cand = Candidate {
            rung: Rung::Scale,
            rotation: Matrix3::identity(),
            diagonal_frame: frame,
            regressor: None,
        };
        let form = fit(&sim.log, &field, &|_| true, &cand).unwrap();
        assert!((form.matrix - l).abs().max() < 1e-10, "{}", form.matrix);
        assert!((form.offset_nt - s.h_p_nt).abs().max() < 1e-6);
        let robust = fit_robust(&sim.log, &field, &cand).unwrap();
        assert!((robust.matrix - l).abs().max() < 1e-8, "{}", robust.matrix);
        assert!((robust.offset_nt - s.h_p_nt).abs().max() < 1e-4);
        // A body-frame diagonal cannot hold it (its x and y entries are equal, (1.06 + 0.95)/2).
        let body = fit(
            &sim.log,
            &field,
            &|_| true,
            &Candidate {
                diagonal_frame: Matrix3::identity(),
                ..cand
            },
        )
        .unwrap();
        assert!((body.matrix - l).abs().max() > 0.05);
    }
}
