//! One record body parsed by `mcap::parse_record`, with the layout check that function
//! lacks. mcap 0.25 slices an attachment body from the end of its header to four bytes
//! before the body's end without checking that the header fits, so a damaged attachment
//! record (a name or media-type length past the body) panics there. Every record parse of
//! the reader goes through [`parse_record`] instead. See docs/design.md section 6.

use mcap::McapError;
use mcap::records::{Record, op};

/// Bytes after an attachment's header: the `data` length prefix precedes the data (counted
/// in the header here), and the CRC follows it.
const ATTACHMENT_CRC_LEN: usize = 4;

/// `mcap::parse_record(opcode, body)`, except that an attachment body too short for its
/// own header and CRC is an error (`BadAttachmentLength`) instead of a panic.
pub(crate) fn parse_record(opcode: u8, body: &[u8]) -> Result<Record<'_>, McapError> {
    if opcode == op::ATTACHMENT
        && let Some(header_len) = attachment_header_len(body)
        && header_len + ATTACHMENT_CRC_LEN > body.len()
    {
        return Err(McapError::BadAttachmentLength {
            header: header_len as u64,
            available: body.len() as u64,
        });
    }
    mcap::parse_record(opcode, body)
}

/// The length of an attachment record's header up to and including its `data` length
/// field: log time (8), create time (8), name (4 + n), media type (4 + m), data length (8).
/// `None` when the body ends inside it (then `mcap::parse_record` fails cleanly).
fn attachment_header_len(body: &[u8]) -> Option<usize> {
    let mut at = 16usize;
    for _ in 0..2 {
        let prefix = body.get(at..at.checked_add(4)?)?;
        let len = u32::from_le_bytes(prefix.try_into().ok()?) as usize;
        at = at.checked_add(4)?.checked_add(len)?;
    }
    let end = at.checked_add(8)?;
    (end <= body.len()).then_some(end)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An attachment body: times, name, media type, `data_len`, data, then a zero CRC.
    fn attachment(name: &str, data: &[u8]) -> Vec<u8> {
        let mut b = vec![0u8; 16];
        for s in [name, "text/plain"] {
            b.extend_from_slice(&(s.len() as u32).to_le_bytes());
            b.extend_from_slice(s.as_bytes());
        }
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
        b.extend_from_slice(data);
        b.extend_from_slice(&0u32.to_le_bytes());
        b
    }

    #[test]
    fn a_whole_attachment_parses_as_mcap_parses_it() {
        let body = attachment("model.toml", b"mass = 1");
        match parse_record(op::ATTACHMENT, &body) {
            Ok(Record::Attachment { header, data, .. }) => {
                assert_eq!(header.name, "model.toml");
                assert_eq!(data.as_ref(), b"mass = 1");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn an_attachment_cut_inside_its_crc_is_an_error_not_a_panic() {
        let body = attachment("model.toml", b"");
        // Header and data length intact, the CRC's bytes gone: mcap 0.25 slices
        // body[header_len..len - 4] with header_len > len - 4 and panics.
        let cut = &body[..body.len() - 3];
        assert!(matches!(
            parse_record(op::ATTACHMENT, cut),
            Err(McapError::BadAttachmentLength { .. })
        ));
    }
}
