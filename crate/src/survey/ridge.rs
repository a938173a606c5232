//! Ridge regression for the Tolles–Lawson coefficients, with λ given or chosen by contiguous-block
//! cross-validation.
//!
//! ## Equation
//! `c = (AᵀA + λI)⁻¹ Aᵀy`, MagNav.jl's `linreg(y, A; λ)`. With a **given** λ the columns are used
//! as they are (so a MagNav.jl setting such as λ = 0.025 means the same here). With λ **chosen**
//! (the default) the columns are first divided by their standard deviations `s_j` (as deinterf
//! does), so that one λ shrinks every term alike: MagNav.jl's eddy columns are about 50 times
//! smaller than the others and a fixed λ on them shrinks the eddy coefficients far more. The
//! grid is `10^-6 … 10^6` in steps of half a decade; each candidate is scored by the squared error
//! it leaves on `K` contiguous blocks of samples, each predicted by the fit to the other blocks.
//! Blocks are contiguous because neighbouring filtered samples are strongly correlated: a random
//! split would predict each sample from its neighbours and always prefer the smallest λ. The
//! chosen λ is reported on the standardised scale; the coefficients are returned on the columns'
//! own scale, `c_j = c'_j / s_j`.
//!
//! Every Gram matrix is accumulated once per block, `AᵀA = Σ_b A_bᵀA_b`, so the search costs one
//! pass over the data and `K × grid` small solves.

use crate::error::{Error, ErrorKind, Result};
use nalgebra::{DMatrix, DVector};

/// How λ is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lambda {
    /// This λ on the raw columns (MagNav.jl's convention).
    Fixed(f64),
    /// Chosen by contiguous-block cross-validation on standardised columns.
    Auto,
}

impl Lambda {
    /// Parses `auto` or a non-negative number.
    pub fn parse(text: &str) -> Result<Lambda> {
        if text.trim() == "auto" {
            return Ok(Lambda::Auto);
        }
        match text.trim().parse::<f64>() {
            Ok(v) if v >= 0.0 && v.is_finite() => Ok(Lambda::Fixed(v)),
            _ => Err(Error::invalid(format!(
                "the ridge parameter must be 'auto' or a non-negative number, not '{text}'"
            ))),
        }
    }
}

/// The result of a ridge fit.
#[derive(Debug, Clone, PartialEq)]
pub struct RidgeFit {
    /// On the columns' own scale.
    pub coefficients: Vec<f64>,
    /// The λ used; on the standardised columns when `standardised`.
    pub lambda: f64,
    pub standardised: bool,
    /// Cross-validated mean squared error per grid value (`Auto` only): `(λ, mse)`.
    pub validation: Vec<(f64, f64)>,
}

/// The number of contiguous blocks of the cross-validation.
pub const FOLDS: usize = 10;

/// The λ grid of the cross-validation: `10^-6 … 10^6`, half a decade apart.
pub fn lambda_grid() -> Vec<f64> {
    (0..=24)
        .map(|i| 10f64.powf(-6.0 + 0.5 * i as f64))
        .collect()
}

/// Sums of one block: `AᵀA`, `Aᵀy`, `yᵀy`.
struct Moments {
    gram: DMatrix<f64>,
    aty: DVector<f64>,
    yty: f64,
}

fn moments(
    columns: &[Vec<f64>],
    scale: &[f64],
    y: &[f64],
    range: std::ops::Range<usize>,
) -> Moments {
    let p = columns.len();
    let mut gram = DMatrix::zeros(p, p);
    let mut aty = DVector::zeros(p);
    let mut row = vec![0.0; p];
    let mut yty = 0.0;
    for k in range {
        for (j, col) in columns.iter().enumerate() {
            row[j] = col[k] / scale[j];
        }
        let yk = y[k];
        yty += yk * yk;
        for i in 0..p {
            aty[i] += row[i] * yk;
            for j in i..p {
                gram[(i, j)] += row[i] * row[j];
            }
        }
    }
    for i in 0..p {
        for j in 0..i {
            gram[(i, j)] = gram[(j, i)];
        }
    }
    Moments { gram, aty, yty }
}

fn solve(gram: &DMatrix<f64>, aty: &DVector<f64>, lambda: f64) -> Option<DVector<f64>> {
    let p = gram.nrows();
    let m = gram + DMatrix::identity(p, p) * lambda;
    match m.clone().cholesky() {
        Some(c) => Some(c.solve(aty)),
        None => m.lu().solve(aty),
    }
    .filter(|c| c.iter().all(|v| v.is_finite()))
}

/// Fits `y ≈ A c` by ridge regression; `columns` are the columns of `A`.
pub fn ridge(columns: &[Vec<f64>], y: &[f64], lambda: Lambda) -> Result<RidgeFit> {
    let p = columns.len();
    let n = y.len();
    if p == 0 || columns.iter().any(|c| c.len() != n) {
        return Err(Error::invalid(format!(
            "the ridge regression needs columns as long as the measurement ({n} samples)"
        )));
    }
    if n < p.max(FOLDS) * 2 {
        return Err(Error::new(
            ErrorKind::TooFewSamples,
            format!(
                "{n} samples are too few to fit {p} Tolles–Lawson terms; at least {} are needed",
                p.max(FOLDS) * 2
            ),
        ));
    }
    let singular = || {
        Error::new(
            ErrorKind::Singular,
            "the Tolles–Lawson columns are linearly dependent on these samples (no manoeuvres, \
             or a constant column); fit on a calibration box or give λ > 0",
        )
    };
    match lambda {
        Lambda::Fixed(l) => {
            let m = moments(columns, &vec![1.0; p], y, 0..n);
            let c = solve(&m.gram, &m.aty, l).ok_or_else(singular)?;
            Ok(RidgeFit {
                coefficients: c.iter().copied().collect(),
                lambda: l,
                standardised: false,
                validation: Vec::new(),
            })
        }
        Lambda::Auto => {
            let scale: Vec<f64> = columns
                .iter()
                .map(|c| {
                    let mean = c.iter().sum::<f64>() / n as f64;
                    let var = c.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
                    if var > 0.0 {
                        var.sqrt()
                    } else {
                        1.0
                    }
                })
                .collect();
            let blocks: Vec<Moments> = (0..FOLDS)
                .map(|b| moments(columns, &scale, y, b * n / FOLDS..(b + 1) * n / FOLDS))
                .collect();
            let mut gram = DMatrix::zeros(p, p);
            let mut aty = DVector::zeros(p);
            for b in &blocks {
                gram += &b.gram;
                aty += &b.aty;
            }
            let mut validation = Vec::new();
            for l in lambda_grid() {
                let mut sse = 0.0;
                let mut ok = true;
                for b in &blocks {
                    match solve(&(&gram - &b.gram), &(&aty - &b.aty), l) {
                        Some(c) => {
                            sse += b.yty - 2.0 * c.dot(&b.aty) + c.dot(&(&b.gram * &c));
                        }
                        None => ok = false,
                    }
                }
                if ok {
                    validation.push((l, sse / n as f64));
                }
            }
            let &(best, _) = validation
                .iter()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .ok_or_else(singular)?;
            let c = solve(&gram, &aty, best).ok_or_else(singular)?;
            Ok(RidgeFit {
                coefficients: c.iter().zip(&scale).map(|(c, s)| c / s).collect(),
                lambda: best,
                standardised: true,
                validation,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn problem(noise: f64) -> (Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
        let mut rng = Rng::new(7);
        let n = 2000;
        let truth = vec![3.0, -2.0, 0.5];
        let cols: Vec<Vec<f64>> = (0..3)
            .map(|j| {
                (0..n)
                    .map(|k| ((k as f64) * 0.01 * (j + 1) as f64).sin() * 10f64.powi(-(j as i32)))
                    .collect()
            })
            .collect();
        let y = (0..n)
            .map(|k| (0..3).map(|j| truth[j] * cols[j][k]).sum::<f64>() + noise * rng.normal())
            .collect();
        (cols, y, truth)
    }

    #[test]
    fn fixed_zero_is_least_squares_and_auto_stays_close_on_clean_data() {
        let (cols, y, truth) = problem(0.0);
        let fit = ridge(&cols, &y, Lambda::Fixed(0.0)).unwrap();
        for (c, t) in fit.coefficients.iter().zip(&truth) {
            assert!((c - t).abs() < 1e-9, "{c} vs {t}");
        }
        let auto = ridge(&cols, &y, Lambda::Auto).unwrap();
        assert!(auto.lambda <= 1e-4, "{}", auto.lambda);
        for (c, t) in auto.coefficients.iter().zip(&truth) {
            assert!((c - t).abs() < 1e-4, "{c} vs {t}");
        }
    }

    #[test]
    fn a_large_fixed_lambda_shrinks() {
        let (cols, y, _) = problem(0.01);
        let fit = ridge(&cols, &y, Lambda::Fixed(1e9)).unwrap();
        assert!(fit.coefficients.iter().all(|c| c.abs() < 1e-3));
        assert!(Lambda::parse("-1").is_err());
        assert_eq!(Lambda::parse("auto").unwrap(), Lambda::Auto);
    }

    #[test]
    fn dependent_columns_without_ridge_are_refused() {
        let cols = vec![vec![1.0; 100], vec![2.0; 100]];
        let y = vec![1.0; 100];
        assert!(ridge(&cols, &y, Lambda::Fixed(0.0)).is_err());
    }
}
