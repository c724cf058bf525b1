//! Test support shared by the workspace's integration tests (not a product crate): the
//! simulator straight into aligned samples (no file in between, for physics tests that
//! must not depend on the I/O stack), the feed-and-summarise loop, error measures and the
//! Python gate of the interop tests; with feature `mcap`, the official reader's chunk
//! message counts. The sink tests' synthetic run is `grapple-testkit-sink`, so that
//! nothing here depends on a sink.

#[cfg(feature = "mcap")]
mod chunks;

#[cfg(feature = "mcap")]
pub use chunks::messages_in_chunk;

use grapple_physics::model::RobotModel;
use grapple_physics::sim::scenario::Scenario;
use grapple_physics::sim::sensors;
use grapple_physics::telemetry::{
    AlignedSample, BaseState, Payload, Role, Sample, TimedWrench, Wrench,
};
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

/// The workspace's root folder (where `.ci/run` creates `.venv`).
pub fn workspace_root() -> &'static std::path::Path {
    std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Whether `ci` (the value of `CI`) means a CI run: any value but empty, `0` or `false`
/// (any case), as CI services set it (`true`, `1`, `yes`).
pub fn is_ci(ci: Option<&str>) -> bool {
    ci.is_some_and(|v| {
        let v = v.trim();
        !(v.is_empty() || v == "0" || v.eq_ignore_ascii_case("false"))
    })
}

/// A Python (`GRAPPLE_PYTHON`, else the `.venv` that `.ci/run` creates) that imports every
/// module of `modules`. Without one the interop test is skipped with a notice, except in
/// CI ([`is_ci`]), where it fails: CI must not pass an interop test it did not run.
pub fn python_with(modules: &[&str]) -> Option<std::path::PathBuf> {
    let p = std::env::var_os("GRAPPLE_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| workspace_root().join(".venv/bin/python"));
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
    let ci = std::env::var("CI").ok();
    assert!(
        !is_ci(ci.as_deref()),
        "CI={} but {why}",
        ci.unwrap_or_default()
    );
    eprintln!("skipping: {why}");
    None
}

/// The object of `model` as true parameters.
pub fn object_truth(model: &RobotModel) -> grapple_physics::telemetry::InertialParameters {
    let o = &model.object;
    grapple_physics::telemetry::InertialParameters {
        mass: o.mass,
        com: o.a,
        inertia: o.inertia,
    }
}

/// The tests' one feed, finish and summarise loop: identifies `samples` against the
/// analysis `model` with `cfg` (the library's [`grapple_physics::identify::session::identify_samples`]), every
/// row also to `sink`, the summary's errors against the model's object.
pub fn identify(
    model: &RobotModel,
    cfg: grapple_physics::identify::IdentifyConfig,
    samples: impl IntoIterator<Item = AlignedSample>,
    sink: &mut dyn grapple_physics::identify::Sink,
) -> grapple_physics::identify::session::Identified {
    let truth = object_truth(model);
    grapple_physics::identify::session::identify_samples(
        model.clone(),
        cfg,
        samples,
        sink,
        Some(&truth),
    )
}

/// A sink that keeps every estimate and event row.
#[derive(Default)]
pub struct Rows {
    /// Every estimate, in order.
    pub estimates: Vec<grapple_physics::identify::EstimateRow>,
    /// Every solver switch, in order.
    pub events: Vec<grapple_physics::identify::EventRow>,
}

impl grapple_physics::identify::Sink for Rows {
    fn estimate(&mut self, row: &grapple_physics::identify::EstimateRow) {
        self.estimates.push(row.clone());
    }
    fn event(&mut self, row: &grapple_physics::identify::EventRow) {
        self.events.push(row.clone());
    }
}

/// Largest relative error of the mass, the centroid (relative to `|a_U|`) and the inertia
/// (relative to the largest principal moment) of `p` against `truth`.
pub fn worst_error(
    p: &grapple_physics::identify::Parameters,
    truth: &grapple_physics::telemetry::InertialParameters,
) -> [f64; 3] {
    let t = grapple_physics::identify::Parameters::from_truth(truth).values();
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
pub fn paper_noise_error(
    truth: &RobotModel,
    sc: &grapple_physics::sim::scenario::Scenario,
) -> [f64; 3] {
    use grapple_physics::identify::{IdentifyConfig, Method, NullSink, Parameters, Preset};
    let model = sc.analysis_model(truth);
    let samples = aligned_samples(sc, truth, false);
    let mut cfg = IdentifyConfig::preset(Preset::Grapple);
    cfg.methods = vec![Method::Contact];
    cfg.estimators = vec![grapple_physics::estimate::EstimatorKind::Ls];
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

#[cfg(test)]
mod tests {
    use super::is_ci;

    /// Any value of `CI` but empty, `0` or `false` means CI; unset does not.
    #[test]
    fn ci_is_any_value_but_empty_zero_or_false() {
        for yes in ["true", "1", "yes", "TRUE", "woodpecker"] {
            assert!(is_ci(Some(yes)), "{yes}");
        }
        for no in [
            None,
            Some(""),
            Some("0"),
            Some("false"),
            Some("False"),
            Some(" "),
        ] {
            assert!(!is_ci(no), "{no:?}");
        }
    }
}
