//! GPS fixes of a DataFlash log in any historical layout (see [`super::legacy`] for the
//! layouts): boot time, geodetic position and the offset from the boot clock to UTC.
//!
//! A fix is used when `Status` ≥ 3 (3D fix or better; absent status accepts every fix with a
//! non-zero latitude), its boot time is finite and in time order with the others
//! ([`align::increasing_subsequence`]), and its latitude and longitude are in range. UTC: `gps_to_unix_s(week, ms_of_week)` removes the leap
//! seconds (GPS − UTC) of the date; the offset to the boot clock is the median over the fixes
//! whose week is plausible (> 1000, i.e. after 1999), so a single late or early fix does not
//! move it.

use super::{Collected, Series};
use crate::log::assemble::Track;
use crate::log::{align, units};

/// The usable fixes of one GPS stream.
#[derive(Debug, Clone, Default)]
pub struct Fixes {
    /// Time, latitude, longitude and height above mean sea level (ArduPilot logs no
    /// ellipsoid height in `GPS`).
    pub track: Track,
    /// UTC (Unix seconds) minus boot time, per fix that carries a GPS week and time of week.
    pub utc_minus_boot_s: Vec<f64>,
    /// Which fields gave the time of week and the week, e.g. `GPS.GMS/GWk`.
    pub utc_fields: Option<String>,
    /// Whether the boot time came from the old layout's `T` field.
    pub boot_time_from_t: bool,
}

impl Fixes {
    /// The median offset from boot time to UTC, when any fix has it.
    pub fn utc_offset_s(&self) -> Option<f64> {
        (!self.utc_minus_boot_s.is_empty()).then(|| units::median(&self.utc_minus_boot_s))
    }
}

fn from_series(name: &str, g: &Series) -> Option<Fixes> {
    let (lat, lng, alt) = (g.col("Lat")?, g.col("Lng")?, g.col("Alt")?);
    let st = g.col("Status");
    let tow_week = super::legacy::gps_time_labels(&g.labels)
        .and_then(|(ms, wk)| Some((g.col(ms)?, g.col(wk)?, format!("{name}.{ms}/{wk}"))));
    let d = std::f64::consts::PI / 180.0;
    let mut f = Fixes {
        boot_time_from_t: g.labels.first().map(|l| l != "TimeUS" && l != "TimeMS") == Some(true)
            && g.col("T").is_some(),
        ..Fixes::default()
    };
    for i in 0..g.t_s.len() {
        let ok = st.map(|s| s[i] >= 3.0).unwrap_or(true)
            && lat[i] != 0.0
            && lat[i].abs() <= 90.0
            && lng[i].abs() <= 360.0
            && alt[i].is_finite()
            && g.t_s[i].is_finite();
        if !ok {
            continue;
        }
        f.track.t_s.push(g.t_s[i]);
        f.track.lat_rad.push(lat[i] * d);
        f.track.lon_rad.push(lng[i] * d);
        f.track.height_m.push(alt[i]);
        if let Some((ms, wk, _)) = &tow_week {
            if wk[i] > 1000.0 && ms[i].is_finite() && (0.0..604_800_000.0).contains(&ms[i]) {
                f.utc_minus_boot_s
                    .push(units::gps_to_unix_s(wk[i], ms[i]) - g.t_s[i]);
            }
        }
    }
    // Fixes out of time order have damaged time stamps (the UTC offsets are a median).
    let tr = &mut f.track;
    let (keep, _) = align::keep_time_ordered(&mut tr.t_s);
    tr.lat_rad = align::pick(&tr.lat_rad, &keep);
    tr.lon_rad = align::pick(&tr.lon_rad, &keep);
    tr.height_m = align::pick(&tr.height_m, &keep);
    if !f.utc_minus_boot_s.is_empty() {
        f.utc_fields = tow_week.map(|(_, _, s)| s);
    }
    (!f.track.t_s.is_empty()).then_some(f)
}

/// The fixes of the first GPS (`GPS` instance 0), else of `GPS2`.
pub(super) fn fixes(c: &Collected) -> Option<Fixes> {
    ["GPS", "GPS2"].iter().find_map(|name| {
        c.series
            .get(&(name.to_string(), 0))
            .and_then(|g| from_series(name, g))
    })
}
