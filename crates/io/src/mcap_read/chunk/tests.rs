//! The chunk decoder against chunks the official `mcap` writer made, whole and with their
//! header or records damaged.

use super::*;
use std::borrow::Cow;

/// A file of `n` messages on one channel, in one chunk compressed with `compression`.
fn official_file(compression: Option<mcap::Compression>, n: u64) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(None)
        .create(&mut buf)
        .unwrap();
    let channel = Arc::new(mcap::Channel {
        id: 0,
        topic: "/joint_states".into(),
        schema: None,
        message_encoding: "json".into(),
        metadata: BTreeMap::new(),
    });
    for i in 0..n {
        let data = format!("{{\"i\":{i}}}").into_bytes();
        w.write(&mcap::Message {
            channel: channel.clone(),
            sequence: i as u32,
            log_time: 1_000 * i,
            publish_time: 1_000 * i,
            data: Cow::Owned(data),
        })
        .unwrap();
    }
    w.finish().unwrap();
    drop(w);
    buf.into_inner()
}

/// The byte range of the file's first chunk record (`opcode | len | body`).
fn first_chunk(file: &[u8]) -> std::ops::Range<usize> {
    let (_, offset, body) = Records::new(&file[8..])
        .map(Result::unwrap)
        .find(|r| r.0 == mcap::records::op::CHUNK)
        .expect("a chunk");
    8 + offset..8 + offset + 9 + body.len()
}

fn decode(record: &[u8]) -> Result<Vec<RawMessage>, ChunkFailure> {
    decode_chunk(
        Bytes::copy_from_slice(record),
        &mut Registry::default(),
        &mut Vec::new(),
    )
}

fn log_times(messages: &[RawMessage]) -> Vec<u64> {
    messages.iter().map(|m| m.log_time_ns).collect()
}

#[test]
fn an_official_chunk_decodes_to_its_messages_in_every_compression() {
    for compression in [
        None,
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
    ] {
        let file = official_file(compression, 50);
        let messages = decode(&file[first_chunk(&file)]).ok().expect("decodes");
        assert_eq!(
            log_times(&messages),
            (0..50).map(|i| 1_000 * i).collect::<Vec<_>>()
        );
        assert_eq!(messages[7].data, &b"{\"i\":7}"[..], "{compression:?}");
        assert_eq!(messages[7].channel.topic, "/joint_states");
    }
}

/// The header's `uncompressed_size` (body bytes 16..24) is outside the CRC. Told it is
/// smaller than the records, mcap 0.25's reader overflowed a subtraction (a panic in the
/// dev profile; the fuzz input `mcap_truncated-dcbbb859bb4bd596`). The records check, so
/// they are read: nothing is lost to a wrong size field.
#[test]
fn a_chunk_whose_header_understates_its_size_is_read_in_full() {
    for compression in [
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
        None,
    ] {
        for size in [0u64, 1, 100] {
            let file = official_file(compression, 50);
            let mut record = file[first_chunk(&file)].to_vec();
            record[9 + 16..9 + 24].copy_from_slice(&size.to_le_bytes());
            let messages = decode(&record).ok().expect("the records check");
            assert_eq!(messages.len(), 50, "{compression:?}, size {size}");
        }
    }
}

/// The one-call `zstd` path gives the streaming decoder's bytes when the header's size is
/// right or too large, and gives way to it (`None`) when the size is too small.
#[test]
fn zstd_in_one_call_gives_the_streaming_decoders_bytes_or_gives_way() {
    let file = official_file(Some(mcap::Compression::Zstd), 50);
    let record = &file[first_chunk(&file)];
    let header = chunk_header(&record[9..]).unwrap();
    let data = &record[9 + header.records_at..];
    let mut streamed = Vec::new();
    decoder("zstd", data)
        .unwrap()
        .unwrap()
        .read_to_end(&mut streamed)
        .unwrap();
    let size = streamed.len() as u64;
    assert!(size > 500, "{size}");
    for hint in [size, size + 1, 2 * size] {
        let plain = zstd_in_one_call("zstd", data, hint).expect("decompresses");
        assert_eq!(plain, streamed, "size hint {hint} of {size}");
    }
    assert_eq!(zstd_in_one_call("zstd", data, size - 1), None);
    assert_eq!(zstd_in_one_call("lz4", data, size), None);
}

/// Told the records are larger than they are, the decoder reads them all and no more.
#[test]
fn a_chunk_whose_header_overstates_its_size_is_read_in_full() {
    for compression in [Some(mcap::Compression::Zstd), Some(mcap::Compression::Lz4)] {
        let file = official_file(compression, 50);
        let mut record = file[first_chunk(&file)].to_vec();
        let size = u64::from_le_bytes(record[9 + 16..9 + 24].try_into().unwrap());
        record[9 + 16..9 + 24].copy_from_slice(&(size + 4096).to_le_bytes());
        let messages = decode(&record).ok().expect("the records check");
        assert_eq!(log_times(&messages).len(), 50, "{compression:?}");
        assert_eq!(messages[49].data, &b"{\"i\":49}"[..], "{compression:?}");
    }
}

#[test]
fn a_flipped_bit_in_compressed_records_loses_the_chunk_with_a_reason() {
    let file = official_file(Some(mcap::Compression::Zstd), 50);
    let range = first_chunk(&file);
    let mut record = file[range].to_vec();
    let last = record.len() - 20;
    record[last] ^= 0x10;
    match decode(&record) {
        Ok(m) => panic!("a damaged chunk decoded to {} messages", m.len()),
        Err(ChunkFailure::Crc { saved, calculated }) => assert_ne!(saved, calculated),
        Err(ChunkFailure::Other(why)) => assert!(why.contains("zstd"), "{why}"),
    }
}

#[test]
fn a_records_length_past_the_chunk_is_an_error_naming_it() {
    let file = official_file(None, 5);
    let mut record = file[first_chunk(&file)].to_vec();
    let body = &record[9..];
    let at = chunk_header(body).unwrap().records_at;
    let too_long = (body.len() as u64).to_le_bytes();
    record[9 + at - 8..9 + at].copy_from_slice(&too_long);
    let Err(ChunkFailure::Other(why)) = decode(&record) else {
        panic!("records past the chunk decoded");
    };
    assert!(why.contains("runs past the chunk"), "{why}");
}

/// Each message's data is its own bytes, sliced from the chunk's records at its offset:
/// for an uncompressed chunk, from the record itself (no copy).
#[test]
fn a_chunks_messages_are_slices_of_its_records() {
    for compression in [
        None,
        Some(mcap::Compression::Zstd),
        Some(mcap::Compression::Lz4),
    ] {
        let file = official_file(compression, 50);
        let record = Bytes::copy_from_slice(&file[first_chunk(&file)]);
        let messages = decode_chunk(record.clone(), &mut Registry::default(), &mut Vec::new())
            .ok()
            .expect("decodes");
        assert_eq!(messages.len(), 50);
        for (i, m) in messages.iter().enumerate() {
            let want = format!("{{\"i\":{i}}}");
            assert_eq!(m.data, want.as_bytes(), "{compression:?}, message {i}");
            assert_eq!(
                inside(&record, &m.data),
                compression.is_none(),
                "{compression:?}"
            );
        }
    }
}

#[test]
fn shared_data_is_a_slice_when_it_can_be_and_a_copy_otherwise() {
    let source = Bytes::from_static(b"0123456789");
    let slice = share(&source, Cow::Borrowed(&source[3..7]));
    assert_eq!(
        (slice.as_ref(), slice.as_ptr()),
        (&b"3456"[..], source[3..].as_ptr())
    );
    assert_eq!(share(&source, Cow::Borrowed(&source[4..4])), &b""[..]);
    let elsewhere = b"3456".to_vec();
    let copy = share(&source, Cow::Borrowed(&elsewhere));
    assert_eq!(copy, &b"3456"[..]);
    assert!(!inside(&source, &copy));
    assert_eq!(share(&source, Cow::Owned(b"xy".to_vec())), &b"xy"[..]);
}
