//! Unit tests of the recording writer, read back with the `mcap` crate.

use super::*;
use crate::ros2::tests::every_payload;
use grapple_physics::telemetry::Role;

fn meta() -> RecordingMeta {
    let scenario = [("json", r#"{"seed":7}"#), ("seed", "7"), ("preset", "demo")]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect();
    RecordingMeta {
        model_toml: Some(b"[robot]\nname = \"test\"\n".to_vec()),
        scenario,
        frames: Frames::default(),
        attachment_time_ns: 1_700_000_000_000_000_000,
        topics: BTreeMap::new(),
    }
}

/// `rounds` rounds of every payload on both its measured and truth channel (9 channels).
fn samples(rounds: u64) -> Vec<Sample> {
    let mut out = Vec::new();
    for k in 0..rounds {
        for (i, s) in every_payload().into_iter().enumerate() {
            for truth in [false, true] {
                if s.channel.role == Role::ObjectInertia && !truth {
                    continue;
                }
                let mut s = s.clone();
                s.channel.truth = truth;
                s.log_time_ns += k * 10_000_000 + i as u64 * 1_000_000;
                s.stamp_ns += k * 10_000_000;
                out.push(s);
            }
        }
    }
    out
}

fn write(path: &Path, samples: &[Sample]) -> WriteSummary {
    let mut w = RecordingWriter::create(path, &meta()).unwrap();
    for s in samples {
        w.write(s).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn recording_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let written = samples(3);
    let summary = write(&path, &written);
    assert_eq!(summary.message_count, written.len() as u64);
    assert_eq!(summary.messages_per_topic.len(), 9);
    assert_eq!(summary.messages_per_topic["/truth/object_inertia"], 3);
    let bytes = fs::read(&path).unwrap();
    assert_eq!(summary.bytes, bytes.len() as u64);

    let mut seqs: BTreeMap<String, u32> = BTreeMap::new();
    let mut n = 0;
    for (msg, s) in mcap::MessageStream::new(&bytes).unwrap().zip(&written) {
        let msg = msg.unwrap();
        let schema = msg.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(msg.channel.message_encoding, "cdr");
        assert_eq!(msg.channel.topic, topics::default_topic(s.channel));
        assert_eq!(schema.name, topics::schema_name(s.channel.role));
        assert_eq!(msg.log_time, s.log_time_ns);
        assert_eq!(msg.publish_time, s.log_time_ns);
        let seq = seqs.entry(msg.channel.topic.clone()).or_insert(0);
        *seq += 1;
        assert_eq!(msg.sequence, *seq);
        let d = ros2::decode_message(&schema.name, &msg.data).unwrap();
        assert_eq!(d.payload, s.payload);
        if s.channel.role != Role::ObjectInertia {
            assert_eq!(d.stamp_ns, Some(s.stamp_ns));
        }
        n += 1;
    }
    assert_eq!(n, written.len());

    let sum = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = sum.stats.unwrap();
    assert_eq!(stats.message_count, written.len() as u64);
    assert_eq!((stats.channel_count, stats.schema_count), (9, 4));
    assert!(!sum.chunk_indexes.is_empty());
    let [att] = &sum.attachment_indexes[..] else {
        panic!("one attachment expected")
    };
    let att = mcap::read::attachment(&bytes, att).unwrap();
    assert_eq!(
        (att.name.as_str(), att.media_type.as_str()),
        ("model.toml", "application/toml")
    );
    assert_eq!(att.data.as_ref(), meta().model_toml.unwrap().as_slice());
    assert_eq!(att.log_time, meta().attachment_time_ns);
    assert_eq!(att.create_time, meta().attachment_time_ns);
    let [md] = &sum.metadata_indexes[..] else {
        panic!("one metadata record expected")
    };
    let md = mcap::read::metadata(&bytes, md).unwrap();
    assert_eq!(md.name, "grapple.scenario");
    assert_eq!(md.metadata, meta().scenario);

    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .next()
        .unwrap();
    let Ok(mcap::records::Record::Header(h)) = header else {
        panic!("header first")
    };
    assert_eq!(h.profile, "ros2");
}

#[test]
fn output_is_deterministic_and_summary_sorted() {
    let dir = tempfile::tempdir().unwrap();
    let written = samples(2);
    let files: Vec<Vec<u8>> = (0..3)
        .map(|i| {
            let path = dir.path().join(format!("r{i}.mcap"));
            write(&path, &written);
            fs::read(path).unwrap()
        })
        .collect();
    assert_eq!(files[0], files[1]);
    assert_eq!(files[0], files[2]);
    // Summary schema and channel records are in id order; the CRC was recomputed (the
    // linear reader checks it).
    let mut last = (0u8, 0u16);
    for rec in mcap::read::LinearReader::new(&files[0]).unwrap() {
        let (op, id) = match rec.unwrap() {
            mcap::records::Record::Schema { header, .. } => (OP_SCHEMA, header.id),
            mcap::records::Record::Channel(c) => (OP_CHANNEL, c.id),
            _ => continue,
        };
        if op == last.0 {
            assert!(id > last.1, "op {op:#x}: id {id} after {}", last.1);
        }
        last = (op, id);
    }
}

#[test]
fn large_recordings_are_chunked() {
    let dir = tempfile::tempdir().unwrap();
    let base = every_payload().remove(0);
    let many: Vec<Sample> = (0..3000u64)
        .map(|k| Sample {
            log_time_ns: base.log_time_ns + k,
            ..base.clone()
        })
        .collect();
    let summary = write(&dir.path().join("big.mcap"), &many);
    assert!(summary.chunk_count >= 2, "{summary:?}");
    assert_eq!(summary.message_count, 3000);
}

#[test]
fn dropped_writer_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let mut w = RecordingWriter::create(&path, &meta()).unwrap();
    w.write(&samples(1)[0]).unwrap();
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    drop(w);
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn topic_overrides_apply() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let mut m = meta();
    let s = samples(1).remove(0);
    m.topics.insert(s.channel, "/chaser/odom".into());
    let mut w = RecordingWriter::create(&path, &m).unwrap();
    assert_eq!(w.topic(s.channel), "/chaser/odom");
    w.write(&s).unwrap();
    let summary = w.finish().unwrap();
    assert_eq!(summary.messages_per_topic["/chaser/odom"], 1);
}

#[test]
fn errors_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing").join("rec.mcap");
    let e = RecordingWriter::create(&path, &meta()).err().unwrap();
    assert!(e.to_string().contains(&path.display().to_string()), "{e}");

    let path = dir.path().join("rec.mcap");
    let mut w = RecordingWriter::create(&path, &meta()).unwrap();
    let mut s = samples(1).remove(0);
    s.channel.role = Role::Joints;
    let e = w.write(&s).unwrap_err().to_string();
    assert!(e.contains("rec.mcap") && e.contains("/joint_states"), "{e}");
}

#[test]
fn crc32_known_answer() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
}

#[test]
fn malformed_summary_is_rejected_not_panicking() {
    let mut junk = vec![0u8, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f, 1];
    assert!(sort_id_groups(&mut junk).is_none());
    let mut empty: [u8; 0] = [];
    assert!(sort_id_groups(&mut empty).is_some());
}

#[test]
fn empty_recording_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mcap");
    let summary = RecordingWriter::create(&path, &RecordingMeta::default())
        .unwrap()
        .finish()
        .unwrap();
    assert_eq!((summary.message_count, summary.chunk_count), (0, 0));
    let bytes = fs::read(&path).unwrap();
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 0);
    let sum = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(sum.attachment_indexes.is_empty());
    assert_eq!(sum.metadata_indexes.len(), 1);
}
