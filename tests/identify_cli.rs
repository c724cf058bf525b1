//! `grapple identify` end to end on simulated recordings: the grapple preset's accuracy under
//! the paper's noise (both presets, three seeds), and a recording without joint motion.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn grapple(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_grapple"))
        .args(args)
        .output()
        .unwrap()
}

fn simulate(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut all = vec!["simulate", "--quiet", "-o", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = grapple(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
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
    for scenario in ["paper-3dof", "paper-7dof"] {
        for seed in ["1", "2", "3"] {
            let path = simulate(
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
        }
    }
}

#[test]
fn joints_at_rest_give_an_identifiability_warning_and_no_nan() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("still.toml");
    std::fs::write(&sc, "name = \"still\"\nmodel = \"paper-3dof\"\nduration = 10.0\nnoise = \"none\"\n[trajectory]\namplitude = [0.0]\nfrequency = [0.5]\n").unwrap();
    let path = simulate(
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
