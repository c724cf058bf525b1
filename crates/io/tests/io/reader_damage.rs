//! Damage outside chunks in a committed recording (copied to a temporary folder, one bit
//! flipped): the data section's CRC (DataEnd) and the summary's CRC (footer) are checked at
//! open, the damaged record is named in `McapReader::damaged`, and a damaged metadata
//! record's entries go unused, in either reading mode.

use grapple_io::mcap_read::{McapReader, ReadOptions};
use std::path::{Path, PathBuf};

/// The committed `panda-spacecraft` recording (the smallest).
fn recording() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/panda-spacecraft.mcap")
}

/// `(offset, opcode, body length)` of each top-level record of the data section.
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut i = 8;
    while i + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        out.push((i, bytes[i], len));
        if bytes[i] == 0x0F {
            break;
        }
        i += 9 + len;
    }
    out
}

/// The first top-level record with `opcode`: `(offset, body length)`.
fn first(bytes: &[u8], opcode: u8) -> (usize, usize) {
    let r = records(bytes).into_iter().find(|r| r.1 == opcode).unwrap();
    (r.0, r.2)
}

/// The recording with bit `bit` of byte `at` flipped, written into `dir`.
fn flipped(dir: &tempfile::TempDir, at: usize, bit: u8) -> PathBuf {
    let mut bytes = std::fs::read(recording()).unwrap();
    bytes[at] ^= 1 << bit;
    let p = dir.path().join(format!("flip-{at}-{bit}.mcap"));
    std::fs::write(&p, bytes).unwrap();
    p
}

fn open(path: &Path, force_linear: bool) -> McapReader {
    McapReader::open(
        path,
        ReadOptions {
            strict: false,
            force_linear,
        },
    )
    .unwrap()
}

/// The `grapple.scenario` entries as either mode gives them (linear: after the scan).
fn scenario_entries(r: &McapReader) -> usize {
    let mut m = r.messages().unwrap();
    m.by_ref().for_each(drop);
    let from_scan = m.metadata().to_vec();
    let all = if from_scan.is_empty() {
        r.summary_metadata()
    } else {
        from_scan
    };
    all.iter()
        .find(|m| m.name == "grapple.scenario")
        .map_or(0, |m| m.entries.len())
}

#[test]
fn the_committed_recordings_have_no_damaged_record() {
    for name in ["panda-spacecraft", "paper-3dof", "paper-7dof"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../recordings/{name}.mcap"));
        for linear in [false, true] {
            let r = open(&p, linear);
            assert!(r.damaged().is_empty(), "{name}: {:?}", r.damaged());
        }
    }
    assert!(scenario_entries(&open(&recording(), false)) > 0);
}

#[test]
fn a_flipped_bit_in_the_metadata_record_is_reported_and_its_entries_unused() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, len) = first(&bytes, 0x0C);
    // A byte inside the entries (the last quarter of the body): the record still parses.
    let byte = at + 9 + len * 3 / 4;
    let p = flipped(&dir, byte, 0);
    for linear in [false, true] {
        let r = open(&p, linear);
        let d = r.damaged();
        let meta = d
            .iter()
            .find(|d| d.offset == at as u64)
            .unwrap_or_else(|| panic!("linear {linear}: {d:?}"));
        assert_eq!(meta.record, "metadata record `grapple.scenario`");
        // The CRC's syndrome places the one flipped bit: this record alone is named.
        assert_eq!(d.len(), 1, "linear {linear}: {d:?}");
        assert!(
            meta.reason
                .contains(&format!("one flipped bit, byte {byte} bit 0")),
            "{meta}"
        );
        assert_eq!(meta.messages, Some(0));
        assert!(meta.reason.contains("data section fails its CRC"), "{meta}");
        assert!(meta.to_string().contains("flip-"), "{meta}");
        assert_eq!(scenario_entries(&r), 0, "linear {linear}");
    }
    let strict = McapReader::open(
        &p,
        ReadOptions {
            strict: true,
            force_linear: false,
        },
    );
    let e = strict
        .expect_err("strict open of a damaged file")
        .to_string();
    assert!(e.contains("data section fails its CRC"), "{e}");
}

#[test]
fn a_flipped_bit_in_a_message_index_record_names_that_record_alone() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, _) = records(&bytes)
        .into_iter()
        .find(|r| r.1 == 0x07 && r.2 > 6 + 16)
        .map(|r| (r.0, r.2))
        .expect("a message index with entries");
    // The low byte of the first entry's log time.
    let p = flipped(&dir, at + 9 + 6, 3);
    let r = open(&p, false);
    assert_eq!(r.damaged().len(), 1, "{:?}", r.damaged());
    assert_eq!(r.damaged()[0].offset, at as u64);
    assert_eq!(r.damaged()[0].record, "message index record");
    assert!(scenario_entries(&r) > 0, "the metadata is intact and used");
}

#[test]
fn a_flipped_bit_in_the_attachment_names_it_by_its_crc() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, len) = first(&bytes, 0x09);
    let p = flipped(&dir, at + 9 + len / 2, 5);
    let d = open(&p, false).damaged().to_vec();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].record, "attachment record");
    assert!(d[0].reason.contains("fails its CRC"), "{}", d[0]);
}

/// A flipped bit in the attachment's name (`model.toml` no longer matches) or its data:
/// asked for by name, the damaged record is the answer (an error naming its byte), not
/// "the recording has no model.toml attachment".
#[test]
fn a_damaged_attachment_is_an_error_when_asked_for_not_absent() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, len) = first(&bytes, 0x09);
    // Body: log time (8), create time (8), name length (4), then the name's first byte.
    for byte in [at + 9 + 20, at + 9 + len / 2] {
        let p = flipped(&dir, byte, 3);
        for force_linear in [false, true] {
            let error = open(&p, force_linear)
                .attachment("model.toml")
                .expect_err("damaged, not absent")
                .to_string();
            assert!(error.contains(&format!("byte {at}")), "{error}");
            assert!(
                error.contains("damaged") || error.contains("CRC"),
                "{error}"
            );
        }
    }
    assert!(
        open(&recording(), false)
            .attachment("model.toml")
            .unwrap()
            .is_some()
    );
}

#[test]
fn a_flipped_bit_in_the_stored_crcs_names_data_end_or_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, _) = first(&bytes, 0x0F);
    let d = open(&flipped(&dir, at + 9, 2), false).damaged().to_vec();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].record, "DataEnd record");
    // The footer's summary CRC: the last 12 bytes are the CRC and the closing magic.
    let footer_crc = bytes.len() - 12;
    let r = open(&flipped(&dir, footer_crc, 0), false);
    assert_eq!(r.damaged().len(), 1, "{:?}", r.damaged());
    assert_eq!(r.damaged()[0].record, "summary section");
    assert!(r.damaged()[0].reason.contains("fails its CRC"));
}

#[test]
fn a_flipped_bit_in_a_chunk_is_left_to_the_chunk_crc() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(recording()).unwrap();
    let (at, len) = first(&bytes, 0x06);
    let r = open(&flipped(&dir, at + 9 + len / 2, 1), false);
    assert!(r.damaged().is_empty(), "{:?}", r.damaged());
    let mut m = r.messages().unwrap();
    m.by_ref().for_each(drop);
    assert_eq!(m.lost().len(), 1, "{:?}", m.lost());
    assert_eq!(m.lost()[0].offset, at as u64);
}

/// A bit of `paper-3dof`'s zstd data that the decoder never reads (byte 7833231, bit 5, in
/// the chunk at byte 7686819; found by the flip campaign): the chunk decompresses to the
/// same records, so nothing is lost and the data section's CRC is the only sign. The CRC's
/// syndrome places the bit in that chunk: the chunk is named, with no message lost, and
/// the header and the metadata (the records without a check, blamed before) are not; the
/// scenario is used.
#[test]
fn a_flip_the_decoder_never_reads_is_placed_in_its_chunk_by_the_crc() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/paper-3dof.mcap");
    let mut bytes = std::fs::read(src).unwrap();
    bytes[7_833_231] ^= 1 << 5;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("flip.mcap");
    std::fs::write(&p, &bytes).unwrap();
    for linear in [false, true] {
        let r = open(&p, linear);
        let d = r.damaged();
        assert_eq!(d.len(), 1, "linear {linear}: {d:?}");
        assert_eq!(
            (d[0].record.as_str(), d[0].offset, d[0].messages),
            ("chunk", 7_686_819, Some(0)),
            "{}",
            d[0]
        );
        assert!(d[0].reason.contains("byte 7833231 bit 5"), "{}", d[0]);
        assert!(
            scenario_entries(&r) > 0,
            "linear {linear}: the metadata is used"
        );
    }
}
