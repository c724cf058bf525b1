//! Estimators for linear identification equations `A theta = b` (docs/design.md section 4,
//! the paper's Eqs 72-76 and Table 5). Pure linear algebra: no I/O, no physics.
//!
//! Every method implements the object-safe [`Estimator`] trait, so any identification
//! method (momentum or contact, one step or two) can feed any estimator:
//!
//! * [`BatchLs`]: least squares over all data so far (normal equations, robust solve);
//! * [`Rls`]: recursive least squares with forgetting (Eq 72);
//! * [`Apsa`]: affine projection sign algorithm (Eq 73);
//! * [`Hybrid`]: RLS then APSA, switching by Eq 76 or Eq 74;
//! * [`Tls`]: total least squares, batch or recursive (errors in variables);
//! * [`ConsistentLs`]: batch least squares of the ten one-step parameters
//!   `[1/m, a, I#]` constrained to physical bodies.
//!
//! [`InformationTracker`] reports how well the data excite the parameters.
//! Non-finite or misshapen observation blocks are rejected (counted, reported through
//! [`Update`]) and never reach the state.

mod apsa;
pub mod batch_means;
mod consistent;
mod hybrid;
mod information;
mod ls;
mod rls;
mod settings;
mod tls;
mod util;

pub use apsa::{Apsa, ApsaConfig};
pub use consistent::{ConsistentLs, is_physical};
pub use hybrid::{Hybrid, HybridConfig, SwitchRule};
pub use information::{Conditioning, InformationConfig, InformationTracker};
pub use ls::{BatchLs, LsConfig, solve_normal_equations};
pub use rls::{InitialCovariance, Rls, RlsConfig};
pub use settings::{StepSettings, Tuning};
pub use tls::{ColumnScaling, Tls, TlsConfig, TlsMode, tls_svd};
pub use util::stack_scaled;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The solver that currently produces an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Batch least squares.
    Ls,
    /// Recursive least squares (Eq 72).
    Rls,
    /// Affine projection sign algorithm (Eq 73).
    Apsa,
    /// Total least squares (batch or recursive).
    Tls,
}

impl Solver {
    /// Lower-case name, as used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Ls => "ls",
            Solver::Rls => "rls",
            Solver::Apsa => "apsa",
            Solver::Tls => "tls",
        }
    }
}

/// Why the hybrid estimator switched solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchCriterion {
    /// Eq 76: `||theta(k+1) - theta(k)||^2 < rho_1`.
    EstimateChange,
    /// Eq 74: `|d/dt ||e(k)||^2| < rho_0`.
    ResidualRate,
    /// Two-way mode: `||e(k)||` rose above a factor of its running level (back to RLS).
    ResidualJump,
}

/// One solver switch of a hybrid estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwitchEvent {
    /// Time of the observation block that triggered the switch, s.
    pub t: f64,
    /// Solver before the switch.
    pub from: Solver,
    /// Solver after the switch.
    pub to: Solver,
    /// The criterion that fired.
    pub criterion: SwitchCriterion,
    /// The threshold it was compared against.
    pub threshold: f64,
    /// The value that crossed the threshold.
    pub value: f64,
    /// Accepted-update count (1-based) of the triggering block.
    pub update_index: u64,
}

/// Why an observation block was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rejection {
    /// `a`, `b` or `t` held NaN or infinity.
    NonFinite,
    /// `a` is not `r x dim` or `b` not of length `r`, or the block is empty.
    Shape,
}

/// The outcome of one [`Estimator::update`].
#[derive(Debug, Clone, PartialEq)]
pub struct Update {
    /// A-priori residual `b - a * theta_prev` (Eq 75); empty when the block was rejected.
    pub residual: DVector<f64>,
    /// `Some` when the block was rejected (the state is unchanged).
    pub rejected: Option<Rejection>,
    /// Accepted blocks so far, this one included.
    pub accepted_total: u64,
    /// Rejected blocks so far, this one included.
    pub rejected_total: u64,
    /// A solver switch triggered by this block, if any.
    pub switch: Option<SwitchEvent>,
}

/// A streaming (or accumulating) estimator of `theta` in `a theta = b`.
pub trait Estimator: Send {
    /// Short name: "ls", "rls", "apsa", "rls-apsa", "tls", "rtls" or "ls-physical".
    fn name(&self) -> &'static str;
    /// Number of parameters `p`.
    fn dim(&self) -> usize;
    /// Feeds one observation block `a` (`r x p`), `b` (`r`) at time `t` (s). Returns the
    /// a-priori residual (Eq 75) and any switching event; bad blocks are rejected.
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update;
    /// The current estimate; always finite.
    fn estimate(&self) -> DVector<f64>;
    /// The solver currently producing the estimate.
    fn active_solver(&self) -> Solver;
    /// `(accepted, rejected)` block counts.
    fn counts(&self) -> (u64, u64);
}

/// Which estimator to build with [`build`]. Serialized as its [`EstimatorKind::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// [`BatchLs`].
    Ls,
    /// [`Rls`].
    Rls,
    /// [`Apsa`].
    Apsa,
    /// [`Hybrid`].
    RlsApsa,
    /// [`Tls`] in batch mode.
    Tls,
    /// [`Tls`] in recursive mode.
    Rtls,
    /// [`ConsistentLs`]: LS constrained to physical bodies (one-step form only). Written
    /// `ls-physical`, its [`EstimatorKind::name`], in every output; configurations written
    /// with the JSON's former spelling `physical-ls` still read.
    #[serde(rename = "ls-physical", alias = "physical-ls")]
    PhysicalLs,
}

impl EstimatorKind {
    /// All kinds, in report order.
    pub const ALL: [EstimatorKind; 7] = [
        EstimatorKind::Ls,
        EstimatorKind::Rls,
        EstimatorKind::Apsa,
        EstimatorKind::RlsApsa,
        EstimatorKind::Tls,
        EstimatorKind::Rtls,
        EstimatorKind::PhysicalLs,
    ];

    /// The name the built estimator reports.
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Ls => "ls",
            EstimatorKind::Rls => "rls",
            EstimatorKind::Apsa => "apsa",
            EstimatorKind::RlsApsa => "rls-apsa",
            EstimatorKind::Tls => "tls",
            EstimatorKind::Rtls => "rtls",
            EstimatorKind::PhysicalLs => "ls-physical",
        }
    }
}

impl std::str::FromStr for EstimatorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().to_ascii_lowercase();
        EstimatorKind::ALL
            .into_iter()
            .find(|k| k.name() == s || (s == "hybrid" && *k == EstimatorKind::RlsApsa))
            .ok_or_else(|| {
                format!("unknown estimator {s:?} (ls, rls, apsa, rls-apsa, tls, rtls, ls-physical)")
            })
    }
}

/// The paper's two identification steps, which carry different Table 5 settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PaperStep {
    /// Step 1, `theta1 = [1/m_U, a_U]`.
    One,
    /// Step 2, `theta2 = I_U#`.
    Two,
}

/// Builds an estimator of `kind` for `dim` parameters with the paper's Table 5 settings
/// for `step` (see [`StepSettings::paper`]).
pub fn build(kind: EstimatorKind, dim: usize, step: PaperStep) -> Box<dyn Estimator> {
    StepSettings::paper(step).build(kind, dim)
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod testutil;
