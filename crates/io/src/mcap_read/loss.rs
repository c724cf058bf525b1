//! What the reader skipped ([`LostChunk`]), the message index that counts a lost chunk's
//! messages, and the resynchronisation of a linear scan on the next valid record after a
//! record whose length (or opcode) is damaged.

use super::MAGIC;
use super::chunk::{Registry, decode_chunk};
use bytes::Bytes;
use mcap::records::{Record, op};
use serde::Serialize;
use std::path::PathBuf;

/// A chunk, or a damaged stretch of the data section, whose messages were skipped; or a
/// damaged record outside chunks, whose contents were not used (`messages` is then 0).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LostChunk {
    /// The recording.
    pub file: PathBuf,
    /// What was damaged: `chunk`, or the record outside chunks (`metadata record
    /// \`grapple.scenario\``, `summary section`, ...).
    pub record: String,
    /// Byte offset of the damaged record in the file.
    pub offset: u64,
    /// Bytes skipped: the chunk record, or the stretch up to the next valid record.
    pub length: u64,
    /// Log time of the first message lost, ns since the Unix epoch (0 when unknown).
    pub start_ns: u64,
    /// Log time of the last message lost, ns since the Unix epoch (0 when unknown).
    pub end_ns: u64,
    /// Messages lost, from the file's message index; `None` when it has none for them.
    pub messages: Option<u64>,
    /// Why it was skipped: CRC mismatch, decompression error, damaged record.
    pub reason: String,
}

impl std::fmt::Display for LostChunk {
    /// One line: file, record, byte offset, log-time range, messages lost ("nothing lost"
    /// for a damaged record whose messages were all read), reason.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let outcome = match self.messages {
            Some(0) => "damaged, nothing lost".to_string(),
            Some(n) => format!("skipped, {n} messages lost"),
            None => "skipped, an unknown number of messages lost".to_string(),
        };
        write!(
            f,
            "{}: {} at byte {} ({} bytes, log time {} .. {} ns) {outcome}: {}",
            self.file.display(),
            self.record,
            self.offset,
            self.length,
            self.start_ns,
            self.end_ns,
            self.reason
        )
    }
}

/// Message-index entries `(channel, log time)` of the run of message index records at the
/// start of `buf`, and the bytes that run takes; stops at the first other record.
pub(crate) fn index_entries(buf: &[u8]) -> (usize, Vec<(u16, u64)>) {
    let mut i = 0usize;
    let mut out = Vec::new();
    while let Some((len, body)) = message_index_at(buf, i) {
        if let Ok(Record::MessageIndex(mi)) = super::record::parse_record(op::MESSAGE_INDEX, body) {
            out.extend(mi.records.iter().map(|e| (mi.channel_id, e.log_time)));
        } else {
            break;
        }
        i += 9 + len;
    }
    (i, out)
}

/// True when `body` has the structure of a message index record body.
pub(crate) fn is_message_index(body: &[u8]) -> bool {
    body.get(2..6)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
        .is_some_and(|n| body.len() >= 6 && n as usize == body.len() - 6 && n.is_multiple_of(16))
}

/// The length and body of a well-formed message index record at `i` in `buf`.
fn message_index_at(buf: &[u8], i: usize) -> Option<(usize, &[u8])> {
    let head = buf.get(i..i.checked_add(9)?)?;
    if head[0] != op::MESSAGE_INDEX {
        return None;
    }
    let len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
    let body = buf.get(i + 9..(i + 9).checked_add(len)?)?;
    let n = u32::from_le_bytes(body.get(2..6)?.try_into().ok()?) as usize;
    (len >= 6 && n == len - 6 && n.is_multiple_of(16)).then_some((len, body))
}

/// The number of entries and the log-time range of `entries`.
pub(crate) fn span(entries: &[(u16, u64)]) -> (u64, u64, u64) {
    let start = entries.iter().map(|e| e.1).min().unwrap_or(0);
    let end = entries.iter().map(|e| e.1).max().unwrap_or(0);
    (entries.len() as u64, start, end)
}

/// Longest run of message index records a resynchronisation follows.
const MAX_CHAIN: usize = 4096;

/// Where a linear scan can go on inside `buf` (the file from a damaged record on, the
/// damaged record at 0): the first position `p > 0` where a chain of valid records starts,
/// that is message index records followed by a chunk whose CRC checks, a data-end record,
/// or a footer with the closing magic. Returns `p` and the entries of the chain's message
/// index records (they index the chunk that was damaged, when one was).
pub(crate) fn resync(buf: &Bytes, reg: &Registry) -> Option<(usize, Vec<(u16, u64)>)> {
    (1..buf.len()).find_map(|p| {
        if !matches!(
            buf[p],
            op::MESSAGE_INDEX | op::CHUNK | op::DATA_END | op::FOOTER
        ) {
            return None;
        }
        chain_at(buf, p, reg).map(|entries| (p, entries))
    })
}

/// The index entries of a valid chain starting at `p` (see [`resync`]), if there is one.
fn chain_at(buf: &Bytes, p: usize, reg: &Registry) -> Option<Vec<(u16, u64)>> {
    let mut q = p;
    let mut entries = Vec::new();
    for _ in 0..MAX_CHAIN {
        let head = buf.get(q..q.checked_add(9)?)?;
        let len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
        let end = q.checked_add(9)?.checked_add(len)?;
        let body = buf.get(q + 9..end)?;
        match head[0] {
            op::MESSAGE_INDEX => {
                message_index_at(buf, q)?;
                let Ok(Record::MessageIndex(mi)) =
                    super::record::parse_record(op::MESSAGE_INDEX, body)
                else {
                    return None;
                };
                entries.extend(mi.records.iter().map(|e| (mi.channel_id, e.log_time)));
                q = end;
            }
            op::CHUNK => {
                plausible_chunk(body)?;
                let mut scratch = Registry {
                    schemas: reg.schemas.clone(),
                    channels: reg.channels.clone(),
                };
                return decode_chunk(buf.slice(q..end), &mut scratch, &mut Vec::new())
                    .ok()
                    .map(|_| entries);
            }
            op::DATA_END if len == 4 => return Some(entries),
            op::FOOTER if len == 20 && buf.get(end..end + 8) == Some(&MAGIC[..]) => {
                return Some(entries);
            }
            _ => return None,
        }
    }
    None
}

/// A chunk body whose header is self-consistent: a known compression and a compressed
/// size that ends exactly at the record's end.
pub(crate) fn plausible_chunk(body: &[u8]) -> Option<()> {
    let clen = u32::from_le_bytes(body.get(28..32)?.try_into().ok()?) as usize;
    if clen > 8 {
        return None;
    }
    let comp = body.get(32..32 + clen)?;
    if !matches!(comp, b"" | b"zstd" | b"lz4") {
        return None;
    }
    let size = u64::from_le_bytes(body.get(32 + clen..40 + clen)?.try_into().ok()?);
    (size == (body.len() - 40 - clen) as u64).then_some(())
}
