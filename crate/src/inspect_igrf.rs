//! The expected-field comparison of `magcomp inspect`: IGRF-14 at the log's first position and
//! time, and a note when the measured field's inclination is far from it.
//!
//! The readers ([`crate::log`]) only measure: [`crate::log::inspect()`] summarises the field the
//! magnetometer sees, rotated into NED by the attitude (median intensity, inclination,
//! declination). This module sits above both the readers and [`crate::igrf`] and adds what the
//! site should show. With a position and UTC it evaluates IGRF-14 at the first sample; with a
//! position but no date it falls back to the inclination of a centred dipole, `tan I = 2 tan φ`
//! (φ the latitude; good to some 10–20° away from the magnetic anomalies, enough to spot a
//! mounting rotation). A measured median inclination more than 20° away from the expected one
//! means the magnetometer's orientation or the attitude is wrong; the note says so, for the log
//! as calibrated onboard first when the reader undid a calibration.
//!
//! Called by [`crate::pipeline::inspect`] (the page and the CLI).

use crate::geodetic::Geodetic;
use crate::igrf;
use crate::log::inspection::{ExpectedField, Inspection};
use crate::log::units;

/// The inclination difference, degrees, beyond which the note is added: the sanity verdict's
/// fault bound ([`crate::sanity::INCLINATION_FAULT_DEG`]), one constant for every such check.
pub const INCLINATION_MISMATCH_DEG: f64 = crate::sanity::INCLINATION_FAULT_DEG;

/// Fill [`Inspection::igrf`] from the log's first position and UTC and add a note when the
/// measured inclination disagrees with the expected one.
pub fn compare(ins: &mut Inspection) {
    let Some(log) = &ins.log else { return };
    if let (Some(p), Some(u)) = (&log.first_position, log.utc_start_unix_s) {
        let position = Geodetic {
            lat_rad: p.lat_deg.to_radians(),
            lon_rad: p.lon_deg.to_radians(),
            height_m: p.height_m,
        };
        let year = igrf::decimal_year_from_unix_s(u);
        if let Ok(f) = igrf::igrf(&position, year) {
            ins.igrf = Some(ExpectedField {
                intensity_nt: f.value.f_nt,
                inclination_deg: f.value.inclination_rad.to_degrees(),
                declination_deg: f.value.declination_rad.to_degrees(),
                at: format!(
                    "{:.5}°, {:.5}°, {:.0} m, {}",
                    p.lat_deg,
                    p.lon_deg,
                    p.height_m,
                    units::format_iso8601(u)
                ),
            });
        }
    }
    let (expected, what) = match (&ins.igrf, &ins.position) {
        (Some(e), _) => (e.inclination_deg, "IGRF-14 gives".to_string()),
        (None, Some(p)) => (
            (2.0 * p.lat_deg.to_radians().tan()).atan().to_degrees(),
            format!("a dipole at latitude {:.2}° gives roughly", p.lat_deg),
        ),
        _ => return,
    };
    let summaries = [
        ("as calibrated onboard", ins.onboard_calibrated_log.as_ref()),
        ("as read for the fit", ins.log.as_ref()),
    ];
    for (label, summary) in summaries {
        let Some(summary) = summary else { continue };
        let measured = summary.median_inclination_deg;
        if measured.is_finite() && (measured - expected).abs() > INCLINATION_MISMATCH_DEG {
            let note = format!(
                "the measured field {label}, rotated into NED with the attitude, dips \
                 {measured:.1}°, but {what} {expected:.1}°: the magnetometer's orientation \
                 (mounting rotation) or the attitude is probably wrong; a fit would have to absorb \
                 a rotation of that size into A_sm and needs rich attitude changes to do so"
            );
            ins.notes.push(note);
            break;
        }
    }
}
