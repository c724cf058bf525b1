//! Per-lane series (estimates, truth, errors, residuals, physical verdict, switch markers),
//! identifiability per method, and the `events` text log.

use super::RerunError;
use super::columns::{Columns, SeriesId, Style, TIMELINE};
use super::scene::{TRUTH_COLOR, method_color};
use crate::estimate::{EstimatorKind, SwitchCriterion};
use crate::identify::output::PARAMETER_NAMES;
use crate::identify::{EstimateRow, EventRow, IdentifiabilityRow, Method, Parameters, Physical};
use ::rerun::{RecordingStream, TextLog, TextLogLevel};

/// Recording time between two rows of a lane's series (and of the truth and the
/// identifiability), s: at most 20 rows per second; a row with a solver switch always goes.
pub const SERIES_PERIOD: f64 = 0.05;

/// `c` mixed towards white by `i / n` (at most 60 %), one shade per estimator.
pub(super) fn shade(c: [u8; 3], i: usize, n: usize) -> [u8; 3] {
    let f = 0.6 * i as f64 / n.max(1) as f64;
    c.map(|x| (x as f64 + (255.0 - x as f64) * f).round() as u8)
}

struct Lane {
    method: Method,
    estimator: EstimatorKind,
    est: [SeriesId; 10],
    err: Option<[SeriesId; 10]>,
    res: [SeriesId; 2],
    physical: SeriesId,
    marks: [Option<SeriesId>; 10],
    color: [u8; 3],
    pending: Vec<EventRow>,
    last_physical: Option<Physical>,
    last_t: Option<f64>,
}

struct Ident {
    method: Method,
    series: SeriesId,
    ill: Option<bool>,
    last_t: Option<f64>,
}

/// Truth and scales for the error series ([`Parameters::error_scales`], as in the
/// summary table).
#[derive(Clone, Copy)]
struct Truth {
    p: Parameters,
    scales: [f64; 10],
}

/// The lane table.
pub(super) struct Lanes {
    truth: Option<Truth>,
    truth_ids: Option<[SeriesId; 10]>,
    estimators: Vec<EstimatorKind>,
    lanes: Vec<Lane>,
    idents: Vec<Ident>,
    last_truth: Option<f64>,
}

impl Lanes {
    /// Lanes of a run with this truth and these estimators (for colours).
    pub(super) fn new(truth: Option<Parameters>, estimators: Vec<EstimatorKind>) -> Self {
        let truth = truth.map(|p| Truth {
            p,
            scales: p.error_scales(),
        });
        Self {
            truth,
            truth_ids: None,
            estimators,
            lanes: Vec::new(),
            idents: Vec::new(),
            last_truth: None,
        }
    }

    /// The true parameters, when known.
    pub(super) fn truth(&self) -> Option<&Parameters> {
        self.truth.as_ref().map(|t| &t.p)
    }

    fn lane(
        &mut self,
        cols: &mut Columns,
        rec: &RecordingStream,
        method: Method,
        estimator: EstimatorKind,
    ) -> Result<usize, RerunError> {
        if let Some(i) = self
            .lanes
            .iter()
            .position(|l| l.method == method && l.estimator == estimator)
        {
            return Ok(i);
        }
        let k = self
            .estimators
            .iter()
            .position(|e| *e == estimator)
            .unwrap_or(self.estimators.len());
        let color = shade(method_color(method), k, self.estimators.len() + 1);
        let (m, e) = (method.name(), estimator.name());
        let label = format!("{m} {e}");
        let line = |name: &str| Style::Lines {
            names: vec![name.to_string()],
            colors: vec![color],
            width: 1.5,
        };
        let est =
            PARAMETER_NAMES.map(|p| cols.add(format!("estimates/{p}/{m}/{e}"), 1, line(&label)));
        let err = self.truth.map(|_| {
            PARAMETER_NAMES.map(|p| cols.add(format!("errors/{p}/{m}/{e}"), 1, line(&label)))
        });
        let res = [1, 2].map(|s| cols.add(format!("residuals/{m}/step{s}/{e}"), 1, line(&label)));
        let physical = cols.add(format!("physical/{m}/{e}"), 1, line(&label));
        if self.truth.is_some() && self.truth_ids.is_none() {
            let t = Style::Lines {
                names: vec!["truth".into()],
                colors: vec![TRUTH_COLOR],
                width: 2.5,
            };
            self.truth_ids = Some(
                PARAMETER_NAMES.map(|p| cols.add(format!("estimates/{p}/truth"), 1, t.clone())),
            );
        }
        cols.send_styles(rec)?;
        self.lanes.push(Lane {
            method,
            estimator,
            est,
            err,
            res,
            physical,
            marks: [None; 10],
            color,
            pending: Vec::new(),
            last_physical: None,
            last_t: None,
        });
        Ok(self.lanes.len() - 1)
    }

    /// One estimate row: estimates, truth, errors, residuals, physical verdict, and the
    /// markers of the switches reported for this lane since its previous row.
    pub(super) fn estimate(
        &mut self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &EstimateRow,
    ) -> Result<(), RerunError> {
        let i = self.lane(cols, rec, row.method, row.estimator)?;
        let v = row.parameters.values_nan_mass();
        let due =
            |last: Option<f64>| last.is_none_or(|l| row.t >= l + SERIES_PERIOD * (1.0 - 1e-6));
        let lane_due = !self.lanes[i].pending.is_empty() || due(self.lanes[i].last_t);
        if lane_due
            && due(self.last_truth)
            && let (Some(t), Some(ids)) = (self.truth, self.truth_ids)
        {
            self.last_truth = Some(row.t);
            for (id, x) in ids.iter().zip(t.p.values()) {
                cols.push(rec, *id, row.t, &[x])?;
            }
        }
        let truth = self.truth;
        let lane = &mut self.lanes[i];
        if lane_due {
            lane.last_t = Some(row.t);
            lane.series(cols, rec, row, &v, truth)?;
        }
        lane.physical(rec, row)?;
        lane.markers(cols, rec, row, &v)
    }
}

impl Lane {
    fn series(
        &self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &EstimateRow,
        v: &[f64; 10],
        truth: Option<Truth>,
    ) -> Result<(), RerunError> {
        for (k, id) in self.est.iter().enumerate() {
            cols.push(rec, *id, row.t, &[v[k]])?;
        }
        if let (Some(t), Some(err)) = (truth, self.err) {
            let tv = t.p.values();
            for (k, id) in err.iter().enumerate() {
                let scale = t.scales[k];
                let e = if scale > 0.0 {
                    100.0 * (v[k] - tv[k]) / scale
                } else {
                    f64::NAN
                };
                cols.push(rec, *id, row.t, &[e])?;
            }
        }
        cols.push(rec, self.res[0], row.t, &[row.residual_step1])?;
        cols.push(rec, self.res[1], row.t, &[row.residual_step2])?;
        let ok = row.physical == Physical::Yes;
        cols.push(rec, self.physical, row.t, &[if ok { 1.0 } else { 0.0 }])
    }

    /// A text log entry when the physical verdict changes.
    fn physical(&mut self, rec: &RecordingStream, row: &EstimateRow) -> Result<(), RerunError> {
        if self.last_physical != Some(row.physical) {
            let ok = row.physical == Physical::Yes;
            if self.last_physical.is_some() || !ok {
                let lane = format!("{} {}", row.method.name(), row.estimator.name());
                let (text, level) = if ok {
                    (
                        format!("{lane}: estimate physical again"),
                        TextLogLevel::INFO,
                    )
                } else {
                    (
                        format!(
                            "{lane}: estimate not physical ({})",
                            row.physical_reason.as_deref().unwrap_or_default()
                        ),
                        TextLogLevel::WARN,
                    )
                };
                rec.set_duration_secs(TIMELINE, row.t);
                rec.log("events/physical", &TextLog::new(text).with_level(level))?;
            }
            self.last_physical = Some(row.physical);
        }
        Ok(())
    }

    /// Markers of the switches reported since the lane's previous row.
    fn markers(
        &mut self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &EstimateRow,
        v: &[f64; 10],
    ) -> Result<(), RerunError> {
        // Step 1 moves mass and centroid; step 2 the inertia. In the one-step form the
        // only events are step 1's and the step-2 solver follows them.
        let pending = std::mem::take(&mut self.pending);
        let step2_reported = pending.iter().any(|e| e.step == 2);
        for e in pending {
            let follows = e.step == 1 && !step2_reported && row.solver_step2 == e.event.to;
            let params = match (e.step, follows) {
                (1, true) => 0..10,
                (1, false) => 0..4,
                _ => 4..10,
            };
            for k in params {
                let id = match self.marks[k] {
                    Some(id) => id,
                    None => {
                        let (m, est, p) = (
                            self.method.name(),
                            self.estimator.name(),
                            PARAMETER_NAMES[k],
                        );
                        let style = Style::Points {
                            name: format!("{m} {est} switch"),
                            color: self.color,
                        };
                        let id = cols.add(format!("estimates/{p}/switches/{m}/{est}"), 1, style);
                        cols.send_styles(rec)?;
                        self.marks[k] = Some(id);
                        id
                    }
                };
                cols.push(rec, id, e.event.t, &[v[k]])?;
            }
        }
        Ok(())
    }
}

impl Lanes {
    /// A solver switch: a text log entry now, markers with the lane's next estimate.
    pub(super) fn event(
        &mut self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &EventRow,
    ) -> Result<(), RerunError> {
        let i = self.lane(cols, rec, row.method, row.estimator)?;
        let e = &row.event;
        let why = match e.criterion {
            SwitchCriterion::EstimateChange => "estimate change (Eq 76)",
            SwitchCriterion::ResidualRate => "residual rate (Eq 74)",
            SwitchCriterion::ResidualJump => "residual jump",
        };
        let text = format!(
            "{} {} step {}: {} -> {}, {why} {:.3e} vs threshold {:.3e} (update {})",
            row.method.name(),
            row.estimator.name(),
            row.step,
            e.from.name(),
            e.to.name(),
            e.value,
            e.threshold,
            e.update_index
        );
        rec.set_duration_secs(TIMELINE, e.t);
        rec.log(
            "events/switches",
            &TextLog::new(text).with_level(TextLogLevel::INFO),
        )?;
        self.lanes[i].pending.push(row.clone());
        Ok(())
    }

    /// Identifiability of one method at one window (log10 of the condition number), and a
    /// text log entry when the data becomes ill-conditioned or recovers.
    pub(super) fn identifiability(
        &mut self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &IdentifiabilityRow,
    ) -> Result<(), RerunError> {
        let i = match self.idents.iter().position(|x| x.method == row.method) {
            Some(i) => i,
            None => {
                let m = row.method.name();
                let s = Style::Lines {
                    names: vec![m.to_string()],
                    colors: vec![method_color(row.method)],
                    width: 1.5,
                };
                let series = cols.add(format!("identifiability/{m}"), 1, s);
                cols.send_styles(rec)?;
                self.idents.push(Ident {
                    method: row.method,
                    series,
                    ill: None,
                    last_t: None,
                });
                self.idents.len() - 1
            }
        };
        let c = if row.condition > 0.0 {
            row.condition.log10()
        } else {
            f64::NAN
        };
        let id = &mut self.idents[i];
        let due = id
            .last_t
            .is_none_or(|l| row.t >= l + SERIES_PERIOD * (1.0 - 1e-6));
        if due || id.ill != Some(row.ill_conditioned) {
            id.last_t = Some(row.t);
            cols.push(rec, id.series, row.t, &[c])?;
        }
        if id.ill != Some(row.ill_conditioned) {
            if id.ill.is_some() || row.ill_conditioned {
                let (text, level) = if row.ill_conditioned {
                    (
                        format!(
                            "{}: data ill-conditioned (condition {:.3e})",
                            row.method.name(),
                            row.condition
                        ),
                        TextLogLevel::WARN,
                    )
                } else {
                    (
                        format!(
                            "{}: data well-conditioned again (condition {:.3e})",
                            row.method.name(),
                            row.condition
                        ),
                        TextLogLevel::INFO,
                    )
                };
                rec.set_duration_secs(TIMELINE, row.t);
                rec.log("events/conditioning", &TextLog::new(text).with_level(level))?;
            }
            id.ill = Some(row.ill_conditioned);
        }
        Ok(())
    }

    /// Drops the markers of switches that no estimate followed (they have no value to sit
    /// on; their text log entries were sent).
    pub(super) fn finish(&mut self) {
        for l in &mut self.lanes {
            l.pending.clear();
        }
    }
}
