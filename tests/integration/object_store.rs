//! Recordings and outputs in object storage, against a real S3 server: moto in server
//! mode on a free local port, written to and read back with the official AWS SDK
//! (boto3) and pyarrow's S3 filesystem (tests/interop/s3.py). See docs/design.md
//! section 19.

use crate::common;
use serde_json::Value;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The secret key the tests give: no output may contain it.
const SECRET: &str = "grapple-test-secret-5f2c9a";

/// A moto server, stopped on drop.
struct Moto {
    child: Child,
    port: u16,
    py: PathBuf,
}

impl Drop for Moto {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/s3.py")
}

/// A port nothing listens on (just freed).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Moto {
    /// Starts moto; `checked`: it authenticates every request (no access key is known to
    /// it, so each is refused), else it takes any credential.
    fn start(checked: bool) -> Option<Self> {
        let py = common::python_with(&["moto.server", "boto3", "pyarrow.fs"])?;
        let port = free_port();
        let mut cmd = Command::new(&py);
        cmd.arg(script()).args(["serve", &port.to_string()]);
        cmd.stdout(Stdio::null()).stderr(Stdio::null());
        if checked {
            cmd.env("INITIAL_NO_AUTH_ACTION_COUNT", "0");
        }
        let child = cmd.spawn().unwrap();
        let moto = Moto { child, port, py };
        let start = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "moto did not start"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        Some(moto)
    }

    fn endpoint(&self) -> String {
        format!("http://127.0.0.1:{}", self.port)
    }

    /// The standard AWS variables for this server.
    fn env(&self, cmd: &mut Command) {
        aws_env(cmd, &self.endpoint());
    }

    /// Runs `s3.py ARGS`; its stdout as JSON when there is any.
    fn s3(&self, args: &[&str]) -> Value {
        let mut cmd = Command::new(&self.py);
        cmd.arg(script()).args(args);
        self.env(&mut cmd);
        let o = cmd.output().unwrap();
        assert!(
            o.status.success(),
            "s3.py {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let text = String::from_utf8_lossy(&o.stdout);
        if text.trim().is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap()
        }
    }

    /// Runs `grapple ARGS` against this server.
    fn grapple(&self, args: &[&str]) -> Output {
        let mut cmd = grapple_cmd(args);
        self.env(&mut cmd);
        cmd.output().unwrap()
    }
}

fn aws_env(cmd: &mut Command, endpoint: &str) {
    cmd.env("AWS_ENDPOINT_URL", endpoint)
        .env("AWS_ALLOW_HTTP", "true")
        .env("AWS_ACCESS_KEY_ID", "testing")
        .env("AWS_SECRET_ACCESS_KEY", SECRET)
        .env("AWS_REGION", "us-east-1")
        .env_remove("AWS_PROFILE")
        .env_remove("AWS_SESSION_TOKEN");
}

fn grapple_cmd(args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_grapple"));
    cmd.args(args);
    cmd
}

fn ok(o: &Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `identify --json` without the field that names the source.
fn identify_json(stdout: &str) -> Value {
    let mut doc: Value = serde_json::from_str(stdout).unwrap();
    doc.as_object_mut().unwrap().remove("recording");
    doc
}

/// `(fetched, size)` from the note `URL: fetched X of Y bytes`.
fn fetched(stderr: &[u8]) -> (u64, u64) {
    let text = String::from_utf8_lossy(stderr);
    let line = text
        .lines()
        .find(|l| l.contains(": fetched "))
        .unwrap_or_else(|| panic!("no fetched note in {text}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words.iter().position(|w| *w == "fetched").unwrap();
    (
        words[at + 1].parse().unwrap(),
        words[at + 3].parse().unwrap(),
    )
}

fn sample() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof.mcap")
}

/// `identify` of a recording in the bucket gives the local file's results, whole and for
/// a stretch; the stretch fetches only part of the object; outputs to the bucket arrive
/// whole, with a manifest, and pyarrow reads them back.
#[test]
fn identify_from_a_bucket_is_the_local_run_and_reads_only_its_stretch() {
    let Some(moto) = Moto::start(false) else {
        return;
    };
    let local = sample();
    moto.s3(&["put", "grapple", "in", local.to_str().unwrap()]);
    let url = "s3://grapple/in/paper-3dof.mcap";
    let local_s = local.to_str().unwrap();
    for window in [&[][..], &["--from", "70", "--to", "85"][..]] {
        let mine = moto.grapple(&[&["identify", local_s, "--json"][..], window].concat());
        let theirs = moto.grapple(&[&["identify", url, "--json"][..], window].concat());
        let (a, b) = (ok(&mine, "local"), ok(&theirs, "bucket"));
        assert_eq!(identify_json(&a), identify_json(&b), "window {window:?}");
        let (got, size) = fetched(&theirs.stderr);
        assert_eq!(size, std::fs::metadata(&local).unwrap().len());
        if window.is_empty() {
            assert!(got <= size, "{got} of {size}");
        } else {
            // 15 s of 100, with 5 s before it kept and the summary: under 40 %.
            assert!(
                got * 10 < size * 4,
                "a stretch fetched {got} of {size} bytes"
            );
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let out = "s3://grapple/out/run1";
    let o = moto.grapple(&["identify", url, "--parquet", out, "--report", out]);
    ok(&o, "identify to the bucket");
    let o = grapple_cmd(&["identify", local_s, "--parquet"])
        .arg(dir.path())
        .output()
        .unwrap();
    ok(&o, "identify to a folder");
    let listed = moto.s3(&["list", "grapple", "out/run1/"]);
    let keys: Vec<&str> = listed
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e[0].as_str().unwrap())
        .collect();
    assert!(keys.contains(&"out/run1/estimates.parquet"), "{keys:?}");
    assert!(keys.contains(&"out/run1/summary.md"), "{keys:?}");
    let manifest = moto.s3(&["json", "grapple", "out/run1/_manifest.json"]);
    let listed_sizes: std::collections::BTreeMap<String, u64> = listed
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e[0].as_str()
                    .unwrap()
                    .trim_start_matches("out/run1/")
                    .to_string(),
                e[1].as_u64().unwrap(),
            )
        })
        .filter(|(k, _)| k != "_manifest.json")
        .collect();
    let manifest_sizes: std::collections::BTreeMap<String, u64> = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["key"].as_str().unwrap().to_string(),
                f["bytes"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        listed_sizes, manifest_sizes,
        "the manifest lists every object, at its size"
    );
    let remote = moto.s3(&["parquet", "grapple", "out/run1/estimates.parquet"]);
    let mine = moto.s3(&[
        "local",
        dir.path().join("estimates.parquet").to_str().unwrap(),
    ]);
    assert!(mine["rows"].as_u64().unwrap() > 100, "{}", mine["rows"]);
    assert_eq!(
        remote["data"], mine["data"],
        "estimates.parquet from the bucket"
    );
}

/// Faults in the store are one line on stderr that names the URL, never the secret, and a
/// non-zero exit: a server that refuses connections, a wrong credential, a missing object
/// and an empty prefix.
#[test]
fn store_faults_are_one_line_naming_the_url() {
    let Some(moto) = Moto::start(false) else {
        return;
    };
    let Some(checked) = Moto::start(true) else {
        return;
    };
    moto.s3(&["put", "grapple", "in", sample().to_str().unwrap()]);
    let url = "s3://grapple/in/paper-3dof.mcap";
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let refused = {
        let mut cmd = grapple_cmd(&["identify", url]);
        aws_env(&mut cmd, &format!("http://127.0.0.1:{}", free_port()));
        let start = Instant::now();
        let o = cmd.output().unwrap();
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "refused took {:?}",
            start.elapsed()
        );
        o
    };
    let cases: [(&str, Output, &str, &str); 4] = [
        ("refused", refused, url, "connection refused"),
        (
            "credential",
            checked.grapple(&["identify", url]),
            url,
            "denied",
        ),
        (
            "missing object",
            moto.grapple(&["identify", "s3://grapple/in/nope.mcap"]),
            "s3://grapple/in/nope.mcap",
            "no such object",
        ),
        (
            "missing prefix",
            moto.grapple(&["batch", "s3://grapple/nothing/", "--out", out, "--quiet"]),
            "s3://grapple/nothing/",
            "no objects under this prefix",
        ),
    ];
    for (what, o, names, says) in cases {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{what}: exit 0");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{what}: {err}");
        assert!(lines[0].contains(names), "{what}: {err}");
        assert!(lines[0].to_lowercase().contains(says), "{what}: {err}");
        assert!(!err.contains(SECRET), "{what} printed the secret: {err}");
    }
}

/// What a batch's output holds, as pyarrow reads it (from the bucket when `prefix` is
/// `s3://grapple/...`, else from the folder): every Table 6 row of the Hive-partitioned
/// `summary` dataset, the campaign summary, and the status table's recording, ok and
/// windows columns.
fn dataset(moto: &Moto, out: &str) -> Value {
    let (table, parquet) = match out.strip_prefix("s3://grapple/") {
        Some(prefix) => (
            moto.s3(&["table", "grapple", &format!("{prefix}/summary")]),
            (
                moto.s3(&[
                    "parquet",
                    "grapple",
                    &format!("{prefix}/campaign_summary.parquet"),
                ]),
                moto.s3(&["parquet", "grapple", &format!("{prefix}/status.parquet")]),
            ),
        ),
        None => (
            moto.s3(&["local-table", &format!("{out}/summary")]),
            (
                moto.s3(&["local", &format!("{out}/campaign_summary.parquet")]),
                moto.s3(&["local", &format!("{out}/status.parquet")]),
            ),
        ),
    };
    let (campaign, status) = parquet;
    let status = ["recording", "ok", "windows"].map(|c| status["data"][c].clone());
    serde_json::json!({
        "summary_rows": table["rows"],
        "summary": table["data"],
        "campaign": campaign["data"],
        "status": status,
    })
}

/// Runs `grapple ARGS` against `moto` without waiting.
fn spawn(moto: &Moto, args: &[&str]) -> Child {
    let mut cmd = grapple_cmd(args);
    moto.env(&mut cmd);
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    cmd.spawn().unwrap()
}

/// `batch` of the campaign's prefix into `out`, as shard `shard` (`I/N`), one job.
fn shard_args<'a>(out: &'a str, shard: &'a str) -> [&'a str; 9] {
    let input = "s3://grapple/campaign/";
    [
        "batch", input, "--out", out, "--quiet", "--jobs", "1", "--shard", shard,
    ]
}

/// A shard ran: it printed its summary line.
fn assert_ran(o: &Output) {
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.starts_with("batch: "),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `batch merge OUT`, which exits 1 as the single-process batch (the corrupt recording
/// failed).
fn merge(moto: &Moto, out: &str) {
    let o = moto.grapple(&["batch", "merge", out]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// A campaign in a bucket (20 recordings and a corrupt one) gives the local
/// single-process batch's dataset (every Table 6 row, the campaign summary, the status
/// table with the corrupt recording failed) three ways: one `batch` process straight from
/// the bucket into it; 4 shards as separate processes plus `merge`, also after one shard
/// was killed with SIGKILL part way and run again; and the Ray driver. pyarrow's S3
/// filesystem reads each merged dataset as one Hive-partitioned table.
#[test]
fn a_campaign_in_a_bucket_by_shards_and_ray_is_the_local_batch() {
    let Some(moto) = Moto::start(false) else {
        return;
    };
    let Some(_) = common::python_with(&["ray"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    let mut files = Vec::new();
    for seed in 1..=20 {
        let name = format!("seed{seed:02}.mcap");
        let args = [
            "--scenario",
            "paper-3dof",
            "--duration",
            "8",
            "--seed",
            &seed.to_string(),
        ];
        files.push(common::simulate(&inputs, &name, &args));
    }
    let mut bytes = std::fs::read(&files[0]).unwrap();
    bytes.truncate(bytes.len() / 3);
    bytes[40..60].fill(0xA5);
    files.push(inputs.join("corrupt.mcap"));
    std::fs::write(files.last().unwrap(), bytes).unwrap();
    let mut put = vec!["put", "grapple", "campaign"];
    put.extend(files.iter().map(|f| f.to_str().unwrap()));
    moto.s3(&put);
    let local_out = dir.path().join("local");
    let local_out = local_out.to_str().unwrap();
    let batch = |out: &str, extra: &[&str]| {
        let args = [
            &[
                "batch",
                "s3://grapple/campaign/",
                "--out",
                out,
                "--quiet",
                "--jobs",
                "2",
            ][..],
            extra,
        ]
        .concat();
        moto.grapple(&args)
    };
    let o = grapple_cmd(&[
        "batch",
        inputs.to_str().unwrap(),
        "--quiet",
        "--jobs",
        "2",
        "--out",
        local_out,
    ])
    .output()
    .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let expected = dataset(&moto, local_out);
    assert_eq!(
        expected["status"][0].as_array().unwrap().len(),
        21,
        "{}",
        expected["status"]
    );
    let corrupt = expected["status"][0]
        .as_array()
        .unwrap()
        .iter()
        .position(|n| n == "corrupt")
        .unwrap();
    assert_eq!(expected["status"][1][corrupt], Value::Bool(false));
    assert_eq!(
        expected["status"][1]
            .as_array()
            .unwrap()
            .iter()
            .filter(|v| **v == Value::Bool(true))
            .count(),
        20
    );
    assert!(expected["summary_rows"].as_u64().unwrap() > 20 * 10);

    // One process, straight from the bucket into it.
    let o = batch("s3://grapple/single", &[]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        dataset(&moto, "s3://grapple/single"),
        expected,
        "one process from the bucket"
    );

    // Four shards at once, then the merge; a merge with no shard manifests is refused.
    let sharded = "s3://grapple/sharded";
    let children: Vec<Child> = (0..4)
        .map(|i| spawn(&moto, &shard_args(sharded, &format!("{i}/4"))))
        .collect();
    for c in children {
        assert_ran(&c.wait_with_output().unwrap());
    }
    merge(&moto, sharded);
    assert_eq!(dataset(&moto, sharded), expected, "4 shards and merge");
    let o = moto.grapple(&["batch", "merge", "s3://grapple/single"]);
    assert!(!o.status.success(), "a merge without shard manifests");

    // Shard 2 killed part way and run again: the same dataset.
    let mut killed = spawn(&moto, &shard_args(sharded, "2/4"));
    std::thread::sleep(Duration::from_millis(1500));
    killed.kill().unwrap();
    killed.wait().unwrap();
    assert_ran(&moto.grapple(&shard_args(sharded, "2/4")));
    merge(&moto, sharded);
    assert_eq!(
        dataset(&moto, sharded),
        expected,
        "after a killed shard was run again"
    );

    // The Ray driver, on a local Ray instance of 2 CPUs.
    let driver = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/grapple_ray.py");
    let mut cmd = Command::new(&moto.py);
    cmd.arg(driver)
        .args([
            "s3://grapple/campaign/",
            "--out",
            "s3://grapple/ray",
            "--shards",
            "4",
            "--num-cpus",
            "2",
        ])
        .args(["--grapple", env!("CARGO_BIN_EXE_grapple")]);
    moto.env(&mut cmd);
    let o = cmd.output().unwrap();
    // The driver exits as the merge: 1, the corrupt recording failed.
    assert_eq!(
        o.status.code(),
        Some(1),
        "ray driver: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        dataset(&moto, "s3://grapple/ray"),
        expected,
        "the Ray driver"
    );
}
