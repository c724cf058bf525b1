//! Damage outside chunks: the data section's CRC (the DataEnd record's
//! `data_section_crc`), checked at open. When it does not match, the walk below finds the
//! record that holds the damage: a chunk by its own CRC and its header against its records
//! (a chunk whose CRC fails is the reader's to report, as a lost chunk), an attachment by
//! its own CRC, a message index record by re-parsing it against the chunk it indexes. The
//! records with no check of their own (header, metadata, schema, channel or message
//! records outside chunks) are the suspects left when every other record checks. See
//! docs/design.md section 6.

use super::chunk::{Records, chunk_header, chunk_records};
use super::flip::{FlippedBit, single_flipped_bit};
use super::loss::{LostChunk, plausible_chunk};
use super::{MAGIC, read_at};
use mcap::records::{Record, op};
use std::borrow::Cow;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Bytes of the DataEnd record (opcode, length, `data_section_crc`).
const DATA_END_LEN: u64 = 13;

/// A chunk's messages as its message index records list them: `(channel, log time,
/// offset in the decompressed records)`, sorted.
type Entries = Vec<(u16, u64, u64)>;

/// The damaged records of the data section of a complete file (one with a footer and a
/// DataEnd whose CRC is non-zero); empty when the CRC matches, or when the damage is in a
/// chunk that fails its CRC (the reader reports that chunk when it reads it). `chunks`:
/// the summary's chunk index as `(offset, record length)`, empty without a usable one
/// (then a record whose length is damaged is left to the linear scan's resynchronisation).
pub(crate) fn damaged_records(
    file: &mut File,
    path: &Path,
    file_len: u64,
    chunks: &[(u64, u64)],
) -> std::io::Result<Vec<LostChunk>> {
    let Some((end, stored)) = data_end(file, file_len)? else {
        return Ok(Vec::new());
    };
    let computed = data_crc(file, end)?;
    if stored == 0 || computed == stored {
        return Ok(Vec::new());
    }
    let mismatch =
        format!("the data section fails its CRC (stored {stored:08x}, computed {computed:08x})");
    if (stored ^ computed).count_ones() == 1 {
        let why = format!("{mismatch}, by one bit: the stored CRC itself is damaged");
        return Ok(vec![lost(path, end, DATA_END_LEN, "DataEnd record", why)]);
    }
    let Walk {
        damaged,
        suspects: unchecked,
        checked_chunks,
        explained,
    } = walk(file, end, chunks)?;
    let out: Vec<LostChunk> = damaged
        .into_iter()
        .map(|(offset, length, record, why)| lost(path, offset, length, &record, why))
        .collect();
    if !out.is_empty() || explained {
        return Ok(out);
    }
    let placed = match single_flipped_bit(stored, computed, end) {
        Some(flip) => place(file, path, &unchecked, &checked_chunks, &mismatch, flip)?,
        None => None,
    };
    Ok(placed.unwrap_or_else(|| suspects(path, &mismatch, unchecked)))
}

/// The record holding the one flipped bit `flip` that explains the data section's CRC
/// mismatch: a record without a check of its own, or a chunk whose compressed records
/// decompress to the same records with the bit either way (a bit the decoder never
/// reads), whose messages are then intact. `None` when the bit lies anywhere else: a
/// record whose own check passed cannot hold it, so the damage is more than one bit.
fn place(
    file: &mut File,
    path: &Path,
    unchecked: &[(u64, u64, String)],
    checked_chunks: &[(u64, u64)],
    mismatch: &str,
    flip: FlippedBit,
) -> std::io::Result<Option<Vec<LostChunk>>> {
    let FlippedBit { byte, bit } = flip;
    let holds = |offset: u64, length: u64| offset <= byte && byte - offset < length;
    let found = format!("{mismatch}: one flipped bit, byte {byte} bit {bit}, explains it");
    if let Some((offset, length, record)) = unchecked.iter().find(|s| holds(s.0, s.1)) {
        let why = format!("{found}; it lies in this record, which has no check of its own");
        return Ok(Some(vec![lost(path, *offset, *length, record, why)]));
    }
    let Some(&(offset, length)) = checked_chunks.iter().find(|c| holds(c.0, c.1)) else {
        return Ok(None);
    };
    let mut record = read_at(file, offset, length)?;
    let records = |r: &[u8]| {
        chunk_records(r.get(9..).unwrap_or(&[]))
            .ok()
            .map(Cow::into_owned)
    };
    let as_read = records(&record);
    record[(byte - offset) as usize] ^= 1 << bit;
    if as_read.is_none() || as_read != records(&record) {
        return Ok(None);
    }
    let why = format!(
        "{found}; it lies in this chunk's compressed records, which decompress to the same records with the bit either way and pass their CRC: its messages were read"
    );
    Ok(Some(vec![lost(path, offset, length, "chunk", why)]))
}

/// Offset and stored CRC of the DataEnd record, found through the footer.
fn data_end(file: &mut File, file_len: u64) -> std::io::Result<Option<(u64, u32)>> {
    if file_len < 8 + DATA_END_LEN + 37 {
        return Ok(None);
    }
    let tail = read_at(file, file_len - 37, 37)?;
    if &tail[29..37] != MAGIC || tail[0] != op::FOOTER {
        return Ok(None);
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().unwrap_or([0; 8]));
    let after = if summary_start == 0 {
        file_len - 37
    } else {
        summary_start
    };
    let Some(at) = after.checked_sub(DATA_END_LEN).filter(|&a| a >= 8) else {
        return Ok(None);
    };
    let rec = read_at(file, at, DATA_END_LEN)?;
    if rec[0] != op::DATA_END || rec[1..9] != 4u64.to_le_bytes() {
        return Ok(None);
    }
    Ok(Some((
        at,
        u32::from_le_bytes(rec[9..13].try_into().unwrap_or([0; 4])),
    )))
}

/// CRC-32 of the file's first `len` bytes, read in blocks.
fn data_crc(file: &mut File, len: u64) -> std::io::Result<u32> {
    file.seek(SeekFrom::Start(0))?;
    let mut hasher = crc32fast::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut r = file.take(len);
    loop {
        let n = r.read(&mut buf)?;
        if n == 0 {
            return Ok(hasher.finalize());
        }
        hasher.update(&buf[..n]);
    }
}

/// A damaged record as the reader reports it: no message lost (its contents go unused).
fn lost(path: &Path, offset: u64, length: u64, record: &str, reason: String) -> LostChunk {
    LostChunk {
        file: path.to_path_buf(),
        record: record.to_string(),
        offset,
        length,
        start_ns: 0,
        end_ns: 0,
        messages: Some(0),
        reason,
    }
}

/// What the walk over the data section found.
#[derive(Debug, Default)]
struct Walk {
    /// `(offset, record length, record, why)` of the records that fail their own check.
    damaged: Vec<(u64, u64, String, String)>,
    /// `(offset, record length, record)` of the records with no check of their own.
    suspects: Vec<(u64, u64, String)>,
    /// `(offset, record length)` of the chunks whose records pass their CRC and agree
    /// with their header.
    checked_chunks: Vec<(u64, u64)>,
    /// A chunk failed its CRC, or (linear mode) a record length is damaged: the reader
    /// reports that damage itself.
    explained: bool,
}

/// Walks the records of the data section, `[8, end)`, checking each that can be checked.
fn walk(file: &mut File, end: u64, chunks: &[(u64, u64)]) -> std::io::Result<Walk> {
    let mut w = Walk::default();
    let mut pos = 8u64;
    let mut chunk: Option<Entries> = None;
    while pos.saturating_add(9) <= end {
        let head = read_at(file, pos, 9)?;
        let stated = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let indexed = chunks
            .iter()
            .find(|c| c.0 == pos)
            .map(|c| c.1.saturating_sub(9));
        let len = indexed.unwrap_or(stated);
        if len > end - pos - 9 {
            w.explained = true;
            if chunks.is_empty() {
                break;
            }
            // Indexed reading never walks this record: report it, go on at the next chunk.
            let next = chunks.iter().map(|c| c.0).filter(|&o| o > pos).min();
            let why = format!("its length ({stated} bytes) runs past the data section's end");
            let skipped = next.unwrap_or(end) - pos;
            w.damaged.push((pos, skipped, opcode_name(head[0]), why));
            match next {
                Some(n) => pos = n,
                None => break,
            }
            continue;
        }
        let body = read_at(file, pos + 9, len)?;
        let is_chunk = head[0] == op::CHUNK || plausible_chunk(&body).is_some();
        if is_chunk && (head[0] != op::CHUNK || stated != len) {
            // The opcode or length no check covers; the reader skips such a chunk.
            let why = format!(
                "its opcode (0x{:02x}) or length ({stated} bytes) is damaged",
                head[0]
            );
            w.damaged.push((pos, 9 + len, "chunk".into(), why));
            chunk = None;
        } else if is_chunk {
            match chunk_entries(&body) {
                Ok(entries) => {
                    w.checked_chunks.push((pos, 9 + len));
                    chunk = Some(entries);
                }
                Err(None) => {
                    w.explained = true;
                    chunk = None;
                }
                Err(Some(why)) => {
                    w.damaged.push((pos, 9 + len, "chunk header".into(), why));
                    chunk = None;
                }
            }
        } else {
            check_record(&mut w, pos, head[0], &body, chunk.as_ref());
            if head[0] != op::MESSAGE_INDEX {
                chunk = None;
            }
        }
        pos += 9 + len;
    }
    Ok(w)
}

/// Checks one record that is not a chunk; `chunk`: the entries of the chunk it follows.
fn check_record(w: &mut Walk, pos: u64, opcode: u8, body: &[u8], chunk: Option<&Entries>) {
    let length = 9 + body.len() as u64;
    let rec = match super::record::parse_record(opcode, body) {
        Ok(rec) => rec,
        Err(mcap::McapError::BadAttachmentCrc { saved, calculated }) => {
            let why = format!("it fails its CRC (stored {saved:08x}, computed {calculated:08x})");
            w.damaged.push((pos, length, opcode_name(opcode), why));
            return;
        }
        Err(e) => {
            let why = format!("it does not parse: {e}");
            w.damaged.push((pos, length, opcode_name(opcode), why));
            return;
        }
    };
    match rec {
        Record::MessageIndex(mi) => {
            let Some(entries) = chunk else { return };
            let mut listed: Vec<(u64, u64)> =
                mi.records.iter().map(|e| (e.log_time, e.offset)).collect();
            listed.sort_unstable();
            let actual: Vec<(u64, u64)> = entries
                .iter()
                .filter(|e| e.0 == mi.channel_id)
                .map(|e| (e.1, e.2))
                .collect();
            if listed != actual {
                let why = format!(
                    "its {} entries for channel {} do not match the chunk before it ({} messages on that channel)",
                    listed.len(),
                    mi.channel_id,
                    actual.len()
                );
                w.damaged
                    .push((pos, length, "message index record".into(), why));
            }
        }
        // `parse_record` checked a non-zero CRC.
        Record::Attachment { header, crc: 0, .. } => {
            w.suspects
                .push((pos, length, format!("attachment `{}`", header.name)));
        }
        Record::Attachment { .. } => {}
        rec => w.suspects.push((pos, length, describe(&rec, opcode))),
    }
}

/// A record without a check of its own, named for a reader.
fn describe(rec: &Record<'_>, opcode: u8) -> String {
    match rec {
        Record::Header(_) => "header record".into(),
        Record::Metadata(m) => format!("metadata record `{}`", m.name),
        Record::Schema { header, .. } => format!("schema record `{}`", header.name),
        Record::Channel(c) => format!("channel record `{}`", c.topic),
        _ => opcode_name(opcode),
    }
}

/// A record named by its opcode alone (when its contents cannot be read).
fn opcode_name(opcode: u8) -> String {
    match opcode {
        op::HEADER => "header record".into(),
        op::SCHEMA => "schema record".into(),
        op::CHANNEL => "channel record".into(),
        op::MESSAGE => "message record".into(),
        op::CHUNK => "chunk".into(),
        op::MESSAGE_INDEX => "message index record".into(),
        op::ATTACHMENT => "attachment record".into(),
        op::METADATA => "metadata record".into(),
        _ => format!("record 0x{opcode:02x}"),
    }
}

/// The suspects reported when every record with a check passes it: the one record without
/// a check, or each of several (which one holds the damage cannot be told).
fn suspects(path: &Path, mismatch: &str, suspects: Vec<(u64, u64, String)>) -> Vec<LostChunk> {
    let all: Vec<String> = suspects.iter().map(|s| s.0.to_string()).collect();
    let why = match suspects.len() {
        0 => format!("{mismatch}, and every record checks: the damage cannot be placed"),
        1 => format!(
            "{mismatch}; every chunk, attachment and message index checks, and this is the only record without a check of its own"
        ),
        n => format!(
            "{mismatch}; every chunk, attachment and message index checks: the damage is in one of the {n} records without a check of their own (bytes {})",
            all.join(", ")
        ),
    };
    if suspects.is_empty() {
        return vec![lost(path, 8, 0, "data section", why)];
    }
    suspects
        .into_iter()
        .map(|(offset, length, record)| lost(path, offset, length, &record, why.clone()))
        .collect()
}

/// The message entries of a chunk body, `Err(None)` when it fails its CRC or does not
/// decompress (the reader reports it), `Err(Some(why))` when its records check but a
/// header field the CRC does not cover disagrees with them.
fn chunk_entries(body: &[u8]) -> Result<Entries, Option<String>> {
    let header = chunk_header(body).ok_or(None)?;
    let (start, end, size) = (header.start, header.end, header.uncompressed_size);
    // The reader's own decompression and CRC check (`chunk.rs`).
    let plain = chunk_records(body).map_err(|_| None)?;
    let entries = record_entries(&plain).ok_or(None)?;
    let first = entries.iter().map(|e| e.1).min().unwrap_or(start);
    let last = entries.iter().map(|e| e.1).max().unwrap_or(end);
    if plain.len() as u64 != size || (first, last) != (start, end) {
        return Err(Some(format!(
            "its header (log time {start} .. {end} ns, {size} bytes) disagrees with its records (log time {first} .. {last} ns, {} bytes), which check; its messages were read",
            plain.len()
        )));
    }
    Ok(entries)
}

/// `(channel, log time, offset)` of the message records in decompressed chunk records,
/// sorted; `None` when a record's length runs past the end.
fn record_entries(plain: &[u8]) -> Option<Entries> {
    let mut out = Vec::new();
    for rec in Records::new(plain) {
        let (opcode, offset, body) = rec.ok()?;
        if opcode == op::MESSAGE {
            let channel = u16::from_le_bytes(body.get(0..2)?.try_into().ok()?);
            let log_time = u64::from_le_bytes(body.get(6..14)?.try_into().ok()?);
            out.push((channel, log_time, offset as u64));
        }
    }
    out.sort_unstable();
    Some(out)
}
