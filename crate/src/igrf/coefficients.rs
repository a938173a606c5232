//! The embedded IGRF-14 coefficient table and its time interpolation.
//!
//! The table is the official IAGA V-MOD file `igrf14coeffs.txt`, embedded unchanged (its SHA-256
//! is asserted in `tests/igrf.rs`). Each row is `g|h n m` followed by the Schmidt semi-normalised
//! coefficient in nT at the 26 epochs 1900.0, 1905.0, …, 2025.0 and the secular variation in nT per
//! year for 2025–2030. Before 2000.0 the models stop at degree 10 and the table holds zeros above
//! it; the secular variation stops at degree 8.
//!
//! Between two epochs the coefficients are interpolated linearly; from 2025.0 on they move along the
//! secular variation. A coefficient is therefore piecewise linear in time, and one
//! [`Segment`] (start value plus rate) is exact for every date of its five-year interval.

use std::sync::OnceLock;

/// Highest degree of the model.
pub const NMAX: usize = 13;

/// Number of `(n, m)` slots for `0 ≤ m ≤ n ≤ NMAX`, indexed by [`index`].
pub const NCOEF: usize = (NMAX + 1) * (NMAX + 2) / 2;

/// The slot of degree `n`, order `m`.
#[inline]
pub const fn index(n: usize, m: usize) -> usize {
    n * (n + 1) / 2 + m
}

/// The official table, embedded.
pub const TABLE_TEXT: &str = include_str!("../../data/igrf14coeffs.txt");

/// Last epoch with a main-field model; the secular variation runs from here.
pub const LAST_EPOCH_YEAR: f64 = 2025.0;

/// The parsed table.
pub struct Table {
    /// Epoch years, 1900.0 to 2025.0.
    pub years: Vec<f64>,
    /// `g[epoch][index(n, m)]`, nT.
    pub g: Vec<[f64; NCOEF]>,
    /// `h[epoch][index(n, m)]`, nT (zero for `m = 0`).
    pub h: Vec<[f64; NCOEF]>,
    /// Secular variation after the last epoch, nT per year.
    pub g_sv: [f64; NCOEF],
    pub h_sv: [f64; NCOEF],
}

/// The parsed table, built on first use.
pub fn table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(|| parse(TABLE_TEXT))
}

/// Parses the IAGA table. The text is the embedded constant, so a malformed table is a build
/// defect (caught by the tests), not user data; it panics with the line number.
fn parse(text: &str) -> Table {
    let mut years = Vec::new();
    let mut rows: Vec<(bool, usize, usize, Vec<f64>)> = Vec::new();
    for (line_no, line) in text.lines().enumerate() {
        let tokens: Vec<&str> = line.split_whitespace().collect();
        match tokens.first() {
            Some(&"g/h") => {
                years = tokens[3..]
                    .iter()
                    .filter_map(|t| t.parse::<f64>().ok())
                    .collect();
            }
            Some(&kind) if kind == "g" || kind == "h" => {
                let number = |t: &str| -> f64 {
                    t.parse()
                        .unwrap_or_else(|_| panic!("igrf14coeffs.txt line {}: {t}", line_no + 1))
                };
                let n = number(tokens[1]) as usize;
                let m = number(tokens[2]) as usize;
                let values: Vec<f64> = tokens[3..].iter().map(|t| number(t)).collect();
                rows.push((kind == "g", n, m, values));
            }
            _ => {}
        }
    }
    let epochs = years.len();
    assert!(
        epochs == 26,
        "igrf14coeffs.txt: expected 26 epochs, found {epochs}"
    );
    let mut g = vec![[0.0; NCOEF]; epochs];
    let mut h = vec![[0.0; NCOEF]; epochs];
    let mut g_sv = [0.0; NCOEF];
    let mut h_sv = [0.0; NCOEF];
    for (is_g, n, m, values) in rows {
        assert!(
            (1..=NMAX).contains(&n) && m <= n && values.len() == epochs + 1,
            "igrf14coeffs.txt: bad row for n = {n}, m = {m}"
        );
        let i = index(n, m);
        for (e, &v) in values[..epochs].iter().enumerate() {
            if is_g {
                g[e][i] = v;
            } else {
                h[e][i] = v;
            }
        }
        if is_g {
            g_sv[i] = values[epochs];
        } else {
            h_sv[i] = values[epochs];
        }
    }
    Table {
        years,
        g,
        h,
        g_sv,
        h_sv,
    }
}

/// The coefficients of one piece of the piecewise-linear time dependence:
/// `g(t) = g0 + (t − start_year) · g_rate` for `t` in `[start_year, end_year)` (the last piece
/// includes its end).
#[derive(Clone)]
pub struct Segment {
    pub start_year: f64,
    pub end_year: f64,
    pub g0: [f64; NCOEF],
    pub h0: [f64; NCOEF],
    pub g_rate: [f64; NCOEF],
    pub h_rate: [f64; NCOEF],
}

impl Segment {
    /// The piece that holds `decimal_year`, which must already be checked to lie in
    /// `first epoch ..= last_year`; the last piece runs from 2025.0 to `last_year`.
    pub fn containing(decimal_year: f64, last_year: f64) -> Segment {
        let t = table();
        let last = t.years.len() - 1;
        let k = t
            .years
            .iter()
            .rposition(|&y| y <= decimal_year)
            .unwrap_or(0);
        if k >= last {
            Segment {
                start_year: t.years[last],
                end_year: last_year,
                g0: t.g[last],
                h0: t.h[last],
                g_rate: t.g_sv,
                h_rate: t.h_sv,
            }
        } else {
            let span = t.years[k + 1] - t.years[k];
            let rate = |a: &[f64; NCOEF], b: &[f64; NCOEF]| {
                let mut r = [0.0; NCOEF];
                for i in 0..NCOEF {
                    r[i] = (b[i] - a[i]) / span;
                }
                r
            };
            Segment {
                start_year: t.years[k],
                end_year: t.years[k + 1],
                g0: t.g[k],
                h0: t.h[k],
                g_rate: rate(&t.g[k], &t.g[k + 1]),
                h_rate: rate(&t.h[k], &t.h[k + 1]),
            }
        }
    }

    /// True when `decimal_year` belongs to this piece.
    pub fn contains(&self, decimal_year: f64) -> bool {
        decimal_year >= self.start_year
            && (decimal_year < self.end_year
                || (self.start_year == LAST_EPOCH_YEAR && decimal_year <= self.end_year))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_has_the_published_shape() {
        let t = table();
        assert_eq!(t.years.first(), Some(&1900.0));
        assert_eq!(t.years.last(), Some(&2025.0));
        // g(1, 0) at 2025.0 and its secular variation, from the first data row.
        assert_eq!(t.g[25][index(1, 0)], -29350.0);
        assert_eq!(t.g_sv[index(1, 0)], 12.6);
        assert_eq!(t.h[25][index(13, 13)], -0.5);
        // Before 2000 the models stop at degree 10; the secular variation at degree 8.
        assert_eq!(t.g[19][index(11, 0)], 0.0);
        assert_ne!(t.g[20][index(11, 0)], 0.0);
        assert_eq!(t.g_sv[index(9, 0)], 0.0);
        assert_ne!(t.g_sv[index(8, 0)], 0.0);
    }

    #[test]
    fn segments_interpolate_linearly() {
        let s = Segment::containing(2012.5, 2035.0);
        assert_eq!((s.start_year, s.end_year), (2010.0, 2015.0));
        let g = s.g0[index(1, 0)] + 2.5 * s.g_rate[index(1, 0)];
        assert!((g - 0.5 * (-29496.57 - 29441.46)).abs() < 1e-9);
        let s = Segment::containing(2025.0, 2035.0);
        assert_eq!((s.start_year, s.end_year), (2025.0, 2035.0));
        assert!(s.contains(2035.0) && !s.contains(2035.1));
        let s = Segment::containing(1900.0, 2035.0);
        assert!(s.contains(1900.0) && !s.contains(1905.0));
    }
}
