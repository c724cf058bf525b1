//! Reader robustness: truncation at many offsets, chunk CRC errors, lenient mode.

use grapple_io::mcap_read::{McapReader, ReadError, ReadMode, ReadOptions};
use std::collections::BTreeMap;
use std::path::Path;

/// Writes `n` messages on two channels, uncompressed (`compression = None`) or zstd chunks
/// of about 4 KiB; returns the file bytes.
fn write_recording(path: &Path, n: u32, compression: Option<mcap::Compression>) -> Vec<u8> {
    write_chunked(path, n, compression, 4096)
}

/// The payload of message `i` (what [`write_chunked`] writes).
fn payload(i: u32) -> Vec<u8> {
    (0..(40 + i % 23)).map(|k| (k * 7 + i) as u8).collect()
}

/// As [`write_recording`], with chunks of about `chunk` bytes before compression.
fn write_chunked(
    path: &Path,
    n: u32,
    compression: Option<mcap::Compression>,
    chunk: u64,
) -> Vec<u8> {
    let file = std::fs::File::create(path).expect("create");
    let opts = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(chunk));
    let mut w = opts.create(std::io::BufWriter::new(file)).expect("writer");
    let schema = w
        .add_schema("geometry_msgs/msg/WrenchStamped", "ros2msg", b"")
        .expect("schema");
    let a = w
        .add_channel(schema, "/wrist/wrench", "cdr", &BTreeMap::new())
        .expect("channel");
    let b = w
        .add_channel(schema, "/object/contact_wrench", "cdr", &BTreeMap::new())
        .expect("channel");
    for i in 0..n {
        let data = payload(i);
        let header = mcap::records::MessageHeader {
            channel_id: if i % 3 == 0 { b } else { a },
            sequence: i,
            log_time: 1_000_000_000 + u64::from(i) * 1_000_000,
            publish_time: 1_000_000_000 + u64::from(i) * 1_000_000,
        };
        w.write_to_known_channel(&header, &data).expect("write");
    }
    w.finish().expect("finish");
    drop(w);
    std::fs::read(path).expect("read back")
}

/// For each message, the file offset where its record ends, assuming uncompressed chunks;
/// plus, for each chunk, (record end, message count).
fn record_ends(bytes: &[u8]) -> (Vec<u64>, Vec<(u64, usize)>) {
    let summary = mcap::Summary::read(bytes)
        .expect("summary")
        .expect("has summary");
    let mut ends = Vec::new();
    let mut chunks = Vec::new();
    for ci in &summary.chunk_indexes {
        let idx = summary
            .read_message_indexes(bytes, ci)
            .expect("message index");
        let comp_len = {
            let body = &bytes[ci.chunk_start_offset as usize + 9..];
            u32::from_le_bytes(body[28..32].try_into().expect("4 bytes")) as u64
        };
        let data_start = ci.chunk_start_offset + 9 + 32 + comp_len + 8;
        let mut count = 0;
        for entries in idx.values() {
            for e in entries {
                let len_at = (data_start + e.offset + 1) as usize;
                let len =
                    u64::from_le_bytes(bytes[len_at..len_at + 8].try_into().expect("8 bytes"));
                ends.push(data_start + e.offset + 9 + len);
                count += 1;
            }
        }
        chunks.push((ci.chunk_start_offset + ci.chunk_length, count));
    }
    ends.sort_unstable();
    (ends, chunks)
}

/// Reads a cut file and checks that what came back is a prefix of what was written: the
/// sequence numbers `0..n` in order, each with its exact payload. Returns `n` and the error.
fn read_prefix(path: &Path) -> (usize, Option<ReadError>) {
    let reader = McapReader::open(path, ReadOptions::default()).expect("open");
    let mut n = 0u32;
    for m in reader.messages().expect("messages") {
        match m {
            Ok(m) => {
                assert_eq!(
                    m.sequence,
                    n,
                    "{}: message {n} out of place",
                    path.display()
                );
                assert_eq!(
                    m.data,
                    payload(n),
                    "{}: message {n} corrupted",
                    path.display()
                );
                n += 1;
            }
            Err(e) => return (n as usize, Some(e)),
        }
    }
    (n as usize, None)
}

fn read_all(path: &Path, options: ReadOptions) -> (usize, Option<ReadError>, Vec<String>) {
    let reader = match McapReader::open(path, options) {
        Ok(r) => r,
        Err(e) => return (0, Some(e), Vec::new()),
    };
    let mut msgs = match reader.messages() {
        Ok(m) => m,
        Err(e) => return (0, Some(e), Vec::new()),
    };
    let mut n = 0;
    let mut err = None;
    for m in msgs.by_ref() {
        match m {
            Ok(_) => n += 1,
            Err(e) => {
                err = Some(e);
                break;
            }
        }
    }
    let mut notes = msgs.warnings().to_vec();
    notes.extend(msgs.lost().iter().map(|l| l.to_string()));
    (n, err, notes)
}

/// The chunks the reader skipped in a full read of `path` with `options`.
fn lost_of(path: &Path, options: ReadOptions) -> Vec<grapple_io::mcap_read::LostChunk> {
    let reader = McapReader::open(path, options).expect("open");
    let mut msgs = reader.messages().expect("iter");
    for _ in msgs.by_ref() {}
    msgs.lost().to_vec()
}

fn cut_offsets(bytes: &[u8], chunk_starts: &[u64]) -> Vec<usize> {
    let len = bytes.len();
    let mut cuts: Vec<usize> = (0..=20).collect(); // magic and header record
    for &c in chunk_starts.iter().take(4) {
        for d in [0usize, 1, 5, 9, 20, 40, 48, 49, 50, 60, 100] {
            cuts.push(c as usize + d);
        }
    }
    let mut x: u64 = 12345;
    for _ in 0..40 {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        cuts.push((x >> 33) as usize % len);
    }
    cuts.extend([len - 1, len - 8, len - 9, len - 30, len - 37, len - 38, len]);
    cuts.sort_unstable();
    cuts.dedup();
    cuts.retain(|c| *c <= len);
    cuts
}

#[test]
fn truncated_uncompressed_recovers_every_complete_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let full = dir.path().join("full.mcap");
    let bytes = write_recording(&full, 600, None);
    let (ends, chunks) = record_ends(&bytes);
    assert_eq!(ends.len(), 600);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("summary");
    let starts: Vec<u64> = summary
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset)
        .collect();
    assert!(
        chunks.len() > 5,
        "want several chunks, got {}",
        chunks.len()
    );
    let cuts = cut_offsets(&bytes, &starts);
    assert!(cuts.len() >= 50, "{} cuts", cuts.len());
    let cut_path = dir.path().join("cut.mcap");
    for &cut in &cuts {
        std::fs::write(&cut_path, &bytes[..cut]).expect("write cut");
        let (n, err, _) = read_all(&cut_path, ReadOptions::default());
        let expected = ends.iter().filter(|e| **e <= cut as u64).count();
        if cut == bytes.len() {
            assert_eq!(n, 600);
            assert!(err.is_none(), "full file: {err:?}");
            continue;
        }
        assert_eq!(
            n, expected,
            "cut at {cut}: recovered {n}, expected {expected} ({err:?})"
        );
        let err = err.unwrap_or_else(|| panic!("cut at {cut}: no truncation reported"));
        match &err {
            ReadError::Truncated { offset, .. } => {
                assert!(*offset <= cut as u64, "cut at {cut}: stopped at {offset}");
                assert!(err.to_string().contains("truncated"), "{err}");
                assert!(err.to_string().contains("cut.mcap"), "{err}");
            }
            other => panic!("cut at {cut}: expected truncation, got {other}"),
        }
    }
}

#[test]
fn truncated_zstd_recovers_complete_chunks_and_whole_blocks() {
    let dir = tempfile::tempdir().expect("tempdir");
    let full = dir.path().join("full.mcap");
    let bytes = write_recording(&full, 600, Some(mcap::Compression::Zstd));
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("summary");
    let chunks: Vec<(u64, u64, usize)> = summary
        .chunk_indexes
        .iter()
        .map(|ci| {
            let n = summary
                .read_message_indexes(&bytes, ci)
                .expect("idx")
                .values()
                .map(Vec::len)
                .sum();
            (
                ci.chunk_start_offset,
                ci.chunk_start_offset + ci.chunk_length,
                n,
            )
        })
        .collect();
    let starts: Vec<u64> = chunks.iter().map(|c| c.0).collect();
    let cut_path = dir.path().join("cut.mcap");
    for cut in cut_offsets(&bytes, &starts) {
        if cut == bytes.len() {
            continue;
        }
        std::fs::write(&cut_path, &bytes[..cut]).expect("write cut");
        let (n, err) = read_prefix(&cut_path);
        let complete: usize = chunks
            .iter()
            .filter(|c| c.1 <= cut as u64)
            .map(|c| c.2)
            .sum();
        // The chunk the cut falls in gives up what its whole zstd blocks hold (4 KiB chunks
        // are one block, so usually nothing, all of it when only the frame's end is cut).
        let in_cut = chunks
            .iter()
            .find(|c| c.0 < cut as u64 && (cut as u64) < c.1)
            .map_or(0, |c| c.2);
        assert!(
            (complete..=complete + in_cut).contains(&n),
            "cut at {cut}: {n} recovered, complete chunks hold {complete}"
        );
        assert!(
            err.as_ref().is_some_and(ReadError::is_truncation),
            "cut at {cut}: {err:?}"
        );
    }
}

#[test]
fn flipped_byte_skips_the_chunk_and_strict_stops_there() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("ok.mcap");
    for compression in [None, Some(mcap::Compression::Zstd)] {
        let mut bytes = write_recording(&path, 600, compression);
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("summary");
        let ci = summary.chunk_indexes[2].clone();
        let skipped: usize = summary
            .read_message_indexes(&bytes, &ci)
            .expect("idx")
            .values()
            .map(Vec::len)
            .sum();
        // Flip a byte in the middle of the compressed records (past the chunk header).
        let at = (ci.chunk_start_offset + ci.chunk_length - (ci.chunk_length - 60) / 2) as usize;
        bytes[at] ^= 0x5a;
        let bad = dir.path().join("bad.mcap");
        std::fs::write(&bad, &bytes).expect("write");
        for force_linear in [false, true] {
            let opts = ReadOptions {
                strict: true,
                force_linear,
            };
            let reader = McapReader::open(&bad, opts).expect("open");
            assert_eq!(
                reader.mode(),
                if force_linear {
                    ReadMode::Linear
                } else {
                    ReadMode::Indexed
                }
            );
            let (_, err, _) = read_all(&bad, opts);
            let err = err.expect("an error");
            let text = err.to_string();
            if compression.is_none() {
                assert!(matches!(err, ReadError::ChunkCrc { .. }), "{text}");
                assert!(text.contains("CRC"), "{text}");
            }
            assert!(
                text.contains(&format!("byte {}", ci.chunk_start_offset)),
                "{text}"
            );
            assert!(text.contains(&ci.message_start_time.to_string()), "{text}");
            let skip = ReadOptions {
                strict: false,
                force_linear,
            };
            let (n, err, warnings) = read_all(&bad, skip);
            assert!(err.is_none(), "{err:?}");
            assert_eq!(n, 600 - skipped);
            assert!(
                warnings.iter().any(|w| w.contains("skipped")),
                "{warnings:?}"
            );
            // The loss names the chunk, its log-time range and the messages lost (from
            // the message index), in both modes.
            let lost = lost_of(&bad, skip);
            assert_eq!(lost.len(), 1, "{lost:?}");
            assert_eq!(lost[0].offset, ci.chunk_start_offset);
            assert_eq!(lost[0].messages, Some(skipped as u64));
            assert_eq!(lost[0].start_ns, ci.message_start_time);
            assert_eq!(lost[0].end_ns, ci.message_end_time);
            assert_eq!(lost[0].file, bad);
        }
    }
}

#[test]
fn not_mcap_and_indexed_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, b"hello world, not an mcap").expect("write");
    assert!(matches!(
        McapReader::open(&p, ReadOptions::default()),
        Err(ReadError::NotMcap { .. })
    ));
    let _ = write_recording(&p, 300, Some(mcap::Compression::Lz4));
    let r = McapReader::open(&p, ReadOptions::default()).expect("open");
    assert_eq!(r.mode(), ReadMode::Indexed);
    let times: Vec<u64> = r
        .messages()
        .expect("iter")
        .map(|m| m.expect("msg").log_time_ns)
        .collect();
    assert_eq!(times.len(), 300);
    assert!(times.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn random_corruption_never_panics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("ok.mcap");
    let mut x: u64 = 987654321;
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        x >> 33
    };
    for compression in [None, Some(mcap::Compression::Zstd)] {
        let bytes = write_recording(&path, 300, compression);
        let bad = dir.path().join("bad.mcap");
        for _ in 0..150 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 4 {
                let at = next() as usize % b.len();
                b[at] = next() as u8;
            }
            std::fs::write(&bad, &b).expect("write");
            for strict in [false, true] {
                for force_linear in [false, true] {
                    let _ = read_all(
                        &bad,
                        ReadOptions {
                            strict,
                            force_linear,
                        },
                    );
                }
            }
            let _ = grapple_io::inspect::inspect(&bad, &Default::default());
        }
    }
}

/// A cut inside a 1 MiB zstd or lz4 chunk (several compressed blocks) still gives up the
/// messages of the blocks before the cut: a power loss costs at most one block, not a
/// whole chunk.
#[test]
fn cut_compressed_chunk_gives_up_its_complete_blocks() {
    for c in [mcap::Compression::Zstd, mcap::Compression::Lz4] {
        cut_chunk_at_60_percent(c);
    }
}

fn cut_chunk_at_60_percent(compression: mcap::Compression) {
    let dir = tempfile::tempdir().expect("tempdir");
    let full = dir.path().join("full.mcap");
    let bytes = write_chunked(&full, 40_000, Some(compression), 1 << 20);
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("summary");
    let first = &summary.chunk_indexes[0];
    let in_first: usize = summary
        .read_message_indexes(&bytes, first)
        .expect("idx")
        .values()
        .map(Vec::len)
        .sum();
    assert!(summary.chunk_indexes.len() >= 2, "want two chunks at least");
    let second = &summary.chunk_indexes[1];
    let cut = (second.chunk_start_offset + second.chunk_length * 6 / 10) as usize;
    let cut_path = dir.path().join("cut.mcap");
    std::fs::write(&cut_path, &bytes[..cut]).expect("write cut");
    let (n, err) = read_prefix(&cut_path);
    let err = err.expect("a truncation error");
    assert!(err.is_truncation(), "{err}");
    assert!(
        n > in_first,
        "{n} recovered, the first chunk alone holds {in_first}"
    );
    assert!(err.to_string().contains("recovered from it"), "{err}");
    eprintln!(
        "cut at 60% of chunk 2: {} of its messages recovered; {err}",
        n - in_first
    );
}

/// Top-level `(offset, opcode)` of every record of a valid file.
fn layout(bytes: &[u8]) -> Vec<(usize, u8)> {
    let mut out = Vec::new();
    let mut i = 8;
    while i + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        out.push((i, bytes[i]));
        i += 9 + len;
    }
    out
}

/// A damaged record length in the linear scan: after a chunk it costs that chunk (counted
/// from its message index, found by resynchronising); in a message index record it costs
/// nothing and is one warning. A summary that fails its CRC is read linearly instead.
#[test]
fn linear_scan_resynchronises_after_a_damaged_length_and_a_bad_summary_is_not_trusted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("ok.mcap");
    let bytes = write_recording(&path, 600, Some(mcap::Compression::Zstd));
    let recs = layout(&bytes);
    let linear = ReadOptions {
        strict: false,
        force_linear: true,
    };
    let bad = dir.path().join("bad.mcap");
    // The length of the third chunk: its high byte set.
    let chunk = recs.iter().filter(|r| r.1 == 0x06).nth(2).unwrap().0;
    let in_chunk = grapple_testkit::messages_in_chunk(&bytes, chunk);
    let mut b = bytes.clone();
    b[chunk + 8] ^= 0x40;
    std::fs::write(&bad, &b).unwrap();
    let (n, err, _) = read_all(&bad, linear);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(n, 600 - in_chunk);
    let lost = lost_of(&bad, linear);
    assert_eq!(lost.len(), 1, "{lost:?}");
    assert_eq!(lost[0].offset, chunk as u64);
    assert_eq!(lost[0].messages, Some(in_chunk as u64));
    assert!(lost[0].reason.contains("resumed"), "{}", lost[0].reason);
    // The length of the second message index record after a chunk.
    let idx = recs
        .windows(3)
        .find(|w| w[0].1 == 0x06 && w[1].1 == 0x07 && w[2].1 == 0x07)
        .unwrap()[2]
        .0;
    let mut b = bytes.clone();
    b[idx + 8] ^= 0x40;
    std::fs::write(&bad, &b).unwrap();
    let (n, err, notes) = read_all(&bad, linear);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(n, 600);
    assert!(lost_of(&bad, linear).is_empty());
    assert!(
        notes.iter().any(|w| w.contains("no messages lost")),
        "{notes:?}"
    );
    // Each single-bit flip of a chunk's opcode byte: the chunk is still read (its CRC
    // covers its records), or skipped and counted; never silently dropped, and never taken
    // for the footer.
    for bit in 0..8 {
        let mut b = bytes.clone();
        b[chunk] ^= 1 << bit;
        std::fs::write(&bad, &b).unwrap();
        let (n, err, notes) = read_all(&bad, linear);
        assert!(err.is_none(), "bit {bit}: {err:?}");
        let lost: u64 = lost_of(&bad, linear)
            .iter()
            .map(|l| l.messages.unwrap_or(0))
            .sum();
        assert_eq!(n as u64 + lost, 600, "bit {bit}: {notes:?}");
        assert!(!notes.is_empty(), "bit {bit}");
    }
    // One flipped bit in the summary: read linearly, nothing lost, a note says why.
    let start = summary_start(&bytes);
    let mut b = bytes.clone();
    b[start + 20] ^= 0x01;
    std::fs::write(&bad, &b).unwrap();
    let r = McapReader::open(&bad, ReadOptions::default()).unwrap();
    assert_eq!(r.mode(), ReadMode::Linear);
    let (n, err, notes) = read_all(&bad, ReadOptions::default());
    assert!(err.is_none(), "{err:?}");
    assert_eq!(n, 600);
    assert!(
        notes.iter().any(|w| w.contains("fails its CRC")),
        "{notes:?}"
    );
}

/// The footer's `summary_start`.
fn summary_start(bytes: &[u8]) -> usize {
    let footer = bytes.len() - 8 - 29;
    u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().unwrap()) as usize
}
