//! Parquet export: tables, row groups and metadata read back; nothing left behind on error or
//! drop; a SIGKILLed exporter never leaves an incomplete file under a final name; a report of
//! a simulated run.

use grapple_testkit_sink as synthetic;

use grapple_sink::parquet::{ParquetOptions, ParquetSink, TABLES};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Reads a Parquet file completely: `(rows, row groups, reader builder metadata)`.
fn read_all(path: &Path) -> Result<(usize, usize, ParquetRecordBatchReaderBuilder<File>), String> {
    let f = File::open(path).map_err(|e| e.to_string())?;
    let b = ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let groups = b.metadata().num_row_groups();
    let f = File::open(path).map_err(|e| e.to_string())?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(f)
        .map_err(|e| e.to_string())?
        .build()
        .map_err(|e| e.to_string())?;
    let mut rows = 0;
    for batch in reader {
        rows += batch.map_err(|e| e.to_string())?.num_rows();
    }
    Ok((rows, groups, b))
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn tables_read_back_with_row_groups_units_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let samples = 1001;
    let windows = synthetic::export(dir.path(), "synthetic-run", samples, 100, None).unwrap();
    let lanes = synthetic::LANES.len();
    let expect = [
        ("telemetry", samples),
        ("estimates", windows as usize * lanes),
        ("residuals", 2 * windows as usize * lanes),
        ("events", synthetic::expected_events(samples)),
        ("identifiability", 2 * windows as usize),
        ("summary", 10 * lanes),
        ("rejections", 2),
        ("ill_conditioned", 1),
    ];
    for (name, rows) in expect {
        let (n, groups, b) = read_all(&dir.path().join(format!("{name}.parquet"))).unwrap();
        assert_eq!(n, rows, "{name}");
        if name == "telemetry" {
            assert_eq!(groups, 11, "telemetry row groups: one per 100 rows");
            let s = b.schema();
            assert_eq!(
                s.field_with_name("base_wx")
                    .unwrap()
                    .metadata()
                    .get("unit")
                    .map(String::as_str),
                Some("rad/s")
            );
            assert_eq!(
                s.field_with_name("base_wx")
                    .unwrap()
                    .metadata()
                    .get("frame")
                    .map(String::as_str),
                Some("base")
            );
            assert_eq!(
                s.field_with_name("joint_position")
                    .unwrap()
                    .metadata()
                    .get("joint_names")
                    .map(|s| s.split(',').count()),
                Some(3)
            );
        }
        let kv = b
            .metadata()
            .file_metadata()
            .key_value_metadata()
            .cloned()
            .unwrap_or_default();
        let get = |k: &str| kv.iter().find(|e| e.key == k).and_then(|e| e.value.clone());
        assert_eq!(
            get("grapple.recording").as_deref(),
            Some("synthetic-run"),
            "{name}"
        );
        assert_eq!(get("grapple.table").as_deref(), Some(name));
        assert!(get("grapple.scenario").is_some_and(|s| s.contains("\"seed\":\"7\"")));
        assert!(get("grapple.truth").is_some_and(|s| s.contains("\"m\":100")));
        let codec = b.metadata().row_group(0).column(0).compression();
        assert!(
            format!("{codec:?}").starts_with("ZSTD"),
            "{name}: {codec:?}"
        );
    }
    let names: Vec<String> = files(dir.path())
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), TABLES.len(), "only final files: {names:?}");
    // mass is null while 1/m is not positive (window 0, and early swings), known later
    let (_, _, b) = read_all(&dir.path().join("estimates.parquet")).unwrap();
    let batch = b.build().unwrap().next().unwrap().unwrap();
    let m = batch.column_by_name("m").unwrap();
    assert!(
        m.null_count() >= lanes && m.null_count() < batch.num_rows() / 2,
        "{}",
        m.null_count()
    );
}

#[test]
fn dropped_or_failed_export_leaves_no_files() {
    let dir = tempfile::tempdir().unwrap();
    {
        let mut sink = ParquetSink::create_with(
            dir.path(),
            &synthetic::info("x"),
            ParquetOptions {
                batch_rows: 10,
                zstd_level: 1,
            },
        )
        .unwrap();
        synthetic::feed(&mut sink, 300, |_| {});
        assert!(
            !files(dir.path()).is_empty(),
            "temporary files while writing"
        );
        assert!(
            files(dir.path())
                .iter()
                .all(|p| p.to_string_lossy().ends_with(".tmp"))
        );
    }
    assert!(
        files(dir.path()).is_empty(),
        "left behind: {:?}",
        files(dir.path())
    );
    // a directory that cannot be created is an error, not a panic
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"x").unwrap();
    assert!(ParquetSink::create(&blocker.join("sub"), &synthetic::info("x")).is_err());
}

const CHILD_ENV: &str = "GRAPPLE_KILL_TEST_DIR";

/// In the child: export the same synthetic run again and again, slowly, until killed.
fn child_export(dir: &Path) {
    let start = Instant::now();
    let mut run = 0;
    while start.elapsed() < Duration::from_secs(60) {
        let mut sink = ParquetSink::create_with(
            dir,
            &synthetic::info("killed"),
            ParquetOptions {
                batch_rows: 64,
                zstd_level: 1,
            },
        )
        .unwrap();
        let windows = synthetic::feed(&mut sink, 2000, |i| {
            if i == 100 && run == 0 {
                std::fs::write(dir.join("started"), b"1").unwrap();
            }
            if i % 50 == 0 {
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        let rows = synthetic::summary(2000);
        let report = synthetic::report(windows);
        sink.finish(&grapple_sink::RunResults {
            summary: &rows,
            report: &report,
            align_report: String::new(),
            topics: Default::default(),
            lost: &[],
            stopped_at: None,
        })
        .unwrap();
        run += 1;
    }
}

#[test]
fn killed_export_leaves_only_complete_files() {
    if let Ok(dir) = std::env::var(CHILD_ENV) {
        child_export(Path::new(&dir));
        return;
    }
    let exe = std::env::current_exe().unwrap();
    let (mut saw_temp, mut saw_final) = (false, false);
    let delays = [30u64, 90, 170, 260, 410, 650];
    for (i, &delay) in delays.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new(&exe)
            .args([
                "--exact",
                "parquet_export::killed_export_leaves_only_complete_files",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let t0 = Instant::now();
        // the last kill waits for a first complete export, so final files are checked too
        let ready = if i + 1 == delays.len() {
            "ill_conditioned.parquet"
        } else {
            "started"
        };
        while !dir.path().join(ready).exists() && t0.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(delay));
        child.kill().unwrap(); // SIGKILL on Unix
        let status = child.wait().unwrap();
        assert!(!status.success(), "the child was killed");
        let expected = [
            ("telemetry", 2000usize),
            ("estimates", 99 * 4),
            ("summary", 40),
            ("rejections", 2),
        ];
        for p in files(dir.path()) {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.ends_with(".tmp") {
                saw_temp = true;
                continue;
            }
            if name == "started" {
                continue;
            }
            assert!(name.ends_with(".parquet"), "unexpected {name}");
            saw_final = true;
            let (rows, _, _) = read_all(&p).unwrap_or_else(|e| {
                panic!("incomplete final file {name} after kill at +{delay} ms: {e}")
            });
            if let Some((_, n)) = expected
                .iter()
                .find(|(t, _)| format!("{t}.parquet") == name)
            {
                assert_eq!(rows, *n, "{name}");
            }
        }
    }
    assert!(saw_temp, "no kill landed mid-export");
    assert!(saw_final, "no export completed before a kill");
}

#[test]
fn report_of_a_simulated_run() {
    use grapple_physics::identify::{IdentifyConfig, Preset as IdPreset};
    use grapple_physics::model::{ScenarioPreset, preset};
    use grapple_physics::sim::scenario::Scenario;
    use grapple_sink::report::{ReportSeries, write_report};
    let out = std::env::var_os("GRAPPLE_REPORT_OUT").map(PathBuf::from);
    let tmp = tempfile::tempdir().unwrap();
    let dir = out.unwrap_or_else(|| tmp.path().to_path_buf());
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.duration = std::env::var("GRAPPLE_REPORT_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12.0);
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
    cfg.summary_span = cfg.summary_span.min(sc.duration / 4.0);
    let mut info = synthetic::info("paper-3dof-sim");
    info.model = truth.clone();
    let mut pq = ParquetSink::create(&dir, &info).unwrap();
    let mut series = ReportSeries::default();
    let run = grapple_testkit::identify(
        &truth,
        cfg,
        samples,
        &mut synthetic::Tee(vec![&mut pq, &mut series]),
    );
    let results = grapple_sink::RunResults {
        summary: &run.summary,
        report: &run.report,
        align_report: String::new(),
        topics: Default::default(),
        lost: &[],
        stopped_at: None,
    };
    let tables = pq.finish(&results).unwrap();
    assert_eq!(tables.rows("estimates"), Some(run.report.windows * 4));
    let written = write_report(&dir, &info, &results, &series).unwrap();
    for p in &written {
        assert!(
            std::fs::metadata(p).unwrap().len() > 1000,
            "{}",
            p.display()
        );
    }
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(md.contains("| m | kg | 100.0000 |"), "{md}");
    assert!(
        written
            .iter()
            .any(|p| p.ends_with("convergence_inertia.png"))
    );
}
