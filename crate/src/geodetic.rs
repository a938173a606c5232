//! A geodetic WGS84 position: the one type the readers produce and the IGRF synthesis consumes.
//!
//! Latitude and longitude are geodetic (normal to the WGS84 ellipsoid), in radians, latitude
//! positive north, longitude positive east; the height is above the ellipsoid, in metres (see the
//! crate docs for the units inside). It lives at the top of the crate, below both [`crate::log`]
//! (which re-exports it as `log::Geodetic`) and [`crate::igrf`], so that neither depends on the
//! other. Range checks belong to its users: `igrf::check_position` refuses what IGRF cannot
//! evaluate.
//!
//! Reference: NIMA TR8350.2, *Department of Defense World Geodetic System 1984*.

/// A geodetic WGS84 position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geodetic {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Height above the WGS84 ellipsoid.
    pub height_m: f64,
}
