//! Interop: a recording written by grapple must decode with the official `mcap` and
//! `mcap-ros2-support` Python readers, value for value (floats compared bit for bit).
//!
//! Python: `$GRAPPLE_PYTHON`, else `<repo>/.venv/bin/python`, with both packages installed
//! (`python3 -m venv .venv && .venv/bin/pip install mcap mcap-ros2-support`). Without it the
//! test is skipped, except under `CI=true`, where it fails.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use grapple_io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple_io::topics::{self, Frames};
use grapple_physics::telemetry::{
    BaseState, Channel, InertialParameters, JointState, Payload, Role, Sample, Wrench,
};
use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3};
use serde_json::Value;

const MODEL: &str = "[robot]\nname = \"interop\"\n";

/// The reader script.
fn script() -> PathBuf {
    grapple_testkit::workspace_root().join("tests/interop/read_mcap.py")
}

/// Runs the reader script on `paths` with extra `args` and parses its JSON output.
pub fn run_reader(python: &Path, paths: &[&Path], args: &[&str]) -> Value {
    let out = Command::new(python)
        .arg(script())
        .args(args)
        .args(paths)
        .output()
        .expect("run read_mcap.py");
    assert!(
        out.status.success(),
        "read_mcap.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_mcap.py prints JSON")
}

fn ch(role: Role, truth: bool) -> Channel {
    Channel { role, truth }
}

/// Hand-made samples: every payload type, measured and truth channels, two rounds, stamps
/// that differ from log times.
fn samples() -> Vec<Sample> {
    let t0 = 1_750_000_000_000_000_000u64;
    let mut out = Vec::new();
    for k in 0..2u64 {
        let x = k as f64 + 0.1;
        let base = BaseState {
            position: Vector3::new(x, -2.0 / 3.0, 1e-7),
            orientation: UnitQuaternion::from_euler_angles(0.1 * x, -0.4, 2.9),
            linear_velocity: Vector3::new(0.003, -x, 5.5),
            angular_velocity: Vector3::new(-0.01, 0.02 * x, 1.0 / 3.0),
        };
        let joints = JointState {
            names: vec!["j1".into(), "j2".into(), "j3".into()],
            position: DVector::from_vec(vec![x, -1.25, 3.1]),
            velocity: DVector::from_vec(vec![0.5, 1.0 / 7.0, -x]),
        };
        let wrist = Wrench {
            force: Vector3::new(1.5 * x, -2.25, 0.1),
            torque: Vector3::new(-0.125, 9.81, -1e-12),
        };
        let contact = Wrench {
            force: Vector3::new(-3.0, x / 3.0, 7.0),
            torque: Vector3::zeros(),
        };
        let payloads = [
            (ch(Role::Base, false), Payload::Base(base)),
            (ch(Role::Base, true), Payload::Base(base)),
            (ch(Role::Joints, false), Payload::Joints(joints.clone())),
            (ch(Role::Joints, true), Payload::Joints(joints)),
            (ch(Role::Wrist, false), Payload::Wrench(wrist)),
            (ch(Role::Contact, false), Payload::Wrench(contact)),
            (ch(Role::Contact, true), Payload::Wrench(contact)),
        ];
        for (i, (channel, payload)) in payloads.into_iter().enumerate() {
            let log = t0 + k * 20_000_000 + i as u64 * 1_000_000;
            out.push(Sample {
                channel,
                log_time_ns: log,
                stamp_ns: log - 300_123,
                payload,
            });
        }
    }
    out.push(Sample {
        channel: ch(Role::ObjectInertia, true),
        log_time_ns: t0,
        stamp_ns: t0,
        payload: Payload::Inertia(InertialParameters {
            mass: 120.5,
            com: Vector3::new(0.1, -0.2, 0.35),
            inertia: Matrix3::new(10.0, 0.5, -0.25, 0.5, 12.0, 0.125, -0.25, 0.125, 8.0),
        }),
    });
    out
}

/// The value at a dotted path (`pose.pose.position.x`, `name.1`).
fn at<'a>(v: &'a Value, path: &str) -> &'a Value {
    path.split('.')
        .fold(v, |v, key| match key.parse::<usize>() {
            Ok(i) => &v[i],
            Err(_) => &v[key],
        })
}

/// A float printed with `--float-bits`.
fn float(v: &Value, path: &str) -> f64 {
    let bits = at(v, path).as_u64();
    f64::from_bits(bits.unwrap_or_else(|| panic!("{path}: not float bits in {v}")))
}

fn check_vec(v: &Value, path: &str, expected: &Vector3<f64>) {
    for (axis, e) in ["x", "y", "z"].iter().zip(expected.iter()) {
        assert_eq!(float(v, &format!("{path}.{axis}")), *e, "{path}.{axis}");
    }
}

fn check_header(d: &Value, s: &Sample, frames: &Frames) {
    let stamp = at(d, "header.stamp.sec").as_u64().unwrap() * 1_000_000_000
        + at(d, "header.stamp.nanosec").as_u64().unwrap();
    assert_eq!(stamp, s.stamp_ns);
    let frame = at(d, "header.frame_id").as_str().unwrap();
    assert_eq!(frame, frames.header_frame(s.channel.role));
}

fn check_payload(d: &Value, s: &Sample, frames: &Frames) {
    match &s.payload {
        Payload::Base(b) => {
            check_header(d, s, frames);
            assert_eq!(at(d, "child_frame_id").as_str(), Some(frames.base.as_str()));
            check_vec(d, "pose.pose.position", &b.position);
            let q = b.orientation.quaternion();
            for (axis, e) in ["x", "y", "z", "w"].iter().zip([q.i, q.j, q.k, q.w]) {
                assert_eq!(float(d, &format!("pose.pose.orientation.{axis}")), e);
            }
            check_vec(d, "twist.twist.linear", &b.linear_velocity);
            check_vec(d, "twist.twist.angular", &b.angular_velocity);
            for cov in ["pose.covariance", "twist.covariance"] {
                let c = at(d, cov).as_array().unwrap();
                assert_eq!(c.len(), 36);
                assert!(c.iter().all(|x| x.as_u64() == Some(0)), "{cov}");
            }
        }
        Payload::Joints(j) => {
            check_header(d, s, frames);
            let names: Vec<&str> = at(d, "name")
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap())
                .collect();
            assert_eq!(names, j.names);
            for (field, values) in [("position", &j.position), ("velocity", &j.velocity)] {
                let got: Vec<f64> = (0..values.len())
                    .map(|i| float(d, &format!("{field}.{i}")))
                    .collect();
                assert_eq!(at(d, field).as_array().unwrap().len(), values.len());
                assert_eq!(got, values.as_slice(), "{field}");
            }
            assert_eq!(at(d, "effort").as_array().map(Vec::len), Some(0));
        }
        Payload::Wrench(w) => {
            check_header(d, s, frames);
            check_vec(d, "wrench.force", &w.force);
            check_vec(d, "wrench.torque", &w.torque);
        }
        Payload::Inertia(p) => {
            assert_eq!(float(d, "m"), p.mass);
            check_vec(d, "com", &p.com);
            let i = &p.inertia;
            let entries = [
                ("ixx", i[(0, 0)]),
                ("ixy", i[(0, 1)]),
                ("ixz", i[(0, 2)]),
                ("iyy", i[(1, 1)]),
                ("iyz", i[(1, 2)]),
                ("izz", i[(2, 2)]),
            ];
            for (field, e) in entries {
                assert_eq!(float(d, field), e, "{field}");
            }
        }
    }
}

#[test]
fn official_readers_decode_every_value() {
    let Some(python) = grapple_testkit::python_with(&["mcap.reader", "mcap_ros2.decoder"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("interop.mcap");
    let scenario: BTreeMap<String, String> = [
        ("json", r#"{"seed":42,"preset":"interop"}"#),
        ("seed", "42"),
        ("preset", "interop"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v.to_owned()))
    .collect();
    let frames = Frames {
        wrist: "link_6".into(),
        ..Frames::default()
    };
    let meta = RecordingMeta {
        model_toml: Some(MODEL.as_bytes().to_vec()),
        scenario: scenario.clone(),
        frames: frames.clone(),
        attachment_time_ns: 1_750_000_000_000_000_000,
        topics: BTreeMap::new(),
    };
    let written = samples();
    let mut writer = RecordingWriter::create(&path, &meta).unwrap();
    for s in &written {
        writer.write(s).unwrap();
    }
    let summary = writer.finish().unwrap();

    let json = run_reader(&python, &[&path], &["--float-bits"]);
    let file = &json["files"][0];
    assert_eq!(file["profile"], "ros2");
    assert_eq!(
        at(file, "statistics.message_count").as_u64(),
        Some(written.len() as u64)
    );
    let att = &file["attachments"];
    assert_eq!(att.as_array().map(Vec::len), Some(1));
    assert_eq!(att[0]["name"], topics::MODEL_ATTACHMENT_NAME);
    assert_eq!(att[0]["media_type"], topics::MODEL_MEDIA_TYPE);
    assert_eq!(att[0]["text"], MODEL);
    assert_eq!(att[0]["log_time"].as_u64(), Some(meta.attachment_time_ns));
    assert_eq!(
        att[0]["create_time"].as_u64(),
        Some(meta.attachment_time_ns)
    );
    let md = &file["metadata"];
    assert_eq!(md.as_array().map(Vec::len), Some(1));
    assert_eq!(md[0]["name"], topics::SCENARIO_METADATA_NAME);
    let got: BTreeMap<String, String> = serde_json::from_value(md[0]["metadata"].clone()).unwrap();
    assert_eq!(got, scenario);

    let topics_json = file["topics"].as_object().unwrap();
    assert_eq!(topics_json.len(), summary.messages_per_topic.len());
    for (topic, count) in &summary.messages_per_topic {
        let t = &topics_json[topic];
        assert_eq!(t["count"].as_u64(), Some(*count), "{topic}");
        assert_eq!(t["schema_encoding"], "ros2msg");
        assert_eq!(t["message_encoding"], "cdr");
    }

    let messages = file["messages"].as_array().unwrap();
    assert_eq!(messages.len(), written.len());
    let mut seqs: BTreeMap<&str, u64> = BTreeMap::new();
    for (m, s) in messages.iter().zip(&written) {
        let topic = topics::default_topic(s.channel);
        assert_eq!(m["topic"], topic);
        assert_eq!(m["schema"], topics::schema_name(s.channel.role));
        assert_eq!(m["log_time"].as_u64(), Some(s.log_time_ns));
        assert_eq!(m["publish_time"].as_u64(), Some(s.log_time_ns));
        let seq = seqs.entry(topic).or_insert(0);
        *seq += 1;
        assert_eq!(m["sequence"].as_u64(), Some(*seq), "{topic}");
        check_payload(&m["data"], s, &frames);
    }
}

#[test]
fn reader_script_counts_topics_of_several_files() {
    let Some(python) = grapple_testkit::python_with(&["mcap.reader", "mcap_ros2.decoder"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let all = samples();
    let paths = [dir.path().join("a.mcap"), dir.path().join("b.mcap")];
    for (path, n) in paths.iter().zip([3, all.len()]) {
        let mut w = RecordingWriter::create(path, &RecordingMeta::default()).unwrap();
        for s in &all[..n] {
            w.write(s).unwrap();
        }
        w.finish().unwrap();
    }
    let json = run_reader(&python, &[&paths[0], &paths[1]], &["--no-messages"]);
    let files = json["files"].as_array().unwrap();
    assert_eq!(files.len(), 2);
    for (file, n) in files.iter().zip([3, all.len()]) {
        assert!(file["messages"].as_array().unwrap().is_empty());
        let counts: u64 = file["topics"]
            .as_object()
            .unwrap()
            .values()
            .map(|t| t["count"].as_u64().unwrap())
            .sum();
        assert_eq!(counts, n as u64);
        assert!(file["attachments"].as_array().unwrap().is_empty());
    }
}
