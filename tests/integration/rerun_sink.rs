//! The Rerun sink against the real Rerun CLI 0.36.3 from the project's venv: a saved
//! `.rrd` passes `rerun rrd verify` and holds the promised entities, components and row
//! counts (read back by `rerun rrd print` and by the Python SDK in
//! `tests/interop/rerun_check.py`); a live `rerun --serve-grpc` receives a streamed run;
//! a run with no viewer listening finishes with exactly one warning. `browser` and `native`
//! open the demo's recordings in Rerun's web and native viewers and check what they show;
//! `live` checks the native viewer 30 s into a run streamed to it at recording speed.

mod browser;
mod check;
mod live;
mod native;
mod scene_labels;
mod support;

use check::check_contents;

use grapple::sink::rerun::RerunTarget;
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
/// `GRAPPLE_RERUN_CHILD_KILL` (if set) halfway. Not a test of its own: the tests below run
/// it in a child process (`--ignored --exact rerun_sink::child_run`).
#[test]
#[ignore = "child process of the viewer tests; they run it with --ignored"]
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
    let (out, err) = child("rerun_sink::child_run", &[("GRAPPLE_RERUN_CHILD_URL", url)]);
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
    let (out, err) = child("rerun_sink::child_run", &env);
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

#[test]
fn spawn_without_a_viewer_on_path_gives_one_warning_and_identification_goes_on() {
    let (out, err) = child(
        "rerun_sink::child_run",
        &[
            ("GRAPPLE_RERUN_CHILD_URL", "spawn".into()),
            ("PATH", String::new()),
        ],
    );
    assert_one_warning(&out, &err);
}
