//! `grapple batch`: many recordings through `identify`, in parallel.

use super::{BatchArgs, IdentifyArgs, identify};
use grapple::batch::{BatchItem, BatchOptions, run_batch};
use std::io::IsTerminal;

pub fn run(a: BatchArgs) -> anyhow::Result<()> {
    let preset = a.preset.clone();
    let runner =
        move |path: &std::path::Path, work: &std::path::Path| -> Result<BatchItem, String> {
            let args = IdentifyArgs {
                file: path.to_path_buf(),
                preset: preset.clone(),
                config: None,
                model: None,
                mapping: None,
                lenient: false,
                json: false,
                rerun: None,
                parquet: Some(work.to_path_buf()),
                report: Some(work.to_path_buf()),
                last: None,
                from: None,
                to: None,
                quiet: true,
            };
            let outcome = identify::run(args).map_err(|e| format!("{e:#}"))?;
            Ok(BatchItem {
                summary: outcome.summary,
                windows: outcome.report.windows,
            })
        };
    let options = BatchOptions {
        jobs: a.jobs,
        progress: !a.quiet && std::io::stderr().is_terminal(),
        plots: true,
    };
    let summary = run_batch(&a.inputs, &a.out, &options, &runner)?;
    let failed = summary.status.iter().filter(|s| !s.ok).count();
    println!(
        "batch: {} recordings ({} failed) with {} jobs in {:.1} s; summary in {}",
        summary.status.len(),
        failed,
        summary.jobs,
        summary.seconds,
        a.out.join("summary.md").display()
    );
    Ok(())
}
