//! `grapple identify` end to end on simulated recordings: the grapple preset's accuracy under
//! the paper's noise (both presets, three seeds), and a recording without joint motion.

use crate::common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn grapple(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grapple"))
        .args(args)
        .output()
        .unwrap()
}

fn identify_json(path: &Path, extra: &[&str]) -> Value {
    let mut args = vec!["identify", path.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = grapple(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Error of one parameter of one lane: (percent, absolute).
fn error(v: &Value, method: &str, estimator: &str, parameter: &str) -> (f64, f64) {
    let row = v["summary"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["method"] == method && r["estimator"] == estimator && r["parameter"] == parameter
        })
        .unwrap_or_else(|| panic!("no row {method} {estimator} {parameter}"));
    (
        row["error_percent"].as_f64().unwrap(),
        row["error_abs"].as_f64().unwrap(),
    )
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
            let v = identify_json(&path, &[]);
            let e = |p: &str| error(&v, "contact", "ls", p);
            let m = |p: &str| error(&v, "momentum", "ls", p);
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
            let physical = |method: &str| {
                let r = v["summary"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|r| r["method"] == method && r["estimator"] == "ls");
                r.unwrap()["physical"].as_str().unwrap().to_string()
            };
            assert!(
                ["yes", "marginal"].contains(&physical("contact").as_str()),
                "{scenario} {seed}: contact ls {}",
                physical("contact")
            );
            if scenario == "paper-3dof" {
                assert_eq!(physical("momentum"), "no", "{scenario} {seed}");
            }
            // a marginal lane carries its nearest physical body, a small move away
            for r in v["summary"].as_array().unwrap() {
                let near = r["nearest_physical"].as_f64();
                assert_eq!(near.is_some(), r["physical"] == "marginal", "{r}");
                if let Some(n) = near {
                    let mean = r["mean"].as_f64().unwrap();
                    assert!((n - mean).abs() <= 0.01 * mean.abs().max(1.0), "{r}");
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
            check_impulses_reported(&v, scenario, seed);
            for r in v["summary"].as_array().unwrap() {
                if r["method"] == "contact" && r["estimator"] == "ls" {
                    let ci = r["ci95"].as_f64().expect("contact ls has a 95% interval");
                    assert!(ci > 0.0, "{r}");
                    intervals += 1;
                    covered += usize::from(r["error_abs"].as_f64().unwrap().abs() <= ci);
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
/// noisy channel (docs/design.md section 5). Each must be reported once, with its topic, message
/// field and recording stamp; false alarms stay rare.
fn check_impulses_reported(v: &Value, scenario: &str, seed: &str) {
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
    let rows = v["rejected_samples"].as_array().unwrap();
    let mut others = 0;
    for r in rows {
        let t = r["t"].as_f64().unwrap();
        let stamp = r["time_ns"].as_i64().unwrap();
        assert!(
            (stamp - start_ns - (t * 1e9).round() as i64).abs() < 1000,
            "{scenario} {seed}: stamp {stamp} does not match t {t}"
        );
        let (ch, topic, field) = expected
            .iter()
            .find(|e| r["channel"] == e.0)
            .unwrap_or_else(|| panic!("unknown channel in {r}"));
        assert_eq!(
            (r["topic"].as_str(), r["field"].as_str()),
            (Some(*topic), Some(*field)),
            "{ch}"
        );
        if ![30.0, 35.0, 40.0, 55.0]
            .iter()
            .any(|i| (t - i).abs() < 1e-6)
        {
            others += 1;
        }
    }
    for (ch, _, _) in expected {
        for impulse in [30.0, 35.0, 40.0, 55.0] {
            let n = rows
                .iter()
                .filter(|r| r["channel"] == ch && (r["t"].as_f64().unwrap() - impulse).abs() < 1e-6)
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
fn joints_at_rest_give_an_identifiability_warning_and_no_nan() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("still.toml");
    std::fs::write(&sc, "name = \"still\"\nmodel = \"paper-3dof\"\nduration = 10.0\nnoise = \"none\"\n[trajectory]\namplitude = [0.0]\nfrequency = [0.5]\n").unwrap();
    let path = common::simulate(
        dir.path(),
        "still.mcap",
        &["--scenario", sc.to_str().unwrap()],
    );
    let v = identify_json(&path, &[]);
    let ill = v["ill_conditioned"].as_array().unwrap();
    assert!(ill.iter().any(|s| s["method"] == "contact"), "{v}");
    assert!(ill.iter().any(|s| s["method"] == "momentum"));
    for row in v["summary"].as_array().unwrap() {
        assert!(
            row["mean"].as_f64().is_some_and(f64::is_finite),
            "non-finite estimate: {row}"
        );
    }
    // The table form says it in words.
    let o = grapple(&["identify", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("ill-conditioned"), "{text}");
}

#[test]
fn bad_input_is_a_sentence_and_a_non_zero_exit() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file").unwrap();
    let o = grapple(&["identify", junk.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("junk.mcap"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\nmodel = \"paper-3dof\"\nduration = -1.0\n",
    )
    .unwrap();
    let o = grapple(&[
        "simulate",
        "--scenario",
        bad.to_str().unwrap(),
        "-o",
        dir.path().join("x.mcap").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("duration"), "{err}");
    assert!(!dir.path().join("x.mcap").exists());
}

/// The report's configuration block is the complete effective configuration: fed back with
/// `--config`, it reproduces the run's Table 6 exactly (here the paper preset with a
/// shorter summary span, so the block must carry both).
#[test]
fn the_reports_configuration_repeats_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof.mcap");
    let report = dir.path().join("report");
    let first = identify_json(
        &rec,
        &[
            "--preset",
            "paper",
            "--last",
            "5",
            "--report",
            report.to_str().unwrap(),
        ],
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
    let again = identify_json(&rec, &["--config", cfg.to_str().unwrap()]);
    assert_eq!(first["summary"], again["summary"]);
    assert_eq!(first["windows"], again["windows"]);
}

/// `--from` / `--to` restrict identification to a stretch of the recording (e.g. after the
/// capture): 40 s of the noise-free recording identify to within the smoothing's own
/// bias (0.05%), the window count is that of 40 s, and a stretch past the end or an empty
/// one is a clear error and a non-zero exit.
#[test]
fn from_and_to_restrict_identification_to_a_stretch() {
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof-clean.mcap");
    let full = identify_json(&rec, &[]);
    let part = identify_json(&rec, &["--from", "50", "--to", "90"]);
    let (nf, np) = (
        full["windows"].as_u64().unwrap(),
        part["windows"].as_u64().unwrap(),
    );
    let ratio = np as f64 / nf as f64;
    assert!((0.38..0.41).contains(&ratio), "{np} of {nf} windows");
    for p in ["m", "Ixx", "Iyy", "Izz"] {
        let (pct, _) = error(&part, "contact", "ls", p);
        assert!(pct.abs() < 0.05, "{p}: {pct}%");
    }
    let o = grapple(&["identify", rec.to_str().unwrap(), "--from", "200"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("no identification window could be formed between 200 s and the end"),
        "{err}"
    );
    let o = grapple(&[
        "identify",
        rec.to_str().unwrap(),
        "--from",
        "60",
        "--to",
        "20",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--from 60 s must come before --to 20 s"));
}
