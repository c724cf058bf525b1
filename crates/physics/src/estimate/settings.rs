//! Estimator settings for each identification step, the paper's Table 5 by default, and
//! their validation. The two-step form uses `step1` for `theta1 = [1/m, a]` and `step2`
//! for `theta2 = I#`; the one-step form solves all ten parameters with `step2`'s settings
//! (the inertia step, whose larger `lambda` and `mu` suit the combined problem).
//! See docs/design.md section 4.

use super::{
    Apsa, BatchLs, Estimator, EstimatorKind, HybridConfig, InitialCovariance, LsConfig, PaperStep,
    Rls, RlsConfig, Tls, TlsConfig, TlsMode,
};
use super::{ApsaConfig, ColumnScaling, ConsistentLs, Hybrid};
use crate::key_error::KeyError;
use serde::{Deserialize, Serialize};

/// The settings of every estimator kind for one identification step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepSettings {
    /// Batch least squares.
    pub ls: LsConfig,
    /// Recursive least squares.
    pub rls: RlsConfig,
    /// APSA.
    pub apsa: ApsaConfig,
    /// The hybrid RLS-APSA.
    #[serde(rename = "rls-apsa")]
    pub rls_apsa: HybridConfig,
    /// Batch total least squares.
    pub tls: TlsConfig,
    /// Recursive total least squares.
    pub rtls: TlsConfig,
}

impl StepSettings {
    /// Table 5 for `step`. LS and batch TLS have no tunables there and use their defaults;
    /// recursive TLS takes the step's RLS forgetting factor.
    pub fn paper(step: PaperStep) -> Self {
        let (rls, apsa, rls_apsa) = match step {
            PaperStep::One => (
                RlsConfig::paper_step1(),
                ApsaConfig::paper_step1(),
                HybridConfig::paper_step1(),
            ),
            PaperStep::Two => (
                RlsConfig::paper_step2(),
                ApsaConfig::paper_step2(),
                HybridConfig::paper_step2(),
            ),
        };
        Self {
            ls: LsConfig::default(),
            rtls: TlsConfig::recursive(rls.lambda),
            rls,
            apsa,
            rls_apsa,
            tls: TlsConfig::batch(),
        }
    }

    /// Checks every value an estimator would divide by or iterate on; the error names the
    /// field (`rls.lambda: must be in (0, 1], got 0`).
    pub fn validate(&self) -> Result<(), KeyError> {
        check_rls("rls", &self.rls)?;
        check_apsa("apsa", &self.apsa)?;
        let h = &self.rls_apsa;
        check_rls("rls-apsa.rls", &h.rls)?;
        check_apsa("rls-apsa.apsa", &h.apsa)?;
        positive("rls-apsa.rho_1", h.rho_1)?;
        positive("rls-apsa.rho_0", h.rho_0)?;
        positive("rls-apsa.jump_factor", h.jump_factor)?;
        unit_interval("rls-apsa.residual_smoothing", h.residual_smoothing)?;
        unit_interval("rls-apsa.level_smoothing", h.level_smoothing)?;
        if h.consecutive == 0 {
            return Err(KeyError::new("rls-apsa.consecutive", "must be at least 1"));
        }
        if !(self.ls.rcond.is_finite() && self.ls.rcond >= 0.0) {
            return Err(KeyError::new(
                "ls.rcond",
                format!("must be >= 0, got {}", self.ls.rcond),
            ));
        }
        check_tls("tls", &self.tls)?;
        check_tls("rtls", &self.rtls)
    }

    /// The estimator of `kind` for `dim` parameters with these settings.
    /// [`EstimatorKind::PhysicalLs`] constrains the ten one-step parameters; for any other
    /// `dim` there is no physical set and it is plain LS (the identification
    /// configuration refuses that pairing).
    pub fn build(&self, kind: EstimatorKind, dim: usize) -> Box<dyn Estimator> {
        match kind {
            EstimatorKind::PhysicalLs if dim == 10 => Box::new(ConsistentLs::new(self.ls.clone())),
            EstimatorKind::PhysicalLs => Box::new(BatchLs::new(dim, self.ls.clone())),
            EstimatorKind::Ls => Box::new(BatchLs::new(dim, self.ls.clone())),
            EstimatorKind::Rls => Box::new(Rls::new(dim, self.rls.clone())),
            EstimatorKind::Apsa => Box::new(Apsa::new(dim, self.apsa.clone())),
            EstimatorKind::RlsApsa => Box::new(Hybrid::new(dim, self.rls_apsa.clone())),
            EstimatorKind::Tls => Box::new(Tls::new(dim, self.tls.clone())),
            EstimatorKind::Rtls => Box::new(Tls::new(dim, self.rtls.clone())),
        }
    }
}

/// Settings of both steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tuning {
    /// Step 1 (`[1/m, a]`), two-step form only.
    pub step1: StepSettings,
    /// Step 2 (`I#`), and the one-step form.
    pub step2: StepSettings,
}

impl Default for Tuning {
    /// Table 5.
    fn default() -> Self {
        Self {
            step1: StepSettings::paper(PaperStep::One),
            step2: StepSettings::paper(PaperStep::Two),
        }
    }
}

impl Tuning {
    /// Both steps' checks, the field prefixed by its step (`step1.rls.lambda: ...`).
    pub fn validate(&self) -> Result<(), KeyError> {
        self.step1.validate().map_err(|e| e.prefixed("step1"))?;
        self.step2.validate().map_err(|e| e.prefixed("step2"))
    }
}

fn positive(field: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(field, format!("must be positive, got {v}")))
    }
}

fn unit_interval(field: &str, v: f64) -> Result<(), KeyError> {
    if (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(KeyError::new(field, format!("must be in [0, 1), got {v}")))
    }
}

fn lambda(field: &str, v: f64) -> Result<(), KeyError> {
    if v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(KeyError::new(field, format!("must be in (0, 1], got {v}")))
    }
}

fn check_rls(prefix: &str, c: &RlsConfig) -> Result<(), KeyError> {
    lambda(&format!("{prefix}.lambda"), c.lambda)?;
    match &c.initial_covariance {
        InitialCovariance::Scaled(d) => positive(&format!("{prefix}.initial_covariance"), *d),
        InitialCovariance::Auto { factor } => {
            positive(&format!("{prefix}.initial_covariance.factor"), *factor)
        }
        InitialCovariance::Diagonal(v) => v
            .iter()
            .try_for_each(|d| positive(&format!("{prefix}.initial_covariance"), *d)),
    }
}

fn check_apsa(prefix: &str, c: &ApsaConfig) -> Result<(), KeyError> {
    positive(&format!("{prefix}.mu"), c.mu)?;
    if !(c.eps.is_finite() && c.eps >= 0.0) {
        return Err(KeyError::new(
            format!("{prefix}.eps"),
            format!("must be >= 0, got {}", c.eps),
        ));
    }
    if !(1..=1000).contains(&c.memory) {
        return Err(KeyError::new(
            format!("{prefix}.memory"),
            format!("must be 1 to 1000 blocks, got {}", c.memory),
        ));
    }
    Ok(())
}

fn check_tls(prefix: &str, c: &TlsConfig) -> Result<(), KeyError> {
    lambda(&format!("{prefix}.lambda"), c.lambda)?;
    if let TlsMode::InversePower { iterations: 0 } = c.mode {
        return Err(KeyError::new(
            format!("{prefix}.mode.inverse_power.iterations"),
            "must be at least 1",
        ));
    }
    if let ColumnScaling::Given(v) = &c.scaling
        && v.iter().any(|x| !(x.is_finite() && *x > 0.0))
    {
        return Err(KeyError::new(
            format!("{prefix}.scaling.given"),
            "every factor must be positive",
        ));
    }
    positive(
        &format!("{prefix}.min_last_component"),
        c.min_last_component,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table5_is_the_default_and_valid() {
        let t = Tuning::default();
        assert_eq!(t.step1.rls.lambda, 0.999);
        assert_eq!(t.step2.rls.lambda, 0.9995);
        assert_eq!(t.step1.apsa.mu, 1e-5);
        assert_eq!(t.step2.apsa.mu, 0.01);
        assert_eq!((t.step1.apsa.memory, t.step1.apsa.eps), (2, 1.0));
        assert_eq!(t.step1.rls_apsa.rho_1, 5e-4);
        assert_eq!(t.step2.rls_apsa.rho_1, 0.01);
        assert_eq!(t.step2.rtls.lambda, 0.9995);
        t.validate().unwrap();
    }

    #[test]
    fn validation_names_the_field() {
        let mut t = Tuning::default();
        t.step2.rls_apsa.apsa.memory = 0;
        assert_eq!(
            t.validate().unwrap_err(),
            KeyError::new(
                "step2.rls-apsa.apsa.memory",
                "must be 1 to 1000 blocks, got 0"
            )
        );
        let mut t = Tuning::default();
        t.step1.rls.lambda = 0.0;
        assert_eq!(
            t.validate().unwrap_err().to_string(),
            "step1.rls.lambda: must be in (0, 1], got 0"
        );
    }
}
