//! The report: everything a fit produced, as a stable JSON document.
//!
//! The CLI writes it with `--out`, the page downloads it, and `apply` reads a model back from it.
//! The schema is identified by [`SCHEMA`]; fields are only ever added, never renamed. Matrices are
//! row-major nested arrays (`a_sm[row][column]`); vectors are body-frame `[x, y, z]` unless the
//! name says otherwise; every field quantity is in nT and every angle in degrees (the JSON is an
//! edge of the crate, so it uses the units people read). A value that is not finite (for example
//! an infinite condition number) is written as `null`.

use crate::compensate::{Metrics, Model};
use crate::decompose::{Decomposition, ASSUMPTION};
use crate::ellipsoid::{BaselineScores, Ellipsoid};
use crate::error::{Error, Result};
use crate::fit::Fit;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The schema identifier written into every report.
pub const SCHEMA: &str = "magcomp-report/1";

pub type Mat3 = [[f64; 3]; 3];

pub fn mat3(m: &Matrix3<f64>) -> Mat3 {
    [
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
    ]
}

pub fn vec3(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

pub fn matrix_from(m: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| m[i][j])
}

/// One-sigma standard errors, in the same layout as the parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StdErrorsJson {
    pub a_sm: Mat3,
    pub h_p: [f64; 3],
    pub l: Mat3,
    pub p: [f64; 3],
}

/// Residual RMS of the fit, nT.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualJson {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub magnitude: f64,
}

/// The excitation measure and the thresholds it was judged by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExcitationJson {
    pub lambda_min: f64,
    pub eigenvalues: [f64; 3],
    pub weakest_direction_body: [f64; 3],
    pub reject_below: f64,
    pub warn_below: f64,
    /// `"good"` or `"weak"` (refused fits produce no report).
    pub verdict: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnglesJson {
    pub alpha0: f64,
    pub beta0: f64,
    pub gamma0: f64,
}

/// The polar split of `A_sm`, always with its assumption.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecompositionJson {
    pub assumption: String,
    pub a_s: Mat3,
    pub a_m: Mat3,
    pub misalignment_deg: AnglesJson,
    pub misalignment_angle_deg: f64,
    pub proper_rotation: bool,
}

impl DecompositionJson {
    pub fn from(d: &Decomposition) -> Self {
        DecompositionJson {
            assumption: ASSUMPTION.to_string(),
            a_s: mat3(&d.a_s),
            a_m: mat3(&d.a_m),
            misalignment_deg: AnglesJson {
                alpha0: d.misalignment_rad[0].to_degrees(),
                beta0: d.misalignment_rad[1].to_degrees(),
                gamma0: d.misalignment_rad[2].to_degrees(),
            },
            misalignment_angle_deg: d.misalignment_angle_rad.to_degrees(),
            proper_rotation: d.proper,
        }
    }
}

/// The scalar ellipsoid baseline on the same samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineJson {
    pub method: String,
    /// `null` when the baseline could not be fitted; then `error` says why.
    pub centre_nt: Option<[f64; 3]>,
    pub soft_iron: Option<Mat3>,
    pub f_nt: Option<f64>,
    pub residual_rms_magnitude_nt: Option<f64>,
    /// The ellipsoid correction scored against the reference (magnitude right, vector rotated).
    pub metrics: Option<Metrics>,
    /// The ellipsoid followed by the best rotation against the reference (the two-step idea).
    pub rotated_metrics: Option<Metrics>,
    pub rotation_angle_deg: Option<f64>,
    pub error: Option<String>,
}

impl BaselineJson {
    pub fn from(result: &Result<(Ellipsoid, BaselineScores)>) -> Self {
        let method = "ellipsoid fit (hard + symmetric soft iron), magnitude only".to_string();
        match result {
            Ok((e, s)) => BaselineJson {
                method,
                centre_nt: Some(vec3(&e.centre_nt)),
                soft_iron: Some(mat3(&e.soft_iron)),
                f_nt: Some(e.f_nt),
                residual_rms_magnitude_nt: Some(e.residual_rms_magnitude_nt),
                metrics: Some(s.ellipsoid),
                rotated_metrics: s.ellipsoid_rotated,
                rotation_angle_deg: s.rotation_angle_rad.map(f64::to_degrees),
                error: None,
            },
            Err(err) => BaselineJson {
                method,
                centre_nt: None,
                soft_iron: None,
                f_nt: None,
                residual_rms_magnitude_nt: None,
                metrics: None,
                rotated_metrics: None,
                rotation_angle_deg: None,
                error: Some(err.message.clone()),
            },
        }
    }
}

/// Scores against the reference on the fitted samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricsJson {
    /// The raw magnetometer.
    pub before: Metrics,
    /// The vector compensation.
    pub after: Metrics,
    /// The ellipsoid baseline, when it could be fitted.
    pub baseline: Option<Metrics>,
}

/// What was read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputJson {
    pub file_name: String,
    pub samples: usize,
    /// First and last sample time on the log's clock, s.
    pub time_span_s: Option<[f64; 2]>,
    pub provenance: Vec<String>,
}

/// The settings the fit ran with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptionsJson {
    pub attitude_sigma_deg: f64,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub schema: String,
    pub magcomp_version: String,
    /// Combined soft-iron and misalignment matrix of `H_o = A_sm C_bn H_n + H_p`.
    pub a_sm: Mat3,
    /// Hard-iron field, body frame, nT.
    pub h_p: [f64; 3],
    /// `L = A_sm⁻¹`.
    pub l: Mat3,
    /// `P = L H_p`, nT.
    pub p: [f64; 3],
    pub std_errors: Option<StdErrorsJson>,
    pub residual_rms_nt: ResidualJson,
    pub condition_number: Option<f64>,
    pub excitation: ExcitationJson,
    pub samples_used: usize,
    pub samples_skipped: usize,
    pub warnings: Vec<String>,
    pub decomposition: Option<DecompositionJson>,
    pub baseline: BaselineJson,
    pub metrics: MetricsJson,
    /// Which reference field was used and how to reproduce it.
    pub reference: serde_json::Value,
    pub input: InputJson,
    pub options: OptionsJson,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl Report {
    /// The parameter part of a report from a fit.
    pub fn parameters(fit: &Fit) -> (Mat3, [f64; 3], Mat3, [f64; 3], Option<StdErrorsJson>) {
        let se = fit.std_errors.as_ref().map(|s| StdErrorsJson {
            a_sm: mat3(&s.a_sm),
            h_p: vec3(&s.h_p_nt),
            l: mat3(&s.l),
            p: vec3(&s.p_nt),
        });
        (
            mat3(&fit.a_sm),
            vec3(&fit.h_p_nt),
            mat3(&fit.l),
            vec3(&fit.p_nt),
            se,
        )
    }

    /// The excitation section of a fit.
    pub fn excitation(fit: &Fit) -> ExcitationJson {
        let e = &fit.excitation;
        ExcitationJson {
            lambda_min: e.lambda_min,
            eigenvalues: e.eigenvalues,
            weakest_direction_body: vec3(&e.weakest_direction_body),
            reject_below: e.reject_below,
            warn_below: e.warn_below,
            verdict: if e.lambda_min < e.warn_below {
                "weak"
            } else {
                "good"
            }
            .into(),
        }
    }

    pub fn residuals(fit: &Fit) -> ResidualJson {
        ResidualJson {
            x: fit.residual_rms_body_nt.x,
            y: fit.residual_rms_body_nt.y,
            z: fit.residual_rms_body_nt.z,
            magnitude: fit.residual_rms_magnitude_nt,
        }
    }

    pub fn condition(fit: &Fit) -> Option<f64> {
        finite(fit.condition_number)
    }
}

/// The model part of a report, as read back by `apply`: only `a_sm` and `h_p` are required,
/// so a hand-written `{"a_sm": [[…]], "h_p": […]}` works too.
#[derive(Debug, Clone, Deserialize)]
struct ModelFile {
    a_sm: Mat3,
    h_p: [f64; 3],
}

/// Reads the compensation model from a report JSON (or any JSON with `a_sm` and `h_p`).
pub fn model_from_json(json: &str) -> Result<Model> {
    let file: ModelFile = serde_json::from_str(json).map_err(|e| {
        Error::invalid(format!(
            "the model file is not a magcomp report: {e}; it needs \"a_sm\" (3×3 row-major) and \"h_p\" (3 values, nT), as written by `magcomp fit --out`"
        ))
    })?;
    let a_sm = matrix_from(&file.a_sm);
    let h_p = Vector3::from(file.h_p);
    if !a_sm.iter().chain(h_p.iter()).all(|v| v.is_finite()) {
        return Err(Error::invalid(
            "the model's a_sm or h_p contains a value that is not finite",
        ));
    }
    Model::from_forward(&a_sm, &h_p).ok_or_else(|| {
        Error::new(
            crate::ErrorKind::Singular,
            "the model's a_sm is singular, so it cannot be inverted to compensate data",
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_round_trips_through_minimal_json() {
        let model = model_from_json(r#"{"a_sm": [[1.05, 0, 0], [0, 0.97, 0], [0, 0, 1.08]], "h_p": [2000, -1500, 3000], "other": 1}"#).unwrap();
        assert!((model.l[(0, 0)] - 1.0 / 1.05).abs() < 1e-15);
        assert!((model.p_nt.x - 2000.0 / 1.05).abs() < 1e-9);
        let err = model_from_json(r#"{"a_sm": [[1, 0], [0, 1]]}"#).unwrap_err();
        assert!(
            err.message.contains("not a magcomp report"),
            "{}",
            err.message
        );
        let err =
            model_from_json(r#"{"a_sm": [[0,0,0],[0,0,0],[0,0,0]], "h_p": [0,0,0]}"#).unwrap_err();
        assert!(err.message.contains("singular"));
    }
}
