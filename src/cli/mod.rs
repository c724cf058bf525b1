//! Argument definitions and dispatch.

mod batch;
mod identify;
mod inspect;
mod simulate;
mod values;

use clap::{Args, Parser, Subcommand};
use grapple::identify::Preset;
use grapple::run::ScenarioSource;
use grapple::sim::noise::{NoiseChannel, NoiseLevel};
use grapple::sink::rerun::RerunTarget;
use std::path::PathBuf;

/// Inertial parameter identification of a grasped object from space-robot capture recordings.
#[derive(Debug, Parser)]
#[command(name = "grapple", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a capture scenario and write it as an MCAP recording.
    Simulate(SimulateArgs),
    /// List a recording's channels, rates, gaps, attachments, metadata and roles.
    Inspect(InspectArgs),
    /// Identify the object's inertial parameters from a recording, both methods side by side.
    Identify(IdentifyArgs),
    /// Run the whole job on the committed sample recording into one output folder.
    Demo(DemoArgs),
    /// Identify many recordings in parallel into a partitioned dataset and a campaign summary.
    Batch(BatchArgs),
}

/// `grapple batch`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    command: Option<BatchCommand>,
    /// Recordings: directories (every `*.mcap` inside) or file patterns with `*` and `?`;
    /// or URLs of objects, prefixes or patterns in object storage.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output folder (or object-storage URL).
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Run only shard I of N (0 <= I < N): the recordings whose name hashes to I
    /// (FNV-1a mod N); writes its partitions and OUT/shards/shard-I-of-N.json, and
    /// `grapple batch merge OUT` the campaign tables. For Kubernetes Indexed Jobs
    /// (`$JOB_COMPLETION_INDEX/N`) and Slurm arrays (`$SLURM_ARRAY_TASK_ID/N`).
    #[arg(long, value_name = "I/N")]
    shard: Option<grapple::batch::Shard>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    jobs: usize,
    /// Named configuration.
    #[arg(long, value_parser = values::preset(), default_value = "grapple")]
    preset: Preset,
    /// Configuration file (TOML, `schemas/identify.schema.json`) for every recording;
    /// overrides the preset. Read and checked once, before any recording is opened.
    #[arg(long)]
    config: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `grapple batch merge`.
#[derive(Debug, Subcommand)]
enum BatchCommand {
    /// Check the shard manifests under OUT/shards/ and write the campaign summary, status
    /// table and plots over all of them.
    Merge {
        /// The shards' output folder (or object-storage URL).
        out: PathBuf,
    },
}

/// `grapple simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario: `paper-3dof`, `paper-7dof` or a scenario TOML file.
    #[arg(long, default_value = "paper-3dof", value_parser = ScenarioSource::parse)]
    scenario: ScenarioSource,
    /// Noise (overrides the scenario's).
    #[arg(long, value_parser = values::noise(), ignore_case = true)]
    noise: Option<NoiseLevel>,
    /// Put the noise on these channels only, comma-separated (overrides the scenario's
    /// `noise_channels`); the others read the truth. For finding which channel an effect
    /// comes from (docs/design.md sections 14 and 16).
    #[arg(long, value_delimiter = ',', value_parser = values::noise_channel())]
    noise_channels: Option<Vec<NoiseChannel>>,
    /// Random seed (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Seeds of a Monte-Carlo campaign, `A..B` (inclusive); writes one file per seed,
    /// `-o` is then a directory.
    #[arg(long, conflicts_with = "seed", value_parser = simulate::seed_range)]
    seeds: Option<std::ops::RangeInclusive<u64>>,
    /// Duration, s (overrides the scenario's).
    #[arg(long)]
    duration: Option<f64>,
    /// The URDF link that is the grasped object (overrides the scenario's `object_link`).
    #[arg(long, value_name = "NAME")]
    object_link: Option<String>,
    /// Output file (`.mcap`), or directory with `--seeds`.
    #[arg(short, long)]
    output: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// `grapple inspect`.
#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The recording.
    file: PathBuf,
    /// Print JSON for scripts.
    #[arg(long)]
    json: bool,
    /// Topic mapping file (TOML).
    #[arg(long)]
    mapping: Option<PathBuf>,
    /// Print a mapping file (TOML) for the recording instead: roles, frames, joint order.
    #[arg(long)]
    suggest_mapping: bool,
}

/// `grapple identify`.
#[derive(Debug, Args, Clone)]
pub struct IdentifyArgs {
    /// The recording.
    pub file: PathBuf,
    /// Named configuration.
    #[arg(long, value_parser = values::preset(), default_value = "grapple")]
    pub preset: Preset,
    /// Configuration file (TOML, `schemas/identify.schema.json`); overrides the preset.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Analysis model file (TOML or URDF) instead of the recording's attachment.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The URDF link of `--model` that is the grasped object (default: README's rule).
    #[arg(long, value_name = "NAME", requires = "model")]
    pub object_link: Option<String>,
    /// Topic mapping file (TOML).
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    /// Stop at the first chunk that fails its CRC or decompression (exit 1) instead of
    /// skipping it (the default: reported, exit 3).
    #[arg(long)]
    pub strict: bool,
    /// Accepted for old scripts and ignored: skipping damaged chunks is the default now.
    #[arg(long, hide = true, conflicts_with = "strict")]
    pub lenient: bool,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Rerun sink: `spawn`, `connect`, `connect=URL`, `save=FILE.rrd`.
    #[arg(long, value_parser = RerunTarget::parse)]
    pub rerun: Option<RerunTarget>,
    /// Write Parquet tables into this directory.
    #[arg(long)]
    pub parquet: Option<PathBuf>,
    /// Write a report (summary.md, plots) into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Summary span: mean over the last this many seconds.
    #[arg(long)]
    pub last: Option<f64>,
    /// Identify from this time on, s after the recording's first aligned sample (e.g. the
    /// moment of capture); earlier samples are read but not used.
    #[arg(long, allow_negative_numbers = true)]
    pub from: Option<f64>,
    /// Identify up to this time, s after the first aligned sample.
    #[arg(long, allow_negative_numbers = true)]
    pub to: Option<f64>,
    /// Threads: 1 reads, aligns and identifies on one; 2 reads and aligns on a second; 3
    /// also runs the bias compensation's copies on a third (the same results, bit for
    /// bit).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: u16,
    /// Replay at FACTOR times recording speed (1: as recorded, 10: ten times as fast, like
    /// `ros2 bag play --rate`): a sample at recording time t is identified, and streamed to
    /// `--rerun`, no earlier than (t - t_first) / FACTOR after the first. For watching a
    /// run arrive in a viewer as it would live; the results are the same. FACTOR: a finite
    /// number above 0.
    #[arg(long, value_name = "FACTOR", allow_negative_numbers = true)]
    pub pace: Option<grapple::run::Pace>,
}

/// `grapple demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Recording to analyse.
    #[arg(long, default_value = "recordings/paper-3dof.mcap")]
    file: PathBuf,
    /// Output folder.
    #[arg(short, long, default_value = "out/demo")]
    output: PathBuf,
}

/// How a command that did its job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Everything was read (exit status 0).
    Complete,
    /// Done, but data was lost: a damaged chunk skipped or a truncated file (exit status
    /// [`EXIT_LOSSY`]).
    Lossy,
    /// Done, but some of the work failed (exit status 1): a `batch` recording that could
    /// not be identified, the others finished.
    Failed,
}

/// Exit status of a run that finished on a damaged or truncated recording (1: failed,
/// 2: bad command line).
pub const EXIT_LOSSY: i32 = 3;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<Exit> {
    let done = |r: anyhow::Result<()>| r.map(|()| Exit::Complete);
    match cli.command {
        Command::Simulate(a) => done(simulate::run(a)),
        Command::Inspect(a) => done(inspect::run(a)),
        Command::Identify(a) => identify::run(&a),
        Command::Batch(a) => batch::run(a),
        Command::Demo(a) => demo(&a),
    }
}

/// `grapple demo`: the whole job on one recording into one folder.
fn demo(a: &DemoArgs) -> anyhow::Result<Exit> {
    std::fs::create_dir_all(&a.output)?;
    let rrd = a.output.join("identify.rrd");
    let options = grapple::run::RunOptions {
        sinks: grapple::run::Sinks {
            rerun: Some(RerunTarget::Save(rrd.clone())),
            parquet: Some(a.output.join("tables")),
            report: Some(a.output.join("report")),
        },
        progress: true,
        ..Default::default()
    };
    let exit = identify::report(&a.file, &options, identify::Format::Table)?;
    println!("demo: wrote {}", a.output.display());
    println!("  Rerun recording: {}", rrd.display());
    println!("  Parquet tables:  {}", a.output.join("tables").display());
    println!(
        "  report:          {}",
        a.output.join("report/summary.md").display()
    );
    println!(
        "open the Rerun recording with the viewer of the same version (pip install rerun-sdk==0.36.3):"
    );
    println!("  rerun {}", rrd.display());
    println!(
        "or stream a run to a new viewer as it goes: grapple identify {} --rerun spawn",
        a.file.display()
    );
    Ok(exit)
}
