//! Pinocchio as the referee for vendor URDFs (docs/design.md section 2, general chain):
//! Panda, UR5, Kinova Jaco 2 and Unitree Z1 from example-robot-data, each mounted on a
//! spacecraft by a rotated fixed joint with a grasped object (`recordings/models/
//! ARM-spacecraft.urdf`, made by `tests/interop/pinocchio_ref.py compose`). At random
//! joint states and base poses and twists, grapple's body and frame poses, total momentum
//! and zero-momentum base twist agree with `pinocchio.buildModelFromUrdf(...,
//! JointModelFreeFlyer())` to 1e-10 relative; a noise-free grapple simulation keeps
//! Pinocchio's total momentum at zero to 1e-9 of the arm's own.

use crate::common;

use grapple::kinematics::{BaseState, forward};
use grapple::model::{FrameBody, LoadOptions, RobotModel, load_model_with};
use grapple::sim::dynamics::{total_momentum, zero_momentum_base_twist};
use grapple::sim::trajectory::JointMotion;
use nalgebra::{DVector, Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// The arms checked.
pub const ARMS: [&str; 4] = ["panda", "ur5", "kinova", "z1"];

/// The committed composite description of `arm`.
pub fn urdf(arm: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("recordings/models/{arm}-spacecraft.urdf"))
}

/// The model of `arm` with the object link `object`.
pub fn model(arm: &str) -> RobotModel {
    let options = LoadOptions {
        object_link: Some("object".into()),
        ..Default::default()
    };
    load_model_with(&urdf(arm), &options).unwrap().model
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/pinocchio_ref.py")
}

fn run_python(python: &Path, args: &[&std::ffi::OsStr]) -> Value {
    let o = std::process::Command::new(python)
        .arg(script())
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn vec3(v: &Value) -> Vector3<f64> {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn mat3(v: &Value) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

/// A random state: base pose and twist, joint angles in [-pi, pi], rates in [-1, 1].
struct State {
    base: BaseState,
    theta: DVector<f64>,
    rate: DVector<f64>,
}

fn random_states(n: usize, count: usize, seed: u64) -> Vec<State> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut v = |s: f64| {
        Vector3::new(
            s * rng.random_range(-1.0..1.0),
            s * rng.random_range(-1.0..1.0),
            s * rng.random_range(-1.0..1.0),
        )
    };
    (0..count)
        .map(|_| {
            let base = BaseState {
                position: v(2.0),
                orientation: UnitQuaternion::from_scaled_axis(v(2.0)),
                linear_velocity: v(0.3),
                angular_velocity: v(0.2),
            };
            let theta = DVector::from_iterator(n, (0..n).map(|_| v(std::f64::consts::PI).x));
            let rate = DVector::from_iterator(n, (0..n).map(|_| v(1.0).y));
            State { base, theta, rate }
        })
        .collect()
}

/// World poses of every body, the object and every named frame: (name, R, origin).
fn poses(m: &RobotModel, s: &State) -> Vec<(String, Matrix3<f64>, Vector3<f64>)> {
    let k = forward(m, &s.base, &s.theta, &s.rate);
    let mut out: Vec<_> = k
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| (m.body(i).name.clone(), b.rotation, b.joint))
        .collect();
    out.push((m.object.name.clone(), k.object.rotation, k.object.joint));
    for f in &m.frames {
        let (r, p) = match f.body {
            FrameBody::Chain(i) => (k.bodies[i].rotation, k.bodies[i].joint),
            FrameBody::Object => (k.object.rotation, k.object.joint),
        };
        out.push((
            f.name.clone(),
            r * f.placement.rotation.matrix(),
            p + r * f.placement.translation,
        ));
    }
    out
}

/// Worst relative differences against Pinocchio: [pose, linear momentum, angular
/// momentum, zero-momentum twist].
fn compare(python: &Path, arm: &str, dir: &Path) -> [f64; 4] {
    let m = model(arm);
    let states = random_states(m.dof(), 20, 11);
    let names: Vec<String> = poses(&m, &states[0]).into_iter().map(|p| p.0).collect();
    let spec = json!({
        "links": names,
        "states": states.iter().map(|s| {
            let q = s.base.orientation.quaternion();
            json!({
                "base": {
                    "position": [s.base.position.x, s.base.position.y, s.base.position.z],
                    "quaternion_xyzw": [q.i, q.j, q.k, q.w],
                    "linear": s.base.linear_velocity.as_slice(),
                    "angular": s.base.angular_velocity.as_slice(),
                },
                "q": m.joint_names().iter().zip(s.theta.iter()).map(|(n, x)| (n.clone(), json!(x))).collect::<serde_json::Map<_, _>>(),
                "qdot": m.joint_names().iter().zip(s.rate.iter()).map(|(n, x)| (n.clone(), json!(x))).collect::<serde_json::Map<_, _>>(),
            })
        }).collect::<Vec<_>>(),
    });
    let path = dir.join(format!("{arm}-states.json"));
    std::fs::write(&path, spec.to_string()).unwrap();
    let reference = run_python(
        python,
        &[
            "reference".as_ref(),
            urdf(arm).as_os_str(),
            path.as_os_str(),
        ],
    );
    let mut worst = [0.0f64; 4];
    for (s, r) in states.iter().zip(reference["states"].as_array().unwrap()) {
        let rel_mass = (m.total_mass() - r["mass"].as_f64().unwrap()).abs() / m.total_mass();
        assert!(rel_mass < 1e-12, "{arm}: mass {rel_mass:e}");
        for (name, rot, p) in poses(&m, s) {
            let pr = &r["poses"][&name];
            let dr = (rot - mat3(&pr["rotation"])).abs().max();
            let dp = (p - vec3(&pr["translation"])).norm() / p.norm().max(1.0);
            worst[0] = worst[0].max(dr).max(dp);
        }
        let k = forward(&m, &s.base, &s.theta, &s.rate);
        let h = total_momentum(&m, &k);
        let (lin, ang) = (vec3(&r["linear"]), vec3(&r["angular"]));
        worst[1] = worst[1].max((h.fixed_rows::<3>(0) - lin).norm() / lin.norm());
        worst[2] = worst[2].max((h.fixed_rows::<3>(3) - ang).norm() / ang.norm());
        let motion = JointMotion {
            position: s.theta.clone(),
            velocity: s.rate.clone(),
            acceleration: DVector::zeros(m.dof()),
        };
        let (v, w) = zero_momentum_base_twist(&m, &motion);
        let (vr, wr) = (
            vec3(&r["zero_twist_linear"]),
            vec3(&r["zero_twist_angular"]),
        );
        let scale = (vr.norm_squared() + wr.norm_squared()).sqrt();
        let d = ((v - vr).norm_squared() + (w - wr).norm_squared()).sqrt();
        worst[3] = worst[3].max(d / scale);
    }
    worst
}

#[test]
fn poses_momentum_and_zero_momentum_twist_match_pinocchio() {
    let Some(python) = common::python_with(&["pinocchio", "numpy"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for arm in ARMS {
        let w = compare(&python, arm, dir.path());
        eprintln!(
            "{arm}: worst relative difference to Pinocchio: poses {:.1e}, linear momentum {:.1e}, angular momentum {:.1e}, zero-momentum twist {:.1e}",
            w[0], w[1], w[2], w[3]
        );
        assert!(w.iter().all(|x| *x < 1e-10), "{arm}: {w:?}");
    }
}

/// A noise-free recording of each arm (4 s at 100 Hz): at every sample, Pinocchio's total
/// momentum from the recorded base odometry and joint states is under 1e-9 of the arm's
/// own momentum (the same joint rates with the base still).
#[test]
fn noise_free_simulation_keeps_pinocchios_momentum_at_zero() {
    let Some(python) = common::python_with(&["pinocchio", "numpy", "mcap_ros2"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for arm in ARMS {
        let scenario = dir.path().join(format!("{arm}.toml"));
        std::fs::write(
            &scenario,
            format!(
                "name = \"{arm}\"\nmodel = {:?}\nobject_link = \"object\"\nduration = 4.0\n\
                 sample_period = 0.01\nnoise = \"none\"\n",
                urdf(arm).display().to_string()
            ),
        )
        .unwrap();
        let rec = common::simulate(
            dir.path(),
            &format!("{arm}.mcap"),
            &["--scenario", scenario.to_str().unwrap()],
        );
        let r = run_python(
            &python,
            &[
                "sim-momentum".as_ref(),
                urdf(arm).as_os_str(),
                rec.as_os_str(),
            ],
        );
        let worst = r["worst_ratio"].as_f64().unwrap();
        eprintln!(
            "{arm}: {} samples, Pinocchio's total momentum at most {worst:.1e} of the arm's own (up to {:.3} in SI units)",
            r["samples"], r["largest_arm_momentum"]
        );
        assert!(r["samples"].as_u64().unwrap() >= 400, "{r}");
        assert!(worst < 1e-9, "{arm}: {worst:e}");
    }
}

/// The committed composites are exactly what the compose step makes from the installed
/// example-robot-data (so they are the vendors' files, unchanged, plus the mount and the
/// object).
#[test]
fn committed_composites_are_the_vendor_files_plus_mount_and_object() {
    let Some(python) = common::python_with(&["pinocchio"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for arm in ARMS {
        let out = dir.path().join(format!("{arm}.urdf"));
        run_python(
            &python,
            &["compose".as_ref(), arm.as_ref(), out.as_os_str()],
        );
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            std::fs::read_to_string(urdf(arm)).unwrap(),
            "{arm}"
        );
    }
}
