//! inspect and role resolution on recordings written by `RecordingWriter`.

use grapple_io::align::{FileAlignOptions, align_file};
use grapple_io::inspect::{InspectOptions, inspect};
use grapple_io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple_physics::telemetry::{BaseState, Channel, JointState, Payload, Role, Sample, Wrench};
use nalgebra::{DVector, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

fn write(path: &Path, topics: BTreeMap<Channel, String>) {
    let meta = RecordingMeta {
        model_toml: Some(b"# model\n".to_vec()),
        scenario: [("seed".to_string(), "7".to_string())].into(),
        topics,
        attachment_time_ns: T0,
        ..Default::default()
    };
    let mut w = RecordingWriter::create(path, &meta).expect("writer");
    for k in 0..200u64 {
        let log = T0 + k * 10 * MS;
        let stamp = log - 2 * MS;
        let x = k as f64 * 0.01;
        let mut samples = vec![
            (Role::Base, false, Payload::Base(BaseState::at_rest())),
            (Role::Base, true, Payload::Base(BaseState::at_rest())),
            (
                Role::Joints,
                false,
                Payload::Joints(JointState {
                    names: vec!["j1".into(), "j2".into()],
                    position: DVector::from_vec(vec![x, -x]),
                    velocity: DVector::from_vec(vec![1.0, -1.0]),
                }),
            ),
            (
                Role::Contact,
                false,
                Payload::Wrench(Wrench {
                    force: Vector3::new(x, 0.0, 0.0),
                    torque: Vector3::zeros(),
                }),
            ),
        ];
        if !(100..120).contains(&k) {
            samples.push((
                Role::Wrist,
                false,
                Payload::Wrench(Wrench {
                    force: Vector3::zeros(),
                    torque: Vector3::zeros(),
                }),
            ));
        }
        for (role, truth, payload) in samples {
            let s = Sample {
                channel: Channel { role, truth },
                log_time_ns: log,
                stamp_ns: stamp,
                payload,
            };
            w.write(&s).expect("write");
        }
    }
    w.finish().expect("finish");
}

#[test]
fn inspect_reports_channels_roles_gaps_offsets_attachments() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("rec.mcap");
    write(&p, BTreeMap::new());
    let r = inspect(&p, &InspectOptions::default()).expect("inspect");
    println!("{}", r.to_text());
    assert_eq!(r.mode, "indexed");
    assert!(r.role_error.is_none(), "{:?}", r.role_error);
    let ch = |t: &str| {
        r.channels
            .iter()
            .find(|c| c.topic == t)
            .unwrap_or_else(|| panic!("{t} missing"))
    };
    assert_eq!(ch("/spacecraft/odom").role.as_deref(), Some("base"));
    assert_eq!(ch("/truth/spacecraft/odom").role, None);
    assert_eq!(ch("/wrist/wrench").role.as_deref(), Some("wrist"));
    assert_eq!(
        ch("/object/contact_wrench").role.as_deref(),
        Some("contact")
    );
    assert_eq!(ch("/wrist/wrench").gaps, 1);
    assert_eq!(ch("/joint_states").count, 200);
    assert!((ch("/joint_states").rate_hz - 100.0).abs() < 1e-6);
    let off = ch("/spacecraft/odom").stamp_offset.clone().expect("offset");
    assert!((off.mean_s - 0.002).abs() < 1e-9, "{off:?}");
    assert!(r.attachments.iter().any(|a| a.name == "model.toml"));
    let reader = grapple_io::mcap_read::McapReader::open(&p, Default::default()).expect("open");
    assert_eq!(
        reader.attachment("model.toml").expect("read").as_deref(),
        Some(&b"# model\n"[..])
    );
    assert_eq!(reader.attachment("nope").expect("read"), None);
    assert!(
        r.metadata.iter().any(|m| m.name == "grapple.scenario"
            && m.entries.get("seed").map(String::as_str) == Some("7"))
    );
    let json: serde_json::Value = serde_json::from_str(&r.to_json()).expect("json");
    assert_eq!(
        json["channels"].as_array().map(Vec::len),
        Some(r.channels.len())
    );

    // Aligned without a mapping: roles by type, the wrist gap splits the stream.
    let mut it = align_file(
        &p,
        FileAlignOptions {
            joint_names: vec!["j1".into(), "j2".into()],
            ..Default::default()
        },
    )
    .expect("align");
    let samples: Vec<_> = it.by_ref().map(|s| s.expect("sample")).collect();
    assert_eq!(it.report().segments, 2, "{}", it.report().to_text());
    assert!(samples.len() > 150);

    // Truncated copy: linear scan, stop reported, still aligns what is there.
    let bytes = std::fs::read(&p).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let r = inspect(&cut, &InspectOptions::default()).expect("inspect cut");
    assert_eq!(r.mode, "linear");
    assert!(
        r.stopped
            .as_deref()
            .is_some_and(|s| s.contains("truncated")),
        "{:?}",
        r.stopped
    );
    assert!(r.stopped_at.is_some());
    let mut it = align_file(&cut, FileAlignOptions::default()).expect("align cut");
    let n = it.by_ref().filter(|s| s.is_ok()).count();
    assert!(it.stopped_at().is_some());
    assert!(it.report().notes.iter().any(|n| n.contains("truncated")));
    println!("truncated: {n} aligned samples");
}

#[test]
fn ambiguous_role_lists_candidates() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("amb.mcap");
    let topics: BTreeMap<Channel, String> = [
        (
            Channel {
                role: Role::Wrist,
                truth: false,
            },
            "/ft/a".to_string(),
        ),
        (
            Channel {
                role: Role::Contact,
                truth: false,
            },
            "/ft/b".to_string(),
        ),
    ]
    .into();
    write(&p, topics);
    let err = align_file(&p, FileAlignOptions::default()).expect_err("ambiguous");
    let text = err.to_string();
    assert!(
        text.contains("ambiguous") && text.contains("/ft/a") && text.contains("/ft/b"),
        "{text}"
    );
    let r = inspect(&p, &InspectOptions::default()).expect("inspect");
    assert!(
        r.role_error
            .as_deref()
            .is_some_and(|e| e.contains("ambiguous"))
    );
}
