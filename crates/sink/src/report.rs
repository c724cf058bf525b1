//! Run reports: `summary.md` in the paper's Table 6 layout, and plots as PNG and
//! SVG: convergence of every parameter for every lane against the truth, with the solver
//! switches marked (the paper's Figs 5-8), residual norms (log scale), and the condition
//! number of each method's data.
//!
//! Feed a [`ReportSeries`] during the run (it is a [`grapple_physics::identify::Sink`] that keeps at
//! most ~2000 points per lane), then call [`write_report`].

pub mod plot;
pub mod series;

pub use plot::{Figure, Line, Mark, Panel, write_figure};
pub use series::{Decimated, LaneSeries, ReportSeries, SeriesPoint, SwitchMark};

use super::{RunInfo, RunResults};
use grapple_physics::identify::output::{PARAMETER_NAMES, PARAMETER_UNITS};
use grapple_physics::identify::{Method, Parameters, SummaryRow};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What can go wrong while writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file system operation failed.
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// Plotting failed.
    #[error("plot: {0}")]
    Plot(String),
}

/// Figure size of the plots, pixels.
pub const FIGURE_SIZE: (u32, u32) = (1600, 1000);

/// Writes `summary.md` and the plots into `dir` (created if missing); returns every path
/// written.
pub fn write_report(
    dir: &Path,
    info: &RunInfo,
    results: &RunResults,
    series: &ReportSeries,
) -> Result<Vec<PathBuf>, ReportError> {
    std::fs::create_dir_all(dir).map_err(|e| ReportError::Io(dir.to_path_buf(), e))?;
    let figs = if series.lanes().next().is_none() {
        Vec::new()
    } else {
        figures(info, series)
    };
    let md = dir.join("summary.md");
    let mut text = summary_markdown(info, results);
    if !figs.is_empty() {
        text += "\n## Plots\n\n";
        for f in &figs {
            let _ = writeln!(
                text,
                "- {}: ![{}]({}.png) ([svg]({}.svg))",
                f.title, f.name, f.name, f.name
            );
        }
    }
    crate::parquet::write_atomic(&md, text.as_bytes())
        .map_err(|e| ReportError::Io(md.clone(), e))?;
    let mut out = vec![md];
    out.extend(write_figures(dir, &figs)?);
    Ok(out)
}

/// The pixel size of figure `f`: taller for more rows of panels, so that each panel keeps
/// a readable height.
fn figure_size(f: &Figure) -> (u32, u32) {
    let rows = f.panels.len().div_ceil(f.columns.max(1)) as u32;
    (FIGURE_SIZE.0, FIGURE_SIZE.1.max(80 + 300 * rows))
}

/// Writes every figure into `dir` (PNG and SVG, each atomically), the figures spread over
/// as many threads as the machine has cores, since they are independent and the report is
/// the last step of a run; the paths come back in figure order, and the first figure that
/// failed, in that order, gives the error.
fn write_figures(dir: &Path, figs: &[Figure]) -> Result<Vec<PathBuf>, ReportError> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, figs.len().max(1));
    let mut done: Vec<(usize, Result<Vec<PathBuf>, ReportError>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|k| {
                s.spawn(move || {
                    let mine = figs.iter().enumerate().skip(k).step_by(workers);
                    mine.map(|(i, f)| (i, write_figure(dir, f, figure_size(f))))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join().unwrap_or_else(|_| {
                    let why = ReportError::Plot("a figure's rendering panicked".into());
                    vec![(usize::MAX, Err(why))]
                })
            })
            .collect()
    });
    done.sort_by_key(|(i, _)| *i);
    let mut out = Vec::new();
    for (_, r) in done {
        out.extend(r?);
    }
    Ok(out)
}

/// Table 6 as Markdown: one line per parameter, one column per lane with `mean (error %)`.
pub fn table6_markdown(rows: &[SummaryRow]) -> String {
    let lanes = grapple_physics::identify::summary::lanes(rows);
    let mut s = String::from("| parameter | unit | truth |");
    for (m, e) in &lanes {
        let _ = write!(s, " {} {} |", m.name(), e.name());
    }
    s += "\n|---|---|---|";
    s += &"---|".repeat(lanes.len());
    s.push('\n');
    for (p, unit) in PARAMETER_NAMES.iter().zip(PARAMETER_UNITS) {
        let truth = rows
            .iter()
            .find(|r| r.parameter == *p)
            .and_then(|r| r.truth);
        let _ = write!(
            s,
            "| {p} | {unit} | {} |",
            truth.map_or("-".into(), |t| format!("{t:.4}"))
        );
        for (m, e) in &lanes {
            let cell = rows
                .iter()
                .find(|r| r.parameter == *p && r.method == *m && r.estimator == *e);
            let text = cell.map_or("-".into(), |r| {
                grapple_physics::identify::summary::cell_text(r, 4, 2)
            });
            let _ = write!(s, " {text} |");
        }
        s.push('\n');
    }
    let notes = grapple_physics::identify::physical::lane_notes(rows);
    s += "| physical | | |";
    for (_, verdict, _) in &notes {
        let text = match verdict {
            grapple_physics::identify::Physical::No => "**no**",
            p => p.name(),
        };
        let _ = write!(s, " {text} |");
    }
    s.push('\n');
    let mut reasons = String::new();
    for (lane, _, lines) in &notes {
        for (k, line) in lines.iter().enumerate() {
            // the reason, then the nearest body (principal axes kept)
            let _ = writeln!(
                reasons,
                "{} {lane}: {line}",
                if k == 0 { "-" } else { "  -" }
            );
        }
    }
    if !reasons.is_empty() {
        s += "\nPhysical: positive mass, and an inertia about the centroid that is positive \
              definite with each principal moment at most the sum of the other two. *Marginal*: \
              outside by less than the estimate's uncertainty (a body at the edge, such as a \
              thin plate, estimated with noise; the nearest physical inertia listed keeps its \
              principal axes and moves its moments the least distance). *No*: \
              not usable as an inertia model.\n\n";
        s += &reasons;
    }
    s
}

/// Most rejected samples listed one by one in the report; the rest are in
/// `tables/rejections.parquet`.
const LISTED_REJECTIONS: usize = 40;

/// The spike filter's rejections: per topic field, then the first samples one by one with
/// their recording stamps.
fn rejections_markdown(results: &RunResults) -> String {
    let mut s = String::from(
        "\n## Samples replaced by the spike filter\n\n| topic | field | samples | first (s) | last (s) | worst score (MADs) |\n|---|---|---|---|---|---|\n",
    );
    for g in results.rejection_groups() {
        let _ = writeln!(
            s,
            "| `{}` | `{}` | {} | {:.3} | {:.3} | {:.1} |",
            g.source.topic, g.source.field, g.count, g.first, g.last, g.worst
        );
    }
    let mut all: Vec<_> = results.report.rejected.iter().collect();
    all.sort_by(|a, b| a.t.total_cmp(&b.t));
    s += "\n| t (s) | stamp (ns) | topic | field | score (MADs) |\n|---|---|---|---|---|\n";
    for r in all.iter().take(LISTED_REJECTIONS) {
        let src = results.source_of(r.channel);
        let _ = writeln!(
            s,
            "| {:.3} | {} | `{}` | `{}` | {:.1} |",
            r.t, r.time_ns, src.topic, src.field, r.score
        );
    }
    if all.len() > LISTED_REJECTIONS {
        let _ = writeln!(
            s,
            "\n{} more in `rejections.parquet` of the tables.",
            all.len() - LISTED_REJECTIONS
        );
    }
    s
}

/// The head of a run's summary: title, recording, configuration, methods and estimators
/// (with a line per lane left out, and why), and the scenario's one-line entries (multi-line or machine-readable entries, the full
/// JSON and the true model's TOML, stay in the recording's and the Parquet metadata).
/// Also the viewer's `summary` document while the run is going.
pub fn header_markdown(info: &RunInfo) -> String {
    let mut s = format!("# Identification report: {}\n\n", info.recording);
    let _ = writeln!(s, "- recording: `{}`", info.path.display());
    let _ = writeln!(s, "- configuration: {}", info.config_name);
    let _ = writeln!(
        s,
        "- methods: {}; estimators: {}",
        info.method_names().join(", "),
        info.estimator_names().join(", ")
    );
    for o in &info.omitted_lanes {
        let _ = writeln!(s, "- {}", o.describe());
    }
    for (k, v) in info
        .scenario
        .iter()
        .filter(|(k, v)| *k != "json" && !v.contains('\n'))
    {
        let _ = writeln!(s, "- scenario {k}: {v}");
    }
    s
}

/// The `## Data lost` section: one row per damaged chunk skipped or damaged record outside
/// chunks (record, byte offset, log-time range in ns, messages lost, reason) and the
/// truncation point; empty when nothing was.
pub fn data_lost_markdown(results: &RunResults) -> String {
    if results.lost.is_empty() && results.stopped_at.is_none() {
        return String::new();
    }
    let mut s = String::from(
        "\n## Data lost\n\nThe results cover the rest of the recording; each lost chunk is a gap on the aligned timeline.\n\n",
    );
    if !results.lost.is_empty() {
        s += "| record | byte offset | bytes | first log time (ns) | last log time (ns) | messages lost | reason |\n|---|---|---|---|---|---|---|\n";
        for l in results.lost {
            let n = l.messages.map_or("unknown".to_string(), |n| n.to_string());
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {n} | {} |",
                l.record, l.offset, l.length, l.start_ns, l.end_ns, l.reason
            );
        }
    }
    if let Some(at) = results.stopped_at {
        let _ = writeln!(s, "\nThe file is truncated: reading stopped at byte {at}.");
    }
    s
}

/// The text of `summary.md` of one run, without the list of plots: header, counts, data
/// lost, Table 6, rejections, ill-conditioned stretches, alignment, configuration.
pub fn summary_markdown(info: &RunInfo, results: &RunResults) -> String {
    let r = results.report;
    let mut s = header_markdown(info);
    let _ = writeln!(
        s,
        "- windows: {} processed, {} skipped (missing force samples)",
        r.windows, r.windows_skipped
    );
    let total: usize = r.rejected_counts.values().sum();
    let _ = writeln!(s, "- rejected samples (spike filter): {total}");
    s += &data_lost_markdown(results);
    s += "\n## Table 6: mean over the last span and error against truth\n\n";
    s += "Errors: relative to the true value for mass and principal inertias, to |a_U| for the centroid, to the largest principal inertia for products of inertia. ± is the 95% interval of the lane's estimate by batch means (one-step LS lanes: the spread of the estimates of consecutive recording segments). ";
    s += if results
        .summary
        .iter()
        .any(|r| r.ci95_covers == Some(grapple_physics::identify::WITH_SPACECRAFT_MODEL))
    {
        "It covers random error and the stated spacecraft-model uncertainty: each interval is widened by the change of the estimate when the spacecraft's mass, centroid and inertia are moved by their stated standard deviations (config `[spacecraft_uncertainty]`).\n\n"
    } else {
        "It covers random error only; a bias every segment shares, such as the momentum method's spacecraft-model error, is not in it.\n\n"
    };
    for c in &r.bias_compensation {
        s += &format!("The {}; docs/design.md section 14.\n\n", c.describe());
    }
    if results.summary.is_empty() {
        s += "(no estimates)\n";
    } else {
        s += &table6_markdown(results.summary);
    }
    if !r.rejected.is_empty() {
        s += &rejections_markdown(results);
    }
    s += "\n## Ill-conditioned stretches\n\n";
    if r.ill_conditioned.is_empty() {
        s += "none\n";
    } else {
        s += "| method | from (s) | to (s) | worst condition |\n|---|---|---|---|\n";
        for i in &r.ill_conditioned {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {:.3} | {:.3e} |",
                i.method.name(),
                i.from,
                i.to,
                i.worst
            );
        }
    }
    if !results.align_report.is_empty() {
        let _ = write!(
            s,
            "\n## Alignment\n\n```\n{}\n```\n",
            results.align_report.trim_end()
        );
    }
    if !info.config_toml.is_empty() {
        let _ = write!(
            s,
            "\n## Configuration\n\nThe complete effective settings; save as a file and pass it to `grapple identify --config` to repeat this analysis.\n\n```toml\n{}\n```\n",
            info.config_toml.trim_end()
        );
    }
    s
}

fn lane_lines(series: &ReportSeries, value: impl Fn(&SeriesPoint) -> f64) -> Vec<Line> {
    method_lines(series, None, value)
}

/// The lines of the lanes of `method` (all lanes when `None`), coloured as in every plot.
fn method_lines(
    series: &ReportSeries,
    method: Option<Method>,
    value: impl Fn(&SeriesPoint) -> f64,
) -> Vec<Line> {
    let (mut kc, mut km) = (0, 0);
    series
        .lanes()
        .filter_map(|l| {
            let contact = l.method == Method::Contact;
            let k = if contact { &mut kc } else { &mut km };
            let color = plot::lane_color(contact, *k);
            *k += 1;
            if method.is_some_and(|m| m != l.method) {
                return None;
            }
            let points = l.points.items().iter().map(|p| (p.t, value(p))).collect();
            Some(Line {
                label: format!("{} {}", l.method.name(), l.estimator.name()),
                color,
                points,
            })
        })
        .collect()
}

fn switch_marks(series: &ReportSeries, lines: &[Line]) -> Vec<Mark> {
    method_marks(series, None, lines)
}

/// The solver switches of the lanes of `method` (all when `None`), `lines` as given by
/// [`method_lines`] for the same method.
fn method_marks(series: &ReportSeries, method: Option<Method>, lines: &[Line]) -> Vec<Mark> {
    series
        .lanes()
        .filter(|l| method.is_none_or(|m| m == l.method))
        .zip(lines)
        .flat_map(|(l, line)| {
            l.switches.iter().map(|s| Mark {
                x: s.t,
                color: line.color,
            })
        })
        .collect()
}

/// The report's figures built from the collected series: convergence of the mass, the
/// centroid and the inertia, the residuals, and (when recorded) the conditioning.
pub fn figures(info: &RunInfo, series: &ReportSeries) -> Vec<Figure> {
    let mut figs = convergence_figures(info, series);
    figs.push(residual_figure(info, series));
    figs.extend(conditioning_figure(info, series));
    figs
}

/// The x axis of every figure.
const TIME_AXIS: &str = "time (s)";

/// One panel of parameter `k` for one method (estimates of its lanes, the truth as the
/// dashed reference line, solver switches): each method on its own y range, so the
/// contact method's 0.1 % is not flattened by the momentum method's 300 %.
fn parameter_panel(
    series: &ReportSeries,
    truth: Option<&[f64; 10]>,
    k: usize,
    method: Method,
) -> Panel {
    let lines = method_lines(series, Some(method), |p| p.values[k]);
    let marks = method_marks(series, Some(method), &lines);
    Panel {
        caption: format!("{}: {}", method.name(), PARAMETER_NAMES[k]),
        y_label: format!("{} ({})", PARAMETER_NAMES[k], PARAMETER_UNITS[k]),
        log_y: false,
        scatter: false,
        lines,
        truth: truth.map(|t| t[k]),
        marks,
        min_span: 0.0,
    }
}

/// The paper's Figs 5-8: the mass, the centroid offset and the inertia against the truth.
fn convergence_figures(info: &RunInfo, series: &ReportSeries) -> Vec<Figure> {
    let truth = info
        .truth
        .as_ref()
        .map(|t| Parameters::from_truth(t).values());
    let mut methods: Vec<Method> = series.lanes().map(|l| l.method).collect();
    methods.dedup();
    let figure = |name: &str, what: &str, columns: usize, ks: std::ops::Range<usize>| Figure {
        name: name.into(),
        title: format!(
            "{}: {what} estimates vs truth (dashed black), per method (dashed: solver switches)",
            info.recording
        ),
        x_label: TIME_AXIS.into(),
        columns,
        panels: methods
            .iter()
            .flat_map(|m| {
                ks.clone()
                    .map(|k| parameter_panel(series, truth.as_ref(), k, *m))
            })
            .collect(),
    };
    vec![
        figure("convergence_mass", "mass", methods.len().max(1), 0..1),
        figure("convergence_com", "centroid offset (object frame)", 3, 1..4),
        figure(
            "convergence_inertia",
            "inertia about CoM (object frame)",
            3,
            4..10,
        ),
    ]
}

/// The a-priori residual norms (Eq 75) of both steps, log scale.
fn residual_figure(info: &RunInfo, series: &ReportSeries) -> Figure {
    let panel = |step: usize, unit: &str| {
        let lines = lane_lines(series, |p| p.residuals[step]);
        let marks = switch_marks(series, &lines);
        Panel {
            caption: format!("step {} residual", step + 1),
            y_label: format!("||e|| ({unit})"),
            log_y: true,
            scatter: false,
            lines,
            truth: None,
            marks,
            min_span: 0.0,
        }
    };
    Figure {
        name: "residuals".into(),
        title: format!("{}: a-priori residual norms (Eq 75)", info.recording),
        x_label: TIME_AXIS.into(),
        columns: 1,
        panels: vec![panel(0, "m/s"), panel(1, "kg m^2/s")],
    }
}

/// The condition number of each method's accumulated information, when recorded.
fn conditioning_figure(info: &RunInfo, series: &ReportSeries) -> Option<Figure> {
    let lines: Vec<Line> = [Method::Contact, Method::Momentum]
        .iter()
        .map(|&m| Line {
            label: m.name().to_string(),
            color: plot::lane_color(m == Method::Contact, 0),
            points: series.condition(m),
        })
        .filter(|l| !l.points.is_empty())
        .collect();
    if lines.is_empty() {
        return None;
    }
    let panel = Panel {
        caption: "identifiability".into(),
        y_label: "condition number (1)".into(),
        log_y: true,
        scatter: false,
        lines,
        truth: None,
        marks: Vec::new(),
        min_span: 0.0,
    };
    Some(Figure {
        name: "conditioning".into(),
        title: format!(
            "{}: condition of the accumulated information",
            info.recording
        ),
        x_label: TIME_AXIS.into(),
        columns: 1,
        panels: vec![panel],
    })
}
