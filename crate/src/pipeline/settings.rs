//! The fit's settings as people type them (`FitSettings`: model, regressors, lag, reference
//! yaw, robust weights; degrees) and the request that carries them with the reading and
//! reference options (`FitRequest`), parsed here into the estimator's options (radians).

use super::simulate::check_positive;
use crate::error::{Error, Result};
use crate::estimate::{self, LagChoice, ModelChoice, RegressorChoice, YawChoice};
use crate::fit::FitOptions;
use crate::log::ReadOptions;
use crate::model::Rung;
use crate::reference::ReferenceSpec;
use serde::{Deserialize, Serialize};

/// Settings of the estimator, in the units people type.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitSettings {
    /// Attitude noise assumed when judging excitation, degrees (default 0.1).
    pub attitude_sigma_deg: Option<f64>,
    /// `auto` (default), `offsets`, `scale`, `symmetric` or `full`.
    pub model: Option<String>,
    /// Regressor names; absent or `["auto"]`: battery current and throttle when the log has
    /// them; `["none"]`: none.
    pub regressors: Option<Vec<String>>,
    /// `auto` (default) or a fixed lag in seconds (`0` turns it off).
    pub time_lag: Option<String>,
    /// `off` (default), `auto`, or a fixed rotation in degrees.
    pub reference_yaw: Option<String>,
    /// Robust weights (default true).
    pub robust: Option<bool>,
}

impl FitSettings {
    pub fn options(&self) -> Result<FitOptions> {
        let mut o = FitOptions::default();
        if let Some(s) = self.attitude_sigma_deg {
            o.attitude_sigma_rad = check_positive("attitude_sigma_deg", s)?.to_radians();
        }
        Ok(o)
    }

    /// The estimator's options.
    pub fn estimate_options(&self) -> Result<estimate::Options> {
        let mut o = estimate::Options {
            fit: self.options()?,
            ..estimate::Options::default()
        };
        o.model = match self.model.as_deref().map(str::trim) {
            None | Some("auto") | Some("") => ModelChoice::Auto,
            Some(name) => ModelChoice::Only(Rung::from_name(name).ok_or_else(|| {
                Error::invalid(format!(
                    "unknown model '{name}'; choose auto, offsets, scale, symmetric or full"
                ))
            })?),
        };
        o.regressors = match self.regressors.as_deref() {
            None => RegressorChoice::Auto,
            Some(list) if list.is_empty() || list == ["auto"] => RegressorChoice::Auto,
            Some(list) if list == ["none"] => RegressorChoice::None,
            Some(list) => {
                if list.iter().any(|n| n == "none" || n == "auto") {
                    return Err(Error::invalid(
                        "regressors: 'none' and 'auto' cannot be combined with names",
                    ));
                }
                RegressorChoice::Named(list.to_vec())
            }
        };
        o.lag = match self.time_lag.as_deref().map(str::trim) {
            None | Some("auto") | Some("") => LagChoice::Auto,
            Some(v) => LagChoice::Fixed(parse_number("time_lag", v, "auto or seconds")?),
        };
        o.yaw = match self.reference_yaw.as_deref().map(str::trim) {
            None | Some("off") | Some("") => YawChoice::Off,
            Some("auto") => YawChoice::Auto,
            Some(v) => YawChoice::Fixed(
                parse_number("reference_yaw", v, "off, auto or degrees")?.to_radians(),
            ),
        };
        o.robust = self.robust.unwrap_or(true);
        Ok(o)
    }
}

fn parse_number(what: &str, v: &str, choices: &str) -> Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| Error::invalid(format!("{what}: '{v}' is not {choices}")))
}

/// A request to read a file, resolve its reference and fit it.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default)]
pub struct FitRequest {
    pub read: ReadOptions,
    pub reference: ReferenceSpec,
    pub fit: FitSettings,
    /// Buckets of the min/max decimation of the plot series (default 1500).
    pub plot_buckets: Option<usize>,
    /// With several logs: each log's own span and ranges (on its own clock), by input; they
    /// replace `read.window_s` and `read.ranges_s` for that log. Empty: `read`'s for every log.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<InputSpans>,
}

/// The span and ranges of one input of a fit of several logs (see [`FitRequest::inputs`]).
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(default)]
pub struct InputSpans {
    pub window_s: Option<[f64; 2]>,
    pub ranges_s: Vec<crate::log::TimeRange>,
}

impl FitRequest {
    /// The request input `i` is read with: this one, with that input's span and ranges when
    /// [`FitRequest::inputs`] gives them.
    pub fn for_input(&self, i: usize) -> std::borrow::Cow<'_, FitRequest> {
        match self.inputs.get(i) {
            Some(spans) => {
                let mut req = self.clone();
                req.read.window_s = spans.window_s;
                req.read.ranges_s = spans.ranges_s.clone();
                req.inputs.clear();
                std::borrow::Cow::Owned(req)
            }
            None => std::borrow::Cow::Borrowed(self),
        }
    }
}
