//! A lane: one method paired with one estimator, in the two-step form (theta1 then theta2
//! with the current centroid) or the one-step form (all ten parameters at once).
//! See docs/design.md sections 4 and 9.

use super::output::{EstimateRow, EventRow, Method, Parameters};
use super::regressor::{MethodRows, Window};
use crate::estimate::{Estimator, EstimatorKind, Solver, SwitchEvent, Tuning};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

/// How the ten parameters are solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// The paper's order: `[1/m, a]` first, then `I#` with the current `a`.
    TwoStep,
    /// All ten at once (docs/design.md section 8), rows weighted to balance units.
    OneStep,
}

/// Row weights of the one-step form: step-1 rows (s/m) and step-2 rows (1/(kg m^2/s)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowWeights {
    /// Weight of the linear-momentum rows.
    pub linear: f64,
    /// Weight of the angular-momentum rows.
    pub angular: f64,
}

/// Batch step 2 of the two-step form: since `b2 = c - G a` is linear in `a`, the normal
/// equations keep `A2^T A2`, `A2^T c` and `A2^T G` apart and are solved with the latest `a`,
/// so early windows (when `a` was still poor) do not bias the answer.
#[derive(Default)]
struct Step2Normal {
    ata: nalgebra::Matrix6<f64>,
    atc: nalgebra::Vector6<f64>,
    atg: nalgebra::Matrix6x3<f64>,
}

impl Step2Normal {
    fn solve(&self, a: &Vector3<f64>) -> DVector<f64> {
        let rhs = self.atc - self.atg * a;
        let m = DMatrix::from_column_slice(6, 6, self.ata.as_slice());
        crate::estimate::solve_normal_equations(
            &m,
            &DVector::from_column_slice(rhs.as_slice()),
            1e-12,
        )
    }
}

enum Solvers {
    Two(Box<dyn Estimator>, Box<dyn Estimator>),
    TwoBatch(Box<dyn Estimator>, Box<Step2Normal>),
    One(Box<dyn Estimator>),
}

/// Batch means of a one-step LS lane: a fresh batch LS per `period` seconds of windows,
/// whose estimates give the full-data estimate's 95% interval
/// ([`crate::estimate::batch_means`]).
struct Segments {
    period: f64,
    index: Option<i64>,
    current: Option<(Box<dyn Estimator>, usize)>,
    /// Most windows any closed batch had.
    largest: usize,
    done: Vec<Vec<f64>>,
    tuning: crate::estimate::StepSettings,
}

impl Segments {
    /// Closes the current batch; it counts if it has at least half the windows of the
    /// largest batch so far (and 10), so a short tail at the end does not.
    fn close(&mut self) {
        if let Some((est, n)) = self.current.take()
            && n >= (self.largest / 2).max(10)
        {
            self.largest = self.largest.max(n);
            let p = Parameters::from_theta(&est.estimate());
            self.done.push(p.values().to_vec());
        }
    }

    fn push(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) {
        let k = (t / self.period).floor() as i64;
        if self.index != Some(k) {
            self.close();
            self.index = Some(k);
            self.current = Some((self.tuning.build(EstimatorKind::Ls, 10), 0));
        }
        if let Some((est, n)) = &mut self.current {
            est.update(t, a, b);
            *n += 1;
        }
    }
}

/// The 95% interval of a lane's final estimate, by batch means.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LaneUncertainty {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Batches (recording segments) behind the interval.
    pub batches: usize,
    /// Batch length, s.
    pub batch_s: f64,
    /// Half-width of the 95% interval of each of the ten parameters, in their units
    /// ([`super::output::PARAMETER_NAMES`] order).
    pub half_width_95: Vec<f64>,
}

/// One method x estimator pipeline.
pub struct Lane {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub kind: EstimatorKind,
    solvers: Solvers,
    segments: Option<Segments>,
}

impl Lane {
    /// A lane with `tuning`'s settings for its estimator (step 1 and step 2 in the
    /// two-step form, step 2's for the one-step form). A one-step LS lane also keeps batch
    /// means over `batch_s`-second segments unless it is 0 (see [`Lane::uncertainty`]).
    pub fn new(
        method: Method,
        kind: EstimatorKind,
        form: Form,
        tuning: &Tuning,
        batch_s: f64,
    ) -> Self {
        let solvers = match form {
            Form::TwoStep if kind == EstimatorKind::Ls => {
                Solvers::TwoBatch(tuning.step1.build(kind, 4), Box::default())
            }
            Form::TwoStep => Solvers::Two(tuning.step1.build(kind, 4), tuning.step2.build(kind, 6)),
            Form::OneStep => Solvers::One(tuning.step2.build(kind, 10)),
        };
        let segments = Some(batch_s)
            .filter(|p| *p > 0.0 && p.is_finite())
            .filter(|_| kind == EstimatorKind::Ls && form == Form::OneStep)
            .map(|period| Segments {
                period,
                index: None,
                current: None,
                largest: 0,
                done: Vec::new(),
                tuning: tuning.step2.clone(),
            });
        Self {
            method,
            kind,
            solvers,
            segments,
        }
    }

    /// Closes the batches and returns the 95% interval of the final estimate, when the
    /// lane kept batch means and had at least three full batches.
    pub fn uncertainty(&mut self) -> Option<LaneUncertainty> {
        let seg = self.segments.as_mut()?;
        seg.close();
        let half = crate::estimate::batch_means::half_width_95(&seg.done)?;
        Some(LaneUncertainty {
            method: self.method,
            estimator: self.kind,
            batches: seg.done.len(),
            batch_s: seg.period,
            half_width_95: half,
        })
    }

    /// Feeds a window; returns the estimate after it and any switching events.
    /// `one_step` is the window's weighted one-step regressor for this lane's method
    /// ([`super::config::one_step_rows`]), used by the one-step form.
    pub fn update(
        &mut self,
        index: u64,
        w: &Window,
        weights: RowWeights,
        one_step: &DMatrix<f64>,
    ) -> (EstimateRow, Vec<EventRow>) {
        let rows = w.rows(self.method);
        let step = match &mut self.solvers {
            Solvers::Two(e1, e2) => two_step(e1.as_mut(), e2.as_mut(), w.t1, rows),
            Solvers::TwoBatch(e1, n2) => two_step_batch(e1.as_mut(), n2, w.t1, rows),
            Solvers::One(e) => one_step_update(
                e.as_mut(),
                self.segments.as_mut(),
                w.t1,
                rows,
                weights,
                one_step,
            ),
        };
        let events = step
            .switches
            .into_iter()
            .enumerate()
            .filter_map(|(k, e)| {
                e.map(|event| EventRow {
                    method: self.method,
                    estimator: self.kind,
                    step: k as u8 + 1,
                    event,
                })
            })
            .collect();
        let parameters = Parameters::from_theta(&step.theta);
        let (physical, physical_reason) = parameters.physical();
        let row = EstimateRow {
            t: w.t1,
            window: index,
            method: self.method,
            estimator: self.kind,
            physical,
            physical_reason,
            parameters,
            solver_step1: step.solvers[0],
            solver_step2: step.solvers[1],
            residual_step1: step.residuals[0],
            residual_step2: step.residuals[1],
        };
        (row, events)
    }
}

/// What one window did to a lane's solvers.
struct StepResult {
    /// The ten parameters `[1/m, a, I#]`.
    theta: DVector<f64>,
    /// Norms of the a-priori residuals of step 1's and step 2's rows.
    residuals: [f64; 2],
    /// Active solver of step 1 and step 2 (the same solver twice in the one-step form and
    /// for batch step 2).
    solvers: [Solver; 2],
    /// A solver switch of step 1 and of step 2, if any.
    switches: [Option<SwitchEvent>; 2],
}

/// `[1/m, a]` then `I#` (10 values) from the two steps' estimates.
fn stack(theta1: &DVector<f64>, theta2: &DVector<f64>) -> DVector<f64> {
    let mut th = DVector::zeros(10);
    th.rows_mut(0, 4).copy_from(theta1);
    th.rows_mut(4, 6).copy_from(theta2);
    th
}

/// Step 1's update with the window's `[1/m, a]` rows.
fn step1_update(e1: &mut dyn Estimator, t: f64, rows: &MethodRows) -> crate::estimate::Update {
    e1.update(
        t,
        &DMatrix::from_column_slice(3, 4, rows.a1.as_slice()),
        &DVector::from_column_slice(rows.b1.as_slice()),
    )
}

/// The centroid `a` of step 1's estimate `[1/m, a]`.
fn centroid(theta1: &DVector<f64>) -> Vector3<f64> {
    Vector3::new(theta1[1], theta1[2], theta1[3])
}

/// The paper's two steps, both recursive: `[1/m, a]`, then `I#` with the new `a`.
fn two_step(
    e1: &mut dyn Estimator,
    e2: &mut dyn Estimator,
    t: f64,
    rows: &MethodRows,
) -> StepResult {
    let u1 = step1_update(e1, t, rows);
    let th1 = e1.estimate();
    let b2 = rows.c - rows.g * centroid(&th1);
    let u2 = e2.update(
        t,
        &DMatrix::from_column_slice(3, 6, rows.a2.as_slice()),
        &DVector::from_column_slice(b2.as_slice()),
    );
    StepResult {
        theta: stack(&th1, &e2.estimate()),
        residuals: [u1.residual.norm(), u2.residual.norm()],
        solvers: [e1.active_solver(), e2.active_solver()],
        switches: [u1.switch, u2.switch],
    }
}

/// The two steps with a batch step 2: its normal equations solved with the latest `a`
/// ([`Step2Normal`]); the residual is the a-priori one, before this window's rows.
fn two_step_batch(
    e1: &mut dyn Estimator,
    n2: &mut Step2Normal,
    t: f64,
    rows: &MethodRows,
) -> StepResult {
    let u1 = step1_update(e1, t, rows);
    let th1 = e1.estimate();
    let a = centroid(&th1);
    let (c, g) = (rows.c, rows.g);
    let r2 = (rows.a2 * n2.solve(&a).fixed_rows::<6>(0) - (c - g * a)).norm();
    let at = rows.a2.transpose();
    n2.ata += at * rows.a2;
    n2.atc += at * c;
    n2.atg += at * g;
    StepResult {
        theta: stack(&th1, &n2.solve(&a)),
        residuals: [u1.residual.norm(), r2],
        solvers: [e1.active_solver(); 2],
        switches: [None, None],
    }
}

/// All ten parameters at once, rows weighted by `weights` (and the batch means fed).
fn one_step_update(
    e: &mut dyn Estimator,
    segments: Option<&mut Segments>,
    t: f64,
    rows: &MethodRows,
    weights: RowWeights,
    one_step: &DMatrix<f64>,
) -> StepResult {
    let mut b = DVector::zeros(6);
    for r in 0..3 {
        b[r] = rows.b1[r] * weights.linear;
        b[3 + r] = rows.c[r] * weights.angular;
    }
    if let Some(seg) = segments {
        seg.push(t, one_step, &b);
    }
    let u = e.update(t, one_step, &b);
    StepResult {
        theta: e.estimate(),
        residuals: [
            u.residual.rows(0, 3).norm() / weights.linear,
            u.residual.rows(3, 3).norm() / weights.angular,
        ],
        solvers: [e.active_solver(); 2],
        switches: [u.switch, None],
    }
}
