//! The chunk layer both readers share (the linear scan, `scan.rs`, and the indexed reader,
//! `indexed.rs`) and the loss bookkeeping (`loss.rs`) uses: the schemas and channels seen
//! so far, the decoding of one chunk record with its CRC checked, its header fields, and
//! the error and loss reason of a chunk that fails. See docs/design.md section 6.

pub(crate) use super::record::Records;
use super::{ChannelInfo, ChunkLoc, RawMessage, ReadError, SchemaInfo};
use bytes::Bytes;
use mcap::records::Record;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::sync::Arc;

/// Largest decompressed chunk accepted, bytes.
pub(crate) const MAX_CHUNK: u64 = 1 << 30;

/// Largest buffer presized from a chunk header's claimed size, bytes (beyond it the
/// buffer grows with the data actually decompressed).
const PRESIZE_LIMIT: u64 = 64 << 20;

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
    /// an unknown channel to `warnings`); other records are ignored. `source`: the buffer
    /// `record` was parsed from (see [`Registry::message`]).
    pub fn collect(
        &mut self,
        record: Record<'_>,
        source: &Bytes,
        out: &mut Vec<RawMessage>,
        warnings: &mut Vec<String>,
    ) {
        if !self.absorb(&record) {
            match self.message(record, source) {
                Some(Ok(m)) => out.push(m),
                Some(Err(w)) => warnings.push(w.to_string()),
                None => {}
            }
        }
    }

    /// Turns a message record into a [`RawMessage`], or a warning for an unknown channel.
    /// Its data is a slice of `source`, the buffer the record was parsed from (shared, not
    /// copied; docs/design.md section 6).
    pub fn message(
        &self,
        record: Record<'_>,
        source: &Bytes,
    ) -> Option<Result<RawMessage, UnknownChannel>> {
        let Record::Message { header, data } = record else {
            return None;
        };
        Some(match self.channels.get(&header.channel_id) {
            Some(c) => Ok(RawMessage {
                channel: c.clone(),
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: share(source, data),
            }),
            None => Err(UnknownChannel {
                channel_id: header.channel_id,
                log_time_ns: header.log_time,
            }),
        })
    }
}

/// `data` as a slice of `source` when it lies inside it (a reference count, no copy),
/// else (bytes of another buffer, or owned ones, which `mcap::parse_record` does not
/// make) a buffer of its own with the same bytes.
fn share(source: &Bytes, data: Cow<'_, [u8]>) -> Bytes {
    match data {
        Cow::Borrowed(d) if inside(source, d) => source.slice_ref(d),
        Cow::Borrowed(d) => Bytes::copy_from_slice(d),
        Cow::Owned(d) => Bytes::from(d),
    }
}

/// True when `part`'s bytes lie within `whole`'s.
fn inside(whole: &[u8], part: &[u8]) -> bool {
    let (w, p) = (whole.as_ptr() as usize, part.as_ptr() as usize);
    p >= w && p + part.len() <= w + whole.len()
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
/// record is used; returns its messages sorted by log time, their data slices of the
/// decompressed records (of `record` itself when uncompressed), which each message keeps
/// alive (docs/design.md section 6).
///
/// grapple decompresses the records itself, bounded by [`MAX_CHUNK`], rather than through
/// `mcap::sans_io::LinearReader`: mcap 0.25 subtracts the bytes its decompressor wrote
/// from the header's `uncompressed_size` unchecked, so a chunk whose data decompresses to
/// more than its header says overflows there (a panic in the dev profile). The size field
/// is not covered by the CRC, so a chunk whose records check is read whatever it says;
/// the integrity walk reports the disagreement (`integrity.rs`).
pub(crate) fn decode_chunk(
    record: Bytes,
    reg: &mut Registry,
    warnings: &mut Vec<String>,
) -> Result<Vec<RawMessage>, ChunkFailure> {
    check_record_header(&record)?;
    let body = record.slice(9.min(record.len())..);
    let plain = match chunk_records(&body)? {
        Cow::Borrowed(b) => body.slice_ref(b),
        Cow::Owned(v) => Bytes::from(v),
    };
    let mut out = Vec::with_capacity(message_records(&plain));
    for rec in Records::new(&plain) {
        let (opcode, _, rec_body) = rec.map_err(|e| ChunkFailure::Other(e.to_string()))?;
        let rec = super::record::parse_record(opcode, rec_body)
            .map_err(|e| ChunkFailure::Other(e.to_string()))?;
        reg.collect(rec, &plain, &mut out, warnings);
    }
    out.sort_by_key(|m| m.log_time_ns);
    Ok(out)
}

/// Bytes of a message record's fields before its data: channel id, sequence, log and
/// publish time (MCAP spec, Message record).
const MESSAGE_HEADER_LEN: usize = 2 + 4 + 8 + 8;

/// How many message records long enough to parse `records` holds before any overrun: the
/// chunk's messages are gathered into a vector of that capacity, not grown as they come
/// (no more than the records could fill, whatever they hold).
fn message_records(records: &[u8]) -> usize {
    Records::new(records)
        .filter_map(Result::ok)
        .filter(|(op, _, body)| {
            *op == mcap::records::op::MESSAGE && body.len() >= MESSAGE_HEADER_LEN
        })
        .count()
}

/// A chunk record's own `opcode | len` must say what it is: the opcode and length no CRC
/// covers (an indexed read takes the length from the chunk index, so a damaged length
/// would otherwise pass unseen; the integrity walk names it, and the chunk is skipped in
/// either reading mode).
fn check_record_header(record: &[u8]) -> Result<(), ChunkFailure> {
    let opcode = record.first().copied().unwrap_or(0);
    let stated = record
        .get(1..9)
        .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
    let actual = record.len().saturating_sub(9) as u64;
    if opcode == mcap::records::op::CHUNK && stated == actual {
        return Ok(());
    }
    Err(ChunkFailure::Other(format!(
        "its record header (opcode 0x{opcode:02x}, length {stated} bytes) does not match the chunk ({actual} bytes)"
    )))
}

/// The decompressed records of a chunk body, their CRC checked when the header gives one.
pub(crate) fn chunk_records(body: &[u8]) -> Result<Cow<'_, [u8]>, ChunkFailure> {
    let cut = || ChunkFailure::Other("chunk header cut short".to_string());
    let header = chunk_header(body).ok_or_else(cut)?;
    let records_len = header.records_len.ok_or_else(cut)?;
    let claimed = header.uncompressed_size;
    // A corrupt header could claim an absurd decompressed size: refuse before reading on.
    if claimed > MAX_CHUNK && claimed / 1000 > body.len() as u64 {
        return Err(ChunkFailure::Other(format!(
            "implausible decompressed size {claimed} bytes"
        )));
    }
    let at = header.records_at;
    let data = usize::try_from(records_len)
        .ok()
        .and_then(|n| body.get(at..at.checked_add(n)?))
        .ok_or_else(|| {
            ChunkFailure::Other(format!(
                "records length {records_len} runs past the chunk ({} bytes)",
                body.len()
            ))
        })?;
    let plain = decompress(&header.compression, data, claimed)?;
    let crc = header.uncompressed_crc;
    if crc != 0 {
        let calculated = crc32fast::hash(&plain);
        if calculated != crc {
            return Err(ChunkFailure::Crc {
                saved: crc,
                calculated,
            });
        }
    }
    Ok(plain)
}

/// A reader of a chunk's `zstd` or `lz4` records that stops after [`MAX_CHUNK`] + 1
/// bytes (so that more than the limit is seen, not cut silently); `None` for any other
/// compression (uncompressed records, "", need no reader).
pub(crate) fn decoder<'a>(
    compression: &str,
    data: &'a [u8],
) -> Option<std::io::Result<Box<dyn Read + 'a>>> {
    fn limited<'a>(r: impl Read + 'a) -> Box<dyn Read + 'a> {
        Box::new(r.take(MAX_CHUNK + 1))
    }
    match compression {
        "zstd" => Some(zstd::stream::read::Decoder::new(data).map(limited)),
        "lz4" => Some(lz4::Decoder::new(data).map(limited)),
        _ => None,
    }
}

/// A chunk's records decompressed (borrowed when uncompressed), at most [`MAX_CHUNK`]
/// bytes; `size_hint` (the header's `uncompressed_size`) only presizes the buffer.
fn decompress<'a>(
    compression: &str,
    data: &'a [u8],
    size_hint: u64,
) -> Result<Cow<'a, [u8]>, ChunkFailure> {
    if compression.is_empty() {
        return Ok(Cow::Borrowed(data));
    }
    if let Some(plain) = zstd_in_one_call(compression, data, size_hint) {
        return Ok(Cow::Owned(plain));
    }
    let reader = decoder(compression, data)
        .ok_or_else(|| ChunkFailure::Other(format!("unsupported compression {compression:?}")))?;
    let mut out = Vec::with_capacity(size_hint.min(PRESIZE_LIMIT) as usize);
    match reader.and_then(|mut r| r.read_to_end(&mut out)) {
        Err(e) => Err(ChunkFailure::Other(format!("{compression} data: {e}"))),
        Ok(n) if n as u64 > MAX_CHUNK => Err(ChunkFailure::Other(format!(
            "decompresses past the {MAX_CHUNK}-byte limit"
        ))),
        Ok(_) => Ok(Cow::Owned(out)),
    }
}

/// A `zstd` chunk decompressed by one call straight into a buffer of its header's
/// `uncompressed_size` (`size_hint`, at most [`PRESIZE_LIMIT`]): the streaming decoder
/// copies every byte once more, through its own buffer (docs/design.md section 12).
/// `None` for another compression, a larger size, or data that does not decompress into
/// that size (a size that lies, damaged data), which the streaming decoder then reads
/// and names.
fn zstd_in_one_call(compression: &str, data: &[u8], size_hint: u64) -> Option<Vec<u8>> {
    if compression != "zstd" || size_hint > PRESIZE_LIMIT {
        return None;
    }
    zstd::bulk::decompress(data, size_hint as usize).ok()
}

/// The fields of a chunk record's header (MCAP spec, Chunk record), as stored.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ChunkHeader {
    /// `message_start_time`, ns.
    pub start: u64,
    /// `message_end_time`, ns.
    pub end: u64,
    /// `uncompressed_size`, bytes (outside the CRC: a claim, not a fact).
    pub uncompressed_size: u64,
    /// `uncompressed_crc` (0: none).
    pub uncompressed_crc: u32,
    /// `compression` ("", "zstd" or "lz4" for grapple to read it).
    pub compression: String,
    /// Offset of the records in the body.
    pub records_at: usize,
    /// `records` length, bytes; `None` when the body is cut before it.
    pub records_len: Option<u64>,
}

/// Reads a chunk body's header fields; `None` when the body is cut inside them (the
/// records' length may still be missing, as in a cut chunk).
pub(crate) fn chunk_header(body: &[u8]) -> Option<ChunkHeader> {
    let u64_at = |i: usize| {
        body.get(i..i + 8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
    };
    let u32_at = |i: usize| {
        body.get(i..i + 4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
    };
    let clen = u32_at(28)? as usize;
    let compression = body.get(32..32usize.checked_add(clen)?)?;
    let records_at = 32 + clen + 8;
    Some(ChunkHeader {
        start: u64_at(0)?,
        end: u64_at(8)?,
        uncompressed_size: u64_at(16)?,
        uncompressed_crc: u32_at(24)?,
        compression: String::from_utf8_lossy(compression).into_owned(),
        records_at,
        records_len: u64_at(records_at - 8),
    })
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

#[cfg(test)]
mod tests;
