//! The end-of-run logs besides the summary document (which is the report's
//! [`grapple_sink::report::summary_markdown`]): the spike filter's rejections.

use super::RerunError;
use super::columns::TIMELINE;
use ::rerun::{RecordingStream, TextLog, TextLogLevel};
use grapple_sink::RunResults;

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
