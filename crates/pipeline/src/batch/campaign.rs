//! The campaign summary over a batch's recordings: statistics per method x estimator x
//! parameter, the status table, their Parquet tables and `summary.md`, and the error
//! distribution plot.

use super::{BatchError, RecordingStatus};
use arrow::datatypes::{DataType, Schema};
use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::output::{PARAMETER_NAMES, PARAMETER_UNITS};
use grapple_physics::identify::{Method, Physical, SummaryRow};
use grapple_sink::parquet::schema::field;
use grapple_sink::parquet::{ParquetOptions, TableWriter};
use grapple_sink::report::{Figure, Line, Panel, plot};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// One line of the campaign summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CampaignRow {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Parameter name.
    pub parameter: String,
    /// Unit.
    pub unit: String,
    /// Recordings that contributed.
    pub recordings: usize,
    /// Mean of the per-recording means.
    pub mean: f64,
    /// Sample standard deviation of the per-recording means (0 for one recording).
    pub std: f64,
    /// Mean of the true values, when known.
    pub truth_mean: Option<f64>,
    /// Mean error, %.
    pub mean_error_percent: Option<f64>,
    /// The error of largest magnitude, % (signed).
    pub worst_error_percent: Option<f64>,
    /// The recording with the worst error.
    pub worst_recording: Option<String>,
    /// Fraction of the recordings with truth and a 95% interval whose interval covers the
    /// truth (a check that the intervals are honest: about 0.95 over a large campaign).
    pub ci95_coverage: Option<f64>,
    /// Recordings whose lane estimate is a physical body ([`Physical::Yes`]).
    pub physical: usize,
    /// Recordings whose lane estimate is outside the physical set by less than its
    /// uncertainty ([`Physical::Marginal`]).
    pub marginal: usize,
}

/// Groups the per-recording summary rows `(recording, rows)` into campaign rows.
pub fn campaign_rows(per_recording: &[(String, Vec<SummaryRow>)]) -> Vec<CampaignRow> {
    /// What one method x estimator x parameter collects over the recordings.
    struct Acc {
        estimator: EstimatorKind,
        means: Vec<f64>,
        truths: Vec<f64>,
        errors: Vec<(f64, String)>,
        unit: &'static str,
        /// (intervals holding the truth, intervals with truth)
        covered: (usize, usize),
        /// (physical, marginal) verdicts
        physical: (usize, usize),
    }
    // keyed by the estimator's name: lanes in name order
    let mut groups: BTreeMap<(Method, &'static str, usize), Acc> = BTreeMap::new();
    for (rec, rows) in per_recording {
        for r in rows {
            let k = PARAMETER_NAMES
                .iter()
                .position(|p| *p == r.parameter)
                .unwrap_or(PARAMETER_NAMES.len());
            let g = groups
                .entry((r.method, r.estimator.name(), k))
                .or_insert_with(|| Acc {
                    estimator: r.estimator,
                    means: Vec::new(),
                    truths: Vec::new(),
                    errors: Vec::new(),
                    unit: r.unit,
                    covered: (0, 0),
                    physical: (0, 0),
                });
            if r.mean.is_finite() {
                g.means.push(r.mean);
            }
            g.truths.extend(r.truth);
            if let Some(e) = r.error_percent.filter(|e| e.is_finite()) {
                g.errors.push((e, rec.clone()));
            }
            if let (Some(err), Some(ci)) = (r.error_abs, r.ci95) {
                g.covered.1 += 1;
                g.covered.0 += usize::from(err.abs() <= ci);
            }
            g.physical.0 += usize::from(r.physical == Physical::Yes);
            g.physical.1 += usize::from(r.physical == Physical::Marginal);
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    groups
        .into_iter()
        .map(|((method, _, k), g)| {
            let Acc {
                estimator,
                means,
                truths,
                errors: errs,
                unit,
                covered: cover,
                physical,
            } = g;
            let m = mean(&means).unwrap_or(f64::NAN);
            let std = if means.len() > 1 {
                (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (means.len() - 1) as f64)
                    .sqrt()
            } else {
                0.0
            };
            let e: Vec<f64> = errs.iter().map(|x| x.0).collect();
            let worst = errs.iter().max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()));
            CampaignRow {
                method,
                estimator,
                parameter: PARAMETER_NAMES.get(k).map_or("?".into(), |p| p.to_string()),
                unit: unit.to_string(),
                recordings: means.len(),
                mean: m,
                std,
                truth_mean: mean(&truths),
                mean_error_percent: mean(&e),
                worst_error_percent: worst.map(|w| w.0),
                worst_recording: worst.map(|w| w.1.clone()),
                ci95_coverage: (cover.1 > 0).then(|| cover.0 as f64 / cover.1 as f64),
                physical: physical.0,
                marginal: physical.1,
            }
        })
        .collect()
}

fn table_err(e: grapple_sink::parquet::ExportError) -> BatchError {
    BatchError::Export(e.to_string())
}

/// Writes `campaign_summary.parquet` and `status.parquet` into `out`.
pub fn write_tables(
    out: &Path,
    campaign: &[CampaignRow],
    status: &[RecordingStatus],
) -> Result<(), BatchError> {
    let opts = ParquetOptions::default();
    let md = vec![
        ("grapple.table".to_string(), "campaign_summary".to_string()),
        (
            "grapple.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ];
    let text = |n: &str| field(n, DataType::Utf8, false, "", "");
    let f = |n: &str, u: &str| field(n, DataType::Float64, true, u, "");
    let schema = Schema::new(vec![
        text("method"),
        text("estimator"),
        text("parameter"),
        text("unit"),
        field("recordings", DataType::Int64, false, "1", ""),
        f("mean", "column unit"),
        f("std", "column unit"),
        f("truth_mean", "column unit"),
        f("mean_error_percent", "%"),
        f("worst_error_percent", "%"),
        field("worst_recording", DataType::Utf8, true, "", ""),
        f("ci95_coverage", "1"),
        field("physical", DataType::Int64, false, "1", ""),
        field("marginal", DataType::Int64, false, "1", ""),
    ]);
    let mut t = TableWriter::create(&out.join("campaign_summary.parquet"), schema, &md, &opts)
        .map_err(table_err)?;
    for r in campaign {
        t.push(|row| {
            row.str(r.method.name())
                .str(r.estimator.name())
                .str(&r.parameter)
                .str(&r.unit)
                .i64(r.recordings as i64);
            row.opt_f64(Some(r.mean))
                .opt_f64(Some(r.std))
                .opt_f64(r.truth_mean)
                .opt_f64(r.mean_error_percent)
                .opt_f64(r.worst_error_percent);
            row.opt_str(r.worst_recording.as_deref());
            row.opt_f64(r.ci95_coverage)
                .i64(r.physical as i64)
                .i64(r.marginal as i64);
        })
        .map_err(table_err)?;
    }
    t.finish().map_err(table_err)?;
    let md = vec![
        ("grapple.table".to_string(), "status".to_string()),
        (
            "grapple.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ];
    let schema = Schema::new(vec![
        text("recording"),
        text("path"),
        field("ok", DataType::Boolean, false, "", ""),
        field("error", DataType::Utf8, true, "", ""),
        field("data_lost", DataType::Utf8, true, "", ""),
        field("windows", DataType::Int64, false, "1", ""),
        field("seconds", DataType::Float64, false, "s", ""),
    ]);
    let mut t =
        TableWriter::create(&out.join("status.parquet"), schema, &md, &opts).map_err(table_err)?;
    for s in status {
        t.push(|row| {
            row.str(&s.recording)
                .str(&s.path.display().to_string())
                .bool(s.ok)
                .opt_str(s.error.as_deref())
                .opt_str(s.data_lost.as_deref());
            row.i64(s.windows as i64).f64(s.seconds);
        })
        .map_err(table_err)?;
    }
    t.finish().map_err(table_err)?;
    Ok(())
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:+.digits$}"))
}

/// The batch's `summary.md`: status table, then the campaign summary.
pub fn markdown(
    campaign: &[CampaignRow],
    status: &[RecordingStatus],
    wall_seconds: f64,
    jobs: usize,
) -> String {
    let ok = status.iter().filter(|s| s.ok).count();
    let mut s = format!(
        "# Campaign summary\n\n- recordings: {} ({} ok, {} failed)\n- jobs: {jobs}\n- wall time: {wall_seconds:.2} s\n\n",
        status.len(),
        ok,
        status.len() - ok
    );
    s += "## Status\n\n| recording | status | error or data lost | windows | seconds |\n|---|---|---|---|---|\n";
    for r in status {
        let err = r
            .error
            .as_deref()
            .or(r.data_lost.as_deref())
            .unwrap_or("")
            .replace('|', "\\|")
            .replace('\n', " ");
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} |",
            r.recording,
            match (r.ok, &r.data_lost) {
                (false, _) => "failed",
                (true, Some(_)) => "lossy",
                (true, None) => "ok",
            },
            err,
            r.windows,
            r.seconds
        );
    }
    s += "\n## Per method x estimator x parameter over the recordings\n\n";
    s += "| method | estimator | parameter | unit | n | mean | std | truth | mean error % | worst error % | worst recording | 95% interval covers truth | physical (marginal) |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for r in campaign {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.5} | {:.5} | {} | {} | {} | {} | {} | {} ({}) |",
            r.method.name(),
            r.estimator.name(),
            r.parameter,
            r.unit,
            r.recordings,
            r.mean,
            r.std,
            r.truth_mean.map_or("-".into(), |t| format!("{t:.5}")),
            opt(r.mean_error_percent, 2),
            opt(r.worst_error_percent, 2),
            r.worst_recording.as_deref().unwrap_or("-"),
            r.ci95_coverage
                .map_or("-".into(), |c| format!("{:.0}%", 100.0 * c)),
            r.physical,
            r.marginal
        );
    }
    s += "\n![error distribution](error_distribution.png) ([svg](error_distribution.svg))\n";
    s
}

/// The error distribution figure: one panel per parameter, error % of every lane against
/// the recording's index in the batch, one point per recording.
pub fn error_figure(per_recording: &[(String, Vec<SummaryRow>)]) -> Figure {
    // keyed by the estimator's name: lanes in name order
    let mut lanes: BTreeMap<(Method, &'static str), EstimatorKind> = BTreeMap::new();
    for (_, rows) in per_recording {
        for r in rows {
            lanes.insert((r.method, r.estimator.name()), r.estimator);
        }
    }
    let panels = (0..10)
        .map(|k| {
            let (mut kc, mut km) = (0, 0);
            let lines = lanes
                .iter()
                .map(|(&(m, _), &e)| {
                    let contact = m == Method::Contact;
                    let c = if contact { &mut kc } else { &mut km };
                    let color = plot::lane_color(contact, *c);
                    *c += 1;
                    let points = per_recording
                        .iter()
                        .enumerate()
                        .filter_map(|(i, (_, rows))| {
                            rows.iter()
                                .find(|r| {
                                    r.method == m
                                        && r.estimator == e
                                        && r.parameter == PARAMETER_NAMES[k]
                                })
                                .and_then(|r| r.error_percent)
                                .map(|x| (i as f64, x))
                        })
                        .collect();
                    Line {
                        label: format!("{} {}", m.name(), e.name()),
                        color,
                        points,
                    }
                })
                .collect();
            Panel {
                caption: format!("{} ({})", PARAMETER_NAMES[k], PARAMETER_UNITS[k]),
                y_label: "error (%)".into(),
                scatter: true,
                lines,
                truth: Some(0.0),
                min_span: 2.0,
                ..Panel::default()
            }
        })
        .collect();
    Figure {
        name: "error_distribution".into(),
        title: "Error per recording and lane (mean of the last span vs truth)".into(),
        x_label: "recording index".into(),
        columns: 5,
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(mean: f64, ci95: Option<f64>) -> SummaryRow {
        SummaryRow {
            method: Method::Contact,
            estimator: EstimatorKind::Ls,
            parameter: "m",
            unit: "kg",
            mean,
            truth: Some(100.0),
            error_percent: Some(mean - 100.0),
            error_abs: Some(mean - 100.0),
            ci95,
            ci95_covers: ci95.map(|_| grapple_physics::identify::RANDOM_ERROR_ONLY),
            physical: grapple_physics::identify::Physical::Yes,
            physical_reason: None,
            nearest_physical: None,
        }
    }

    /// Coverage counts the recordings whose interval holds the truth, among those that
    /// have both an interval and truth.
    #[test]
    fn ci95_coverage_is_the_fraction_of_intervals_holding_the_truth() {
        let runs = vec![
            ("a".to_string(), vec![row(100.2, Some(0.3))]),
            ("b".to_string(), vec![row(99.5, Some(0.3))]),
            ("c".to_string(), vec![row(100.1, Some(0.1))]),
            ("d".to_string(), vec![row(100.0, None)]),
        ];
        let c = campaign_rows(&runs);
        assert_eq!(c.len(), 1);
        assert_eq!(c[0].ci95_coverage, Some(2.0 / 3.0));
        assert_eq!(c[0].recordings, 4);
        let none = campaign_rows(&[("a".to_string(), vec![row(100.0, None)])]);
        assert_eq!(none[0].ci95_coverage, None);
    }

    /// The physical and marginal counts are the recordings with each verdict.
    #[test]
    fn physical_counts_are_the_recordings_with_each_verdict() {
        let verdicts = [
            Physical::Yes,
            Physical::Marginal,
            Physical::No,
            Physical::Yes,
        ];
        let runs: Vec<(String, Vec<SummaryRow>)> = verdicts
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let mut r = row(100.0, None);
                r.physical = *v;
                (format!("r{i}"), vec![r])
            })
            .collect();
        let c = campaign_rows(&runs);
        assert_eq!((c[0].physical, c[0].marginal, c[0].recordings), (2, 1, 4));
    }
}
