//! Hostile values, each through `grapple identify --json` on a short noise-free paper-3dof
//! recording written with the value in it: nothing panics, no estimate is NaN, and every
//! sample dropped is counted (`dropped` in the JSON) and named on one stderr line.

use crate::common;
use grapple::io::mcap_read::{McapReader, ReadOptions};
use grapple::io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple::model::{ScenarioPreset, preset};
use grapple::sim::noise::NoiseLevel;
use grapple::sim::scenario::Scenario;
use grapple::sim::sensors;
use grapple::telemetry::{Payload, Role, Sample};
use nalgebra::{DVector, Quaternion, UnitQuaternion};
use serde_json::Value;
use std::path::{Path, PathBuf};

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/recordings/models/paper-3dof.toml"
);

/// Writes 4 s of noise-free paper-3dof (model attached) to `path`; `edit` sees every
/// measured (not truth) sample with its time since the start, ns, and returns the samples
/// to write in its place.
fn write(path: &Path, mut edit: impl FnMut(Sample, u64) -> Vec<Sample>) {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 4.0;
    let start = sc.start_time_ns;
    let meta = RecordingMeta {
        model_toml: Some(std::fs::read(MODEL).unwrap()),
        ..Default::default()
    };
    let mut w = RecordingWriter::create(path, &meta).unwrap();
    sensors::run(
        &sc,
        &truth,
        |s: Sample| {
            let at = s.stamp_ns - start;
            let out = if s.channel.truth {
                vec![s]
            } else {
                edit(s, at)
            };
            for s in &out {
                w.write(s)?;
            }
            Ok::<(), grapple::io::mcap_write::WriteError>(())
        },
        |_| {},
    )
    .unwrap();
    w.finish().unwrap();
}

/// `grapple identify PATH --json ARGS`: exit code, JSON (if printed), stderr.
fn identify(path: &Path, args: &[&str]) -> (Option<i32>, Option<Value>, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
        .arg("identify")
        .arg(path)
        .arg("--json")
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!err.contains("panicked"), "{err}");
    (o.status.code(), serde_json::from_slice(&o.stdout).ok(), err)
}

/// Every summary mean is a finite number (serde_json writes NaN as null).
fn assert_no_nan(doc: &Value) {
    let rows = doc["summary"].as_array().expect("summary rows");
    assert!(!rows.is_empty());
    for r in rows {
        assert!(r["mean"].as_f64().is_some_and(f64::is_finite), "{r}");
    }
}

/// The `dropped` count of `role` for `kind`.
fn dropped(doc: &Value, role: &str, kind: &str) -> u64 {
    doc["dropped"]
        .as_array()
        .expect("dropped")
        .iter()
        .filter(|d| d["role"] == role && d["kind"] == kind)
        .map(|d| d["count"].as_u64().unwrap())
        .sum()
}

/// The one stderr line naming `what`.
fn line<'a>(err: &'a str, what: &str) -> &'a str {
    let lines: Vec<&str> = err.lines().filter(|l| l.contains(what)).collect();
    assert_eq!(lines.len(), 1, "one line with `{what}` in:\n{err}");
    lines[0]
}

fn tmp(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

#[test]
fn nan_and_infinities_in_messages_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let p = tmp(&dir, "nan.mcap");
    write(&p, |mut s, at| {
        match (&mut s.payload, at) {
            (Payload::Wrench(w), 1_000_000_000) if s.channel.role == Role::Wrist => {
                w.force.x = f64::NAN
            }
            (Payload::Wrench(w), 1_500_000_000) if s.channel.role == Role::Contact => {
                w.torque.z = f64::INFINITY
            }
            (Payload::Base(b), 2_000_000_000) => b.angular_velocity.y = f64::NEG_INFINITY,
            (Payload::Joints(j), 2_500_000_000) => j.position[1] = f64::NAN,
            _ => {}
        }
        vec![s]
    });
    let (code, doc, err) = identify(&p, &[]);
    assert_eq!(code, Some(0), "{err}");
    let doc = doc.expect("json");
    assert_no_nan(&doc);
    for role in ["wrist", "contact", "base", "joints"] {
        assert_eq!(
            dropped(&doc, role, "non_finite"),
            1,
            "{role}: {}",
            doc["dropped"]
        );
    }
    let l = line(&err, "dropped 1 wrist sample(s) of /wrist/wrench");
    assert!(l.contains("NaN or infinite"), "{l}");
    assert!(l.contains("1.000 s into the recording"), "{l}");
}

#[test]
fn zero_and_non_unit_quaternions_are_refused_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let p = tmp(&dir, "quat.mcap");
    write(&p, |mut s, at| {
        if let Payload::Base(b) = &mut s.payload {
            let q = *b.orientation.quaternion();
            match at {
                1_000_000_000 => {
                    b.orientation =
                        UnitQuaternion::new_unchecked(Quaternion::new(0.0, 0.0, 0.0, 0.0))
                }
                2_000_000_000 => b.orientation = UnitQuaternion::new_unchecked(q * 2.0),
                _ => {}
            }
        }
        vec![s]
    });
    let (code, doc, err) = identify(&p, &[]);
    assert_eq!(code, Some(0), "{err}");
    let doc = doc.expect("json");
    assert_no_nan(&doc);
    assert_eq!(
        dropped(&doc, "base", "undecodable"),
        2,
        "{}",
        doc["dropped"]
    );
    let l = line(&err, "dropped 2 base sample(s) of /spacecraft/odom");
    assert!(l.contains("could not be decoded"), "{l}");
    assert!(l.contains("pose.pose.orientation"), "{l}");
}

#[test]
fn joint_states_of_wrong_length_or_with_repeated_names_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let p = tmp(&dir, "joints.mcap");
    write(&p, |mut s, at| {
        if let Payload::Joints(j) = &mut s.payload {
            match at {
                1_000_000_000 => j.position = DVector::from_vec(vec![0.0, 0.0]),
                2_000_000_000 => j.names[1] = j.names[0].clone(),
                3_000_000_000 => {
                    j.names.push(j.names[0].clone());
                    j.position = j.position.push(9.0);
                    j.velocity = j.velocity.push(9.0);
                }
                _ => {}
            }
        }
        vec![s]
    });
    let (code, doc, err) = identify(&p, &[]);
    assert_eq!(code, Some(0), "{err}");
    let doc = doc.expect("json");
    assert_no_nan(&doc);
    assert_eq!(
        dropped(&doc, "joints", "undecodable"),
        1,
        "{}",
        doc["dropped"]
    );
    assert_eq!(
        dropped(&doc, "joints", "joint_names"),
        2,
        "{}",
        doc["dropped"]
    );
    assert!(line(&err, "dropped 1 joints sample(s)").contains("entries for 3 joint names"));
    assert!(line(&err, "dropped 2 joints sample(s)").contains("named twice"));
}

#[test]
fn a_duplicated_and_an_hour_skipped_stamp_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let clean = tmp(&dir, "clean.mcap");
    write(&clean, |s, _| vec![s]);
    let p = tmp(&dir, "stamps.mcap");
    write(&p, |mut s, at| {
        if s.channel.role == Role::Wrist {
            match at {
                1_000_000_000 => return vec![s.clone(), s],
                2_000_000_000 => s.stamp_ns += 3_600_000_000_000,
                _ => {}
            }
        }
        vec![s]
    });
    let (_, reference, _) = identify(&clean, &[]);
    let (code, doc, err) = identify(&p, &[]);
    assert_eq!(code, Some(0), "{err}");
    let doc = doc.expect("json");
    assert_no_nan(&doc);
    assert_eq!(dropped(&doc, "wrist", "duplicate"), 1, "{}", doc["dropped"]);
    assert_eq!(
        dropped(&doc, "wrist", "stamp_outlier"),
        1,
        "{}",
        doc["dropped"]
    );
    line(&err, "duplicate time stamp");
    line(&err, "header stamp far from");
    // One sample each: the windows around them, not the rest of the recording.
    let w0 = reference.unwrap()["windows"].as_u64().unwrap();
    let w = doc["windows"].as_u64().unwrap();
    assert!(w + 25 >= w0, "{w} of {w0} windows");
}

/// Byte offsets of the chunk records of an MCAP file (a walk over the top-level records).
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut i = 8;
    while i + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        if bytes[i] == 0x06 {
            out.push(i);
        }
        i += 9 + len;
    }
    out
}

#[test]
fn a_10_gb_record_length_costs_one_chunk_counted_in_either_mode() {
    let dir = tempfile::tempdir().unwrap();
    let clean = tmp(&dir, "clean.mcap");
    write(&clean, |s, _| vec![s]);
    let mut bytes = std::fs::read(&clean).unwrap();
    let chunks = chunk_offsets(&bytes);
    assert!(chunks.len() >= 2, "{chunks:?}");
    let at = chunks[1];
    bytes[at + 1..at + 9].copy_from_slice(&(10u64 << 30).to_le_bytes());
    let p = tmp(&dir, "10gb.mcap");
    std::fs::write(&p, &bytes).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let in_chunk = common::messages_in_chunk(&bytes, at);
    for force_linear in [false, true] {
        let r = McapReader::open(
            &p,
            ReadOptions {
                strict: false,
                force_linear,
            },
        )
        .unwrap();
        let mut m = r.messages().unwrap();
        let n = m.by_ref().filter(|x| x.is_ok()).count();
        let lost = m.lost().to_vec();
        assert_eq!(lost.len(), 1, "linear {force_linear}: {lost:?}");
        assert_eq!(lost[0].offset, at as u64);
        assert_eq!(
            lost[0].messages,
            Some(in_chunk as u64),
            "linear {force_linear}"
        );
        let total: u64 = summary.stats.as_ref().unwrap().message_count;
        assert_eq!(n as u64 + in_chunk as u64, total, "linear {force_linear}");
    }
    let (code, doc, err) = identify(&p, &[]);
    assert_eq!(code, Some(3), "{err}");
    let doc = doc.expect("json");
    assert_no_nan(&doc);
    assert_eq!(doc["complete"], false);
    assert_eq!(doc["messages_lost"].as_u64(), Some(in_chunk as u64));
    let l = line(&err, &format!("chunk at byte {at}"));
    assert!(l.contains(&format!("{in_chunk} messages lost")), "{l}");
    assert!(l.contains("10gb.mcap"), "{l}");
}

#[test]
fn a_known_type_with_another_layout_is_undecodable_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let clean = tmp(&dir, "clean.mcap");
    write(&clean, |s, _| vec![s]);
    let bytes = std::fs::read(&clean).unwrap();
    // The same recording, the wrist topic claiming WrenchStamped with two floats.
    let p = tmp(&dir, "layout.mcap");
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap())).unwrap();
    let mut ids = std::collections::BTreeMap::new();
    let mut wrist = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let c = &m.channel;
        let odd = c.topic == "/wrist/wrench";
        let id = *ids.entry(c.id).or_insert_with(|| {
            let s = c.schema.as_ref().unwrap();
            let data: &[u8] = if odd {
                b"float64 x\nfloat64 y\n"
            } else {
                &s.data
            };
            let sid = w.add_schema(&s.name, &s.encoding, data).unwrap();
            w.add_channel(sid, &c.topic, &c.message_encoding, &c.metadata)
                .unwrap()
        });
        let data: Vec<u8> = if odd {
            wrist += 1;
            [
                &[0u8, 1, 0, 0][..],
                &1.5f64.to_le_bytes(),
                &2.5f64.to_le_bytes(),
            ]
            .concat()
        } else {
            m.data.to_vec()
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &data,
        )
        .unwrap();
    }
    w.attach(&mcap::Attachment {
        log_time: 0,
        create_time: 0,
        name: "model.toml".into(),
        media_type: "application/toml".into(),
        data: std::borrow::Cow::Owned(std::fs::read(MODEL).unwrap()),
    })
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let (code, doc, err) = identify(&p, &[]);
    // The wrist role has no sample left: a failure, with every message counted.
    assert_eq!(code, Some(1), "{err}");
    if let Some(doc) = &doc {
        assert_eq!(
            dropped(doc, "wrist", "undecodable"),
            wrist,
            "{}",
            doc["dropped"]
        );
    }
    let l = line(
        &err,
        &format!("dropped {wrist} wrist sample(s) of /wrist/wrench"),
    );
    assert!(l.contains("could not be decoded"), "{l}");
}

#[test]
fn a_model_with_negative_mass_or_a_zero_axis_is_one_line_and_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let rec = tmp(&dir, "clean.mcap");
    write(&rec, |s, _| vec![s]);
    let text = std::fs::read_to_string(MODEL).unwrap();
    for (name, from, to, words) in [
        (
            "negative-mass.toml",
            "mass = 10.0",
            "mass = -10.0",
            ["link2", "mass"],
        ),
        (
            "zero-axis.toml",
            "axis = [1.0, 0.0, 0.0]",
            "axis = [0.0, 0.0, 0.0]",
            ["link3", "axis"],
        ),
    ] {
        assert!(text.contains(from));
        let bad = tmp(&dir, name);
        std::fs::write(&bad, text.replacen(from, to, 1)).unwrap();
        let (code, doc, err) = identify(&rec, &["--model", bad.to_str().unwrap()]);
        assert_eq!(code, Some(1), "{name}: {err}");
        assert!(doc.is_none(), "{name}");
        let l = err.trim();
        assert_eq!(l.lines().count(), 1, "{name}: {err}");
        for w in words {
            assert!(l.contains(w), "{name}: {l}");
        }
        assert!(l.contains(name), "{name}: {l}");
    }
}

/// The committed `panda-spacecraft` recording copied into `dir` as `name`, with bit 4 of
/// the byte `at(bytes)` flipped (no flip for `None`); returns the path and the byte.
fn panda_copy(
    dir: &tempfile::TempDir,
    name: &str,
    at: impl Fn(&[u8]) -> Option<usize>,
) -> (PathBuf, Option<usize>) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/panda-spacecraft.mcap");
    let mut bytes = std::fs::read(src).unwrap();
    let at = at(&bytes);
    if let Some(i) = at {
        bytes[i] ^= 0x10;
    }
    let p = tmp(dir, name);
    std::fs::write(&p, &bytes).unwrap();
    (p, at)
}

/// Offset and body length of the first top-level record with `opcode`.
fn top_level(bytes: &[u8], opcode: u8) -> (usize, usize) {
    let mut i = 8;
    loop {
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        if bytes[i] == opcode {
            return (i, len);
        }
        i += 9 + len;
    }
}

/// The report's `## Data lost` rows (`| record | byte offset | ...`) in `dir/summary.md`.
fn data_lost_rows(dir: &Path) -> Vec<String> {
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    let section = md.split("## Data lost").nth(1).unwrap_or("");
    let section = section.split("\n## ").next().unwrap();
    section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| record"))
        .map(str::to_string)
        .collect()
}

#[test]
fn a_flipped_bit_in_the_metadata_record_is_exit_3_and_named_a_clean_copy_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, _) = panda_copy(&dir, "clean.mcap", |_| None);
    let (code, doc, err) = identify(&clean, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(doc.expect("json")["complete"], true);
    let (bad, at) = panda_copy(&dir, "meta.mcap", |b| {
        let (at, len) = top_level(b, 0x0C);
        Some(at + 9 + len - 20)
    });
    let record_at = top_level(&std::fs::read(&bad).unwrap(), 0x0C).0;
    assert!(at.unwrap() > record_at);
    let report = dir.path().join("report");
    let (code, doc, err) = identify(&bad, &["--report", report.to_str().unwrap()]);
    assert_eq!(code, Some(3), "{err}");
    let doc = doc.expect("json");
    assert_eq!(doc["complete"], false);
    assert_eq!(doc["messages_lost"], 0);
    let lost = doc["lost_chunks"].as_array().unwrap();
    let meta = lost
        .iter()
        .find(|l| l["offset"] == record_at)
        .unwrap_or_else(|| panic!("{lost:?}"));
    assert_eq!(meta["record"], "metadata record `grapple.scenario`");
    let l = line(
        &err,
        &format!("metadata record `grapple.scenario` at byte {record_at}"),
    );
    assert!(l.contains("meta.mcap") && l.contains("CRC"), "{l}");
    let rows = data_lost_rows(&report);
    assert!(
        rows.iter().any(|r| r.starts_with(&format!(
            "| metadata record `grapple.scenario` | {record_at} |"
        ))),
        "{rows:?}"
    );
    // The damaged metadata's scenario is not in the report.
    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(!md.contains("- scenario "), "{md}");
    let clean_report = dir.path().join("clean-report");
    identify(&clean, &["--report", clean_report.to_str().unwrap()]);
    let md = std::fs::read_to_string(clean_report.join("summary.md")).unwrap();
    assert!(
        md.contains("- scenario ") && !md.contains("## Data lost"),
        "{md}"
    );
}

#[test]
fn strict_is_exit_1_on_a_damaged_chunk_and_the_report_lists_it_without() {
    let dir = tempfile::tempdir().unwrap();
    let (bad, _) = panda_copy(&dir, "chunk.mcap", |b| {
        let at = chunk_offsets(b)[1];
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
        Some(at + 9 + len / 2)
    });
    let at = chunk_offsets(&std::fs::read(&bad).unwrap())[1];
    let (code, _, err) = identify(&bad, &["--strict"]);
    assert_eq!(code, Some(1), "{err}");
    let l = line(&err, "grapple:");
    assert!(
        l.contains("chunk.mcap") && l.contains(&format!("byte {at}")),
        "{l}"
    );
    let report = dir.path().join("report");
    let (code, doc, err) = identify(&bad, &["--report", report.to_str().unwrap()]);
    assert_eq!(code, Some(3), "{err}");
    let n = doc.expect("json")["messages_lost"].as_u64().unwrap();
    assert!(n > 0);
    let rows = data_lost_rows(&report);
    assert_eq!(rows.len(), 1, "{rows:?}");
    let cells: Vec<&str> = rows[0].split(" | ").collect();
    assert_eq!(cells[0], "| chunk");
    assert_eq!(cells[1], at.to_string());
    assert_eq!(cells[5], n.to_string(), "{rows:?}");
}
