//! The normal equations of one candidate model, built from block statistics, and their solution.
//!
//! A candidate fixes the rung (the form of `L = A_sm⁻¹`), the regressors it uses, and whether it
//! refines the lag of each input and the reference rotation. With `Θ = [L | t | −M_1 … −M_m]`
//! acting on `z = [H_o − c; 1; r − c_r]` the residual of a sample is
//!
//! ```text
//! e = Θ z − y0 − Σ_ℓ δτ_ℓ [sample of input ℓ] y1 − δψ y2
//! ```
//!
//! linear in the unknowns `x = (φ_L, t, M, δτ, δψ)`, where `L = Θ0 + Σ φ_i E_i` runs over the
//! rung's basis (`offsets`: `L = I`, no `φ`; `scale`: the diagonal; `symmetric`: the diagonal
//! and the symmetric pairs; `full`: all nine entries). Each unknown multiplies a feature
//! `f_i = F_i z + Σ_q γ_iq y_q` with a sparse `F_i`, so every inner product `⟨f_i, f_j⟩` is a
//! combination of the block sums `Σ z zᵀ`, `Σ y zᵀ`, `Σ yᵀy` and the normal equations of any
//! candidate, on any set of blocks, cost nothing more than those sums. The solve scales the
//! normal matrix to unit diagonal and uses a Cholesky factorisation.
//!
//! Parameters follow from `Θ`: `M_j = −Θ_{·,4+j}`, `P = L c − t − Σ M_j c_j`, `A_sm = L⁻¹`,
//! `H_p = A_sm P`, `K_j = A_sm M_j`. Standard errors come from `σ² N⁻¹`, `σ²` the residual
//! variance per component, propagated by numerical differentiation of that map.

use super::stats::{BlockStats, MAX_D, MAX_REGRESSORS};
use crate::model::Rung;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// What a candidate estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    pub rung: Rung,
    /// Indices into the configuration's regressor set.
    pub regressors: Vec<usize>,
    /// Refine the lag of each input.
    pub lag: bool,
    /// Refine the reference rotation.
    pub yaw: bool,
}

/// A feature: `F z + Σ_q γ_q y_q`, restricted to one input for the lag features.
#[derive(Debug, Clone)]
struct Feature {
    /// Entries `(row a, column p, coefficient)` of `F`.
    f: Vec<(usize, usize, f64)>,
    gamma: [f64; 3],
    only_input: Option<usize>,
}

/// What one unknown of `x` is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unknown {
    /// An entry (or a symmetric pair) of `L`.
    L(usize, usize),
    /// Row `a` of the intercept `t`.
    T(usize),
    /// Row `a` of the coefficient column of regressor slot `j` (`−M_j`).
    N(usize, usize),
    /// The lag correction of input `ℓ`, s.
    Lag(usize),
    /// The reference rotation correction, rad.
    Yaw,
}

/// The design of a candidate: its unknowns and features.
#[derive(Debug, Clone)]
pub struct Design {
    pub spec: Spec,
    pub unknowns: Vec<Unknown>,
    features: Vec<Feature>,
    target: Feature,
}

impl Design {
    pub fn new(spec: &Spec, inputs: usize) -> Design {
        let mut unknowns = Vec::new();
        let mut features = Vec::new();
        let mut push = |u: Unknown, f: Vec<(usize, usize, f64)>, gamma: [f64; 3], only| {
            unknowns.push(u);
            features.push(Feature {
                f,
                gamma,
                only_input: only,
            });
        };
        let l_entries: Vec<(usize, usize)> = match spec.rung {
            Rung::Offsets => vec![],
            Rung::Scale => vec![(0, 0), (1, 1), (2, 2)],
            Rung::Symmetric => vec![(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)],
            Rung::Full => (0..3).flat_map(|a| (0..3).map(move |b| (a, b))).collect(),
        };
        for (a, b) in l_entries {
            let f = if spec.rung == Rung::Symmetric && a != b {
                vec![(a, b, 1.0), (b, a, 1.0)]
            } else {
                vec![(a, b, 1.0)]
            };
            push(Unknown::L(a, b), f, [0.0; 3], None);
        }
        for a in 0..3 {
            push(Unknown::T(a), vec![(a, 3, 1.0)], [0.0; 3], None);
        }
        for &j in &spec.regressors {
            for a in 0..3 {
                push(Unknown::N(j, a), vec![(a, 4 + j, 1.0)], [0.0; 3], None);
            }
        }
        if spec.lag {
            for l in 0..inputs {
                push(Unknown::Lag(l), vec![], [0.0, -1.0, 0.0], Some(l));
            }
        }
        if spec.yaw {
            push(Unknown::Yaw, vec![], [0.0, 0.0, -1.0], None);
        }
        // Target y0 − Θ0 z, with Θ0 = [I | 0] for the offsets rung.
        let theta0: Vec<(usize, usize, f64)> = if spec.rung == Rung::Offsets {
            (0..3).map(|a| (a, a, -1.0)).collect()
        } else {
            vec![]
        };
        Design {
            spec: spec.clone(),
            unknowns,
            features,
            target: Feature {
                f: theta0,
                gamma: [1.0, 0.0, 0.0],
                only_input: None,
            },
        }
    }

    pub fn len(&self) -> usize {
        self.unknowns.len()
    }

    /// The normal equations of one block: `N`, `g` and `⟨T, T⟩`.
    pub fn block_normal(&self, b: &BlockStats) -> Normal {
        let p = self.features.len();
        let mut n = DMatrix::zeros(p, p);
        let mut g = DVector::zeros(p);
        let active = |f: &Feature| f.only_input.is_none_or(|l| l == b.input);
        for i in 0..p {
            let fi = &self.features[i];
            if !active(fi) {
                continue;
            }
            for j in i..p {
                let fj = &self.features[j];
                if !active(fj) {
                    continue;
                }
                let v = inner(fi, fj, b);
                n[(i, j)] = v;
                n[(j, i)] = v;
            }
            g[i] = inner(fi, &self.target, b);
        }
        Normal {
            n,
            g,
            tt: inner(&self.target, &self.target, b),
            count: b.n,
        }
    }
}

fn inner(a: &Feature, b: &Feature, s: &BlockStats) -> f64 {
    let mut v = 0.0;
    for &(ra, pa, ca) in &a.f {
        for &(rb, pb, cb) in &b.f {
            if ra == rb {
                v += ca * cb * s.szz(pa, pb);
            }
        }
        for q in 0..3 {
            if b.gamma[q] != 0.0 {
                v += ca * b.gamma[q] * s.syz(q, ra, pa);
            }
        }
    }
    for &(rb, pb, cb) in &b.f {
        for q in 0..3 {
            if a.gamma[q] != 0.0 {
                v += cb * a.gamma[q] * s.syz(q, rb, pb);
            }
        }
    }
    for q in 0..3 {
        for r in 0..3 {
            if a.gamma[q] != 0.0 && b.gamma[r] != 0.0 {
                v += a.gamma[q] * b.gamma[r] * s.syy[q][r];
            }
        }
    }
    v
}

/// Normal equations `N x = g` with the target's squared norm `⟨T, T⟩`, so that the residual
/// sum of squares of any `x` is `⟨T,T⟩ − 2 xᵀg + xᵀ N x`.
#[derive(Debug, Clone)]
pub struct Normal {
    pub n: DMatrix<f64>,
    pub g: DVector<f64>,
    pub tt: f64,
    /// Σ w of the samples behind it.
    pub count: f64,
}

impl Normal {
    pub fn zeros(p: usize) -> Normal {
        Normal {
            n: DMatrix::zeros(p, p),
            g: DVector::zeros(p),
            tt: 0.0,
            count: 0.0,
        }
    }

    pub fn add(&mut self, o: &Normal) {
        self.n += &o.n;
        self.g += &o.g;
        self.tt += o.tt;
        self.count += o.count;
    }

    /// The residual sum of squares of `x` on these samples.
    pub fn rss(&self, x: &DVector<f64>) -> f64 {
        (self.tt - 2.0 * x.dot(&self.g) + (x.transpose() * &self.n * x)[(0, 0)]).max(0.0)
    }
}

/// The solution of a candidate's normal equations.
#[derive(Debug, Clone)]
pub struct Solution {
    pub x: DVector<f64>,
    /// `N⁻¹` (unscaled), for the covariance.
    pub n_inv: DMatrix<f64>,
    /// Unknowns whose feature never varied (zero diagonal); they are held at zero.
    pub inactive: Vec<usize>,
}

/// Solves `N x = g` after scaling to unit diagonal. `ridge` adds that fraction of each diagonal
/// (0 for an honest solve; a tiny value keeps the robust weighting model defined on data that
/// cannot determine it). `None` when the system is singular.
pub fn solve(normal: &Normal, ridge: f64) -> Option<Solution> {
    let p = normal.g.len();
    let max_diag = (0..p).map(|i| normal.n[(i, i)]).fold(0.0, f64::max);
    let inactive: Vec<usize> = (0..p)
        .filter(|&i| !(normal.n[(i, i)] > 1e-24 * max_diag.max(1e-300)))
        .collect();
    let active: Vec<usize> = (0..p).filter(|i| !inactive.contains(i)).collect();
    let q = active.len();
    let d: Vec<f64> = active
        .iter()
        .map(|&i| 1.0 / normal.n[(i, i)].sqrt())
        .collect();
    let mut a = DMatrix::from_fn(q, q, |r, c| normal.n[(active[r], active[c])] * d[r] * d[c]);
    for r in 0..q {
        a[(r, r)] += ridge;
    }
    let rhs = DVector::from_fn(q, |r, _| normal.g[active[r]] * d[r]);
    let chol = nalgebra::Cholesky::new(a)?;
    let y = chol.solve(&rhs);
    let inv = chol.inverse();
    let mut x = DVector::zeros(p);
    let mut n_inv = DMatrix::zeros(p, p);
    for r in 0..q {
        x[active[r]] = y[r] * d[r];
        for c in 0..q {
            n_inv[(active[r], active[c])] = inv[(r, c)] * d[r] * d[c];
        }
    }
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Solution { x, n_inv, inactive })
}

/// The physical parameters of a solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    pub l: Matrix3<f64>,
    /// Intercept `t` of `Θ`.
    pub t: Vector3<f64>,
    /// `M_j` per regressor slot of the candidate, in the candidate's order.
    pub m: Vec<Vector3<f64>>,
    pub d_lag_s: Vec<f64>,
    pub d_yaw_rad: f64,
}

impl Design {
    /// `Θ` and the nuisance corrections of `x`.
    pub fn params(&self, x: &DVector<f64>, inputs: usize) -> Params {
        let mut l = if self.spec.rung == Rung::Offsets {
            Matrix3::identity()
        } else {
            Matrix3::zeros()
        };
        let mut t = Vector3::zeros();
        let mut n = [Vector3::zeros(); MAX_REGRESSORS];
        let mut d_lag_s = vec![0.0; inputs];
        let mut d_yaw_rad = 0.0;
        for (i, u) in self.unknowns.iter().enumerate() {
            let v = x[i];
            match *u {
                Unknown::L(a, b) => {
                    l[(a, b)] = v;
                    if self.spec.rung == Rung::Symmetric {
                        l[(b, a)] = v;
                    }
                }
                Unknown::T(a) => t[a] = v,
                Unknown::N(j, a) => n[j][a] = v,
                Unknown::Lag(k) => d_lag_s[k] = v,
                Unknown::Yaw => d_yaw_rad = v,
            }
        }
        Params {
            l,
            t,
            m: self.spec.regressors.iter().map(|&j| -n[j]).collect(),
            d_lag_s,
            d_yaw_rad,
        }
    }
}

impl Params {
    /// `Θ z`, the compensated body field of a sample (`z` as in the statistics).
    #[inline]
    pub fn compensate(&self, z: &[f64; MAX_D], slots: &[usize]) -> Vector3<f64> {
        let mut v = self.l * Vector3::new(z[0], z[1], z[2]) + self.t;
        for (m, &j) in self.m.iter().zip(slots) {
            v -= m * z[4 + j];
        }
        v
    }

    /// `(A_sm, H_p, K_j)` with the centres of the statistics.
    pub fn physical(
        &self,
        centre_nt: &Vector3<f64>,
        centre_r: &[f64],
        slots: &[usize],
    ) -> Option<(Matrix3<f64>, Vector3<f64>, Vec<Vector3<f64>>)> {
        let a = self.l.try_inverse()?;
        let mut p = self.l * centre_nt - self.t;
        for (m, &j) in self.m.iter().zip(slots) {
            p -= m * centre_r[j];
        }
        let h_p = a * p;
        let k = self.m.iter().map(|m| a * m).collect();
        Some((a, h_p, k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::stats::Sample;

    /// A noise-free linear problem: the solve must reproduce Θ exactly for every rung whose form
    /// contains the truth.
    #[test]
    fn every_rung_recovers_a_symmetric_truth() {
        let l_true = Matrix3::new(0.95, 0.01, -0.02, 0.01, 1.03, 0.015, -0.02, 0.015, 0.98);
        let t_true = Vector3::new(120.0, -80.0, 35.0);
        let mut b = BlockStats::new(0, 0, 0, 5, Vector3::zeros());
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..200 {
            let mut z = [0.0; MAX_D];
            for p in 0..3 {
                z[p] = 40000.0 * rnd();
            }
            z[3] = 1.0;
            z[4] = 20.0 * rnd();
            let m = Vector3::new(5.0, -2.0, 9.0);
            let y0 = l_true * Vector3::new(z[0], z[1], z[2]) + t_true - m * z[4];
            let s = Sample {
                z,
                y: [y0, Vector3::zeros(), Vector3::zeros()],
                down_body: Vector3::z(),
                f_nt: y0.norm(),
                dir: y0.normalize(),
                h_nt: Vector3::zeros(),
            };
            b.add(&s, 1.0, 1);
        }
        b.finish();
        for rung in [Rung::Symmetric, Rung::Full] {
            let design = Design::new(
                &Spec {
                    rung,
                    regressors: vec![0],
                    lag: false,
                    yaw: false,
                },
                1,
            );
            let normal = design.block_normal(&b);
            let sol = solve(&normal, 0.0).unwrap();
            let p = design.params(&sol.x, 1);
            assert!((p.l - l_true).abs().max() < 1e-12, "{rung:?}");
            assert!((p.t - t_true).abs().max() < 1e-7);
            assert!((p.m[0] - Vector3::new(5.0, -2.0, 9.0)).abs().max() < 1e-9);
            assert!(normal.rss(&sol.x) < 1e-6 * normal.tt.sqrt());
        }
    }
}
