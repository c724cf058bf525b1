//! Per-lane series (estimates, truth, errors, residuals, physical verdict, switch markers),
//! identifiability per method, and the `events` text log.

use super::RerunError;
use super::blueprint;
use super::columns::{Columns, SeriesId, Style, TIMELINE};
use super::ranges::{expected_error, robust_range, settled};
use super::scene::{TRUTH_COLOR, lane_color, lane_width};
use ::rerun::{RecordingStream, TextLog, TextLogLevel};
use grapple_physics::estimate::{EstimatorKind, SwitchCriterion};
use grapple_physics::identify::output::PARAMETER_NAMES;
use grapple_physics::identify::{
    EstimateRow, EventRow, IdentifiabilityRow, Method, Parameters, Physical,
};
use grapple_sink::report::series::Decimated;
use grapple_sink::verdicts::{Dwell, Output, VERDICT_DWELL};

/// Recording time between two rows of a lane's series (and of the truth and the
/// identifiability), s: at most 20 rows per second; a row with a solver switch always goes.
pub const SERIES_PERIOD: f64 = 0.05;

/// Logs `text` at `path` at recording time `t` with `level`, the time written first
/// (`  12.345 s  text`): the event log shows level and text only
/// ([`crate::blueprint::event_columns`]), since the viewer sizes its time and path columns
/// on the first frame it draws, before any row has arrived, and then cuts them ("+0...").
pub(super) fn log_event(
    rec: &RecordingStream,
    path: &str,
    t: f64,
    text: &str,
    level: impl Into<::rerun::components::TextLogLevel>,
) -> Result<(), RerunError> {
    rec.set_duration_secs(TIMELINE, t);
    let text = format!("{t:8.3} s  {text}");
    rec.log(path, &TextLog::new(text).with_level(level))?;
    Ok(())
}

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
    /// The residual series of steps 1 and 2; `None` for `ls-physical` beside `ls`, whose
    /// a-priori residual is LS's own ([`residual_label`]).
    res: Option<[SeriesId; 2]>,
    physical: SeriesId,
    marks: [Option<SeriesId>; 10],
    color: [u8; 3],
    pending: Vec<EventRow>,
    /// The physical verdict's dwell filter (`true`: physical).
    physical_dwell: Dwell,
    last_t: Option<f64>,
}

struct Ident {
    method: Method,
    series: SeriesId,
    ill: Option<bool>,
    /// The conditioning verdict's dwell filter (`true`: ill-conditioned).
    ill_dwell: Dwell,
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
    /// The zero line of the error plots (`errors/{p}/truth`).
    zero_ids: Option<[SeriesId; 10]>,
    estimators: Vec<EstimatorKind>,
    /// The lanes the run leaves out (`RunInfo::omitted_lanes`).
    omitted: Vec<(Method, EstimatorKind)>,
    lanes: Vec<Lane>,
    idents: Vec<Ident>,
    last_truth: Option<f64>,
    /// Per method: the plotted estimates, errors and residuals of its lanes (the
    /// [`PLOTS`] of [`plot_index`]), decimated, for the y ranges of its plots
    /// ([`Lanes::data_ranges`]).
    plotted: Vec<(Method, Vec<Plotted>)>,
}

/// The decimated `(t, value)` points of one plot of one method.
type Plotted = Decimated<(f64, f64)>;

/// Points kept per method and plot for the y ranges.
const RANGE_POINTS: usize = 4096;

/// Plots per method whose points are kept for their y ranges: ten estimates, ten errors,
/// two residuals.
const PLOTS: usize = 22;

/// Index in a method's [`PLOTS`] of parameter `k`'s estimate (`Estimate`), its error, or
/// the residual of step `k + 1`.
fn plot_index(kind: PlotKind, k: usize) -> usize {
    match kind {
        PlotKind::Estimate => k,
        PlotKind::Error => 10 + k,
        PlotKind::Residual => 20 + k,
    }
}

/// What a kept plot shows.
#[derive(Clone, Copy)]
enum PlotKind {
    Estimate,
    Error,
    Residual,
}

/// Smallest span of a residual plot's y range (m/s or N s, as the residual): a noise-free
/// run's residuals are 0 to rounding.
const RESIDUAL_SPAN: f64 = 1e-9;

/// The place of `estimator`'s lanes in the viewer's drawing order among the lanes `run`
/// (by entity path, so by name), for [`lane_width`].
fn draw_rank(estimator: EstimatorKind, run: &[EstimatorKind]) -> usize {
    run.iter().filter(|e| e.name() < estimator.name()).count()
}

/// The legend label of a lane's residual series: `ls-physical`'s a-priori residual is that
/// of its unconstrained LS (docs/design.md section 7), so beside `ls` it is not drawn again,
/// which would hide it exactly under LS, and LS's label names both.
fn residual_label(
    method: Method,
    estimator: EstimatorKind,
    run: &[EstimatorKind],
) -> Option<String> {
    let both = run.contains(&EstimatorKind::Ls) && run.contains(&EstimatorKind::PhysicalLs);
    let (m, e) = (method.name(), estimator.name());
    match estimator {
        EstimatorKind::PhysicalLs if both => None,
        EstimatorKind::Ls if both => Some(format!("{m} ls = ls-physical")),
        _ => Some(format!("{m} {e}")),
    }
}

impl Lanes {
    /// Lanes of a run with this truth and these estimators (for colours), less the
    /// `omitted` lanes.
    pub(super) fn new(
        truth: Option<Parameters>,
        estimators: Vec<EstimatorKind>,
        omitted: Vec<(Method, EstimatorKind)>,
    ) -> Self {
        let truth = truth.map(|p| Truth {
            p,
            scales: p.error_scales(),
        });
        Self {
            truth,
            truth_ids: None,
            zero_ids: None,
            estimators,
            omitted,
            lanes: Vec::new(),
            idents: Vec::new(),
            last_truth: None,
            plotted: Vec::new(),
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
        let run: Vec<EstimatorKind> = self
            .estimators
            .iter()
            .copied()
            .filter(|e| !self.omitted.contains(&(method, *e)))
            .collect();
        let color = lane_color(method, k);
        let (m, e) = (method.name(), estimator.name());
        let label = format!("{m} {e}");
        let line = |name: &str| Style::Lines {
            names: vec![name.to_string()],
            colors: vec![color],
            width: lane_width(draw_rank(estimator, &run)),
        };
        let est =
            PARAMETER_NAMES.map(|p| cols.add(format!("estimates/{p}/{m}/{e}"), 1, line(&label)));
        let err = self.truth.map(|_| {
            PARAMETER_NAMES.map(|p| cols.add(format!("errors/{p}/{m}/{e}"), 1, line(&label)))
        });
        let res = residual_label(method, estimator, &run)
            .map(|l| [1, 2].map(|s| cols.add(format!("residuals/{m}/step{s}/{e}"), 1, line(&l))));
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
            let zero = Style::Lines {
                names: vec!["truth (0 %)".into()],
                colors: vec![TRUTH_COLOR],
                width: 2.5,
            };
            self.zero_ids = Some(
                PARAMETER_NAMES.map(|p| cols.add(format!("errors/{p}/truth"), 1, zero.clone())),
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
            physical_dwell: Dwell::default(),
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
            for id in self.zero_ids.iter().flatten() {
                cols.push(rec, *id, row.t, &[0.0])?;
            }
        }
        let truth = self.truth;
        let lane = &mut self.lanes[i];
        if lane_due {
            lane.last_t = Some(row.t);
            let errors = lane.series(cols, rec, row, &v, truth)?;
            let j = match self.plotted.iter().position(|(m, _)| *m == row.method) {
                Some(j) => j,
                None => {
                    let d = (0..PLOTS).map(|_| Decimated::new(RANGE_POINTS)).collect();
                    self.plotted.push((row.method, d));
                    self.plotted.len() - 1
                }
            };
            let plotted = &mut self.plotted[j].1;
            for k in 0..10 {
                plotted[plot_index(PlotKind::Estimate, k)].push((row.t, v[k]));
                plotted[plot_index(PlotKind::Error, k)].push((row.t, errors[k]));
            }
            let residuals = [row.residual_step1, row.residual_step2];
            for (k, r) in residuals.into_iter().enumerate() {
                plotted[plot_index(PlotKind::Residual, k)].push((row.t, r));
            }
        }
        lane.physical(rec, row)?;
        lane.markers(cols, rec, row, &v)
    }
}

impl Lane {
    /// Sends the lane's series of one row; returns its errors in % (NaN without truth).
    fn series(
        &self,
        cols: &mut Columns,
        rec: &RecordingStream,
        row: &EstimateRow,
        v: &[f64; 10],
        truth: Option<Truth>,
    ) -> Result<[f64; 10], RerunError> {
        for (k, id) in self.est.iter().enumerate() {
            cols.push(rec, *id, row.t, &[v[k]])?;
        }
        let mut errors = [f64::NAN; 10];
        if let (Some(t), Some(err)) = (truth, self.err) {
            let tv = t.p.values();
            for (k, id) in err.iter().enumerate() {
                let scale = t.scales[k];
                let e = if scale > 0.0 {
                    100.0 * (v[k] - tv[k]) / scale
                } else {
                    f64::NAN
                };
                errors[k] = e;
                cols.push(rec, *id, row.t, &[e])?;
            }
        }
        if let Some(res) = self.res {
            cols.push(rec, res[0], row.t, &[row.residual_step1])?;
            cols.push(rec, res[1], row.t, &[row.residual_step2])?;
        }
        let ok = row.physical == Physical::Yes;
        cols.push(rec, self.physical, row.t, &[if ok { 1.0 } else { 0.0 }])?;
        Ok(errors)
    }

    /// A text log entry when the physical verdict changes and the new verdict has held
    /// [`VERDICT_DWELL`] s (stamped when it began; see [`grapple_sink::verdicts`]).
    fn physical(&mut self, rec: &RecordingStream, row: &EstimateRow) -> Result<(), RerunError> {
        let lane = format!("{} {}", row.method.name(), row.estimator.name());
        let why = row.physical_reason.as_deref().unwrap_or_default();
        for out in self
            .physical_dwell
            .push(row.t, row.physical == Physical::Yes)
        {
            let (t, text, level) = match out {
                Output::Initial(t, false) => (
                    t,
                    format!("{lane}: estimate not physical ({why})"),
                    TextLogLevel::WARN,
                ),
                Output::Report { t, to: false, raw } => (
                    t,
                    format!(
                        "{lane}: estimate not physical for {VERDICT_DWELL} s from here \
                         ({raw} raw change(s) since the last entry; now: {why})"
                    ),
                    TextLogLevel::WARN,
                ),
                Output::Report { t, to: true, raw } => (
                    t,
                    format!(
                        "{lane}: estimate physical again for {VERDICT_DWELL} s from here \
                         ({raw} raw change(s) since the last entry)"
                    ),
                    TextLogLevel::INFO,
                ),
                Output::Initial(_, true) | Output::Raw(_) => continue,
            };
            log_event(rec, "events/physical", t, &text, level)?;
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
        log_event(rec, "events/switches", e.t, &text, TextLogLevel::INFO)?;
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
                    colors: vec![lane_color(row.method, 0)],
                    width: 1.5,
                };
                let series = cols.add(format!("identifiability/{m}"), 1, s);
                cols.send_styles(rec)?;
                self.idents.push(Ident {
                    method: row.method,
                    series,
                    ill: None,
                    ill_dwell: Dwell::default(),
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
        id.ill = Some(row.ill_conditioned);
        let m = row.method.name();
        for out in id.ill_dwell.push(row.t, row.ill_conditioned) {
            let (t, text, level) = match out {
                Output::Initial(t, true) => (
                    t,
                    format!(
                        "{m}: data ill-conditioned (condition {:.3e})",
                        row.condition
                    ),
                    TextLogLevel::WARN,
                ),
                Output::Report { t, to: true, raw } => (
                    t,
                    format!(
                        "{m}: data ill-conditioned for {VERDICT_DWELL} s from here \
                         ({raw} raw change(s) since the last entry; now: condition {:.3e})",
                        row.condition
                    ),
                    TextLogLevel::WARN,
                ),
                Output::Report { t, to: false, raw } => (
                    t,
                    format!(
                        "{m}: data well-conditioned again for {VERDICT_DWELL} s from here \
                         ({raw} raw change(s) since the last entry; now: condition {:.3e})",
                        row.condition
                    ),
                    TextLogLevel::INFO,
                ),
                Output::Initial(_, false) | Output::Raw(_) => continue,
            };
            log_event(rec, "events/conditioning", t, &text, level)?;
        }
        Ok(())
    }

    /// The y ranges before any data (`ranges` module docs): per method in `methods`, its
    /// error panels +-[`expected_error`] around 0 %, and with a truth its estimate panels
    /// the same band around the truth. Keyed by the plots' titles.
    pub(super) fn a_priori_ranges(&self, methods: &[Method]) -> Vec<(String, (f64, f64))> {
        let Some(t) = self.truth else {
            return Vec::new();
        };
        let tv = t.p.values();
        let mut out = Vec::new();
        for m in methods {
            for (k, p) in PARAMETER_NAMES.iter().enumerate() {
                let e = expected_error(*m, k);
                let half = 0.01 * e * t.scales[k];
                let est = (tv[k] - half, tv[k] + half);
                out.push((blueprint::plot_title("estimates", m.name(), p), est));
                out.push((blueprint::plot_title("errors", m.name(), p), (-e, e)));
            }
        }
        out
    }

    /// The y ranges of every method's estimate, error and residual plots from the data so
    /// far ([`robust_range`] of the points after the start-up transient, [`settled`]):
    /// estimates with the truth included and at least 0.2 % of it (or 1 mm, 0.01 kg m^2
    /// without one) wide, errors with 0 included and at least 0.2 % wide, residuals with 0
    /// included (the first window's residual, up to 100 times the settled ones, is left
    /// out with the transient). Plots with no point after the transient are left out.
    /// Keyed by the plots' titles.
    pub(super) fn data_ranges(&self) -> Vec<(String, (f64, f64))> {
        let mut out = Vec::new();
        let truth = self.truth.map(|t| t.p.values());
        for (method, plotted) in &self.plotted {
            for (k, p) in PARAMETER_NAMES.iter().enumerate() {
                let tv = truth.map(|t| t[k]);
                let floor = match k {
                    0 => 0.01,
                    1..4 => 1e-3,
                    _ => 1e-2,
                };
                let span = tv.map_or(floor, |t| (2e-3 * t.abs()).max(floor));
                let points = |kind| settled(&plotted[plot_index(kind, k)].items());
                let est = robust_range(&points(PlotKind::Estimate), tv.unwrap_or(f64::NAN), span);
                let err = robust_range(&points(PlotKind::Error), 0.0, 0.2);
                let err = err.filter(|_| truth.is_some());
                for (root, r) in [("estimates", est), ("errors", err)] {
                    if let Some(r) = r {
                        out.push((blueprint::plot_title(root, method.name(), p), r));
                    }
                }
            }
            for k in 0..2 {
                let points = settled(&plotted[plot_index(PlotKind::Residual, k)].items());
                if let Some(r) = robust_range(&points, 0.0, RESIDUAL_SPAN) {
                    out.push((blueprint::residual_title(method.name(), k + 1), r));
                }
            }
        }
        out
    }

    /// Drops the markers of switches that no estimate followed (they have no value to sit
    /// on; their text log entries were sent).
    pub(super) fn finish(&mut self) {
        for l in &mut self.lanes {
            l.pending.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use EstimatorKind::{Ls, PhysicalLs, Rls};

    #[test]
    fn widths_follow_the_drawing_order_and_ls_physical_shares_ls_residual_lane() {
        // The configuration's order is ls, rls, ls-physical; the viewer draws by name.
        let run = [Ls, Rls, PhysicalLs];
        let ranks = run.map(|e| draw_rank(e, &run));
        assert_eq!(ranks, [0, 2, 1]);
        let widths = ranks.map(lane_width);
        assert!(widths[0] > widths[2] && widths[2] > widths[1], "{widths:?}");
        let m = Method::Contact;
        assert_eq!(residual_label(m, PhysicalLs, &run), None);
        assert_eq!(
            residual_label(m, Ls, &run).as_deref(),
            Some("contact ls = ls-physical")
        );
        assert_eq!(residual_label(m, Rls, &run).as_deref(), Some("contact rls"));
        // Without ls, ls-physical has its own residual lane.
        let alone = [Rls, PhysicalLs];
        assert_eq!(
            residual_label(Method::Momentum, PhysicalLs, &alone).as_deref(),
            Some("momentum ls-physical")
        );
    }
}
