//! # magcomp: vector compensation of vehicle magnetic interference
//!
//! A vehicle's steel, batteries and wiring distort the field its three-axis magnetometer
//! measures. Following Zhang, Pang & Wan, *Magnetic interference compensation method for
//! geomagnetic field vector measurement*, Measurement 2016, the measured field is
//!
//! ```text
//! H_o = A_sm · C_bn · H_n + H_p
//! ```
//!
//! with `C_bn` the attitude (earth to body), `H_n` the reference field, `A_sm = (I + A_s) A_m` the
//! combined soft-iron and misalignment matrix and `H_p` the hard-iron field. With the attitude from
//! an INS and `H_n` from IGRF the twelve parameters are identifiable by linear least squares in the
//! inverse form `C_bn H_n = L H_o − P`, `L = A_sm⁻¹`, `P = L H_p` (see [`fit`]).
//!
//! ## Conventions inside the crate (stated once; conversions happen only at the edges)
//!
//! - **Units:** magnetic field in nanotesla (`_nt`), angles in radians (`_rad`), time in seconds
//!   (`_s`), heights in metres (`_m`). Readers convert gauss, milligauss, microtesla, tesla and
//!   degrees on the way in; writers convert on the way out.
//! - **Earth frame:** North-East-Down (NED). The paper's East-North-Up vectors are converted with
//!   [`attitude::enu_from_ned`] / [`attitude::ned_from_enu`] at the edge.
//! - **Body frame:** the magnetometer's axes as delivered by the input (FRD for autopilots, the
//!   paper's `g` frame for eq. 1 input). The estimator never relabels body axes.
//! - **Attitude:** a unit quaternion `q_ned_from_body` that rotates body vectors into NED,
//!   `v_ned = q * v_body`; the paper's `A_g` applied to an ENU vector equals `q⁻¹` applied to the
//!   same vector in NED. [`attitude`] converts the three input conventions.
//! - **Matrices** are written row-major in reports, `a_sm[row][column]`.
//!
//! ## Map
//! - [`error`]: errors and warnings.
//! - [`attitude`]: Euler conventions, quaternions, frame swaps.
//! - [`model`]: the one compensation model (rung, regressors, lag, reference rotation).
//! - [`fit`]: the inverse-form least-squares estimator and its diagnostics.
//! - [`estimate`]: the estimator for real logs: the ladder of models, robust weights, lag, selection.
//! - [`compensate`]: applying a model and scoring before/after.
//! - [`metrics`]: the error metrics (vector, earth axes, magnitude, heading) and their merge.
//! - [`decompose`]: the polar split of `A_sm` into soft iron and misalignment.
//! - [`ellipsoid`]: the scalar (ellipsoid) baseline.
//! - [`simulate`]: deterministic synthetic logs with known truth.
//! - [`simulate_survey`]: a simulated survey flight (calibration box, lines) with known truth.
//! - [`survey`]: airborne-survey scalar compensation (Tolles–Lawson, calibration boxes, FOM).
//! - [`geodetic`]: the WGS84 position type shared by the readers and IGRF.
//! - [`coordinates`]: a latitude and longitude typed or pasted in any common form.
//! - [`log`]: the input representation and the file readers.
//! - [`igrf`]: the IGRF-14 reference field; [`reference`]: the user's reference choice.
//! - [`inspect_igrf`]: the inspection's comparison with the field the site should have.
//! - [`sanity`]: the sanity verdict of an input (unit, inclination gap, field ratio).
//! - [`scoring`]: the one pass over a fitted log that scores and draws it.
//! - [`series`]: decimated plot series; [`report`]: the JSON report.
//! - [`parallel`]: the passes' data parallelism (threads natively, one thread in wasm).
//! - [`trig`]: fast `sin_cos` and `atan2` for the passes, the same natively and in wasm.
//! - [`firmware`]: the model as ArduPilot / PX4 parameters, with what they cannot hold measured.
//! - [`pipeline`]: the operations the CLI and the page share.
//! - `bench` (feature `bench`): benchmarks that run alike natively and in wasm.

#![forbid(unsafe_code)]

pub mod attitude;
#[cfg(feature = "bench")]
pub mod bench;
pub mod compensate;
pub mod coordinates;
pub mod decompose;
pub mod ellipsoid;
pub mod error;
pub mod estimate;
pub mod firmware;
pub mod fit;
pub mod geodetic;
pub mod igrf;
pub mod inspect_igrf;
pub mod log;
pub mod metrics;
pub mod model;
pub mod parallel;
pub mod pipeline;
pub mod reference;
pub mod report;
pub mod rng;
pub mod sanity;
pub mod scoring;
pub mod series;
pub mod simulate;
pub mod simulate_survey;
pub mod survey;
pub mod trig;

/// The JavaScript boundary: the only module that knows wasm-bindgen.
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use error::{Error, ErrorKind, Parsed, Result, Warning, WarningKind};
