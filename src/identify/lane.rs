//! A lane: one method paired with one estimator, in the two-step form (theta1 then theta2
//! with the current centroid) or the one-step form (all ten parameters at once).

use super::output::{EstimateRow, EventRow, Method, Parameters};
use super::regressor::Window;
use crate::estimate::{Estimator, EstimatorKind, Tuning};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

/// How the ten parameters are solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// The paper's order: `[1/m, a]` first, then `I#` with the current `a`.
    TwoStep,
    /// All ten at once (DESIGN.md section 8), rows weighted to balance units.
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

/// One method x estimator pipeline.
pub struct Lane {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub kind: EstimatorKind,
    solvers: Solvers,
}

impl Lane {
    /// A lane with `tuning`'s settings for its estimator (step 1 and step 2 in the
    /// two-step form, step 2's for the one-step form).
    pub fn new(method: Method, kind: EstimatorKind, form: Form, tuning: &Tuning) -> Self {
        let solvers = match form {
            Form::TwoStep if kind == EstimatorKind::Ls => {
                Solvers::TwoBatch(tuning.step1.build(kind, 4), Box::default())
            }
            Form::TwoStep => Solvers::Two(tuning.step1.build(kind, 4), tuning.step2.build(kind, 6)),
            Form::OneStep => Solvers::One(tuning.step2.build(kind, 10)),
        };
        Self {
            method,
            kind,
            solvers,
        }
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
        let rows = *w.rows(self.method);
        let (a1, c, g) = (rows.a1, rows.c, rows.g);
        let mut events = Vec::new();
        let estimator = self.kind.name();
        let method = self.method;
        let mut push = |step: u8, e: Option<crate::estimate::SwitchEvent>| {
            if let Some(event) = e {
                events.push(EventRow {
                    method,
                    estimator,
                    step,
                    event,
                });
            }
        };
        let (theta, r1, r2, s1, s2) = match &mut self.solvers {
            Solvers::Two(e1, e2) => {
                let u1 = e1.update(
                    w.t1,
                    &DMatrix::from_column_slice(3, 4, a1.as_slice()),
                    &DVector::from_column_slice(rows.b1.as_slice()),
                );
                push(1, u1.switch);
                let th1 = e1.estimate();
                let a = Vector3::new(th1[1], th1[2], th1[3]);
                let b2 = c - g * a;
                let u2 = e2.update(
                    w.t1,
                    &DMatrix::from_column_slice(3, 6, rows.a2.as_slice()),
                    &DVector::from_column_slice(b2.as_slice()),
                );
                push(2, u2.switch);
                let th2 = e2.estimate();
                let mut th = DVector::zeros(10);
                th.rows_mut(0, 4).copy_from(&th1);
                th.rows_mut(4, 6).copy_from(&th2);
                (
                    th,
                    u1.residual.norm(),
                    u2.residual.norm(),
                    e1.active_solver(),
                    e2.active_solver(),
                )
            }
            Solvers::TwoBatch(e1, n2) => {
                let u1 = e1.update(
                    w.t1,
                    &DMatrix::from_column_slice(3, 4, a1.as_slice()),
                    &DVector::from_column_slice(rows.b1.as_slice()),
                );
                let th1 = e1.estimate();
                let a = Vector3::new(th1[1], th1[2], th1[3]);
                let r2 = (rows.a2 * n2.solve(&a).fixed_rows::<6>(0) - (c - g * a)).norm();
                let at = rows.a2.transpose();
                n2.ata += at * rows.a2;
                n2.atc += at * c;
                n2.atg += at * g;
                let mut th = DVector::zeros(10);
                th.rows_mut(0, 4).copy_from(&th1);
                th.rows_mut(4, 6).copy_from(&n2.solve(&a));
                (
                    th,
                    u1.residual.norm(),
                    r2,
                    e1.active_solver(),
                    e1.active_solver(),
                )
            }
            Solvers::One(e) => {
                let mut b = DVector::zeros(6);
                for r in 0..3 {
                    b[r] = rows.b1[r] * weights.linear;
                    b[3 + r] = c[r] * weights.angular;
                }
                let u = e.update(w.t1, one_step, &b);
                push(1, u.switch);
                let r1 = u.residual.rows(0, 3).norm() / weights.linear;
                let r2 = u.residual.rows(3, 3).norm() / weights.angular;
                (e.estimate(), r1, r2, e.active_solver(), e.active_solver())
            }
        };
        let inertia = nalgebra::Vector6::from_iterator(theta.rows(4, 6).iter().copied());
        let parameters = Parameters::new(
            theta[0],
            Vector3::new(theta[1], theta[2], theta[3]),
            &inertia,
        );
        let row = EstimateRow {
            t: w.t1,
            window: index,
            method: self.method,
            estimator,
            verdict: parameters.verdict(),
            parameters,
            solver_step1: s1,
            solver_step2: s2,
            residual_step1: r1,
            residual_step2: r2,
        };
        (row, events)
    }
}
