//! IGRF-14 against the official test vectors, the reuse bound, the reference resolver on IGRF
//! logs, and the command-line reference flags.
//!
//! The committed subsets in `tests/data/igrf_subset_*.txt` always run. The full official files
//! (`IGRF14_test_geodetic.txt`, `IGRF14_test_geocentric.txt`, 2000 vectors each, made with the
//! IAGA `igrf14syn` program) are read from `../shared/data/igrf14/` beside the repository when
//! that folder exists, and skipped with a printed message when it does not.

use magcomp::igrf::{self, TrackOptions};
use magcomp::log::Geodetic;
use nalgebra::Vector3;
use std::path::PathBuf;

/// Tolerance of the issue, nT per component.
const TOLERANCE_NT: f64 = 0.05;

fn shared_igrf_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/igrf14")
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
        println!(
            "SKIPPED: the official IGRF-14 test files are not at {} (only the committed subset ran)",
            dir.display()
        );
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
