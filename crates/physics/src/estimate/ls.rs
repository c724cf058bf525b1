//! Batch least squares over all data so far, by accumulated normal equations.
//! See docs/design.md section 4.

use super::util::{Counters, all_finite, symmetrize};
use super::{Estimator, Solver, Update};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Settings of [`BatchLs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LsConfig {
    /// Relative singular-value tolerance of the pseudo-inverse fallback (of the
    /// Jacobi-scaled normal matrix): directions below `rcond * sigma_max` are dropped.
    /// Default 1e-12.
    pub rcond: f64,
}

impl Default for LsConfig {
    fn default() -> Self {
        Self { rcond: 1e-12 }
    }
}

/// Solves `n theta = r` for a symmetric positive semi-definite `n` without ever returning
/// NaN or infinity.
///
/// The system is first Jacobi-scaled (`D n D`, `D = diag(1/sqrt(n_jj))`) so that
/// parameters of different units do not fake ill-conditioning; parameters whose column
/// is all zero get 0. Cholesky is tried first and accepted when its pivots satisfy
/// `min l_jj^2 > rcond * max l_jj^2`; otherwise (rank-deficient or nearly so) the
/// minimum-norm SVD pseudo-inverse solution with relative tolerance `rcond` is used.
/// Returns zeros when the shapes disagree or nothing is finite.
pub fn solve_normal_equations(n: &DMatrix<f64>, r: &DVector<f64>, rcond: f64) -> DVector<f64> {
    let p = r.len();
    if n.nrows() != p || n.ncols() != p {
        return DVector::zeros(p);
    }
    let d = DVector::from_fn(p, |j, _| {
        let v = n[(j, j)];
        if v.is_finite() && v > f64::MIN_POSITIVE {
            1.0 / v.sqrt()
        } else {
            0.0
        }
    });
    let mut ns = DMatrix::from_fn(p, p, |i, j| d[i] * n[(i, j)] * d[j]);
    symmetrize(&mut ns);
    let rs = r.component_mul(&d);
    if !(all_finite(ns.as_slice()) && all_finite(rs.as_slice())) {
        return DVector::zeros(p);
    }
    let rcond = if rcond.is_finite() && rcond > 0.0 {
        rcond
    } else {
        1e-12
    };
    let mut y = None;
    if let Some(ch) = ns.clone().cholesky() {
        let l = ch.l_dirty();
        let diag2 = (0..p).map(|j| l[(j, j)] * l[(j, j)]);
        let (lo, hi) = diag2.fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        if lo > rcond * hi {
            let s = ch.solve(&rs);
            if s.iter().all(|x| x.is_finite()) {
                y = Some(s);
            }
        }
    }
    let y = y.unwrap_or_else(|| {
        let svd = ns.svd(true, true);
        let smax = svd.singular_values.max();
        svd.solve(&rs, rcond * smax.max(f64::MIN_POSITIVE))
            .ok()
            .filter(|s| s.iter().all(|x| x.is_finite()))
            .unwrap_or_else(|| DVector::zeros(p))
    });
    y.component_mul(&d)
}

/// Least squares over every accepted block ("over all windows"), streaming: it keeps
/// `sum a^T w a` and `sum a^T w b`, so the all-data solution is available at any time.
#[derive(Debug, Clone)]
pub struct BatchLs {
    cfg: LsConfig,
    n: DMatrix<f64>,
    r: DVector<f64>,
    bb: f64,
    theta: DVector<f64>,
    counters: Counters,
}

impl BatchLs {
    /// An empty accumulator for `dim` parameters.
    pub fn new(dim: usize, cfg: LsConfig) -> Self {
        Self {
            cfg,
            n: DMatrix::zeros(dim, dim),
            r: DVector::zeros(dim),
            bb: 0.0,
            theta: DVector::zeros(dim),
            counters: Counters::default(),
        }
    }

    /// As [`Estimator::update`], with every row of the block weighted by `weight` (>= 0,
    /// finite; otherwise the block is rejected as non-finite).
    pub fn update_weighted(
        &mut self,
        t: f64,
        a: &DMatrix<f64>,
        b: &DVector<f64>,
        weight: f64,
    ) -> Update {
        let w = if weight.is_finite() && weight >= 0.0 {
            1.0
        } else {
            f64::NAN
        };
        if let Err(u) = self.counters.check(self.dim(), t * w, a, b) {
            return u;
        }
        let residual = b - a * &self.theta;
        if self.grow(a, b, weight) {
            self.theta = self.solution();
        }
        self.counters.accept(residual, None)
    }

    /// Adds the block to the normal equations when the sums stay finite; whether it did.
    fn grow(&mut self, a: &DMatrix<f64>, b: &DVector<f64>, weight: f64) -> bool {
        let at = a.transpose() * weight;
        let n_new = &self.n + &at * a;
        let r_new = &self.r + &at * b;
        let bb_new = self.bb + weight * b.norm_squared();
        let finite =
            all_finite(n_new.as_slice()) && all_finite(r_new.as_slice()) && bb_new.is_finite();
        if finite {
            self.n = n_new;
            self.r = r_new;
            self.bb = bb_new;
        }
        finite
    }

    /// As [`Estimator::update`] without solving: only the sums grow (checked and counted
    /// alike), for a caller that needs only the final [`Self::solution`] (batch means).
    pub fn accumulate(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) {
        if self.counters.check(self.dim(), t, a, b).is_ok() {
            self.grow(a, b, 1.0);
            self.counters.accept(DVector::zeros(0), None);
        }
    }

    /// The all-data solution of the current normal equations (what [`Estimator::estimate`]
    /// holds after an update).
    pub fn solution(&self) -> DVector<f64> {
        solve_normal_equations(&self.n, &self.r, self.cfg.rcond)
    }

    /// The accumulated normal matrix `sum a^T w a`.
    pub fn normal_matrix(&self) -> &DMatrix<f64> {
        &self.n
    }

    /// Weighted residual sum of squares of the current solution over all data (>= 0).
    pub fn residual_sum_of_squares(&self) -> f64 {
        let th = &self.theta;
        let v = self.bb - 2.0 * th.dot(&self.r) + th.dot(&(&self.n * th));
        if v.is_finite() { v.max(0.0) } else { 0.0 }
    }
}

impl Estimator for BatchLs {
    fn name(&self) -> &'static str {
        "ls"
    }
    fn dim(&self) -> usize {
        self.r.len()
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        self.update_weighted(t, a, b, 1.0)
    }
    fn estimate(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn active_solver(&self) -> Solver {
        Solver::Ls
    }
    fn counts(&self) -> (u64, u64) {
        self.counters.pair()
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    #[test]
    fn noise_free_batch_ls_is_exact() {
        let th = theta4();
        let mut ls = BatchLs::new(4, LsConfig::default());
        // Columns of very different units: Jacobi scaling must cope.
        let scale = [1e-3, 1.0, 1e3, 10.0];
        for (k, (a, b)) in blocks(&mut rng(1), 50, 3, &th, Some(&scale), 0.0)
            .iter()
            .enumerate()
        {
            ls.update(k as f64 * 0.1, a, b);
        }
        assert!(rel_err(&ls.estimate(), &th) < 1e-10, "{}", ls.estimate());
        let bb: f64 = blocks(&mut rng(1), 50, 3, &th, Some(&scale), 0.0)
            .iter()
            .map(|(_, b)| b.norm_squared())
            .sum();
        assert!(ls.residual_sum_of_squares() < 1e-12 * bb);
    }

    #[test]
    fn zero_column_gives_finite_minimum_norm_answer() {
        let th = theta4();
        let mut ls = BatchLs::new(4, LsConfig::default());
        for (a, b) in blocks(&mut rng(2), 20, 3, &th, Some(&[1.0, 1.0, 0.0, 1.0]), 0.0) {
            ls.update(0.0, &a, &b);
        }
        let e = ls.estimate();
        assert!(e.iter().all(|x| x.is_finite()));
        assert!((e[0] - 0.5).abs() < 1e-10 && (e[1] + 1.25).abs() < 1e-10);
        assert_eq!(e[2], 0.0);
        assert!((e[3] - 0.75).abs() < 1e-10);
        // Exactly collinear columns: the SVD fallback picks the minimum-norm split.
        let n = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
        let r = DVector::from_vec(vec![2.0, 2.0]);
        let s = solve_normal_equations(&n, &r, 1e-12);
        assert!(
            (s[0] - 1.0).abs() < 1e-12 && (s[1] - 1.0).abs() < 1e-12,
            "{s}"
        );
    }

    #[test]
    fn weights_and_rejections() {
        let mut ls = BatchLs::new(1, LsConfig::default());
        let a = DMatrix::from_element(1, 1, 1.0);
        ls.update_weighted(0.0, &a, &DVector::from_element(1, 0.0), 3.0);
        ls.update_weighted(0.0, &a, &DVector::from_element(1, 4.0), 1.0);
        assert!((ls.estimate()[0] - 1.0).abs() < 1e-12);
        let u = ls.update_weighted(0.0, &a, &DVector::from_element(1, 4.0), f64::NAN);
        assert!(u.rejected.is_some());
        let u = ls.update(0.0, &a, &DVector::from_element(1, f64::INFINITY));
        assert_eq!(u.rejected_total, 2);
        assert!((ls.estimate()[0] - 1.0).abs() < 1e-12);
    }
}
