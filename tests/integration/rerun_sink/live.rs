//! What the engineer sees in a viewer fed live, as `--rerun spawn | connect` feed it
//! (issue 24): an empty viewer (the native one on Xvfb, or `rerun --serve-web` in headless
//! Chromium) listening on a free gRPC port, `grapple identify recordings/paper-3dof.mcap
//! --rerun connect=rerun+http://127.0.0.1:PORT/proxy --pace 1` streaming to it at
//! recording speed, and once the viewer's clock reads 30 s the Mass tab as it is open, then
//! every tab (Centroid, Inertia, Inertia error, Residuals, Identifiability, Summary, Telemetry, then Mass) clicked in turn (`--live` of the viewer
//! scripts, `viewer_checks.run_live`): each screenshot shows the tab clicked (its first
//! panel's title, so a click the stream undid fails), every plot panel has its lanes, the
//! contact mass error panel's y ticks lie within ±1 % and the contact inertia error
//! panels' within ±3 %. Screenshots
//! `target/viewer-native/{recording}/live_*.png` and `target/viewer/{recording}/live_*.png`.

use super::browser::{
    VIEWER_TURN, assert_viewer_result, chromium, demo, expectations, picked, tesseract,
};
use super::native::{clear, x_tools};
use super::support::rerun_cli;
use crate::common::python_with;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Recordings the live tests stream (their runs last well over [`LIVE_AT_S`]).
const LIVE_RECORDINGS: [&str; 1] = ["paper-3dof"];

/// Recording seconds into the live stream (the viewer's clock) at which the tabs are
/// checked (`viewer_checks.LIVE_AT_S`).
const LIVE_AT_S: f64 = 30.0;

/// The screenshots of the live check (`{key}.png`), in the order they are taken.
const LIVE_SHOTS: [&str; 9] = [
    "live_mass_open",
    "live_centroid",
    "live_inertia",
    "live_inertia_error",
    "live_residuals",
    "live_identifiability",
    "live_summary",
    "live_telemetry",
    "live_mass",
];

/// What the live check expects besides the loaded one's (`expectations`, with its contact
/// error tick bounds: ±1 % on the Mass tab and ±3 % on the Inertia error tab for
/// `paper-3dof`; the ranges known before the data, re-sent when the lanes would leave
/// them, `viz/src/ranges.rs`): each lane over at least 40 % of its panel's columns
/// right of the legend: a lane
/// reaches the viewer in batches of 10 s of recording time (`FLUSH_PERIOD`), so 30 s in
/// it can end a third of the width short of the time axis' end.
fn live_expectations(name: &str, summary: &str) -> serde_json::Value {
    let mut expect = expectations(name, summary);
    expect["min_lane_columns_live"] = serde_json::json!(0.4);
    expect
}

/// Runs a viewer script's `--live` mode (`script`, its arguments after the recording and
/// the screenshots' folder: `extra`) on each live recording, screenshots into
/// `target/{folder}/{recording}/`, and checks its result: the lists of `empty` empty, the
/// screenshots not blank, the first one taken with the viewer's clock at 30 to 45 s.
fn live_check(script: &str, folder: &str, extra: &[PathBuf], empty: &[&str]) {
    let Some(rerun) = rerun_cli() else { return };
    let Some(python) = python_with(&["PIL", "numpy"]) else {
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _turn = VIEWER_TURN.lock().unwrap_or_else(|e| e.into_inner());
    for name in LIVE_RECORDINGS.into_iter().filter(|n| picked(n)) {
        let (_, summary) = demo(name, &format!("{folder}-live"));
        let shots = root.join("target").join(folder).join(name);
        clear(&shots, true);
        let out = Command::new(&python)
            .arg(root.join("tests/interop").join(script))
            .arg("--live")
            .arg(&rerun)
            .arg(env!("CARGO_BIN_EXE_grapple"))
            .arg(root.join(format!("recordings/{name}.mcap")))
            .arg(&shots)
            .args(extra)
            .env(
                "GRAPPLE_VIEWER_EXPECT",
                live_expectations(name, &summary).to_string(),
            )
            .output()
            .unwrap();
        let what = format!("{script} --live");
        assert_viewer_result(name, &what, &out, &shots, "live_result", empty, &LIVE_SHOTS);
        let text = std::fs::read_to_string(shots.join("live_result.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let first = v["live"]["mass_open"]["clock_s"].as_f64().unwrap_or(0.0);
        assert!(
            (LIVE_AT_S..LIVE_AT_S + 15.0).contains(&first),
            "{name}: the first live screenshot at {first} s on the viewer's clock"
        );
    }
}

/// A y range re-sent between a tab click and its screenshot would fail it: the
/// blueprint's activation command after it sets the viewer back to the Mass tab. A live
/// viewer's ranges are zoomed in once and then only grow (`viz/src/ranges.rs`,
/// `LIVE_HEADROOM`, `LIVE_FLOOR`), so on `paper-3dof` the last re-send before the end is at
/// 20 s of recording time, before the clicks.
#[test]
fn a_live_stream_is_readable_in_the_native_viewer_30_s_in() {
    if !x_tools() || !tesseract() {
        return;
    }
    live_check(
        "native_viewer_screenshots.py",
        "viewer-native",
        &[],
        &["failures"],
    );
}

/// The same in the web viewer: `rerun --serve-web` started empty, its page in headless
/// Chromium (`viewer_screenshots.py --live`), no console error.
#[test]
fn a_live_stream_is_readable_in_the_web_viewer_30_s_in() {
    if python_with(&["playwright"]).is_none() || !tesseract() {
        return;
    }
    let Some(chromium) = chromium() else { return };
    let empty = ["console_errors", "failures"];
    live_check("viewer_screenshots.py", "viewer", &[chromium], &empty);
}
