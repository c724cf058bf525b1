//! The chunk layer both readers share (the linear scan, `scan.rs`, and the indexed reader,
//! `indexed.rs`) and the loss bookkeeping (`loss.rs`) uses: the schemas and channels seen
//! so far, the decoding of one chunk record with its CRC checked, its header fields, and
//! the error and loss reason of a chunk that fails. See docs/design.md section 6.

use super::{ChannelInfo, ChunkLoc, RawMessage, ReadError, SchemaInfo};
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Largest decompressed chunk accepted, bytes.
pub(crate) const MAX_CHUNK: u64 = 1 << 30;

/// Schemas and channels seen so far.
#[derive(Debug, Default, Clone)]
pub(crate) struct Registry {
    pub schemas: BTreeMap<u16, SchemaInfo>,
    pub channels: BTreeMap<u16, Arc<ChannelInfo>>,
}

impl Registry {
    /// Registers schema and channel records; returns true if the record was one of them.
    pub fn absorb(&mut self, record: &Record<'_>) -> bool {
        match record {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    SchemaInfo {
                        id: header.id,
                        name: header.name.clone(),
                        encoding: header.encoding.clone(),
                        data: Arc::from(data.as_ref()),
                    },
                );
                true
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id);
                let info = ChannelInfo {
                    id: c.id,
                    topic: c.topic.clone(),
                    message_encoding: c.message_encoding.clone(),
                    schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                    schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                    schema_data: schema
                        .map(|s| s.data.clone())
                        .unwrap_or_else(|| Arc::from(&[][..])),
                    metadata: c.metadata.clone(),
                };
                self.channels.insert(c.id, Arc::new(info));
                true
            }
            _ => false,
        }
    }

    /// Registers a schema or channel record, or adds a message record to `out` (a message on
    /// an unknown channel to `warnings`); other records are ignored.
    pub fn collect(
        &mut self,
        record: Record<'_>,
        out: &mut Vec<RawMessage>,
        warnings: &mut Vec<String>,
    ) {
        if !self.absorb(&record) {
            match self.message(record) {
                Some(Ok(m)) => out.push(m),
                Some(Err(w)) => warnings.push(w.to_string()),
                None => {}
            }
        }
    }

    /// Turns a message record into a [`RawMessage`], or a warning for an unknown channel.
    pub fn message(&self, record: Record<'_>) -> Option<Result<RawMessage, UnknownChannel>> {
        let Record::Message { header, data } = record else {
            return None;
        };
        Some(match self.channels.get(&header.channel_id) {
            Some(c) => Ok(RawMessage {
                channel: c.clone(),
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: data.into_owned(),
            }),
            None => Err(UnknownChannel {
                channel_id: header.channel_id,
                log_time_ns: header.log_time,
            }),
        })
    }
}

/// A message on a channel the file never declared (dropped, with a warning).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("message on unknown channel {channel_id} at log time {log_time_ns} ns dropped")]
pub struct UnknownChannel {
    /// The channel id the message names.
    pub channel_id: u16,
    /// Its log time, ns.
    pub log_time_ns: u64,
}

/// Why a chunk could not be decoded.
pub(crate) enum ChunkFailure {
    Crc { saved: u32, calculated: u32 },
    Other(String),
}

/// Decodes one complete chunk record (`opcode | len | body`), CRC checked before any
/// record is used; returns its messages sorted by log time.
pub(crate) fn decode_chunk(
    record: &[u8],
    reg: &mut Registry,
    warnings: &mut Vec<String>,
) -> Result<Vec<RawMessage>, ChunkFailure> {
    // A corrupt header could claim an absurd decompressed size: refuse before allocating.
    let body = record.get(9..).unwrap_or(&[]);
    let claimed = body
        .get(16..24)
        .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
    if claimed > MAX_CHUNK && claimed / 1000 > body.len() as u64 {
        return Err(ChunkFailure::Other(format!(
            "implausible decompressed size {claimed} bytes"
        )));
    }
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_CHUNK as usize);
    let mut reader = LinearReader::new_with_options(opts);
    let mut input = record;
    let mut out = Vec::new();
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(input.len());
                reader.insert(n).copy_from_slice(&input[..n]);
                reader.notify_read(n);
                input = &input[n..];
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                let rec = super::record::parse_record(opcode, data)
                    .map_err(|e| ChunkFailure::Other(e.to_string()))?;
                reg.collect(rec, &mut out, warnings);
            }
            Err(mcap::McapError::BadChunkCrc { saved, calculated }) => {
                return Err(ChunkFailure::Crc { saved, calculated });
            }
            Err(e) => return Err(ChunkFailure::Other(e.to_string())),
        }
    }
    out.sort_by_key(|m| m.log_time_ns);
    Ok(out)
}

/// Reads the chunk header fields `(start, end, compression, records offset in body)`.
pub(crate) fn chunk_header(body: &[u8]) -> Option<(u64, u64, String, usize)> {
    let u64_at = |i: usize| {
        body.get(i..i + 8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    };
    let start = u64_at(0)?;
    let end = u64_at(8)?;
    let clen = body
        .get(28..32)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))? as usize;
    let comp = String::from_utf8_lossy(body.get(32..32usize.checked_add(clen)?)?).into_owned();
    Some((start, end, comp, 32 + clen + 8))
}

/// The reason of a lost chunk: the error's text without the file and location prefix.
pub(crate) fn loss_reason(err: &ReadError) -> String {
    match err {
        ReadError::ChunkCrc {
            saved, calculated, ..
        } => format!("CRC mismatch (stored {saved:08x}, computed {calculated:08x})"),
        ReadError::Corrupt { detail, .. } => detail
            .split_once("): ")
            .map_or(detail.clone(), |(_, d)| d.to_string()),
        other => other.to_string(),
    }
}

/// The error for a chunk that failed to decode.
pub(crate) fn chunk_error(path: &Path, chunk: ChunkLoc, f: ChunkFailure) -> ReadError {
    match f {
        ChunkFailure::Crc { saved, calculated } => ReadError::ChunkCrc {
            file: path.to_path_buf(),
            chunk,
            saved,
            calculated,
        },
        ChunkFailure::Other(detail) => ReadError::Corrupt {
            file: path.to_path_buf(),
            offset: chunk.offset,
            detail: format!(
                "chunk (log time {} .. {} ns): {detail}",
                chunk.start_ns, chunk.end_ns
            ),
        },
    }
}
