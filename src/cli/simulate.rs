//! `grapple simulate`: scenario -> simulator -> MCAP recording.

use super::SimulateArgs;
use anyhow::{Context, bail};
use grapple::io::mcap_write::{RecordingMeta, RecordingWriter};
use grapple::model::{Preset, to_toml_string};
use grapple::sim::noise::NoiseLevel;
use grapple::sim::scenario::{Scenario, analysis_model, resolve_model};
use grapple::sim::sensors;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;

/// Reads the scenario a `--scenario` value names and applies the overrides.
fn scenario(a: &SimulateArgs) -> anyhow::Result<Scenario> {
    let mut s = match Preset::from_name(&a.scenario) {
        Some(p) => Scenario::preset(p),
        None => {
            let text = std::fs::read_to_string(&a.scenario)
                .with_context(|| format!("cannot read scenario file {}", a.scenario))?;
            Scenario::from_toml_str(&text)
                .map_err(|e| anyhow::anyhow!("scenario file {}: {e}", a.scenario))?
        }
    };
    if let Some(n) = &a.noise {
        s.noise = NoiseLevel::from_name(n)
            .with_context(|| format!("unknown noise '{n}': use none, paper, A, B or C"))?;
    }
    if let Some(seed) = a.seed {
        s.seed = seed;
    }
    if let Some(d) = a.duration {
        s.duration = d;
    }
    Ok(s)
}

/// Simulates `s` into `path`; returns the one-line summary.
pub fn simulate_to(s: &Scenario, path: &Path, quiet: bool) -> anyhow::Result<String> {
    let truth =
        resolve_model(&s.model).map_err(|e| anyhow::anyhow!("scenario {}: model: {e}", s.name))?;
    s.validate(truth.dof())
        .map_err(|e| anyhow::anyhow!("scenario {}: {e}", s.name))?;
    let attached = match s.errors_applied() {
        Some(e) => analysis_model(&truth, &e),
        None => truth.clone(),
    };
    let mut scenario_meta = BTreeMap::new();
    scenario_meta.insert("json".to_string(), serde_json::to_string(s)?);
    scenario_meta.insert("true_model_toml".to_string(), to_toml_string(&truth));
    scenario_meta.insert("name".to_string(), s.name.clone());
    scenario_meta.insert("seed".to_string(), s.seed.to_string());
    scenario_meta.insert("noise".to_string(), s.noise.name().to_string());
    scenario_meta.insert("duration".to_string(), s.duration.to_string());
    scenario_meta.insert(
        "model_errors".to_string(),
        s.errors_applied().map_or("none".into(), |e| {
            format!(
                "base_mass {} base_centroid {}",
                e.base_mass, e.base_centroid
            )
        }),
    );
    scenario_meta.insert(
        "generator".to_string(),
        format!("grapple {}", env!("CARGO_PKG_VERSION")),
    );
    let frames = grapple::io::topics::Frames {
        wrist: truth
            .links
            .last()
            .map(|l| l.body.name.clone())
            .unwrap_or_default(),
        ..Default::default()
    };
    let meta = RecordingMeta {
        model_toml: Some(to_toml_string(&attached).into_bytes()),
        scenario: scenario_meta,
        frames,
        attachment_time_ns: s.start_time_ns,
        topics: BTreeMap::new(),
    };
    let mut writer = RecordingWriter::create(path, &meta)?;
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new((s.duration * 10.0) as u64);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} (0.1 s) {eta}")
                .expect("static template"),
        );
        b.set_message(format!("simulating {}", s.name));
        b
    };
    let passes = if s.noise == NoiseLevel::None { 1 } else { 2 };
    let mut pass = 0u64;
    let mut last = f64::INFINITY;
    sensors::run(
        s,
        &truth,
        |sample| writer.write(&sample),
        |t| {
            if t < last {
                pass += 1;
            }
            last = t;
            bar.set_length((s.duration * 10.0) as u64 * passes);
            bar.set_position(((pass - 1) as f64 * s.duration * 10.0 + t * 10.0) as u64);
        },
    )?;
    bar.finish_and_clear();
    let summary = writer.finish()?;
    Ok(format!(
        "wrote {}: {} messages on {} topics, {:.1} s of {} (noise {}, seed {}), {:.1} MB",
        summary.path.display(),
        summary.message_count,
        summary.messages_per_topic.len(),
        s.duration,
        truth.name,
        s.noise.name(),
        s.seed,
        summary.bytes as f64 / 1e6
    ))
}

/// Parses `A..B` (inclusive) into seeds.
fn seed_range(text: &str) -> anyhow::Result<std::ops::RangeInclusive<u64>> {
    let (a, b) = text
        .split_once("..")
        .with_context(|| format!("--seeds '{text}': expected A..B"))?;
    let (a, b): (u64, u64) = (a.trim().parse()?, b.trim().parse()?);
    if b < a {
        bail!("--seeds '{text}': the range is empty");
    }
    Ok(a..=b)
}

pub fn run(a: SimulateArgs) -> anyhow::Result<()> {
    let s = scenario(&a)?;
    match &a.seeds {
        None => println!("{}", simulate_to(&s, &a.output, a.quiet)?),
        Some(range) => {
            std::fs::create_dir_all(&a.output)
                .with_context(|| format!("cannot create {}", a.output.display()))?;
            for seed in seed_range(range)? {
                let mut si = s.clone();
                si.seed = seed;
                let path = a.output.join(format!("{}-seed{seed:03}.mcap", s.name));
                println!("{}", simulate_to(&si, &path, a.quiet)?);
            }
        }
    }
    Ok(())
}
