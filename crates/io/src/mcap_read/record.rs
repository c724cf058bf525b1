//! The records `opcode | len | body` of a record area ([`Records`]), and one record body
//! parsed by `mcap::parse_record`, with the layout check that function lacks. mcap 0.25
//! slices an attachment body from the end of its header to four bytes before the body's
//! end without checking that the header fits, so a damaged attachment record (a name or
//! media-type length past the body) panics there. Every record parse of the reader goes
//! through [`parse_record`] instead. See docs/design.md section 6.

use mcap::McapError;
use mcap::records::{Record, op};

/// Bytes after an attachment's header: the `data` length prefix precedes the data (counted
/// in the header here), and the CRC follows it.
const ATTACHMENT_CRC_LEN: usize = 4;

/// A record whose length runs past the end of the records holding it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("record at byte {offset} of the chunk's records runs past their end ({available} bytes)")]
pub(crate) struct RecordOverrun {
    /// Where the record starts in the records, bytes.
    pub offset: usize,
    /// How many bytes the records have.
    pub available: usize,
}

/// The records `opcode | len | body` of a record area, in order, as
/// `(opcode, offset, body)`; one [`RecordOverrun`], then nothing, when a length runs past
/// the end.
pub(crate) struct Records<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Records<'a> {
    /// The records of `buf`, from its first byte.
    pub fn new(buf: &'a [u8]) -> Self {
        Records { buf, at: 0 }
    }
}

impl<'a> Iterator for Records<'a> {
    type Item = Result<(u8, usize, &'a [u8]), RecordOverrun>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.at >= self.buf.len() {
            return None;
        }
        let offset = self.at;
        let overrun = RecordOverrun {
            offset,
            available: self.buf.len(),
        };
        self.at = self.buf.len();
        let Some(head) = self.buf.get(offset..offset + 9) else {
            return Some(Err(overrun));
        };
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (offset + 9).checked_add(l))
            .filter(|&e| e <= self.buf.len())
        else {
            return Some(Err(overrun));
        };
        self.at = end;
        Some(Ok((head[0], offset, &self.buf[offset + 9..end])))
    }
}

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

    #[test]
    fn records_stop_at_the_first_overrun_and_say_where() {
        let mut buf = vec![1u8];
        buf.extend_from_slice(&2u64.to_le_bytes());
        buf.extend_from_slice(b"ab");
        buf.push(5);
        buf.extend_from_slice(&100u64.to_le_bytes());
        let all: Vec<_> = Records::new(&buf).collect();
        assert_eq!(all[0], Ok((1, 0, &b"ab"[..])));
        assert_eq!(
            all[1],
            Err(RecordOverrun {
                offset: 11,
                available: 20
            })
        );
        assert_eq!(all.len(), 2);
    }
}
