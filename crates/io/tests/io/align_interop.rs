//! Interop: a recording written by the official Python writers (`mcap-ros2-support` for
//! CDR, `mcap` for JSON) with other topic names, mixed rates, jittered stamps and a 3 ms
//! clock offset, aligned and compared with the analytic truth.
//!
//! Error bound: linear interpolation of a C2 function f between samples h apart errs by at
//! most h^2/8 max|f''|. h is the largest spacing of the interpolated sensor: nominal
//! period plus 0.4 ms of jitter (joints 2.4 ms, wrist 1.4 ms, contact 4.4 ms); max|f''| is known from
//! the functions below. Base values sit on the timeline (its stamps), so they are exact.
//! Slerp of a rotation about a fixed axis is linear in the angle: the same bound applies.

use grapple_io::align::{AlignConfig, AlignedSample, EventKind, FileAlignOptions, align_file};
use grapple_io::mapping::Mapping;
use grapple_physics::telemetry::Role;
use nalgebra::{UnitQuaternion, Vector3};
use std::path::Path;
use std::process::Command;

const T0: u64 = 1_700_000_000;

fn base(
    t: f64,
) -> (
    Vector3<f64>,
    UnitQuaternion<f64>,
    Vector3<f64>,
    Vector3<f64>,
) {
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    (
        Vector3::new(0.1 * (0.5 * t).sin(), 0.05 * (0.3 * t).cos(), 0.02 * t),
        UnitQuaternion::from_axis_angle(&axis, 0.2 * (0.4 * t).sin()),
        Vector3::new(0.3 * (0.7 * t).cos(), -0.2 * (0.5 * t).sin(), 0.1),
        Vector3::new(
            0.05 * (0.9 * t).sin(),
            0.02 * (0.6 * t).cos(),
            0.01 * (1.1 * t).sin(),
        ),
    )
}

fn joints(t: f64) -> (Vec<f64>, Vec<f64>) {
    let w = |i: usize| 0.5 + 0.1 * i as f64;
    let q = (0..7)
        .map(|i| 0.3 * (w(i) * t + 0.2 * i as f64).sin())
        .collect();
    let qd = (0..7)
        .map(|i| 0.3 * w(i) * (w(i) * t + 0.2 * i as f64).cos())
        .collect();
    (q, qd)
}

fn wrist(t: f64) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(
            2.0 * (1.3 * t).sin(),
            (0.8 * t).cos(),
            0.5 * (2.0 * t).sin(),
        ),
        Vector3::new(
            0.1 * (1.7 * t).cos(),
            0.2 * (0.9 * t).sin(),
            -0.3 * (1.1 * t).cos(),
        ),
    )
}

fn contact(t: f64) -> Vector3<f64> {
    Vector3::new(
        5.0 * (0.6 * t).sin(),
        -3.0 * (0.9 * t).cos(),
        1.5 * (1.2 * t).sin(),
    )
}

/// h^2/8 * max|f''|, plus 1e-9 for rounding.
fn bound(h: f64, f2: f64) -> f64 {
    h * h / 8.0 * f2 + 1e-9
}

const MAPPING: &str = r#"
timestamps = "header"
[base]
topic = "/sc/odometry"
frame = "world"
child_frame = "base_link"
[joints]
topic = "/arm/joints"
names = ["arm_j1", "arm_j2", "arm_j3", "arm_j4", "arm_j5", "arm_j6", "arm_j7"]
[wrist]
topic = "/ft/wrist"
frame = "wrist_link"
clock_offset_s = 0.003
[contact]
topic = "/ft/gripper"
frame = "object"
"#;

fn align(path: &Path) -> (Vec<AlignedSample>, grapple_io::align::AlignReport) {
    let mapping: Mapping = toml::from_str(MAPPING).expect("mapping");
    let opts = FileAlignOptions {
        mapping: Some(mapping),
        joint_names: (1..=7).map(|i| format!("joint_{i}")).collect(),
        align: AlignConfig::default(),
        ..Default::default()
    };
    let mut it = align_file(path, opts).expect("open");
    let samples: Vec<AlignedSample> = it.by_ref().map(|s| s.expect("sample")).collect();
    (samples, it.report().clone())
}

#[test]
fn python_written_recording_aligns_to_analytic_truth() {
    let Some(py) = grapple_testkit::python_with(&["mcap_ros2.writer", "mcap.writer"]) else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let script = grapple_testkit::workspace_root().join("tests/interop/write_analytic.py");
    let st = Command::new(py)
        .arg(script)
        .arg(dir.path())
        .arg("10")
        .status()
        .expect("run python");
    assert!(st.success(), "writer script failed");
    let (cdr, report) = align(&dir.path().join("analytic_cdr.mcap"));
    eprintln!("{}", report.to_text());
    assert!(cdr.len() >= 990, "only {} aligned samples", cdr.len());
    assert_eq!(report.segments, 1);
    assert!(
        report.total(EventKind::Reordered) > 0,
        "latency jitter should reorder some"
    );
    assert_eq!(report.total(EventKind::Late), 0);
    let (bj, bjd) = (
        bound(2.4e-3, 0.3 * 1.1f64.powi(2)),
        bound(2.4e-3, 0.3 * 1.1f64.powi(3)),
    );
    let (bwf, bwn) = (bound(1.4e-3, 3.38), bound(1.4e-3, 0.3 * 1.21));
    let bc = bound(4.4e-3, 2.43);
    let mut worst = [0.0f64; 6];
    let mut prev_t: Option<f64> = None;
    let mut raw_wrist = 0usize;
    for s in &cdr {
        let t = (s.time_ns - T0 * 1_000_000_000) as f64 * 1e-9;
        let (p, q, v, w) = base(t);
        assert!((s.base.position - p).norm() < 1e-9, "base position at {t}");
        assert!(
            s.base.orientation.angle_to(&q) < 1e-9,
            "base orientation at {t}"
        );
        assert!(
            (s.base.linear_velocity - v).norm() < 1e-9
                && (s.base.angular_velocity - w).norm() < 1e-9
        );
        let (jq, jqd) = joints(t);
        for i in 0..7 {
            worst[0] = worst[0].max((s.joint_position[i] - jq[i]).abs());
            worst[1] = worst[1].max((s.joint_velocity[i] - jqd[i]).abs());
        }
        let (f, n) = wrist(t);
        worst[2] = worst[2].max((s.wrist.force - f).amax());
        worst[3] = worst[3].max((s.wrist.torque - n).amax());
        worst[4] = worst[4].max((s.contact.force - contact(t)).amax());
        for r in &s.raw_wrist {
            assert!(
                prev_t.is_none_or(|p| r.t > p) && r.t <= s.t + 1e-12,
                "raw wrist outside (prev t, t]"
            );
            let tr = r.t + (cdr[0].time_ns - T0 * 1_000_000_000) as f64 * 1e-9;
            worst[5] = worst[5].max((r.wrench.force - wrist(tr).0).amax());
            raw_wrist += 1;
        }
        prev_t = Some(s.t);
    }
    eprintln!(
        "max errors: joints {:.2e} (bound {bj:.2e}), rates {:.2e} ({bjd:.2e}), wrist f {:.2e} ({bwf:.2e}), \
         wrist n {:.2e} ({bwn:.2e}), contact f {:.2e} ({bc:.2e}), raw wrist {:.2e}; {raw_wrist} raw wrist samples",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]
    );
    assert!(
        worst[0] <= bj && worst[1] <= bjd && worst[2] <= bwf && worst[3] <= bwn && worst[4] <= bc
    );
    assert!(
        worst[5] < 1e-6,
        "raw wrist samples carry the offset-corrected time"
    );
    assert!(raw_wrist > 9000);
    assert_eq!(report.count(Role::Wrist, EventKind::Duplicate), 0);

    for file in ["analytic_cdr.mcap", "analytic_json.mcap"] {
        let opts = grapple_io::inspect::InspectOptions {
            mapping: Some(toml::from_str(MAPPING).expect("mapping")),
            ..Default::default()
        };
        let r = grapple_io::inspect::inspect(dir.path().join(file), &opts).expect("inspect");
        let ch = |t: &str| r.channels.iter().find(|c| c.topic == t).expect("topic");
        assert_eq!(ch("/ft/wrist").role.as_deref(), Some("wrist"));
        assert_eq!(ch("/sc/odometry").role.as_deref(), Some("base"));
        assert_eq!(ch("/ft/wrist").count, 10_000);
        // log - stamp: 1..3 ms latency minus the 3 ms clock lead: mean about -1 ms.
        let off = ch("/ft/wrist").stamp_offset.clone().expect("offset");
        assert!((off.mean_s + 0.001).abs() < 2e-4, "{file}: {off:?}");
        assert!(r.role_error.is_none(), "{:?}", r.role_error);
    }

    let (json, _) = align(&dir.path().join("analytic_json.mcap"));
    assert_eq!(json.len(), cdr.len());
    for (a, b) in cdr.iter().zip(&json) {
        assert_eq!(a.time_ns, b.time_ns);
        assert!((a.joint_position.clone() - b.joint_position.clone()).amax() < 1e-12);
        assert!((a.wrist.force - b.wrist.force).amax() < 1e-12);
        assert!((a.contact.force - b.contact.force).amax() < 1e-12);
        assert!(a.base.orientation.angle_to(&b.base.orientation) < 1e-12);
        assert_eq!(a.raw_wrist.len(), b.raw_wrist.len());
    }
}
