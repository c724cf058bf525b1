//! Aligner decisions on synthetic streams: gaps, duplicates, NaN, late and out-of-order
//! samples, fixed period, joint-name remapping, no extrapolation, bounded buffers.

use grapple_io::align::{AlignConfig, AlignedSample, Aligner, EventKind};
use grapple_physics::telemetry::{BaseState, JointState, Payload, Role, Wrench};
use nalgebra::{DVector, Vector3};

const MS: u64 = 1_000_000;
const T0: u64 = 1_000_000_000_000;

fn base(x: f64) -> Payload {
    let mut b = BaseState::at_rest();
    b.position = Vector3::new(x, 0.0, 0.0);
    Payload::Base(b)
}

fn wrench(x: f64) -> Payload {
    Payload::Wrench(Wrench {
        force: Vector3::new(x, 0.0, 0.0),
        torque: Vector3::zeros(),
    })
}

fn joints(names: &[&str], q: &[f64]) -> Payload {
    Payload::Joints(JointState {
        names: names.iter().map(|s| s.to_string()).collect(),
        position: DVector::from_row_slice(q),
        velocity: DVector::zeros(q.len()),
    })
}

/// Feeds every role with f(t) = t (seconds) at the given periods over `[0, dur_ms)`,
/// skipping `hole` (ms range) on the wrist.
fn feed(a: &mut Aligner, dur_ms: u64, hole: Option<(u64, u64)>) -> Vec<AlignedSample> {
    let mut out = Vec::new();
    for ms in 0..dur_ms {
        let t = T0 + ms * MS;
        let x = ms as f64 * 1e-3;
        if ms % 10 == 0 {
            a.push(Role::Base, t, &base(x));
        }
        if ms % 2 == 0 {
            a.push(Role::Joints, t, &joints(&["b", "a"], &[2.0 * x, x]));
        }
        if !hole.is_some_and(|(s, e)| ms >= s && ms < e) {
            a.push(Role::Wrist, t, &wrench(x));
        }
        if ms % 4 == 0 {
            a.push(Role::Contact, t, &wrench(-x));
        }
        while let Some(s) = a.pop() {
            out.push(s);
        }
    }
    a.finish();
    while let Some(s) = a.pop() {
        out.push(s);
    }
    out
}

#[test]
fn clean_streams_align_exactly_and_remap_joints() {
    let mut a = Aligner::new(AlignConfig::default(), vec!["a".into(), "b".into()]);
    let out = feed(&mut a, 2000, None);
    // Base at 0, 10, ..., 1990 ms; every role covers [0, 1996]: the last point 1990 is inside.
    assert_eq!(out.len(), 200);
    for s in &out {
        let x = (s.time_ns - T0) as f64 * 1e-9;
        assert!((s.base.position.x - x).abs() < 1e-12);
        assert!(
            (s.joint_position[0] - x).abs() < 1e-12,
            "joint a first (model order)"
        );
        assert!((s.joint_position[1] - 2.0 * x).abs() < 1e-12);
        assert!((s.wrist.force.x - x).abs() < 1e-12 && (s.contact.force.x + x).abs() < 1e-12);
        assert_eq!(s.segment, 0);
    }
    // Raw wrist: 10 samples per 10 ms step (1 at the first point).
    assert_eq!(out[0].raw_wrist.len(), 1);
    assert!(
        out[1..]
            .iter()
            .all(|s| s.raw_wrist.len() == 10 && s.raw_contact.len() >= 2)
    );
    assert_eq!(a.report().segments, 1);
}

/// Joint positions and rates that differ per sample and per joint come out as pushed, in
/// model order, at every point on a joint sample (the aligner reuses the vectors of the
/// samples it has passed).
#[test]
fn each_points_joints_are_its_samples_own() {
    let mut a = Aligner::new(AlignConfig::default(), vec!["a".into(), "b".into()]);
    let state = |ms: u64| {
        let x = ms as f64;
        Payload::Joints(JointState {
            names: vec!["b".into(), "a".into()],
            position: DVector::from_row_slice(&[3.0 * x + 1.0, x]),
            velocity: DVector::from_row_slice(&[-x, 7.0 * x + 2.0]),
        })
    };
    let mut out = Vec::new();
    for ms in 0..1000 {
        let t = T0 + ms * MS;
        if ms % 10 == 0 {
            a.push(Role::Base, t, &base(0.0));
        }
        if ms % 2 == 0 {
            a.push(Role::Joints, t, &state(ms));
        }
        a.push(Role::Wrist, t, &wrench(0.0));
        a.push(Role::Contact, t, &wrench(0.0));
        out.extend(std::iter::from_fn(|| a.pop()));
    }
    a.finish();
    out.extend(std::iter::from_fn(|| a.pop()));
    assert!(out.len() > 90, "{}", out.len());
    for s in &out {
        let x = ((s.time_ns - T0) / MS) as f64;
        assert_eq!(s.joint_position.as_slice(), &[x, 3.0 * x + 1.0]);
        assert_eq!(s.joint_velocity.as_slice(), &[7.0 * x + 2.0, -x]);
    }
}

#[test]
fn gap_splits_into_segments_without_bridging() {
    let mut a = Aligner::new(
        AlignConfig {
            max_events: 100,
            ..Default::default()
        },
        vec![],
    );
    let out = feed(&mut a, 2000, Some((1000, 1100)));
    eprintln!("{}", a.report().to_text());
    assert!(
        out.iter()
            .all(|s| !(1000..1100).contains(&((s.time_ns - T0) / MS)))
    );
    let segs: Vec<usize> = out.iter().map(|s| s.segment).collect();
    assert_eq!(*segs.last().expect("samples"), 1);
    assert_eq!(a.report().count(Role::Wrist, EventKind::Gap), 1);
    assert_eq!(a.report().count(Role::Wrist, EventKind::Skipped), 10);
    assert_eq!(a.report().segments, 2);
    let gap_event = a
        .report()
        .events
        .iter()
        .find(|e| e.kind == EventKind::Gap)
        .expect("gap event");
    assert_eq!(gap_event.time_ns, T0 + 999 * MS);
}

#[test]
fn duplicates_nan_late_and_reordered_are_counted() {
    let cfg = AlignConfig {
        reorder_window_s: 0.005,
        ..Default::default()
    };
    let mut a = Aligner::new(cfg, vec![]);
    a.push(Role::Wrist, T0 + 20 * MS, &wrench(1.0));
    a.push(Role::Wrist, T0 + 20 * MS, &wrench(1.0)); // duplicate in the window
    a.push(Role::Wrist, T0 + 15 * MS, &wrench(1.0)); // reordered
    a.push(Role::Wrist, T0 + 30 * MS, &wrench(f64::NAN)); // non-finite
    a.push(Role::Wrist, T0 + 40 * MS, &wrench(1.0));
    a.push(Role::Wrist, T0 + 10 * MS, &wrench(1.0)); // late: window passed
    a.push(Role::Wrist, T0 + 20 * MS, &wrench(1.0)); // duplicate of a released one
    let r = a.report();
    assert_eq!(r.count(Role::Wrist, EventKind::Duplicate), 2);
    assert_eq!(r.count(Role::Wrist, EventKind::Reordered), 1);
    assert_eq!(r.count(Role::Wrist, EventKind::NonFinite), 1);
    assert_eq!(r.count(Role::Wrist, EventKind::Late), 1);
    assert!(
        r.events
            .iter()
            .any(|e| e.kind == EventKind::Late && e.time_ns == T0 + 10 * MS)
    );
    a.push(Role::Joints, T0, &joints(&["x"], &[0.0]));
    let mut b = Aligner::new(AlignConfig::default(), vec!["a".into()]);
    b.push(Role::Joints, T0, &joints(&["x"], &[0.0]));
    assert_eq!(b.report().count(Role::Joints, EventKind::JointNames), 1);
}

#[test]
fn fixed_period_and_no_extrapolation() {
    let cfg = AlignConfig {
        period_s: Some(0.004),
        ..Default::default()
    };
    let mut a = Aligner::new(cfg, vec![]);
    let out = feed(&mut a, 1000, None);
    assert!(
        out.windows(2)
            .all(|w| w[1].time_ns - w[0].time_ns == 4 * MS)
    );
    // Base ends at 990 ms: nothing past it.
    assert!(out.last().is_some_and(|s| s.time_ns - T0 <= 990 * MS));
    assert!(out.len() >= 247);
    for s in &out {
        let x = (s.time_ns - T0) as f64 * 1e-9;
        assert!((s.base.position.x - x).abs() < 1e-12, "linear in t: exact");
    }
}

#[test]
fn buffers_stay_bounded() {
    let mut a = Aligner::new(AlignConfig::default(), vec![]);
    let mut n = 0usize;
    for ms in 0..200_000u64 {
        let t = T0 + ms * MS;
        if ms % 10 == 0 {
            a.push(Role::Base, t, &base(0.0));
        }
        a.push(Role::Joints, t, &joints(&["a"], &[0.0]));
        a.push(Role::Wrist, t, &wrench(0.0));
        a.push(Role::Contact, t, &wrench(0.0));
        while a.pop().is_some() {
            n += 1;
        }
        assert!(a.buffered() < 1000, "buffered {} at {ms} ms", a.buffered());
    }
    assert!(n > 19_900);
}
