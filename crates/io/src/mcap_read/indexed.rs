//! Summary parsing and indexed, log-time-ordered reading chunk by chunk.

use super::chunk::{Registry, chunk_error, decode_chunk, loss_reason};
use super::loss::{LostChunk, index_entries, span};
use super::sparse::{ChunkSkip, Fetch, ensure};
use super::{
    AttachmentInfo, ChannelInfo, ChunkLoc, MAGIC, MetadataInfo, RawMessage, ReadError, ReadOptions,
    read_at,
};
use mcap::records::{Record, op};
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::path::PathBuf;
use std::sync::Arc;

/// What the summary section says.
#[derive(Debug, Default, Clone)]
pub(crate) struct SummaryData {
    pub channels: BTreeMap<u16, Arc<ChannelInfo>>,
    pub schemas: BTreeMap<u16, super::SchemaInfo>,
    pub chunks: Vec<ChunkLoc>,
    pub chunk_lengths: Vec<u64>,
    /// Per chunk: bytes of its message index records, which follow the chunk.
    pub index_lengths: Vec<u64>,
    pub attachments: Vec<AttachmentInfo>,
    pub attachment_records: Vec<(u64, u64)>,
    pub metadata: Vec<MetadataInfo>,
    /// Byte offset of each metadata record of `metadata`.
    pub metadata_offsets: Vec<u64>,
    /// The statistics record's `(message_start_time, message_end_time)`, ns, when the
    /// summary has one and it counts messages.
    pub message_span_ns: Option<(u64, u64)>,
}

/// A summary section that fails its CRC: why, where, and its length in bytes.
#[derive(Debug, Clone)]
pub(crate) struct SummaryNote {
    pub text: String,
    pub offset: u64,
    pub length: u64,
}

/// Bytes of the footer record with the closing magic.
const FOOTER_LEN: u64 = 37;

/// Bytes of the DataEnd record, which ends the data section just before the summary.
const DATA_END_LEN: u64 = 13;

/// Fetches what [`super::McapReader::open_sparse`] reads at open: the magic, the footer,
/// and from DataEnd to the footer (the summary section and its offsets).
pub(crate) fn fetch_head_and_summary(
    file: &mut File,
    file_len: u64,
    fetch: &Fetch,
) -> std::io::Result<()> {
    fetch.ensure(0, file_len.min(8))?;
    if file_len < 8 + FOOTER_LEN {
        return Ok(());
    }
    let footer_at = file_len - FOOTER_LEN;
    fetch.ensure(footer_at, FOOTER_LEN)?;
    let tail = read_at(file, footer_at, FOOTER_LEN)?;
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().unwrap_or([0; 8]));
    if summary_start == 0 || summary_start >= footer_at {
        return Ok(());
    }
    let from = summary_start.saturating_sub(DATA_END_LEN).max(8);
    fetch.ensure(from, footer_at - from)
}

/// Reads the footer and summary; `Ok(None)` when the file has no usable summary. A summary
/// whose CRC does not match is not used; `note` then says so. `fetch`: a sparse copy's,
/// for the metadata records.
pub(crate) fn read_summary(
    file: &mut File,
    file_len: u64,
    note: &mut Option<SummaryNote>,
    fetch: Option<&Fetch>,
) -> std::io::Result<Option<SummaryData>> {
    if file_len < 8 + 8 + 37 {
        return Ok(None);
    }
    let tail = read_at(file, file_len - 37, 37)?;
    if &tail[29..37] != MAGIC || tail[0] != op::FOOTER {
        return Ok(None);
    }
    let Ok(Record::Footer(footer)) = super::record::parse_record(op::FOOTER, &tail[9..29]) else {
        return Ok(None);
    };
    let footer_start = file_len - 37;
    if footer.summary_start == 0 || footer.summary_start >= footer_start {
        return Ok(None);
    }
    let buf = read_at(
        file,
        footer.summary_start,
        footer_start - footer.summary_start,
    )?;
    if footer.summary_crc != 0 {
        let mut h = crc32fast::Hasher::new();
        h.update(&buf);
        h.update(&tail[..25]);
        let crc = h.finalize();
        if crc != footer.summary_crc {
            *note = Some(SummaryNote {
                text: format!(
                    "summary section at byte {} fails its CRC (stored {:08x}, computed {crc:08x}); read by a linear scan instead",
                    footer.summary_start, footer.summary_crc
                ),
                offset: footer.summary_start,
                length: footer_start - footer.summary_start,
            });
            return Ok(None);
        }
    }
    let mut reg = Registry::default();
    let mut out = SummaryData::default();
    let mut chunks = Vec::new();
    let mut meta_idx = Vec::new();
    let mut i = 0usize;
    while let Some(head) = buf.get(i..i + 9) {
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (i + 9).checked_add(l))
        else {
            return Ok(None);
        };
        let Some(body) = buf.get(i + 9..end) else {
            return Ok(None);
        };
        let Ok(rec) = super::record::parse_record(head[0], body) else {
            return Ok(None);
        };
        match &rec {
            Record::ChunkIndex(c) => chunks.push((
                ChunkLoc {
                    offset: c.chunk_start_offset,
                    start_ns: c.message_start_time,
                    end_ns: c.message_end_time,
                },
                c.chunk_length,
                c.message_index_length,
            )),
            Record::AttachmentIndex(a) => {
                out.attachments.push(AttachmentInfo {
                    name: a.name.clone(),
                    media_type: a.media_type.clone(),
                    size: a.data_size,
                    log_time_ns: a.log_time,
                    offset: a.offset,
                });
                out.attachment_records.push((a.offset, a.length));
            }
            Record::MetadataIndex(m) => meta_idx.push((m.offset, m.length, m.name.clone())),
            Record::Statistics(st) if st.message_count > 0 => {
                out.message_span_ns = Some((st.message_start_time, st.message_end_time));
            }
            _ => {
                reg.absorb(&rec);
            }
        }
        i = end;
    }
    for (offset, length, name) in meta_idx {
        let mut entries = BTreeMap::new();
        if length >= 9 && offset.saturating_add(length) <= file_len {
            ensure(fetch, offset, length)?;
            let rec = read_at(file, offset, length)?;
            if let Ok(Record::Metadata(m)) = super::record::parse_record(rec[0], &rec[9..]) {
                entries = m.metadata;
            }
        }
        out.metadata.push(MetadataInfo { name, entries });
        out.metadata_offsets.push(offset);
    }
    chunks.sort_by_key(|(c, _, _)| (c.start_ns, c.offset));
    out.chunks = chunks.iter().map(|(c, _, _)| *c).collect();
    out.chunk_lengths = chunks.iter().map(|(_, l, _)| *l).collect();
    out.index_lengths = chunks.iter().map(|(_, _, m)| *m).collect();
    out.channels = reg.channels.into_iter().collect();
    out.schemas = reg.schemas;
    if out
        .chunks
        .iter()
        .zip(&out.chunk_lengths)
        .any(|(c, l)| c.offset.saturating_add(*l) > file_len)
    {
        return Ok(None);
    }
    Ok(Some(out))
}

/// The most bytes a sparse copy fetches at once ahead of the reader
/// ([`IndexedMessages::read_ahead`]).
const READ_AHEAD: u64 = 8 << 20;

/// A sparse copy's read-ahead window, as an OS grows one for a file read in order: the
/// first fetch is the one chunk asked for; each fetch that follows on from the last one
/// doubles the window, up to [`READ_AHEAD`]; a jump (a skip) starts again at one chunk.
/// So a short stretch costs about twice its own bytes, and a long read few requests.
#[derive(Debug, Default, Clone, Copy)]
struct ReadAhead {
    /// The bytes from the last fetch's start to the next chunk's; 0 before the first.
    window: u64,
    /// One past the last chunk the last fetch covered.
    covered_to: usize,
}

/// Indexed message iterator: chunks loaded in start-time order, merged by log time.
#[derive(Debug)]
pub struct IndexedMessages {
    file: File,
    path: PathBuf,
    options: ReadOptions,
    chunks: Vec<ChunkLoc>,
    lengths: Vec<u64>,
    index_lengths: Vec<u64>,
    next_chunk: usize,
    loaded: Vec<VecDeque<RawMessage>>,
    reg: Registry,
    pub(crate) channels: BTreeMap<u16, Arc<ChannelInfo>>,
    pub(crate) warnings: Vec<String>,
    pub(crate) lost: Vec<LostChunk>,
    done: bool,
    /// A sparse copy's fetch, and the chunks to skip.
    fetch: Option<Fetch>,
    skip: ChunkSkip,
    ahead: ReadAhead,
}

impl IndexedMessages {
    pub(crate) fn new(
        file: File,
        path: PathBuf,
        s: &SummaryData,
        options: ReadOptions,
        (fetch, skip): (Option<Fetch>, ChunkSkip),
    ) -> Self {
        let channels: BTreeMap<u16, Arc<ChannelInfo>> =
            s.channels.iter().map(|(k, v)| (*k, v.clone())).collect();
        let reg = Registry {
            schemas: s.schemas.clone(),
            channels: channels.clone(),
        };
        Self {
            file,
            path,
            options,
            chunks: s.chunks.clone(),
            lengths: s.chunk_lengths.clone(),
            index_lengths: s.index_lengths.clone(),
            next_chunk: 0,
            loaded: Vec::new(),
            reg,
            channels,
            warnings: Vec::new(),
            lost: Vec::new(),
            done: false,
            fetch,
            skip,
            ahead: ReadAhead::default(),
        }
    }

    fn load_next(&mut self) -> Result<(), ReadError> {
        let i = self.next_chunk;
        self.next_chunk += 1;
        let loc = self.chunks[i];
        if self.skip.skips(loc.end_ns) {
            return Ok(());
        }
        let ahead = match self.fetch {
            Some(_) => self.read_ahead(i),
            None => 0,
        };
        let io = |source| ReadError::Io {
            file: self.path.clone(),
            source,
        };
        if let Some(f) = &self.fetch {
            f.ensure_ahead(loc.offset, self.lengths[i], ahead)
                .map_err(io)?;
        }
        let record = read_at(&mut self.file, loc.offset, self.lengths[i]).map_err(io)?;
        if record.first() != Some(&op::CHUNK) {
            let err = ReadError::Corrupt {
                file: self.path.clone(),
                offset: loc.offset,
                detail: "chunk index points at a record that is not a chunk".into(),
            };
            return self.fail_or_skip(i, err);
        }
        match decode_chunk(record.into(), &mut self.reg, &mut self.warnings) {
            Ok(msgs) => {
                if !msgs.is_empty() {
                    self.loaded.push(msgs.into());
                }
                Ok(())
            }
            Err(f) => {
                let err = chunk_error(&self.path, loc, f);
                self.fail_or_skip(i, err)
            }
        }
    }

    /// The bytes past chunk `i` to fetch with it when a sparse copy does not hold it yet:
    /// the chunks that follow it in the file and in reading order (with the message index
    /// records between them), up to the [`ReadAhead`] window. Within the last fetch's
    /// chunks, none.
    fn read_ahead(&mut self, i: usize) -> u64 {
        let last = self.ahead;
        if i < last.covered_to && last.window > 0 {
            return 0;
        }
        let limit = if i == last.covered_to && last.window > 0 {
            last.window.saturating_mul(2).min(READ_AHEAD)
        } else {
            0
        };
        let from = self.chunks[i].offset;
        let mut end = from.saturating_add(self.lengths[i]);
        let mut k = i + 1;
        while k < self.chunks.len() {
            let (at, len) = (self.chunks[k].offset, self.lengths[k]);
            let next_end = at.saturating_add(len);
            if at < end || next_end - from > limit {
                break;
            }
            end = next_end;
            k += 1;
        }
        // The window counts to the next chunk's start, so that the index records after
        // each chunk do not keep a doubled window to one chunk.
        let reach = self.chunks.get(k).map_or(end, |c| c.offset.max(end));
        self.ahead = ReadAhead {
            window: reach - from,
            covered_to: k,
        };
        end - from - self.lengths[i]
    }

    /// Strict: `err` ends the reading. Else chunk `i` is recorded as lost, its messages
    /// counted from its message index records (which follow the chunk).
    fn fail_or_skip(&mut self, i: usize, err: ReadError) -> Result<(), ReadError> {
        if self.options.strict {
            self.done = true;
            return Err(err);
        }
        let loc = self.chunks[i];
        let index_at = loc.offset.saturating_add(self.lengths[i]);
        let file_len = self.file.metadata().map_or(0, |m| m.len());
        let index = match self.index_lengths[i] {
            0 => None,
            n if index_at.saturating_add(n) > file_len => None,
            n => ensure(self.fetch.as_ref(), index_at, n)
                .and_then(|()| read_at(&mut self.file, index_at, n))
                .ok(),
        };
        let counted = index.map(|b| span(&index_entries(&b).1));
        self.lost.push(LostChunk {
            file: self.path.clone(),
            record: "chunk".into(),
            offset: loc.offset,
            length: self.lengths[i],
            start_ns: counted.filter(|c| c.0 > 0).map_or(loc.start_ns, |c| c.1),
            end_ns: counted.filter(|c| c.0 > 0).map_or(loc.end_ns, |c| c.2),
            messages: counted.map(|c| c.0),
            reason: loss_reason(&err),
        });
        Ok(())
    }
}

impl Iterator for IndexedMessages {
    type Item = Result<RawMessage, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            let min = self
                .loaded
                .iter()
                .enumerate()
                .filter_map(|(k, q)| q.front().map(|m| (m.log_time_ns, k)))
                .min();
            let need_more = self.next_chunk < self.chunks.len()
                && match min {
                    None => true,
                    Some((t, _)) => self.chunks[self.next_chunk].start_ns <= t,
                };
            if need_more {
                if let Err(e) = self.load_next() {
                    return Some(Err(e));
                }
                continue;
            }
            let (_, k) = min?;
            let m = self.loaded[k].pop_front();
            if self.loaded[k].is_empty() {
                self.loaded.swap_remove(k);
            }
            return m.map(Ok);
        }
    }
}
