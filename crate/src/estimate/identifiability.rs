//! Identifiability: whether the attitudes of a log excite the parameters the fit estimates, and
//! the words for when they do not.
//!
//! The twelve parameters are identifiable exactly when the vectors `b_k` do not all lie in one
//! affine plane. Rotation about a single axis (yaw only, a pure pitch sweep) traces a circle and
//! leaves three parameters unobservable; with noise such data is numerically full rank, so the
//! estimator measures excitation from the attitude alone: `λ_min` of the covariance of
//! `b̂_k = b_k / |b_k|`. The fit is refused below `max(1e-6, 10 σ_att²)` (σ_att the attitude noise
//! in radians) and warns below `1e-4`. Roughly `λ_min ≈ ½ (tilt · H_horizontal / F)²`.
//!
//! The scaled condition number of the regression matrix `[H_o | 1]` ([`condition_number`]) is
//! reported beside it. Used by the plain fit ([`crate::fit`]) and by the estimator's candidates,
//! so the estimator's judgement lives with the estimator and the plain fit borrows it.

use crate::error::Warning;
use nalgebra::{Matrix3, Matrix4, SymmetricEigen, Vector3};

/// Below this excitation the fit warns that some parameters are poorly determined.
pub const EXCITATION_WARN_BELOW: f64 = 1e-4;
/// The floor of the rejection threshold, whatever the attitude noise.
pub const EXCITATION_REJECT_FLOOR: f64 = 1e-6;

/// How well the attitudes excite the twelve parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Smallest eigenvalue of the covariance of the unit reference directions in the body frame.
    pub lambda_min: f64,
    /// All three eigenvalues, ascending.
    pub eigenvalues: [f64; 3],
    /// The body-frame direction with the least variation (eigenvector of `lambda_min`).
    pub weakest_direction_body: Vector3<f64>,
    /// The fit was refused below this value.
    pub reject_below: f64,
    /// The fit warns below this value.
    pub warn_below: f64,
}

/// The excitation measure from the (weighted) count and the shifted first and second moments of
/// the unit reference directions in the body frame: `λ` of their covariance. The rejection threshold
/// is `max(EXCITATION_REJECT_FLOOR, 10 σ_att²)` for the attitude noise `attitude_sigma_rad`.
pub(crate) fn excitation_from_moments(
    n: f64,
    s_d: &Vector3<f64>,
    s_dd: &Matrix3<f64>,
    attitude_sigma_rad: f64,
) -> Excitation {
    let n = n.max(1.0);
    let mean = s_d / n;
    let cov = s_dd / n - mean * mean.transpose();
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let eigenvalues = [
        eig.eigenvalues[order[0]].max(0.0),
        eig.eigenvalues[order[1]].max(0.0),
        eig.eigenvalues[order[2]].max(0.0),
    ];
    let mut weakest = eig.eigenvectors.column(order[0]).into_owned();
    // Make the largest component positive so the direction prints stably.
    let imax = weakest.iamax();
    if weakest[imax] < 0.0 {
        weakest = -weakest;
    }
    let sigma = attitude_sigma_rad;
    Excitation {
        lambda_min: eigenvalues[0],
        eigenvalues,
        weakest_direction_body: weakest,
        reject_below: EXCITATION_REJECT_FLOOR.max(10.0 * sigma * sigma),
        warn_below: EXCITATION_WARN_BELOW,
    }
}

/// The warning for excitation below [`Excitation::warn_below`] that still passes.
pub(crate) fn excitation_warning(e: &Excitation) -> Warning {
    Warning::caution("weak_excitation", excitation_message(e, false))
        .with("lambda_min", e.lambda_min)
        .with("warn_below", e.warn_below)
        .with(
            "weakest_direction_body",
            [
                e.weakest_direction_body.x,
                e.weakest_direction_body.y,
                e.weakest_direction_body.z,
            ],
        )
}

pub(crate) fn excitation_message(e: &Excitation, refused: bool) -> String {
    let d = e.weakest_direction_body;
    let axis = ["x", "y", "z"][d.iamax()];
    let single_axis = e.eigenvalues[1] > 20.0 * e.lambda_min.max(1e-12);
    // A variance of 1e-3 in the unit direction is about 2° of rotation in every direction.
    let motion = if e.eigenvalues[2] < 1e-3 {
        let spread_deg = e.eigenvalues[2].sqrt().asin().to_degrees();
        format!(
            "the attitude hardly changes during the log (the reference direction moves by about {spread_deg:.1}° in the body frame; was the vehicle standing still?)"
        )
    } else if single_axis {
        format!(
            "the attitudes rotate about nearly one axis (the reference direction never leaves a plane normal to body [{:.2}, {:.2}, {:.2}], close to body {axis})",
            d.x, d.y, d.z
        )
    } else {
        "the attitudes cover only a small patch of directions".to_string()
    };
    let still = e.eigenvalues[2] < 1e-3;
    let which = if single_axis && !still {
        "three of the twelve parameters"
    } else {
        "the twelve parameters"
    };
    let advice = if still {
        "Record while the vehicle turns through all headings and pitches and rolls by ±10° or more (figure-eights, banked turns, or a platform tilted on a ramp)"
    } else {
        "Add rotation about another axis: pitch and roll the vehicle by ±10° or more while turning (figure-eights, banked turns, or tilting the platform on a ramp)"
    };
    if refused {
        format!(
            "insufficient excitation: {motion}, so {which} cannot be separated (λ_min = {:.2e}, needs at least {:.1e}). {advice}, then fit again",
            e.lambda_min, e.reject_below
        )
    } else {
        format!(
            "weak excitation: {motion} (λ_min = {:.2e}, below {:.0e}); the parameters along that direction are poorly determined; more pitch and roll (±10° or more) would help",
            e.lambda_min, e.warn_below
        )
    }
}

/// Condition number of the column-scaled uncentred regression matrix `[H_o | 1]`.
pub(crate) fn condition_number(s_zz: &Matrix4<f64>, centre: &Vector3<f64>) -> f64 {
    // z_u = U z with U = [[I, c], [0, 1]], so the uncentred normal matrix is U S Uᵀ.
    let mut u = Matrix4::identity();
    for j in 0..3 {
        u[(j, 3)] = centre[j];
    }
    let nu = u * s_zz * u.transpose();
    let d = nu.diagonal().map(|v| 1.0 / v.sqrt());
    let scaled = Matrix4::from_fn(|i, j| nu[(i, j)] * d[i] * d[j]);
    let eig = SymmetricEigen::new(scaled).eigenvalues;
    let max = eig.max();
    let min = eig.min();
    if min <= 0.0 {
        f64::INFINITY
    } else {
        (max / min).sqrt()
    }
}
