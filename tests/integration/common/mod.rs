//! Test helpers of the root's cross-stage and command-line tests: the workspace's shared
//! ones (`grapple-testkit`) and those that run the built `grapple` binary.

pub use grapple_testkit::*;

/// Runs `grapple simulate ARGS -o DIR/NAME --quiet` (the built binary) and returns the
/// recording's path; fails the test with the binary's stderr if it fails.
pub fn simulate(dir: &std::path::Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
        .arg("simulate")
        .args(args)
        .arg("-o")
        .arg(&out)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Runs the interpreter `python` with `args` and returns its stdout; fails the test with
/// its stderr if it exits non-zero.
pub fn run_python<S: AsRef<std::ffi::OsStr>>(
    python: &std::path::Path,
    args: impl IntoIterator<Item = S>,
) -> Vec<u8> {
    let o = std::process::Command::new(python)
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o.stdout
}

/// [`run_python`], its stdout read as one JSON document.
pub fn python_json<S: AsRef<std::ffi::OsStr>>(
    python: &std::path::Path,
    args: impl IntoIterator<Item = S>,
) -> serde_json::Value {
    serde_json::from_slice(&run_python(python, args)).unwrap()
}

/// Simulates the still scenario (paper-3dof for 10 s, noise-free, the joints at rest, so
/// neither method's data identifies anything) into `dir/still.mcap`; returns its path.
pub fn simulate_still(dir: &std::path::Path) -> std::path::PathBuf {
    let scenario = still_scenario(dir);
    simulate(
        dir,
        "still.mcap",
        &["--scenario", scenario.to_str().unwrap()],
    )
}

/// Writes the still scenario's file into `dir`; returns its path.
fn still_scenario(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("still.toml");
    std::fs::write(
        &path,
        "name = \"still\"\nmodel = \"paper-3dof\"\nduration = 10.0\nnoise = \"none\"\n[trajectory]\namplitude = [0.0]\nfrequency = [0.5]\n",
    )
    .unwrap();
    path
}

/// The true model a recording's scenario metadata carries (`grapple.scenario`,
/// `true_model_toml`).
pub fn true_model(path: &std::path::Path) -> grapple::model::RobotModel {
    let r = grapple::io::mcap_read::McapReader::open(path, Default::default()).unwrap();
    let meta = r
        .summary_metadata()
        .into_iter()
        .find(|m| m.name == "grapple.scenario")
        .unwrap();
    grapple::model::from_toml_str(&meta.entries["true_model_toml"]).unwrap()
}
