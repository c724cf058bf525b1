//! `grapple batch`: many recordings through the library's identification, in parallel.
//! Exit status: 0 when every recording was read complete, 3 when some lost data, 1 when
//! any failed (the others still finish and are in the summary).

use super::{BatchArgs, Exit};
use grapple::batch::{BatchOptions, run_batch};
use grapple::outputs::Staged;
use grapple::run::{ConfigSource, RunOptions};
use std::io::IsTerminal;

pub fn run(a: BatchArgs) -> anyhow::Result<Exit> {
    let options = BatchOptions {
        jobs: a.jobs,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        plots: true,
        identify: RunOptions {
            config: ConfigSource::Preset(a.preset),
            threads: 1,
            ..RunOptions::default()
        },
    };
    let staged = Staged::for_output(&a.out).map_err(|e| anyhow::Error::msg(e.to_string()))?;
    let out = staged
        .as_ref()
        .map_or(a.out.clone(), |s| s.local().to_path_buf());
    let summary =
        run_batch(&a.inputs, &out, &options).map_err(|e| anyhow::Error::msg(e.to_string()))?;
    if let Some(s) = staged {
        let url = s.url().to_string();
        let (files, bytes) = s.publish().map_err(|e| anyhow::Error::msg(e.to_string()))?;
        eprintln!("note: {url}: uploaded {files} files, {bytes} bytes");
    }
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
        a.out.join("summary.md").display()
    );
    Ok(batch_exit(failed, lossy))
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
