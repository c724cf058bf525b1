//! The Rerun sink against the real Rerun CLI 0.36.3 from the project's venv: a saved
//! `.rrd` passes `rerun rrd verify` and holds the promised entities, components and row
//! counts (read back by `rerun rrd print` and by the Python SDK in
//! `tests/interop/rerun_check.py`); a live `rerun --serve-grpc` receives a streamed run;
//! a run with no viewer listening finishes with exactly one warning.

#[path = "rerun_sink/check.rs"]
mod check;
mod common;
#[path = "rerun_sink/support.rs"]
mod support;

use check::check_contents;

use grapple::identify::{Identifier, IdentifyConfig, Preset as IdPreset, Sink};
use grapple::model::{Preset, preset};
use grapple::sim::scenario::Scenario;
use grapple::sink::RunResults;
use grapple::sink::rerun::{RerunSink, RerunTarget};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use support::*;

#[test]
fn saved_rrd_verifies_and_holds_what_is_promised() {
    let Some(bin) = rerun_cli() else { return };
    // Kept under the target dir for a look in a viewer.
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rerun_sink_saved.rrd");
    let counts = run(RerunTarget::Save(file.clone()), 4.0);
    assert!(
        counts.events > 0,
        "the run should switch solvers: {counts:?}"
    );
    let size = std::fs::metadata(&file).unwrap().len();
    eprintln!(
        "4 s of paper-3dof, 2 methods x 2 estimators: {} samples, {} windows, {} switches, .rrd {size} bytes",
        counts.aligned,
        counts.windows.len(),
        counts.events
    );
    let out = cli(&bin)
        .args(["rrd", "verify"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rrd verify: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_contents(&bin, &file, &counts);
}

#[test]
fn streams_to_a_live_grpc_server() {
    let Some(bin) = rerun_cli() else { return };
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rerun_sink_served.rrd");
    let _ = std::fs::remove_file(&file);
    let server = Server::start(&bin, &file);
    let (counts, warnings) = run_with(RerunTarget::Connect(Some(server.url())), 3.0, || {});
    assert_eq!(warnings, 0);
    // The server writes what it received behind our back: wait for the file to settle.
    let start = Instant::now();
    let mut last = (0, Instant::now());
    while start.elapsed() < Duration::from_secs(20) {
        let size = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
        if size != last.0 {
            last = (size, Instant::now());
        } else if size > 0 && last.1.elapsed() > Duration::from_millis(1500) {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    server.stop();
    // What the server received, as it saved it (a stream: no footer).
    let out = cli(&bin)
        .args(["rrd", "verify", "--check-footers", "false"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rrd verify: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_contents(&bin, &file, &counts);
}

/// The child: identifies 2 s into `GRAPPLE_RERUN_CHILD_URL`, killing process
/// `GRAPPLE_RERUN_CHILD_KILL` (if set) halfway; a no-op when run by the harness.
#[test]
fn child_run() {
    let Ok(url) = std::env::var("GRAPPLE_RERUN_CHILD_URL") else {
        return;
    };
    let target = if url == "spawn" {
        RerunTarget::Spawn
    } else {
        RerunTarget::Connect(Some(url))
    };
    let kill = std::env::var("GRAPPLE_RERUN_CHILD_KILL").ok();
    let (counts, _) = run_with(target, 2.0, move || {
        if let Some(pid) = kill {
            let _ = Command::new("kill").args(["-KILL", &pid]).status();
            std::thread::sleep(Duration::from_millis(300));
        }
    });
    println!(
        "CHILD-DONE windows={} samples={}",
        counts.windows.len(),
        counts.aligned
    );
}

#[test]
fn no_viewer_listening_gives_one_warning_and_identification_goes_on() {
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let (out, err) = child("child_run", &[("GRAPPLE_RERUN_CHILD_URL", url)]);
    assert_one_warning(&out, &err);
}

#[test]
fn viewer_going_away_gives_one_warning_and_identification_goes_on() {
    let Some(bin) = rerun_cli() else { return };
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rerun_sink_gone.rrd");
    let server = Server::start(&bin, &file);
    let env = [
        ("GRAPPLE_RERUN_CHILD_URL", server.url()),
        ("GRAPPLE_RERUN_CHILD_KILL", server.child.id().to_string()),
    ];
    let (out, err) = child("child_run", &env);
    assert_one_warning(&out, &err);
}

#[test]
fn targets_parse() {
    assert_eq!(RerunTarget::parse("spawn").unwrap(), RerunTarget::Spawn);
    assert_eq!(
        RerunTarget::parse("connect").unwrap(),
        RerunTarget::Connect(None)
    );
    assert_eq!(
        RerunTarget::parse("connect=rerun+http://127.0.0.1:9/proxy").unwrap(),
        RerunTarget::Connect(Some("rerun+http://127.0.0.1:9/proxy".into()))
    );
    assert_eq!(
        RerunTarget::parse("save=out/run.rrd").unwrap(),
        RerunTarget::Save(PathBuf::from("out/run.rrd"))
    );
    for bad in ["", "save=", "connect=", "show", "save"] {
        assert!(RerunTarget::parse(bad).is_err(), "{bad}");
    }
}

/// The benchmark: identification of 100 s of paper-7dof (grapple preset) with
/// `--rerun save=` against no sink, in the same run, and the `.rrd` size. Run it with
/// `cargo test --release --test rerun_sink -- --ignored --nocapture bench`
/// (`GRAPPLE_BENCH_SECONDS` changes the length).
#[test]
#[ignore]
fn bench_save_against_no_sink_7dof() {
    let seconds: f64 = std::env::var("GRAPPLE_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(100.0);
    let truth = preset(Preset::Paper7Dof);
    let mut sc = Scenario::preset(Preset::Paper7Dof);
    sc.duration = seconds;
    let samples = common::aligned_samples(&sc, &truth, false);
    let cfg = IdentifyConfig::preset(IdPreset::Grapple);
    let identify = |sink: &mut dyn Sink| {
        let mut id = Identifier::new(truth.clone(), cfg.clone());
        for s in &samples {
            id.push(s.clone(), sink);
        }
        id.finish(sink)
    };
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("rerun_sink_bench_7dof.rrd");
    let mut best = [f64::INFINITY; 2];
    for _ in 0..3 {
        let t = Instant::now();
        let _ = identify(&mut grapple::identify::NullSink);
        best[0] = best[0].min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut sink =
            RerunSink::new(RerunTarget::Save(file.clone()), &info(&truth, &cfg)).expect("sink");
        let report = identify(&mut sink);
        sink.finish(&RunResults {
            summary: &[],
            report: &report,
            align_report: String::new(),
            topics: Default::default(),
        })
        .expect("finish");
        best[1] = best[1].min(t.elapsed().as_secs_f64());
    }
    let size = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    println!(
        "paper-7dof {seconds} s, {} samples, {} lanes: no sink {:.3} s, --rerun save= {:.3} s, ratio {:.2}, .rrd {:.1} MB ({:.0} kB/s of recording)",
        samples.len(),
        cfg.methods.len() * cfg.estimators.len(),
        best[0],
        best[1],
        best[1] / best[0],
        size as f64 / 1e6,
        size as f64 / 1e3 / seconds
    );
}

#[test]
fn spawn_without_a_viewer_on_path_gives_one_warning_and_identification_goes_on() {
    let (out, err) = child(
        "child_run",
        &[
            ("GRAPPLE_RERUN_CHILD_URL", "spawn".into()),
            ("PATH", String::new()),
        ],
    );
    assert_one_warning(&out, &err);
}
