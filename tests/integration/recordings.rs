//! The committed sample recordings: physics invariants from their recorded truth, exact
//! regeneration, and decoding by the official Python readers.

use crate::common;
use crate::common::true_model;

use grapple::align::{FileAlignOptions, align_file};
use grapple::kinematics::{forward, world_inertia};
use grapple::model::{ScenarioPreset, preset};
use grapple::sim::dynamics::total_momentum;
use grapple::sim::free_floating::FreeFloating;
use grapple::sim::scenario::Scenario;
use grapple::sim::sensors;
use grapple::sim::trajectory::CosineAcceleration;
use grapple::telemetry::Payload;
use nalgebra::Vector3;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn recording(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("recordings")
        .join(name)
}

/// Total momentum of the recorded truth, relative to the object's peak momentum.
fn momentum_ratio(path: &Path) -> (f64, f64) {
    let model = true_model(path);
    let opts = FileAlignOptions {
        truth: true,
        joint_names: model.joint_names(),
        ..Default::default()
    };
    let (mut worst_lin, mut worst_ang, mut peak_lin, mut peak_ang) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for s in align_file(path, opts).unwrap() {
        let s = s.unwrap();
        let k = forward(&model, &s.base, &s.joint_position, &s.joint_velocity);
        let p = total_momentum(&model, &k);
        worst_lin = worst_lin.max(p.fixed_rows::<3>(0).norm());
        worst_ang = worst_ang.max(p.fixed_rows::<3>(3).norm());
        let o = &k.object;
        let pu = o.com_velocity * model.object.mass;
        let lu = world_inertia(&o.rotation, &model.object.inertia) * o.angular_velocity
            + o.com.cross(&pu);
        peak_lin = peak_lin.max(pu.norm());
        peak_ang = peak_ang.max(lu.norm());
    }
    (worst_lin / peak_lin, worst_ang / peak_ang)
}

#[test]
fn recorded_truth_conserves_momentum() {
    let dir = tempfile::tempdir().unwrap();
    let seven = common::simulate(
        dir.path(),
        "clean7.mcap",
        &["--scenario", "paper-7dof", "--noise", "none"],
    );
    for path in [recording("paper-3dof-clean.mcap"), seven] {
        let (lin, ang) = momentum_ratio(&path);
        eprintln!(
            "{}: linear {lin:.2e}, angular {ang:.2e} of the object's peak momentum",
            path.display()
        );
        assert!(
            lin < 1e-9 && ang < 1e-9,
            "{}: {lin:e} {ang:e}",
            path.display()
        );
    }
}

#[test]
fn halving_the_integration_step_changes_the_final_attitude_by_under_1e9_rad() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        let h = Scenario::preset(p).max_step;
        let mut a = FreeFloating::new(preset(p), CosineAcceleration::default(), h);
        let mut b = FreeFloating::new(preset(p), CosineAcceleration::default(), h / 2.0);
        // At 99 s the joints are at their widest (at whole even seconds the retraced joint
        // path brings the base back to its start).
        let (qa, qb) = (
            a.state_at(99.0).base.orientation,
            b.state_at(99.0).base.orientation,
        );
        let d = qa.angle_to(&qb);
        eprintln!(
            "{p:?}: final attitude moved {d:.2e} rad (total rotation {:.3} rad)",
            qb.angle()
        );
        assert!(d < 1e-9, "{p:?}: {d:e}");
    }
}

/// Newton-Euler of the object and of link n, checked against central differences of the
/// recorded (truth) velocities. Central differences at h = 5 ms are accurate to about
/// h^2/6 |x'''|: for this 0.5 Hz motion with its harmonics that is ~1e-4 of the peak, so
/// the tolerance is 1e-3 of each signal's peak.
#[test]
fn recorded_wrenches_satisfy_newton_euler() {
    let path = recording("paper-3dof-clean.mcap");
    let model = true_model(&path);
    let opts = FileAlignOptions {
        truth: true,
        joint_names: model.joint_names(),
        ..Default::default()
    };
    let samples: Vec<_> = align_file(&path, opts)
        .unwrap()
        .map(|s| s.unwrap())
        .take(4001)
        .collect();
    let n = model.dof();
    let ks: Vec<_> = samples
        .iter()
        .map(|s| forward(&model, &s.base, &s.joint_position, &s.joint_velocity))
        .collect();
    let ang_u = |i: usize| {
        world_inertia(&ks[i].object.rotation, &model.object.inertia) * ks[i].object.angular_velocity
    };
    let ang_n = |i: usize| {
        world_inertia(&ks[i].bodies[n].rotation, &model.body(n).inertia)
            * ks[i].bodies[n].angular_velocity
    };
    let (mut ef, mut en, mut ew, mut pf, mut pn, mut pw) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 1..samples.len() - 1 {
        let h = samples[i + 1].t - samples[i - 1].t;
        let (k, s) = (&ks[i], &samples[i]);
        let ru = k.object.rotation;
        let rn = k.bodies[n].rotation;
        let f_u = ru * s.contact.force;
        let n_u = ru * s.contact.torque;
        let f_n = rn * s.wrist.force;
        let n_n = rn * s.wrist.torque;
        // Object: m a_U = f_U; d(I w)/dt = n_U - (R_U a) x f_U.
        let acc = (ks[i + 1].object.com_velocity - ks[i - 1].object.com_velocity) / h;
        ef = ef.max((acc * model.object.mass - f_u).norm());
        pf = pf.max(f_u.norm());
        let a_u = k.object.com - k.object.joint;
        en = en.max(((ang_u(i + 1) - ang_u(i - 1)) / h - (n_u - a_u.cross(&f_u))).norm());
        pn = pn.max(n_u.norm());
        // Link n: d(I_n w_n)/dt = n_n - a_n x f_n - n_U - b_n x f_U.
        let a_n = k.bodies[n].com - k.bodies[n].joint;
        let b_n = k.object.joint - k.bodies[n].com;
        let rhs: Vector3<f64> = n_n - a_n.cross(&f_n) - n_u - b_n.cross(&f_u);
        ew = ew.max(((ang_n(i + 1) - ang_n(i - 1)) / h - rhs).norm());
        pw = pw.max(n_n.norm());
        // Link n linear: m_n a_n = f_n - f_U.
        let acc_n = (ks[i + 1].bodies[n].com_velocity - ks[i - 1].bodies[n].com_velocity) / h;
        ef = ef.max((acc_n * model.body(n).mass - (f_n - f_u)).norm());
    }
    eprintln!(
        "Newton-Euler residuals: force {:.2e}, object torque {:.2e}, link torque {:.2e} (of peaks)",
        ef / pf,
        en / pn,
        ew / pw
    );
    assert!(
        ef < 1e-3 * pf && en < 1e-3 * pn && ew < 1e-3 * pw,
        "{ef} {en} {ew}"
    );
}

#[test]
fn regenerating_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let clean = common::simulate(
        dir.path(),
        "a.mcap",
        &["--scenario", "paper-3dof", "--noise", "none"],
    );
    assert!(
        std::fs::read(&clean).unwrap()
            == std::fs::read(recording("paper-3dof-clean.mcap")).unwrap()
    );
    let noisy = common::simulate(
        dir.path(),
        "b.mcap",
        &[
            "--scenario",
            "paper-7dof",
            "--noise",
            "paper",
            "--seed",
            "1",
        ],
    );
    assert!(std::fs::read(&noisy).unwrap() == std::fs::read(recording("paper-7dof.mcap")).unwrap());
}

/// The Panda sample's scenario file and its true model.
fn panda_scenario() -> (Scenario, grapple::model::RobotModel) {
    let text = std::fs::read_to_string(recording("panda-spacecraft.toml")).unwrap();
    let sc = Scenario::from_toml_str(&text).unwrap();
    let truth = grapple::sim::scenario::resolve_model(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(&sc.model)
            .to_str()
            .unwrap(),
        sc.object_link.as_deref(),
    )
    .unwrap()
    .model;
    (sc, truth)
}

/// The Panda sample regenerates byte for byte from its scenario file, and its contact
/// method (grapple preset, final LS estimate) finds the object within 0.5% in mass, 1 mm in
/// centroid and 2% in inertia (of the largest moment) from its 20 s of paper noise
/// (measured: 0.23%, 0.7 mm, 1.2%).
#[test]
fn panda_sample_regenerates_and_identifies() {
    let dir = tempfile::tempdir().unwrap();
    let again = common::simulate(
        dir.path(),
        "panda.mcap",
        &["--scenario", "recordings/panda-spacecraft.toml"],
    );
    let committed = recording("panda-spacecraft.mcap");
    assert!(std::fs::read(&again).unwrap() == std::fs::read(&committed).unwrap());
    let o = grapple::run::identify_recording(&committed, &Default::default()).unwrap();
    let (_, truth) = panda_scenario();
    let t = common::object_truth(&truth);
    let lane = o
        .report
        .final_estimates
        .iter()
        .find(|r| {
            r.method == grapple::identify::Method::Contact
                && r.estimator == grapple::estimate::EstimatorKind::Ls
        })
        .unwrap();
    let e = common::worst_error(&lane.parameters, &t);
    eprintln!("panda sample, contact {:?}: {e:?}", lane.estimator);
    assert!(
        e[0] < 5e-3 && e[1] * t.com.norm() < 1e-3 && e[2] < 2e-2,
        "{e:?}"
    );
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

/// The official readers decode every message of every committed recording; their counts
/// match what grapple writes, and the first 50 values per topic match a fresh simulation.
#[test]
fn python_reads_every_committed_recording() {
    let Some(py) = common::python_with(&["mcap_ros2.decoder"]) else {
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_mcap.py");
    let preset_scenario = |p: ScenarioPreset, noise: &str, seed: u64| {
        let mut sc = Scenario::preset(p);
        sc.noise = grapple::sim::noise::NoiseLevel::from_name(noise).unwrap();
        sc.seed = seed;
        (sc, preset(p))
    };
    for (file, (sc, truth)) in [
        (
            "paper-3dof.mcap",
            preset_scenario(ScenarioPreset::Paper3Dof, "paper", 1),
        ),
        (
            "paper-7dof.mcap",
            preset_scenario(ScenarioPreset::Paper7Dof, "paper", 1),
        ),
        (
            "paper-3dof-clean.mcap",
            preset_scenario(ScenarioPreset::Paper3Dof, "none", 0),
        ),
        ("panda-spacecraft.mcap", panda_scenario()),
    ] {
        let path = recording(file);
        let v = common::python_json(
            &py,
            [
                script.as_os_str(),
                "--max-per-topic".as_ref(),
                "50".as_ref(),
                path.as_os_str(),
            ],
        );
        let file_v = &v["files"][0];
        let mut expect: BTreeMap<String, Vec<Payload>> = BTreeMap::new();
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        sensors::run(
            &sc,
            &truth,
            |s| -> Result<(), ()> {
                let topic = grapple::io::topics::default_topic(s.channel).to_string();
                *counts.entry(topic.clone()).or_default() += 1;
                let e = expect.entry(topic).or_default();
                if e.len() < 50 {
                    e.push(s.payload);
                }
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        for (topic, n) in &counts {
            assert_eq!(
                file_v["topics"][topic]["count"].as_u64(),
                Some(*n),
                "{file} {topic}"
            );
        }
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for m in file_v["messages"].as_array().unwrap() {
            let topic = m["topic"].as_str().unwrap().to_string();
            let i = seen.entry(topic.clone()).or_default();
            let d = &m["data"];
            match &expect[&topic][*i] {
                Payload::Base(b) => {
                    let p = &d["pose"]["pose"];
                    assert_eq!(f(&p["position"]["x"]), b.position.x, "{file} {topic}");
                    assert_eq!(
                        f(&p["orientation"]["w"]),
                        b.orientation.w,
                        "{file} {topic} #{i} {b:?}"
                    );
                    assert_eq!(
                        f(&d["twist"]["twist"]["angular"]["z"]),
                        b.angular_velocity.z
                    );
                    assert_eq!(f(&d["twist"]["twist"]["linear"]["y"]), b.linear_velocity.y);
                }
                Payload::Joints(j) => {
                    let pos: Vec<f64> = d["position"].as_array().unwrap().iter().map(f).collect();
                    assert_eq!(pos, j.position.as_slice());
                }
                Payload::Wrench(w) => {
                    assert_eq!(f(&d["wrench"]["force"]["x"]), w.force.x, "{file} {topic}");
                    assert_eq!(f(&d["wrench"]["torque"]["z"]), w.torque.z);
                }
                Payload::Inertia(ip) => assert_eq!(f(&d["m"]), ip.mass),
            }
            *i += 1;
        }
        assert!(seen.values().all(|&c| c == 50 || c == 1), "{seen:?}");
    }
}

/// `simulate --noise-channels contact.force` (docs/design.md section 16), as the official
/// Python reader sees it: against the same seed without noise, only the measured contact
/// force differs (most of its messages), its torque and every other topic are bit for bit
/// the noise-free ones, and the scenario metadata says where the noise is.
#[test]
fn noise_on_one_channel_changes_that_channel_only_for_the_official_reader() {
    let Some(py) = common::python_with(&["mcap_ros2.decoder"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let simulate = |name: &str, extra: &[&str]| {
        let path = dir.path().join(name);
        let o = Command::new(env!("CARGO_BIN_EXE_grapple"))
            .args([
                "simulate",
                "--scenario",
                "paper-3dof",
                "--seed",
                "3",
                "--duration",
                "1",
            ])
            .args(extra)
            .arg("-o")
            .arg(&path)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        path
    };
    let noisy = simulate(
        "force.mcap",
        &["--noise", "paper", "--noise-channels", "contact.force"],
    );
    let clean = simulate("clean.mcap", &["--noise", "none"]);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_mcap.py");
    let v = common::python_json(
        &py,
        [
            script.as_os_str(),
            "--float-bits".as_ref(),
            noisy.as_os_str(),
            clean.as_os_str(),
        ],
    );
    let (a, b) = (&v["files"][0], &v["files"][1]);
    let scenario = a["metadata"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "grapple.scenario")
        .expect("scenario metadata");
    assert_eq!(scenario["metadata"]["noise"], "paper on contact.force");
    let by_topic = |f: &Value| {
        let mut m: BTreeMap<String, Vec<Value>> = BTreeMap::new();
        for msg in f["messages"].as_array().unwrap() {
            m.entry(msg["topic"].as_str().unwrap().to_string())
                .or_default()
                .push(msg["data"].clone());
        }
        m
    };
    let (a, b) = (by_topic(a), by_topic(b));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "the same topics"
    );
    for (topic, msgs) in &a {
        let other = &b[topic];
        assert_eq!(msgs.len(), other.len(), "{topic}");
        if topic != "/object/contact_wrench" {
            assert!(msgs == other, "{topic}: differs without noise on it");
            continue;
        }
        let differ = msgs
            .iter()
            .zip(other)
            .filter(|(x, y)| x["wrench"]["force"] != y["wrench"]["force"])
            .count();
        assert!(
            differ * 10 >= msgs.len() * 9,
            "{differ} of {} forces noisy",
            msgs.len()
        );
        for (x, y) in msgs.iter().zip(other) {
            assert_eq!(x["wrench"]["torque"], y["wrench"]["torque"], "{topic}");
        }
    }
}
