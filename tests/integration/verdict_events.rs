//! The physical and conditioning verdicts without flapping, on the committed recordings:
//! the reported transitions (the event log's entries, `reported` rows of the Parquet
//! `events` table) of each lane are at least `VERDICT_DWELL` (10 s) apart, and every raw
//! change of the per-window verdict in `estimates.parquet` is a row of `events.parquet`.

use arrow::array::{Array, BooleanArray, Float64Array, StringArray};
use arrow::record_batch::RecordBatch;
use grapple::sink::verdicts::VERDICT_DWELL;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::BTreeMap;
use std::path::Path;

fn read(path: &Path) -> Vec<RecordBatch> {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ParquetRecordBatchReaderBuilder::try_new(f)
        .unwrap()
        .build()
        .unwrap()
        .map(|b| b.unwrap())
        .collect()
}

fn f64s<'a>(b: &'a RecordBatch, c: &str) -> &'a Float64Array {
    b.column_by_name(c)
        .unwrap_or_else(|| panic!("no column {c}"))
        .as_any()
        .downcast_ref()
        .unwrap()
}

fn strs<'a>(b: &'a RecordBatch, c: &str) -> &'a StringArray {
    b.column_by_name(c)
        .unwrap_or_else(|| panic!("no column {c}"))
        .as_any()
        .downcast_ref()
        .unwrap()
}

/// Lane key of a verdict row: kind, method, estimator.
type Lane = (String, String, String);

#[test]
fn reported_verdict_changes_are_ten_seconds_apart_on_the_committed_recordings() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("verdict_events");
    for name in ["paper-3dof", "paper-7dof", "paper-3dof-clean"] {
        let dir = tmp.join(name);
        let _ = std::fs::remove_dir_all(&dir);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
            .arg("identify")
            .arg(root.join(format!("recordings/{name}.mcap")))
            .arg("--parquet")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        // Raw changes of the physical verdict per lane, from the per-window rows.
        let mut raw: BTreeMap<Lane, (Option<String>, usize)> = BTreeMap::new();
        for b in read(&dir.join("estimates.parquet")) {
            let (m, e, p) = (
                strs(&b, "method"),
                strs(&b, "estimator"),
                strs(&b, "physical"),
            );
            for i in 0..b.num_rows() {
                let key = ("physical".into(), m.value(i).into(), e.value(i).into());
                let lane = raw.entry(key).or_default();
                if lane.0.as_deref().is_some_and(|v| v != p.value(i)) {
                    lane.1 += 1;
                }
                lane.0 = Some(p.value(i).to_string());
            }
        }
        let mut rows: BTreeMap<Lane, Vec<(f64, bool)>> = BTreeMap::new();
        for b in read(&dir.join("events.parquet")) {
            let (t, kind) = (f64s(&b, "t"), strs(&b, "kind"));
            let (m, e) = (strs(&b, "method"), strs(&b, "estimator"));
            let reported: &BooleanArray = b
                .column_by_name("reported")
                .unwrap()
                .as_any()
                .downcast_ref()
                .unwrap();
            for i in 0..b.num_rows() {
                if kind.value(i) == "switch" {
                    assert!(reported.value(i));
                    continue;
                }
                let key = (kind.value(i).into(), m.value(i).into(), e.value(i).into());
                rows.entry(key)
                    .or_default()
                    .push((t.value(i), reported.value(i)));
            }
        }
        for (lane, (_, n)) in &raw {
            let kept = rows.get(lane).map_or(0, Vec::len);
            assert_eq!(kept, *n, "{name} {lane:?}: raw changes in events.parquet");
        }
        let mut total = (0, 0);
        for (lane, r) in &mut rows {
            r.sort_by(|a, b| a.0.total_cmp(&b.0));
            let reported: Vec<f64> = r.iter().filter(|x| x.1).map(|x| x.0).collect();
            for w in reported.windows(2) {
                assert!(
                    w[1] - w[0] >= VERDICT_DWELL - 1e-9,
                    "{name} {lane:?}: reported changes at {} s and {} s",
                    w[0],
                    w[1]
                );
            }
            total.0 += r.len();
            total.1 += reported.len();
        }
        eprintln!(
            "{name}: {} raw verdict changes, {} reported ({} lanes)",
            total.0,
            total.1,
            rows.len()
        );
    }
}
