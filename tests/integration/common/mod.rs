//! Test helpers: simulate a scenario straight into aligned samples (no file in between),
//! for physics tests that must not depend on the I/O stack.

use grapple::align::{AlignedSample, TimedWrench};
use grapple::model::RobotModel;
use grapple::sim::scenario::Scenario;
use grapple::sim::sensors;
use grapple::telemetry::{BaseState, Payload, Role, Sample, Wrench};
use nalgebra::DVector;

/// Samples of one time being gathered: stamp, base, joints, wrist, contact.
type Pending = (
    u64,
    Option<BaseState>,
    Option<(DVector<f64>, DVector<f64>)>,
    Option<Wrench>,
    Option<Wrench>,
);

/// Runs `scenario` with all sensors at one rate and groups the measured (or truth) samples
/// of each time into an aligned sample.
pub fn aligned_samples(
    scenario: &Scenario,
    truth: &RobotModel,
    use_truth: bool,
) -> Vec<AlignedSample> {
    let mut out: Vec<AlignedSample> = Vec::new();
    let mut cur: Option<Pending> = None;
    let start = scenario.start_time_ns;
    let flush = |c: &mut Option<Pending>, out: &mut Vec<AlignedSample>| {
        if let Some((ns, Some(base), Some((p, v)), Some(w), Some(c))) = c.take() {
            let t = (ns - start) as f64 * 1e-9;
            out.push(AlignedSample {
                t,
                time_ns: ns,
                segment: 0,
                base,
                joint_position: p,
                joint_velocity: v,
                wrist: w,
                contact: c,
                raw_wrist: vec![TimedWrench { t, wrench: w }],
                raw_contact: vec![TimedWrench { t, wrench: c }],
            });
        }
    };
    sensors::run(
        scenario,
        truth,
        |s: Sample| -> Result<(), ()> {
            if s.channel.truth != use_truth || s.channel.role == Role::ObjectInertia {
                return Ok(());
            }
            if cur.as_ref().is_some_and(|c| c.0 != s.stamp_ns) {
                flush(&mut cur, &mut out);
            }
            let c = cur.get_or_insert((s.stamp_ns, None, None, None, None));
            match (s.channel.role, s.payload) {
                (Role::Base, Payload::Base(b)) => c.1 = Some(b),
                (Role::Joints, Payload::Joints(j)) => c.2 = Some((j.position, j.velocity)),
                (Role::Wrist, Payload::Wrench(w)) => c.3 = Some(w),
                (Role::Contact, Payload::Wrench(w)) => c.4 = Some(w),
                _ => {}
            }
            Ok(())
        },
        |_| {},
    )
    .unwrap();
    flush(&mut cur, &mut out);
    out
}

/// A Python (`GRAPPLE_PYTHON`, else the `.venv` that `.ci/run` creates) that imports every
/// module of `modules`. Without one the interop test is skipped with a notice, except under
/// `CI=true`, where it fails: CI must not pass an interop test it did not run.
pub fn python_with(modules: &[&str]) -> Option<std::path::PathBuf> {
    let p = std::env::var_os("GRAPPLE_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python")
        });
    let ok = std::process::Command::new(&p)
        .args(["-c", &format!("import {}", modules.join(", "))])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(p);
    }
    let why = format!(
        "no Python importing {} at {} (set GRAPPLE_PYTHON or run .ci/run)",
        modules.join(", "),
        p.display()
    );
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "CI=true but {why}"
    );
    eprintln!("skipping: {why}");
    None
}

/// Runs `grapple simulate ARGS -o DIR/NAME --quiet` (the built binary) and returns the
/// recording's path; fails the test with the binary's stderr if it fails.
pub fn simulate(dir: &std::path::Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
        .arg("simulate")
        .args(args)
        .arg("-o")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// The object of `model` as true parameters.
pub fn object_truth(model: &RobotModel) -> grapple::telemetry::InertialParameters {
    let o = &model.object;
    grapple::telemetry::InertialParameters {
        mass: o.mass,
        com: o.a,
        inertia: o.inertia,
    }
}

/// The tests' one feed, finish and summarise loop: identifies `samples` against the
/// analysis `model` with `cfg` (the library's [`grapple::run::identify_samples`]), every
/// row also to `sink`, the summary's errors against the model's object.
pub fn identify(
    model: &RobotModel,
    cfg: grapple::identify::IdentifyConfig,
    samples: impl IntoIterator<Item = AlignedSample>,
    sink: &mut dyn grapple::identify::Sink,
) -> grapple::run::Identified {
    let truth = object_truth(model);
    grapple::run::identify_samples(model.clone(), cfg, samples, sink, Some(&truth))
}

/// A sink that keeps every estimate and event row.
#[derive(Default)]
pub struct Rows {
    /// Every estimate, in order.
    pub estimates: Vec<grapple::identify::EstimateRow>,
    /// Every solver switch, in order.
    pub events: Vec<grapple::identify::EventRow>,
}

impl grapple::identify::Sink for Rows {
    fn estimate(&mut self, row: &grapple::identify::EstimateRow) {
        self.estimates.push(row.clone());
    }
    fn event(&mut self, row: &grapple::identify::EventRow) {
        self.events.push(row.clone());
    }
}

/// Simulates the still scenario (paper-3dof for 10 s, noise-free, the joints at rest, so
/// neither method's data identifies anything) into `dir/still.mcap`; returns its path.
pub fn simulate_still(dir: &std::path::Path) -> std::path::PathBuf {
    let scenario = still_scenario(dir);
    simulate(
        dir,
        "still.mcap",
        &["--scenario", scenario.to_str().unwrap()],
    )
}

/// Writes the still scenario's file into `dir`; returns its path.
fn still_scenario(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("still.toml");
    std::fs::write(
        &path,
        "name = \"still\"\nmodel = \"paper-3dof\"\nduration = 10.0\nnoise = \"none\"\n[trajectory]\namplitude = [0.0]\nfrequency = [0.5]\n",
    )
    .unwrap();
    path
}

/// Largest relative error of the mass, the centroid (relative to `|a_U|`) and the inertia
/// (relative to the largest principal moment) of `p` against `truth`.
pub fn worst_error(
    p: &grapple::identify::Parameters,
    truth: &grapple::telemetry::InertialParameters,
) -> [f64; 3] {
    let t = grapple::identify::Parameters::from_truth(truth).values();
    let v = p.values();
    let a_scale = truth.com.norm();
    let i_scale = truth.inertia.symmetric_eigen().eigenvalues.max();
    let m = ((v[0] - t[0]) / t[0]).abs();
    let a = (1..4)
        .map(|k| (v[k] - t[k]).abs() / a_scale)
        .fold(0.0, f64::max);
    let i = (4..10)
        .map(|k| (v[k] - t[k]).abs() / i_scale)
        .fold(0.0, f64::max);
    [m, a, i]
}

/// The grapple preset's contact LS error on `sc` (simulated from `truth`, identified
/// against the scenario's analysis model): `[mass %, worst centroid component mm, worst
/// inertia entry % of its value or of the largest principal moment]`.
pub fn paper_noise_error(truth: &RobotModel, sc: &grapple::sim::scenario::Scenario) -> [f64; 3] {
    use grapple::identify::{IdentifyConfig, Method, NullSink, Parameters, Preset};
    let model = match sc.errors_applied() {
        Some(e) => grapple::sim::scenario::analysis_model(truth, &e),
        None => truth.clone(),
    };
    let samples = aligned_samples(sc, truth, false);
    let mut cfg = IdentifyConfig::preset(Preset::Grapple);
    cfg.methods = vec![Method::Contact];
    cfg.estimators = vec![grapple::estimate::EstimatorKind::Ls];
    let report = identify(&model, cfg, samples, &mut NullSink).report;
    let t = Parameters::from_truth(&object_truth(truth)).values();
    let v = report.final_estimates[0].parameters.values();
    let largest = truth.object.inertia.symmetric_eigen().eigenvalues.max();
    let mass = 100.0 * ((v[0] - t[0]) / t[0]).abs();
    let centroid = 1e3 * (1..4).map(|k| (v[k] - t[k]).abs()).fold(0.0, f64::max);
    let inertia = (4..10)
        .map(|k| 100.0 * (v[k] - t[k]).abs() / t[k].abs().max(largest))
        .fold(0.0, f64::max);
    [mass, centroid, inertia]
}

/// Messages in the chunk that starts at byte `chunk_start` of the MCAP file `bytes`, by
/// the official `mcap` crate's summary and message indexes.
pub fn messages_in_chunk(bytes: &[u8], chunk_start: usize) -> usize {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let ci = summary
        .chunk_indexes
        .iter()
        .find(|c| c.chunk_start_offset == chunk_start as u64)
        .unwrap();
    summary
        .read_message_indexes(bytes, ci)
        .unwrap()
        .values()
        .map(Vec::len)
        .sum()
}
