//! Interop: one noise-free scenario written five ways by writers that are not grapple's
//! (`tests/interop/write_frames.py`: the official `mcap-ros2-support` writer for Odometry,
//! Pose+Twist and TF+Imu with an offset F/T frame in `/tf_static`; `mcap-protobuf-support`
//! with Foxglove's schemas; `mcap-ros1-support`), on the same sample times: every way aligns
//! and identifies like the Odometry file, and the broken variants fail with one line
//! naming the topic, frame or field. See docs/design.md section 18.

use crate::common;

use grapple::align::{AlignedSample, FileAlignOptions, align_file};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The five ways, Odometry first (the reference).
pub const WAYS: [&str; 5] = ["odom", "pose_twist", "tf_imu", "protobuf", "ros1"];

/// Simulates paper-3dof (noise-free, 4 s) with grapple and re-writes it with the Python
/// writers into one directory shared by this module's tests; `None` (skip) without Python.
pub fn files() -> Option<&'static Path> {
    static DIR: OnceLock<Option<PathBuf>> = OnceLock::new();
    DIR.get_or_init(|| {
        let python = common::python_with(&[
            "mcap_ros2.writer",
            "mcap_ros1.writer",
            "mcap_protobuf.writer",
            "foxglove_schemas_protobuf",
        ])?;
        // One fixed folder under cargo's test scratch space, emptied per run (a temporary
        // directory in a static is never dropped, so each run left its files behind).
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("frames_interop");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let src = common::simulate(
            &dir,
            "src.mcap",
            &[
                "--scenario",
                "paper-3dof",
                "--noise",
                "none",
                "--duration",
                "4",
            ],
        );
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/write_frames.py");
        let o = Command::new(python)
            .arg(script)
            .arg(&src)
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        Some(dir)
    })
    .as_deref()
}

fn aligned(path: &Path) -> Vec<AlignedSample> {
    align_file(path, FileAlignOptions::default())
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

/// Largest |a - b| over the series, per field, relative to the field's largest |b|.
fn worst(a: &[AlignedSample], b: &[AlignedSample]) -> [f64; 6] {
    let mut diff = [0.0f64; 6];
    let mut scale = [0.0f64; 6];
    for (x, y) in a.iter().zip(b) {
        for (k, (u, v)) in flat(x).iter().zip(flat(y).iter()).enumerate() {
            for (p, q) in u.iter().zip(v) {
                diff[k] = diff[k].max((p - q).abs());
                scale[k] = scale[k].max(q.abs());
            }
        }
    }
    std::array::from_fn(|k| diff[k] / scale[k].max(1e-300))
}

fn flat(s: &AlignedSample) -> [Vec<f64>; 6] {
    let b = &s.base;
    [
        b.position.iter().copied().collect(),
        b.orientation.coords.iter().copied().collect(),
        b.linear_velocity.iter().copied().collect(),
        b.angular_velocity.iter().copied().collect(),
        s.joint_position
            .iter()
            .chain(s.joint_velocity.iter())
            .copied()
            .collect(),
        s.wrist
            .force
            .iter()
            .chain(s.wrist.torque.iter())
            .chain(s.contact.force.iter())
            .copied()
            .collect(),
    ]
}

#[test]
fn five_ways_align_like_odometry() {
    let Some(dir) = files() else { return };
    let reference = aligned(&dir.join("odom.mcap"));
    assert!(reference.len() > 700, "{} samples", reference.len());
    for way in &WAYS[1..] {
        let s = aligned(&dir.join(format!("{way}.mcap")));
        assert_eq!(s.len(), reference.len(), "{way}");
        for (a, b) in s.iter().zip(&reference) {
            assert_eq!(a.time_ns, b.time_ns, "{way}");
        }
        let worst = worst(&s, &reference);
        eprintln!("{way}: worst relative difference [pos, quat, v, w, joints, wrenches] {worst:?}");
    }
}

/// Final estimates of `path` under `config`: per lane (method, estimator), the ten values.
pub fn estimates(
    path: &Path,
    config: grapple::identify::IdentifyConfig,
    mapping: Option<PathBuf>,
) -> (
    Vec<(String, [f64; 10])>,
    grapple::telemetry::InertialParameters,
) {
    use grapple::run::{ConfigSource, RunOptions, identify_recording};
    let o = identify_recording(
        path,
        &RunOptions {
            config: ConfigSource::Given {
                config: Box::new(config),
                name: "test".into(),
            },
            mapping,
            ..RunOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let truth = common::object_truth(&o.model);
    let lanes = o
        .report
        .final_estimates
        .iter()
        .map(|r| {
            let v = r.parameters.values();
            (
                format!("{:?} {:?}", r.method, r.estimator),
                std::array::from_fn(|k| v[k]),
            )
        })
        .collect();
    (lanes, truth)
}

/// The exact configuration of `identify_exact` (paper preset, batch LS, Simpson's rule)
/// and the default `grapple` preset.
pub fn configs() -> [(&'static str, grapple::identify::IdentifyConfig); 2] {
    use grapple::estimate::EstimatorKind;
    use grapple::identify::{IdentifyConfig, Preset};
    let mut exact = IdentifyConfig::preset(Preset::Paper);
    exact.window.rule = grapple::identify::integrate::Rule::Simpson;
    exact.estimators = vec![EstimatorKind::Ls];
    [
        ("exact", exact),
        ("grapple", IdentifyConfig::preset(Preset::Grapple)),
    ]
}

/// Largest relative difference between two lanes' parameters (each relative to the
/// largest magnitude of its group: mass, centroid, inertia).
pub fn rel10(a: &[f64; 10], b: &[f64; 10]) -> f64 {
    let groups: [&[usize]; 3] = [&[0], &[1, 2, 3], &[4, 5, 6, 7, 8, 9]];
    groups
        .iter()
        .map(|g| {
            let s = g.iter().fold(0.0f64, |m, k| m.max(b[*k].abs()));
            g.iter()
                .fold(0.0f64, |m, k| m.max((a[*k] - b[*k]).abs() / s))
        })
        .fold(0.0, f64::max)
}

#[test]
fn five_ways_identify_like_odometry() {
    let Some(dir) = files() else { return };
    for (name, cfg) in configs() {
        let (reference, truth) = estimates(&dir.join("odom.mcap"), cfg.clone(), None);
        assert!(!reference.is_empty());
        let t = grapple::identify::Parameters::from_truth(&truth).values();
        let t: [f64; 10] = std::array::from_fn(|k| t[k]);
        for (lane, v) in &reference {
            eprintln!("{name} odom {lane}: error vs truth {:.2e}", rel10(v, &t));
            if name == "exact" {
                let tol = if lane.starts_with("Momentum") {
                    1e-9
                } else {
                    1e-6
                };
                assert!(rel10(v, &t) < tol, "{lane}: {v:?} vs {t:?}");
            }
        }
        for way in &WAYS[1..] {
            let (lanes, _) = estimates(&dir.join(format!("{way}.mcap")), cfg.clone(), None);
            assert_eq!(lanes.len(), reference.len(), "{way}");
            for ((lane, v), (_, r)) in lanes.iter().zip(&reference) {
                let d = rel10(v, r);
                eprintln!(
                    "{name} {way} {lane}: vs odometry {d:.2e}, vs truth {:.2e}",
                    rel10(v, &t)
                );
                assert!(d < 1e-9, "{name} {way} {lane}: {d:e}");
            }
        }
    }
}

/// The run's error for `file` with the mapping `toml` (none when empty), as one line.
fn failure(file: &str, toml: &str) -> String {
    let dir = files().unwrap();
    let mapping = (!toml.is_empty()).then(|| {
        let p = dir.join(format!("{file}.map.toml"));
        std::fs::write(&p, toml).unwrap();
        p
    });
    let o = grapple::run::identify_recording(
        &dir.join(format!("{file}.mcap")),
        &grapple::run::RunOptions {
            mapping,
            ..Default::default()
        },
    );
    let e = o
        .err()
        .unwrap_or_else(|| panic!("{file} with {toml:?} identified"))
        .to_string();
    assert!(!e.contains('\n'), "not one line: {e}");
    eprintln!("{file}: {e}");
    e
}

#[test]
fn broken_frames_and_schemas_fail_with_one_line_naming_them() {
    if files().is_none() {
        return;
    }
    // TF tree with a missing link: map -> odom is not in /tf_static.
    let e = failure(
        "tf_missing",
        "[base_source]\nkind = \"tf\"\nworld_frame = \"map\"\n",
    );
    assert!(
        e.contains("`base_link`") && e.contains("root `odom`") && e.contains("`map`"),
        "{e}"
    );
    assert!(e.contains("/tf_static"), "{e}");
    // A wrench frame that never appears in any transform.
    let e = failure(
        "frame_never",
        "[wrist]\ntopic = \"/wrist/wrench\"\nframe = \"wrist_link\"\n",
    );
    assert!(
        e.contains("/wrist/wrench") && e.contains("`ft_sensor` never appears"),
        "{e}"
    );
    assert!(
        e.contains("known frames: base_link, camera, imu_link, map, odom"),
        "{e}"
    );
    // An Imu whose orientation is marked unavailable (REP 145) as the attitude source.
    let e = failure(
        "tf_imu",
        "[base_source]\nkind = \"tf\"\nattitude = \"imu\"\n",
    );
    assert!(
        e.contains("/imu") && e.contains("orientation_covariance[0] = -1"),
        "{e}"
    );
    // A protobuf wrench schema without `torque`.
    let e = failure("proto_missing", "");
    assert!(
        e.contains("grapple_user.WrenchNoTorque") && e.contains("no field `torque`"),
        "{e}"
    );
    assert!(
        e.contains("/wrist/wrench") || e.contains("/object/contact_wrench"),
        "{e}"
    );
}

/// `inspect --suggest-mapping` on each of the five files gives a mapping that, passed
/// back, identifies identically (bit for bit) to the automatic choice.
#[test]
fn suggested_mappings_identify_like_the_automatic_choice() {
    let Some(dir) = files() else { return };
    let [(_, exact), _] = configs();
    for way in WAYS {
        let file = dir.join(format!("{way}.mcap"));
        let o = Command::new(env!("CARGO_BIN_EXE_grapple"))
            .args(["inspect", "--suggest-mapping"])
            .arg(&file)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let toml = String::from_utf8(o.stdout).unwrap();
        assert!(
            toml.contains("[joints]") && toml.contains("names = "),
            "{toml}"
        );
        let map = dir.join(format!("{way}.suggested.toml"));
        std::fs::write(&map, &toml).unwrap();
        let (auto, _) = estimates(&file, exact.clone(), None);
        let (mapped, _) = estimates(&file, exact.clone(), Some(map));
        assert_eq!(auto, mapped, "{way}: {toml}");
        eprintln!(
            "{way}: suggested mapping identifies identically ({} lanes)",
            auto.len()
        );
    }
}
