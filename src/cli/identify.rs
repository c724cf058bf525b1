//! `grapple identify`: the arguments as [`RunOptions`], and the Table 6 print (or JSON).

use super::{Exit, IdentifyArgs};
use grapple::align::DroppedGroup;
use grapple::identify::summary::render_table;
use grapple::io::mcap_read::LostChunk;
use grapple::outputs::stage_sinks;
use grapple::run::{ConfigSource, Outcome, RunOptions, Sinks, identify_recording};
use std::path::Path;

/// How the outcome is printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The table, rejections and warnings.
    Table,
    /// One JSON document.
    Json,
}

/// The library options the arguments ask for.
fn options(a: &IdentifyArgs) -> RunOptions {
    RunOptions {
        config: match &a.config {
            Some(path) => ConfigSource::File(path.clone()),
            None => ConfigSource::Preset(a.preset),
        },
        model: a.model.clone(),
        object_link: a.object_link.clone(),
        mapping: a.mapping.clone(),
        strict: a.strict,
        from: a.from,
        to: a.to,
        last: a.last,
        sinks: Sinks {
            rerun: a.rerun.clone(),
            parquet: a.parquet.clone(),
            report: a.report.clone(),
        },
        progress: !a.json,
        threads: usize::from(a.threads),
        pace: a.pace,
    }
}

/// Runs `grapple identify`.
pub fn run(a: &IdentifyArgs) -> anyhow::Result<Exit> {
    let format = if a.json { Format::Json } else { Format::Table };
    report(&a.file, &options(a), format)
}

/// Identifies `file` and prints the outcome in `format`; a run that stopped part way or
/// formed no window prints what it has, then fails. Each damaged chunk skipped, and a
/// truncation, is one warning line on stderr; the run is then [`Exit::Lossy`].
pub fn report(file: &Path, options: &RunOptions, format: Format) -> anyhow::Result<Exit> {
    let mut options = options.clone();
    let staged = stage_sinks(&mut options.sinks).map_err(|e| anyhow::Error::msg(e.to_string()))?;
    let result = identify_recording(file, &options);
    for s in staged {
        let url = s.url().to_string();
        let (files, bytes) = s.publish().map_err(|e| anyhow::Error::msg(e.to_string()))?;
        eprintln!("note: {url}: uploaded {files} files, {bytes} bytes");
    }
    let (outcome, error) = match result {
        Ok(o) => (o, None),
        Err(e) => match e.partial() {
            Some(o) => (o.clone(), Some(e)),
            None => return Err(anyhow::Error::msg(e.to_string())),
        },
    };
    if let Some(f) = outcome.fetched {
        eprintln!(
            "note: {}: fetched {} of {} bytes ({:.1} %)",
            outcome.file.display(),
            f.bytes,
            f.size,
            100.0 * f.bytes as f64 / f.size.max(1) as f64
        );
    }
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
    match format {
        Format::Json => {
            let mut doc = json(&outcome);
            if let Some(why) = error.as_ref().and_then(|e| e.no_windows()) {
                doc["no_windows"] = serde_json::to_value(why)?;
            }
            println!("{}", serde_json::to_string_pretty(&doc)?)
        }
        Format::Table => print!("{}", table(&outcome)),
    }
    if let Some(at) = outcome.stopped_at {
        eprintln!(
            "warning: {}: reading stopped at byte {at} (file truncated); results cover the data before it",
            outcome.file.display()
        );
    }
    for l in &outcome.lost {
        eprintln!("warning: {l}{}", seconds_into(&outcome, l));
    }
    for d in outcome.align.dropped_groups() {
        eprintln!("warning: {}", dropped_line(&outcome, &d));
    }
    match error {
        Some(e) => Err(anyhow::Error::msg(e.to_string())),
        None if outcome.is_lossy() => Ok(Exit::Lossy),
        None => Ok(Exit::Complete),
    }
}

/// `FILE: dropped 3 wrist sample(s) of /wrist/wrench: NaN or infinite value (first at
/// 1.000 s into the recording: DETAIL)`.
fn dropped_line(o: &Outcome, d: &DroppedGroup) -> String {
    let first = match (d.first_time_ns, &d.first_detail, o.facts.span_ns) {
        (Some(t), Some(detail), Some((start, _))) if t >= start => format!(
            " (first at {:.3} s into the recording: {detail})",
            (t - start) as f64 * 1e-9
        ),
        (Some(t), Some(detail), _) => format!(" (first at {t} ns: {detail})"),
        _ => String::new(),
    };
    format!(
        "{}: dropped {} {} sample(s) of {}: {}{first}",
        o.file.display(),
        d.count,
        d.role,
        d.topic.as_deref().unwrap_or("?"),
        d.kind.describe()
    )
}

/// ` (12.300 .. 14.625 s into the recording)` for a lost chunk with a known time range,
/// measured from the recording's first message.
fn seconds_into(o: &Outcome, l: &LostChunk) -> String {
    match o.facts.span_ns {
        Some((first, _)) if l.end_ns >= l.start_ns && l.start_ns >= first => format!(
            " ({:.3} .. {:.3} s into the recording)",
            (l.start_ns - first) as f64 * 1e-9,
            (l.end_ns - first) as f64 * 1e-9
        ),
        _ => String::new(),
    }
}

/// The JSON document of `grapple identify --json`.
fn json(o: &Outcome) -> serde_json::Value {
    let results = o.results();
    let report = &o.report;
    let mut doc = serde_json::json!({
        "recording": o.file.display().to_string(),
        "config": o.config_name,
        "summary": o.summary,
        "windows": report.windows,
        "rejected": report.rejected_counts,
        "rejected_samples": report.rejected.iter().map(|r| {
            let src = results.source_of(r.channel);
            serde_json::json!({
                "channel": r.channel,
                "topic": src.topic,
                "field": src.field,
                "t": r.t,
                "time_ns": r.time_ns,
                "score": r.score,
            })
        }).collect::<Vec<_>>(),
        "ill_conditioned": report.ill_conditioned,
        "complete": !o.is_lossy(),
        "lost_chunks": o.lost,
        "messages_lost": o.lost.iter().filter_map(|l| l.messages).sum::<u64>(),
        "truncated_at": o.stopped_at,
        "dropped": o.align.dropped_groups(),
    });
    // Only with a stated spacecraft-model uncertainty, so that a run without one prints
    // what it always did.
    if !report.spacecraft_model.is_empty() {
        doc["spacecraft_model"] = serde_json::json!(report.spacecraft_model);
    }
    if !report.bias_compensation.is_empty() {
        doc["bias_compensation"] = serde_json::json!(report.bias_compensation);
    }
    // The lanes of the configuration's estimators left out, and why (docs/design.md
    // section 14): only when there are any.
    if !report.omitted_lanes.is_empty() {
        doc["omitted_lanes"] = serde_json::json!(report.omitted_lanes);
    }
    doc
}

/// The text of `grapple identify`: a head line, Table 6, a line per lane left out (and
/// why), one line per topic field with rejected samples, and the ill-conditioned
/// stretches.
fn table(o: &Outcome) -> String {
    let report = &o.report;
    let mut out = format!(
        "{}: {} windows, config {}, mean over the last {} s\n",
        o.file.display(),
        report.windows,
        o.config_name,
        o.config.summary_span
    );
    out += &render_table(&o.summary);
    for l in &report.omitted_lanes {
        out += &format!("{}\n", l.describe());
    }
    for c in &report.bias_compensation {
        out += &format!("{}\n", c.describe());
    }
    for g in o.results().rejection_groups() {
        out += &format!(
            "spike filter: {} sample(s) of {} {} replaced by the robust local trend, {:.3} s to {:.3} s\n",
            g.count, g.source.topic, g.source.field, g.first, g.last
        );
    }
    for ill in &report.ill_conditioned {
        out += &format!(
            "warning: {} method ill-conditioned from {:.2} s to {:.2} s (condition number up to {:.3e})\n",
            ill.method.name(),
            ill.from,
            ill.to,
            ill.worst
        );
    }
    out
}
