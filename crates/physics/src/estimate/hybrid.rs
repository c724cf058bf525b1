//! Hybrid RLS-APSA (Eqs 72-76): fast RLS first, then the impulse-immune APSA.
//! See docs/design.md section 4.

use super::apsa::{Apsa, ApsaConfig};
use super::rls::{Rls, RlsConfig};
use super::util::Counters;
use super::{Estimator, Solver, SwitchCriterion, SwitchEvent, Update};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Which test moves the hybrid from RLS to APSA.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchRule {
    /// Eq 76 only: `||theta(k+1) - theta(k)||^2 < rho_1`.
    EstimateChange,
    /// Eq 74 only: `|d/dt ||e(k)||^2| < rho_0`.
    ResidualRate,
    /// Whichever holds first (Eq 76 is tested first).
    Either,
}

/// Settings of [`Hybrid`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HybridConfig {
    /// The RLS stage (its `theta0` is the hybrid's initial estimate).
    pub rls: RlsConfig,
    /// The APSA stage (its `theta0` is ignored: APSA starts from the RLS estimate).
    pub apsa: ApsaConfig,
    /// Switching test. Default [`SwitchRule::EstimateChange`] (Table 5 gives `rho_1`).
    pub rule: SwitchRule,
    /// Eq 76 threshold on `||delta theta||^2`. Default 5e-4 (Table 5, step 1).
    pub rho_1: f64,
    /// Eq 74 threshold on `|d/dt ||e||^2|` (units of `b^2 / s`). The paper gives no
    /// value. Default 1e-3.
    pub rho_0: f64,
    /// Updates on a solver before any switch away from it may fire (so that the first
    /// large RLS jumps, or a first residual difference, do not count). Default 5.
    pub min_updates: u64,
    /// The test must hold on this many consecutive updates. Default 1 (as in the paper).
    pub consecutive: u32,
    /// Exponential smoothing factor in [0, 1) applied to `||e||^2` before Eq 74
    /// differentiates it; 0 = raw, as in the paper. Default 0.
    pub residual_smoothing: f64,
    /// Allow switching back from APSA to RLS. Default false (one-way, as in the paper).
    pub two_way: bool,
    /// Two-way: back to RLS when `||e|| > jump_factor * level`. Default 10.
    pub jump_factor: f64,
    /// Smoothing factor in [0, 1) of the running residual level `level` (an exponential
    /// average of `||e||`). Default 0.95.
    pub level_smoothing: f64,
}

impl Default for HybridConfig {
    fn default() -> Self {
        Self {
            rls: RlsConfig::default(),
            apsa: ApsaConfig::default(),
            rule: SwitchRule::EstimateChange,
            rho_1: 5e-4,
            rho_0: 1e-3,
            min_updates: 5,
            consecutive: 1,
            residual_smoothing: 0.0,
            two_way: false,
            jump_factor: 10.0,
            level_smoothing: 0.95,
        }
    }
}

impl HybridConfig {
    /// Table 5, step 1: lambda 0.999, mu 1e-5, eps 1, M 2, rho_1 5e-4.
    pub fn paper_step1() -> Self {
        Self {
            rls: RlsConfig::paper_step1(),
            apsa: ApsaConfig::paper_step1(),
            rho_1: 5e-4,
            ..Self::default()
        }
    }
    /// Table 5, step 2: lambda 0.9995, mu 0.01, eps 1, M 2, rho_1 0.01.
    pub fn paper_step2() -> Self {
        Self {
            rls: RlsConfig::paper_step2(),
            apsa: ApsaConfig::paper_step2(),
            rho_1: 0.01,
            ..Self::default()
        }
    }
}

/// RLS until the switching test holds, then APSA from the RLS estimate (and, two-way,
/// back to RLS with a fresh covariance when the residual jumps). APSA's memory is kept
/// filled during the RLS stage, so it starts with `M` blocks.
#[derive(Debug, Clone)]
pub struct Hybrid {
    cfg: HybridConfig,
    rls: Rls,
    apsa: Apsa,
    active: Solver,
    since_switch: u64,
    hold: u32,
    last: Option<(f64, f64)>,
    level: Option<f64>,
    events: Vec<SwitchEvent>,
    counters: Counters,
}

impl Hybrid {
    /// A fresh hybrid, on RLS.
    pub fn new(dim: usize, cfg: HybridConfig) -> Self {
        let rls = Rls::new(dim, cfg.rls.clone());
        let apsa = Apsa::new(
            dim,
            ApsaConfig {
                theta0: None,
                ..cfg.apsa.clone()
            },
        );
        Self {
            cfg,
            rls,
            apsa,
            active: Solver::Rls,
            since_switch: 0,
            hold: 0,
            last: None,
            level: None,
            events: Vec::new(),
            counters: Counters::default(),
        }
    }

    /// Every switch so far, in order.
    pub fn events(&self) -> &[SwitchEvent] {
        &self.events
    }

    /// The RLS stage (its covariance, for uncertainty reports).
    pub fn rls(&self) -> &Rls {
        &self.rls
    }

    /// Eq 74's rate `|d/dt s(k)|` of the (optionally smoothed) `s = ||e||^2`; `None` on
    /// the first block or when time does not advance.
    fn residual_rate(&mut self, t: f64, e2: f64) -> Option<f64> {
        let alpha = self.cfg.residual_smoothing.clamp(0.0, 0.999_999);
        let (rate, s) = match self.last {
            Some((t0, s0)) => {
                let s = alpha * s0 + (1.0 - alpha) * e2;
                let rate = (t > t0).then(|| ((s - s0) / (t - t0)).abs());
                (rate.filter(|r| r.is_finite()), s)
            }
            None => (None, e2),
        };
        self.last = Some((t, s));
        rate
    }

    fn event(
        &mut self,
        t: f64,
        to: Solver,
        criterion: SwitchCriterion,
        thr: f64,
        value: f64,
    ) -> SwitchEvent {
        let e = SwitchEvent {
            t,
            from: self.active,
            to,
            criterion,
            threshold: thr,
            value,
            update_index: self.counters.accepted + 1,
        };
        self.events.push(e);
        self.active = to;
        self.since_switch = 0;
        self.hold = 0;
        self.last = None;
        e
    }
}

impl Estimator for Hybrid {
    fn name(&self) -> &'static str {
        "rls-apsa"
    }
    fn dim(&self) -> usize {
        self.rls.dim()
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        if let Err(u) = self.counters.check(self.dim(), t, a, b) {
            return u;
        }
        let residual = b - a * self.estimate();
        let enorm = residual.norm();
        let mut switch = None;
        self.since_switch += 1;
        let armed = self.since_switch >= self.cfg.min_updates;
        match self.active {
            Solver::Rls => {
                let before = self.rls.estimate();
                self.rls.update(t, a, b);
                self.apsa.remember(a, b);
                let after = self.rls.estimate();
                let dtheta2 = (&after - &before).norm_squared();
                let rate = self.residual_rate(t, enorm * enorm);
                let by_estimate = matches!(
                    self.cfg.rule,
                    SwitchRule::EstimateChange | SwitchRule::Either
                ) && dtheta2 < self.cfg.rho_1;
                let by_rate =
                    matches!(self.cfg.rule, SwitchRule::ResidualRate | SwitchRule::Either)
                        && rate.is_some_and(|r| r < self.cfg.rho_0);
                let fired = if by_estimate {
                    Some((SwitchCriterion::EstimateChange, self.cfg.rho_1, dtheta2))
                } else if by_rate {
                    Some((
                        SwitchCriterion::ResidualRate,
                        self.cfg.rho_0,
                        rate.unwrap_or(0.0),
                    ))
                } else {
                    None
                };
                self.hold = if armed && fired.is_some() {
                    self.hold + 1
                } else {
                    0
                };
                if let Some((c, thr, v)) =
                    fired.filter(|_| self.hold >= self.cfg.consecutive.max(1))
                {
                    self.apsa.set_estimate(&after);
                    switch = Some(self.event(t, Solver::Apsa, c, thr, v));
                }
            }
            _ => {
                self.apsa.update(t, a, b);
                let thr = self.cfg.jump_factor * self.level.unwrap_or(f64::INFINITY);
                if self.cfg.two_way && armed && enorm > thr {
                    self.rls.set_estimate(&self.apsa.estimate());
                    self.rls.reset_covariance();
                    switch =
                        Some(self.event(t, Solver::Rls, SwitchCriterion::ResidualJump, thr, enorm));
                }
            }
        }
        if switch.is_none() || self.active == Solver::Apsa {
            let beta = self.cfg.level_smoothing.clamp(0.0, 0.999_999);
            self.level = Some(
                self.level
                    .map_or(enorm, |l| beta * l + (1.0 - beta) * enorm),
            );
        }
        self.counters.accept(residual, switch)
    }
    fn estimate(&self) -> DVector<f64> {
        match self.active {
            Solver::Rls => self.rls.estimate(),
            _ => self.apsa.estimate(),
        }
    }
    fn active_solver(&self) -> Solver {
        self.active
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
    fn switches_once_and_reports_the_event() {
        let th = theta4();
        let mut h = Hybrid::new(4, HybridConfig::paper_step1());
        let mut seen = Vec::new();
        for (k, (a, b)) in blocks(&mut rng(8), 400, 3, &th, None, 0.05)
            .iter()
            .enumerate()
        {
            let t = 10.0 + 0.1 * k as f64;
            let u = h.update(t, a, b);
            if let Some(e) = u.switch {
                seen.push((t, u.accepted_total, e));
            }
        }
        assert_eq!(seen.len(), 1, "{seen:?}");
        let (t, idx, e) = seen[0];
        assert_eq!(h.events(), &[e]);
        assert_eq!(
            (e.from, e.to, e.criterion),
            (Solver::Rls, Solver::Apsa, SwitchCriterion::EstimateChange)
        );
        assert_eq!((e.t, e.update_index, e.threshold), (t, idx, 5e-4));
        assert!(e.value >= 0.0 && e.value < e.threshold);
        assert!(e.update_index >= 5, "min_updates respected");
        assert_eq!(h.active_solver(), Solver::Apsa);
        assert!(rel_err(&h.estimate(), &th) < 0.05, "{}", h.estimate());
    }

    #[test]
    fn noise_free_hybrid_converges_exactly() {
        let th = theta4();
        let mu = 1e-5;
        let mut h = Hybrid::new(4, HybridConfig::paper_step1());
        for (k, (a, b)) in blocks(&mut rng(9), 300, 3, &th, None, 0.0)
            .iter()
            .enumerate()
        {
            h.update(k as f64 * 0.1, a, b);
        }
        assert_eq!(h.active_solver(), Solver::Apsa);
        assert!((h.estimate() - &th).norm() < 10.0 * mu, "{}", h.estimate());
    }
}
