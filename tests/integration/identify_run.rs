//! The library's whole run, `grapple::run::identify_recording`, on recordings: the grapple
//! preset's accuracy under the paper's noise (both presets, three seeds), a recording
//! without joint motion, a configuration repeated from the report, a stretch of a
//! recording, and the two-thread run against the one-thread run, bit for bit.

use crate::common;

use grapple::estimate::EstimatorKind;
use grapple::identify::{Method, Physical, Preset, SummaryRow};
use grapple::run::{ConfigSource, Outcome, RunError, RunOptions, Sinks, identify_recording};
use std::path::{Path, PathBuf};

fn recording(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("recordings")
        .join(name)
}

fn identify(path: &Path, options: &RunOptions) -> Outcome {
    identify_recording(path, options).unwrap_or_else(|e| panic!("{e}"))
}

/// The summary row of one parameter of one lane.
fn row<'a>(o: &'a Outcome, method: Method, estimator: EstimatorKind, p: &str) -> &'a SummaryRow {
    o.summary
        .iter()
        .find(|r| r.method == method && r.estimator == estimator && r.parameter == p)
        .unwrap_or_else(|| panic!("no row {method:?} {estimator:?} {p}"))
}

/// Error of one parameter of one lane: (percent, absolute).
fn error(o: &Outcome, method: Method, estimator: EstimatorKind, p: &str) -> (f64, f64) {
    let r = row(o, method, estimator, p);
    (r.error_percent.unwrap(), r.error_abs.unwrap())
}

#[test]
fn grapple_preset_meets_its_accuracy_under_paper_noise() {
    let dir = tempfile::tempdir().unwrap();
    let (mut covered, mut intervals) = (0, 0);
    for scenario in ["paper-3dof", "paper-7dof"] {
        for seed in ["1", "2", "3"] {
            let path = common::simulate(
                dir.path(),
                &format!("{scenario}-{seed}.mcap"),
                &["--scenario", scenario, "--noise", "paper", "--seed", seed],
            );
            let o = identify(&path, &RunOptions::default());
            let e = |p: &str| error(&o, Method::Contact, EstimatorKind::Ls, p);
            let m = |p: &str| error(&o, Method::Momentum, EstimatorKind::Ls, p);
            eprintln!(
                "{scenario} seed {seed}: contact ls m {:+.3}%, a [{:+.2} {:+.2} {:+.2}] mm, Ixx {:+.2}% Iyy {:+.2}% Izz {:+.2}%; momentum ls m {:+.2}% Ixx {:+.1}%",
                e("m").0,
                1e3 * e("ax").1,
                1e3 * e("ay").1,
                1e3 * e("az").1,
                e("Ixx").0,
                e("Iyy").0,
                e("Izz").0,
                m("m").0,
                m("Ixx").0
            );
            // A physical body (or, for the 3-DOF object, a thin plate exactly on the
            // triangle inequality, at most marginally outside); the momentum method's
            // indefinite 3-DOF inertia is called out.
            let physical = |method| row(&o, method, EstimatorKind::Ls, "m").physical;
            assert!(
                [Physical::Yes, Physical::Marginal].contains(&physical(Method::Contact)),
                "{scenario} {seed}: contact ls {:?}",
                physical(Method::Contact)
            );
            if scenario == "paper-3dof" {
                assert_eq!(
                    physical(Method::Momentum),
                    Physical::No,
                    "{scenario} {seed}"
                );
            }
            // a marginal lane carries its nearest physical body, a small move away
            for r in &o.summary {
                assert_eq!(
                    r.nearest_physical.is_some(),
                    r.physical == Physical::Marginal,
                    "{r:?}"
                );
                if let Some(n) = r.nearest_physical {
                    assert!((n - r.mean).abs() <= 0.01 * r.mean.abs().max(1.0), "{r:?}");
                }
            }
            assert!(e("m").0.abs() < 1.0, "{scenario} {seed} mass");
            for p in ["ax", "ay", "az"] {
                assert!(e(p).1.abs() < 5e-3, "{scenario} {seed} {p}");
            }
            for p in ["Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"] {
                assert!(e(p).0.abs() < 2.0, "{scenario} {seed} {p}: {}", e(p).0);
            }
            // The momentum method stays visibly worse (the paper's finding).
            let worst = |f: &dyn Fn(&str) -> (f64, f64)| {
                ["m", "Ixx", "Iyy", "Izz"]
                    .iter()
                    .map(|p| f(p).0.abs())
                    .fold(0.0, f64::max)
            };
            assert!(
                worst(&m) > 3.0 * worst(&e),
                "{scenario} {seed}: momentum {} vs contact {}",
                worst(&m),
                worst(&e)
            );
            check_impulses_reported(&o, scenario, seed);
            for r in &o.summary {
                if r.method == Method::Contact && r.estimator == EstimatorKind::Ls {
                    let ci = r.ci95.expect("contact ls has a 95% interval");
                    assert!(ci > 0.0, "{r:?}");
                    intervals += 1;
                    covered += usize::from(r.error_abs.unwrap().abs() <= ci);
                }
            }
        }
    }
    // The batch-means intervals are honest: nominally 95%, measured 92% over 100
    // parameter x seed cases while this was written; 80% leaves room for 60 cases.
    eprintln!("95% intervals cover the truth in {covered} of {intervals} cases");
    assert_eq!(intervals, 60);
    assert!(covered >= 48, "{covered} of {intervals}");
}

/// The paper's noise puts an impulse on the one sample at 30, 35, 40 and 55 s of every
/// noisy channel (docs/design.md section 5). Each must be reported once, with its topic,
/// message field and recording stamp; false alarms stay rare.
fn check_impulses_reported(o: &Outcome, scenario: &str, seed: &str) {
    let start_ns = 1_767_225_600_000_000_000i64; // the presets' start_time_ns, 2026-01-01
    let expected = [
        ("base.attitude", "/spacecraft/odom", "pose.pose.orientation"),
        (
            "base.linear_velocity",
            "/spacecraft/odom",
            "twist.twist.linear",
        ),
        (
            "base.angular_velocity",
            "/spacecraft/odom",
            "twist.twist.angular",
        ),
        ("wrist.force", "/wrist/wrench", "wrench.force"),
        ("wrist.torque", "/wrist/wrench", "wrench.torque"),
        ("contact.force", "/object/contact_wrench", "wrench.force"),
        ("contact.torque", "/object/contact_wrench", "wrench.torque"),
    ];
    let results = o.results();
    let rejected = &o.report.rejected;
    let mut others = 0;
    for r in rejected {
        let stamp = r.time_ns as i64;
        assert!(
            (stamp - start_ns - (r.t * 1e9).round() as i64).abs() < 1000,
            "{scenario} {seed}: stamp {stamp} does not match t {}",
            r.t
        );
        let (ch, topic, field) = expected
            .iter()
            .find(|e| r.channel == e.0)
            .unwrap_or_else(|| panic!("unknown channel in {r:?}"));
        let src = results.source_of(r.channel);
        assert_eq!(
            (src.topic.as_str(), src.field.as_str()),
            (*topic, *field),
            "{ch}"
        );
        if ![30.0, 35.0, 40.0, 55.0]
            .iter()
            .any(|i| (r.t - i).abs() < 1e-6)
        {
            others += 1;
        }
    }
    for (ch, _, _) in expected {
        for impulse in [30.0, 35.0, 40.0, 55.0] {
            let n = rejected
                .iter()
                .filter(|r| r.channel == ch && (r.t - impulse).abs() < 1e-6)
                .count();
            assert_eq!(
                n, 1,
                "{scenario} {seed}: {ch} impulse at {impulse} s reported {n} times"
            );
        }
    }
    assert!(others <= 5, "{scenario} {seed}: {others} false alarms");
    eprintln!("{scenario} seed {seed}: 28 impulses reported, {others} other samples replaced");
}

#[test]
fn joints_at_rest_are_ill_conditioned_and_give_no_nan() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::simulate_still(dir.path());
    let o = identify(&path, &RunOptions::default());
    let ill = &o.report.ill_conditioned;
    assert!(ill.iter().any(|s| s.method == Method::Contact), "{ill:?}");
    assert!(ill.iter().any(|s| s.method == Method::Momentum), "{ill:?}");
    for r in &o.summary {
        assert!(r.mean.is_finite(), "non-finite estimate: {r:?}");
    }
}

/// The report's configuration block is the complete effective configuration: fed back as
/// the configuration file, it reproduces the run's Table 6 exactly (here the paper preset
/// with a shorter summary span, so the block must carry both).
#[test]
fn the_reports_configuration_repeats_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recording("paper-3dof.mcap");
    let report = dir.path().join("report");
    let first = identify(
        &rec,
        &RunOptions {
            config: ConfigSource::Preset(Preset::Paper),
            last: Some(5.0),
            sinks: Sinks {
                report: Some(report.clone()),
                ..Sinks::default()
            },
            ..RunOptions::default()
        },
    );
    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    let block = md
        .split("```toml\n")
        .nth(1)
        .unwrap()
        .split("```")
        .next()
        .unwrap();
    assert!(block.contains("summary_span = 5.0"), "{block}");
    let cfg = dir.path().join("repeat.toml");
    std::fs::write(&cfg, block).unwrap();
    let again = identify(
        &rec,
        &RunOptions {
            config: ConfigSource::File(cfg),
            ..RunOptions::default()
        },
    );
    assert_eq!(first.config, again.config);
    assert_eq!(first.summary, again.summary);
    assert_eq!(first.report.windows, again.report.windows);
}

/// `from` / `to` restrict identification to a stretch of the recording (e.g. after the
/// capture): 40 s of the noise-free recording identify to within the smoothing's own bias
/// (0.05%), the window count is that of 40 s, and a stretch past the end or an empty one
/// is an error (the first with its windowless results).
#[test]
fn from_and_to_restrict_identification_to_a_stretch() {
    let rec = recording("paper-3dof-clean.mcap");
    let full = identify(&rec, &RunOptions::default());
    let stretch = |from, to| RunOptions {
        from,
        to,
        ..RunOptions::default()
    };
    let part = identify(&rec, &stretch(Some(50.0), Some(90.0)));
    let (nf, np) = (full.report.windows, part.report.windows);
    let ratio = np as f64 / nf as f64;
    assert!((0.38..0.41).contains(&ratio), "{np} of {nf} windows");
    for p in ["m", "Ixx", "Iyy", "Izz"] {
        let (pct, _) = error(&part, Method::Contact, EstimatorKind::Ls, p);
        assert!(pct.abs() < 0.05, "{p}: {pct}%");
    }
    match identify_recording(&rec, &stretch(Some(200.0), None)) {
        Err(e @ RunError::NoWindows { .. }) => {
            assert_eq!(e.file(), rec);
            assert_eq!(e.partial().map(|o| o.report.windows), Some(0));
        }
        other => panic!("{other:?}"),
    }
    match identify_recording(&rec, &stretch(Some(60.0), Some(20.0))) {
        Err(RunError::EmptySpan { from, to, .. }) => assert_eq!((from, to), (60.0, 20.0)),
        other => panic!("{other:?}"),
    }
}

/// Reading and aligning on a second thread hands the identifiers the same samples in the
/// same order, and the bias compensation's copies on a third (`threads` 3) get the same
/// calls: every estimate row of a stretch of paper-7dof is the same, bit for bit, as with
/// everything on one thread (and so are the summary and the report, with the
/// compensation's shift).
#[test]
fn two_or_three_threads_give_the_rows_of_one_bit_for_bit() {
    let rec = recording("paper-7dof.mcap");
    let run = |threads| {
        let mut rows = common::Rows::default();
        let options = RunOptions {
            from: Some(20.0),
            to: Some(32.0),
            threads,
            ..RunOptions::default()
        };
        let o = grapple::run::identify_recording_with(&rec, &options, &mut rows)
            .unwrap_or_else(|e| panic!("{e}"));
        (o, rows)
    };
    let (one, rows1) = run(1);
    assert!(rows1.estimates.len() > 1000, "{}", rows1.estimates.len());
    assert!(!one.report.bias_compensation.is_empty(), "the copies ran");
    // Debug prints every f64 as its shortest round-trip text: equal text, equal bits.
    let bits = |r: &dyn std::fmt::Debug| format!("{r:?}");
    for threads in [2, 3] {
        let (two, rows2) = run(threads);
        assert_eq!(rows1.estimates.len(), rows2.estimates.len(), "{threads}");
        for (a, b) in rows1.estimates.iter().zip(&rows2.estimates) {
            assert_eq!(bits(a), bits(b), "{threads} threads");
        }
        assert_eq!(bits(&rows1.events), bits(&rows2.events), "{threads}");
        assert_eq!(bits(&one.summary), bits(&two.summary), "{threads}");
        assert_eq!(bits(&one.report), bits(&two.report), "{threads}");
        assert_eq!(one.align, two.align, "{threads}");
    }
}

/// A run opens its recording once: the facts, the attachment, the first joint state a URDF
/// model's held joints read and the aligned stream all come from that one reader (each
/// open would read the footer and summary again), with one thread or two.
#[test]
fn a_run_opens_its_recording_once() {
    let rec = recording("paper-3dof.mcap");
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/models/paper-3dof.urdf");
    for (threads, model) in [
        (1, None),
        (2, None),
        (1, Some(urdf.clone())),
        (2, Some(urdf)),
    ] {
        let options = RunOptions {
            to: Some(5.0),
            threads,
            model: model.clone(),
            ..RunOptions::default()
        };
        let before = grapple::io::mcap_read::opens_on_this_thread();
        let o = identify(&rec, &options);
        let opens = grapple::io::mcap_read::opens_on_this_thread() - before;
        assert_eq!(opens, 1, "{threads} thread(s), model {model:?}");
        assert!(o.report.windows > 0);
    }
}
