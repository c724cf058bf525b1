//! Header stamps far from their topic's usual offset to log time (a far-future or far-past
//! stamp from a misbehaving sensor clock) are dropped as outliers, named with topic and
//! time, and cost nothing else: without the check a far-future stamp makes every later
//! sample of its topic count as re-ordered and opens a spurious gap.

use grapple_io::align::{AlignConfig, EventKind, FileAlignOptions, align_file};
use grapple_io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;
use grapple_physics::sim::sensors;
use grapple_physics::telemetry::{Role, Sample};
use std::path::Path;

/// Writes 3 s of noise-free `paper-3dof`, shifting the wrist stamp at 1 s by +1 h and the
/// contact stamp at 2 s by -10 min when `corrupt`.
fn write(path: &Path, corrupt: bool) -> u64 {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 3.0;
    let start = sc.start_time_ns;
    let mut w = RecordingWriter::create(path, &RecordingMeta::default()).unwrap();
    sensors::run(
        &sc,
        &truth,
        |mut s: Sample| {
            let at = s.stamp_ns - start;
            if corrupt && !s.channel.truth {
                if matches!(s.channel.role, Role::Wrist | Role::Base) && at == 1_000_000_000 {
                    s.stamp_ns += 3_600_000_000_000;
                }
                if s.channel.role == Role::Contact && at == 2_000_000_000 {
                    s.stamp_ns -= 600_000_000_000;
                }
            }
            w.write(&s)
        },
        |_| {},
    )
    .unwrap();
    w.finish().unwrap();
    start
}

fn align(path: &Path, skew_s: f64) -> (usize, grapple_io::align::AlignReport) {
    let options = FileAlignOptions {
        joint_names: preset(ScenarioPreset::Paper3Dof).joint_names(),
        align: AlignConfig {
            max_stamp_skew_s: skew_s,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut it = align_file(path, options).unwrap();
    let n = it.by_ref().inspect(|s| assert!(s.is_ok(), "{s:?}")).count();
    (n, it.report().clone())
}

#[test]
fn far_off_stamps_are_dropped_and_named_and_nothing_else_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let (clean, bad) = (dir.path().join("clean.mcap"), dir.path().join("bad.mcap"));
    write(&clean, false);
    let start = write(&bad, true);

    let (n_clean, rep_clean) = align(&clean, 1.0);
    assert_eq!(rep_clean.total(EventKind::StampOutlier), 0);
    let (n, rep) = align(&bad, 1.0);
    // The base stamps drive the timeline: its dropped sample is the one point missing.
    assert_eq!(n, n_clean - 1, "aligned samples\n{}", rep.to_text());
    assert_eq!(rep.count(Role::Base, EventKind::StampOutlier), 1);
    assert_eq!(rep.count(Role::Wrist, EventKind::StampOutlier), 1);
    assert_eq!(rep.count(Role::Contact, EventKind::StampOutlier), 1);
    assert_eq!(rep.total(EventKind::Late), 0, "{}", rep.to_text());
    let wrist = rep
        .events
        .iter()
        .find(|e| e.kind == EventKind::StampOutlier && e.role == "wrist")
        .unwrap();
    assert_eq!(wrist.topic.as_deref(), Some("/wrist/wrench"));
    assert_eq!(
        wrist.time_ns,
        start + 1_000_000_000,
        "the event carries the log time"
    );
    assert!(wrist.detail.contains("+3600.000 s"), "{}", wrist.detail);

    assert_eq!(rep.total(EventKind::Gap), 0, "{}", rep.to_text());
    assert_eq!(rep.total(EventKind::Reordered), 0, "{}", rep.to_text());

    // Without the check the far-future stamps are taken as real: every later sample of
    // their topics counts as re-ordered, and the stream ends in a spurious hour-long gap.
    let (_, unchecked) = align(&bad, f64::INFINITY);
    assert_eq!(unchecked.total(EventKind::StampOutlier), 0);
    assert!(
        unchecked.count(Role::Wrist, EventKind::Reordered) > 300,
        "{}",
        unchecked.to_text()
    );
    assert!(
        unchecked.count(Role::Base, EventKind::Gap) == 1,
        "{}",
        unchecked.to_text()
    );
}
