//! Attachment lookup by name: through the summary's index, else a walk over the
//! top-level records.

use super::sparse::{Fetch, ensure};
use super::{ReadError, indexed::SummaryData, read_up_to};
use mcap::records::{Record, op};
use std::fs::File;
use std::io::{Seek, SeekFrom};
use std::path::Path;

/// Finds an attachment by name in the file `local` (errors name `path`): through the
/// summary's index, else by a linear scan. A sparse copy (`fetch`) is looked up only
/// through the index, each record fetched as it is looked at.
pub(crate) fn find_attachment(
    local: &Path,
    path: &Path,
    summary: Option<&SummaryData>,
    name: &str,
    fetch: Option<&Fetch>,
) -> Result<Option<Vec<u8>>, ReadError> {
    let io = |source| ReadError::Io {
        file: path.to_path_buf(),
        source,
    };
    let mut file = File::open(local).map_err(io)?;
    let file_len = file.metadata().map_err(io)?.len();
    let offsets: Vec<(u64, u64)> = match summary {
        Some(s) if !s.attachment_records.is_empty() => s.attachment_records.clone(),
        _ if fetch.is_some() => Vec::new(),
        _ => {
            // Walk the top-level records, skipping bodies.
            let mut v = Vec::new();
            let mut pos = 8u64;
            let mut head = [0u8; 9];
            file.seek(SeekFrom::Start(pos)).map_err(io)?;
            while read_up_to(&mut file, &mut head).map_err(io)? == 9 {
                let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
                if len > file_len.saturating_sub(pos + 9) {
                    break;
                }
                if head[0] == op::ATTACHMENT {
                    v.push((pos, 9 + len));
                }
                if head[0] == op::FOOTER || head[0] == op::DATA_END {
                    break;
                }
                pos += 9 + len;
                file.seek(SeekFrom::Start(pos)).map_err(io)?;
            }
            v
        }
    };
    // A damaged attachment record may be the one asked for (its name bytes included), so
    // when no intact record has the name, the damage is the answer, not "none".
    let mut damaged: Option<(u64, String)> = None;
    for (offset, length) in offsets {
        if length < 9 || offset.saturating_add(length) > file_len {
            continue;
        }
        ensure(fetch, offset, length).map_err(io)?;
        let buf = super::read_at(&mut file, offset, length).map_err(io)?;
        let (header, data, crc) = match super::record::parse_record(buf[0], &buf[9..]) {
            Ok(Record::Attachment { header, data, crc }) => (header, data, crc),
            Ok(_) => continue,
            Err(e) => {
                damaged.get_or_insert((offset, e.to_string()));
                continue;
            }
        };
        // The CRC covers the record body up to (not including) the CRC itself.
        let computed = crc32fast::hash(&buf[9..buf.len().saturating_sub(4).max(9)]);
        if crc != 0 && crc != computed {
            let detail = format!("CRC mismatch: stored {crc:08x}, computed {computed:08x}");
            if header.name == name {
                return Err(ReadError::Corrupt {
                    file: path.to_path_buf(),
                    offset,
                    detail: format!("attachment `{name}` fails its CRC ({detail})"),
                });
            }
            damaged.get_or_insert((offset, detail));
            continue;
        }
        if header.name == name {
            return Ok(Some(data.into_owned()));
        }
    }
    match damaged {
        Some((offset, detail)) => Err(ReadError::Corrupt {
            file: path.to_path_buf(),
            offset,
            detail: format!(
                "no intact attachment `{name}`, and the attachment record here is damaged ({detail}); it may be that one"
            ),
        }),
        None => Ok(None),
    }
}
