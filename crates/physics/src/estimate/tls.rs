//! Total least squares for errors in variables (noise on `A` as well as on `b`), batch
//! and recursive after Kubus, Kröger and Wahl (2008).
//!
//! With `Z = [A b] D` (column scaling `D`, ideally `1 / noise std` per column so the
//! noise is isotropic), the TLS solution is the eigenvector `v` of the smallest
//! eigenvalue of the information matrix `D C D`, `C = sum [A b]^T [A b]` (forgetting-
//! weighted when recursive), and `theta = -(D v)[..p] / (D v)[p]`. Columns that carry no
//! information are left out (their parameters keep their initial value). When the
//! smallest eigenvector has `|v[p]|` below `min_last_component` (non-generic TLS), the
//! next eigenvector with a usable `v[p]` is taken; if none, the estimate is kept.
//! See docs/design.md section 4.

use super::util::{Counters, initial_theta, symmetrize};
use super::{Estimator, Solver, Update};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Column scaling of the augmented matrix `[A b]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnScaling {
    /// No scaling: right when all columns carry the same noise level.
    Identity,
    /// Factors for the `p + 1` columns of `[A b]`, ideally `1 / noise std` (entries that
    /// are not positive and finite, or a wrong length, count as 1).
    Given(Vec<f64>),
    /// `1 / rms` of each column: consistent when each column's noise is proportional to
    /// its magnitude (the paper's "1 % of the signal").
    Rms,
}

/// How the smallest eigenvector is found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TlsMode {
    /// Full symmetric eigen-decomposition at every update ("tls").
    Exact,
    /// A few inverse-power iterations per update, warm-started ("rtls").
    InversePower {
        /// Iterations per update (>= 1).
        iterations: u32,
    },
}

/// Settings of [`Tls`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// Forgetting factor in (0, 1] on the information matrix. Default 1.
    pub lambda: f64,
    /// Eigenvector method. Default [`TlsMode::Exact`].
    pub mode: TlsMode,
    /// Column scaling. Default [`ColumnScaling::Rms`].
    pub scaling: ColumnScaling,
    /// Initial estimate (length `dim`); `None` = zeros. Default `None`.
    pub theta0: Option<Vec<f64>>,
    /// Smallest usable `|v[p]|` of the unit eigenvector. Default 1e-8.
    pub min_last_component: f64,
}

impl Default for TlsConfig {
    fn default() -> Self {
        Self::batch()
    }
}

impl TlsConfig {
    /// Batch TLS over all data: `lambda` 1, exact eigenvectors, RMS scaling.
    pub fn batch() -> Self {
        Self {
            lambda: 1.0,
            mode: TlsMode::Exact,
            scaling: ColumnScaling::Rms,
            theta0: None,
            min_last_component: 1e-8,
        }
    }
    /// Recursive TLS with forgetting `lambda`: 2 inverse-power iterations per update.
    pub fn recursive(lambda: f64) -> Self {
        Self {
            lambda,
            mode: TlsMode::InversePower { iterations: 2 },
            ..Self::batch()
        }
    }
}

/// Batch TLS by SVD of the (column-scaled) stacked `[a b]`; more accurate than the
/// information-matrix route for a single big batch. `scale` has `p + 1` entries (`None` =
/// no scaling). Returns `None` for fewer rows than `p + 1`, bad shapes, non-finite input
/// or a degenerate solution (`|v[p]| < 1e-12`).
pub fn tls_svd(a: &DMatrix<f64>, b: &DVector<f64>, scale: Option<&[f64]>) -> Option<DVector<f64>> {
    let (m, p) = a.shape();
    if b.len() != m || m < p + 1 || scale.is_some_and(|s| s.len() != p + 1) {
        return None;
    }
    let d = DVector::from_fn(p + 1, |j, _| scale.map_or(1.0, |s| s[j]));
    let z = DMatrix::from_fn(m, p + 1, |i, j| if j < p { a[(i, j)] } else { b[i] } * d[j]);
    if !z.iter().all(|x| x.is_finite()) {
        return None;
    }
    let svd = z.try_svd(false, true, 1e-15, 0)?;
    let vt = svd.v_t?;
    let k = svd.singular_values.imin();
    let u = vt.row(k).transpose().component_mul(&d);
    (u[p].abs() >= 1e-12 * u.norm()).then(|| -u.rows(0, p) / u[p])
}

/// Total least squares, batch ([`TlsMode::Exact`], "tls") or recursive
/// ([`TlsMode::InversePower`], "rtls"); see the module docs.
#[derive(Debug, Clone)]
pub struct Tls {
    cfg: TlsConfig,
    dim: usize,
    c: DMatrix<f64>,
    theta: DVector<f64>,
    /// Warm start: active columns, their scales, and the unit eigenvector there.
    warm: Option<(Vec<usize>, DVector<f64>, DVector<f64>)>,
    counters: Counters,
}

impl Tls {
    /// A fresh estimator.
    pub fn new(dim: usize, cfg: TlsConfig) -> Self {
        let theta = initial_theta(dim, &cfg.theta0);
        let c = DMatrix::zeros(dim + 1, dim + 1);
        Self {
            cfg,
            dim,
            c,
            theta,
            warm: None,
            counters: Counters::default(),
        }
    }

    /// The accumulated (unscaled) augmented information matrix `sum [A b]^T [A b]`.
    pub fn information(&self) -> &DMatrix<f64> {
        &self.c
    }

    /// Active columns (the `b` column last), their scale factors and the scaled reduced
    /// information matrix.
    fn reduced(&self) -> (Vec<usize>, DVector<f64>, DMatrix<f64>) {
        let q = self.dim + 1;
        let diag: Vec<f64> = (0..q).map(|j| self.c[(j, j)].max(0.0)).collect();
        let d: Vec<f64> = (0..q)
            .map(|j| {
                let s = match &self.cfg.scaling {
                    ColumnScaling::Identity => 1.0,
                    ColumnScaling::Given(v) => {
                        v.get(j).copied().filter(|_| v.len() == q).unwrap_or(1.0)
                    }
                    ColumnScaling::Rms if diag[j] > 0.0 => 1.0 / diag[j].sqrt(),
                    ColumnScaling::Rms => 1.0,
                };
                if s.is_finite() && s > 0.0 { s } else { 1.0 }
            })
            .collect();
        let sd: Vec<f64> = (0..q).map(|j| diag[j] * d[j] * d[j]).collect();
        let top = sd.iter().copied().fold(0.0, f64::max);
        let idx: Vec<usize> = (0..q)
            .filter(|&j| j == self.dim || sd[j] > 1e-13 * top)
            .collect();
        let ds = DVector::from_iterator(idx.len(), idx.iter().map(|&j| d[j]));
        let mut cs = DMatrix::from_fn(idx.len(), idx.len(), |i, k| {
            ds[i] * self.c[(idx[i], idx[k])] * ds[k]
        });
        symmetrize(&mut cs);
        (idx, ds, cs)
    }

    /// The unit eigenvector of the smallest eigenvalue with a usable last component.
    fn exact(&self, cs: &DMatrix<f64>) -> Option<DVector<f64>> {
        let eig = cs.clone().symmetric_eigen();
        let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let last = cs.nrows() - 1;
        order
            .into_iter()
            .map(|i| eig.eigenvectors.column(i).into_owned())
            .find(|v| v[last].abs() >= self.cfg.min_last_component)
    }

    /// Inverse-power iterations on `cs` from the warm start (`None` if unusable).
    fn inverse_power(
        &self,
        idx: &[usize],
        ds: &DVector<f64>,
        cs: &DMatrix<f64>,
        iters: u32,
    ) -> Option<DVector<f64>> {
        let (_, wd, wv) = self.warm.as_ref().filter(|w| w.0 == idx)?;
        // Same columns, possibly new scales: map v to the new scaled coordinates.
        let mut v = wv.component_mul(wd).component_div(ds);
        v /= v.norm();
        let q = cs.nrows();
        let shift = 1e-13 * cs.trace() + f64::MIN_POSITIVE;
        let m = cs + DMatrix::identity(q, q) * shift;
        let ch = m.cholesky()?;
        for _ in 0..iters.max(1) {
            v = ch.solve(&v);
            let n = v.norm();
            if !(n.is_finite() && n > 0.0) {
                return None;
            }
            v /= n;
        }
        (v[q - 1].abs() >= self.cfg.min_last_component).then_some(v)
    }

    fn solve(&mut self) {
        let (idx, ds, cs) = self.reduced();
        if !cs.iter().all(|x| x.is_finite()) {
            return;
        }
        let v = match self.cfg.mode {
            TlsMode::Exact => None,
            TlsMode::InversePower { iterations } => self.inverse_power(&idx, &ds, &cs, iterations),
        }
        .or_else(|| self.exact(&cs));
        let Some(v) = v else { return };
        let u = v.component_mul(&ds);
        let last = u[idx.len() - 1];
        let mut theta = self.theta.clone();
        for (i, &j) in idx.iter().enumerate().take(idx.len() - 1) {
            theta[j] = -u[i] / last;
        }
        if theta.iter().all(|x| x.is_finite()) {
            self.theta = theta;
            self.warm = Some((idx, ds, v));
        }
    }
}

impl Estimator for Tls {
    fn name(&self) -> &'static str {
        match self.cfg.mode {
            TlsMode::Exact => "tls",
            TlsMode::InversePower { .. } => "rtls",
        }
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        if let Err(u) = self.counters.check(self.dim, t, a, b) {
            return u;
        }
        let residual = b - a * &self.theta;
        let p = self.dim;
        let z = DMatrix::from_fn(
            a.nrows(),
            p + 1,
            |i, j| if j < p { a[(i, j)] } else { b[i] },
        );
        let lambda = if self.cfg.lambda > 0.0 && self.cfg.lambda <= 1.0 {
            self.cfg.lambda
        } else {
            1.0
        };
        let c = &self.c * lambda + z.transpose() * &z;
        if c.iter().all(|x| x.is_finite()) {
            self.c = c;
            self.solve();
        }
        self.counters.accept(residual, None)
    }
    fn estimate(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn active_solver(&self) -> Solver {
        Solver::Tls
    }
    fn counts(&self) -> (u64, u64) {
        self.counters.pair()
    }
}
