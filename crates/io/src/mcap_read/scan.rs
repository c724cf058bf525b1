//! Linear scan of an MCAP file, chunk decoding shared with the indexed path, and recovery
//! of the complete records of a truncated file.

use super::loss::{LostChunk, index_entries, is_message_index, plausible_chunk, resync, span};
use super::{
    AttachmentInfo, ChannelInfo, ChunkLoc, MetadataInfo, RawMessage, ReadError, ReadOptions,
    SchemaInfo, read_up_to,
};
use mcap::records::{Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest decompressed chunk accepted, bytes.
const MAX_CHUNK: u64 = 1 << 30;

/// Bytes after a damaged record searched for the next valid one.
const RESYNC_WINDOW: u64 = 256 << 20;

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
                let rec = mcap::parse_record(opcode, data)
                    .map_err(|e| ChunkFailure::Other(e.to_string()))?;
                if !reg.absorb(&rec) {
                    match reg.message(rec) {
                        Some(Ok(m)) => out.push(m),
                        Some(Err(w)) => warnings.push(w.to_string()),
                        None => {}
                    }
                }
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

/// The decompressible prefix of a cut chunk's record area: the records themselves when
/// uncompressed, else every byte the `zstd` or `lz4` frame decoder yields before the data
/// runs out (whole compressed blocks). `None` for a compression grapple cannot read.
fn decompress_prefix(compression: &str, data: &[u8]) -> Option<Vec<u8>> {
    fn drain(r: impl Read) -> Vec<u8> {
        // Everything decoded before the data ran out (the error) stays in `out`.
        let mut out = Vec::new();
        let _ = r.take(MAX_CHUNK).read_to_end(&mut out);
        out
    }
    match compression {
        "" => Some(data.to_vec()),
        "zstd" => Some(
            zstd::stream::read::Decoder::new(data)
                .map(drain)
                .unwrap_or_default(),
        ),
        "lz4" => Some(lz4::Decoder::new(data).map(drain).unwrap_or_default()),
        _ => None,
    }
}

/// Parses the complete records at the start of an uncompressed chunk's record area.
fn salvage_records(
    records: &[u8],
    reg: &mut Registry,
    warnings: &mut Vec<String>,
) -> Vec<RawMessage> {
    let mut out = Vec::new();
    let mut i = 0usize;
    while let Some(head) = records.get(i..i + 9) {
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (i + 9).checked_add(l))
        else {
            break;
        };
        let Some(body) = records.get(i + 9..end) else {
            break;
        };
        let Ok(rec) = mcap::parse_record(head[0], body) else {
            break;
        };
        if !reg.absorb(&rec) {
            match reg.message(rec) {
                Some(Ok(m)) => out.push(m),
                Some(Err(w)) => warnings.push(w.to_string()),
                None => {}
            }
        }
        i = end;
    }
    out.sort_by_key(|m| m.log_time_ns);
    out
}

/// Linear-scan message iterator (see the module docs).
#[derive(Debug)]
pub struct LinearMessages {
    file: BufReader<File>,
    path: PathBuf,
    file_len: u64,
    options: ReadOptions,
    pos: u64,
    started: bool,
    done: bool,
    pending: VecDeque<RawMessage>,
    final_error: Option<ReadError>,
    pub(crate) channels: BTreeMap<u16, Arc<ChannelInfo>>,
    reg: Registry,
    pub(crate) warnings: Vec<String>,
    pub(crate) attachments: Vec<AttachmentInfo>,
    pub(crate) metadata: Vec<MetadataInfo>,
    pub(crate) stopped_at: Option<u64>,
    pub(crate) lost: Vec<LostChunk>,
    /// The lost chunk whose message index records are being counted.
    counting: Option<usize>,
    /// `(channel, log time)` of the messages of the last chunk decoded, sorted.
    last_keys: Vec<(u16, u64)>,
    /// The previous record was damaged: the next header must look valid.
    after_damage: bool,
    /// Byte offsets of the records found damaged at open, whose contents go unused.
    pub(crate) damaged_offsets: Vec<u64>,
}

impl LinearMessages {
    pub(crate) fn new(file: File, path: PathBuf, file_len: u64, options: ReadOptions) -> Self {
        Self {
            file: BufReader::with_capacity(1 << 16, file),
            path,
            file_len,
            options,
            pos: 0,
            started: false,
            done: false,
            pending: VecDeque::new(),
            final_error: None,
            channels: BTreeMap::new(),
            reg: Registry::default(),
            warnings: Vec::new(),
            attachments: Vec::new(),
            metadata: Vec::new(),
            stopped_at: None,
            lost: Vec::new(),
            counting: None,
            last_keys: Vec::new(),
            after_damage: false,
            damaged_offsets: Vec::new(),
        }
    }

    /// After a damaged record at `start` (opcode and length as read): looks for the next
    /// valid record within [`RESYNC_WINDOW`] bytes; when one is found, records what was
    /// skipped and moves there (true). Otherwise leaves the file just after the header.
    fn try_resync(&mut self, start: u64, opcode: u8, len: u64) -> Result<bool, ReadError> {
        let want = self.file_len.saturating_sub(start).min(RESYNC_WINDOW);
        let mut buf = Vec::new();
        self.file
            .seek(SeekFrom::Start(start))
            .map_err(|e| self.io(e))?;
        (&mut self.file)
            .take(want)
            .read_to_end(&mut buf)
            .map_err(|e| self.io(e))?;
        let Some((p, entries)) = resync(&buf, &self.reg) else {
            self.file
                .seek(SeekFrom::Start(start + 9))
                .map_err(|e| self.io(e))?;
            return Ok(false);
        };
        let resumed = start + p as u64;
        let had_index = !entries.is_empty();
        let fresh: Vec<(u16, u64)> = entries
            .into_iter()
            .filter(|k| self.last_keys.binary_search(k).is_err())
            .collect();
        if (had_index && fresh.is_empty()) || (!had_index && opcode == op::MESSAGE_INDEX) {
            self.warnings.push(format!(
                "{}: damaged message index record at byte {start} skipped up to byte {resumed}; no messages lost (its chunk was read)",
                self.path.display()
            ));
        } else {
            let (n, mut first, mut last) = span(&fresh);
            if fresh.is_empty()
                && opcode == op::CHUNK
                && let Some((s, e, _, _)) = chunk_header(&buf[9.min(buf.len())..])
            {
                (first, last) = (s, e);
            }
            self.lost.push(LostChunk {
                file: self.path.clone(),
                record: "chunk".into(),
                offset: start,
                length: p as u64,
                start_ns: first,
                end_ns: last,
                messages: had_index.then_some(n),
                reason: format!(
                    "damaged record (opcode 0x{opcode:02x}, length {len}); reading resumed at the next valid record, byte {resumed}"
                ),
            });
        }
        self.file
            .seek(SeekFrom::Start(resumed))
            .map_err(|e| self.io(e))?;
        self.pos = resumed;
        self.counting = None;
        self.after_damage = false;
        Ok(true)
    }

    /// Adds the message index record `body` to the count of the lost chunk it follows.
    fn count_lost(&mut self, k: usize, head: &[u8; 9], body: &[u8]) {
        let mut rec = Vec::with_capacity(9 + body.len());
        rec.extend_from_slice(head);
        rec.extend_from_slice(body);
        let (_, entries) = index_entries(&rec);
        let (n, first, last) = span(&entries);
        if let Some(l) = self.lost.get_mut(k)
            && n > 0
        {
            let had = l.messages.unwrap_or(0);
            if had == 0 {
                (l.start_ns, l.end_ns) = (first, last);
            } else {
                l.start_ns = l.start_ns.min(first);
                l.end_ns = l.end_ns.max(last);
            }
            l.messages = Some(had + n);
        }
    }

    fn truncated(&mut self, detail: String) -> ReadError {
        self.done = true;
        self.stopped_at = Some(self.pos);
        ReadError::Truncated {
            file: self.path.clone(),
            offset: self.pos,
            file_len: self.file_len,
            detail,
        }
    }

    fn io(&mut self, source: std::io::Error) -> ReadError {
        self.done = true;
        ReadError::Io {
            file: self.path.clone(),
            source,
        }
    }

    /// Reads the next top-level record; fills `pending` or sets `final_error`/`done`.
    fn step(&mut self) -> Result<(), ReadError> {
        if !self.started {
            self.started = true;
            let mut magic = [0u8; 8];
            let n = read_up_to(&mut self.file, &mut magic).map_err(|e| self.io(e))?;
            if n < 8 {
                return Err(self.truncated("inside the leading magic".into()));
            }
            self.pos = 8;
        }
        let mut head = [0u8; 9];
        let n = read_up_to(&mut self.file, &mut head).map_err(|e| self.io(e))?;
        if n == 0 {
            return Err(self.truncated("end of file without a footer".into()));
        }
        if n < 9 {
            return Err(self.truncated(format!("inside a record header ({n} of 9 bytes)")));
        }
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let avail = self.file_len.saturating_sub(self.pos + 9);
        let known = (0x01..=0x0F).contains(&opcode);
        // Records of a fixed length with another length are damaged.
        let fixed = match opcode {
            op::FOOTER => Some(20),
            op::DATA_END => Some(4),
            op::SUMMARY_OFFSET => Some(17),
            _ => None,
        };
        let suspicious = opcode == 0
            || (0x10..0x80).contains(&opcode)
            || fixed.is_some_and(|f| f != len)
            || (self.after_damage && !known);
        if (len > avail || suspicious)
            && !self.options.strict
            && self.try_resync(self.pos, opcode, len)?
        {
            return Ok(());
        }
        self.after_damage = false;
        if len > avail {
            let mut partial = Vec::new();
            (&mut self.file)
                .take(avail)
                .read_to_end(&mut partial)
                .map_err(|e| self.io(e))?;
            let mut detail = format!("inside record 0x{opcode:02x} ({avail} of {len} bytes)");
            if opcode == op::CHUNK
                && let Some((start, end, comp, rec_off)) = chunk_header(&partial)
            {
                {
                    let recs = partial.get(rec_off..).unwrap_or(&[]);
                    match decompress_prefix(&comp, recs) {
                        Some(plain) => {
                            let msgs = salvage_records(&plain, &mut self.reg, &mut self.warnings);
                            let what = if comp.is_empty() {
                                "chunk"
                            } else {
                                comp.as_str()
                            };
                            detail = format!(
                                "inside {what} chunk at byte {} (log time {start} .. {end} ns); {} messages recovered from it",
                                self.pos,
                                msgs.len()
                            );
                            self.pending.extend(msgs);
                            self.sync_channels();
                        }
                        None => {
                            detail = format!(
                                "inside {comp} chunk at byte {} (log time {start} .. {end} ns); its messages are lost (unknown compression)",
                                self.pos
                            );
                        }
                    }
                }
            }
            self.final_error = Some(self.truncated(detail));
            return Ok(());
        }
        let rec_start = self.pos;
        let mut body = vec![0u8; len as usize];
        self.file.read_exact(&mut body).map_err(|e| self.io(e))?;
        self.pos += 9 + len;
        let mut opcode = opcode;
        if !self.options.strict && opcode != op::CHUNK && plausible_chunk(&body).is_some() {
            // A chunk whose opcode byte is damaged (its CRC covers its records, not this).
            self.warnings.push(format!(
                "{}: record at byte {rec_start} has opcode 0x{opcode:02x} but is a chunk; read as one",
                self.path.display()
            ));
            opcode = op::CHUNK;
            head[0] = op::CHUNK;
        }
        if opcode == op::MESSAGE_INDEX && !self.options.strict && !is_message_index(&body) {
            if self.try_resync(rec_start, opcode, len)? {
                return Ok(());
            }
        } else if opcode == op::MESSAGE_INDEX
            && let Some(k) = self.counting
        {
            self.count_lost(k, &head, &body);
            return Ok(());
        }
        self.counting = None;
        match opcode {
            op::CHUNK => {
                let loc = match chunk_header(&body) {
                    Some((s, e, _, _)) => ChunkLoc {
                        offset: rec_start,
                        start_ns: s,
                        end_ns: e,
                    },
                    None => ChunkLoc {
                        offset: rec_start,
                        start_ns: 0,
                        end_ns: 0,
                    },
                };
                let mut record = Vec::with_capacity(9 + body.len());
                record.extend_from_slice(&head);
                record.extend_from_slice(&body);
                drop(body);
                match decode_chunk(&record, &mut self.reg, &mut self.warnings) {
                    Ok(msgs) => {
                        self.last_keys =
                            msgs.iter().map(|m| (m.channel.id, m.log_time_ns)).collect();
                        self.last_keys.sort_unstable();
                        self.pending.extend(msgs);
                    }
                    Err(f) => {
                        let err = chunk_error(&self.path, loc, f);
                        if self.options.strict {
                            self.done = true;
                            return Err(err);
                        }
                        self.counting = Some(self.lost.len());
                        self.after_damage = true;
                        self.lost.push(LostChunk {
                            file: self.path.clone(),
                            record: "chunk".into(),
                            offset: rec_start,
                            length: 9 + len,
                            start_ns: loc.start_ns,
                            end_ns: loc.end_ns,
                            messages: None,
                            reason: loss_reason(&err),
                        });
                    }
                }
                self.sync_channels();
            }
            op::FOOTER => {
                let mut magic = [0u8; 8];
                let n = read_up_to(&mut self.file, &mut magic).map_err(|e| self.io(e))?;
                if n < 8 || &magic != super::MAGIC {
                    self.final_error =
                        Some(self.truncated(format!("inside the closing magic ({n} of 8 bytes)")));
                }
                self.done = true;
            }
            op::ATTACHMENT | op::METADATA | op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                let rec = match mcap::parse_record(opcode, &body) {
                    Ok(rec) => rec,
                    Err(e) => {
                        let detail = e.to_string();
                        if !self.options.strict && self.try_resync(rec_start, opcode, len)? {
                            return Ok(());
                        }
                        self.done = true;
                        return Err(ReadError::Corrupt {
                            file: self.path.clone(),
                            offset: rec_start,
                            detail,
                        });
                    }
                };
                match rec {
                    Record::Attachment { header, data, .. } => {
                        self.attachments.push(AttachmentInfo {
                            name: header.name,
                            media_type: header.media_type,
                            size: data.len() as u64,
                            log_time_ns: header.log_time,
                            offset: rec_start,
                        })
                    }
                    Record::Metadata(m) => self.metadata.push(MetadataInfo {
                        name: m.name,
                        entries: if self.damaged_offsets.contains(&rec_start) {
                            BTreeMap::new()
                        } else {
                            m.metadata
                        },
                    }),
                    rec if self.reg.absorb(&rec) => self.sync_channels(),
                    rec => match self.reg.message(rec) {
                        Some(Ok(m)) => self.pending.push_back(m),
                        Some(Err(w)) => self.warnings.push(w.to_string()),
                        None => {}
                    },
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn sync_channels(&mut self) {
        if self.channels.len() != self.reg.channels.len() {
            self.channels = self.reg.channels.clone();
        }
    }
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

impl Iterator for LinearMessages {
    type Item = Result<RawMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(m) = self.pending.pop_front() {
                return Some(Ok(m));
            }
            if let Some(e) = self.final_error.take() {
                return Some(Err(e));
            }
            if self.done {
                return None;
            }
            if let Err(e) = self.step() {
                return Some(Err(e));
            }
        }
    }
}
