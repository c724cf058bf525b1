//! Batch runs over many recordings: a rayon pool of `jobs` threads, a progress
//! bar on a terminal, a Hive-partitioned dataset and a campaign summary.
//!
//! Layout of `OUT`:
//!
//! * `TABLE/recording=NAME/part-0.parquet` for every table a run wrote (`estimates`,
//!   `summary`, `events`, ...): DuckDB (`hive_partitioning=true`), Spark and polars read each
//!   as one table with a `recording` column.
//! * `runs/NAME/`: the run's working folder (its report, when the runner writes one).
//! * `campaign_summary.parquet`, `status.parquet`, `summary.md`, `error_distribution.{png,svg}`.
//!
//! [`run_batch`] identifies each recording with [`crate::run::identify_recording`] into a
//! folder (Parquet tables and report); [`run_batch_with`] takes any single-recording
//! runner instead. A recording that fails (error or panic) gets a status row and does not
//! stop the others. See docs/design.md section 7.

pub mod campaign;
pub mod inputs;
pub mod shard;

pub use campaign::CampaignRow;
pub use inputs::{expand_inputs, partition_value, recording_names, wildcard_match};
pub use shard::{Shard, ShardManifest};

use crate::run::{RunError, RunOptions, Sinks, identify_recording};
use grapple_physics::identify::SummaryRow;
use rayon::prelude::*;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What the runner returns for one recording.
#[derive(Debug, Clone, Default)]
pub struct BatchItem {
    /// The run's Table 6 rows.
    pub summary: Vec<SummaryRow>,
    /// Windows processed.
    pub windows: u64,
    /// What data was lost (damaged chunks skipped, truncation), `None` for a complete read.
    pub data_lost: Option<String>,
}

/// Why a runner failed on one recording (its text goes into the status table).
pub type RunnerError = Box<dyn std::error::Error + Send + Sync>;

/// The single-recording runner: `(recording, output folder, threads) -> summary`, with the
/// threads [`threads_per_recording`] gives it ([`RunOptions::threads`]).
pub type Runner<'a> = &'a (dyn Fn(&Path, &Path, usize) -> Result<BatchItem, RunnerError> + Sync);

/// Threads for the recording a batch starts `k`-th (from 0) of `n`, on `jobs` workers
/// (docs/design.md section 7): 1 while at least `jobs` recordings are left to start, so
/// that every core identifies a recording of its own with nothing to hand between
/// threads; 3 ([`RunOptions::threads`]: reading and aligning on a second thread, the bias
/// compensation's copies on a third) for the last `jobs - 1`, which start when the
/// campaign is draining and their workers' cores would otherwise go idle one by one (a
/// batch of fewer recordings than workers runs them all so). The results are the same
/// bit for bit either way.
pub fn threads_per_recording(k: usize, n: usize, jobs: usize) -> usize {
    if n.saturating_sub(k) < jobs { 3 } else { 1 }
}

/// Batch settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOptions {
    /// Worker threads; 0 means all cores.
    pub jobs: usize,
    /// Show a progress bar when stderr is a terminal.
    pub progress: bool,
    /// Write the error distribution plot.
    pub plots: bool,
    /// How [`run_batch`] identifies each recording (its sinks and progress bar are set
    /// per recording, its threads by [`threads_per_recording`]).
    pub identify: RunOptions,
    /// Run only this share of the inputs and write its manifest instead of the campaign
    /// tables ([`shard`]; [`merge_shards`] writes those).
    pub shard: Option<Shard>,
}

impl Default for BatchOptions {
    /// All cores, progress bar, plots; each recording with the `grapple` preset, on the
    /// threads [`threads_per_recording`] gives it.
    fn default() -> Self {
        Self {
            jobs: 0,
            progress: true,
            plots: true,
            identify: RunOptions::default(),
            shard: None,
        }
    }
}

/// Identifies the recording at `path` as `template` says, with its Parquet tables and
/// report written into `work` and no progress bar.
pub fn identify_into(
    path: &Path,
    work: &Path,
    template: &RunOptions,
) -> Result<BatchItem, RunError> {
    let options = RunOptions {
        sinks: Sinks {
            rerun: None,
            parquet: Some(work.to_path_buf()),
            report: Some(work.to_path_buf()),
        },
        progress: false,
        ..template.clone()
    };
    let outcome = identify_recording(path, &options)?;
    if let Some(at) = outcome.stopped_at {
        eprintln!(
            "warning: {}: reading stopped at byte {at} (file truncated); results cover the data before it",
            path.display()
        );
    }
    for l in &outcome.lost {
        eprintln!("warning: {l}");
    }
    Ok(BatchItem {
        data_lost: data_lost(&outcome),
        summary: outcome.summary,
        windows: outcome.report.windows,
    })
}

/// What a lossy run lost, in a few words (`2 damaged chunks skipped (4310 messages lost);
/// truncated at byte N`), `None` for a complete read.
pub fn data_lost(o: &crate::run::Outcome) -> Option<String> {
    let mut parts = Vec::new();
    if !o.lost.is_empty() {
        let known: u64 = o.lost.iter().filter_map(|l| l.messages).sum();
        let unknown = o.lost.iter().any(|l| l.messages.is_none());
        parts.push(format!(
            "{} damaged chunk(s) skipped ({known}{} messages lost)",
            o.lost.len(),
            if unknown { "+" } else { "" }
        ));
    }
    if let Some(at) = o.stopped_at {
        parts.push(format!("truncated at byte {at}"));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

/// One line of the status table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RecordingStatus {
    /// Recording name (partition value).
    pub recording: String,
    /// Input path.
    pub path: PathBuf,
    /// Whether the run succeeded.
    pub ok: bool,
    /// The error, when it failed.
    pub error: Option<String>,
    /// What data was lost, when the run succeeded on a damaged or truncated recording.
    pub data_lost: Option<String>,
    /// Windows processed (0 on failure).
    pub windows: u64,
    /// Wall time of the run, s.
    pub seconds: f64,
}

/// What a batch produced.
#[derive(Debug, Clone)]
pub struct BatchSummary {
    /// One status per input, in input order.
    pub status: Vec<RecordingStatus>,
    /// The campaign summary.
    pub campaign: Vec<CampaignRow>,
    /// Threads used.
    pub jobs: usize,
    /// Wall time of the whole batch, s.
    pub seconds: f64,
}

/// What can stop a batch as a whole (a failing recording does not).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// No recordings matched the inputs.
    #[error("no recordings found in the inputs")]
    NoInputs,
    /// A file system operation failed.
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// The shard manifests under `OUT/shards/` do not add up to one batch.
    #[error("{0}: {1}")]
    Shards(PathBuf, String),
    /// Listing the inputs, or writing the output, in object storage failed (the line
    /// names the URL).
    #[error("{0}")]
    Store(#[from] grapple_store::StoreError),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(String),
    /// Writing a campaign table failed.
    #[error("export: {0}")]
    Export(String),
    /// Writing the report failed.
    #[error("report: {0}")]
    Report(String),
}

fn io(p: &Path) -> impl FnOnce(std::io::Error) -> BatchError + '_ {
    move |e| BatchError::Io(p.to_path_buf(), e)
}

/// Removes the partitions of `name` a previous batch into `out` may have left.
fn clear_partitions(out: &Path, name: &str) -> std::io::Result<()> {
    let Ok(dirs) = std::fs::read_dir(out) else {
        return Ok(());
    };
    for d in dirs.flatten() {
        let part = d.path().join(format!("recording={name}"));
        if part.is_dir() {
            std::fs::remove_dir_all(&part)?;
        }
    }
    Ok(())
}

/// Moves every `*.parquet` of `work` to `out/STEM/recording=NAME/part-0.parquet` (a rename
/// inside `out`, so each partition file appears complete or not at all).
fn publish(work: &Path, out: &Path, name: &str) -> std::io::Result<()> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(work)?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
        .collect();
    files.sort();
    for f in files {
        let Some(stem) = f.file_stem().map(|s| s.to_string_lossy().into_owned()) else {
            continue;
        };
        let dir = out.join(stem).join(format!("recording={name}"));
        std::fs::create_dir_all(&dir)?;
        std::fs::rename(&f, dir.join("part-0.parquet"))?;
        grapple_sink::parquet::table::sync_dir(&dir)?;
    }
    Ok(())
}

fn run_one(
    path: &Path,
    name: &str,
    out: &Path,
    identify: Runner<'_>,
    threads: usize,
) -> (RecordingStatus, Option<Vec<SummaryRow>>) {
    let start = Instant::now();
    let work = out.join("runs").join(name);
    let result = clear_partitions(out, name)
        .and_then(|()| std::fs::create_dir_all(&work))
        .map_err(|e| format!("{}: {e}", work.display()))
        .and_then(|()| {
            match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                identify(path, &work, threads)
            })) {
                Ok(r) => r.map_err(|e| e.to_string()),
                Err(p) => Err(format!(
                    "panicked: {}",
                    p.downcast_ref::<&str>()
                        .map(|s| s.to_string())
                        .or_else(|| p.downcast_ref::<String>().cloned())
                        .unwrap_or_default()
                )),
            }
        })
        .and_then(|item| {
            publish(&work, out, name)
                .map(|()| item)
                .map_err(|e| format!("publishing tables: {e}"))
        });
    let seconds = start.elapsed().as_secs_f64();
    let recording = name.to_string();
    match result {
        Ok(item) => (
            RecordingStatus {
                recording,
                path: path.to_path_buf(),
                ok: true,
                error: None,
                data_lost: item.data_lost,
                windows: item.windows,
                seconds,
            },
            Some(item.summary),
        ),
        Err(e) => (
            RecordingStatus {
                recording,
                path: path.to_path_buf(),
                ok: false,
                error: Some(e),
                data_lost: None,
                windows: 0,
                seconds,
            },
            None,
        ),
    }
}

fn progress_bar(n: usize, show: bool) -> indicatif::ProgressBar {
    if !(show && std::io::stderr().is_terminal()) {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new(n as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} recordings {msg}",
    ) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb
}

/// Identifies every recording of `inputs` (expanded with [`expand_inputs`]) as
/// `options.identify` says ([`identify_into`]), with `options.jobs` threads, and writes
/// the dataset and the campaign summary into `out`.
pub fn run_batch(
    inputs: &[PathBuf],
    out: &Path,
    options: &BatchOptions,
) -> Result<BatchSummary, BatchError> {
    run_batch_with(
        inputs,
        out,
        options,
        &|path: &Path, work: &Path, threads| {
            let identify = RunOptions {
                threads,
                ..options.identify.clone()
            };
            identify_into(path, work, &identify).map_err(RunnerError::from)
        },
    )
}

/// As [`run_batch`], with `identify` as the single-recording runner.
pub fn run_batch_with(
    inputs: &[PathBuf],
    out: &Path,
    options: &BatchOptions,
    identify: Runner<'_>,
) -> Result<BatchSummary, BatchError> {
    let start = Instant::now();
    let paths = expand_inputs(inputs)?;
    if paths.is_empty() {
        return Err(BatchError::NoInputs);
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let names = recording_names(&paths);
    let listed = paths.len();
    let mine: Vec<(usize, &PathBuf, &String)> = paths
        .iter()
        .zip(&names)
        .enumerate()
        .map(|(i, (p, n))| (i, p, n))
        .filter(|(_, _, n)| options.shard.is_none_or(|s| s.takes(n)))
        .collect();
    let jobs = if options.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        options.jobs
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| BatchError::Pool(e.to_string()))?;
    let pb = progress_bar(mine.len(), options.progress);
    let started = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<(RecordingStatus, Option<Vec<SummaryRow>>)> = pool.install(|| {
        mine.par_iter()
            .map(|(_, p, n)| {
                let k = started.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let threads = threads_per_recording(k, mine.len(), jobs);
                let r = run_one(p, n, out, identify, threads);
                pb.set_message((*n).clone());
                pb.inc(1);
                r
            })
            .collect()
    });
    pb.finish_and_clear();
    if let Some(shard) = options.shard {
        let indices: Vec<usize> = mine.iter().map(|(i, _, _)| *i).collect();
        return write_shard(out, shard, listed, &indices, results, jobs, start);
    }
    let status: Vec<RecordingStatus> = results.iter().map(|(s, _)| s.clone()).collect();
    let rows: Vec<Option<Vec<SummaryRow>>> = results.into_iter().map(|(_, r)| r).collect();
    write_campaign(out, status, rows, jobs, start, options.plots)
}

/// The campaign tables, plot and `summary.md` over every recording's `status` and Table 6
/// `rows` (in listing order), into `out`.
fn write_campaign(
    out: &Path,
    status: Vec<RecordingStatus>,
    rows: Vec<Option<Vec<SummaryRow>>>,
    jobs: usize,
    start: Instant,
    plots: bool,
) -> Result<BatchSummary, BatchError> {
    let per_recording: Vec<(String, Vec<SummaryRow>)> = status
        .iter()
        .zip(rows)
        .filter_map(|(s, rows)| rows.map(|r| (s.recording.clone(), r)))
        .collect();
    let campaign = campaign::campaign_rows(&per_recording);
    campaign::write_tables(out, &campaign, &status)?;
    let seconds = start.elapsed().as_secs_f64();
    if plots && !per_recording.is_empty() {
        let fig = campaign::error_figure(&per_recording);
        grapple_sink::report::write_figure(out, &fig, (2000, 900))
            .map_err(|e| BatchError::Report(e.to_string()))?;
    }
    let md = out.join("summary.md");
    grapple_sink::parquet::write_atomic(
        &md,
        campaign::markdown(&campaign, &status, seconds, jobs).as_bytes(),
    )
    .map_err(io(&md))?;
    Ok(BatchSummary {
        status,
        campaign,
        jobs,
        seconds,
    })
}

/// Writes `shard`'s manifest (after its partitions, which `run_one` has published) and
/// returns its part of the batch; the campaign tables are [`merge_shards`]'.
fn write_shard(
    out: &Path,
    shard: Shard,
    listed: usize,
    indices: &[usize],
    results: Vec<(RecordingStatus, Option<Vec<SummaryRow>>)>,
    jobs: usize,
    start: Instant,
) -> Result<BatchSummary, BatchError> {
    let recordings = indices
        .iter()
        .zip(&results)
        .map(|(index, (status, rows))| shard::ShardRecording {
            index: *index,
            files: shard::partition_files(out, &status.recording),
            status: status.clone(),
            rows: rows
                .as_ref()
                .map(|r| r.iter().map(shard::RowRecord::from).collect()),
        })
        .collect();
    let manifest = ShardManifest {
        shard: shard.index,
        of: shard.count,
        rule: shard::RULE.to_string(),
        inputs: listed,
        recordings,
    };
    let path = out.join(shard.manifest_key());
    std::fs::create_dir_all(shard::shards_dir(out)).map_err(io(out))?;
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| BatchError::Export(e.to_string()))?;
    grapple_sink::parquet::write_atomic(&path, text.as_bytes()).map_err(io(&path))?;
    Ok(BatchSummary {
        status: results.into_iter().map(|(s, _)| s).collect(),
        campaign: Vec::new(),
        jobs,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// `grapple batch merge OUT`: reads every shard manifest under `out/shards/`, checks that
/// they are one batch (the same `N` and listing, every shard there once, every recording
/// in one shard, every partition file there at its size: `exists` gives a key's size),
/// and writes the campaign tables, plot and `summary.md` over all of them, as a
/// single-process [`run_batch`] of the same inputs would.
pub fn merge_shards(
    out: &Path,
    exists: &dyn Fn(&str) -> Option<u64>,
    plots: bool,
) -> Result<BatchSummary, BatchError> {
    let start = Instant::now();
    let dir = shard::shards_dir(out);
    let mut manifests = Vec::new();
    let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(d) => d.flatten().map(|e| e.path()).collect(),
        Err(e) => return Err(BatchError::Io(dir, e)),
    };
    files.sort();
    for f in files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "json"))
    {
        let text = std::fs::read_to_string(f).map_err(io(f))?;
        let m: ShardManifest = serde_json::from_str(&text)
            .map_err(|e| BatchError::Shards(f.clone(), format!("not a shard manifest: {e}")))?;
        manifests.push(m);
    }
    shard::check_manifests(&manifests, exists)
        .map_err(|why| BatchError::Shards(dir.clone(), why))?;
    let mut recordings: Vec<shard::ShardRecording> =
        manifests.into_iter().flat_map(|m| m.recordings).collect();
    recordings.sort_by_key(|r| r.index);
    let mut status = Vec::new();
    let mut rows = Vec::new();
    for r in recordings {
        let table = match r.rows {
            Some(v) => Some(
                v.iter()
                    .map(shard::RowRecord::to_row)
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|why| {
                        BatchError::Shards(dir.clone(), format!("{}: {why}", r.status.recording))
                    })?,
            ),
            None => None,
        };
        status.push(r.status);
        rows.push(table);
    }
    write_campaign(out, status, rows, 1, start, plots)
}
