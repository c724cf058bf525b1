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

/// Batch means of a one-step lane: a fresh batch LS per `period` seconds of windows. The
/// spread of their estimates, with the weight the lane's own summary gives each segment
/// ([`segment_weights`]), gives the summary's 95% interval
/// ([`crate::estimate::batch_means`]).
struct Segments {
    period: f64,
    index: Option<i64>,
    current: Option<(crate::estimate::BatchLs, usize)>,
    /// Most windows any closed batch had.
    largest: usize,
    /// Every batch's window count and its estimate if it counts (see [`Self::close`]).
    closed: Vec<(usize, Option<Vec<f64>>)>,
    tuning: crate::estimate::StepSettings,
}

impl Segments {
    /// Closes the current batch; it counts if it has at least half the windows of the
    /// largest batch so far (and 10), so a short tail at the end does not.
    fn close(&mut self) {
        if let Some((est, n)) = self.current.take() {
            let kept = (n >= (self.largest / 2).max(10)).then(|| {
                self.largest = self.largest.max(n);
                Parameters::from_theta(&est.solution()).values().to_vec()
            });
            self.closed.push((n, kept));
        }
    }

    fn push(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) {
        let k = (t / self.period).floor() as i64;
        if self.index != Some(k) {
            self.close();
            self.index = Some(k);
            self.current = Some((crate::estimate::BatchLs::new(10, self.tuning.ls.clone()), 0));
        }
        if let Some((est, n)) = &mut self.current {
            est.accumulate(t, a, b);
            *n += 1;
        }
    }
}

/// The weight of each batch in a lane's summary (the mean of its running estimate over
/// the last `summary_windows` windows), for batches of `counts` windows in time order:
/// window `j` enters the running estimate at window `s >= j` with weight
/// `lambda^(s - j)` (normalised over the windows so far; `lambda = 1` for batch LS), and the
/// summary averages those estimates. Batches that do not count (`kept` false) are left
/// out and the rest renormalised. The summary's variance is then
/// `var(batch estimate) * sum w_b^2`: `1/K` for `K` equal LS batches, nearer 1 when
/// forgetting keeps only the last batch.
fn segment_weights(
    counts: &[usize],
    kept: &[bool],
    lambda: f64,
    summary_windows: usize,
) -> Vec<f64> {
    let w: Vec<f64> = batch_sums(counts, lambda, summary_windows)
        .into_iter()
        .zip(kept)
        .filter_map(|(sum, &k)| k.then_some(sum))
        .collect();
    let total: f64 = w.iter().sum();
    w.iter().map(|x| x / total).collect()
}

/// Per batch of `counts` windows, the summed weight of its windows in the summary over
/// the last `summary_windows` windows ([`segment_weights`]), by the backward recurrence
/// `acc(j) = sum_{s >= max(j, s0)} lambda^(s - j) / z(s)`, `z(s) = sum_{j <= s} lambda^(s - j)`.
/// Run batch by batch from the last, holding one batch's values at a time (not one per
/// window of the run: docs/design.md section 14, peak memory flat in the recording's
/// length), each batch summed in window order.
fn batch_sums(counts: &[usize], lambda: f64, summary_windows: usize) -> Vec<f64> {
    let n: usize = counts.iter().sum();
    let s0 = n.saturating_sub(summary_windows.max(1));
    let z = |s: usize| {
        if lambda >= 1.0 {
            (s + 1) as f64
        } else {
            (1.0 - lambda.powi(s as i32 + 1)) / (1.0 - lambda)
        }
    };
    let mut sums = vec![0.0; counts.len()];
    let mut batch = Vec::new();
    let (mut acc, mut end) = (0.0, n);
    for (b, &c) in counts.iter().enumerate().rev() {
        let start = end - c;
        batch.clear();
        batch.resize(c, 0.0);
        for j in (start..end).rev() {
            acc *= lambda;
            if j >= s0 {
                acc += 1.0 / z(j);
            }
            batch[j - start] = acc;
        }
        sums[b] = batch.iter().sum();
        end = start;
    }
    sums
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
    /// Effective number of batches behind the summary, `1 / sum w_b^2` (the batch count
    /// for LS; fewer when the estimator forgets).
    pub effective_batches: f64,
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
    /// Forgetting factor per window of the estimator, for the batch weights (1 for LS).
    forgetting: f64,
    /// Span of the summary (the mean of the last `summary_s` of estimates), s.
    summary_s: f64,
}

/// The time spans a lane's interval depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spans {
    /// Batch length of the batch means, s; 0 = no interval.
    pub batch_s: f64,
    /// The summary's span (config `summary_span`), s.
    pub summary_s: f64,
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
        spans: Spans,
    ) -> Self {
        let solvers = match form {
            Form::TwoStep if kind == EstimatorKind::Ls => {
                Solvers::TwoBatch(tuning.step1.build(kind, 4), Box::default())
            }
            Form::TwoStep => Solvers::Two(tuning.step1.build(kind, 4), tuning.step2.build(kind, 6)),
            Form::OneStep => Solvers::One(tuning.step2.build(kind, 10)),
        };
        let forgetting = match kind {
            EstimatorKind::Ls | EstimatorKind::PhysicalLs | EstimatorKind::Tls => Some(1.0),
            EstimatorKind::Rls => Some(tuning.step2.rls.lambda),
            _ => None,
        };
        let segments = Some(spans.batch_s)
            .filter(|p| *p > 0.0 && p.is_finite())
            .filter(|_| form == Form::OneStep && forgetting.is_some())
            .map(|period| Segments {
                period,
                index: None,
                current: None,
                largest: 0,
                closed: Vec::new(),
                tuning: tuning.step2.clone(),
            });
        Self {
            method,
            kind,
            solvers,
            segments,
            forgetting: forgetting.unwrap_or(1.0),
            summary_s: spans.summary_s,
        }
    }

    /// Closes the batches and returns the 95% interval of the lane's summary estimate,
    /// when the lane kept batch means (one-step LS, physical LS, TLS and RLS lanes) and had
    /// at least three full batches.
    pub fn uncertainty(&mut self) -> Option<LaneUncertainty> {
        let seg = self.segments.as_mut()?;
        seg.close();
        let counts: Vec<usize> = seg.closed.iter().map(|(n, _)| *n).collect();
        let kept: Vec<bool> = seg.closed.iter().map(|(_, e)| e.is_some()).collect();
        let done: Vec<Vec<f64>> = seg.closed.iter().filter_map(|(_, e)| e.clone()).collect();
        let per_second = seg.largest as f64 / seg.period;
        let summary_windows = (self.summary_s * per_second).round() as usize;
        let weights = segment_weights(&counts, &kept, self.forgetting, summary_windows);
        let half = crate::estimate::batch_means::half_width_95_weighted(&done, &weights)?;
        Some(LaneUncertainty {
            method: self.method,
            estimator: self.kind,
            batches: done.len(),
            batch_s: seg.period,
            effective_batches: 1.0 / weights.iter().map(|w| w * w).sum::<f64>(),
            half_width_95: half,
        })
    }

    /// Closes the batches and returns each batch's estimate in time order (ten parameter
    /// values, docs/design.md section 14), `None` for a batch that does not count; `None`
    /// for a lane without batch means.
    pub fn batch_estimates(&mut self) -> Option<Vec<Option<Vec<f64>>>> {
        let seg = self.segments.as_mut()?;
        seg.close();
        Some(seg.closed.iter().map(|(_, e)| e.clone()).collect())
    }

    /// Adds `shift[j]` to batch `j`'s estimate (ten parameter values, in their units), for
    /// the batches that count and have a shift: the bias compensation of each batch
    /// (docs/design.md section 14, "Bias compensation of the base-rate noise"), so that the
    /// interval measures the compensated estimate's spread. Closes the batches.
    pub fn shift_batches(&mut self, shift: &[Option<[f64; 10]>]) {
        let Some(seg) = self.segments.as_mut() else {
            return;
        };
        seg.close();
        for ((_, e), d) in seg.closed.iter_mut().zip(shift) {
            if let (Some(e), Some(d)) = (e.as_mut(), d) {
                e.iter_mut().zip(d).for_each(|(x, dx)| *x += dx);
            }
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
        let step = self.step(w, weights, one_step);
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

    /// [`Self::update`]'s estimate alone, ten parameter values in their units, without
    /// the physical verdict or the events: for the re-solves and the bias compensation's
    /// copies, whose summaries take only the values.
    pub fn update_values(
        &mut self,
        w: &Window,
        weights: RowWeights,
        one_step: &DMatrix<f64>,
    ) -> [f64; 10] {
        Parameters::from_theta(&self.step(w, weights, one_step).theta).values()
    }

    /// Feeds a window to the solvers.
    fn step(&mut self, w: &Window, weights: RowWeights, one_step: &DMatrix<f64>) -> StepResult {
        let rows = w.rows(self.method);
        match &mut self.solvers {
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
        }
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

#[cfg(test)]
mod tests {
    use super::segment_weights;

    /// LS and its final estimate: every window weighs the same, so batches weigh by their
    /// window counts; a left-out batch is renormalised away.
    #[test]
    fn ls_weighs_batches_by_their_windows() {
        let w = segment_weights(&[100, 100, 50, 100], &[true; 4], 1.0, 1);
        for (got, want) in w.iter().zip([100.0, 100.0, 50.0, 100.0]) {
            assert!((got - want / 350.0).abs() < 1e-12, "{w:?}");
        }
        let w = segment_weights(&[100, 100, 100, 7], &[true, true, true, false], 1.0, 1);
        assert_eq!(w.len(), 3);
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(w.iter().all(|x| (x - 1.0 / 3.0).abs() < 0.01), "{w:?}");
    }

    /// Strong forgetting (memory ~10 windows of batches of 100): the last batch carries
    /// nearly all the weight; the mean over a longer summary spreads it back.
    #[test]
    fn forgetting_concentrates_the_weight_on_the_last_batches() {
        let w = segment_weights(&[100; 10], &[true; 10], 0.9, 1);
        assert!(w[9] > 0.99, "{w:?}");
        let w = segment_weights(&[100; 10], &[true; 10], 0.9, 300);
        assert!(
            (w[9] - w[8]).abs() < 0.05 && (w[7] - w[8]).abs() < 0.01,
            "{w:?}"
        );
        assert!(w[6] < 0.05 && w[0] < 1e-6, "{w:?}");
    }

    /// The definition with one value per window of the run, as it was computed before the
    /// batch-by-batch recurrence.
    fn per_window(
        counts: &[usize],
        kept: &[bool],
        lambda: f64,
        summary_windows: usize,
    ) -> Vec<f64> {
        let n: usize = counts.iter().sum();
        let s0 = n.saturating_sub(summary_windows.max(1));
        let z = |s: usize| {
            if lambda >= 1.0 {
                (s + 1) as f64
            } else {
                (1.0 - lambda.powi(s as i32 + 1)) / (1.0 - lambda)
            }
        };
        let mut window = vec![0.0; n];
        let mut acc = 0.0;
        for j in (0..n).rev() {
            acc *= lambda;
            if j >= s0 {
                acc += 1.0 / z(j);
            }
            window[j] = acc;
        }
        let mut w = Vec::new();
        let mut start = 0;
        for (&c, &k) in counts.iter().zip(kept) {
            let sum: f64 = window[start..start + c].iter().sum();
            if k {
                w.push(sum);
            }
            start += c;
        }
        let total: f64 = w.iter().sum();
        w.iter().map(|x| x / total).collect()
    }

    /// Holding one batch at a time gives the per-window definition's weights bit for bit.
    #[test]
    fn batch_by_batch_weights_equal_the_per_window_definition() {
        let counts = [1000, 997, 1000, 3, 1000, 1000, 250];
        let kept = [true, true, true, false, true, true, false];
        for lambda in [1.0, 0.999, 0.9] {
            for summary in [1, 999, 1000, 2500, 10_000] {
                let (got, want) = (
                    segment_weights(&counts, &kept, lambda, summary),
                    per_window(&counts, &kept, lambda, summary),
                );
                assert_eq!(
                    got.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    want.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    "lambda {lambda}, summary {summary}"
                );
            }
        }
    }
}
