//! Interop: the noise-free scenario of `frames_interop` written by the official writers in
//! every layout (Odometry, pose + twist with the twist in a body frame named `base`, pose
//! only, TF + Imu with an offset F/T frame, protobuf, ROS 1), each under three header
//! clocks (the epoch, from zero, from boot about 1e4 s), log times on the wall clock.
//! Every file identifies like the epoch Odometry file, with the mapping
//! `inspect --suggest-mapping` proposes and with none; a role on another clock, or one
//! that stops before a window, fails with one line naming the topic and the numbers.
//! See docs/design.md sections 17 and 18.

use super::frames_interop::{configs, files, rel10};
use grapple::run::{ConfigSource, Outcome, RunError, RunOptions, identify_recording};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Layouts, and whether a velocity is differentiated in them.
const LAYOUTS: [(&str, bool); 6] = [
    ("odom", false),
    ("pose_twist", false),
    ("pose_only", true),
    ("tf_imu", true),
    ("protobuf", false),
    ("ros1", false),
];

/// Header clocks: file-name suffix.
const CLOCKS: [(&str, &str); 3] = [("epoch", ""), ("zero", "_zero"), ("boot", "_boot")];

fn run(path: &Path, mapping: Option<PathBuf>) -> Result<Outcome, RunError> {
    let [(_, exact), _] = configs();
    identify_recording(
        path,
        &RunOptions {
            config: ConfigSource::Given {
                config: Box::new(exact),
                name: "exact".into(),
            },
            mapping,
            ..RunOptions::default()
        },
    )
}

fn lanes(o: &Outcome) -> Vec<[f64; 10]> {
    o.report
        .final_estimates
        .iter()
        .map(|r| {
            let v = r.parameters.values();
            std::array::from_fn(|k| v[k])
        })
        .collect()
}

fn grapple(args: &[&str], file: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grapple"))
        .args(args)
        .arg(file)
        .output()
        .unwrap()
}

/// Every frame the file names (`frame`, `parent->child`), from `inspect --json`.
fn named_frames(file: &Path) -> Vec<String> {
    let o = grapple(&["inspect", "--json"], file);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut out = Vec::new();
    for c in v["channels"].as_array().unwrap() {
        for f in c["frames"].as_array().unwrap() {
            out.extend(f.as_str().unwrap().split("->").map(str::to_owned));
        }
    }
    out
}

/// The suggested mapping of `file`, written next to it; checks that every frame it names
/// appears in the file.
fn suggested(file: &Path) -> PathBuf {
    let o = grapple(&["inspect", "--suggest-mapping"], file);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let m: grapple::io::mapping::Mapping = toml::from_str(&text).unwrap();
    let frames = named_frames(file);
    let b = m.base_source.clone().unwrap_or_default();
    let entries = [&m.base, &m.wrist, &m.contact];
    let mut named: Vec<&String> = [&b.base_frame, &b.world_frame]
        .into_iter()
        .flatten()
        .collect();
    for e in entries.into_iter().flatten() {
        named.extend(e.frame.iter().chain(e.child_frame.iter()));
    }
    for f in named {
        assert!(
            frames.contains(f),
            "{}: `{f}` is in no message: {text}",
            file.display()
        );
    }
    let path = file.with_extension("suggested.toml");
    std::fs::write(&path, &text).unwrap();
    path
}

#[test]
fn every_layout_under_every_clock_identifies_like_odometry() {
    let Some(dir) = files() else { return };
    let reference = run(&dir.join("odom.mcap"), None).unwrap();
    let (ref_lanes, ref_windows) = (lanes(&reference), reference.report.windows);
    assert!(ref_windows > 0 && !ref_lanes.is_empty());
    for (layout, differentiated) in LAYOUTS {
        let tol = if differentiated { 1e-6 } else { 1e-9 };
        for (clock, suffix) in CLOCKS {
            let file = dir.join(format!("{layout}{suffix}.mcap"));
            let map = suggested(&file);
            for (how, mapping) in [("no mapping", None), ("suggested", Some(map))] {
                let o =
                    run(&file, mapping).unwrap_or_else(|e| panic!("{layout} {clock} {how}: {e}"));
                let worst = lanes(&o)
                    .iter()
                    .zip(&ref_lanes)
                    .map(|(a, b)| rel10(a, b))
                    .fold(0.0, f64::max);
                eprintln!(
                    "{layout} {clock} {how}: {} windows (odometry {ref_windows}), max deviation {worst:.2e}",
                    o.report.windows
                );
                assert_eq!(o.report.windows, ref_windows, "{layout} {clock} {how}");
                assert_eq!(lanes(&o).len(), ref_lanes.len(), "{layout} {clock} {how}");
                assert!(worst < tol, "{layout} {clock} {how}: {worst:e}");
            }
        }
    }
}

/// `inspect` says which body frame it took and why, and each topic's header-to-log offset.
#[test]
fn inspect_names_the_body_frame_and_the_clocks() {
    let Some(dir) = files() else { return };
    let text = |f: &str| {
        let o = grapple(&["inspect"], &dir.join(f));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let t = text("pose_twist_zero.mcap");
    assert!(
        t.contains("base frame: `base` (the frame_id of the twist on /spacecraft/twist"),
        "{t}"
    );
    assert!(t.contains("log-stamp +17"), "{t}");
    let t = text("tf_imu_boot.mcap");
    assert!(
        t.contains("base frame: `base_link` (from the TF tree: the Imu's frame `imu_link`"),
        "{t}"
    );
    let t = text("odom.mcap");
    assert!(
        t.contains("base frame: `base_link` (the child_frame_id of the Odometry"),
        "{t}"
    );
    let t = text("pose_only_zero.mcap");
    assert!(t.contains("base frame: none named in the file"), "{t}");
    assert!(!t.contains("warning"), "{t}");
    let t = text("wrist_clock.mcap");
    assert!(
        t.contains(
            "warning: /wrist/wrench: header stamps on another clock than /spacecraft/odom's"
        ),
        "{t}"
    );
}

/// The run's error for `file` (no mapping), as one line, and the CLI's exit status and
/// `--json` reasons.
fn no_windows(file: &Path) -> (String, serde_json::Value) {
    let e = identify_recording(file, &RunOptions::default())
        .expect_err("identified")
        .to_string();
    assert!(!e.contains('\n'), "not one line: {e}");
    eprintln!("{e}");
    let o = grapple(&["identify", "--json"], file);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    (e, v["no_windows"].clone())
}

#[test]
fn a_role_on_another_clock_or_too_short_fails_naming_topic_and_numbers() {
    let Some(dir) = files() else { return };
    let (e, json) = no_windows(&dir.join("wrist_clock.mcap"));
    assert!(e.contains("no identification window could be formed: role wrist (/wrist/wrench): header stamps on another clock than the base's (/spacecraft/odom)"), "{e}");
    assert!(e.contains("set clock_offset_s = -17"), "{e}");
    assert!(e.contains("dropped: header stamp far from"), "{e}");
    assert_eq!(json["causes"].as_array().unwrap().len(), 1, "{json}");
    let wrist = &json["roles"][2];
    assert_eq!(wrist["role"], "wrist", "{json}");
    assert!(wrist["aligned"].as_u64().unwrap() < 10, "{json}");
    assert!(
        wrist["dropped"]["too late for the reorder window"]
            .as_u64()
            .unwrap()
            > 700,
        "{json}"
    );
    let (e, json) = no_windows(&dir.join("contact_short.mcap"));
    assert!(
        e.contains("role contact (/object/contact_wrench): never reached the window length 0.2 s: 21 samples at 0.000 .. 0.100 s"),
        "{e}"
    );
    assert_eq!(json["causes"].as_array().unwrap().len(), 1, "{json}");
    assert_eq!(json["roles"][3]["aligned"], 21, "{json}");
}

/// Writes `toml` next to the recordings and returns its path.
fn mapping(dir: &Path, name: &str, toml: &str) -> PathBuf {
    let p = dir.join(format!("{name}.map.toml"));
    std::fs::write(&p, toml).unwrap();
    p
}

/// A twist recorded in the world frame (rotated into the base frame by the pose's
/// attitude) and an Imu orientation as the attitude source (`attitude = "imu"`).
#[test]
fn a_world_twist_and_an_imu_attitude_identify_like_odometry() {
    let Some(dir) = files() else { return };
    let reference = lanes(&run(&dir.join("odom.mcap"), None).unwrap());
    let imu = "[base_source]\nkind = \"tf\"\nattitude = \"imu\"\n";
    for (file, map, tol) in [
        ("pose_twist_world", None, 1e-9),
        (
            "tf_imu_attitude",
            Some(mapping(dir, "imu_attitude", imu)),
            1e-6,
        ),
    ] {
        let o = run(&dir.join(format!("{file}.mcap")), map).unwrap_or_else(|e| panic!("{e}"));
        let worst = lanes(&o)
            .iter()
            .zip(&reference)
            .map(|(a, b)| rel10(a, b))
            .fold(0.0, f64::max);
        eprintln!(
            "{file}: {} windows, max deviation {worst:.2e}",
            o.report.windows
        );
        assert!(worst < tol, "{file}: {worst:e}");
    }
}

/// The mapping's `child_frame` is checked against every Odometry message.
#[test]
fn an_odometry_child_frame_other_than_the_mapping_s_is_an_error() {
    let Some(dir) = files() else { return };
    let map = "[base]\ntopic = \"/spacecraft/odom\"\nchild_frame = \"body\"\n";
    let e = run(&dir.join("odom.mcap"), Some(mapping(dir, "child", map)))
        .expect_err("identified")
        .to_string();
    assert!(!e.contains('\n'), "{e}");
    assert!(
        e.contains("/spacecraft/odom")
            && e.contains("child_frame_id `base_link`")
            && e.contains("`body`"),
        "{e}"
    );
}
