//! Synthetic rows for the sink tests (the `grapple-testkit-sink` crate): aligned samples,
//! estimates that converge to the truth, switching events, identifiability, a run report;
//! no simulator, no CLI.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::estimate::{Solver, SwitchCriterion, SwitchEvent};
use grapple_physics::identify::condition::Rejected;
use grapple_physics::identify::summary::SummaryBuilder;
use grapple_physics::identify::{
    EstimateRow, EventRow, IdentifiabilityRow, IdentifyConfig, IllConditioned, Method, Parameters,
    Preset as IdPreset, RunReport, Sink, SummaryRow,
};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::telemetry::{AlignedSample, TimedWrench};
use grapple_physics::telemetry::{BaseState, InertialParameters, Wrench};
use grapple_sink::RunInfo;
use nalgebra::{DVector, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

/// Lanes of the synthetic run.
pub const LANES: [(Method, EstimatorKind); 4] = [
    (Method::Contact, EstimatorKind::Rls),
    (Method::Contact, EstimatorKind::RlsApsa),
    (Method::Momentum, EstimatorKind::Rls),
    (Method::Momentum, EstimatorKind::RlsApsa),
];

/// The 3-DOF preset's object as truth.
pub fn truth() -> InertialParameters {
    let o = preset(ScenarioPreset::Paper3Dof).object;
    InertialParameters {
        mass: o.mass,
        com: o.a,
        inertia: o.inertia,
    }
}

/// A run info for `name`.
pub fn info(name: &str) -> RunInfo {
    let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
    cfg.estimators = vec![EstimatorKind::Rls, EstimatorKind::RlsApsa];
    RunInfo {
        scenario: BTreeMap::from([
            ("seed".to_string(), "7".to_string()),
            ("noise".to_string(), "paper".to_string()),
        ]),
        truth: Some(truth()),
        ..RunInfo::new(
            &Path::new("/data").join(format!("{name}.mcap")),
            preset(ScenarioPreset::Paper3Dof),
            "paper",
            &cfg,
        )
    }
}

/// Aligned sample `i` (200 Hz).
pub fn sample(i: usize) -> AlignedSample {
    let t = i as f64 * 0.005;
    let w = Wrench {
        force: Vector3::new(t.sin(), 0.5, -1.0),
        torque: Vector3::new(0.1, t.cos(), 0.0),
    };
    AlignedSample {
        t,
        time_ns: 1_700_000_000_000_000_000 + (i as u64) * 5_000_000,
        segment: i / 5000,
        base: BaseState {
            position: Vector3::new(0.01 * t, 0.0, 0.0),
            orientation: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.001 * t),
            linear_velocity: Vector3::new(0.01, 0.0, 0.0),
            angular_velocity: Vector3::new(0.0, 0.0, 0.001),
        },
        joint_position: DVector::from_vec(vec![t, -t, 0.5 * t]),
        joint_velocity: DVector::from_vec(vec![1.0, -1.0, 0.5]),
        wrist: w,
        contact: w,
        raw_wrist: vec![TimedWrench { t, wrench: w }],
        raw_contact: vec![TimedWrench { t, wrench: w }],
    }
}

/// The estimate of lane `lane` after window `k` (window end `t`).
pub fn estimate(k: u64, t: f64, lane: usize) -> EstimateRow {
    let (method, estimator) = LANES[lane];
    let tr = truth();
    let bias = if method == Method::Momentum {
        0.1
    } else {
        0.02
    };
    let f = 1.0 + bias + 2.0 * (-t / 3.0).exp() * (1.0 + lane as f64 * 0.1) * (t * 3.0).cos();
    let i = grapple_physics::model::inertia_to_vector(&tr.inertia) * f;
    let parameters = Parameters::new(
        if k == 0 { -1.0 } else { 1.0 / (tr.mass * f) },
        tr.com * f,
        &i,
    );
    let switched = estimator == EstimatorKind::RlsApsa && t >= 2.0;
    let solver = if switched { Solver::Apsa } else { Solver::Rls };
    let (physical, physical_reason) = parameters.physical();
    EstimateRow {
        t,
        window: k,
        method,
        estimator,
        physical,
        physical_reason,
        parameters,
        solver_step1: solver,
        solver_step2: solver,
        residual_step1: 1e-3 * (1.0 + (-t).exp() * 100.0),
        residual_step2: 1e-2 * (1.0 + (-t).exp() * 100.0),
    }
}

/// Feeds `samples` aligned samples and, every 20 samples (0.1 s), one window: identifiability
/// of both methods, the estimate of every lane, and a switch of each hybrid lane at 2 s.
/// Returns the number of windows. `pause` is called after every sample.
pub fn feed(sink: &mut dyn Sink, samples: usize, mut pause: impl FnMut(usize)) -> u64 {
    let mut k = 0u64;
    for i in 0..samples {
        let s = sample(i);
        sink.aligned(&s);
        if i > 0 && i % 20 == 0 {
            for m in [Method::Contact, Method::Momentum] {
                let condition = 1e3 * (1.0 + (-s.t).exp() * 1e6);
                sink.identifiability(&IdentifiabilityRow {
                    t: s.t,
                    method: m,
                    condition,
                    ill_conditioned: condition > 1e8,
                });
            }
            for (lane, &(method, estimator)) in LANES.iter().enumerate() {
                if estimator == EstimatorKind::RlsApsa && (s.t - 2.0).abs() < 1e-9 {
                    for step in [1, 2] {
                        let event = SwitchEvent {
                            t: s.t,
                            from: Solver::Rls,
                            to: Solver::Apsa,
                            criterion: SwitchCriterion::EstimateChange,
                            threshold: 5e-4,
                            value: 1e-4,
                            update_index: k,
                        };
                        sink.event(&EventRow {
                            method,
                            estimator,
                            step,
                            event,
                        });
                    }
                }
                sink.estimate(&estimate(k, s.t, lane));
            }
            k += 1;
        }
        pause(i);
    }
    k
}

/// Expected event rows of [`feed`]: 2 hybrid lanes x 2 steps when it reaches 2 s, and one
/// row per raw change of each lane's physical verdict and each method's conditioning
/// verdict (the same rows through `grapple_sink::verdicts::Dwell`).
pub fn expected_events(samples: usize) -> usize {
    use grapple_sink::verdicts::{Dwell, Output};
    let switches = if samples > 400 { 4 } else { 0 };
    let mut physical = vec![Dwell::default(); LANES.len()];
    let mut conditioning = vec![Dwell::default(); 2];
    let mut raw = 0;
    let mut count = |outs: Vec<Output>| {
        raw += outs.iter().filter(|o| matches!(o, Output::Raw(_))).count();
    };
    for (k, i) in (20..samples).step_by(20).enumerate() {
        let k = k as u64;
        let t = sample(i).t;
        let condition = 1e3 * (1.0 + (-t).exp() * 1e6);
        for d in &mut conditioning {
            count(d.push(t, condition > 1e8));
        }
        for (lane, d) in physical.iter_mut().enumerate() {
            let e = estimate(k, t, lane);
            count(d.push(t, e.physical == grapple_physics::identify::Physical::Yes));
        }
    }
    let finished = physical
        .iter_mut()
        .chain(conditioning.iter_mut())
        .filter_map(Dwell::finish)
        .count();
    switches + raw + finished
}

/// A run report with two rejections and one ill-conditioned stretch.
pub fn report(windows: u64) -> RunReport {
    RunReport {
        windows,
        windows_skipped: 1,
        rejected_counts: BTreeMap::from([("base.angular_velocity".to_string(), 2)]),
        rejected: vec![
            Rejected {
                channel: "base.angular_velocity",
                t: 30.0,
                time_ns: 1_700_000_030_000_000_000,
                score: 12.5,
            },
            Rejected {
                channel: "base.angular_velocity",
                t: 35.0,
                time_ns: 1_700_000_035_000_000_000,
                score: 8.0,
            },
        ],
        ill_conditioned: vec![IllConditioned {
            method: Method::Momentum,
            from: 0.0,
            to: 0.4,
            worst: 1e9,
        }],
        final_estimates: Vec::new(),
        uncertainty: Vec::new(),
        spacecraft_model: Vec::new(),
        bias_compensation: Vec::new(),
        omitted_lanes: Vec::new(),
    }
}

/// Summary rows of [`feed`]'s estimates (a [`SummaryBuilder`] over the last 1 s).
pub fn summary(samples: usize) -> Vec<SummaryRow> {
    let mut b = SummaryBuilder::new(1.0);
    let windows = feed(&mut b, samples, |_| {});
    b.finish(Some(&truth()), &report(windows))
}

pub use grapple_physics::identify::Fanout as Tee;

/// Exports a synthetic run of `samples` samples into `dir` (Parquet tables, and the report
/// when `report_dir` is given). Returns the windows.
pub fn export(
    dir: &Path,
    name: &str,
    samples: usize,
    batch_rows: usize,
    report_dir: Option<&Path>,
) -> Result<u64, String> {
    use grapple_sink::parquet::{ParquetOptions, ParquetSink};
    use grapple_sink::report::{ReportSeries, write_report};
    let info = info(name);
    let mut pq = ParquetSink::create_with(
        dir,
        &info,
        ParquetOptions {
            batch_rows,
            zstd_level: 3,
        },
    )
    .map_err(|e| e.to_string())?;
    let mut series = ReportSeries::default();
    let mut summary = SummaryBuilder::new(1.0);
    let windows = feed(
        &mut Tee(vec![&mut pq, &mut series, &mut summary]),
        samples,
        |_| {},
    );
    let report = report(windows);
    let rows = summary.finish(info.truth.as_ref(), &report);
    let results = grapple_sink::RunResults {
        summary: &rows,
        report: &report,
        align_report: "aligned: synthetic".into(),
        topics: BTreeMap::from([("base".to_string(), "/sc/odom".to_string())]),
        lost: &[],
        stopped_at: None,
    };
    pq.finish(&results).map_err(|e| e.to_string())?;
    if let Some(r) = report_dir {
        write_report(r, &info, &results, &series).map_err(|e| e.to_string())?;
    }
    Ok(windows)
}
