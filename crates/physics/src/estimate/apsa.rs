//! Affine projection sign algorithm (Eq 73) with memory `M`. See docs/design.md section 4.

use super::util::{Counters, initial_theta};
use super::{Estimator, Solver, Update};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Settings of [`Apsa`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApsaConfig {
    /// Step size `mu` (> 0). Default 1e-5 (Table 5, step 1).
    pub mu: f64,
    /// Regularization `eps` (>= 0). Default 1.
    pub eps: f64,
    /// Memory `M`: number of most recent blocks projected on (>= 1). Default 2.
    pub memory: usize,
    /// Initial estimate (length `dim`); `None` = zeros. Default `None`.
    pub theta0: Option<Vec<f64>>,
}

impl Default for ApsaConfig {
    fn default() -> Self {
        Self {
            mu: 1e-5,
            eps: 1.0,
            memory: 2,
            theta0: None,
        }
    }
}

impl ApsaConfig {
    /// Table 5, step 1: mu = 1e-5, eps = 1, M = 2.
    pub fn paper_step1() -> Self {
        Self::default()
    }
    /// Table 5, step 2: mu = 0.01, eps = 1, M = 2.
    pub fn paper_step2() -> Self {
        Self {
            mu: 0.01,
            ..Self::default()
        }
    }
}

/// Affine projection sign algorithm: with `X = [A_k^T ... A_{k-M+1}^T]` and
/// `E = [b_k; ...; b_{k-M+1}] - X^T theta`,
/// `theta += mu X sgn(E) / sqrt(||X sgn(E)||^2 + eps)` (`sgn(0) = 0`). Each step moves
/// `theta` by less than `mu`, whatever the data: that bound is what makes it immune to
/// impulses, and also why it converges slowly and only to within about `mu`.
/// Until `M` blocks have arrived it projects on those it has.
#[derive(Debug, Clone)]
pub struct Apsa {
    cfg: ApsaConfig,
    dim: usize,
    theta: DVector<f64>,
    memory: VecDeque<(DMatrix<f64>, DVector<f64>)>,
    counters: Counters,
}

impl Apsa {
    /// A fresh estimator.
    pub fn new(dim: usize, cfg: ApsaConfig) -> Self {
        let theta = initial_theta(dim, &cfg.theta0);
        Self {
            cfg,
            dim,
            theta,
            memory: VecDeque::new(),
            counters: Counters::default(),
        }
    }

    /// Replaces the estimate (ignored unless finite and of length `dim`).
    pub fn set_estimate(&mut self, theta: &DVector<f64>) {
        if theta.len() == self.dim && theta.iter().all(|x| x.is_finite()) {
            self.theta.copy_from(theta);
        }
    }

    /// Adds a validated block to the memory without moving the estimate (used by the
    /// hybrid so that APSA starts with a full memory).
    pub(crate) fn remember(&mut self, a: &DMatrix<f64>, b: &DVector<f64>) {
        let m = self.cfg.memory.max(1);
        while self.memory.len() >= m {
            self.memory.pop_back();
        }
        self.memory.push_front((a.clone(), b.clone()));
    }

    /// One Eq 73 step over the memory.
    fn step(&mut self) {
        let mu = if self.cfg.mu.is_finite() && self.cfg.mu > 0.0 {
            self.cfg.mu
        } else {
            0.0
        };
        let eps = if self.cfg.eps.is_finite() && self.cfg.eps >= 0.0 {
            self.cfg.eps
        } else {
            1.0
        };
        // g = X sgn(E) = sum_i A_i^T sgn(b_i - A_i theta).
        let mut g = DVector::zeros(self.dim);
        for (a, b) in &self.memory {
            let s = (b - a * &self.theta).map(|e| {
                if e > 0.0 {
                    1.0
                } else if e < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            });
            g += a.transpose() * s;
        }
        let den = (g.norm_squared() + eps).sqrt();
        if den > 0.0 && den.is_finite() {
            let theta = &self.theta + g * (mu / den);
            if theta.iter().all(|x| x.is_finite()) {
                self.theta = theta;
            }
        }
    }
}

impl Estimator for Apsa {
    fn name(&self) -> &'static str {
        "apsa"
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        if let Err(u) = self.counters.check(self.dim, t, a, b) {
            return u;
        }
        let residual = b - a * &self.theta;
        self.remember(a, b);
        self.step();
        self.counters.accept(residual, None)
    }
    fn estimate(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn active_solver(&self) -> Solver {
        Solver::Apsa
    }
    fn counts(&self) -> (u64, u64) {
        self.counters.pair()
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::super::{Rls, RlsConfig};
    use super::*;

    #[test]
    fn noise_free_apsa_converges_to_within_mu() {
        let th = theta4();
        let mu = 1e-3;
        let mut apsa = Apsa::new(
            4,
            ApsaConfig {
                mu,
                eps: 1e-6,
                ..ApsaConfig::default()
            },
        );
        let data = blocks(&mut rng(6), 500, 3, &th, None, 0.0);
        for k in 0..20_000 {
            let (a, b) = &data[k % data.len()];
            apsa.update(k as f64, a, b);
        }
        let err = (apsa.estimate() - &th).norm();
        assert!(err < 10.0 * mu, "error {err:e}");
    }

    #[test]
    fn apsa_shrugs_off_impulses_that_throw_rls() {
        // Start both at the answer's neighbourhood (as the hybrid does), then feed noisy
        // data with a few huge single-block impulses.
        let th = theta4();
        let start: Vec<f64> = th.iter().map(|x| x + 0.01).collect();
        let mut apsa = Apsa::new(
            4,
            ApsaConfig {
                mu: 1e-3,
                theta0: Some(start.clone()),
                ..ApsaConfig::default()
            },
        );
        let mut rls = Rls::new(
            4,
            RlsConfig {
                theta0: Some(start),
                ..RlsConfig::default()
            },
        );
        let mut data = blocks(&mut rng(7), 3000, 3, &th, None, 0.01);
        let mut worst_apsa: f64 = 0.0;
        let mut worst_rls: f64 = 0.0;
        for (k, (a, b)) in data.iter_mut().enumerate() {
            if k % 500 == 250 {
                b[1] += 1e4;
            }
            apsa.update(k as f64, a, b);
            rls.update(k as f64, a, b);
            if k > 100 {
                worst_apsa = worst_apsa.max((apsa.estimate() - &th).norm());
                worst_rls = worst_rls.max((rls.estimate() - &th).norm());
            }
        }
        assert!(worst_apsa < 0.05, "apsa {worst_apsa}");
        assert!(
            worst_rls > 10.0 * worst_apsa,
            "rls {worst_rls} apsa {worst_apsa}"
        );
    }

    #[test]
    fn memory_is_bounded_and_nan_rejected() {
        let mut apsa = Apsa::new(
            2,
            ApsaConfig {
                memory: 3,
                ..ApsaConfig::default()
            },
        );
        let a = DMatrix::from_element(3, 2, 1.0);
        for _ in 0..10 {
            apsa.update(0.0, &a, &DVector::from_element(3, 1.0));
        }
        assert_eq!(apsa.memory.len(), 3);
        let u = apsa.update(0.0, &a, &DVector::from_element(3, f64::NAN));
        assert!(u.rejected.is_some() && u.residual.is_empty());
        assert!(apsa.estimate().iter().all(|x| x.is_finite()));
    }
}
