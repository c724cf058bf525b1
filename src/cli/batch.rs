//! `grapple batch`: many recordings through the library's identification, in parallel.

use super::{BatchArgs, Exit};
use grapple::batch::{BatchOptions, run_batch};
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
    let summary = run_batch(&a.inputs, &a.out, &options)?;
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
    Ok(if lossy > 0 {
        Exit::Lossy
    } else {
        Exit::Complete
    })
}
