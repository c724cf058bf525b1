//! Linear scan of an MCAP file (chunks decoded by `chunk.rs`), and recovery of the complete
//! records of a truncated file.

use super::chunk::{
    MAX_CHUNK, Records, Registry, chunk_error, chunk_header, decode_chunk, decoder, loss_reason,
};
use super::loss::{LostChunk, index_entries, is_message_index, plausible_chunk, resync, span};
use super::{
    AttachmentInfo, ChannelInfo, ChunkLoc, MetadataInfo, RawMessage, ReadError, ReadOptions,
    read_up_to,
};
use bytes::Bytes;
use mcap::records::{Record, op};
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::PathBuf;
use std::sync::Arc;

/// Bytes after a damaged record searched for the next valid one.
const RESYNC_WINDOW: u64 = 256 << 20;

/// The decompressible prefix of a cut chunk's record area: the records themselves when
/// uncompressed, else every byte the `zstd` or `lz4` frame decoder yields before the data
/// runs out (whole compressed blocks). `None` for a compression grapple cannot read.
fn decompress_prefix(compression: &str, data: &[u8]) -> Option<Vec<u8>> {
    if compression.is_empty() {
        return Some(data.to_vec());
    }
    // Everything decoded before the data ran out (the error) stays in `out`.
    let mut out = Vec::new();
    if let Ok(mut reader) = decoder(compression, data)? {
        let _ = reader.read_to_end(&mut out);
    }
    out.truncate(MAX_CHUNK as usize);
    Some(out)
}

/// Parses the complete records at the start of an uncompressed chunk's record area.
fn salvage_records(
    records: &Bytes,
    reg: &mut Registry,
    warnings: &mut Vec<String>,
) -> Vec<RawMessage> {
    let mut out = Vec::new();
    for rec in Records::new(records) {
        let Ok((opcode, _, body)) = rec else { break };
        let Ok(rec) = super::record::parse_record(opcode, body) else {
            break;
        };
        reg.collect(rec, records, &mut out, warnings);
    }
    out.sort_by_key(|m| m.log_time_ns);
    out
}

/// The length a record header `opcode | len` gives, bytes.
fn record_len(head: &[u8; 9]) -> u64 {
    u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]))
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
        let buf = Bytes::from(buf);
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
                && let Some(h) = chunk_header(&buf[9.min(buf.len())..])
            {
                (first, last) = (h.start, h.end);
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
            self.read_leading_magic()?;
        }
        let mut head = self.read_record_header()?;
        let (opcode, len) = (head[0], record_len(&head));
        let avail = self.file_len.saturating_sub(self.pos + 9);
        if (len > avail || self.looks_damaged(opcode, len))
            && !self.options.strict
            && self.try_resync(self.pos, opcode, len)?
        {
            return Ok(());
        }
        self.after_damage = false;
        if len > avail {
            return self.read_cut_record(opcode, len, avail);
        }
        let rec_start = self.pos;
        // The whole record `opcode | len | body` in one buffer, which a chunk's messages
        // (or a message record's) then share.
        let mut record = vec![0u8; 9 + len as usize];
        record[..9].copy_from_slice(&head);
        self.file
            .read_exact(&mut record[9..])
            .map_err(|e| self.io(e))?;
        self.pos += 9 + len;
        self.recognise_chunk(&mut head, &record[9..], rec_start);
        record[0] = head[0];
        let opcode = head[0];
        if opcode == op::MESSAGE_INDEX && self.read_message_index(&head, &record[9..], rec_start)? {
            return Ok(());
        }
        self.counting = None;
        match opcode {
            op::CHUNK => self.read_chunk(record, rec_start),
            op::FOOTER => self.read_footer(),
            op::ATTACHMENT | op::METADATA | op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                self.read_record(opcode, Bytes::from(record).slice(9..), rec_start)
            }
            _ => Ok(()),
        }
    }

    /// Reads the 8-byte magic that opens the file.
    fn read_leading_magic(&mut self) -> Result<(), ReadError> {
        self.started = true;
        let mut magic = [0u8; 8];
        let n = read_up_to(&mut self.file, &mut magic).map_err(|e| self.io(e))?;
        if n < 8 {
            return Err(self.truncated("inside the leading magic".into()));
        }
        self.pos = 8;
        Ok(())
    }

    /// Reads a record's 9-byte header (opcode, length); the end of the file here is a
    /// truncation.
    fn read_record_header(&mut self) -> Result<[u8; 9], ReadError> {
        let mut head = [0u8; 9];
        let n = read_up_to(&mut self.file, &mut head).map_err(|e| self.io(e))?;
        if n == 0 {
            return Err(self.truncated("end of file without a footer".into()));
        }
        if n < 9 {
            return Err(self.truncated(format!("inside a record header ({n} of 9 bytes)")));
        }
        Ok(head)
    }

    /// True for a header no valid record has: an opcode outside MCAP's, a fixed-length
    /// record with another length, or an unknown opcode right after a damaged record.
    fn looks_damaged(&self, opcode: u8, len: u64) -> bool {
        let known = (0x01..=0x0F).contains(&opcode);
        let fixed = match opcode {
            op::FOOTER => Some(20),
            op::DATA_END => Some(4),
            op::SUMMARY_OFFSET => Some(17),
            _ => None,
        };
        opcode == 0
            || (0x10..0x80).contains(&opcode)
            || fixed.is_some_and(|f| f != len)
            || (self.after_damage && !known)
    }

    /// A record cut by the end of the file (`avail` of its `len` bytes there): recovers
    /// what a cut chunk still holds, then ends the scan with a truncation.
    fn read_cut_record(&mut self, opcode: u8, len: u64, avail: u64) -> Result<(), ReadError> {
        let mut partial = Vec::new();
        (&mut self.file)
            .take(avail)
            .read_to_end(&mut partial)
            .map_err(|e| self.io(e))?;
        let detail = match opcode {
            op::CHUNK => self.salvage_cut_chunk(&partial),
            _ => None,
        };
        let detail = detail
            .unwrap_or_else(|| format!("inside record 0x{opcode:02x} ({avail} of {len} bytes)"));
        self.final_error = Some(self.truncated(detail));
        Ok(())
    }

    /// Queues the complete messages at the start of the cut chunk `partial` and describes
    /// the cut; `None` when its header is cut too.
    fn salvage_cut_chunk(&mut self, partial: &[u8]) -> Option<String> {
        let header = chunk_header(partial)?;
        let (start, end, comp) = (header.start, header.end, header.compression);
        let recs = partial.get(header.records_at..).unwrap_or(&[]);
        let Some(plain) = decompress_prefix(&comp, recs) else {
            return Some(format!(
                "inside {comp} chunk at byte {} (log time {start} .. {end} ns); its messages are lost (unknown compression)",
                self.pos
            ));
        };
        let msgs = salvage_records(&plain.into(), &mut self.reg, &mut self.warnings);
        let what = if comp.is_empty() {
            "chunk"
        } else {
            comp.as_str()
        };
        let detail = format!(
            "inside {what} chunk at byte {} (log time {start} .. {end} ns); {} messages recovered from it",
            self.pos,
            msgs.len()
        );
        self.pending.extend(msgs);
        self.sync_channels();
        Some(detail)
    }

    /// A chunk whose opcode byte is damaged is read as one, with a warning (its CRC covers
    /// its records, not this byte): sets `head`'s opcode when `body` is a plausible chunk.
    fn recognise_chunk(&mut self, head: &mut [u8; 9], body: &[u8], rec_start: u64) {
        let opcode = head[0];
        if !self.options.strict && opcode != op::CHUNK && plausible_chunk(body).is_some() {
            self.warnings.push(format!(
                "{}: record at byte {rec_start} has opcode 0x{opcode:02x} but is a chunk; read as one",
                self.path.display()
            ));
            head[0] = op::CHUNK;
        }
    }

    /// A message index record: a damaged one resynchronises, one after a lost chunk adds
    /// to its count. True when the record is done with.
    fn read_message_index(
        &mut self,
        head: &[u8; 9],
        body: &[u8],
        rec_start: u64,
    ) -> Result<bool, ReadError> {
        if !self.options.strict && !is_message_index(body) {
            return self.try_resync(rec_start, op::MESSAGE_INDEX, record_len(head));
        }
        if let Some(k) = self.counting {
            self.count_lost(k, head, body);
            return Ok(true);
        }
        Ok(false)
    }

    /// Decodes the chunk record `record` (`opcode | len | body`) at `rec_start` and queues
    /// its messages; a chunk that fails is an error when strict, else a [`LostChunk`].
    fn read_chunk(&mut self, record: Vec<u8>, rec_start: u64) -> Result<(), ReadError> {
        let (start_ns, end_ns) = chunk_header(&record[9..]).map_or((0, 0), |h| (h.start, h.end));
        let loc = ChunkLoc {
            offset: rec_start,
            start_ns,
            end_ns,
        };
        let length = record.len() as u64;
        match decode_chunk(record.into(), &mut self.reg, &mut self.warnings) {
            Ok(msgs) => {
                self.last_keys = msgs.iter().map(|m| (m.channel.id, m.log_time_ns)).collect();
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
                    length,
                    start_ns,
                    end_ns,
                    messages: None,
                    reason: loss_reason(&err),
                });
            }
        }
        self.sync_channels();
        Ok(())
    }

    /// The footer: checks the closing magic after it and ends the scan.
    fn read_footer(&mut self) -> Result<(), ReadError> {
        let mut magic = [0u8; 8];
        let n = read_up_to(&mut self.file, &mut magic).map_err(|e| self.io(e))?;
        if n < 8 || &magic != super::MAGIC {
            self.final_error =
                Some(self.truncated(format!("inside the closing magic ({n} of 8 bytes)")));
        }
        self.done = true;
        Ok(())
    }

    /// An attachment, metadata, schema, channel or message record outside a chunk (`body`
    /// after its `opcode | len`; a message's data is a slice of it); one that does not
    /// parse resynchronises (or, strict, is an error).
    fn read_record(&mut self, opcode: u8, body: Bytes, rec_start: u64) -> Result<(), ReadError> {
        let rec = match super::record::parse_record(opcode, &body) {
            Ok(rec) => rec,
            Err(e) => {
                let detail = e.to_string();
                if !self.options.strict && self.try_resync(rec_start, opcode, body.len() as u64)? {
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
            Record::Attachment { header, data, .. } => self.attachments.push(AttachmentInfo {
                name: header.name,
                media_type: header.media_type,
                size: data.len() as u64,
                log_time_ns: header.log_time,
                offset: rec_start,
            }),
            Record::Metadata(m) => self.metadata.push(MetadataInfo {
                name: m.name,
                // A metadata record that failed the data-section check is not used.
                entries: if self.damaged_offsets.contains(&rec_start) {
                    BTreeMap::new()
                } else {
                    m.metadata
                },
            }),
            rec if self.reg.absorb(&rec) => self.sync_channels(),
            rec => match self.reg.message(rec, &body) {
                Some(Ok(m)) => self.pending.push_back(m),
                Some(Err(w)) => self.warnings.push(w.to_string()),
                None => {}
            },
        }
        Ok(())
    }

    fn sync_channels(&mut self) {
        if self.channels.len() != self.reg.channels.len() {
            self.channels = self.reg.channels.clone();
        }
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
