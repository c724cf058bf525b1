//! Recursive least squares with exponential forgetting (Eq 72), vector observations.
//!
//! Numerical choices: the recursion is run in information form, `Y = P^-1`:
//! `Y(k+1) = lambda Y(k) + A^T A` and `theta += Y(k+1)^-1 A^T (b - A theta)`, which is
//! Eq 72 exactly (`K = P(k+1) A^T = P A^T (lambda I + A P A^T)^-1` by the matrix
//! inversion lemma) but, being a sum of positive semi-definite terms solved by Cholesky,
//! can never lose symmetry or definiteness, and does not suffer the cancellation that a
//! huge `P0` causes in `P - K A P`. It runs in coordinates scaled by `D = sqrt(diag P0)`
//! (`theta = D theta~`, `A~ = A D`, so `Y~0 = I`), so parameters of very different units
//! share one numerical range. Windup guard ("stabilized forgetting", Kulhavý & Zarrop
//! 1993, on by default): `(1 - lambda) P0^-1` is added at every step, so in directions the
//! data do not excite `P` stays at `P0` instead of growing as `lambda^-k`; with
//! `lambda = 1` it adds nothing. Cost `O(p^3)` per update (p is at most 10 here).
//! See docs/design.md section 4.

use super::util::{Counters, all_finite, initial_theta, symmetrize};
use super::{Estimator, Solver, Update};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// How the initial covariance `P0` is chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialCovariance {
    /// `P0 = delta * I`.
    Scaled(f64),
    /// `P0 = diag(values)` (length `dim`).
    Diagonal(Vec<f64>),
    /// Unit-aware: `P0_jj = factor / (mean squared entry of column j of the first accepted
    /// block)`, so every parameter starts `factor` times less informed than one row.
    /// Columns that are zero there use the mean over the others (or 1).
    Auto {
        /// The ratio `delta` of prior uncertainty to one row's information. Default 1e6.
        factor: f64,
    },
}

impl InitialCovariance {
    /// Builds `P0` for `dim` parameters, using `a` (the first block) for [`Self::Auto`].
    /// Non-positive or non-finite entries fall back to 1e6.
    pub fn build(&self, dim: usize, a: &DMatrix<f64>) -> DMatrix<f64> {
        let ok = |v: f64| if v.is_finite() && v > 0.0 { v } else { 1e6 };
        let diag: Vec<f64> = match self {
            InitialCovariance::Scaled(d) => vec![ok(*d); dim],
            InitialCovariance::Diagonal(v) if v.len() == dim => v.iter().map(|x| ok(*x)).collect(),
            InitialCovariance::Diagonal(_) => vec![1e6; dim],
            InitialCovariance::Auto { factor } => {
                let r = a.nrows().max(1) as f64;
                let e: Vec<f64> = (0..dim.min(a.ncols()))
                    .map(|j| a.column(j).norm_squared() / r)
                    .chain(std::iter::repeat(0.0))
                    .take(dim)
                    .collect();
                let nz: Vec<f64> = e.iter().copied().filter(|x| *x > 0.0).collect();
                let mean = if nz.is_empty() {
                    1.0
                } else {
                    nz.iter().sum::<f64>() / nz.len() as f64
                };
                e.iter()
                    .map(|x| ok(ok(*factor) / if *x > 0.0 { *x } else { mean }))
                    .collect()
            }
        };
        DMatrix::from_diagonal(&DVector::from_vec(diag))
    }
}

/// Settings of [`Rls`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlsConfig {
    /// Forgetting factor in (0, 1]; 1 = no forgetting. Default 0.999 (Table 5, step 1).
    pub lambda: f64,
    /// Initial covariance. Default `Auto { factor: 1e6 }`.
    pub initial_covariance: InitialCovariance,
    /// Initial estimate (length `dim`); `None` = zeros. Default `None`.
    pub theta0: Option<Vec<f64>>,
    /// Windup guard: add `(1 - lambda) P0^-1` to the information at every step, so
    /// `P <= P0` always (see the module docs). Default true.
    pub stabilized_forgetting: bool,
}

impl Default for RlsConfig {
    fn default() -> Self {
        Self {
            lambda: 0.999,
            initial_covariance: InitialCovariance::Auto { factor: 1e6 },
            theta0: None,
            stabilized_forgetting: true,
        }
    }
}

impl RlsConfig {
    /// Table 5, step 1: lambda = 0.999.
    pub fn paper_step1() -> Self {
        Self {
            lambda: 0.999,
            ..Self::default()
        }
    }
    /// Table 5, step 2: lambda = 0.9995.
    pub fn paper_step2() -> Self {
        Self {
            lambda: 0.9995,
            ..Self::default()
        }
    }
}

/// Recursive least squares (Eq 72); see the module docs for the numerical safeguards.
#[derive(Debug, Clone)]
pub struct Rls {
    cfg: RlsConfig,
    dim: usize,
    theta: DVector<f64>,
    /// Scaled information `D P^-1 D` and the scales `D = sqrt(diag P0)`.
    y: Option<(DMatrix<f64>, DVector<f64>)>,
    counters: Counters,
}

impl Rls {
    /// A fresh estimator; `P0` is built at the first accepted block.
    pub fn new(dim: usize, cfg: RlsConfig) -> Self {
        let theta = initial_theta(dim, &cfg.theta0);
        Self {
            cfg,
            dim,
            theta,
            y: None,
            counters: Counters::default(),
        }
    }

    /// The covariance `P = D Y~^-1 D` (`None` before the first accepted block).
    pub fn covariance(&self) -> Option<DMatrix<f64>> {
        let (ps, d) = (self.scaled_covariance()?, &self.y.as_ref()?.1);
        Some(DMatrix::from_fn(self.dim, self.dim, |i, j| {
            d[i] * ps[(i, j)] * d[j]
        }))
    }

    /// The covariance in the scaled coordinates, `Y~^-1` (`P0` maps to the identity).
    pub fn scaled_covariance(&self) -> Option<DMatrix<f64>> {
        let (y, _) = self.y.as_ref()?;
        let mut p = y.clone().cholesky()?.inverse();
        symmetrize(&mut p);
        Some(p)
    }

    /// The information matrix in the scaled coordinates, `Y~ = D P^-1 D`.
    pub fn scaled_information(&self) -> Option<&DMatrix<f64>> {
        self.y.as_ref().map(|(y, _)| y)
    }

    /// Replaces the estimate (ignored unless finite and of length `dim`).
    pub fn set_estimate(&mut self, theta: &DVector<f64>) {
        if theta.len() == self.dim && theta.iter().all(|x| x.is_finite()) {
            self.theta.copy_from(theta);
        }
    }

    /// Forgets the covariance: `P0` is rebuilt from the next accepted block.
    pub fn reset_covariance(&mut self) {
        self.y = None;
    }

    /// One step of Eq 72 on a validated block, in information form and scaled
    /// coordinates; leaves the state unchanged if anything non-finite comes out.
    fn step(&mut self, a: &DMatrix<f64>, b: &DVector<f64>) {
        let (y, d) = match self.y.take() {
            Some(yd) => yd,
            None => {
                let p0 = self.cfg.initial_covariance.build(self.dim, a);
                (
                    DMatrix::identity(self.dim, self.dim),
                    p0.diagonal().map(f64::sqrt),
                )
            }
        };
        let lambda = if self.cfg.lambda > 0.0 && self.cfg.lambda <= 1.0 {
            self.cfg.lambda
        } else {
            1.0
        };
        let a_s = DMatrix::from_fn(a.nrows(), self.dim, |i, j| a[(i, j)] * d[j]);
        let mut y_new = &y * lambda + a_s.transpose() * &a_s;
        if self.cfg.stabilized_forgetting {
            for i in 0..self.dim {
                y_new[(i, i)] += 1.0 - lambda;
            }
        }
        symmetrize(&mut y_new);
        let theta_s = self.theta.component_div(&d);
        let step = y_new
            .clone()
            .cholesky()
            .map(|ch| ch.solve(&(a_s.transpose() * (b - &a_s * &theta_s))));
        match step {
            Some(dt) if all_finite(dt.as_slice()) && all_finite(y_new.as_slice()) => {
                self.theta = (theta_s + dt).component_mul(&d);
                self.y = Some((y_new, d));
            }
            _ => self.y = Some((y, d)),
        }
    }
}

impl Estimator for Rls {
    fn name(&self) -> &'static str {
        "rls"
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        if let Err(u) = self.counters.check(self.dim, t, a, b) {
            return u;
        }
        let residual = b - a * &self.theta;
        self.step(a, b);
        self.counters.accept(residual, None)
    }
    fn estimate(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn active_solver(&self) -> Solver {
        Solver::Rls
    }
    fn counts(&self) -> (u64, u64) {
        self.counters.pair()
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::super::{BatchLs, LsConfig};
    use super::*;

    #[test]
    fn rls_without_forgetting_equals_batch_ls() {
        let th = theta4();
        let cfg = RlsConfig {
            lambda: 1.0,
            initial_covariance: InitialCovariance::Auto { factor: 1e14 },
            ..RlsConfig::default()
        };
        let mut rls = Rls::new(4, cfg);
        let mut ls = BatchLs::new(4, LsConfig::default());
        let scale = [1e-2, 1.0, 30.0, 1.0];
        for (k, (a, b)) in blocks(&mut rng(3), 400, 3, &th, Some(&scale), 0.1)
            .iter()
            .enumerate()
        {
            let u1 = rls.update(k as f64, a, b);
            let u2 = ls.update(k as f64, a, b);
            assert_eq!(u1.residual.len(), 3);
            if k > 10 {
                assert!((u1.residual - u2.residual).norm() < 1e-6 * b.norm().max(1.0));
            }
        }
        let (e1, e2) = (rls.estimate(), ls.estimate());
        let rel = (&e1 - &e2).component_div(&e2).abs().max();
        assert!(rel < 1e-9, "rls {e1} ls {e2} rel {rel:e}");
        assert!(rel_err(&e2, &th) > 1e-4, "noise must make LS inexact");
    }

    #[test]
    fn noise_free_rls_converges_exactly() {
        let th = theta4();
        let mut rls = Rls::new(4, RlsConfig::paper_step1());
        for (a, b) in blocks(&mut rng(4), 200, 3, &th, None, 0.0) {
            rls.update(0.0, &a, &b);
        }
        // Exact up to the prior's pull, about 1 / (factor * rows) = 2e-9.
        assert!(rel_err(&rls.estimate(), &th) < 1e-8, "{}", rls.estimate());
    }

    #[test]
    fn covariance_stays_spd_and_bounded_on_poor_excitation() {
        // 10^5 updates, lambda < 1, and only the first two directions excited, weakly
        // coupled into the third; the fourth is never excited at all.
        let th = theta4();
        let mut rls = Rls::new(
            4,
            RlsConfig {
                lambda: 0.99,
                ..RlsConfig::default()
            },
        );
        let mut g = rng(5);
        let data = blocks(&mut g, 1000, 1, &th, Some(&[1.0, 1.0, 1e-6, 0.0]), 1e-3);
        for k in 0..100_000 {
            let (a, b) = &data[k % data.len()];
            rls.update(k as f64, a, b);
            if k % 10_000 == 0 || k == 99_999 {
                let p = rls.covariance().unwrap();
                assert!((&p - p.transpose()).abs().max() <= 1e-12 * p.abs().max());
                assert!(p.clone().cholesky().is_some(), "P not SPD at {k}");
                assert!(
                    rls.scaled_information()
                        .unwrap()
                        .clone()
                        .cholesky()
                        .is_some()
                );
                let ps = rls.scaled_covariance().unwrap();
                let eig = ps.clone().symmetric_eigen().eigenvalues;
                assert!(eig.min() > 0.0, "{eig}");
                assert!(ps.trace() <= 4.0 * (1.0 + 1e-12), "{}", ps.trace());
            }
        }
        let e = rls.estimate();
        assert!(e.iter().all(|x| x.is_finite()));
        assert!(
            (e[0] - th[0]).abs() < 1e-2 && (e[1] - th[1]).abs() < 1e-2,
            "{e}"
        );
    }

    #[test]
    fn initial_covariance_variants() {
        let a = DMatrix::from_row_slice(2, 3, &[2.0, 0.0, 10.0, 2.0, 0.0, 10.0]);
        let p = InitialCovariance::Auto { factor: 100.0 }.build(3, &a);
        assert_eq!(p[(0, 0)], 25.0);
        assert!((p[(1, 1)] - 100.0 / 52.0).abs() < 1e-12);
        assert_eq!(p[(2, 2)], 1.0);
        let p = InitialCovariance::Scaled(-1.0).build(2, &a);
        assert_eq!(p[(1, 1)], 1e6);
        let p = InitialCovariance::Diagonal(vec![1.0, 2.0]).build(2, &a);
        assert_eq!(p[(1, 1)], 2.0);
    }
}
