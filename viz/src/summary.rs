//! The end-of-run logs besides the summary document (which is the report's
//! [`grapple_sink::report::summary_markdown`]): the spike filter's rejections.

use super::RerunError;
use super::lanes::log_event;
use ::rerun::{RecordingStream, TextLogLevel};
use grapple_sink::RunResults;

/// Most spike-filter rejections logged one by one (the Parquet table has them all).
const MAX_REJECTIONS: usize = 1000;

/// One warning at `events/spikes` per sample the spike filter replaced, at its time, naming
/// the topic, message field, score and recording stamp.
pub(super) fn send_rejections(rec: &RecordingStream, r: &RunResults) -> Result<(), RerunError> {
    for x in r.report.rejected.iter().take(MAX_REJECTIONS) {
        let src = r.source_of(x.channel);
        let text = format!(
            "spike filter replaced {} {} ({:.1} MADs off, stamp {} ns)",
            src.topic, src.field, x.score, x.time_ns
        );
        log_event(rec, "events/spikes", x.t, &text, TextLogLevel::WARN)?;
    }
    Ok(())
}
