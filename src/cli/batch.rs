//! `grapple batch`: many recordings through the library's identification, in parallel.
//! Exit status: 0 when every recording was read complete, 3 when some lost data, 1 when
//! any failed (the others still finish and are in the summary).

use super::{BatchArgs, BatchCommand, Exit};
use grapple::batch::{BatchOptions, BatchSummary, merge_shards, run_batch};
use grapple::outputs::Staged;
use grapple::run::{ConfigSource, RunOptions, read_config};
use std::io::IsTerminal;
use std::path::Path;

pub fn run(a: BatchArgs) -> anyhow::Result<Exit> {
    if let Some(BatchCommand::Merge { out }) = &a.command {
        return merge(out);
    }
    let out = a.out.clone().unwrap_or_default();
    let options = BatchOptions {
        jobs: a.jobs,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        plots: true,
        identify: RunOptions {
            config: config_source(&a)?,
            ..RunOptions::default()
        },
        shard: a.shard,
    };
    let staged = Staged::for_output(&out).map_err(line)?;
    let local = staged
        .as_ref()
        .map_or(out.clone(), |s| s.local().to_path_buf());
    let summary = run_batch(&a.inputs, &local, &options).map_err(line)?;
    if let Some(s) = staged {
        let url = s.url().to_string();
        let (files, bytes) = match a.shard {
            Some(shard) => s.upload_last(&[&shard.manifest_key()]),
            None => s.publish(),
        }
        .map_err(line)?;
        eprintln!("note: {url}: uploaded {files} files, {bytes} bytes");
    }
    let written = match a.shard {
        Some(shard) => out.join(shard.manifest_key()),
        None => out.join("summary.md"),
    };
    Ok(print_summary(&summary, &written.display().to_string()))
}

/// The settings every recording runs with: the preset, or the `--config` file read and
/// checked once here, so that a bad file is one error line before any recording is
/// opened (not one failure per recording), and every recording sees the same settings
/// even if the file changes during the campaign.
fn config_source(a: &BatchArgs) -> anyhow::Result<ConfigSource> {
    let Some(path) = &a.config else {
        return Ok(ConfigSource::Preset(a.preset));
    };
    // No recording yet: the error names the configuration file alone.
    let config = read_config(path, path).map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(ConfigSource::Given {
        config: Box::new(config),
        name: path.display().to_string(),
    })
}

/// `grapple batch merge OUT`, local or in object storage.
fn merge(out: &Path) -> anyhow::Result<Exit> {
    let staged = Staged::for_output(out).map_err(line)?;
    let summary = match &staged {
        None => {
            let exists = |key: &str| std::fs::metadata(out.join(key)).ok().map(|m| m.len());
            merge_shards(out, &exists, true).map_err(line)?
        }
        Some(s) => {
            let sizes = s.fetch_shards().map_err(line)?;
            let exists = |key: &str| sizes.get(key).copied();
            merge_shards(s.local(), &exists, true).map_err(line)?
        }
    };
    if let Some(s) = staged {
        let url = s.url().to_string();
        let (files, bytes) = s.publish_merged().map_err(line)?;
        eprintln!("note: {url}: uploaded {files} files, {bytes} bytes");
    }
    Ok(print_summary(
        &summary,
        &out.join("summary.md").display().to_string(),
    ))
}

/// A library error as the one line the CLI prints.
fn line(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::msg(e.to_string())
}

/// Prints the batch's one-line summary; its exit.
fn print_summary(summary: &BatchSummary, written: &str) -> Exit {
    let failed = summary.status.iter().filter(|s| !s.ok).count();
    let lossy = summary
        .status
        .iter()
        .filter(|s| s.ok && s.data_lost.is_some())
        .count();
    println!(
        "batch: {} recordings ({} failed, {} lossy) with {} jobs in {:.1} s; summary in {}",
        summary.status.len(),
        failed,
        lossy,
        summary.jobs,
        summary.seconds,
        written
    );
    batch_exit(failed, lossy)
}

/// The exit of a batch: failed (1) when any recording failed, else lossy (3) when any lost
/// data, else complete (0).
fn batch_exit(failed: usize, lossy: usize) -> Exit {
    match (failed, lossy) {
        (0, 0) => Exit::Complete,
        (0, _) => Exit::Lossy,
        _ => Exit::Failed,
    }
}
