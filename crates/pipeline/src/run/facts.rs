//! What a recording says about itself besides its telemetry: the attached analysis model,
//! the scenario metadata, the true object parameters and the time it spans.

use super::RunError;
use grapple_io::mcap_read::{LostChunk, McapReader, ReadError, ReadOptions};
use grapple_io::topics::{SCENARIO_METADATA_NAME, default_topic};
use grapple_physics::model::{RobotModel, from_toml_str};
use grapple_physics::telemetry::{Channel, InertialParameters, Payload, Role};
use std::collections::BTreeMap;
use std::path::Path;

/// Messages read at most to find the truth topic's first message.
const TRUTH_SEARCH: usize = 10_000;

/// Everything a recording says about itself besides its telemetry.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingFacts {
    /// The attached analysis model (`model.toml`), if any.
    pub model: Option<RobotModel>,
    /// The `grapple.scenario` metadata, empty when absent.
    pub scenario: BTreeMap<String, String>,
    /// The true object parameters from `/truth/object_inertia`, if present.
    pub truth: Option<InertialParameters>,
    /// Log time of the first and last message, ns since the Unix epoch, from the summary;
    /// `None` for a file without one.
    pub span_ns: Option<(u64, u64)>,
    /// Damaged records outside chunks (the metadata record, the summary, ...), reported
    /// like lost chunks; their contents are not used ([`McapReader::damaged`]).
    pub damaged: Vec<LostChunk>,
}

impl RecordingFacts {
    /// Seconds between the first and the last message, when the summary says.
    pub fn duration_s(&self) -> Option<f64> {
        self.span_ns.map(|(a, b)| b.saturating_sub(a) as f64 * 1e-9)
    }
}

/// Reads the model attachment, scenario metadata, truth and time span of a recording
/// (`strict`: a damaged chunk among the first messages is an error, else it is skipped).
pub fn recording_facts(path: &Path, strict: bool) -> Result<RecordingFacts, RunError> {
    facts_of(&open_recording(path, strict)?)
}

/// Opens the recording at `path` once, for its facts and its messages (`strict` as in
/// [`recording_facts`]).
pub(super) fn open_recording(path: &Path, strict: bool) -> Result<McapReader, RunError> {
    McapReader::open(
        path,
        ReadOptions {
            strict,
            ..Default::default()
        },
    )
    .map_err(read_error(path))
}

/// The [`RunError::Read`] of a reader error about `path`.
fn read_error(path: &Path) -> impl Fn(ReadError) -> RunError + '_ {
    move |error| RunError::Read {
        file: path.to_path_buf(),
        error,
    }
}

/// The facts of the open recording `reader` (see [`recording_facts`]).
pub(super) fn facts_of(reader: &McapReader) -> Result<RecordingFacts, RunError> {
    let path = reader.path();
    let read = read_error(path);
    if reader.summary_channels().is_empty() {
        // No summary: make sure the file holds readable messages before anything else, so
        // a cut or corrupt file is reported as such rather than as a missing attachment.
        if let Some(Err(e)) = reader.messages().map_err(&read)?.next() {
            return Err(read(e));
        }
    }
    let model = match reader.attachment("model.toml").map_err(&read)? {
        Some(bytes) => {
            let text = String::from_utf8(bytes).map_err(|_| RunError::AttachmentEncoding {
                file: path.to_path_buf(),
            })?;
            Some(from_toml_str(&text).map_err(|error| RunError::Attachment {
                file: path.to_path_buf(),
                error,
            })?)
        }
        None => None,
    };
    let scenario = reader
        .summary_metadata()
        .into_iter()
        .find(|m| m.name == SCENARIO_METADATA_NAME)
        .map(|m| m.entries)
        .unwrap_or_default();
    Ok(RecordingFacts {
        model,
        scenario,
        truth: truth(reader).map_err(&read)?,
        span_ns: reader.message_span_ns(),
        damaged: reader.damaged().to_vec(),
    })
}

/// The first message of the truth topic, looked for among the first messages when the
/// summary lists the topic (or there is no summary).
fn truth(reader: &McapReader) -> Result<Option<InertialParameters>, ReadError> {
    let topic = default_topic(Channel {
        role: Role::ObjectInertia,
        truth: true,
    });
    let channels = reader.summary_channels();
    if !channels.is_empty() && !channels.iter().any(|c| c.topic == topic) {
        return Ok(None);
    }
    for m in reader.messages()?.take(TRUTH_SEARCH) {
        let Ok(m) = m else { break };
        if m.channel.topic == topic {
            if let Ok(Payload::Inertia(p)) =
                grapple_io::ros2::decode(&m.channel.schema_name, &m.data)
            {
                return Ok(Some(p));
            }
            break;
        }
    }
    Ok(None)
}
