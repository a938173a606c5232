//! The IGRF-14 request: the field at one place and time, in the units people read.

use crate::error::Result;
use serde::{Deserialize, Serialize};

/// A request for the IGRF-14 field at one place and time.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IgrfRequest {
    pub lat_deg: f64,
    pub lon_deg: f64,
    #[serde(default)]
    pub height_m: f64,
    /// ISO 8601 UTC or a decimal year.
    pub time: String,
}

/// Evaluates IGRF-14 at one place and time, in the units people read (the CLI's `igrf --json`).
pub fn igrf(req: &IgrfRequest) -> Result<crate::igrf::IgrfReport> {
    crate::igrf::igrf_report(req.lat_deg, req.lon_deg, req.height_m, &req.time)
}
