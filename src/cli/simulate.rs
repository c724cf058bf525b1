//! `grapple simulate`: the scenario the arguments name, simulated into recordings.

use super::SimulateArgs;
use anyhow::Context;
use grapple::run::{Simulated, simulate_recording};
use grapple::sim::scenario::Scenario;

/// Parses `A..B` (inclusive) into seeds (the `--seeds` value).
pub fn seed_range(text: &str) -> anyhow::Result<std::ops::RangeInclusive<u64>> {
    let (a, b) = text
        .split_once("..")
        .with_context(|| format!("'{text}': expected A..B"))?;
    let (a, b): (u64, u64) = (a.trim().parse()?, b.trim().parse()?);
    anyhow::ensure!(a <= b, "'{text}': the range is empty");
    Ok(a..=b)
}

/// The one-line summary of a recording written.
fn summary_line(s: &Scenario, written: &Simulated) -> String {
    let w = &written.recording;
    format!(
        "wrote {}: {} messages on {} topics, {:.1} s of {} (noise {}, seed {}), {:.1} MB",
        w.path.display(),
        w.message_count,
        w.messages_per_topic.len(),
        s.duration,
        written.model,
        s.noise.name(),
        s.seed,
        w.bytes as f64 / 1e6
    )
}

pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let mut s = a.scenario.load()?;
    if let Some(n) = a.noise {
        s.noise = n;
    }
    if let Some(channels) = a.noise_channels {
        s.noise_channels = Some(channels);
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if let Some(d) = a.duration {
        s.duration = d;
    }
    if let Some(o) = a.object_link {
        s.object_link = Some(o);
    }
    match a.seeds {
        None => {
            let w = simulate_recording(&s, &a.output, a.quiet)?;
            for line in &w.warnings {
                eprintln!("warning: {line}");
            }
            println!("{}", summary_line(&s, &w));
        }
        Some(range) => {
            std::fs::create_dir_all(&a.output)
                .with_context(|| format!("cannot create {}", a.output.display()))?;
            let first = *range.start();
            for seed in range {
                let mut si = s.clone();
                si.seed = seed;
                let path = a.output.join(format!("{}-seed{seed:03}.mcap", s.name));
                let w = simulate_recording(&si, &path, a.quiet)?;
                if seed == first {
                    for line in &w.warnings {
                        eprintln!("warning: {line}");
                    }
                }
                println!("{}", summary_line(&si, &w));
            }
        }
    }
    Ok(())
}
