//! Writes telemetry samples as an MCAP recording of ROS 2 messages (docs/design.md section 6):
//! profile `ros2`, CDR messages with `ros2msg` schemas, the robot model as the attachment
//! `model.toml`, the scenario as the metadata record `grapple.scenario`.
//!
//! Layout: zstd-compressed chunks of about 1 MiB, message indexes, and a summary section
//! with schemas, channels, statistics, chunk, attachment and metadata indexes and summary
//! offsets, so indexed readers (Foxglove, Rerun, `mcap` CLI, rosbag2) seek directly.
//!
//! Deterministic: the same meta and samples give the same bytes (no wall-clock time,
//! single-threaded compression, summary schemas and channels in id order; the `mcap` 0.25
//! writer emits those from a `HashMap`, so [`RecordingWriter::finish`] sorts them in place
//! and recomputes the summary CRC). Atomic: the file is written as `.<name>.tmp-<pid>` in
//! the target directory, fsynced and renamed on finish; dropped unfinished, the temporary
//! file is removed and the target is left untouched.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::ros2::{self, EncodeError};
use crate::topics::{self, Frames};
use grapple_physics::telemetry::{Channel, Sample};

/// Target uncompressed chunk size, bytes.
pub const CHUNK_SIZE: u64 = 1024 * 1024;

/// What a recording carries besides its messages.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingMeta {
    /// The robot model file, attached as `model.toml` (`application/toml`); `None`: no
    /// attachment.
    pub model_toml: Option<Vec<u8>>,
    /// The `grapple.scenario` metadata record (the simulator puts the full scenario under
    /// `json` plus short keys).
    pub scenario: BTreeMap<String, String>,
    /// Frame ids for message headers.
    pub frames: Frames,
    /// Log and create time of the attachment, ns since the Unix epoch (e.g. the scenario's
    /// start time; never the wall clock, to keep the output deterministic).
    pub attachment_time_ns: u64,
    /// Topic overrides per channel; channels not listed use [`topics::default_topic`].
    pub topics: BTreeMap<Channel, String>,
}

/// What [`RecordingWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteSummary {
    /// The final path.
    pub path: PathBuf,
    /// Messages written per topic.
    pub messages_per_topic: BTreeMap<String, u64>,
    /// Messages written in total.
    pub message_count: u64,
    /// Chunks written.
    pub chunk_count: u32,
    /// Size of the file, bytes.
    pub bytes: u64,
}

/// A failure while writing a recording; every variant names the target file.
#[derive(Debug, Error)]
pub enum WriteError {
    /// An I/O operation on the file (or its temporary file) failed.
    #[error("cannot {op} {}: {source}", path.display())]
    Io {
        /// The recording being written.
        path: PathBuf,
        /// What was being done (`create the temporary file for`, `rename onto`, ...).
        op: &'static str,
        /// The I/O error.
        source: io::Error,
    },
    /// The MCAP writer failed.
    #[error("cannot write MCAP {}: {source}", path.display())]
    Mcap {
        /// The recording being written.
        path: PathBuf,
        /// The MCAP error.
        source: mcap::McapError,
    },
    /// A sample could not be encoded.
    #[error("cannot write a message on {topic} to {}: {source}", path.display())]
    Encode {
        /// The recording being written.
        path: PathBuf,
        /// The sample's topic.
        topic: String,
        /// The encoding error.
        source: EncodeError,
    },
    /// No `ros2msg` schema text exists for a channel's type (a grapple bug).
    #[error("cannot write {}: no ros2msg schema for {schema}", path.display())]
    NoSchema {
        /// The recording being written.
        path: PathBuf,
        /// The message type.
        schema: &'static str,
    },
}

/// Streams samples into an MCAP recording; see the module docs.
pub struct RecordingWriter {
    path: PathBuf,
    tmp: PathBuf,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    frames: Frames,
    topics: BTreeMap<Channel, String>,
    /// MCAP channel id and topic per telemetry channel, registered on first use.
    channels: BTreeMap<Channel, (u16, String)>,
    /// Last sequence number per MCAP channel.
    sequences: BTreeMap<u16, u32>,
    counts: BTreeMap<String, u64>,
    renamed: bool,
}

impl RecordingWriter {
    /// Starts a recording that will appear at `path` on [`finish`](Self::finish); writes the
    /// header, the model attachment and the scenario metadata.
    pub fn create(path: impl AsRef<Path>, meta: &RecordingMeta) -> Result<Self, WriteError> {
        let path = path.as_ref().to_path_buf();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        let tmp_name = format!(
            ".{}.tmp-{}",
            name.unwrap_or_else(|| "recording.mcap".into()),
            std::process::id()
        );
        let tmp = path.with_file_name(tmp_name);
        let file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(|source| WriteError::Io {
                path: path.clone(),
                op: "create the temporary file for",
                source,
            })?;
        let options = mcap::WriteOptions::new()
            .profile(topics::PROFILE)
            .library(concat!("grapple ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(CHUNK_SIZE))
            .use_chunks(true)
            .emit_statistics(true)
            .emit_summary_offsets(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .emit_attachment_indexes(true)
            .emit_metadata_indexes(true)
            .repeat_schemas(true)
            .repeat_channels(true)
            .calculate_summary_section_crc(true);
        let mut writer = RecordingWriter {
            path,
            tmp,
            mcap: None,
            frames: meta.frames.clone(),
            topics: meta.topics.clone(),
            channels: BTreeMap::new(),
            sequences: BTreeMap::new(),
            counts: BTreeMap::new(),
            renamed: false,
        };
        // From here on, an error drops `writer`, which removes the temporary file.
        let mut mcap = options
            .create(BufWriter::new(file))
            .map_err(|e| writer.mcap_err(e))?;
        if let Some(model) = &meta.model_toml {
            let attachment = mcap::Attachment {
                log_time: meta.attachment_time_ns,
                create_time: meta.attachment_time_ns,
                name: topics::MODEL_ATTACHMENT_NAME.into(),
                media_type: topics::MODEL_MEDIA_TYPE.into(),
                data: model.as_slice().into(),
            };
            mcap.attach(&attachment).map_err(|e| writer.mcap_err(e))?;
        }
        let metadata = mcap::records::Metadata {
            name: topics::SCENARIO_METADATA_NAME.into(),
            metadata: meta.scenario.clone(),
        };
        mcap.write_metadata(&metadata)
            .map_err(|e| writer.mcap_err(e))?;
        writer.mcap = Some(mcap);
        Ok(writer)
    }

    /// The path the recording will have once finished.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The topic a channel is written on (override or default).
    pub fn topic(&self, channel: Channel) -> &str {
        self.topics
            .get(&channel)
            .map_or(topics::default_topic(channel), String::as_str)
    }

    /// Encodes and writes one sample (log and publish time = `log_time_ns`); registers the
    /// channel's schema and channel on first use. Sequence numbers count from 1 per channel.
    pub fn write(&mut self, sample: &Sample) -> Result<(), WriteError> {
        let (id, topic) = self.channel(sample.channel)?;
        let data = ros2::encode(sample, &self.frames).map_err(|source| WriteError::Encode {
            path: self.path.clone(),
            topic: topic.clone(),
            source,
        })?;
        let seq = self.sequences.entry(id).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: *seq,
            log_time: sample.log_time_ns,
            publish_time: sample.log_time_ns,
        };
        let result = match self.mcap.as_mut() {
            Some(m) => m.write_to_known_channel(&header, &data),
            None => Err(mcap::McapError::AttemptedWriteAfterFailure),
        };
        result.map_err(|e| self.mcap_err(e))?;
        *self.counts.entry(topic).or_insert(0) += 1;
        Ok(())
    }

    /// Writes the summary, fsyncs and renames the temporary file onto the target path.
    pub fn finish(mut self) -> Result<WriteSummary, WriteError> {
        let Some(mut mcap) = self.mcap.take() else {
            return Err(self.mcap_err(mcap::McapError::AttemptedWriteAfterFailure));
        };
        let summary = mcap.finish().map_err(|e| self.mcap_err(e))?;
        let io_err = |op, source| WriteError::Io {
            path: self.path.clone(),
            op,
            source,
        };
        let mut file = mcap
            .into_inner()
            .into_inner()
            .map_err(|e| io_err("flush", e.into_error()))?;
        canonicalize_summary(&mut file).map_err(|e| io_err("finalize the summary of", e))?;
        file.sync_all().map_err(|e| io_err("sync", e))?;
        drop(file);
        fs::rename(&self.tmp, &self.path)
            .map_err(|e| io_err("rename the temporary file onto", e))?;
        self.renamed = true;
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            // Best effort: persist the rename itself.
            let _ = File::open(dir).and_then(|d| d.sync_all());
        }
        let bytes = fs::metadata(&self.path)
            .map_err(|e| io_err("stat", e))?
            .len();
        let stats = summary.stats.unwrap_or_default();
        Ok(WriteSummary {
            path: self.path.clone(),
            messages_per_topic: std::mem::take(&mut self.counts),
            message_count: stats.message_count,
            chunk_count: stats.chunk_count,
            bytes,
        })
    }

    fn channel(&mut self, channel: Channel) -> Result<(u16, String), WriteError> {
        if let Some((id, topic)) = self.channels.get(&channel) {
            return Ok((*id, topic.clone()));
        }
        let topic = self.topic(channel).to_owned();
        let schema = topics::schema_name(channel.role);
        let text = ros2::schema_text(schema).ok_or_else(|| WriteError::NoSchema {
            path: self.path.clone(),
            schema,
        })?;
        let Some(mcap) = self.mcap.as_mut() else {
            return Err(self.mcap_err(mcap::McapError::AttemptedWriteAfterFailure));
        };
        let ids = mcap
            .add_schema(schema, topics::SCHEMA_ENCODING, text.as_bytes())
            .and_then(|sid| {
                mcap.add_channel(sid, &topic, topics::MESSAGE_ENCODING, &BTreeMap::new())
            });
        let id = ids.map_err(|e| self.mcap_err(e))?;
        self.channels.insert(channel, (id, topic.clone()));
        Ok((id, topic))
    }

    fn mcap_err(&self, source: mcap::McapError) -> WriteError {
        WriteError::Mcap {
            path: self.path.clone(),
            source,
        }
    }
}

impl Drop for RecordingWriter {
    /// Unfinished: discard the partial file (the target path is never touched).
    fn drop(&mut self) {
        if let Some(mcap) = self.mcap.take() {
            drop(mcap.into_inner());
        }
        if !self.renamed {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
/// Footer record: opcode, length, summary start, summary offset start, summary CRC.
const FOOTER_RECORD_LEN: u64 = 1 + 8 + 8 + 8 + 4;
const MAGIC_LEN: u64 = 8;

/// Sorts each group of schema and channel records in the summary section by id (the
/// groups keep their offsets and lengths) and rewrites the summary CRC.
fn canonicalize_summary(file: &mut File) -> io::Result<()> {
    let bad = |what: &str| io::Error::new(io::ErrorKind::InvalidData, what.to_owned());
    let len = file.seek(SeekFrom::End(0))?;
    let footer_pos = len
        .checked_sub(MAGIC_LEN + FOOTER_RECORD_LEN)
        .ok_or_else(|| bad("file too short for a footer"))?;
    let mut footer = [0u8; FOOTER_RECORD_LEN as usize];
    file.seek(SeekFrom::Start(footer_pos))?;
    file.read_exact(&mut footer)?;
    let le_u64 = |b: &[u8]| u64::from_le_bytes(b.try_into().unwrap_or([0; 8]));
    if footer[0] != OP_FOOTER {
        return Err(bad("no footer record"));
    }
    let summary_start = le_u64(&footer[9..17]);
    if summary_start == 0 {
        return Ok(());
    }
    if summary_start > footer_pos {
        return Err(bad("summary starts after the footer"));
    }
    let crc_end = footer_pos + FOOTER_RECORD_LEN - 4;
    let mut summary = vec![0u8; crc_end.saturating_sub(summary_start) as usize];
    file.seek(SeekFrom::Start(summary_start))?;
    file.read_exact(&mut summary)?;
    let records_end = (footer_pos - summary_start) as usize;
    sort_id_groups(&mut summary[..records_end]).ok_or_else(|| bad("malformed summary"))?;
    file.seek(SeekFrom::Start(summary_start))?;
    file.write_all(&summary[..records_end])?;
    file.seek(SeekFrom::Start(crc_end))?;
    file.write_all(&crc32(&summary).to_le_bytes())?;
    Ok(())
}

/// Sorts every run of consecutive schema or channel records by their leading `u16` id.
fn sort_id_groups(records: &mut [u8]) -> Option<()> {
    let mut spans = Vec::new();
    let mut pos = 0usize;
    while pos < records.len() {
        let op = *records.get(pos)?;
        let len = usize::try_from(u64::from_le_bytes(
            records.get(pos + 1..pos + 9)?.try_into().ok()?,
        ))
        .ok()?;
        let end = pos.checked_add(9)?.checked_add(len)?;
        let id = u16::from_le_bytes(
            records
                .get(pos + 9..pos + 11)
                .and_then(|b| b.try_into().ok())
                .unwrap_or([0; 2]),
        );
        records.get(pos..end)?;
        spans.push((op, id, pos..end));
        pos = end;
    }
    for group in spans.chunk_by(|a, b| a.0 == b.0) {
        if group[0].0 != OP_SCHEMA && group[0].0 != OP_CHANNEL {
            continue;
        }
        let mut by_id = group.to_vec();
        by_id.sort_by_key(|s| s.1);
        let bytes: Vec<u8> = by_id
            .iter()
            .flat_map(|s| records[s.2.clone()].iter().copied())
            .collect();
        let start = group[0].2.start;
        records[start..start + bytes.len()].copy_from_slice(&bytes);
    }
    Some(())
}

/// CRC-32 (IEEE 802.3, reflected, as MCAP uses).
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
        }
    }
    !crc
}

#[cfg(test)]
mod tests;
