//! The command-line pieces of the reference field: the `magcomp igrf` subcommand and the
//! reference flags that `magcomp fit` (and `apply`) flatten in.
//!
//! Degrees and comma-separated lists live only here; everything is converted into
//! [`magcomp::reference::ReferenceSpec`] or handed to [`magcomp::igrf::igrf_report`].

use magcomp::error::{Error, ErrorKind, Result};
use magcomp::igrf;
use magcomp::reference::{ReferenceChoice, ReferenceSpec};
use std::fmt::Write as _;
use std::io::Write as _;

/// `magcomp igrf`: the IGRF-14 field at one place and time.
#[derive(clap::Args, Debug, Clone)]
pub struct IgrfArgs {
    /// Geodetic latitude, degrees north (WGS84).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub lat: f64,
    /// Longitude, degrees east.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub lon: f64,
    /// Height above the WGS84 ellipsoid, metres (negative allowed).
    #[arg(
        long = "height-m",
        value_name = "M",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub height_m: f64,
    /// UTC time: 2026-05-01T12:00Z, 2026-05-01T12:00:00.5+02:00, 2026-05-01, or a decimal year
    /// such as 2026.33.
    #[arg(long, value_name = "T")]
    pub time: String,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Prints the field for `magcomp igrf` to stdout (warnings to stderr in the table form; inside
/// the object with `--json`).
pub fn run(args: &IgrfArgs) -> Result<()> {
    let report = igrf::igrf_report(args.lat, args.lon, args.height_m, &args.time)?;
    let text = if args.json {
        let mut s = serde_json::to_string_pretty(&report)
            .map_err(|e| Error::invalid(format!("cannot write JSON: {e}")))?;
        s.push('\n');
        s
    } else {
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        format_report(&report)
    };
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| Error::new(ErrorKind::Io, format!("cannot write to stdout: {e}")))
}

/// The table printed by `magcomp igrf`.
pub fn format_report(r: &igrf::IgrfReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} at {}° N, {}° E, {} m above the WGS84 ellipsoid, {} (decimal year {:.4})",
        r.model, r.lat_deg, r.lon_deg, r.height_m, r.utc, r.decimal_year
    );
    let _ = writeln!(s, "{:<26}{:>14}{:>22}", "", "field", "secular variation");
    let rows = [
        ("X north (NED)", r.ned_nt[0], r.sv_ned_nt_per_year[0]),
        ("Y east  (NED)", r.ned_nt[1], r.sv_ned_nt_per_year[1]),
        ("Z down  (NED)", r.ned_nt[2], r.sv_ned_nt_per_year[2]),
        ("E east  (ENU)", r.enu_nt[0], r.sv_enu_nt_per_year[0]),
        ("N north (ENU)", r.enu_nt[1], r.sv_enu_nt_per_year[1]),
        ("U up    (ENU)", r.enu_nt[2], r.sv_enu_nt_per_year[2]),
        ("F total intensity", r.f_nt, r.sv_f_nt_per_year),
        ("H horizontal intensity", r.h_nt, r.sv_h_nt_per_year),
    ];
    for (name, value, rate) in rows {
        let _ = writeln!(s, "{name:<26}{value:>11.1} nT{rate:>15.1} nT/yr");
    }
    let _ = writeln!(
        s,
        "{:<26}{:>11.4} °{:>15.2} arcmin/yr",
        "D declination (east)",
        r.declination_deg,
        r.sv_declination_deg_per_year * 60.0
    );
    let _ = writeln!(
        s,
        "{:<26}{:>11.4} °{:>15.2} arcmin/yr",
        "I inclination (down)",
        r.inclination_deg,
        r.sv_inclination_deg_per_year * 60.0
    );
    s
}

/// The reference-field flags of `magcomp fit`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ReferenceArgs {
    /// A constant reference field East,North,Up, nT (the paper's frame).
    #[arg(long, value_name = "E,N,U", allow_hyphen_values = true)]
    pub reference_enu: Option<String>,
    /// A constant reference field North,East,Down, nT.
    #[arg(long, value_name = "N,E,D", allow_hyphen_values = true)]
    pub reference_ned: Option<String>,
    /// Use the log's own per-sample reference columns.
    #[arg(long)]
    pub reference_columns: bool,
    /// IGRF-14 at one site: geodetic latitude and longitude in degrees, height above the WGS84
    /// ellipsoid in metres (needs --time).
    #[arg(long, value_name = "LAT,LON,HEIGHT_M", allow_hyphen_values = true)]
    pub site: Option<String>,
    /// The UTC time for --site: 2026-05-01T12:00Z, 2026-05-01, or a decimal year such as 2026.33.
    #[arg(long, value_name = "T")]
    pub time: Option<String>,
    /// IGRF-14 per sample from the log's position and UTC time.
    #[arg(long)]
    pub igrf_track: bool,
    /// A measured total field F, nT (proton or Overhauser magnetometer): keep the reference's
    /// direction, replace its magnitude.
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    pub total_field_nt: Option<f64>,
}

impl ReferenceArgs {
    /// The reference spec these flags describe; `auto` when none is given.
    pub fn to_spec(&self) -> Result<ReferenceSpec> {
        let mut given: Vec<&str> = Vec::new();
        if self.reference_enu.is_some() {
            given.push("--reference-enu");
        }
        if self.reference_ned.is_some() {
            given.push("--reference-ned");
        }
        if self.reference_columns {
            given.push("--reference-columns");
        }
        if self.site.is_some() {
            given.push("--site");
        }
        if self.igrf_track {
            given.push("--igrf-track");
        }
        if given.len() > 1 {
            return Err(Error::invalid(format!(
                "{} each choose a reference field; give only one of --reference-enu, \
                 --reference-ned, --reference-columns, --site (with --time) or --igrf-track",
                given.join(" and ")
            )));
        }
        if self.time.is_some() && self.site.is_none() {
            return Err(Error::invalid(if self.igrf_track {
                "--time goes with --site; --igrf-track takes each sample's time from the log, so \
                 leave --time out"
                    .to_string()
            } else {
                "--time needs --site LAT,LON,HEIGHT_M (the place where IGRF-14 is evaluated)"
                    .to_string()
            }));
        }
        if let Some(f) = self.total_field_nt {
            if !(f.is_finite() && f > 0.0) {
                return Err(Error::invalid(format!(
                    "--total-field-nt must be a positive number of nT, not {f}"
                )));
            }
        }
        let choice = if let Some(text) = &self.reference_enu {
            ReferenceChoice::ConstantEnu {
                enu_nt: numbers::<3>(text, "--reference-enu", "E,N,U in nT")?,
            }
        } else if let Some(text) = &self.reference_ned {
            ReferenceChoice::ConstantNed {
                ned_nt: numbers::<3>(text, "--reference-ned", "N,E,D in nT")?,
            }
        } else if self.reference_columns {
            ReferenceChoice::Columns
        } else if let Some(text) = &self.site {
            let [lat_deg, lon_deg, height_m] =
                numbers::<3>(text, "--site", "LAT,LON,HEIGHT_M in degrees and metres")?;
            let Some(time) = &self.time else {
                return Err(Error::invalid(
                    "--site needs --time T, the UTC date of the survey (for example \
                     --time 2026-05-01T12:00Z or --time 2026.33): the field drifts by up to \
                     about 100 nT per year",
                ));
            };
            // Check now, so a typo is reported before the log is read.
            igrf::geodetic_from_deg(lat_deg, lon_deg, height_m)
                .map_err(|e| Error::invalid(format!("--site {text}: {}", e.message)))?;
            igrf::parse_utc(time).map_err(|e| Error::invalid(format!("--time: {}", e.message)))?;
            ReferenceChoice::IgrfSite {
                lat_deg,
                lon_deg,
                height_m,
                time: time.clone(),
            }
        } else if self.igrf_track {
            ReferenceChoice::IgrfTrack
        } else {
            ReferenceChoice::Auto
        };
        Ok(ReferenceSpec {
            choice,
            total_field_nt: self.total_field_nt,
        })
    }
}

/// Exactly `N` comma-separated finite numbers.
fn numbers<const N: usize>(text: &str, flag: &str, what: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let fail = |why: String| Error::invalid(format!("{flag} {text}: {why}; write {what}"));
    if parts.len() != N {
        return Err(fail(format!(
            "expected {N} comma-separated numbers, found {}",
            parts.len()
        )));
    }
    let mut out = [0.0; N];
    for (slot, part) in out.iter_mut().zip(&parts) {
        *slot = part
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| fail(format!("'{part}' is not a finite number")))?;
    }
    Ok(out)
}
