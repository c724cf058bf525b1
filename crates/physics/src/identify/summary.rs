//! The paper's Table 6 layout: per lane and parameter, the mean over the last `span` seconds
//! and its error against the truth. Streams: keeps only the rows of the last `span` seconds.
//! See docs/design.md section 14.

use super::lane::LaneUncertainty;
/// The lanes of summary rows (in `output`, beside [`SummaryRow`], so that `physical` can
/// use it without depending on this module).
pub use super::output::lanes;
use super::output::{
    EstimateRow, Method, PARAMETER_NAMES, PARAMETER_UNITS, Parameters, Physical, RANDOM_ERROR_ONLY,
    SummaryRow, WITH_SPACECRAFT_MODEL,
};
use super::sensitivity::ModelSensitivity;
use super::{RunReport, Sink};
use crate::estimate::EstimatorKind;
use crate::telemetry::InertialParameters;
use std::collections::{BTreeMap, VecDeque};

/// The trailing `(t, values)` of one lane.
type Trail = VecDeque<(f64, [f64; 10])>;

/// Collects the trailing estimates of every lane.
pub struct SummaryBuilder {
    span: f64,
    /// Per lane, keyed by method and estimator name (the table's lane order).
    recent: BTreeMap<(Method, &'static str), (EstimatorKind, Trail)>,
}

impl SummaryBuilder {
    /// Averages over the last `span` seconds.
    pub fn new(span: f64) -> Self {
        Self {
            span,
            recent: BTreeMap::new(),
        }
    }

    /// The summary rows: each lane's mean with its method's bias compensation
    /// (`report.bias_compensation`) added, errors when `truth` is given, the 95% intervals
    /// of the lanes that kept batch means (`report.uncertainty`), and each lane's physical
    /// verdict (which weighs those intervals).
    pub fn finish(
        &self,
        truth: Option<&InertialParameters>,
        report: &RunReport,
    ) -> Vec<SummaryRow> {
        let truth = truth.map(Parameters::from_truth);
        let mut rows = Vec::new();
        for (&(method, _), &(estimator, ref recent)) in &self.recent {
            let mut mean = trail_mean(recent);
            if let Some(c) = report.bias_compensation.iter().find(|c| c.method == method) {
                mean.iter_mut().zip(c.shift).for_each(|(x, d)| *x += d);
            }
            for k in 0..10 {
                let (t, err_pct, err_abs) = match &truth {
                    Some(tp) => {
                        let (tv, scale) = (tp.values(), tp.error_scales()[k]);
                        let e = mean[k] - tv[k];
                        (
                            Some(tv[k]),
                            (scale > 0.0).then(|| 100.0 * e / scale),
                            Some(e),
                        )
                    }
                    None => (None, None, None),
                };
                rows.push(SummaryRow {
                    method,
                    estimator,
                    parameter: PARAMETER_NAMES[k],
                    unit: PARAMETER_UNITS[k],
                    mean: mean[k],
                    truth: t,
                    error_percent: err_pct,
                    error_abs: err_abs,
                    ci95: None,
                    ci95_covers: None,
                    physical: Physical::Yes,
                    physical_reason: None,
                    nearest_physical: None,
                });
            }
        }
        attach_uncertainty(&mut rows, &report.uncertainty);
        attach_spacecraft_model(&mut rows, &report.spacecraft_model);
        super::physical::assess_physical(&mut rows);
        rows
    }

    /// The summary estimate of one lane (the mean of its last `span` seconds), if it has
    /// estimates.
    pub fn mean(&self, method: Method, estimator: &'static str) -> Option<[f64; 10]> {
        self.recent
            .get(&(method, estimator))
            .map(|(_, recent)| trail_mean(recent))
    }
}

/// The mean of a lane's trailing estimates (zeros when it has none).
fn trail_mean(recent: &Trail) -> [f64; 10] {
    let n = recent.len().max(1) as f64;
    let mut mean = [0.0; 10];
    for (_, v) in recent {
        for k in 0..10 {
            mean[k] += v[k] / n;
        }
    }
    mean
}

impl SummaryBuilder {
    /// Takes one estimate of a lane, `values` at time `t` (as [`Sink::estimate`] takes a
    /// row).
    pub fn add(&mut self, (method, estimator): (Method, EstimatorKind), t: f64, values: [f64; 10]) {
        let (_, q) = self
            .recent
            .entry((method, estimator.name()))
            .or_insert_with(|| (estimator, Trail::new()));
        q.push_back((t, values));
        while q.front().is_some_and(|(s, _)| *s < t - self.span) {
            q.pop_front();
        }
    }
}

impl Sink for SummaryBuilder {
    fn estimate(&mut self, row: &EstimateRow) {
        self.add((row.method, row.estimator), row.t, row.parameters.values());
    }
}

/// Fills each row's `ci95` from the run's batch-means intervals (matching method and
/// estimator).
fn attach_uncertainty(rows: &mut [SummaryRow], intervals: &[LaneUncertainty]) {
    for r in rows.iter_mut() {
        let k = PARAMETER_NAMES.iter().position(|p| *p == r.parameter);
        r.ci95 = intervals
            .iter()
            .find(|u| u.method == r.method && u.estimator == r.estimator)
            .zip(k)
            .and_then(|(u, k)| u.half_width_95.get(k).copied());
        r.ci95_covers = r.ci95.map(|_| RANDOM_ERROR_ONLY);
    }
}

/// Widens each interval of a method with a spacecraft-model sensitivity by the model's
/// share, `ci95 = sqrt(ci95_random^2 + (1.96 sigma_model)^2)`, and says so in
/// `ci95_covers` (docs/design.md section 14).
fn attach_spacecraft_model(rows: &mut [SummaryRow], sensitivities: &[ModelSensitivity]) {
    for r in rows.iter_mut() {
        let k = PARAMETER_NAMES.iter().position(|p| *p == r.parameter);
        let sigma = sensitivities
            .iter()
            .find(|s| s.method == r.method)
            .zip(k)
            .map(|(s, k)| s.sigma[k]);
        if let (Some(ci), Some(sigma)) = (r.ci95, sigma) {
            r.ci95 = Some(ci.hypot(Z95 * sigma));
            r.ci95_covers = Some(WITH_SPACECRAFT_MODEL);
        }
    }
}

/// The two-sided 95 % point of the normal distribution.
const Z95: f64 = 1.959963984540054;

/// An interval half-width with three significant digits (`0.227`, `3.02e-4`).
pub fn format_ci(ci: f64) -> String {
    if (0.01..1e4).contains(&ci.abs()) {
        format!(
            "±{:.*}",
            (2 - ci.abs().log10().floor() as i32).max(0) as usize,
            ci
        )
    } else {
        format!("±{ci:.2e}")
    }
}

/// A table cell: the mean with `digits` decimals, its interval, and its error with
/// `pct_digits` decimals (`100.0534 ±0.0705 (+0.05%)`).
pub fn cell_text(r: &SummaryRow, digits: usize, pct_digits: usize) -> String {
    let mut t = format!("{:.*}", digits, r.mean);
    if let Some(ci) = r.ci95 {
        t += &format!(" {}", format_ci(ci));
    }
    if let Some(pct) = r.error_percent {
        t += &format!(" ({pct:+.pct_digits$}%)");
    }
    t
}

/// Renders summary rows as the paper's Table 6: one line per parameter, one column group
/// (mean, error %) per method x estimator.
pub fn render_table(rows: &[SummaryRow]) -> String {
    let lanes = lanes(rows);
    let width = if rows.iter().any(|r| r.ci95.is_some()) {
        36
    } else {
        24
    };
    let mut out = format!("{:<5} {:>12}", "param", "truth");
    for (m, e) in &lanes {
        out += &format!(" | {:>width$}", format!("{} {}", m.name(), e.name()));
    }
    out.push('\n');
    for p in PARAMETER_NAMES {
        let truth = rows.iter().find(|r| r.parameter == p).and_then(|r| r.truth);
        out += &format!(
            "{:<5} {:>12}",
            p,
            truth.map_or("-".to_string(), |t| format!("{t:.6}"))
        );
        for (m, e) in &lanes {
            let cell = rows
                .iter()
                .find(|r| r.parameter == p && r.method == *m && r.estimator == *e);
            let text = cell.map_or("-".into(), |r| cell_text(r, 6, 3));
            out += &format!(" | {text:>width$}");
        }
        out.push('\n');
    }
    let notes = super::physical::lane_notes(rows);
    out += &format!("{:<5} {:>12}", "phys", "");
    for (_, verdict, _) in &notes {
        out += &format!(" | {:>width$}", verdict.name());
    }
    out.push('\n');
    for (lane, _, lines) in &notes {
        for line in lines {
            out += &format!("{lane}: {line}\n");
        }
    }
    out += &interval_notes(rows);
    out
}

/// The lines under Table 6 that say what its intervals cover, one per kind present.
fn interval_notes(rows: &[SummaryRow]) -> String {
    let mut out = String::new();
    if rows
        .iter()
        .any(|r| r.ci95_covers == Some(WITH_SPACECRAFT_MODEL))
    {
        out += &format!(
            "±: 95% interval, {WITH_SPACECRAFT_MODEL}: batch means, widened by re-solving with the spacecraft's mass, centroid and inertia each moved by its stated standard deviation\n"
        );
    }
    if let Some(covers) = rows
        .iter()
        .find_map(|r| r.ci95_covers.filter(|c| *c == RANDOM_ERROR_ONLY))
    {
        out += &format!(
            "±: 95% interval by batch means, {covers}: a bias every batch shares, such as the momentum method's spacecraft-model error, is not in it\n"
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(ci95: Option<f64>) -> Vec<SummaryRow> {
        PARAMETER_NAMES
            .iter()
            .zip(PARAMETER_UNITS)
            .map(|(p, unit)| SummaryRow {
                method: Method::Momentum,
                estimator: EstimatorKind::Ls,
                parameter: p,
                unit,
                mean: 1.0,
                truth: None,
                error_percent: None,
                error_abs: None,
                ci95,
                ci95_covers: ci95.map(|_| RANDOM_ERROR_ONLY),
                physical: Physical::Yes,
                physical_reason: None,
                nearest_physical: None,
            })
            .collect()
    }

    /// The terminal's Table 6 says what its intervals cover, and only when it has any.
    #[test]
    fn the_table_says_its_intervals_are_random_error_only() {
        let with = render_table(&rows(Some(0.2)));
        assert!(with.contains("±0.200"), "{with}");
        assert!(
            with.lines()
                .last()
                .is_some_and(|l| l.contains("random error only") && l.contains("spacecraft-model")),
            "{with}"
        );
        let without = render_table(&rows(None));
        assert!(!without.contains("random error"), "{without}");
    }
}
