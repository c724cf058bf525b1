//! The end-of-run summary: a markdown document at `summary`.

use super::RerunError;
use super::columns::TIMELINE;
use crate::sink::RunResults;
use ::rerun::{RecordingStream, TextLog, TextLogLevel};

/// Most spike-filter rejections logged one by one (the Parquet table has them all).
const MAX_REJECTIONS: usize = 1000;

/// One warning at `events/spikes` per sample the spike filter replaced, at its time, naming
/// the topic, message field, score and recording stamp.
pub(super) fn send_rejections(rec: &RecordingStream, r: &RunResults) -> Result<(), RerunError> {
    for x in r.report.rejected.iter().take(MAX_REJECTIONS) {
        let src = r.source_of(x.channel);
        rec.set_duration_secs(TIMELINE, x.t);
        rec.log(
            "events/spikes",
            &TextLog::new(format!(
                "spike filter replaced {} {} ({:.1} MADs off, stamp {} ns)",
                src.topic, src.field, x.score, x.time_ns
            ))
            .with_level(TextLogLevel::WARN),
        )?;
    }
    Ok(())
}

/// The summary table as a markdown document at `summary`, with the run report's window
/// counts, rejected samples, ill-conditioned stretches and the aligner's report.
pub(super) fn send_summary(rec: &RecordingStream, r: &RunResults) -> Result<(), RerunError> {
    let mut md = String::from(
        "# Summary\n\n| method | estimator | parameter | mean | 95% (batch means) | truth | error % |\n|---|---|---|---|---|---|---|\n",
    );
    let f = |x: Option<f64>| x.map(|v| format!("{v:.6}")).unwrap_or_else(|| "-".into());
    for s in r.summary {
        md.push_str(&format!(
            "| {} | {} | {} ({}) | {:.6} | {} | {} | {} |\n",
            s.method.name(),
            s.estimator,
            s.parameter,
            s.unit,
            s.mean,
            s.ci95
                .map_or("-".into(), crate::identify::summary::format_ci),
            f(s.truth),
            f(s.error_percent)
        ));
    }
    md.push_str(&format!(
        "\n{} windows, {} skipped\n\n",
        r.report.windows, r.report.windows_skipped
    ));
    for g in r.rejection_groups() {
        md.push_str(&format!(
            "* `{}` `{}`: {} samples replaced by the spike filter, {:.3}-{:.3} s\n",
            g.source.topic, g.source.field, g.count, g.first, g.last
        ));
    }
    for s in &r.report.ill_conditioned {
        md.push_str(&format!(
            "* {}: ill-conditioned {:.2}-{:.2} s (worst {:.3e})\n",
            s.method.name(),
            s.from,
            s.to,
            s.worst
        ));
    }
    md.push_str(&format!("\n## Aligner\n\n```\n{}\n```\n", r.align_report));
    rec.log_static(
        "summary",
        &::rerun::TextDocument::new(md).with_media_type(::rerun::MediaType::markdown()),
    )?;
    Ok(())
}
