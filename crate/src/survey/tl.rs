//! Tolles–Lawson terms: the columns of the scalar-interference model, built as MagNav.jl builds them.
//!
//! ## Equation
//! A scalar magnetometer reads the earth's total field plus the aircraft's interference along it,
//!
//! ```text
//! y_k = |B_e,k| + Σ_j c_j a_j,k,    compensated_k = y_k − Σ_j c_j a_j,k
//! ```
//!
//! with the columns `a_j` built from a body-frame field vector `B_k` (a fluxgate, or the reference
//! turned into the body frame by the attitude), its magnitude `|B_k|` (or another total field
//! supplied in its place), the direction cosines `u_k = B_k/|B_k|` and the per-sample central
//! differences `Ḃ_k = (B_{k+1} − B_{k−1})/2` (one-sided at the ends, `B₁ − B₀` and
//! `B_{n−1} − B_{n−2}`), with `S = 50 000 nT`:
//!
//! - permanent (3): `u_x, u_y, u_z`;
//! - induced (6): `|B| u_i u_j / S` for `i ≤ j` in the order `xx, xy, xz, yy, yz, zz`; 5 drops
//!   `zz` (`Σu² = 1` makes it redundant with the others and a bias);
//! - eddy current (9): `u_i Ḃ_j / S` in the order `xx, xy, xz, yx, yy, yz, zx, zy, zz`; 8 drops
//!   `zz`;
//! - bias (1): `1`;
//! - currents: one column per named regressor (A, V or any unit), as given.
//!
//! The coefficients are in nT per unit of their column: nT for the permanent terms and the bias,
//! nT per `|B|/S` (i.e. per 50 000 nT of field) for the induced ones, nT per `Ḃ/S` for the eddy
//! ones, nT per ampere for a current.
//!
//! ## Conventions
//! Body frame as the fluxgate (or the attitude) delivers it, nT. The order of the columns is the
//! order of [`TermSet::names`], which is MagNav.jl's `create_TL_A`: permanent, induced, eddy, bias,
//! then the currents.
//!
//! ## References
//! Tolles & Lawson, *Magnetic compensation of MAD equipped aircraft*, Airborne Instruments
//! Laboratory report 201-1, 1950; Gnadt et al., MagNav.jl, `src/tolles_lawson.jl`.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// MagNav.jl's scale of the induced and eddy-current columns, nT.
pub const BT_SCALE_NT: f64 = 50_000.0;

/// How many induced terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Induced {
    None,
    /// All but `u_z u_z`.
    Five,
    Six,
}

/// How many eddy-current terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Eddy {
    None,
    /// All but `u_z Ḃ_z`.
    Eight,
    Nine,
}

/// Which Tolles–Lawson terms a model has.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TermSet {
    pub permanent: bool,
    pub induced: Induced,
    pub eddy: Eddy,
    pub bias: bool,
    /// Named regressor columns (aircraft currents), in the log's names.
    pub currents: Vec<String>,
}

impl Default for TermSet {
    /// MagNav.jl's default: permanent, induced and eddy, 18 terms.
    fn default() -> Self {
        TermSet {
            permanent: true,
            induced: Induced::Six,
            eddy: Eddy::Nine,
            bias: false,
            currents: Vec::new(),
        }
    }
}

const INDUCED: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];
const AXES: [&str; 3] = ["x", "y", "z"];

impl TermSet {
    /// Parses a named set or a comma-separated list of groups: `18` or `magnav` (permanent,
    /// induced, eddy), `16` or `deinterf` (permanent, induced5, eddy8), or any of `permanent`,
    /// `induced`, `induced5`, `eddy`, `eddy8`, `bias`, `current:NAME`.
    pub fn parse(text: &str) -> Result<TermSet> {
        let mut set = TermSet {
            permanent: false,
            induced: Induced::None,
            eddy: Eddy::None,
            bias: false,
            currents: Vec::new(),
        };
        for token in text.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            match token {
                "18" | "magnav" => {
                    set.permanent = true;
                    set.induced = Induced::Six;
                    set.eddy = Eddy::Nine;
                }
                "16" | "deinterf" => {
                    set.permanent = true;
                    set.induced = Induced::Five;
                    set.eddy = Eddy::Eight;
                }
                "permanent" | "p" => set.permanent = true,
                "induced" | "induced6" | "i" => set.induced = Induced::Six,
                "induced5" | "i5" => set.induced = Induced::Five,
                "eddy" | "eddy9" | "e" => set.eddy = Eddy::Nine,
                "eddy8" | "e8" => set.eddy = Eddy::Eight,
                "bias" | "b" => set.bias = true,
                t if t.starts_with("current:") && !t["current:".len()..].trim().is_empty() => {
                    let name = t["current:".len()..].trim().to_string();
                    if set.currents.contains(&name) {
                        return Err(Error::invalid(format!(
                            "the current term current:{name} is named twice; name each current \
                             column once"
                        )));
                    }
                    set.currents.push(name)
                }
                other => {
                    return Err(Error::invalid(format!(
                        "unknown Tolles–Lawson term group '{other}'; use 18, 16, or a list of \
                         permanent, induced, induced5, eddy, eddy8, bias, current:NAME"
                    )))
                }
            }
        }
        if set.len() == 0 {
            return Err(Error::invalid(
                "the Tolles–Lawson term set is empty; name at least one group (default 18)",
            ));
        }
        Ok(set)
    }

    /// The column names in order, e.g. `u_x`, `induced_xy`, `eddy_zx`, `bias`, `current:cur_ac_hi`.
    pub fn names(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.permanent {
            out.extend(AXES.iter().map(|a| format!("u_{a}")));
        }
        let induced = match self.induced {
            Induced::None => 0,
            Induced::Five => 5,
            Induced::Six => 6,
        };
        out.extend(
            INDUCED[..induced]
                .iter()
                .map(|&(i, j)| format!("induced_{}{}", AXES[i], AXES[j])),
        );
        let eddy = match self.eddy {
            Eddy::None => 0,
            Eddy::Eight => 8,
            Eddy::Nine => 9,
        };
        out.extend((0..eddy).map(|n| format!("eddy_{}{}", AXES[n / 3], AXES[n % 3])));
        if self.bias {
            out.push("bias".into());
        }
        out.extend(self.currents.iter().map(|c| format!("current:{c}")));
        out
    }

    /// The number of columns.
    pub fn len(&self) -> usize {
        self.names().len()
    }

    /// The set's short description, e.g. `permanent 3 + induced 6 + eddy 9`.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if self.permanent {
            parts.push("permanent 3".to_string());
        }
        match self.induced {
            Induced::None => {}
            Induced::Five => parts.push("induced 5".into()),
            Induced::Six => parts.push("induced 6".into()),
        }
        match self.eddy {
            Eddy::None => {}
            Eddy::Eight => parts.push("eddy 8".into()),
            Eddy::Nine => parts.push("eddy 9".into()),
        }
        if self.bias {
            parts.push("bias".into());
        }
        for c in &self.currents {
            parts.push(format!("current {c}"));
        }
        parts.join(" + ")
    }
}

/// Per-sample central differences of a series, one-sided at the ends (MagNav.jl's `fdm`).
pub fn central_difference(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        2 => vec![x[1] - x[0]; 2],
        _ => {
            let mut d = Vec::with_capacity(n);
            d.push(x[1] - x[0]);
            d.extend((1..n - 1).map(|k| (x[k + 1] - x[k - 1]) / 2.0));
            d.push(x[n - 1] - x[n - 2]);
            d
        }
    }
}

/// The Tolles–Lawson columns, one `Vec` per term in [`TermSet::names`] order.
///
/// `b_body_nt` is the vector the direction cosines come from; `total_nt` the magnitude used in
/// the induced terms (`None`: `|b_body_nt|`, as MagNav.jl; a scalar magnetometer's reading gives
/// its "modified" TL); `currents` the values of `terms.currents`, in the same order.
pub fn columns(
    b_body_nt: &[Vector3<f64>],
    total_nt: Option<&[f64]>,
    terms: &TermSet,
    currents: &[&[f64]],
) -> Result<Vec<Vec<f64>>> {
    let n = b_body_nt.len();
    if total_nt.is_some_and(|t| t.len() != n) || currents.iter().any(|c| c.len() != n) {
        return Err(Error::invalid(format!(
            "the Tolles–Lawson inputs differ in length ({n} vector samples); align them first"
        )));
    }
    if currents.len() != terms.currents.len() {
        return Err(Error::invalid(format!(
            "{} current columns were named but {} given",
            terms.currents.len(),
            currents.len()
        )));
    }
    if let Some(k) = (0..n).find(|&k| {
        let b = b_body_nt[k];
        let t = total_nt.map_or(b.norm(), |t| t[k]);
        !(b.iter().all(|v| v.is_finite()) && t.is_finite() && t > 0.0 && b.norm() > 0.0)
    }) {
        return Err(Error::invalid(format!(
            "sample {k}: the field vector {:?} or its total field is not a finite, non-zero \
             number; drop or fill such samples before the Tolles–Lawson fit",
            b_body_nt[k].as_slice()
        )));
    }
    let comp = |i: usize| b_body_nt.iter().map(|b| b[i]).collect::<Vec<f64>>();
    let b = [comp(0), comp(1), comp(2)];
    let bt: Vec<f64> = match total_nt {
        Some(t) => t.to_vec(),
        None => b_body_nt.iter().map(|v| v.norm()).collect(),
    };
    let u: Vec<Vec<f64>> = (0..3)
        .map(|i| (0..n).map(|k| b[i][k] / bt[k]).collect())
        .collect();
    let mut out = Vec::with_capacity(terms.len());
    if terms.permanent {
        out.extend(u.iter().cloned());
    }
    let induced = match terms.induced {
        Induced::None => 0,
        Induced::Five => 5,
        Induced::Six => 6,
    };
    // `|B| u_i u_j / S` is written, as MagNav.jl computes it, `u_i B_j / S`.
    for &(i, j) in &INDUCED[..induced] {
        out.push((0..n).map(|k| u[i][k] * b[j][k] / BT_SCALE_NT).collect());
    }
    let eddy = match terms.eddy {
        Eddy::None => 0,
        Eddy::Eight => 8,
        Eddy::Nine => 9,
    };
    if eddy > 0 {
        let db = [
            central_difference(&b[0]),
            central_difference(&b[1]),
            central_difference(&b[2]),
        ];
        for m in 0..eddy {
            let (i, j) = (m / 3, m % 3);
            out.push((0..n).map(|k| u[i][k] * db[j][k] / BT_SCALE_NT).collect());
        }
    }
    if terms.bias {
        out.push(vec![1.0; n]);
    }
    out.extend(currents.iter().map(|c| c.to_vec()));
    Ok(out)
}

/// `Σ_j c_j a_j,k` for every sample.
pub fn interference(columns: &[Vec<f64>], coefficients: &[f64]) -> Vec<f64> {
    let n = columns.first().map_or(0, Vec::len);
    let mut out = vec![0.0; n];
    for (col, c) in columns.iter().zip(coefficients) {
        for (o, a) in out.iter_mut().zip(col) {
            *o += c * a;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_sets_have_magnav_and_deinterf_sizes() {
        assert_eq!(TermSet::default().len(), 18);
        assert_eq!(TermSet::parse("18").unwrap(), TermSet::default());
        assert_eq!(TermSet::parse("16").unwrap().len(), 16);
        let t = TermSet::parse("permanent,induced5,bias,current:cur_strb").unwrap();
        assert_eq!(
            t.names(),
            [
                "u_x",
                "u_y",
                "u_z",
                "induced_xx",
                "induced_xy",
                "induced_xz",
                "induced_yy",
                "induced_yz",
                "bias",
                "current:cur_strb"
            ]
        );
        assert!(TermSet::parse("wobble").is_err());
        assert!(TermSet::parse("18,current:").is_err());
        assert!(TermSet::parse("18,current:cur_strb,current:cur_strb").is_err());
        assert!(TermSet::parse("").is_err());
    }

    #[test]
    fn columns_follow_the_formulas() {
        let b: Vec<Vector3<f64>> = (0..5)
            .map(|k| {
                Vector3::new(
                    20_000.0 + 100.0 * k as f64,
                    -3000.0,
                    45_000.0 - 7.0 * (k * k) as f64,
                )
            })
            .collect();
        let cols = columns(&b, None, &TermSet::default(), &[]).unwrap();
        assert_eq!(cols.len(), 18);
        let k = 2;
        let (t, u) = (b[k].norm(), b[k] / b[k].norm());
        assert!((cols[0][k] - u.x).abs() < 1e-15);
        assert!((cols[4][k] - t * u.x * u.y / 5e4).abs() < 1e-15);
        // Eddy zx at k = 2: u_z (B_x[3] − B_x[1]) / 2 / S.
        assert!((cols[15][k] - u.z * 100.0 / 5e4).abs() < 1e-15);
        // One-sided at the first sample: u_z (B_z[1] − B_z[0]) / S.
        let u0 = b[0] / b[0].norm();
        assert!((cols[17][0] - u0.z * (-7.0) / 5e4).abs() < 1e-15);
        assert!(columns(&[Vector3::zeros()], None, &TermSet::default(), &[]).is_err());
    }

    #[test]
    fn central_difference_matches_magnav_at_the_ends() {
        assert_eq!(
            central_difference(&[1.0, 4.0, 9.0, 16.0]),
            vec![3.0, 4.0, 6.0, 7.0]
        );
        assert_eq!(central_difference(&[2.0]), vec![0.0]);
    }
}
