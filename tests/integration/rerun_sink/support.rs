//! Helpers of tests/integration/rerun_sink.rs: the Rerun CLI and server, a short identification run
//! into a sink, readers of a saved `.rrd`, child processes.

use grapple::align::AlignedSample;
use grapple::estimate::EstimatorKind;
use grapple::identify::{
    EstimateRow, EventRow, IdentifiabilityRow, IdentifyConfig, Preset as IdPreset, Sink,
};
use grapple::model::{ScenarioPreset, preset};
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
pub fn rerun_cli() -> Option<PathBuf> {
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
pub fn cli(bin: &Path) -> Command {
    let mut c = Command::new(bin);
    if std::env::var_os("CI").is_none() {
        c.env("CI", "false");
    }
    c
}

/// What the identifier gave the sink.
#[derive(Default, Debug)]
pub struct Counts {
    pub aligned: u64,
    pub estimates: BTreeMap<(String, String), u64>,
    pub events: u64,
    /// Samples the spike filter replaced (the run injects two spikes).
    pub rejections: u64,
    pub identifiability: BTreeMap<String, u64>,
    pub windows: BTreeMap<u64, ()>,
}

pub struct Tee {
    pub sink: RerunSink,
    pub counts: Counts,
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
            .entry((r.method.name().into(), r.estimator.name().into()))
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
pub fn info(truth: &grapple::model::RobotModel, cfg: &IdentifyConfig) -> RunInfo {
    let o = &truth.object;
    RunInfo {
        scenario: BTreeMap::from([("preset".to_string(), "paper-3dof".to_string())]),
        truth: Some(InertialParameters {
            mass: o.mass,
            com: o.a,
            inertia: o.inertia,
        }),
        ..RunInfo::new(
            Path::new("synthetic-3dof.mcap"),
            truth.clone(),
            "paper",
            cfg,
        )
    }
}

/// Simulates `seconds` of paper-3dof (paper noise) and identifies it into `target`;
/// `midway` runs after half the samples (to take the viewer away).
pub fn run_with(target: RerunTarget, seconds: f64, midway: impl FnOnce()) -> (Counts, usize) {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.duration = seconds;
    let mut samples = crate::common::aligned_samples(&sc, &truth, false);
    // Two spikes for the spike filter to report (at 0.5 s and 1 s).
    samples[100].base.angular_velocity.x += 1.0;
    samples[200].raw_contact[0].wrench.force.y += 1e4;
    let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
    cfg.estimators = vec![EstimatorKind::Rls, EstimatorKind::RlsApsa];
    cfg.hampel = Some(Default::default());
    let sink = RerunSink::new(target, &info(&truth, &cfg)).expect("sink");
    let mut tee = Tee {
        sink,
        counts: Counts::default(),
    };
    let half = samples.len() / 2;
    let mut midway = Some(midway);
    let samples = samples.into_iter().enumerate().map(|(i, s)| {
        if i == half
            && let Some(f) = midway.take()
        {
            f();
        }
        s
    });
    let report = crate::common::identify(&truth, cfg, samples, &mut tee).report;
    assert!(report.windows > 0);
    tee.counts.rejections = report.rejected.len() as u64;
    assert!(tee.counts.rejections >= 2, "{:?}", report.rejected);
    let results = RunResults {
        summary: &[],
        report: &report,
        align_report: "synthetic".into(),
        topics: Default::default(),
        lost: &[],
        stopped_at: None,
    };
    let warnings = tee.sink.warnings();
    tee.sink.finish(&results).expect("finish");
    (tee.counts, warnings)
}

/// As [`run_with`] with nothing midway.
pub fn run(target: RerunTarget, seconds: f64) -> Counts {
    run_with(target, seconds, || {}).0
}

/// `tests/interop/rerun_check.py` on `file`: the Python SDK's reading of it.
pub fn python_view(file: &Path) -> serde_json::Value {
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
pub fn rrd_print_rows(bin: &Path, file: &Path) -> BTreeMap<String, (u64, String)> {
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

/// A free loopback port (bound, read, released).
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The real `rerun` binary behind the venv's Python launcher (which would outlive a signal
/// sent to the launcher).
pub fn server_bin(launcher: &Path) -> PathBuf {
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
pub struct Server {
    pub child: Child,
    pub port: u16,
}

impl Server {
    pub fn start(bin: &Path, file: &Path) -> Self {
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

    pub fn url(&self) -> String {
        format!("rerun+http://127.0.0.1:{}/proxy", self.port)
    }

    /// Ctrl-C (the server then closes its file), waiting at most 20 s.
    pub fn stop(mut self) {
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

/// Runs this test binary's `child` test in a new process with `env`, returning its stdout
/// and stderr.
pub fn child(name: &str, env: &[(&str, String)]) -> (String, String) {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([
        name,
        "--exact",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ]);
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

/// The child's stderr holds exactly one warning, and the identification finished.
pub fn assert_one_warning(stdout: &str, stderr: &str) {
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
