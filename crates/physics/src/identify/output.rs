//! What identification produces: per-window estimates, events, and the summary table.
//! Plain data for the sinks (Rerun, Parquet, reports); object frame, SI units.
//! See docs/design.md sections 4 and 14.

use crate::estimate::{EstimatorKind, Solver, SwitchEvent};
use crate::model::{InertiaVector, check_inertia, inertia_from_vector};
use crate::telemetry::InertialParameters;
use nalgebra::Vector3;
use serde::Serialize;

/// The two identification methods.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Momentum conservation (the paper's conventional method).
    Momentum,
    /// Contact force and wrist wrench (the paper's modified method).
    Contact,
}

impl Method {
    /// Lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Momentum => "momentum",
            Method::Contact => "contact",
        }
    }
}

/// What a batch-means interval covers (the `ci95_covers` of [`SummaryRow`]): the random
/// error of the estimate, not a bias every batch shares (docs/design.md section 14).
pub const RANDOM_ERROR_ONLY: &str = "random error only";

/// What an interval covers when the configuration states the spacecraft model's
/// uncertainty (`[spacecraft_uncertainty]`): the random error and that model's share,
/// propagated by re-solving (docs/design.md section 14).
pub const WITH_SPACECRAFT_MODEL: &str = "random error and the stated spacecraft-model uncertainty";

/// The `ci95_covers` constant a stored text names, for rows read back from a table.
pub fn ci95_covers_of(text: &str) -> Option<&'static str> {
    [RANDOM_ERROR_ONLY, WITH_SPACECRAFT_MODEL]
        .into_iter()
        .find(|c| *c == text)
}

/// Why the default lanes leave out the momentum method's `ls-physical` lane when the
/// configuration states no spacecraft-model uncertainty ([`OmittedLane::reason`];
/// docs/design.md section 14).
pub const MOMENTUM_PHYSICAL_UNSTATED: &str = "no [spacecraft_uncertainty] stated; a physical projection of a biased fit moves it further from the truth, docs/design.md section 14";

/// A lane (method x estimator) the configuration's estimators name but the run leaves
/// out, and why ([`super::IdentifyConfig::omitted_lanes`]): every output says so where the
/// lane would be (terminal, `identify --json`'s `omitted_lanes`, report, Parquet metadata).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct OmittedLane {
    /// Method.
    pub method: Method,
    /// Estimator (`ls-physical` spelled as everywhere else).
    pub estimator: EstimatorKind,
    /// Why it is not run.
    pub reason: &'static str,
}

impl OmittedLane {
    /// One line: `momentum ls-physical: not run (REASON)`.
    pub fn describe(&self) -> String {
        format!(
            "{} {}: not run ({})",
            self.method.name(),
            self.estimator.name(),
            self.reason
        )
    }
}

/// Names of the ten parameters in output order.
pub const PARAMETER_NAMES: [&str; 10] = [
    "m", "ax", "ay", "az", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz",
];

/// Units of the ten parameters in output order.
pub const PARAMETER_UNITS: [&str; 10] = [
    "kg", "m", "m", "m", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2",
];

/// The ten parameters: mass (kg), `^U a_U` (m, object frame), `I#` (kg m^2, about the
/// centre of mass, object frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Parameters {
    /// Mass, kg; `None` while the estimate of 1/m is not positive.
    pub mass: Option<f64>,
    /// Centroid offset, m.
    pub com: [f64; 3],
    /// `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`, kg m^2.
    pub inertia: [f64; 6],
}

impl Parameters {
    /// From `1/m`, `a` and `I#`.
    pub fn new(inverse_mass: f64, com: Vector3<f64>, inertia: &InertiaVector) -> Self {
        let mass =
            (inverse_mass > 0.0 && (1.0 / inverse_mass).is_finite()).then(|| 1.0 / inverse_mass);
        Self {
            mass,
            com: com.into(),
            inertia: (*inertia).into(),
        }
    }

    /// The scale each parameter's error is stated against when these are the true values
    /// ("object scale", docs/design.md): the mass for the mass, `|a_U|` for the centroid
    /// components, each principal inertia for itself, the largest of `|Ixx|, |Iyy|, |Izz|`
    /// for the products. One definition for the summary table and the viewer.
    pub fn error_scales(&self) -> [f64; 10] {
        let v = self.values();
        let a = (v[1] * v[1] + v[2] * v[2] + v[3] * v[3]).sqrt();
        let i = v[4].abs().max(v[7].abs()).max(v[9].abs());
        std::array::from_fn(|k| match k {
            0 | 4 | 7 | 9 => v[k].abs(),
            1..=3 => a,
            _ => i,
        })
    }

    /// [`Self::values`] with the mass NaN while it is unknown (for plots and series).
    pub fn values_nan_mass(&self) -> [f64; 10] {
        let mut v = self.values();
        if self.mass.is_none() {
            v[0] = f64::NAN;
        }
        v
    }

    /// From the ten values of a solver's `theta = [1/m, a, I#]`.
    pub fn from_theta(theta: &nalgebra::DVector<f64>) -> Self {
        let inertia = nalgebra::Vector6::from_iterator(theta.rows(4, 6).iter().copied());
        Self::new(
            theta[0],
            Vector3::new(theta[1], theta[2], theta[3]),
            &inertia,
        )
    }

    /// The ten values in [`PARAMETER_NAMES`] order (mass NaN-free: 0 when unknown).
    pub fn values(&self) -> [f64; 10] {
        let i = self.inertia;
        [
            self.mass.unwrap_or(0.0),
            self.com[0],
            self.com[1],
            self.com[2],
            i[0],
            i[1],
            i[2],
            i[3],
            i[4],
            i[5],
        ]
    }

    /// Whether this estimate is a physical body, strictly (no allowance for its
    /// uncertainty, so [`Physical::Yes`] or [`Physical::No`]): positive mass, and an inertia
    /// about the centroid that is positive definite and meets the triangle inequality.
    /// With the reason when it is not.
    pub fn physical(&self) -> (Physical, Option<String>) {
        let reason = match self.mass {
            None => Some("mass estimate is not positive".to_string()),
            Some(_) => check_inertia(
                "object",
                &inertia_from_vector(&InertiaVector::from(self.inertia)),
            )
            .err()
            .map(|e| format!("inertia {}", e.reason)),
        };
        match reason {
            None => (Physical::Yes, None),
            Some(r) => (Physical::No, Some(r)),
        }
    }

    /// The truth in this form.
    pub fn from_truth(t: &InertialParameters) -> Self {
        Self::new(
            1.0 / t.mass,
            t.com,
            &crate::model::inertia_to_vector(&t.inertia),
        )
    }
}

/// One estimate of one lane (method x estimator) after one window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimateRow {
    /// Window end, s on the aligned timeline.
    pub t: f64,
    /// Window index.
    pub window: u64,
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// The estimate.
    pub parameters: Parameters,
    /// Active solver of step 1 (the only step in the one-step form).
    pub solver_step1: Solver,
    /// Active solver of step 2 (equal to step 1 in the one-step form).
    pub solver_step2: Solver,
    /// Norm of the a-priori residual (Eq 75) of step 1's rows.
    pub residual_step1: f64,
    /// Norm of the a-priori residual of step 2's rows.
    pub residual_step2: f64,
    /// Whether the estimate is a physical body ([`Parameters::physical`]: strictly, so
    /// yes or no).
    pub physical: Physical,
    /// Why not, when it is not.
    pub physical_reason: Option<String>,
}

/// A solver switch of one lane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventRow {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Step (1 or 2; 1 in the one-step form).
    pub step: u8,
    /// The estimator's event (time, solvers, criterion, threshold, value).
    pub event: SwitchEvent,
}

/// The identifiability of one method's data at one window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IdentifiabilityRow {
    /// Window end, s.
    pub t: f64,
    /// Method.
    pub method: Method,
    /// Condition number of the (Jacobi-scaled) accumulated information matrix.
    pub condition: f64,
    /// Whether it is above the configured threshold.
    pub ill_conditioned: bool,
}

/// One cell group of the paper's Table 6: one parameter for one lane.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SummaryRow {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Parameter name ([`PARAMETER_NAMES`]).
    pub parameter: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Mean over the last `span` seconds.
    pub mean: f64,
    /// True value, when the recording has truth.
    pub truth: Option<f64>,
    /// Error in %: relative to the true value for mass and principal inertias, to `|a_U|`
    /// for the centroid, to the largest principal inertia for products of inertia.
    pub error_percent: Option<f64>,
    /// Absolute error in the parameter's unit.
    pub error_abs: Option<f64>,
    /// Half-width of the 95% interval of the lane's estimate (batch means), in the
    /// parameter's unit; for lanes that keep batch means (one-step LS).
    pub ci95: Option<f64>,
    /// What the interval covers, beside every `ci95`: [`RANDOM_ERROR_ONLY`], where a bias
    /// every batch shares, such as the momentum method's spacecraft-model error, is not in
    /// it; or [`WITH_SPACECRAFT_MODEL`] when the configuration states the spacecraft
    /// model's uncertainty (docs/design.md section 14). `None` without an interval.
    pub ci95_covers: Option<&'static str>,
    /// Whether the lane's summary estimate (its ten means together) is a physical body;
    /// the same on every row of a lane ([`Physical`]).
    pub physical: Physical,
    /// How far from physical, when it is not (`physical` marginal or no).
    pub physical_reason: Option<String>,
    /// For a marginal lane: this parameter in the nearest physical body (mass and centroid
    /// as estimated, the inertia projected: [`super::physical::nearest_physical`]).
    pub nearest_physical: Option<f64>,
}

/// The lanes (method, estimator) of summary rows, in first-seen order.
pub fn lanes(rows: &[SummaryRow]) -> Vec<(Method, EstimatorKind)> {
    let mut lanes: Vec<(Method, EstimatorKind)> = Vec::new();
    for r in rows {
        if !lanes
            .iter()
            .any(|(m, e)| *m == r.method && *e == r.estimator)
        {
            lanes.push((r.method, r.estimator));
        }
    }
    lanes
}

/// Physical consistency of an estimate: positive mass, and an inertia about the centroid
/// that is positive definite and satisfies the triangle inequality (each principal moment
/// at most the sum of the other two). Per window ([`EstimateRow::physical`]) the test is
/// strict, yes or no; the summary ([`SummaryRow::physical`]) weighs the margin against the
/// lane's uncertainty and can say marginal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Physical {
    /// A physical body.
    Yes,
    /// Outside the physical set by less than the estimate's uncertainty (the 95% interval
    /// where the lane has one, else 1% of the largest principal moment): a body at the
    /// edge, such as a thin plate, estimated with noise. Project it before using it as a
    /// model.
    Marginal,
    /// Clearly not a physical body (or the mass is not positive).
    No,
}

impl Physical {
    /// `yes`, `marginal` or `no`.
    pub fn name(self) -> &'static str {
        match self {
            Physical::Yes => "yes",
            Physical::Marginal => "marginal",
            Physical::No => "no",
        }
    }
}
