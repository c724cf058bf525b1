//! What the engineer sees: `grapple demo`'s `.rrd` (both presets and `panda-spacecraft`) in
//! Rerun's own web viewer (`rerun --serve-web` of the venv's rerun-sdk 0.36.3) in headless
//! Chromium (Debian's `chromium`, driven by Playwright, `tests/interop/viewer_screenshots.py`).
//! The viewer must load the recording without an error in the console; once its time panel
//! reads the recording's end, every tab click must change the view, every plot panel must
//! hold its lanes (a count of lane-colour pixels), and the contact mass error panel's y tick
//! labels (Tesseract) must span at most 2 % (issue 24). Screenshots are kept in
//! `target/viewer/{recording}/` for a look.

use super::scene_labels::true_model;
use super::support::rerun_cli;
use crate::common::python_with;
use grapple::identify::Method;
use grapple::sink::rerun::scene::lane_color;
use grapple::sink::rerun::{TELEMETRY_XYZ_COLORS, telemetry_joint_colors};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Debian's Chromium (`.ci/run` installs it), or `None` with a notice (a failure under CI).
pub(super) fn chromium() -> Option<PathBuf> {
    let p = PathBuf::from(
        std::env::var_os("GRAPPLE_CHROMIUM").unwrap_or_else(|| "/usr/bin/chromium".into()),
    );
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "CI=true but {} is missing (apt-get install chromium)",
        p.display()
    );
    eprintln!(
        "skipping: {} is missing (apt-get install chromium)",
        p.display()
    );
    None
}

/// True when Debian's Tesseract is on PATH (`.ci/run` installs `tesseract-ocr`); false
/// with a notice (a failure under CI).
pub(super) fn tesseract() -> bool {
    let ok = Command::new("tesseract")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok || std::env::var("CI").as_deref() != Ok("true"),
        "CI=true but tesseract is missing (apt-get install tesseract-ocr)"
    );
    if !ok {
        eprintln!("skipping: tesseract is missing (apt-get install tesseract-ocr)");
    }
    ok
}

/// Number of distinct colours in a PNG (a blank or failed page has a handful).
fn colours(png: &Path) -> usize {
    let out = Command::new(crate::common::python_with(&["PIL"]).unwrap())
        .args([
            "-c",
            "import sys; from PIL import Image; im = Image.open(sys.argv[1]).convert('RGB'); \
             print(im.size[0], im.size[1], len(im.getcolors(1 << 24)))",
        ])
        .arg(png)
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    let v: Vec<usize> = s
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    assert_eq!(v.len(), 3, "{}: {s}", png.display());
    assert_eq!((v[0], v[1]), (1600, 1000), "{}", png.display());
    v[2]
}

/// Lane pixels every plot panel must hold (a panel with no lane drawn has none outside its
/// legend; a drawn lane has a thousand or more).
const MIN_LANE_PIXELS: usize = 300;

/// Pixels of its own colour each lane must hold right of its panel's legend: a lane drawn
/// exactly under another has none; the fewest seen of a drawn one, with the widths in
/// drawing order, is 54 (`paper-3dof`, session 18).
const MIN_PIXELS_PER_LANE: usize = 10;

/// The largest |tick label| of the contact inertia error panels after load, %, per
/// recording: the issue's ±3 %, except on `panda-spacecraft`, whose 20 s run leaves the
/// contact RLS lane of Iyy at -3.45 % after the transient (DuckDB on the demo's
/// `estimates.parquet`, t > 5 s), so a panel holding its lanes reaches -4 %.
pub(super) fn inertia_tick_bound(name: &str) -> f64 {
    if name == "panda-spacecraft" { 5.0 } else { 3.0 }
}

/// The method named `name` in the demo report (`contact` or `momentum`).
fn method_named(name: &str) -> Method {
    if name == "contact" {
        Method::Contact
    } else {
        Method::Momentum
    }
}

/// What `viewer_screenshots.py` checks (`GRAPPLE_VIEWER_EXPECT`) on recording `name`, from the demo report's
/// header (`- methods: contact, momentum; estimators: ls, rls, ls-physical`, a line per lane
/// left out, `- momentum ls-physical: not run (...)`, docs/design.md section 14, and
/// `- scenario duration: 100`): the recording's end, per method the colours of the lanes
/// it runs (and of those its residual panels draw: `ls-physical`'s residual is LS's, drawn
/// once beside `ls`), each method's colour (its condition number's lane), the Telemetry
/// tab's colours, the pixel thresholds, the largest span of the contact mass error
/// panel's y ticks, in %, and the bounds of the contact error panels' y ticks (Mass ±1 %,
/// Inertia error [`inertia_tick_bound`]).
pub(super) fn expectations(name: &str, summary: &str) -> serde_json::Value {
    let field = |key: &str| {
        summary
            .lines()
            .find_map(|l| l.split_once(key).map(|(_, v)| v.trim().to_string()))
            .unwrap_or_else(|| panic!("no {key} in the report"))
    };
    let line = field("- methods:");
    let (methods, estimators) = line.split_once("; estimators:").unwrap();
    let list = |s: &str| -> Vec<String> { s.split(',').map(|x| x.trim().to_string()).collect() };
    let (methods, estimators) = (list(methods), list(estimators));
    let omitted = |m: &str, e: &str| {
        summary
            .lines()
            .any(|l| l.starts_with(&format!("- {m} {e}: not run")))
    };
    let colors_of = |residuals: bool| -> serde_json::Map<String, serde_json::Value> {
        methods
            .iter()
            .map(|m| {
                let method = method_named(m);
                let c: Vec<[u8; 3]> = estimators
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| !omitted(m, e))
                    .filter(|(_, e)| {
                        let with_ls = estimators.iter().any(|x| x == "ls") && !omitted(m, "ls");
                        !(residuals && with_ls && *e == "ls-physical")
                    })
                    .map(|(k, _)| lane_color(method, k))
                    .collect();
                (m.clone(), serde_json::json!(c))
            })
            .collect()
    };
    let end: f64 = field("- scenario duration:").parse().unwrap();
    // The estimator the scene shows (viz/README.md, "Scene").
    let shown = ["rls-apsa", "rls", "rtls", "tls", "apsa", "ls"]
        .into_iter()
        .find(|e| estimators.iter().any(|x| x == e))
        .unwrap_or("ls")
        .to_string();
    let shown_index = estimators.iter().position(|e| *e == shown).unwrap_or(0);
    let method_colors: serde_json::Map<String, serde_json::Value> = methods
        .iter()
        .map(|m| (m.clone(), serde_json::json!(lane_color(method_named(m), 0))))
        .collect();
    serde_json::json!({
        "end_s": end,
        "methods": methods,
        "colors": colors_of(false),
        "residual_colors": colors_of(true),
        "method_colors": method_colors,
        "xyz_colors": TELEMETRY_XYZ_COLORS,
        "joints_colors": telemetry_joint_colors(true_model(name).dof()),
        "error_bounds": {"mass": 1.0, "inertia_error": inertia_tick_bound(name)},
        "scene_labels": super::scene_labels::expected_scene_labels(name, (&shown, shown_index)),
        "min_lane_pixels": MIN_LANE_PIXELS,
        "min_pixels_per_lane": MIN_PIXELS_PER_LANE,
        "max_error_span": 2.0,
    })
}

/// The demo recordings the viewer tests open, in order.
pub(super) const RECORDINGS: [&str; 3] = ["paper-3dof", "paper-7dof", "panda-spacecraft"];

/// Whether `GRAPPLE_VIEWER_RECORDINGS` (comma separated, all when unset) picks `name`.
pub(super) fn picked(name: &str) -> bool {
    let only = std::env::var("GRAPPLE_VIEWER_RECORDINGS").unwrap_or_default();
    only.is_empty() || only.split(',').any(|n| n == name)
}

/// Held by each viewer test while it runs: a viewer on a software renderer takes a core or
/// more, and the checks wait for the picture with timeouts, so the web and the native
/// viewer tests take turns.
pub(super) static VIEWER_TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `grapple demo` on `recordings/{name}.mcap` into the target tmp dir
/// (`{tag}-{name}`); returns the demo's folder and its report's `summary.md`.
pub(super) fn demo(name: &str, tag: &str) -> (PathBuf, String) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let demo = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{tag}-{name}"));
    let _ = std::fs::remove_dir_all(&demo);
    let out = Command::new(env!("CARGO_BIN_EXE_grapple"))
        .arg("demo")
        .arg("--file")
        .arg(root.join(format!("recordings/{name}.mcap")))
        .arg("-o")
        .arg(&demo)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "demo: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&format!("rerun {}", demo.join("identify.rrd").display())),
        "{stdout}"
    );
    assert!(stdout.contains("rerun-sdk==0.36.3"), "{stdout}");
    let summary = std::fs::read_to_string(demo.join("report/summary.md")).unwrap();
    (demo, summary)
}

#[test]
fn demo_recordings_load_in_the_web_viewer_with_every_plot_readable() {
    let Some(rerun) = rerun_cli() else { return };
    let Some(python) = python_with(&["playwright", "PIL", "numpy"]) else {
        return;
    };
    let Some(chromium) = chromium() else { return };
    if !tesseract() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let _turn = VIEWER_TURN.lock().unwrap_or_else(|e| e.into_inner());
    for name in RECORDINGS.into_iter().filter(|n| picked(n)) {
        let (demo, summary) = demo(name, "viewer-demo");
        let shots = root.join("target/viewer").join(name);
        let out = Command::new(&python)
            .arg(root.join("tests/interop/viewer_screenshots.py"))
            .arg(&rerun)
            .arg(demo.join("identify.rrd"))
            .arg(&shots)
            .arg(&chromium)
            .env(
                "GRAPPLE_VIEWER_EXPECT",
                expectations(name, &summary).to_string(),
            )
            .output()
            .unwrap();
        let script = "viewer_screenshots.py";
        let empty = ["console_errors", "failures"];
        assert_viewer_result(name, script, &out, &shots, "result", &empty, &LOADED_SHOTS);
    }
}

/// The screenshots of a loaded recording every viewer script keeps (`{key}.png`).
pub(super) const LOADED_SHOTS: [&str; 9] = [
    "scene",
    "centroid",
    "inertia",
    "inertia_error",
    "residuals",
    "identifiability",
    "summary",
    "telemetry",
    "mass",
];

/// Checks what a viewer script (`script`) printed for recording `name`: it exited 0; its
/// JSON, written whole to `shots/{result}.json`, has every list named in `empty` empty;
/// and each screenshot `shots/{key}.png` of `pngs` has more than 500 colours (a blank
/// page has a handful). The message holds only what failed, so that a CI log cut to its
/// ends still shows why.
pub(super) fn assert_viewer_result(
    name: &str,
    script: &str,
    out: &std::process::Output,
    shots: &Path,
    result: &str,
    empty: &[&str],
    pngs: &[&str],
) {
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let whole = shots.join(format!("{result}.json"));
    std::fs::write(&whole, format!("{v:#}")).unwrap();
    let failed: Vec<String> = empty
        .iter()
        .filter(|key| !v[**key].as_array().is_some_and(|a| a.is_empty()))
        .map(|key| format!("{key} {}", v[*key]))
        .collect();
    assert!(
        failed.is_empty(),
        "{name} ({script}): {} (all measured: {})",
        failed.join("; "),
        whole.display()
    );
    for key in pngs {
        let png = shots.join(format!("{key}.png"));
        let n = colours(&png);
        assert!(n > 500, "{}: {n} colours, a blank page?", png.display());
    }
}
