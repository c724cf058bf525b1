//! Every crash the fuzz targets (`fuzz/`) found, replayed as its target fed it, with the
//! input committed under `crates/io/tests/fuzz_crashes/` (named `<target>-<hash>`). Each
//! panicked before its fix; each must now end in a value or an error.

use grapple_io::align::{FileAlignOptions, align_file};
use grapple_io::decode::ChannelDecoder;
use grapple_io::mcap_read::{ChannelInfo, LostChunk, McapReader, ReadOptions};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn crash_input(name: &str) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_crashes")
        .join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `protobuf` target, a first byte with its top bit set: the rest is the channel's
/// descriptor set. This one declares an unknown `syntax` in a file, which made
/// prost-reflect 0.16.5 index a file it had not stored (error.rs:782) and panic.
#[test]
fn a_descriptor_set_with_an_unknown_syntax_is_refused_not_a_panic() {
    let input = crash_input("protobuf-910139918a382abb");
    assert_eq!(
        input[0] & 0x80,
        0x80,
        "the descriptor-set mode of the target"
    );
    let channel = ChannelInfo {
        id: 1,
        topic: "/fuzz".into(),
        message_encoding: "protobuf".into(),
        schema_name: "foxglove.JointState".into(),
        schema_encoding: "protobuf".into(),
        schema_data: input[1..].into(),
        metadata: BTreeMap::new(),
    };
    let Err(error) = ChannelDecoder::new(&channel) else {
        panic!("a descriptor set prost-reflect cannot build is an error");
    };
    let error = error.to_string();
    assert!(error.contains("syntax"), "{error}");
    assert!(
        error.contains("foxglove.JointState"),
        "names the schema: {error}"
    );
}

/// Replays an `mcap_truncated` input as its target does: the first two bytes give the cut
/// (`u16` / 65536 of the rest); the prefix is opened both ways, strict and not, its
/// attachment asked for and its messages and aligned samples read to the first error.
/// Returns what the lenient reads lost, in both modes.
fn replay_cut(name: &str) -> Vec<LostChunk> {
    let input = crash_input(name);
    let (cut, file) = input.split_at(2);
    let keep = file.len() * usize::from(u16::from_le_bytes([cut[0], cut[1]])) / 65536;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    std::fs::write(&path, &file[..keep]).unwrap();
    let mut lost = Vec::new();
    for force_linear in [false, true] {
        for strict in [false, true] {
            let read = ReadOptions {
                strict,
                force_linear,
            };
            let Ok(reader) = McapReader::open(&path, read) else {
                continue;
            };
            // The damaged attachment is not returned as the model.
            assert!(
                !matches!(reader.attachment("model.toml"), Ok(Some(_))),
                "linear {force_linear}, strict {strict}"
            );
            if let Ok(mut messages) = reader.messages() {
                let bounded = messages.by_ref().take(10_000_000);
                if strict {
                    bounded.take_while(|m| m.is_ok()).for_each(drop);
                } else {
                    bounded.for_each(drop);
                }
                if !strict {
                    lost.extend(messages.lost().iter().cloned());
                }
            }
        }
        let options = FileAlignOptions {
            read: ReadOptions {
                strict: false,
                force_linear,
            },
            ..Default::default()
        };
        if let Ok(samples) = align_file(&path, options) {
            samples.take_while(|s| s.is_ok()).for_each(drop);
        }
    }
    lost
}

/// The prefix ends inside an attachment record whose header runs past its CRC; mcap 0.25's
/// `parse_record` sliced past the body (read.rs:160) and panicked in
/// `McapReader::attachment`.
#[test]
fn an_attachment_cut_inside_its_header_is_not_a_panic() {
    replay_cut("mcap_truncated-4b553a3060853b0c");
}

/// A chunk whose data decompresses to more than its header's `uncompressed_size`: mcap
/// 0.25's `decompress_inner` (sans_io/linear_reader.rs:864) subtracted past zero, a panic
/// where overflow checks are on (the test profile), reached from `decode_chunk` through
/// the loss bookkeeping while it looked for where to resume past a damaged header record.
/// That candidate chunk (byte 14043 of the cut) decompresses to 32135 bytes against its
/// header's 32134 and fails its CRC; grapple now decompresses chunks itself, so the probe
/// rejects it and the reader reports the damaged record and where it resumed.
#[test]
fn a_chunk_larger_than_its_header_says_is_rejected_not_a_panic() {
    let lost = replay_cut("mcap_truncated-dcbbb859bb4bd596");
    assert!(!lost.is_empty(), "the damaged header record is reported");
    for l in &lost {
        assert_eq!((l.offset, l.length), (8, 11604), "{l}");
        assert!(
            l.reason.contains("opcode 0x01")
                && l.reason
                    .contains("resumed at the next valid record, byte 11612"),
            "{l}"
        );
    }
}

/// The `(name, descriptor set)` pairs of `fuzz/protobuf_schemas.bin` (the official
/// protobuf writer's schemas; `u8` name length, name, `u32` LE data length, data).
fn protobuf_schemas() -> Vec<(String, Vec<u8>)> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/protobuf_schemas.bin");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = Vec::new();
    let mut s = &bytes[..];
    while let Some((&n, rest)) = s.split_first() {
        let (name, rest) = rest.split_at(usize::from(n));
        let (len, rest) = rest.split_at(4);
        let (data, rest) = rest.split_at(u32::from_le_bytes(len.try_into().unwrap()) as usize);
        out.push((String::from_utf8(name.to_vec()).unwrap(), data.to_vec()));
        s = rest;
    }
    out
}

/// `protobuf` target, a first byte without its top bit: it picks a schema of
/// `protobuf_schemas.bin`, the rest is the message. This one's timestamp has 32637303040 s (year 3004),
/// whose nanoseconds overflowed u64 (protobuf.rs `stamp`, a multiply overflow).
#[test]
fn a_timestamp_past_u64_nanoseconds_is_an_error_not_an_overflow() {
    let input = crash_input("protobuf-bb297a2b98578d98");
    let schemas = protobuf_schemas();
    let (name, set) = &schemas[usize::from(input[0] & 0x7f) % schemas.len()];
    let channel = ChannelInfo {
        id: 1,
        topic: "/fuzz".into(),
        message_encoding: "protobuf".into(),
        schema_name: name.clone(),
        schema_encoding: "protobuf".into(),
        schema_data: set.as_slice().into(),
        metadata: BTreeMap::new(),
    };
    let decoder = ChannelDecoder::new(&channel).expect("the official writer's schema");
    let Err(error) = decoder.decode(&input[1..]) else {
        panic!("a stamp past 2554 is an error");
    };
    let error = error.to_string();
    assert!(
        error.contains("timestamp") && error.contains("2554"),
        "{error}"
    );
}
