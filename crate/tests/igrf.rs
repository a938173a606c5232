//! IGRF-14 against the official test vectors, the reuse bound, the reference resolver on IGRF
//! logs, and the command-line reference flags.
//!
//! The committed subsets in `tests/data/igrf_subset_*.txt` always run. The full official files
//! (`IGRF14_test_geodetic.txt`, `IGRF14_test_geocentric.txt`, 2000 vectors each, made with the
//! IAGA `igrf14syn` program) are read from `../shared/data/igrf14/` beside the repository when
//! that folder exists; without it the test is skipped visibly, and fails under CI (`common::skip`).

mod common;

use magcomp::igrf::{self, TrackOptions};
use magcomp::log::Geodetic;
use nalgebra::Vector3;
use std::path::PathBuf;

/// Tolerance of the issue, nT per component.
const TOLERANCE_NT: f64 = 0.05;

fn shared_igrf_dir() -> PathBuf {
    common::shared_data_dir().join("igrf14")
}

fn subset(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Rows of an `igrf14syn` test file: year, height or radius (km), colatitude (deg), east
/// longitude (deg), X, Y, Z, F (nT).
fn rows(text: &str) -> Vec<[f64; 8]> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            assert_eq!(v.len(), 8, "{l}");
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]]
        })
        .collect()
}

/// The largest component error and the largest F error over a geocentric file.
fn max_error_geocentric(text: &str) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for r in rows(text) {
        let f = igrf::igrf_geocentric(r[1] * 1000.0, r[2].to_radians(), r[3].to_radians(), r[0])
            .unwrap()
            .value;
        let e = (f.b_ned_nt - Vector3::new(r[4], r[5], r[6])).amax();
        worst = (worst.0.max(e), worst.1.max((f.f_nt - r[7]).abs()));
    }
    worst
}

/// The largest component error and the largest F error over a geodetic file. The heights are
/// printed to 0.01 km, which alone is worth up to 0.15 nT; the exact height of a row is the radius
/// of the same row of the geocentric file minus 6378.137 km (see shared/data/README.md).
fn max_error_geodetic(text: &str, geocentric: &str) -> (f64, f64) {
    let radii = rows(geocentric);
    let mut worst = (0.0f64, 0.0f64);
    for (r, g) in rows(text).iter().zip(&radii) {
        assert_eq!(
            (r[0], r[2], r[3]),
            (g[0], g[2], g[3]),
            "the files' rows must match"
        );
        assert!((g[1] - 6378.137 - r[1]).abs() < 0.0051);
        let position = Geodetic {
            lat_rad: (90.0 - r[2]).to_radians(),
            lon_rad: r[3].to_radians(),
            height_m: (g[1] - 6378.137) * 1000.0,
        };
        let f = igrf::igrf(&position, r[0]).unwrap().value;
        let e = (f.b_ned_nt - Vector3::new(r[4], r[5], r[6])).amax();
        worst = (worst.0.max(e), worst.1.max((f.f_nt - r[7]).abs()));
    }
    worst
}

#[test]
fn embedded_table_is_the_official_file() {
    use sha2::{Digest, Sha256};
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/igrf14coeffs.txt");
    let bytes = std::fs::read(&path).unwrap();
    let hex: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(
        hex,
        "8f8d88403028fc4ee92c4f38d97b46e0a87e2cfc496045b43c9e26c1d6b0903c"
    );
    assert_eq!(igrf::coefficients::TABLE_TEXT.as_bytes(), &bytes[..]);
}

#[test]
fn subset_of_the_official_vectors() {
    let geocentric = subset("igrf_subset_geocentric.txt");
    let geodetic = subset("igrf_subset_geodetic.txt");
    let (c, cf) = max_error_geocentric(&geocentric);
    let (d, df) = max_error_geodetic(&geodetic, &geocentric);
    println!("subset: max component error geocentric {c:.4} nT (F {cf:.4}), geodetic {d:.4} nT (F {df:.4})");
    assert!(
        c <= TOLERANCE_NT && cf <= TOLERANCE_NT,
        "geocentric {c} {cf}"
    );
    assert!(d <= TOLERANCE_NT && df <= TOLERANCE_NT, "geodetic {d} {df}");
}

#[test]
fn full_official_vectors_when_available() {
    let dir = shared_igrf_dir();
    let (Ok(geocentric), Ok(geodetic)) = (
        std::fs::read_to_string(dir.join("IGRF14_test_geocentric.txt")),
        std::fs::read_to_string(dir.join("IGRF14_test_geodetic.txt")),
    ) else {
        common::skip(&format!(
            "the official IGRF-14 test files are not at {} (only the committed subset ran)",
            dir.display()
        ));
        return;
    };
    let (c, cf) = max_error_geocentric(&geocentric);
    let (d, df) = max_error_geodetic(&geodetic, &geocentric);
    println!("full files: max component error geocentric {c:.4} nT (F {cf:.4}), geodetic {d:.4} nT (F {df:.4})");
    assert!(
        c <= TOLERANCE_NT && cf <= TOLERANCE_NT,
        "geocentric {c} {cf}"
    );
    assert!(d <= TOLERANCE_NT && df <= TOLERANCE_NT, "geodetic {d} {df}");
}

// ---------------------------------------------------------------------------------------------
// The track evaluator and its reuse bound.

/// A small deterministic generator (SplitMix64) so the tests need no dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// Roughly normal, mean 0, standard deviation 1 (sum of uniforms).
    fn normal(&mut self) -> f64 {
        (0..12).map(|_| self.uniform(0.0, 1.0)).sum::<f64>() - 6.0
    }
}

/// The field in Earth-centred Cartesian axes at an Earth-centred point, nT.
fn b_ecef(p: [f64; 3], year: f64) -> Vector3<f64> {
    let rho = p[0].hypot(p[1]);
    let r = rho.hypot(p[2]);
    let colat = rho.atan2(p[2]);
    let lon = p[1].atan2(p[0]);
    let b = igrf::igrf_geocentric(r, colat, lon, year)
        .unwrap()
        .value
        .b_ned_nt;
    let (st, ct) = colat.sin_cos();
    let (sl, cl) = lon.sin_cos();
    // Geocentric north = −θ̂, east = φ̂, down = −r̂.
    let north = Vector3::new(-ct * cl, -ct * sl, st);
    let east = Vector3::new(-sl, cl, 0.0);
    let down = Vector3::new(-st * cl, -st * sl, -ct);
    north * b.x + east * b.y + down * b.z
}

fn jacobian(p: [f64; 3], year: f64, step_m: f64) -> nalgebra::Matrix3<f64> {
    let mut j = nalgebra::Matrix3::zeros();
    for a in 0..3 {
        let (mut plus, mut minus) = (p, p);
        plus[a] += step_m;
        minus[a] -= step_m;
        let column = (b_ecef(plus, year) - b_ecef(minus, year)) / (2.0 * step_m);
        j.set_column(a, &column);
    }
    j
}

#[test]
fn reuse_bounds_hold_on_random_points() {
    use igrf::track::{
        CURVATURE_BOUND_NT_PER_M2, GRADIENT_BOUND_NT_PER_M, REUSE_MIN_RADIUS_M,
        SV_BOUND_NT_PER_YEAR,
    };
    let mut rng = Rng(7);
    let (mut c1, mut c2, mut csv) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..150 {
        let r = rng.uniform(REUSE_MIN_RADIUS_M, 6_400_000.0);
        let z = rng.uniform(-1.0, 1.0);
        let lon = rng.uniform(-std::f64::consts::PI, std::f64::consts::PI);
        let rho = (1.0 - z * z).sqrt();
        let p = [r * rho * lon.cos(), r * rho * lon.sin(), r * z];
        let year = rng.uniform(1900.0, 2035.0);
        c1 = c1.max(jacobian(p, year, 50.0).singular_values().max());
        // The second derivative along random directions, by central differences of the gradient.
        for _ in 0..8 {
            let u = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let h = 2000.0;
            let plus = [p[0] + h * u.x, p[1] + h * u.y, p[2] + h * u.z];
            let minus = [p[0] - h * u.x, p[1] - h * u.y, p[2] - h * u.z];
            let second =
                (jacobian(plus, year, 50.0) * u - jacobian(minus, year, 50.0) * u) / (2.0 * h);
            c2 = c2.max(second.norm());
        }
        let sv = igrf::igrf_geocentric(r, rho.atan2(z), lon, year)
            .unwrap()
            .value;
        csv = csv.max(sv.sv_ned_nt_per_year.norm());
    }
    println!(
        "random points: gradient {c1:.4} nT/m (bound {GRADIENT_BOUND_NT_PER_M}), second derivative \
         {c2:.3e} nT/m² (bound {CURVATURE_BOUND_NT_PER_M2:.1e}), SV {csv:.0} nT/yr (bound \
         {SV_BOUND_NT_PER_YEAR})"
    );
    assert!(c1 * 1.5 < GRADIENT_BOUND_NT_PER_M, "{c1}");
    assert!(c2 * 1.5 < CURVATURE_BOUND_NT_PER_M2, "{c2}");
    assert!(csv * 1.5 < SV_BOUND_NT_PER_YEAR, "{csv}");
}

/// Metres per radian of latitude and of longitude near a latitude (good enough to lay out tracks).
fn metres_per_rad(lat_rad: f64) -> (f64, f64) {
    let s2 = lat_rad.sin().powi(2);
    let w = (1.0 - igrf::WGS84_E2 * s2).sqrt();
    let north = igrf::WGS84_A_M * (1.0 - igrf::WGS84_E2) / (w * w * w);
    let east = igrf::WGS84_A_M / w * lat_rad.cos();
    (north, east)
}

/// A 100 Hz aircraft survey: 60 m/s lines 4 km long joined by 400 m turns, a gentle altitude
/// wave, and optionally GPS-like noise on the positions.
fn survey_track(
    n: usize,
    lat0_deg: f64,
    lon0_deg: f64,
    noise_m: f64,
    seed: u64,
) -> (Vec<Geodetic>, Vec<f64>) {
    let mut rng = Rng(seed);
    let (lat0, lon0) = (lat0_deg.to_radians(), lon0_deg.to_radians());
    let (m_north, m_east) = metres_per_rad(lat0);
    let t0 = igrf::parse_utc("2026-05-01T08:00Z").unwrap();
    let (speed, line, radius) = (60.0, 4000.0, 400.0);
    let turn = std::f64::consts::PI * radius;
    let lap = 2.0 * (line + turn);
    let mut positions = Vec::with_capacity(n);
    let mut years = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 / 100.0;
        let s = (speed * t) % lap;
        let laps = ((speed * t) / lap).floor();
        // East along a line, a half circle up, west back, a half circle down; each lap shifts
        // the pattern 2 km north, so the aircraft covers new ground.
        let (e, nn) = if s < line {
            (s, 0.0)
        } else if s < line + turn {
            let a = (s - line) / radius;
            (line + radius * a.sin(), radius - radius * a.cos())
        } else if s < 2.0 * line + turn {
            (line - (s - line - turn), 2.0 * radius)
        } else {
            let a = (s - 2.0 * line - turn) / radius;
            (-radius * a.sin(), radius + radius * a.cos())
        };
        let nn = nn + 2000.0 * laps;
        let h = 150.0 + 5.0 * (2.0 * std::f64::consts::PI * t / 60.0).sin();
        let noise = |rng: &mut Rng| noise_m * rng.normal();
        positions.push(Geodetic {
            lat_rad: lat0 + (nn + noise(&mut rng)) / m_north,
            lon_rad: lon0 + (e + noise(&mut rng)) / m_east,
            height_m: h + noise(&mut rng),
        });
        years.push(igrf::decimal_year_from_unix_s(t0 + t));
    }
    (positions, years)
}

fn max_reuse_error(positions: &[Geodetic], years: &[f64], tolerance_nt: f64) -> f64 {
    let exact = igrf::b_ned_track_with(
        positions,
        years,
        TrackOptions {
            reuse_tolerance_nt: None,
        },
    )
    .unwrap()
    .value;
    let reused = igrf::b_ned_track_with(
        positions,
        years,
        TrackOptions {
            reuse_tolerance_nt: Some(tolerance_nt),
        },
    )
    .unwrap()
    .value;
    exact
        .iter()
        .zip(&reused)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max)
}

#[test]
fn exact_track_equals_the_point_evaluator() {
    let (positions, years) = survey_track(2000, 28.2, 112.9, 0.0, 1);
    let track = igrf::b_ned_track_with(
        &positions,
        &years,
        TrackOptions {
            reuse_tolerance_nt: None,
        },
    )
    .unwrap();
    assert!(track.warnings.is_empty());
    for k in (0..positions.len()).step_by(97) {
        let point = igrf::igrf(&positions[k], years[k]).unwrap().value.b_ned_nt;
        assert!((point - track.value[k]).norm() < 1e-9, "sample {k}");
    }
}

#[test]
fn reuse_error_is_bounded_on_tracks() {
    let tolerance = igrf::track::DEFAULT_REUSE_TOLERANCE_NT;
    let mut report = Vec::new();
    let mut check = |name: &str, positions: &[Geodetic], years: &[f64]| {
        let e = max_reuse_error(positions, years, tolerance);
        report.push(format!("{name}: {e:.2e} nT"));
        assert!(e <= tolerance, "{name}: reuse added {e} nT");
    };

    let (p, y) = survey_track(60_000, 28.2, 112.9, 0.0, 1);
    check("survey, smooth", &p, &y);
    let (p, y) = survey_track(30_000, 63.4, 10.4, 0.03, 2);
    check("survey, 3 cm position noise", &p, &y);
    let (p, y) = survey_track(30_000, -77.8, 166.7, 1.0, 3);
    check("survey, 1 m position noise", &p, &y);

    // Straight over the north pole at 250 m/s, 400 m up (the longitude flips by 180°).
    let (m_north, _) = metres_per_rad(std::f64::consts::FRAC_PI_2);
    let (mut p, mut y) = (Vec::new(), Vec::new());
    for k in 0..20_000 {
        let x = -25_000.0 + 2.5 * k as f64;
        let off = 300.0;
        p.push(Geodetic {
            lat_rad: std::f64::consts::FRAC_PI_2 - x.hypot(off) / m_north,
            lon_rad: off.atan2(x),
            height_m: 400.0,
        });
        y.push(2027.3 + k as f64 * 0.01 / 3.15576e7);
    }
    check("over the pole", &p, &y);

    // Across the antimeridian, 100 m/s.
    let (_, m_east) = metres_per_rad(0.1);
    let (mut p, mut y) = (Vec::new(), Vec::new());
    for k in 0..20_000 {
        let lon = 179.9f64.to_radians() + k as f64 * 1.0 / m_east;
        let lon = if lon > std::f64::consts::PI {
            lon - 2.0 * std::f64::consts::PI
        } else {
            lon
        };
        p.push(Geodetic {
            lat_rad: 0.1,
            lon_rad: lon,
            height_m: 30.0,
        });
        y.push(2020.1 + k as f64 * 0.01 / 3.15576e7);
    }
    check("across the antimeridian", &p, &y);

    // A ship that jumps 500 m and 3 hours after a gap, then drifts back in time (a clock reset).
    let (mut p, mut y) = survey_track(8000, 45.0, -30.0, 0.0, 4);
    for k in 4000..8000 {
        p[k].lat_rad += 500.0 / 6.37e6;
        y[k] += 3.0 / 8766.0;
    }
    for year in &mut y[6000..8000] {
        *year -= 6.0 / 8766.0;
    }
    check("jumps in position and time", &p, &y);

    // Continuous time across the 2025.0 epoch boundary (the coefficient rates change there).
    let t = igrf::unix_s_from_decimal_year(2025.0) - 100.0;
    let (mut p, _) = survey_track(20_000, 52.0, 0.0, 0.0, 5);
    let y: Vec<f64> = (0..20_000)
        .map(|k| igrf::decimal_year_from_unix_s(t + k as f64 * 0.01))
        .collect();
    p.truncate(y.len());
    check("across the 2025.0 epoch", &p, &y);

    // A stationary logger, sampled every 10 minutes for 20 days.
    let site = Geodetic {
        lat_rad: 0.5,
        lon_rad: 0.5,
        height_m: 0.0,
    };
    let p = vec![site; 2880];
    let y: Vec<f64> = (0..2880)
        .map(|k| 2021.0 + k as f64 * 600.0 / 3.15576e7)
        .collect();
    check("stationary for 20 days", &p, &y);

    // A looser tolerance still holds its bound.
    let (p, y) = survey_track(30_000, 28.2, 112.9, 0.0, 6);
    let e = max_reuse_error(&p, &y, 0.1);
    report.push(format!("survey at tolerance 0.1 nT: {e:.2e} nT"));
    assert!(e <= 0.1);
    println!("largest error added by reuse: {}", report.join("; "));
}

// ---------------------------------------------------------------------------------------------
// The reference resolver with IGRF.

use magcomp::fit::{self, FitOptions};
use magcomp::log::Log;
use magcomp::reference::{self, ReferenceChoice, ReferenceField, ReferenceSpec};
use magcomp::simulate::{self, Scenario};

#[test]
fn igrf_site_reproduces_a_log_generated_with_igrf_at_the_site_and_the_fit_recovers_the_truth() {
    let (lat_deg, lon_deg, height_m, time) = (28.2, 112.9, 50.0, "2026-05-01T12:00Z");
    let year = igrf::decimal_year_from_unix_s(igrf::parse_utc(time).unwrap());
    let site = igrf::geodetic_from_deg(lat_deg, lon_deg, height_m).unwrap();
    let truth_reference = igrf::igrf(&site, year).unwrap().value.b_ned_nt;
    let scenario = Scenario {
        reference_ned_nt: truth_reference,
        samples: 2000,
        ..Scenario::default()
    };
    let sim = simulate::simulate(&scenario);
    let columns = sim
        .log
        .reference_ned_nt
        .clone()
        .expect("the simulator writes the reference");

    let spec = ReferenceSpec {
        choice: ReferenceChoice::IgrfSite {
            lat_deg,
            lon_deg,
            height_m,
            time: time.into(),
        },
        total_field_nt: None,
    };
    let resolved = reference::resolve(&sim.log, &spec).unwrap();
    assert!(resolved.warnings.is_empty(), "{:?}", resolved.warnings);
    let (field, record) = resolved.value;
    for (k, column) in columns.iter().enumerate() {
        assert!((field.at(k) - column).norm() < 1e-9, "sample {k}");
    }
    assert_eq!(record.kind, "igrf_site");
    assert_eq!(record.model.as_deref(), Some("IGRF-14"));
    assert_eq!(record.utc.as_deref(), Some("2026-05-01T12:00:00Z"));
    assert_eq!(record.decimal_year, Some(year));
    let json = serde_json::to_value(&record).unwrap();
    assert_eq!(json["requested"]["kind"], "igrf_site");
    assert_eq!(json["site"]["lat_deg"], 28.2);

    let ReferenceField::Constant(h_n) = field else {
        panic!("one site gives one vector")
    };
    let fitted = fit::fit(
        &sim.log.mag_body_nt,
        &sim.log.q_ned_from_body,
        fit::Reference::Constant(h_n),
        &FitOptions::default(),
    )
    .unwrap();
    let a_sm_error = (fitted.a_sm - scenario.a_sm()).amax();
    let h_p_error = (fitted.h_p_nt - scenario.h_p_nt).amax();
    println!(
        "fit against IGRF at the site: max |ΔA_sm| {a_sm_error:.2e}, max |ΔH_p| {h_p_error:.2} nT"
    );
    assert!(a_sm_error < 2e-4, "{a_sm_error}");
    assert!(h_p_error < 5.0, "{h_p_error}");

    // The same site a year later is a different reference (the secular variation is visible).
    let later = ReferenceSpec {
        choice: ReferenceChoice::IgrfSite {
            lat_deg,
            lon_deg,
            height_m,
            time: "2027-05-01T12:00Z".into(),
        },
        total_field_nt: None,
    };
    let other = reference::resolve(&sim.log, &later).unwrap().value.0.at(0);
    assert!((other - truth_reference).norm() > 10.0);
}

fn track_log(n: usize) -> Log {
    let (positions, years) = survey_track(n, 63.4, 10.4, 0.0, 9);
    Log {
        time_s: (0..n).map(|k| k as f64 * 0.01).collect(),
        mag_body_nt: vec![Vector3::new(13_000.0, 700.0, 50_000.0); n],
        q_ned_from_body: vec![nalgebra::UnitQuaternion::identity(); n],
        utc_unix_s: Some(
            years
                .iter()
                .map(|&y| igrf::unix_s_from_decimal_year(y))
                .collect(),
        ),
        position: Some(positions),
        ..Log::default()
    }
}

#[test]
fn igrf_track_is_per_sample_and_flags_unusable_samples() {
    let n = 3000;
    let mut log = track_log(n);
    log.position.as_mut().unwrap()[10].lat_rad = f64::NAN;
    for k in 20..=25 {
        log.utc_unix_s.as_mut().unwrap()[k] = 0.0; // 1970: a receiver without a fix.
    }
    log.utc_unix_s.as_mut().unwrap()[30] = f64::NAN;
    let resolved = reference::resolve(&log, &ReferenceSpec::default()).unwrap();
    let (field, record) = &resolved.value;
    assert_eq!(record.kind, "igrf_track");
    assert_eq!(record.samples_without_reference, 8);
    let locations: Vec<_> = resolved
        .warnings
        .iter()
        .filter_map(|w| w.location.clone())
        .collect();
    assert_eq!(
        locations,
        ["samples 10", "samples 30", "samples 20..=25"],
        "{:?}",
        resolved.warnings
    );
    assert!(resolved.warnings[2]
        .message
        .contains("1970-01-01T00:00:00Z"));
    let positions = log.position.as_ref().unwrap();
    let times = log.utc_unix_s.as_ref().unwrap();
    for k in 0..n {
        let bad = k == 10 || k == 30 || (20..=25).contains(&k);
        assert_eq!(field.is_finite_at(k), !bad, "sample {k}");
        if !bad && k % 37 == 0 {
            let y = igrf::decimal_year_from_unix_s(times[k]);
            let exact = igrf::igrf(&positions[k], y).unwrap().value.b_ned_nt;
            assert!((field.at(k) - exact).norm() <= 0.01, "sample {k}");
        }
    }
    assert_eq!(record.utc.as_deref(), Some("2026-05-01T08:00:00Z"));
    assert!(record.decimal_year_last.unwrap() > record.decimal_year.unwrap());

    // A measured F replaces every magnitude and keeps every direction.
    let spec = ReferenceSpec {
        choice: ReferenceChoice::IgrfTrack,
        total_field_nt: Some(52_000.0),
    };
    let scaled = reference::resolve(&log, &spec).unwrap().value.0;
    for k in [0, 500, 2999] {
        assert!((scaled.at(k).norm() - 52_000.0).abs() < 1e-6);
        assert!(scaled.at(k).normalize().dot(&field.at(k).normalize()) > 1.0 - 1e-12);
    }

    // Columns win over the track in auto; the track refuses a log without time.
    log.reference_ned_nt = Some(vec![Vector3::new(1.0e4, 0.0, 5.0e4); n]);
    assert_eq!(
        reference::resolve(&log, &ReferenceSpec::default())
            .unwrap()
            .value
            .1
            .kind,
        "columns"
    );
    log.utc_unix_s = None;
    let e = reference::resolve(
        &log,
        &ReferenceSpec {
            choice: ReferenceChoice::IgrfTrack,
            total_field_nt: None,
        },
    )
    .unwrap_err();
    assert!(e.message.contains("no UTC time"), "{}", e.message);
}

#[test]
fn igrf_track_with_an_unset_clock_or_no_usable_sample() {
    // Every time is 1970: evaluated, but with a warning that the clock looks unset.
    let mut log = track_log(50);
    log.utc_unix_s = Some(vec![0.0; 50]);
    let r = reference::resolve(&log, &ReferenceSpec::default()).unwrap();
    assert_eq!(r.value.1.samples_without_reference, 0);
    assert!(
        r.warnings[0].message.contains("before 1980-01-07"),
        "{:?}",
        r.warnings
    );
    // Every time before 1900: nothing usable, an error.
    log.utc_unix_s = Some(vec![igrf::parse_utc("1850-06-01").unwrap(); 50]);
    let e = reference::resolve(&log, &ReferenceSpec::default()).unwrap_err();
    assert!(
        e.message.contains("none of the log's 50 samples"),
        "{}",
        e.message
    );
}

#[test]
fn site_past_2030_warns_and_before_1900_fails() {
    let log = track_log(5);
    let site = |time: &str| ReferenceSpec {
        choice: ReferenceChoice::IgrfSite {
            lat_deg: 0.0,
            lon_deg: 0.0,
            height_m: 0.0,
            time: time.into(),
        },
        total_field_nt: None,
    };
    let r = reference::resolve(&log, &site("2032-01-01")).unwrap();
    assert_eq!(r.warnings.len(), 1);
    assert!(r.warnings[0].message.contains("extrapolated"));
    let e = reference::resolve(&log, &site("1899-12-31")).unwrap_err();
    assert_eq!(e.kind, magcomp::ErrorKind::OutOfRange);
    assert!(e.message.contains("1899-12-31"), "{}", e.message);
}

// ---------------------------------------------------------------------------------------------
// The command-line flags (the module is compiled into this test as well as into the binary).

#[path = "../src/bin/magcomp/igrf_cmd.rs"]
#[allow(dead_code)]
mod igrf_cmd;

#[derive(clap::Parser)]
struct ReferenceCli {
    #[command(flatten)]
    reference: igrf_cmd::ReferenceArgs,
}

#[derive(clap::Parser)]
struct IgrfCli {
    #[command(flatten)]
    igrf: igrf_cmd::IgrfArgs,
}

fn spec_from(args: &[&str]) -> magcomp::Result<ReferenceSpec> {
    use clap::Parser;
    let cli = ReferenceCli::try_parse_from(std::iter::once("fit").chain(args.iter().copied()))
        .map_err(|e| magcomp::Error::invalid(e.to_string()))?;
    cli.reference.to_spec()
}

#[test]
fn reference_flags_make_the_spec() {
    assert_eq!(spec_from(&[]).unwrap(), ReferenceSpec::default());
    let s = spec_from(&[
        "--site",
        "-33.9,18.4,-12.5",
        "--time",
        "2026-05-01T12:00Z",
        "--total-field-nt",
        "31000",
    ])
    .unwrap();
    assert_eq!(
        s,
        ReferenceSpec {
            choice: ReferenceChoice::IgrfSite {
                lat_deg: -33.9,
                lon_deg: 18.4,
                height_m: -12.5,
                time: "2026-05-01T12:00Z".into()
            },
            total_field_nt: Some(31_000.0)
        }
    );
    assert_eq!(
        spec_from(&["--reference-enu", "-2515.9,35088.5,-34021.3"])
            .unwrap()
            .choice,
        ReferenceChoice::ConstantEnu {
            enu_nt: [-2515.9, 35088.5, -34021.3]
        }
    );
    assert_eq!(
        spec_from(&["--reference-ned", "35088.5, -2515.9, 34021.3"])
            .unwrap()
            .choice,
        ReferenceChoice::ConstantNed {
            ned_nt: [35088.5, -2515.9, 34021.3]
        }
    );
    assert_eq!(
        spec_from(&["--reference-columns"]).unwrap().choice,
        ReferenceChoice::Columns
    );
    assert_eq!(
        spec_from(&["--igrf-track"]).unwrap().choice,
        ReferenceChoice::IgrfTrack
    );
}

#[test]
fn conflicting_or_incomplete_reference_flags_say_why() {
    for (args, expected) in [
        (&["--site", "28.2,112.9,50"][..], "--site needs --time"),
        (&["--time", "2026-05-01"][..], "--time needs --site"),
        (
            &["--igrf-track", "--time", "2026-05-01"][..],
            "leave --time out",
        ),
        (
            &["--reference-enu", "1,2,3", "--igrf-track"][..],
            "--reference-enu and --igrf-track",
        ),
        (
            &["--reference-columns", "--site", "1,2,3", "--time", "2026"][..],
            "give only one",
        ),
        (
            &["--site", "28.2,112.9", "--time", "2026"][..],
            "expected 3",
        ),
        (&["--site", "95,112.9,0", "--time", "2026"][..], "latitude"),
        (
            &["--site", "28.2,112.9,0", "--time", "soon"][..],
            "--time: could not read",
        ),
        (
            &["--reference-ned", "1,x,3"][..],
            "'x' is not a finite number",
        ),
        (&["--total-field-nt", "-5"][..], "positive"),
    ] {
        let e = spec_from(args).unwrap_err();
        assert!(e.message.contains(expected), "{args:?}: {}", e.message);
    }
}

#[test]
fn igrf_command_prints_both_frames() {
    use clap::Parser;
    let cli = IgrfCli::try_parse_from([
        "igrf",
        "--lat",
        "-45.5",
        "--lon",
        "-70",
        "--height-m",
        "-20",
        "--time",
        "2026.5",
        "--json",
    ])
    .unwrap();
    assert!(cli.igrf.json);
    assert_eq!(
        (cli.igrf.lat, cli.igrf.lon, cli.igrf.height_m),
        (-45.5, -70.0, -20.0)
    );
    let report = igrf::igrf_report(
        cli.igrf.lat,
        cli.igrf.lon,
        cli.igrf.height_m,
        &cli.igrf.time,
    )
    .unwrap();
    let text = igrf_cmd::format_report(&report);
    for needle in [
        "IGRF-14 at -45.5° N, -70° E",
        "X north (NED)",
        "U up    (ENU)",
        "D declination",
        "arcmin/yr",
    ] {
        assert!(text.contains(needle), "{needle}\n{text}");
    }
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["enu_nt"][2], -json["ned_nt"][2].as_f64().unwrap());
}
