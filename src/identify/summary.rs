//! The paper's Table 6 layout: per lane and parameter, the mean over the last `span` seconds
//! and its error against the truth. Streams: keeps only the rows of the last `span` seconds.

use super::Sink;
use super::output::{
    EstimateRow, Method, PARAMETER_NAMES, PARAMETER_UNITS, Parameters, Physical, SummaryRow,
};
use crate::telemetry::InertialParameters;
use std::collections::{BTreeMap, VecDeque};

/// The trailing `(t, values)` of one lane.
type Trail = VecDeque<(f64, [f64; 10])>;

/// Collects the trailing estimates of every lane.
pub struct SummaryBuilder {
    span: f64,
    recent: BTreeMap<(Method, &'static str), Trail>,
}

impl SummaryBuilder {
    /// Averages over the last `span` seconds.
    pub fn new(span: f64) -> Self {
        Self {
            span,
            recent: BTreeMap::new(),
        }
    }

    /// The summary rows, with errors when `truth` is given.
    pub fn finish(&self, truth: Option<&InertialParameters>) -> Vec<SummaryRow> {
        let truth = truth.map(Parameters::from_truth);
        let mut rows = Vec::new();
        for (&(method, estimator), recent) in &self.recent {
            let n = recent.len().max(1) as f64;
            let mut mean = [0.0; 10];
            for (_, v) in recent {
                for k in 0..10 {
                    mean[k] += v[k] / n;
                }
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
                    estimator: estimator.to_string(),
                    parameter: PARAMETER_NAMES[k],
                    unit: PARAMETER_UNITS[k],
                    mean: mean[k],
                    truth: t,
                    error_percent: err_pct,
                    error_abs: err_abs,
                    ci95: None,
                    physical: Physical::Yes,
                    physical_reason: None,
                });
            }
        }
        assess_physical(&mut rows);
        rows
    }
}

impl Sink for SummaryBuilder {
    fn estimate(&mut self, row: &EstimateRow) {
        let q = self.recent.entry((row.method, row.estimator)).or_default();
        q.push_back((row.t, row.parameters.values()));
        while q.front().is_some_and(|(t, _)| *t < row.t - self.span) {
            q.pop_front();
        }
    }
}

/// Fills each row's `ci95` from the run's batch-means intervals (matching method and
/// estimator).
pub fn attach_uncertainty(rows: &mut [SummaryRow], intervals: &[super::lane::LaneUncertainty]) {
    for r in rows.iter_mut() {
        let k = PARAMETER_NAMES.iter().position(|p| *p == r.parameter);
        r.ci95 = intervals
            .iter()
            .find(|u| u.method == r.method && u.estimator == r.estimator)
            .zip(k)
            .and_then(|(u, k)| u.half_width_95.get(k).copied());
    }
    assess_physical(rows);
}

/// How far an inertia `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (kg m^2) lies outside the physical
/// set, kg m^2: the larger of minus its smallest principal moment and the largest excess
/// of one principal moment over the sum of the other two; zero or less inside. With the
/// principal moments. `None` for a non-finite tensor.
pub fn physical_margin(i: &[f64; 6]) -> Option<(f64, [f64; 3])> {
    if !i.iter().all(|x| x.is_finite()) {
        return None;
    }
    #[rustfmt::skip]
    let m = nalgebra::Matrix3::new(
        i[0], i[1], i[2],
        i[1], i[3], i[4],
        i[2], i[4], i[5],
    );
    let e = m.symmetric_eigenvalues();
    let sum = e.sum();
    let triangle = (0..3)
        .map(|k| 2.0 * e[k] - sum)
        .fold(f64::NEG_INFINITY, f64::max);
    Some(((-e.min()).max(triangle), [e[0], e[1], e[2]]))
}

/// Sets every row's [`Physical`] verdict from its lane's ten means and, where the lane
/// has them, the 95% intervals of the principal inertias.
pub fn assess_physical(rows: &mut [SummaryRow]) {
    for (m, e) in lanes(rows) {
        let lane = |r: &&mut SummaryRow| r.method == m && r.estimator == e;
        let value = |p: &str| {
            rows.iter()
                .find(|r| r.method == m && r.estimator == e && r.parameter == p)
        };
        let v: Vec<f64> = PARAMETER_NAMES
            .iter()
            .map(|p| value(p).map_or(f64::NAN, |r| r.mean))
            .collect();
        let ci: Vec<Option<f64>> = ["Ixx", "Iyy", "Izz"]
            .iter()
            .map(|p| value(p).and_then(|r| r.ci95))
            .collect();
        let inertia = [v[4], v[5], v[6], v[7], v[8], v[9]];
        let (verdict, reason) = match physical_margin(&inertia) {
            _ if v[0].is_nan() || v[0] <= 0.0 => (
                Physical::No,
                Some(format!("mass {:.6} kg is not positive", v[0])),
            ),
            None => (
                Physical::No,
                Some("inertia has a non-finite entry".to_string()),
            ),
            Some((margin, _)) if margin <= 0.0 => (Physical::Yes, None),
            Some((margin, e)) => {
                // the 95% interval of a sum or difference of the three principal moments
                let (tolerance, basis) = match ci[..] {
                    [Some(a), Some(b), Some(c)] => {
                        ((a * a + b * b + c * c).sqrt(), "its 95% interval")
                    }
                    _ => (
                        0.01 * e.iter().fold(0.0f64, |x, y| x.max(y.abs())),
                        "1% of the largest principal moment",
                    ),
                };
                let what = if e.iter().any(|x| *x <= 0.0) {
                    "not positive definite"
                } else {
                    "breaks the triangle inequality"
                };
                let text = format!(
                    "inertia {what} by {margin:.3e} kg m^2 (principal moments {:.6}, {:.6}, {:.6}; {basis}: {tolerance:.3e})",
                    e[0], e[1], e[2]
                );
                (
                    if margin <= tolerance {
                        Physical::Marginal
                    } else {
                        Physical::No
                    },
                    Some(text),
                )
            }
        };
        for r in rows.iter_mut().filter(|r| lane(r)) {
            r.physical = verdict;
            r.physical_reason = reason.clone();
        }
    }
}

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

/// The lanes (method, estimator) of summary rows, in first-seen order.
pub fn lanes(rows: &[SummaryRow]) -> Vec<(Method, String)> {
    let mut lanes: Vec<(Method, String)> = Vec::new();
    for r in rows {
        if !lanes
            .iter()
            .any(|(m, e)| *m == r.method && *e == r.estimator)
        {
            lanes.push((r.method, r.estimator.clone()));
        }
    }
    lanes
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
        out += &format!(" | {:>width$}", format!("{} {}", m.name(), e));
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
                .find(|r| r.parameter == p && r.method == *m && &r.estimator == e);
            let text = match cell {
                Some(r) => {
                    let mut t = format!("{:.6}", r.mean);
                    if let Some(ci) = r.ci95 {
                        t += &format!(" {}", format_ci(ci));
                    }
                    if let Some(pct) = r.error_percent {
                        t += &format!(" ({pct:+.3}%)");
                    }
                    t
                }
                None => "-".into(),
            };
            out += &format!(" | {text:>width$}");
        }
        out.push('\n');
    }
    out += &format!("{:<5} {:>12}", "phys", "");
    for (m, e) in &lanes {
        let r = rows.iter().find(|r| r.method == *m && &r.estimator == e);
        let text = r.map_or("-", |r| r.physical.name());
        out += &format!(" | {text:>width$}");
    }
    out.push('\n');
    for (m, e) in &lanes {
        if let Some(why) = rows
            .iter()
            .find(|r| r.method == *m && &r.estimator == e)
            .and_then(|r| r.physical_reason.as_deref())
        {
            out += &format!("{} {e}: {why}\n", m.name());
        }
    }
    out
}

#[cfg(test)]
mod physical_tests {
    use super::*;

    fn lane(values: [f64; 10], inertia_ci: Option<f64>) -> Vec<SummaryRow> {
        PARAMETER_NAMES
            .iter()
            .zip(PARAMETER_UNITS)
            .enumerate()
            .map(|(k, (p, unit))| SummaryRow {
                method: Method::Contact,
                estimator: "ls".into(),
                parameter: p,
                unit,
                mean: values[k],
                truth: None,
                error_percent: None,
                error_abs: None,
                ci95: inertia_ci.filter(|_| matches!(*p, "Ixx" | "Iyy" | "Izz")),
                physical: Physical::No,
                physical_reason: Some("stale".into()),
            })
            .collect()
    }

    fn verdict(values: [f64; 10], ci: Option<f64>) -> (Physical, Option<String>) {
        let mut rows = lane(values, ci);
        assess_physical(&mut rows);
        assert!(rows.iter().all(|r| r.physical == rows[0].physical));
        (rows[0].physical, rows[0].physical_reason.clone())
    }

    /// A box, a thin plate exactly on the triangle inequality, the plate estimated a
    /// little outside it (marginal against its interval, no against a tighter one, and
    /// against 1% of the largest moment without one), an indefinite tensor and a
    /// negative mass.
    #[test]
    fn verdict_is_yes_marginal_or_no_by_the_margin_against_the_uncertainty() {
        let body = |ixx, iyy, izz, ixy| [100.0, 0.5, 0.0, 0.0, ixx, ixy, 0.0, iyy, 0.0, izz];
        assert_eq!(
            verdict(body(10.0, 12.0, 14.0, 1.0), None),
            (Physical::Yes, None)
        );
        assert_eq!(verdict(body(10.0, 20.0, 10.0, 0.0), None).0, Physical::Yes);
        // 0.05 kg m^2 outside: the 95% interval of Iyy - Ixx - Izz is sqrt(3) ci
        let outside = body(10.0, 20.05, 10.0, 0.0);
        let (v, why) = verdict(outside, Some(0.1));
        assert_eq!(v, Physical::Marginal);
        let why = why.unwrap();
        assert!(why.contains("triangle inequality by 5.000e-2"), "{why}");
        assert_eq!(verdict(outside, Some(0.02)).0, Physical::No);
        // without an interval: 1% of 20.05 is 0.2005
        assert_eq!(verdict(outside, None).0, Physical::Marginal);
        assert_eq!(verdict(body(10.0, 20.5, 10.0, 0.0), None).0, Physical::No);
        let (v, why) = verdict(body(0.7, -30.5, -28.6, 14.6), Some(0.5));
        assert_eq!(v, Physical::No);
        assert!(why.unwrap().contains("not positive definite"));
        let mut negative_mass = body(10.0, 12.0, 14.0, 0.0);
        negative_mass[0] = -3.0;
        let (v, why) = verdict(negative_mass, None);
        assert_eq!(v, Physical::No);
        assert!(why.unwrap().contains("mass"));
    }

    /// The margin is exact on diagonal tensors and rotation-invariant.
    #[test]
    fn margin_is_the_distance_outside_in_principal_moments() {
        let (m, _) = physical_margin(&[1.0, 0.0, 0.0, 2.0, 0.0, 3.5]).unwrap();
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        let (m, _) = physical_margin(&[1.0, 0.0, 0.0, -0.25, 0.0, 1.0]).unwrap();
        assert!((m - 0.25).abs() < 1e-12, "{m}");
        // the same tensor rotated about z by 0.4 rad
        let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.4);
        let i =
            r * nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.5) * r.transpose();
        let v = [
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)],
        ];
        let (m, _) = physical_margin(&v).unwrap();
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        assert!(physical_margin(&[f64::NAN, 0.0, 0.0, 1.0, 0.0, 1.0]).is_none());
    }
}
