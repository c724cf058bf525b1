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

/// `batch` straight from a bucket prefix into the bucket gives the local batch's dataset:
/// the same Table 6 rows and campaign summary, the corrupt recording in the status
/// table, read back by pyarrow as one Hive-partitioned table.
#[test]
fn batch_from_a_bucket_is_the_local_batch() {
    let Some(moto) = Moto::start(false) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    for seed in [1, 2, 3] {
        common::simulate(
            &inputs,
            &format!("seed{seed}.mcap"),
            &[
                "--scenario",
                "paper-3dof",
                "--duration",
                "12",
                "--seed",
                &seed.to_string(),
            ],
        );
    }
    let mut bytes = std::fs::read(inputs.join("seed1.mcap")).unwrap();
    bytes.truncate(bytes.len() / 3);
    bytes[40..60].fill(0xA5);
    std::fs::write(inputs.join("corrupt.mcap"), bytes).unwrap();
    let files: Vec<String> = ["corrupt", "seed1", "seed2", "seed3"]
        .iter()
        .map(|n| {
            inputs
                .join(format!("{n}.mcap"))
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let mut put = vec!["put", "grapple", "campaign"];
    put.extend(files.iter().map(String::as_str));
    moto.s3(&put);
    let local_out = dir.path().join("local");
    let o = grapple_cmd(&[
        "batch",
        inputs.to_str().unwrap(),
        "--quiet",
        "--jobs",
        "2",
        "--out",
    ])
    .arg(&local_out)
    .output()
    .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = moto.grapple(&[
        "batch",
        "s3://grapple/campaign/",
        "--out",
        "s3://grapple/results",
        "--quiet",
        "--jobs",
        "2",
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let local = |rel: &str| local_out.join(rel).to_string_lossy().into_owned();
    for (remote, mine) in [
        (
            moto.s3(&["table", "grapple", "results/summary"]),
            moto.s3(&["local-table", &local("summary")]),
        ),
        (
            moto.s3(&["parquet", "grapple", "results/campaign_summary.parquet"]),
            moto.s3(&["local", &local("campaign_summary.parquet")]),
        ),
    ] {
        assert!(mine["rows"].as_u64().unwrap() > 0);
        assert_eq!(remote["rows"], mine["rows"]);
        assert_eq!(remote["data"], mine["data"]);
    }
    let status = moto.s3(&["parquet", "grapple", "results/status.parquet"]);
    let names = status["data"]["recording"].as_array().unwrap();
    let oks = status["data"]["ok"].as_array().unwrap();
    assert_eq!(names.len(), 4, "{status}");
    let corrupt = names.iter().position(|n| n == "corrupt").unwrap();
    assert_eq!(oks[corrupt], Value::Bool(false), "{status}");
    assert_eq!(
        oks.iter().filter(|v| **v == Value::Bool(true)).count(),
        3,
        "{status}"
    );
}
