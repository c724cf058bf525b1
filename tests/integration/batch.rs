//! Batch runs: a failing recording is reported and the others finish; the Hive dataset and
//! campaign tables; the interop check of every table with pyarrow and DuckDB.

use crate::common;

use grapple_testkit_sink as synthetic;

use grapple::batch::{BatchItem, BatchOptions, RunnerError, run_batch_with};
use std::path::{Path, PathBuf};

const SAMPLES: usize = 801;

/// Stands in for the lead's single-recording runner: a file holding `GARBAGE` is
/// unreadable, anything else gets a synthetic run exported into `work`.
fn fake_runner(path: &Path, work: &Path, _threads: usize) -> Result<BatchItem, RunnerError> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if text.starts_with("GARBAGE") {
        return Err("not an MCAP file (bad magic)".into());
    }
    let name = path
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let windows = synthetic::export(work, &name, SAMPLES, 256, Some(work))?;
    Ok(BatchItem {
        summary: synthetic::summary(SAMPLES),
        windows,
        data_lost: None,
    })
}

/// A campaign keeps the cores busy as it drains: a recording runs on one thread while at
/// least `jobs` are left to start, and each of the last `jobs - 1` (every one, when there
/// are fewer than `jobs`) on three (`threads_per_recording`, docs/design.md section 7).
#[test]
fn the_last_recordings_of_a_batch_get_three_threads() {
    for (n, jobs, threes) in [(5, 2, 1), (5, 3, 2), (2, 3, 2), (4, 1, 0)] {
        let tmp = tempfile::tempdir().unwrap();
        let rec = tmp.path().join("recordings");
        std::fs::create_dir_all(&rec).unwrap();
        campaign(&rec, n, &[]);
        let seen = std::sync::Mutex::new(Vec::new());
        let runner = |path: &Path, work: &Path, threads: usize| {
            seen.lock().unwrap().push(threads);
            fake_runner(path, work, threads)
        };
        let options = BatchOptions {
            jobs,
            progress: false,
            plots: false,
            ..BatchOptions::default()
        };
        let inputs = std::slice::from_ref(&rec);
        let r = run_batch_with(inputs, &tmp.path().join("out"), &options, &runner);
        assert_eq!(r.unwrap().status.iter().filter(|s| s.ok).count(), n);
        let seen = seen.into_inner().unwrap();
        assert_eq!(seen.len(), n, "{n} recordings on {jobs} jobs");
        let three = seen.iter().filter(|&&t| t == 3).count();
        assert_eq!(three, threes, "{n} recordings on {jobs} jobs: {seen:?}");
        assert!(seen.iter().all(|&t| t == 1 || t == 3), "{seen:?}");
    }
}

fn campaign(dir: &Path, n: usize, bad: &[usize]) -> Vec<String> {
    (0..n)
        .map(|i| {
            let name = format!("seed-{i:02}");
            let body = if bad.contains(&i) { "GARBAGE" } else { "ok" };
            std::fs::write(dir.join(format!("{name}.mcap")), body).unwrap();
            name
        })
        .collect()
}

#[test]
fn failing_recording_is_reported_and_the_others_finish() {
    let tmp = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("GRAPPLE_BATCH_OUT").map(PathBuf::from);
    let root = keep.unwrap_or_else(|| tmp.path().to_path_buf());
    let rec = root.join("recordings");
    std::fs::create_dir_all(&rec).unwrap();
    let names = campaign(&rec, 5, &[2]);
    std::fs::write(rec.join("notes.txt"), "not a recording").unwrap();
    let out = root.join("out");
    let inputs = vec![rec.clone(), rec.join("missing.mcap")];
    let r = run_batch_with(
        &inputs,
        &out,
        &BatchOptions {
            jobs: 2,
            progress: false,
            plots: true,
            ..BatchOptions::default()
        },
        &fake_runner,
    )
    .unwrap();
    assert_eq!(r.status.len(), 6);
    assert_eq!(r.jobs, 2);
    let failed: Vec<&str> = r
        .status
        .iter()
        .filter(|s| !s.ok)
        .map(|s| s.recording.as_str())
        .collect();
    assert_eq!(failed, ["seed-02", "missing"]);
    assert!(
        r.status
            .iter()
            .filter(|s| !s.ok)
            .all(|s| s.error.as_ref().is_some_and(|e| !e.is_empty()))
    );
    for n in names.iter().filter(|n| *n != "seed-02") {
        for t in ["estimates", "summary", "events", "telemetry", "rejections"] {
            assert!(
                out.join(t)
                    .join(format!("recording={n}"))
                    .join("part-0.parquet")
                    .is_file(),
                "{t} {n}"
            );
        }
        assert!(
            out.join("runs")
                .join(n)
                .join("convergence_mass.png")
                .is_file()
        );
    }
    assert!(!out.join("estimates").join("recording=seed-02").exists());
    // 4 lanes x 10 parameters, each over the 4 good recordings
    assert_eq!(r.campaign.len(), 40);
    assert!(
        r.campaign
            .iter()
            .all(|c| c.recordings == 4 && c.std.abs() < 1e-12)
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.contains("| seed-02 | failed | not an MCAP file (bad magic) |"),
        "{md}"
    );
    assert!(md.contains("(4 ok, 2 failed)"));
    for f in [
        "status.parquet",
        "campaign_summary.parquet",
        "error_distribution.png",
        "error_distribution.svg",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // a second batch into the same folder drops the partitions of a now-failing recording
    std::fs::write(rec.join("seed-01.mcap"), "GARBAGE").unwrap();
    let pattern = rec.join("seed-0?.mcap");
    let r = run_batch_with(
        &[pattern],
        &out,
        &BatchOptions {
            jobs: 1,
            progress: false,
            plots: false,
            ..BatchOptions::default()
        },
        &fake_runner,
    )
    .unwrap();
    assert_eq!(r.status.iter().filter(|s| !s.ok).count(), 2);
    assert!(!out.join("estimates").join("recording=seed-01").exists());
    assert!(
        run_batch_with(
            &[rec.join("nothing-*.mcap")],
            &out,
            &BatchOptions::default(),
            &fake_runner
        )
        .is_err()
    );
}

#[test]
fn every_table_reads_in_pyarrow_and_duckdb() {
    let Some(py) = common::python_with(&["pyarrow", "duckdb"]) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let windows = synthetic::export(&run, "single", SAMPLES, 128, None).unwrap() as usize;
    let lanes = synthetic::LANES.len();
    let tables = serde_json::json!({
        "telemetry": SAMPLES, "estimates": windows * lanes, "residuals": 2 * windows * lanes,
        "events": synthetic::expected_events(SAMPLES), "identifiability": 2 * windows,
        "summary": 10 * lanes, "rejections": 2, "ill_conditioned": 1,
    });
    let rec = tmp.path().join("recordings");
    std::fs::create_dir_all(&rec).unwrap();
    let names = campaign(&rec, 4, &[3]);
    let out = tmp.path().join("out");
    run_batch_with(
        &[rec.join("*.mcap")],
        &out,
        &BatchOptions {
            jobs: 2,
            progress: false,
            plots: false,
            ..BatchOptions::default()
        },
        &fake_runner,
    )
    .unwrap();
    let manifest = serde_json::json!({
        "run": { "dir": run, "recording": "single", "tables": tables },
        "batch": {
            "out": out, "ok": names[..3], "failed": [names[3].clone()],
            "estimates_per_lane": windows, "estimates_rows": windows * lanes, "summary_rows": 10 * lanes,
        },
    });
    let mpath = tmp.path().join("manifest.json");
    std::fs::write(&mpath, manifest.to_string()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_parquet.py");
    let o = std::process::Command::new(py)
        .arg(script)
        .arg(&mpath)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("{text}");
    assert!(o.status.success(), "{text}");
}

/// A recording with one damaged chunk is `lossy` in the status table (the chunk and its
/// messages named), its `lost_chunks` table has the chunk, and the intact one is `ok`.
#[test]
fn a_damaged_recording_is_lossy_in_the_status_table() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/paper-3dof-clean.mcap");
    let mut bytes = std::fs::read(&src).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ci = summary.chunk_indexes[5].clone();
    bytes[(ci.chunk_start_offset + ci.chunk_length / 2) as usize] ^= 0x10;
    let inputs = dir.path().join("in");
    std::fs::create_dir_all(&inputs).unwrap();
    std::fs::write(inputs.join("damaged.mcap"), &bytes).unwrap();
    std::fs::copy(&src, inputs.join("intact.mcap")).unwrap();
    let out = dir.path().join("out");
    let options = BatchOptions {
        jobs: 2,
        progress: false,
        plots: false,
        ..Default::default()
    };
    let r = grapple::batch::run_batch(&[inputs], &out, &options).unwrap();
    let by = |name: &str| r.status.iter().find(|s| s.recording == name).unwrap();
    let damaged = by("damaged");
    assert!(damaged.ok, "{damaged:?}");
    let lost = damaged.data_lost.as_deref().expect("data lost");
    assert!(lost.contains("1 damaged chunk(s) skipped"), "{lost}");
    assert_eq!(by("intact").data_lost, None);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        md.lines()
            .any(|l| l.starts_with("| damaged | lossy | 1 damaged chunk(s) skipped")),
        "{md}"
    );
    assert!(md.lines().any(|l| l.starts_with("| intact | ok |")), "{md}");
    let table = out.join("lost_chunks/recording=damaged/part-0.parquet");
    let f = parquet::file::reader::SerializedFileReader::new(std::fs::File::open(&table).unwrap())
        .unwrap();
    use parquet::file::reader::FileReader;
    assert_eq!(f.metadata().file_metadata().num_rows(), 1);
}

/// `grapple batch INPUTS --out OUT` (the built binary): its exit status and stdout.
fn batch_binary(inputs: &[PathBuf], out: &Path) -> (Option<i32>, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
        .arg("batch")
        .args(inputs)
        .arg("--out")
        .arg(out)
        .args(["--jobs", "2", "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

/// The binary's exit status: 0 when every recording is complete, 3 when one lost a chunk,
/// 1 when one failed (even with another lossy).
#[test]
fn batch_exits_0_complete_3_lossy_1_failed() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/panda-spacecraft.mcap");
    let intact = dir.path().join("intact.mcap");
    std::fs::copy(&src, &intact).unwrap();
    let mut bytes = std::fs::read(&src).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ci = summary.chunk_indexes[2].clone();
    bytes[(ci.chunk_start_offset + ci.chunk_length / 2) as usize] ^= 0x10;
    let damaged = dir.path().join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, "not an MCAP file").unwrap();
    let cases = [
        (vec![intact], 0, "(0 failed, 0 lossy)"),
        (vec![damaged.clone()], 3, "(0 failed, 1 lossy)"),
        (vec![garbage, damaged], 1, "(1 failed, 1 lossy)"),
    ];
    for (i, (inputs, want, line)) in cases.into_iter().enumerate() {
        let (code, out) = batch_binary(&inputs, &dir.path().join(format!("out-{i}")));
        assert_eq!(code, Some(want), "{inputs:?}: {out}");
        assert!(out.contains(line), "{inputs:?}: {out}");
    }
}

/// `grapple batch --config FILE` runs every recording with the file's settings (here one
/// lane, contact LS: 10 summary rows, not the preset's 60), and a file it cannot use is
/// one error line naming the file and the key before any recording is opened.
#[test]
fn batch_config_applies_to_every_recording_and_a_bad_one_stops_first() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("in");
    std::fs::create_dir_all(&rec).unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/panda-spacecraft.mcap");
    for name in ["a", "b"] {
        std::fs::copy(&src, rec.join(format!("{name}.mcap"))).unwrap();
    }
    let run = |config: &str, out: &Path| {
        let path = dir.path().join("config.toml");
        std::fs::write(&path, config).unwrap();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
            .arg("batch")
            .arg(&rec)
            .arg("--out")
            .arg(out)
            .arg("--config")
            .arg(&path)
            .args(["--jobs", "2", "--quiet"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
            path,
        )
    };
    let out = dir.path().join("out");
    let (code, err, _) = run("methods = [\"contact\"]\nestimators = [\"ls\"]\n", &out);
    assert_eq!(code, Some(0), "{err}");
    use parquet::file::reader::FileReader;
    for name in ["a", "b"] {
        let table = out.join(format!("summary/recording={name}/part-0.parquet"));
        let f =
            parquet::file::reader::SerializedFileReader::new(std::fs::File::open(&table).unwrap())
                .unwrap();
        assert_eq!(f.metadata().file_metadata().num_rows(), 10, "{name}");
    }
    let bad = dir.path().join("bad");
    let (code, err, path) = run("dt = -1\n", &bad);
    assert_ne!(code, Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let line = err.lines().find(|l| l.contains("dt")).unwrap_or_default();
    assert!(line.contains(&path.display().to_string()), "{err}");
    assert!(line.contains("must be in (0, 60]"), "{err}");
    assert!(!bad.join("summary").exists(), "a recording ran: {err}");
}
