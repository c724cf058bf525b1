//! What the engineer sees in Rerun's native viewer: `grapple demo`'s `.rrd` (both presets
//! and `panda-spacecraft`) opened with `rerun --hide-welcome-screen FILE.rrd` (the venv's
//! rerun-sdk 0.36.3) on a virtual X display (Debian's Xvfb) with software rendering (Mesa's
//! lavapipe Vulkan driver), screenshots by ImageMagick's `import`, clicks by `xdotool`
//! (`tests/interop/native_viewer_screenshots.py`). The checks are the web viewer test's
//! (`browser.rs`, the same expectations from the demo's report, issue 24): the time panel's
//! clock reaches the recording's end, every tab click changes the view, every plot panel
//! holds its lanes, the contact mass error panel's y ticks span at most 2 %. Screenshots
//! are kept in `target/viewer-native/{recording}/` for a look.

use super::browser::{
    LOADED_SHOTS, RECORDINGS, VIEWER_TURN, assert_viewer_result, demo, expectations, picked,
    tesseract,
};
use super::support::rerun_cli;
use crate::common::{is_ci, python_with};
use std::path::Path;
use std::process::Command;

/// The Debian packages the test runs (`.ci/run` installs them): the X server, the clicks,
/// the screenshots, the software Vulkan driver. True when all are there; false with a
/// notice, a failure under CI.
pub(super) fn x_tools() -> bool {
    let missing: Vec<&str> = [
        ("Xvfb", "xvfb"),
        ("xdotool", "xdotool"),
        ("import", "imagemagick"),
    ]
    .into_iter()
    .filter(|(bin, _)| {
        !std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(bin).is_file()))
    })
    .map(|(_, pkg)| pkg)
    .chain(
        (!Path::new("/usr/share/vulkan/icd.d/lvp_icd.x86_64.json").exists()
            && !Path::new("/usr/share/vulkan/icd.d/lvp_icd.aarch64.json").exists())
        .then_some("mesa-vulkan-drivers"),
    )
    .collect();
    if missing.is_empty() {
        return true;
    }
    let why = format!("missing: apt-get install {}", missing.join(" "));
    let ci = std::env::var("CI").ok();
    assert!(!is_ci(ci.as_deref()), "CI=true but {why}");
    eprintln!("skipping: {why}");
    false
}

/// Removes the files of the live check (names with `live` in them) or of the loaded one
/// (the others) from `shots`, so that each test's files are its last run's and the other's
/// stay.
pub(super) fn clear(shots: &Path, live: bool) {
    let _ = std::fs::create_dir_all(shots);
    for old in std::fs::read_dir(shots).into_iter().flatten().flatten() {
        if old.file_name().to_string_lossy().contains("live") == live {
            let _ = std::fs::remove_file(old.path());
        }
    }
}

#[test]
fn demo_recordings_load_in_the_native_viewer_with_every_plot_readable() {
    let Some(rerun) = rerun_cli() else { return };
    let Some(python) = python_with(&["PIL", "numpy"]) else {
        return;
    };
    if !x_tools() || !tesseract() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _turn = VIEWER_TURN.lock().unwrap_or_else(|e| e.into_inner());
    for name in RECORDINGS.into_iter().filter(|n| picked(n)) {
        let (demo, summary) = demo(name, "viewer-native-demo");
        let shots = root.join("target/viewer-native").join(name);
        clear(&shots, false);
        let out = Command::new(&python)
            .arg(root.join("tests/interop/native_viewer_screenshots.py"))
            .arg(&rerun)
            .arg(demo.join("identify.rrd"))
            .arg(&shots)
            .env(
                "GRAPPLE_VIEWER_EXPECT",
                expectations(name, &summary).to_string(),
            )
            .output()
            .unwrap();
        let script = "native_viewer_screenshots.py";
        assert_viewer_result(
            name,
            script,
            &out,
            &shots,
            "result",
            &["failures"],
            &LOADED_SHOTS,
        );
    }
}
