//! The International Geomagnetic Reference Field, 14th generation (IGRF-14), evaluated in f64.
//!
//! IGRF-14 describes the main (core) field as the gradient of a scalar potential of internal
//! origin, expanded in Schmidt semi-normalised spherical harmonics to degree 13:
//!
//! ```text
//! V(r, θ, φ, t) = a Σ_{n=1}^{13} (a/r)^{n+1} Σ_{m=0}^{n} (g_n^m(t) cos mφ + h_n^m(t) sin mφ) P_n^m(cos θ)
//! B = −∇V:   X = (1/r) ∂V/∂θ,   Y = −(1/(r sin θ)) ∂V/∂φ,   Z = ∂V/∂r
//! ```
//!
//! with `a = 6371.2 km`, `r, θ, φ` the geocentric radius, colatitude and east longitude, and
//! `X, Y, Z` the components north, east and toward the centre. The coefficients are interpolated
//! linearly between the five-yearly epochs 1900.0…2025.0 and follow the published secular
//! variation from 2025.0 ([`coefficients`]).
//!
//! ## What this module computes
//!
//! - A GPS position is geodetic (WGS84 latitude `φ_d` and height `h` above the ellipsoid). It is
//!   converted to geocentric `(r, θ)` through Earth-centred Cartesian coordinates with the WGS84
//!   ellipsoid (`a_e = 6378137 m`, `f = 1/298.257223563`):
//!   `ρ = (N + h) cos φ_d`, `z = (N (1 − e²) + h) sin φ_d`, `N = a_e / √(1 − e² sin² φ_d)`,
//!   `r = √(ρ² + z²)`, `cos θ = z / r`, `sin θ = ρ / r`.
//! - The gradient is summed with the associated Legendre functions written as
//!   `P_n^m(θ) = sin^m θ · R_n^m(cos θ)`, a polynomial `R` times a power of `sin θ`. The `1/sin θ`
//!   of the east component then cancels exactly, so the geographic poles give finite values
//!   (the IGRF Fortran program has to special-case them).
//! - The geocentric vector is rotated back to geodetic axes by `ψ = φ_d − φ_c`:
//!   `X_d = X cos ψ + Z sin ψ`, `Z_d = Z cos ψ − X sin ψ` (`Y` is unchanged). Skipping this
//!   rotation costs up to 144 nT; using geodetic latitude as geocentric costs up to ~300 nT.
//! - Secular variation (SV) is the time derivative, from the same sums with the coefficient rates.
//!   `F`, `H`, declination `D`, inclination `I` and their rates follow from `X, Y, Z`:
//!   `H = √(X² + Y²)`, `F = √(H² + Z²)`, `D = atan2(Y, X)`, `I = atan2(Z, H)`,
//!   `Ḣ = (XẊ + YẎ)/H`, `Ḟ = (XẊ + YẎ + ZŻ)/F`, `Ḋ = (XẎ − YẊ)/H²`, `İ = (HŻ − ZḢ)/F²`.
//!
//! ## Conventions
//!
//! The field is returned in the local geodetic **NED** frame (north, east, down), which is what
//! the IGRF programs print as X, Y, Z. ENU, the paper's frame, is `[E, N, −D]`
//! ([`IgrfField::b_enu_nt`], [`crate::attitude::enu_from_ned`]). Angles are radians, heights
//! metres, time a decimal year ([`time`]). Validity: 1900.0–2030.0 as published; 2030.0–2035.0 is
//! extrapolated along the 2025–2030 secular variation with a [`Warning`]; other dates are an
//! [`ErrorKind::OutOfRange`] error quoting the date. At `H = 0` (a magnetic pole) `D` and `Ḋ` are
//! undefined and come out as whatever `atan2`/division give there.
//!
//! Accuracy: the test suite compares with every vector of the official `igrf14syn` test files
//! (geodetic and geocentric input) and agrees to about 0.01 nT. Speed: a track evaluator
//! ([`b_ned_track`]) reuses one coefficient [`coefficients::Segment`] for all dates of a
//! five-year interval (exact, because the coefficients are linear in time there) and optionally
//! interpolates between nearby samples with an error bound (see [`track`]).
//!
//! ## References
//!
//! - Alken, P., et al. (IAGA Division V, Working Group V-MOD): *International Geomagnetic
//!   Reference Field: the fourteenth generation* (IGRF-14), coefficients released December 2024,
//!   description 2025. The embedded table is the official `igrf14coeffs.txt`.
//! - The IAGA reference program `igrf14syn` (Fortran), whose geodetic conversion and output
//!   conventions this module follows.
//! - NIMA TR8350.2, *Department of Defense World Geodetic System 1984* (the WGS84 ellipsoid).
//! - Winch, D. E., Ivers, D. J., Turner, J. P. R. & Stening, R. J. (2005), *Geomagnetism and
//!   Schmidt quasi-normalization*, Geophys. J. Int. 160, 487–504 (the normalisation).

pub mod coefficients;
pub mod time;
pub mod track;

pub use time::{decimal_year_from_unix_s, format_utc, parse_utc, unix_s_from_decimal_year};
pub use track::{b_ned_track, b_ned_track_with, TrackOptions};

use crate::error::{Error, ErrorKind, Parsed, Result, Warning};
use crate::geodetic::Geodetic;
use coefficients::{index, Segment, NCOEF, NMAX};
use nalgebra::Vector3;

/// The model's name as recorded in reports.
pub const MODEL_NAME: &str = "IGRF-14";

/// The reference radius `a` of the expansion, metres.
pub const REFERENCE_RADIUS_M: f64 = 6_371_200.0;

/// WGS84 semi-major axis, metres.
pub const WGS84_A_M: f64 = 6_378_137.0;

/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// WGS84 first eccentricity squared, `e² = f (2 − f)`.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);

/// First date of the model (decimal year).
pub const FIRST_YEAR: f64 = 1900.0;

/// Last date of the published model (decimal year).
pub const LAST_PUBLISHED_YEAR: f64 = 2030.0;

/// Last date the model is extrapolated to, with a warning (decimal year).
pub const LAST_EXTRAPOLATED_YEAR: f64 = 2035.0;

/// The lowest height accepted, metres above the ellipsoid: a guard against nonsense input, not a
/// physical limit of the model (which describes the field on and above the surface).
pub const MIN_HEIGHT_M: f64 = -1_000_000.0;

/// The dates the model covers, for messages.
pub const VALIDITY: &str = "1900.0–2035.0 (IGRF-14 is published for 1900.0–2030.0 and \
    extrapolated to 2035.0 with a warning)";

/// The field and its secular variation at one place and time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IgrfField {
    /// Field, North-East-Down, nT.
    pub b_ned_nt: Vector3<f64>,
    /// Secular variation (time derivative) of the field, NED, nT per year.
    pub sv_ned_nt_per_year: Vector3<f64>,
    /// Total intensity `F`, nT.
    pub f_nt: f64,
    /// Horizontal intensity `H`, nT.
    pub h_nt: f64,
    /// Declination `D`, east of north, radians.
    pub declination_rad: f64,
    /// Inclination `I`, positive down, radians.
    pub inclination_rad: f64,
    /// Rate of `F`, nT per year.
    pub sv_f_nt_per_year: f64,
    /// Rate of `H`, nT per year.
    pub sv_h_nt_per_year: f64,
    /// Rate of `D`, radians per year.
    pub sv_declination_rad_per_year: f64,
    /// Rate of `I`, radians per year.
    pub sv_inclination_rad_per_year: f64,
}

impl IgrfField {
    /// Builds the derived quantities from a field vector and its rate (both in one frame).
    pub fn from_vectors(b_ned_nt: Vector3<f64>, sv_ned_nt_per_year: Vector3<f64>) -> IgrfField {
        let (x, y, z) = (b_ned_nt.x, b_ned_nt.y, b_ned_nt.z);
        let (dx, dy, dz) = (
            sv_ned_nt_per_year.x,
            sv_ned_nt_per_year.y,
            sv_ned_nt_per_year.z,
        );
        let h = x.hypot(y);
        let f = h.hypot(z);
        let dh = (x * dx + y * dy) / h;
        IgrfField {
            b_ned_nt,
            sv_ned_nt_per_year,
            f_nt: f,
            h_nt: h,
            declination_rad: y.atan2(x),
            inclination_rad: z.atan2(h),
            sv_f_nt_per_year: (x * dx + y * dy + z * dz) / f,
            sv_h_nt_per_year: dh,
            sv_declination_rad_per_year: (x * dy - y * dx) / (h * h),
            sv_inclination_rad_per_year: (h * dz - z * dh) / (f * f),
        }
    }

    /// The field in East-North-Up, nT: `[E, N, −D]`.
    pub fn b_enu_nt(&self) -> Vector3<f64> {
        crate::attitude::enu_from_ned(&self.b_ned_nt)
    }

    /// The secular variation in East-North-Up, nT per year.
    pub fn sv_enu_nt_per_year(&self) -> Vector3<f64> {
        crate::attitude::enu_from_ned(&self.sv_ned_nt_per_year)
    }
}

/// Checks a decimal year against the model's range: an error outside 1900.0–2035.0 that quotes
/// the date, one warning between 2030.0 and 2035.0, nothing inside the published range.
pub fn check_date(decimal_year: f64) -> Result<Vec<Warning>> {
    if !decimal_year.is_finite() {
        return Err(Error::new(
            ErrorKind::OutOfRange,
            format!(
                "the date {decimal_year} is not a finite decimal year; IGRF-14 covers {VALIDITY}"
            ),
        ));
    }
    if !(FIRST_YEAR..=LAST_EXTRAPOLATED_YEAR).contains(&decimal_year) {
        return Err(Error::new(
            ErrorKind::OutOfRange,
            format!(
                "the date {} (decimal year {decimal_year:.3}) is outside IGRF-14's range \
                 {VALIDITY}; check the time (a GPS receiver without a fix often logs 1970 or \
                 1980), or give the reference field as a constant vector instead",
                format_utc(unix_s_from_decimal_year(decimal_year))
            ),
        ));
    }
    if decimal_year > LAST_PUBLISHED_YEAR {
        return Ok(vec![Warning::caution(
            "igrf_extrapolated",
            format!(
            "the date {} (decimal year {decimal_year:.3}) is after 2030.0, the end of IGRF-14's \
             published range; the field is extrapolated along the 2025–2030 secular variation \
             and its error grows by roughly 20 nT per year beyond 2030",
            format_utc(unix_s_from_decimal_year(decimal_year))
        ),
        )
        .with("decimal_year", decimal_year)]);
    }
    Ok(Vec::new())
}

/// Checks a geodetic position (radians, metres): an error naming the bad value.
pub fn check_position(position: &Geodetic) -> Result<()> {
    let Geodetic {
        lat_rad,
        lon_rad,
        height_m,
    } = *position;
    if !lat_rad.is_finite() || lat_rad.abs() > std::f64::consts::FRAC_PI_2 * (1.0 + 1e-12) {
        return Err(Error::invalid(format!(
            "the latitude must be between −90° and 90°, not {}°",
            lat_rad.to_degrees()
        )));
    }
    if !lon_rad.is_finite() {
        return Err(Error::invalid(format!(
            "the longitude must be a finite angle, not {}°",
            lon_rad.to_degrees()
        )));
    }
    if !height_m.is_finite() || height_m < MIN_HEIGHT_M {
        return Err(Error::invalid(format!(
            "the height must be a finite number of metres above the WGS84 ellipsoid and above \
             {MIN_HEIGHT_M} m, not {height_m} m"
        )));
    }
    Ok(())
}

/// A geodetic position from degrees and metres, the form users type, checked.
pub fn geodetic_from_deg(lat_deg: f64, lon_deg: f64, height_m: f64) -> Result<Geodetic> {
    if !lat_deg.is_finite() || lat_deg.abs() > 90.0 {
        return Err(Error::invalid(format!(
            "the latitude must be between −90 and 90 degrees, not {lat_deg}"
        )));
    }
    let position = Geodetic {
        lat_rad: lat_deg.to_radians(),
        lon_rad: lon_deg.to_radians(),
        height_m,
    };
    check_position(&position)?;
    Ok(position)
}

/// The IGRF-14 field at a geodetic WGS84 position and a decimal year, with its secular variation.
///
/// Warns between 2030.0 and 2035.0 (extrapolation); fails outside 1900.0–2035.0 and for a
/// position that is not finite, quoting the value.
pub fn igrf(position: &Geodetic, decimal_year: f64) -> Result<Parsed<IgrfField>> {
    check_position(position)?;
    let epoch = IgrfEpoch::new(decimal_year)?;
    Ok(Parsed {
        value: epoch.value.field(position, decimal_year),
        warnings: epoch.warnings,
    })
}

/// The IGRF-14 field at a geocentric position: radius (metres), geocentric colatitude and east
/// longitude (radians). The vector is in the geocentric spherical frame (`X` along −θ̂, north;
/// `Y` along φ̂, east; `Z` along −r̂, toward the centre), as `igrf14syn` prints for geocentric
/// input; it is stored in the `b_ned_nt` field of the result.
pub fn igrf_geocentric(
    radius_m: f64,
    colat_rad: f64,
    lon_rad: f64,
    decimal_year: f64,
) -> Result<Parsed<IgrfField>> {
    if !(radius_m.is_finite() && radius_m > WGS84_A_M + MIN_HEIGHT_M) {
        return Err(Error::invalid(format!(
            "the geocentric radius must be above {} m, not {radius_m} m",
            WGS84_A_M + MIN_HEIGHT_M
        )));
    }
    if !(colat_rad.is_finite() && (0.0..=std::f64::consts::PI).contains(&colat_rad)) {
        return Err(Error::invalid(format!(
            "the colatitude must be between 0° and 180°, not {}°",
            colat_rad.to_degrees()
        )));
    }
    if !lon_rad.is_finite() {
        return Err(Error::invalid(format!(
            "the longitude must be a finite angle, not {}°",
            lon_rad.to_degrees()
        )));
    }
    let epoch = IgrfEpoch::new(decimal_year)?;
    let (sin_lon, cos_lon) = lon_rad.sin_cos();
    let (b, sv) = epoch.value.synthesize::<true>(
        decimal_year,
        REFERENCE_RADIUS_M / radius_m,
        colat_rad.cos(),
        colat_rad.sin(),
        cos_lon,
        sin_lon,
    );
    Ok(Parsed {
        value: IgrfField::from_vectors(b, sv),
        warnings: epoch.warnings,
    })
}

/// The geocentric quantities of a geodetic position that the synthesis needs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Geocentric {
    /// `a / r` with `a` the reference radius.
    pub ratio: f64,
    /// Cosine and sine of the geocentric colatitude.
    pub cos_colat: f64,
    pub sin_colat: f64,
    /// Cosine and sine of the longitude.
    pub cos_lon: f64,
    pub sin_lon: f64,
    /// Cosine and sine of `ψ = φ_geodetic − φ_geocentric`.
    pub cos_psi: f64,
    pub sin_psi: f64,
}

/// Earth-centred Cartesian coordinates (metres) and the sines and cosines of a geodetic position.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ecef {
    pub xyz_m: [f64; 3],
    pub sin_lat: f64,
    pub cos_lat: f64,
    pub sin_lon: f64,
    pub cos_lon: f64,
}

impl Ecef {
    #[inline]
    pub fn new(position: &Geodetic) -> Ecef {
        let (sin_lat, cos_lat) = position.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = position.lon_rad.sin_cos();
        let n = WGS84_A_M / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt();
        let rho = (n + position.height_m) * cos_lat;
        let z = (n * (1.0 - WGS84_E2) + position.height_m) * sin_lat;
        Ecef {
            xyz_m: [rho * cos_lon, rho * sin_lon, z],
            sin_lat,
            cos_lat,
            sin_lon,
            cos_lon,
        }
    }

    /// The geocentric spherical coordinates of this point.
    #[inline]
    pub fn geocentric(&self) -> Geocentric {
        let [x, y, z] = self.xyz_m;
        // Plain square roots: the coordinates are metres near the Earth, far from overflow.
        let rho2 = x * x + y * y;
        let rho = rho2.sqrt();
        let r = (rho2 + z * z).sqrt();
        let cos_colat = z / r;
        let sin_colat = rho / r;
        Geocentric {
            ratio: REFERENCE_RADIUS_M / r,
            cos_colat,
            sin_colat,
            cos_lon: self.cos_lon,
            sin_lon: self.sin_lon,
            // cos ψ = cos φ_d cos φ_c + sin φ_d sin φ_c, sin ψ = sin φ_d cos φ_c − cos φ_d sin φ_c,
            // with cos φ_c = sin θ and sin φ_c = cos θ.
            cos_psi: self.cos_lat * sin_colat + self.sin_lat * cos_colat,
            sin_psi: self.sin_lat * sin_colat - self.cos_lat * cos_colat,
        }
    }

    /// A NED vector at this point, written in ECEF axes.
    #[inline]
    pub fn ecef_from_ned(&self, v: &Vector3<f64>) -> [f64; 3] {
        let (sl, cl, so, co) = (self.sin_lat, self.cos_lat, self.sin_lon, self.cos_lon);
        // Columns: north = (−sl co, −sl so, cl), east = (−so, co, 0), down = (−cl co, −cl so, −sl).
        [
            -sl * co * v.x - so * v.y - cl * co * v.z,
            -sl * so * v.x + co * v.y - cl * so * v.z,
            cl * v.x - sl * v.z,
        ]
    }

    /// An ECEF vector written in this point's NED axes.
    #[inline]
    pub fn ned_from_ecef(&self, v: &[f64; 3]) -> Vector3<f64> {
        let (sl, cl, so, co) = (self.sin_lat, self.cos_lat, self.sin_lon, self.cos_lon);
        Vector3::new(
            -sl * co * v[0] - sl * so * v[1] + cl * v[2],
            -so * v[0] + co * v[1],
            -cl * co * v[0] - cl * so * v[1] - sl * v[2],
        )
    }
}

/// The model prepared for one five-year piece of its time dependence: coefficients, their rates
/// and the Legendre recursion constants. Exact for every date in [`IgrfEpoch::years`]; a date
/// outside continues that piece's straight line (make a new epoch there).
#[derive(Clone)]
pub struct IgrfEpoch {
    segment: Segment,
    recursion: &'static Recursion,
}

/// The constants of the Legendre recursion, computed once.
struct Recursion {
    /// `(2n − 1) / √(n² − m²)` per slot.
    a: [f64; NCOEF],
    /// `√((n − 1)² − m²) / √(n² − m²)` per slot.
    b: [f64; NCOEF],
    /// `R_m^m`, the sectoral polynomials (constants): `P_m^m = R_m^m sin^m θ`.
    sectoral: [f64; NMAX + 1],
}

fn recursion() -> &'static Recursion {
    static RECURSION: std::sync::OnceLock<Recursion> = std::sync::OnceLock::new();
    RECURSION.get_or_init(|| {
        let mut a = [0.0; NCOEF];
        let mut b = [0.0; NCOEF];
        for n in 1..=NMAX {
            for m in 0..n {
                let (nf, mf) = (n as f64, m as f64);
                let d = (nf * nf - mf * mf).sqrt();
                a[index(n, m)] = (2.0 * nf - 1.0) / d;
                b[index(n, m)] = ((nf - 1.0) * (nf - 1.0) - mf * mf).max(0.0).sqrt() / d;
            }
        }
        let mut sectoral = [1.0; NMAX + 1];
        for m in 2..=NMAX {
            let mf = m as f64;
            sectoral[m] = sectoral[m - 1] * ((2.0 * mf - 1.0) / (2.0 * mf)).sqrt();
        }
        Recursion { a, b, sectoral }
    })
}

impl std::fmt::Debug for IgrfEpoch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IgrfEpoch")
            .field("years", &self.years())
            .finish_non_exhaustive()
    }
}

impl IgrfEpoch {
    /// Prepares the piece of the model that holds `decimal_year` (checked as in [`check_date`]).
    pub fn new(decimal_year: f64) -> Result<Parsed<IgrfEpoch>> {
        let warnings = check_date(decimal_year)?;
        Ok(Parsed {
            value: IgrfEpoch {
                segment: Segment::containing(decimal_year, LAST_EXTRAPOLATED_YEAR),
                recursion: recursion(),
            },
            warnings,
        })
    }

    /// The dates this epoch is exact for: `[start, end)`, or `[2025.0, 2035.0]` for the last.
    pub fn years(&self) -> (f64, f64) {
        (self.segment.start_year, self.segment.end_year)
    }

    /// True when this epoch is exact at `decimal_year`.
    pub fn contains(&self, decimal_year: f64) -> bool {
        self.segment.contains(decimal_year)
    }

    /// The field with secular variation at a geodetic position (unchecked: the caller has
    /// validated the position).
    pub fn field(&self, position: &Geodetic, decimal_year: f64) -> IgrfField {
        let geo = Ecef::new(position).geocentric();
        let (b, sv) = self.synthesize::<true>(
            decimal_year,
            geo.ratio,
            geo.cos_colat,
            geo.sin_colat,
            geo.cos_lon,
            geo.sin_lon,
        );
        IgrfField::from_vectors(geo.rotate(&b), geo.rotate(&sv))
    }

    /// The field alone (no secular variation), NED, nT: the fast path.
    #[inline]
    pub fn b_ned_nt(&self, position: &Geodetic, decimal_year: f64) -> Vector3<f64> {
        self.b_ned_at(&Ecef::new(position).geocentric(), decimal_year)
    }

    #[inline]
    pub(crate) fn b_ned_at(&self, geo: &Geocentric, decimal_year: f64) -> Vector3<f64> {
        let (b, _) = self.synthesize::<false>(
            decimal_year,
            geo.ratio,
            geo.cos_colat,
            geo.sin_colat,
            geo.cos_lon,
            geo.sin_lon,
        );
        geo.rotate(&b)
    }

    /// The spherical-harmonic synthesis in the geocentric frame: `(X, Y, Z)` and, when `SV`, their
    /// rates. `ratio = a / r`; `c, s` the cosine and sine of the geocentric colatitude; `cl, sl` of
    /// the longitude.
    ///
    /// With `P_n^m = s^m R_n^m(c)`: `dP/dθ = s^(m−1) (m c R − s² R')` (for `m = 0`: `−s R'`) and
    /// `P/s = s^(m−1) R`, so no division by `s` occurs. `R` follows the Schmidt recursion in `n`
    /// at fixed `m`: `R_n = a_nm c R_{n−1} − b_nm R_{n−2}`, `R'_n = a_nm (R_{n−1} + c R'_{n−1}) −
    /// b_nm R'_{n−2}`, starting from the constant `R_m^m`.
    ///
    /// The loops run over `n` outside and `m` inside, so the inner iterations are independent of
    /// each other (no serial dependency through the recursion) and the compiler can vectorise
    /// them; the sums are kept per order `m` and multiplied by `cos mφ`, `sin mφ` and the powers
    /// of `s` once at the end.
    #[inline]
    #[allow(clippy::needless_range_loop)] // The indices are the degrees and orders of the maths.
    pub(crate) fn synthesize<const SV: bool>(
        &self,
        decimal_year: f64,
        ratio: f64,
        c: f64,
        s: f64,
        cl: f64,
        sl: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        const M: usize = NMAX + 1;
        let seg = &self.segment;
        let rec = self.recursion;
        let dt = decimal_year - seg.start_year;
        // The coefficients at this date.
        let mut g = [0.0; NCOEF];
        let mut h = [0.0; NCOEF];
        for i in 0..NCOEF {
            g[i] = seg.g0[i] + dt * seg.g_rate[i];
            h[i] = seg.h0[i] + dt * seg.h_rate[i];
        }
        // The polynomials R_n^m(c) and their derivatives in c, all degrees and orders.
        let mut r = [0.0; NCOEF];
        let mut dr = [0.0; NCOEF];
        r[0] = 1.0;
        for n in 1..=NMAX {
            let base = index(n, 0);
            let prev = index(n - 1, 0);
            // For n = 1 the slot of R_{n−2} is unused (b = 0); slot 0 is any finite value.
            let prev2 = if n >= 2 { index(n - 2, 0) } else { 0 };
            for m in 0..n {
                let i = base + m;
                let (a, b) = (rec.a[i], rec.b[i]);
                let (r1, dr1) = (r[prev + m], dr[prev + m]);
                // When m = n − 1 there is no R_{n−2}^m; b is zero and the slot read is finite.
                let (r2, dr2) = (r[prev2 + m], dr[prev2 + m]);
                r[i] = a * c * r1 - b * r2;
                dr[i] = a * (r1 + c * dr1) - b * dr2;
            }
            r[base + n] = rec.sectoral[n];
            dr[base + n] = 0.0;
        }
        // (a/r)^(n+2).
        let mut radial = [0.0; M];
        let mut p = ratio * ratio;
        for slot in radial.iter_mut() {
            *slot = p;
            p *= ratio;
        }
        let s2 = s * s;
        let mut mc = [0.0; M];
        for (m, slot) in mc.iter_mut().enumerate() {
            *slot = m as f64 * c;
        }
        // Sums per order m: X parts with g and h, Y parts, Z parts; then the same with the rates.
        let mut sums = [[0.0; M]; 6];
        let mut rates = [[0.0; M]; 6];
        for n in 1..=NMAX {
            let base = index(n, 0);
            let w = radial[n];
            let w1 = w * (n as f64 + 1.0);
            // Order 0: the X factor is −R' (times s at the end) and there is no h.
            let wx = -w * dr[base];
            let wy = w * r[base];
            let wz = w1 * r[base];
            sums[0][0] += wx * g[base];
            sums[2][0] += wy * g[base];
            sums[4][0] += wz * g[base];
            if SV {
                let gr = seg.g_rate[base];
                rates[0][0] += wx * gr;
                rates[2][0] += wy * gr;
                rates[4][0] += wz * gr;
            }
            // Orders 1..=n: the X factor is m c R − s² R'.
            for m in 1..=n {
                let i = base + m;
                let wx = w * (mc[m] * r[i] - s2 * dr[i]);
                let wy = w * r[i];
                let wz = w1 * r[i];
                sums[0][m] += wx * g[i];
                sums[1][m] += wx * h[i];
                sums[2][m] += wy * g[i];
                sums[3][m] += wy * h[i];
                sums[4][m] += wz * g[i];
                sums[5][m] += wz * h[i];
                if SV {
                    let (gr, hr) = (seg.g_rate[i], seg.h_rate[i]);
                    rates[0][m] += wx * gr;
                    rates[1][m] += wx * hr;
                    rates[2][m] += wy * gr;
                    rates[3][m] += wy * hr;
                    rates[4][m] += wz * gr;
                    rates[5][m] += wz * hr;
                }
            }
        }
        let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
        let (mut dx, mut dy, mut dz) = (0.0, 0.0, 0.0);
        let (mut cos_m, mut sin_m) = (1.0, 0.0);
        // s^(m−1) for m ≥ 1.
        let mut s_pow = 1.0;
        for m in 0..=NMAX {
            if m >= 1 {
                let next_cos = cos_m * cl - sin_m * sl;
                sin_m = sin_m * cl + cos_m * sl;
                cos_m = next_cos;
            }
            if m >= 2 {
                s_pow *= s;
            }
            let fx = if m == 0 { s } else { s_pow };
            let fy = m as f64 * s_pow;
            let fz = if m == 0 { 1.0 } else { s_pow * s };
            x += fx * (sums[0][m] * cos_m + sums[1][m] * sin_m);
            y += fy * (sums[2][m] * sin_m - sums[3][m] * cos_m);
            z -= fz * (sums[4][m] * cos_m + sums[5][m] * sin_m);
            if SV {
                dx += fx * (rates[0][m] * cos_m + rates[1][m] * sin_m);
                dy += fy * (rates[2][m] * sin_m - rates[3][m] * cos_m);
                dz -= fz * (rates[4][m] * cos_m + rates[5][m] * sin_m);
            }
        }
        (Vector3::new(x, y, z), Vector3::new(dx, dy, dz))
    }
}

impl Geocentric {
    /// Rotates a geocentric `(X, Y, Z)` into geodetic NED.
    #[inline]
    pub fn rotate(&self, v: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(
            v.x * self.cos_psi + v.z * self.sin_psi,
            v.y,
            v.z * self.cos_psi - v.x * self.sin_psi,
        )
    }
}

/// The field at a site and time in the user's units, for the command line and the page.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IgrfReport {
    pub model: String,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Height above the WGS84 ellipsoid.
    pub height_m: f64,
    /// The time as given.
    pub time: String,
    /// The time as ISO 8601 UTC.
    pub utc: String,
    pub decimal_year: f64,
    /// North, East, Down, nT.
    pub ned_nt: [f64; 3],
    /// East, North, Up, nT.
    pub enu_nt: [f64; 3],
    pub f_nt: f64,
    pub h_nt: f64,
    pub declination_deg: f64,
    pub inclination_deg: f64,
    pub sv_ned_nt_per_year: [f64; 3],
    pub sv_enu_nt_per_year: [f64; 3],
    pub sv_f_nt_per_year: f64,
    pub sv_h_nt_per_year: f64,
    pub sv_declination_deg_per_year: f64,
    pub sv_inclination_deg_per_year: f64,
    pub warnings: Vec<Warning>,
}

/// The field at a site given in degrees and metres and a time in any form [`parse_utc`]
/// accepts, as an [`IgrfReport`].
pub fn igrf_report(lat_deg: f64, lon_deg: f64, height_m: f64, time: &str) -> Result<IgrfReport> {
    let position = geodetic_from_deg(lat_deg, lon_deg, height_m)?;
    let unix_s = parse_utc(time)?;
    let decimal_year = decimal_year_from_unix_s(unix_s);
    let field = igrf(&position, decimal_year)?;
    let v = field.value;
    let arr = |v: Vector3<f64>| [v.x, v.y, v.z];
    Ok(IgrfReport {
        model: MODEL_NAME.into(),
        lat_deg,
        lon_deg,
        height_m,
        time: time.trim().into(),
        utc: format_utc(unix_s),
        decimal_year,
        ned_nt: arr(v.b_ned_nt),
        enu_nt: arr(v.b_enu_nt()),
        f_nt: v.f_nt,
        h_nt: v.h_nt,
        declination_deg: v.declination_rad.to_degrees(),
        inclination_deg: v.inclination_rad.to_degrees(),
        sv_ned_nt_per_year: arr(v.sv_ned_nt_per_year),
        sv_enu_nt_per_year: arr(v.sv_enu_nt_per_year()),
        sv_f_nt_per_year: v.sv_f_nt_per_year,
        sv_h_nt_per_year: v.sv_h_nt_per_year,
        sv_declination_deg_per_year: v.sv_declination_rad_per_year.to_degrees(),
        sv_inclination_deg_per_year: v.sv_inclination_rad_per_year.to_degrees(),
        warnings: field.warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn site(lat_deg: f64, lon_deg: f64, height_m: f64) -> Geodetic {
        Geodetic {
            lat_rad: lat_deg.to_radians(),
            lon_rad: lon_deg.to_radians(),
            height_m,
        }
    }

    #[test]
    fn changsha_matches_the_domain_brief() {
        // DOMAIN §4: ENU at 2015.0 [−2135.5, 35186.7, −33265.9], at 2025.0 [−2515.9, 35088.5,
        // −34021.3] nT.
        for (year, enu) in [
            (2015.0, [-2135.5, 35186.7, -33265.9]),
            (2025.0, [-2515.9, 35088.5, -34021.3]),
        ] {
            let f = igrf(&site(28.2, 112.9, 50.0), year).unwrap();
            assert!(f.warnings.is_empty());
            let got = f.value.b_enu_nt();
            for k in 0..3 {
                assert!((got[k] - enu[k]).abs() < 0.06, "{year}: {got:?} vs {enu:?}");
            }
        }
    }

    #[test]
    fn the_poles_are_finite_and_agree_with_their_neighbourhood() {
        for lat in [90.0, -90.0] {
            for lon in [0.0, 77.0, -180.0] {
                let f = igrf(&site(lat, lon, 0.0), 2024.5).unwrap().value;
                assert!(f.b_ned_nt.iter().all(|c| c.is_finite()), "{f:?}");
                assert!(f.sv_ned_nt_per_year.iter().all(|c| c.is_finite()));
                // A point 1e-7 degrees away (1 cm) differs by far less than a nT.
                let near = lat - 1e-7 * lat.signum();
                let g = igrf(&site(near, lon, 0.0), 2024.5).unwrap().value;
                assert!((f.b_ned_nt - g.b_ned_nt).norm() < 1e-3, "{f:?} {g:?}");
            }
        }
    }

    #[test]
    fn secular_variation_is_the_time_derivative() {
        let p = site(-33.9, 18.4, 1200.0);
        for year in [1932.3, 1998.0, 2012.7, 2027.0] {
            let f = igrf(&p, year).unwrap().value;
            let d = 1e-3;
            let fwd = igrf(&p, year + d).unwrap().value;
            let back = igrf(&p, year - d).unwrap().value;
            let numeric = (fwd.b_ned_nt - back.b_ned_nt) / (2.0 * d);
            assert!((numeric - f.sv_ned_nt_per_year).norm() < 1e-6, "{year}");
            let df = (fwd.f_nt - back.f_nt) / (2.0 * d);
            assert!((df - f.sv_f_nt_per_year).abs() < 1e-6);
            let dd = (fwd.declination_rad - back.declination_rad) / (2.0 * d);
            assert!((dd - f.sv_declination_rad_per_year).abs() < 1e-10);
            let di = (fwd.inclination_rad - back.inclination_rad) / (2.0 * d);
            assert!((di - f.sv_inclination_rad_per_year).abs() < 1e-10);
            let dh = (fwd.h_nt - back.h_nt) / (2.0 * d);
            assert!((dh - f.sv_h_nt_per_year).abs() < 1e-6);
        }
    }

    #[test]
    fn the_field_is_the_gradient_of_the_potential_direction_checks() {
        // Z is positive down in the north and negative in the south; H is largest near the
        // equator; D is small over Europe.
        let north = igrf(&site(70.0, 20.0, 0.0), 2020.0).unwrap().value;
        let south = igrf(&site(-70.0, 140.0, 0.0), 2020.0).unwrap().value;
        assert!(north.b_ned_nt.z > 40_000.0 && south.b_ned_nt.z < -40_000.0);
        assert!(north.inclination_rad > 1.2 && south.inclination_rad < -1.2);
        let europe = igrf(&site(48.0, 11.0, 500.0), 2020.0).unwrap().value;
        assert!(europe.declination_rad.to_degrees().abs() < 6.0);
    }

    #[test]
    fn dates_outside_the_model_are_refused_and_extrapolation_warns() {
        let p = site(10.0, 10.0, 0.0);
        for year in [1899.99, 2035.01, f64::NAN] {
            let e = igrf(&p, year).unwrap_err();
            assert_eq!(e.kind, ErrorKind::OutOfRange);
            assert!(e.message.contains("1900.0–2035.0"), "{}", e.message);
        }
        let e = igrf(&p, 1850.5).unwrap_err();
        assert!(e.message.contains("1850-07-02"), "{}", e.message);
        assert!(igrf(&p, 1900.0).unwrap().warnings.is_empty());
        assert!(igrf(&p, 2030.0).unwrap().warnings.is_empty());
        let w = igrf(&p, 2031.0).unwrap().warnings;
        assert_eq!(w.len(), 1);
        assert!(w[0].message.contains("extrapolated"), "{w:?}");
        assert_eq!(igrf(&p, 2035.0).unwrap().warnings.len(), 1);
    }

    #[test]
    fn bad_positions_are_refused() {
        for p in [
            site(f64::NAN, 0.0, 0.0),
            site(91.0, 0.0, 0.0),
            site(0.0, f64::INFINITY, 0.0),
            site(0.0, 0.0, -2e6),
        ] {
            assert!(igrf(&p, 2020.0).is_err());
        }
        // Negative heights (below the ellipsoid, e.g. the Dead Sea or the sea floor) are fine.
        assert!(igrf(&site(31.5, 35.5, -430.0), 2020.0).is_ok());
    }

    #[test]
    fn the_report_is_in_degrees_and_both_frames() {
        let r = igrf_report(28.2, 112.9, 50.0, "2025-01-01T00:00Z").unwrap();
        assert_eq!(r.decimal_year, 2025.0);
        assert_eq!(r.enu_nt[0], r.ned_nt[1]);
        assert_eq!(r.enu_nt[2], -r.ned_nt[2]);
        assert!((r.declination_deg - (-2515.9f64).atan2(35088.5).to_degrees()).abs() < 1e-3);
        assert!(r.inclination_deg > 40.0 && r.inclination_deg < 50.0);
        assert_eq!(r.model, "IGRF-14");
        assert!(igrf_report(95.0, 0.0, 0.0, "2025").is_err());
        assert!(igrf_report(0.0, 0.0, 0.0, "yesterday").is_err());
    }

    #[test]
    fn ecef_rotations_are_inverse() {
        let e = Ecef::new(&site(63.4, 10.4, 120.0));
        let v = Vector3::new(13_000.0, 600.0, 50_000.0);
        let back = e.ned_from_ecef(&e.ecef_from_ned(&v));
        assert!((back - v).norm() < 1e-9);
        let [x, y, z] = e.xyz_m;
        assert!(((x * x + y * y + z * z).sqrt() - 6_360_650.0).abs() < 2000.0);
    }
}
