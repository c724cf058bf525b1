//! The reader against the official `mcap` crate's: every message of files the official
//! writer made (several chunks and channels, each compression, and one without chunks),
//! read through the index and by a linear scan, equals what `mcap::MessageStream` reads,
//! bytes included. The reader's message data are slices of their chunk's records
//! (docs/design.md section 6), so a wrong offset or length shows here.

use grapple_io::mcap_read::{McapReader, ReadMode, ReadOptions};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// Topic, sequence, log time, publish time (ns) and data of one message.
type Row = (String, u32, u64, u64, Vec<u8>);

const TOPICS: [&str; 3] = ["/base", "/joints", "/wrist"];

/// Message `i`'s payload on channel `c`: `i % 41` bytes (some empty) that depend on both.
fn payload(c: usize, i: u64) -> Vec<u8> {
    (0..i % 41)
        .map(|k| (c as u64 * 101 + i * 7 + k) as u8)
        .collect()
}

/// 900 messages over three channels, in chunks of about 2 kB (`chunks`), else none.
fn official_file(path: &Path, compression: Option<mcap::Compression>, chunks: bool) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .compression(compression)
        .use_chunks(chunks)
        .chunk_size(Some(2048))
        .create(file)
        .unwrap();
    let channels: Vec<_> = (0..TOPICS.len() as u16)
        .map(|id| {
            Arc::new(mcap::Channel {
                id,
                topic: TOPICS[id as usize].into(),
                schema: None,
                message_encoding: "cdr".into(),
                metadata: BTreeMap::new(),
            })
        })
        .collect();
    for i in 0..900u64 {
        let c = (i * 7 % 3) as usize;
        w.write(&mcap::Message {
            channel: channels[c].clone(),
            sequence: i as u32,
            log_time: 1_000_000 + 1_000 * i,
            publish_time: 999_000 + 1_000 * i,
            data: Cow::Owned(payload(c, i)),
        })
        .unwrap();
    }
    w.finish().unwrap();
}

/// The messages as the official reader reads them.
fn official(path: &Path) -> Vec<Row> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let topic = m.channel.topic.clone();
            (
                topic,
                m.sequence,
                m.log_time,
                m.publish_time,
                m.data.to_vec(),
            )
        })
        .collect()
}

/// The messages as grapple's reader reads them, and the mode it took.
fn grapple(path: &Path, force_linear: bool) -> (Vec<Row>, ReadMode) {
    let options = ReadOptions {
        force_linear,
        ..Default::default()
    };
    let reader = McapReader::open(path, options).unwrap();
    let mut messages = reader.messages().unwrap();
    let rows = messages
        .by_ref()
        .map(|m| {
            let m = m.unwrap();
            let topic = m.channel.topic.clone();
            let (seq, log, publish) = (m.sequence, m.log_time_ns, m.publish_time_ns);
            (topic, seq, log, publish, m.data.to_vec())
        })
        .collect();
    assert!(messages.lost().is_empty() && messages.warnings().is_empty());
    (rows, reader.mode())
}

#[test]
fn every_message_equals_the_official_readers_bytes_included() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (None, true),
        (Some(mcap::Compression::Zstd), true),
        (Some(mcap::Compression::Lz4), true),
        (None, false),
    ];
    for (k, (compression, chunks)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("{k}.mcap"));
        official_file(&path, compression, chunks);
        let expected = official(&path);
        assert_eq!(expected.len(), 900);
        assert!(expected.iter().any(|r| r.4.is_empty()));
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
        let chunk_count = summary.chunk_indexes.len();
        assert!(
            chunk_count > 3 || (!chunks && chunk_count == 0),
            "{chunk_count}"
        );
        let (indexed, mode) = grapple(&path, false);
        let want = if chunks {
            ReadMode::Indexed
        } else {
            ReadMode::Linear
        };
        assert_eq!(mode, want, "{compression:?}, chunks {chunks}");
        assert!(
            indexed == expected,
            "{compression:?}, chunks {chunks}, indexed"
        );
        let (linear, _) = grapple(&path, true);
        assert!(
            linear == expected,
            "{compression:?}, chunks {chunks}, linear"
        );
    }
}
