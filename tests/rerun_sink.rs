//! The Rerun sink against the real Rerun CLI 0.36.3 from the project's venv: a saved
//! `.rrd` passes `rerun rrd verify` and holds the promised entities, components and row
//! counts (read back by `rerun rrd print` and by the Python SDK in
//! `tests/interop/rerun_check.py`); a live `rerun --serve-grpc` receives a streamed run;
//! a run with no viewer listening finishes with exactly one warning.

mod common;

use grapple::align::AlignedSample;
use grapple::estimate::EstimatorKind;
use grapple::identify::{
    EstimateRow, EventRow, IdentifiabilityRow, Identifier, IdentifyConfig, Preset as IdPreset, Sink,
};
use grapple::model::{Preset, preset};
use grapple::sim::scenario::Scenario;
use grapple::sink::rerun::{RerunSink, RerunTarget};
use grapple::sink::{RunInfo, RunResults};
use grapple::telemetry::InertialParameters;
use std::collections::BTreeMap;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The venv's `rerun`, or `None` with a notice (a failure when `CI=true`).
fn rerun_cli() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/rerun");
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var("CI").as_deref() != Ok("true"),
        "{} is missing: pip install rerun-sdk==0.36.3 into .venv",
        p.display()
    );
    eprintln!(
        "SKIPPED: {} is missing (pip install rerun-sdk==0.36.3 into .venv)",
        p.display()
    );
    None
}

/// A Rerun CLI command with its usage analytics off (it honours `CI` being set).
fn cli(bin: &Path) -> Command {
    let mut c = Command::new(bin);
    if std::env::var_os("CI").is_none() {
        c.env("CI", "false");
    }
    c
}

/// What the identifier gave the sink.
#[derive(Default, Debug)]
struct Counts {
    aligned: u64,
    estimates: BTreeMap<(String, String), u64>,
    events: u64,
    identifiability: BTreeMap<String, u64>,
    windows: BTreeMap<u64, ()>,
}

struct Tee {
    sink: RerunSink,
    counts: Counts,
}

impl Sink for Tee {
    fn aligned(&mut self, s: &AlignedSample) {
        self.counts.aligned += 1;
        self.sink.aligned(s);
    }
    fn estimate(&mut self, r: &EstimateRow) {
        *self
            .counts
            .estimates
            .entry((r.method.name().into(), r.estimator.into()))
            .or_default() += 1;
        self.counts.windows.insert(r.window, ());
        self.sink.estimate(r);
    }
    fn event(&mut self, r: &EventRow) {
        self.counts.events += 1;
        self.sink.event(r);
    }
    fn identifiability(&mut self, r: &IdentifiabilityRow) {
        *self
            .counts
            .identifiability
            .entry(r.method.name().into())
            .or_default() += 1;
        self.sink.identifiability(r);
    }
}

/// The run's description for the sink.
fn info(truth: &grapple::model::RobotModel, cfg: &IdentifyConfig) -> RunInfo {
    let o = &truth.object;
    RunInfo {
        recording: "synthetic-3dof".into(),
        path: PathBuf::from("synthetic-3dof.mcap"),
        scenario: BTreeMap::from([("preset".to_string(), "paper-3dof".to_string())]),
        truth: Some(InertialParameters {
            mass: o.mass,
            com: o.a,
            inertia: o.inertia,
        }),
        model: truth.clone(),
        config_name: "paper".into(),
        methods: cfg.methods.iter().map(|m| m.name().to_string()).collect(),
        estimators: cfg
            .estimators
            .iter()
            .map(|e| e.name().to_string())
            .collect(),
    }
}

/// Simulates `seconds` of paper-3dof (paper noise) and identifies it into `target`;
/// `midway` runs after half the samples (to take the viewer away).
fn run_with(target: RerunTarget, seconds: f64, midway: impl FnOnce()) -> (Counts, usize) {
    let truth = preset(Preset::Paper3Dof);
    let mut sc = Scenario::preset(Preset::Paper3Dof);
    sc.duration = seconds;
    let samples = common::aligned_samples(&sc, &truth, false);
    let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
    cfg.estimators = vec![EstimatorKind::Rls, EstimatorKind::RlsApsa];
    let sink = RerunSink::new(target, &info(&truth, &cfg)).expect("sink");
    let mut tee = Tee {
        sink,
        counts: Counts::default(),
    };
    let mut id = Identifier::new(truth, cfg);
    let half = samples.len() / 2;
    let mut midway = Some(midway);
    for (i, s) in samples.into_iter().enumerate() {
        if i == half
            && let Some(f) = midway.take()
        {
            f();
        }
        id.push(s, &mut tee);
    }
    let report = id.finish(&mut tee);
    assert!(report.windows > 0);
    let results = RunResults {
        summary: &[],
        report: &report,
        align_report: "synthetic".into(),
    };
    let warnings = tee.sink.warnings();
    tee.sink.finish(&results).expect("finish");
    (tee.counts, warnings)
}

/// As [`run_with`] with nothing midway.
fn run(target: RerunTarget, seconds: f64) -> Counts {
    run_with(target, seconds, || {}).0
}

/// `tests/interop/rerun_check.py` on `file`: the Python SDK's reading of it.
fn python_view(file: &Path) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = cli(&root.join(".venv/bin/python"))
        .arg(root.join("tests/interop/rerun_check.py"))
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rerun_check.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Rows per entity path (temporal chunks only) from `rerun rrd print`'s summary lines:
/// `Chunk(...) with N rows (SIZE) - /path - data columns: [...]`.
fn rrd_print_rows(bin: &Path, file: &Path) -> BTreeMap<String, (u64, String)> {
    let out = cli(bin).args(["rrd", "print"]).arg(file).output().unwrap();
    assert!(
        out.status.success(),
        "rrd print: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut rows: BTreeMap<String, (u64, String)> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some(rest) = line.strip_prefix("Chunk(") else {
            continue;
        };
        let Some((_, rest)) = rest.split_once(" with ") else {
            continue;
        };
        let Some((n, rest)) = rest.split_once(" rows ") else {
            continue;
        };
        let mut parts = rest.split(" - ");
        let (_, Some(path), Some(cols)) = (parts.next(), parts.next(), parts.next()) else {
            continue;
        };
        let e = rows.entry(path.to_string()).or_default();
        // Static style chunks carry no time: count data rows of the time series only.
        if !cols.contains("SeriesLines") && !cols.contains("SeriesPoints") {
            e.0 += n.parse::<u64>().unwrap();
            e.1 = cols.to_string();
        }
    }
    rows
}

/// What every run promises, checked against the Python SDK's and the CLI's reading.
fn check_contents(bin: &Path, file: &Path, c: &Counts) {
    let v = python_view(file);
    assert_eq!(v["recordings"], 1);
    assert_eq!(v["blueprints"], 1);
    let ents = &v["entities"];
    let rows = |p: &str| {
        ents[p]["rows"]
            .as_u64()
            .unwrap_or_else(|| panic!("{p} missing"))
    };
    let ctype = |p: &str, comp: &str| {
        ents[p]["components"][comp]
            .as_str()
            .unwrap_or_else(|| panic!("{p} has no {comp}"))
            .to_string()
    };
    let windows = c.windows.len() as u64;
    for ((m, e), n) in &c.estimates {
        for p in grapple::identify::output::PARAMETER_NAMES {
            for root in ["estimates", "errors"] {
                let path = format!("/{root}/{p}/{m}/{e}");
                assert_eq!(rows(&path), *n, "{path}");
                assert_eq!(ctype(&path, "Scalars:scalars"), "rerun.components.Scalar");
                assert_eq!(ents[&path]["timelines"], serde_json::json!(["time"]));
            }
        }
        for s in [1, 2] {
            assert_eq!(rows(&format!("/residuals/{m}/step{s}/{e}")), *n);
        }
        assert_eq!(rows(&format!("/plausibility/{m}/{e}")), *n);
    }
    for p in grapple::identify::output::PARAMETER_NAMES {
        assert_eq!(rows(&format!("/estimates/{p}/truth")), windows);
    }
    for (m, n) in &c.identifiability {
        assert_eq!(rows(&format!("/identifiability/{m}")), *n);
    }
    assert_eq!(rows("/events/switches"), c.events);
    assert_eq!(
        ctype("/events/switches", "TextLog:text"),
        "rerun.components.Text"
    );
    let widths = [
        ("angular_velocity", "base", 3),
        ("linear_velocity", "base", 3),
        ("position", "joints", 3),
        ("velocity", "joints", 3),
    ];
    for (leaf, group, w) in widths {
        let path = format!("/telemetry/{group}/{leaf}");
        assert_eq!(rows(&path), c.aligned, "{path}");
        assert_eq!(ents[&path]["widths"], serde_json::json!([w]), "{path}");
    }
    for path in [
        "/telemetry/wrist/force",
        "/telemetry/wrist/torque",
        "/telemetry/contact/force",
        "/telemetry/contact/torque",
    ] {
        assert_eq!(rows(path), c.aligned, "{path}");
    }
    // The scene at 10 Hz: one frame per 0.1 s of recording time, both ends included.
    let span = ents["/telemetry/joints/position"]["t_max"]
        .as_f64()
        .unwrap()
        - ents["/telemetry/joints/position"]["t_min"]
            .as_f64()
            .unwrap();
    let frames = (span / 0.1 + 1e-6).floor() as u64 + 1;
    for (path, comp, ty) in [
        (
            "/scene/spacecraft",
            "Boxes3D:half_sizes",
            "rerun.components.HalfSize3D",
        ),
        (
            "/scene/links",
            "LineStrips3D:strips",
            "rerun.components.LineStrip3D",
        ),
        (
            "/scene/joints",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/grasp",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/forces/contact",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/forces/wrist_force",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/forces/wrist_torque",
            "Arrows3D:vectors",
            "rerun.components.Vector3D",
        ),
        (
            "/scene/object/truth/com",
            "Points3D:positions",
            "rerun.components.Position3D",
        ),
        (
            "/scene/object/truth/inertia",
            "Ellipsoids3D:half_sizes",
            "rerun.components.HalfSize3D",
        ),
    ] {
        assert_eq!(rows(path), frames, "{path}");
        assert_eq!(ctype(path, comp), ty, "{path}");
    }
    for m in ["contact", "momentum"] {
        let path = format!("/scene/object/{m}/com");
        assert!(rows(&path) > 0 && rows(&path) <= frames, "{path}");
    }
    assert_eq!(ents["/summary"]["static_rows"].as_u64(), Some(2));
    // The blueprint: the 3D view, the event log, mass, centroid and inertia plots.
    let views = v["views"].as_array().unwrap();
    let origin = |o: &str| {
        views
            .iter()
            .find(|x| x["origin"] == o)
            .map(|x| x["class"].as_str().unwrap_or("").to_string())
    };
    assert_eq!(origin("/scene").as_deref(), Some("3D"));
    assert_eq!(origin("/events").as_deref(), Some("TextLog"));
    for p in grapple::identify::output::PARAMETER_NAMES {
        assert_eq!(
            origin(&format!("/estimates/{p}")).as_deref(),
            Some("TimeSeries"),
            "{p}"
        );
    }
    // Cross-check the row counts with the CLI's own reading.
    let printed = rrd_print_rows(bin, file);
    for ((m, e), n) in &c.estimates {
        let (r, cols) = &printed[&format!("/estimates/m/{m}/{e}")];
        assert_eq!((r, cols.as_str()), (n, "data columns: [Scalars:scalars]"));
    }
    assert_eq!(printed["/telemetry/base/angular_velocity"].0, c.aligned);
    assert_eq!(printed["/events/switches"].0, c.events);
}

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

/// A free loopback port (bound, read, released).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The real `rerun` binary behind the venv's Python launcher (which would outlive a signal
/// sent to the launcher).
fn server_bin(launcher: &Path) -> PathBuf {
    let lib = launcher
        .parent()
        .and_then(Path::parent)
        .map(|v| v.join("lib"))
        .unwrap_or_default();
    let found = std::fs::read_dir(&lib)
        .into_iter()
        .flatten()
        .flatten()
        .map(|d| d.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
        .find(|p| p.exists());
    found.unwrap_or_else(|| launcher.to_path_buf())
}

/// `rerun --serve-grpc` on a loopback port, saving what it receives to `file`.
struct Server {
    child: Child,
    port: u16,
}

impl Server {
    fn start(bin: &Path, file: &Path) -> Self {
        let port = free_port();
        let child = cli(&server_bin(bin))
            .args([
                "--serve-grpc",
                "--bind",
                "127.0.0.1",
                "--port",
                &port.to_string(),
                "--save",
            ])
            .arg(file)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "rerun --serve-grpc did not listen on {port}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        Self { child, port }
    }

    fn url(&self) -> String {
        format!("rerun+http://127.0.0.1:{}/proxy", self.port)
    }

    /// Ctrl-C (the server then closes its file), waiting at most 20 s.
    fn stop(mut self) {
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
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

/// Runs this test binary's `child` test in a new process with `env`, returning its stdout
/// and stderr.
fn child(name: &str, env: &[(&str, String)]) -> (String, String) {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([name, "--exact", "--nocapture", "--test-threads=1"]);
    for (k, v) in env {
        c.env(k, v);
    }
    let start = Instant::now();
    let out = c.output().unwrap();
    eprintln!("{name}: {:.1} s", start.elapsed().as_secs_f64());
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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

/// The child's stderr holds exactly one warning, and the identification finished.
fn assert_one_warning(stdout: &str, stderr: &str) {
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.contains("warning")).collect();
    assert_eq!(warnings.len(), 1, "stderr:\n{stderr}");
    assert!(
        warnings[0].starts_with("grapple: warning: Rerun: ")
            && warnings[0].ends_with("identification goes on without the viewer"),
        "{}",
        warnings[0]
    );
    let done = stdout.split_whitespace().collect::<Vec<_>>().join(" ");
    let done = done
        .split("CHILD-DONE")
        .nth(1)
        .unwrap_or_else(|| panic!("child did not finish:\n{stdout}"));
    assert!(
        done.contains("windows=20") && done.contains("samples=401"),
        "{done}"
    );
    eprintln!("{}", warnings[0]);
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
