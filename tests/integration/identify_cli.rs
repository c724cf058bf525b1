//! `grapple identify` as a command: its JSON is the library's outcome, its table speaks of
//! ill-conditioning in words, and bad input or a bad stretch is a sentence and a non-zero
//! exit. What identification computes is tested through the library (`identify_run`).

use crate::common;

use grapple::run::{RunOptions, identify_recording};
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

/// `--json` prints the library's outcome: its summary rows (each lane named as everywhere
/// else), window count, rejections (with topic and field) and ill-conditioned stretches.
#[test]
fn json_is_the_librarys_outcome() {
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof.mcap");
    let v = identify_json(&rec, &[]);
    let o = identify_recording(&rec, &RunOptions::default()).unwrap();
    assert_eq!(v["recording"], rec.display().to_string());
    assert_eq!(v["config"], "grapple");
    assert_eq!(v["summary"], serde_json::to_value(&o.summary).unwrap());
    // Each lane is spelled in the JSON as the table, the report and the tables spell it.
    for (j, r) in v["summary"].as_array().unwrap().iter().zip(&o.summary) {
        assert_eq!(j["estimator"], r.estimator.name());
        assert_eq!(j["method"], r.method.name());
    }
    // The default lanes (docs/design.md section 14): `ls-physical` for the contact method;
    // the momentum method's is left out with no `[spacecraft_uncertainty]` stated, and the
    // JSON names it and says why.
    let physical = |m: &str| {
        v["summary"]
            .as_array()
            .unwrap()
            .iter()
            .any(|j| j["method"] == m && j["estimator"] == "ls-physical")
    };
    assert!(physical("contact") && !physical("momentum"));
    assert_eq!(
        v["omitted_lanes"],
        serde_json::to_value(&o.report.omitted_lanes).unwrap()
    );
    assert_eq!(
        v["omitted_lanes"],
        serde_json::json!([{
            "method": "momentum",
            "estimator": "ls-physical",
            "reason": grapple::identify::MOMENTUM_PHYSICAL_UNSTATED,
        }])
    );
    // Beside every momentum interval, what it covers (docs/design.md section 14).
    for j in v["summary"].as_array().unwrap() {
        if j["method"] == "momentum" && j["ci95"].is_number() {
            assert_eq!(j["ci95_covers"], "random error only", "{j}");
        }
    }
    // The contact lanes' bias compensation, as the library reports it, and the mass it
    // moved (docs/design.md section 14): the committed recording carries the paper's noise.
    assert_eq!(
        v["bias_compensation"],
        serde_json::to_value(&o.report.bias_compensation).unwrap()
    );
    let comp = &v["bias_compensation"][0];
    assert_eq!(comp["method"], "contact");
    assert!(
        comp["noise_sd"][5].as_f64().is_some_and(|s| s > 1e-4),
        "{comp}"
    );
    assert!(
        comp["shift"][0].as_f64().is_some_and(|m| m != 0.0),
        "{comp}"
    );
    assert_eq!(v["windows"], o.report.windows);
    assert_eq!(
        v["ill_conditioned"],
        serde_json::to_value(&o.report.ill_conditioned).unwrap()
    );
    let rejected = v["rejected_samples"].as_array().unwrap();
    assert_eq!(rejected.len(), o.report.rejected.len());
    let results = o.results();
    for (j, r) in rejected.iter().zip(&o.report.rejected) {
        let src = results.source_of(r.channel);
        assert_eq!(j["channel"], r.channel);
        assert_eq!(j["topic"], src.topic.as_str());
        assert_eq!(j["field"], src.field.as_str());
        assert_eq!(j["time_ns"], r.time_ns);
    }
}

#[test]
fn joints_at_rest_print_an_identifiability_warning() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::simulate_still(dir.path());
    let o = grapple(&["identify", path.to_str().unwrap()]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("warning: contact method ill-conditioned"),
        "{text}"
    );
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
    // unknown names are refused before anything is read, with the names there are
    for args in [
        ["--preset", "fast"],
        ["--rerun", "somewhere"],
        ["--threads", "0"],
    ] {
        let o = grapple(&[&["identify", junk.to_str().unwrap()], &args[..]].concat());
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(args[1]), "{err}");
    }
}

/// `--pace FACTOR` (docs/design.md section 7) only waits: on the 20 s `panda-spacecraft`
/// at 10x the JSON is the unpaced run's, byte for byte, and the run takes at least the
/// 2 s the pacing asks. A factor that is not a finite number above 0 is refused before
/// anything is read, with a sentence that says what it must be (exit 2).
#[test]
fn a_paced_run_gives_the_unpaced_results_and_bad_factors_are_refused() {
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/panda-spacecraft.mcap");
    let args = ["identify", rec.to_str().unwrap(), "--json"];
    let unpaced = grapple(&args);
    assert!(
        unpaced.status.success(),
        "{}",
        String::from_utf8_lossy(&unpaced.stderr)
    );
    let start = std::time::Instant::now();
    let paced = grapple(&[&args[..], &["--pace", "10"]].concat());
    let took = start.elapsed();
    assert!(
        paced.status.success(),
        "{}",
        String::from_utf8_lossy(&paced.stderr)
    );
    assert!(took.as_secs_f64() >= 1.95, "20 s at 10x took {took:?}");
    assert_eq!(
        String::from_utf8_lossy(&paced.stdout),
        String::from_utf8_lossy(&unpaced.stdout)
    );
    for bad in ["0", "-1", "inf", "NaN", "fast"] {
        let o = grapple(&["identify", rec.to_str().unwrap(), "--pace", bad]);
        assert_eq!(o.status.code(), Some(2), "--pace {bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--pace") && err.contains(bad), "{err}");
        assert!(err.contains("times recording speed"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// A stretch past the end or an empty one is a clear sentence and a non-zero exit.
#[test]
fn a_stretch_without_windows_is_an_error() {
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof-clean.mcap");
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

/// `[spacecraft_uncertainty]` (docs/design.md section 14): the committed `paper-3dof`
/// recording's model carries the paper's +5 % spacecraft mass, which moves the momentum
/// mass to about 107 kg (truth 100) with a random-error interval of a fraction of a kg.
/// Stated as 5 % (and the centroid's 5 cm rms), the momentum intervals cover it, the
/// estimates stay bit for bit, and the JSON, the table, `summary.parquet` (read by pyarrow)
/// and the report each say what the intervals cover.
#[test]
fn a_stated_spacecraft_uncertainty_covers_the_model_error_in_every_output() {
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof.mcap");
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("stated.toml");
    std::fs::write(
        &cfg,
        "[spacecraft_uncertainty]\nmass = 0.05\ncentroid = 0.0289\n",
    )
    .unwrap();
    let (parquet, report) = (dir.path().join("tables"), dir.path().join("report"));
    let plain = identify_json(&rec, &["--from", "60"]);
    let stated = identify_json(
        &rec,
        &[
            "--from",
            "60",
            "--config",
            cfg.to_str().unwrap(),
            "--parquet",
            parquet.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ],
    );
    assert!(plain.get("spacecraft_model").is_none());
    // Stated, the momentum method runs `ls-physical` too (docs/design.md section 14).
    assert!(
        plain["omitted_lanes"].is_array(),
        "{}",
        plain["omitted_lanes"]
    );
    assert!(stated.get("omitted_lanes").is_none());
    let moves: Vec<&str> = stated["spacecraft_model"][0]["shifts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(moves, ["mass", "centroid.x", "centroid.y", "centroid.z"]);
    let rows = |v: &Value| v["summary"].as_array().unwrap().clone();
    let momentum_mass = |v: &Value| {
        rows(v)
            .into_iter()
            .find(|r| r["method"] == "momentum" && r["estimator"] == "ls" && r["parameter"] == "m")
            .unwrap()
    };
    let (p, s) = (momentum_mass(&plain), momentum_mass(&stated));
    let error = (p["mean"].as_f64().unwrap() - 100.0).abs();
    assert!(error > 5.0, "the recording's model error: {p}");
    assert!(error > p["ci95"].as_f64().unwrap(), "{p}");
    assert!(error <= s["ci95"].as_f64().unwrap(), "{s}");
    let momentum_physical = |v: &Value| {
        rows(v)
            .iter()
            .filter(|r| r["method"] == "momentum" && r["estimator"] == "ls-physical")
            .count()
    };
    assert_eq!(
        (momentum_physical(&plain), momentum_physical(&stated)),
        (0, 10)
    );
    for a in &rows(&plain) {
        let b = rows(&stated)
            .into_iter()
            .find(|b| {
                ["method", "estimator", "parameter"]
                    .iter()
                    .all(|k| a[k] == b[k])
            })
            .unwrap();
        assert_eq!(a["mean"], b["mean"]);
        if b["ci95"].is_number() {
            assert_eq!(
                b["ci95_covers"],
                "random error and the stated spacecraft-model uncertainty"
            );
            assert!(b["ci95"].as_f64() >= a["ci95"].as_f64(), "{b}");
            if b["method"] == "momentum" {
                assert!(b["ci95"].as_f64() > a["ci95"].as_f64(), "{b}");
            }
        }
    }
    let o = grapple(
        &[
            "identify",
            rec.to_str().unwrap(),
            "--from",
            "60",
            "--config",
        ]
        .into_iter()
        .chain([cfg.to_str().unwrap()])
        .collect::<Vec<_>>(),
    );
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("±: 95% interval, random error and the stated spacecraft-model uncertainty"),
        "{text}"
    );
    assert!(!text.contains("random error only"), "{text}");
    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(
        md.contains("It covers random error and the stated spacecraft-model uncertainty"),
        "{md}"
    );
    let Some(py) = common::python_with(&["pyarrow"]) else {
        return;
    };
    let script = "import sys, pyarrow.parquet as pq\n\
             t = pq.read_table(sys.argv[1]).to_pylist()\n\
             with_ci = [r for r in t if r['ci95'] is not None]\n\
             assert with_ci, 'no intervals'\n\
             kinds = {r['ci95_covers'] for r in with_ci}\n\
             print(len(with_ci), sorted(kinds))";
    let table = parquet.join("summary.parquet");
    let out = common::run_python(
        &py,
        [
            std::ffi::OsStr::new("-c"),
            script.as_ref(),
            table.as_os_str(),
        ],
    );
    assert_eq!(
        String::from_utf8_lossy(&out).trim_end(),
        "60 ['random error and the stated spacecraft-model uncertainty']"
    );
}

/// With the default lanes and no `[spacecraft_uncertainty]`, the momentum method's
/// `ls-physical` lane is not run (docs/design.md section 14), and each output says so where
/// the lane would be: a line under the terminal's Table 6, a line in the report's head, and
/// the Parquet tables' `grapple.omitted_lanes` metadata. A config that lists the
/// estimators runs the lane on both methods and says nothing.
#[test]
fn the_momentum_physical_lane_left_out_is_said_in_every_output() {
    use parquet::file::reader::FileReader;
    let rec = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof.mcap");
    let dir = tempfile::tempdir().unwrap();
    let line = format!(
        "momentum ls-physical: not run ({})",
        grapple::identify::MOMENTUM_PHYSICAL_UNSTATED
    );
    let (parquet, report) = (dir.path().join("tables"), dir.path().join("report"));
    let o = grapple(&[
        "identify",
        rec.to_str().unwrap(),
        "--from",
        "90",
        "--parquet",
        parquet.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.lines().any(|l| l == line), "{text}");
    // No column of that lane: the name is only in the line that says why.
    assert_eq!(text.matches("momentum ls-physical").count(), 1, "{text}");
    assert!(text.contains("contact ls-physical"), "{text}");
    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(md.lines().any(|l| l == format!("- {line}")), "{md}");
    let table = parquet.join("summary.parquet");
    let f = parquet::file::reader::SerializedFileReader::new(std::fs::File::open(&table).unwrap())
        .unwrap();
    let kv = f.metadata().file_metadata().key_value_metadata().unwrap();
    let omitted = kv
        .iter()
        .find(|k| k.key == "grapple.omitted_lanes")
        .and_then(|k| k.value.clone())
        .expect("grapple.omitted_lanes");
    let omitted: Value = serde_json::from_str(&omitted).unwrap();
    assert_eq!(omitted[0]["method"], "momentum");
    assert_eq!(omitted[0]["estimator"], "ls-physical");
    // Listed explicitly, the lane runs on both methods, and nothing says it is missing.
    let cfg = dir.path().join("explicit.toml");
    std::fs::write(&cfg, "estimators = [\"ls\", \"rls\", \"ls-physical\"]\n").unwrap();
    let o = grapple(&[
        "identify",
        rec.to_str().unwrap(),
        "--from",
        "90",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(!text.contains("not run"), "{text}");
    assert!(text.contains("momentum ls-physical"), "{text}");
}
