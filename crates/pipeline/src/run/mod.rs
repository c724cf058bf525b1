//! One recording through every stage: its facts (model attachment, scenario metadata,
//! truth), the reader and aligner, the identifiers, the summary and the sinks (Rerun,
//! Parquet, report). [`identify_recording`] is what `grapple identify`, `grapple demo`,
//! `grapple batch` and the tests run; [`identify_samples`] is its identification part for
//! samples already in memory. [`simulate_recording`] writes a scenario's recording.
//!
//! Two cores: with [`RunOptions::threads`] 2 (the default) the recording is read, decoded
//! and aligned on a second thread, which hands the aligned samples over in batches through
//! a bounded channel; identification and the sinks run on the calling thread. The samples,
//! their order and so every result are the same as with `threads` 1, which runs both
//! inline.
//!
//! [`RunOptions::pace`] replays a recording at a multiple of its own speed (for a live
//! viewer): the identifying loop waits for each sample's time to be due, and nothing else
//! changes.

mod diagnose;
mod error;
mod facts;
mod pace;
mod progress;
pub mod remote;
mod simulate;

pub use diagnose::{NoWindowReport, RoleStatus};
pub use error::RunError;
pub use facts::{RecordingFacts, recording_facts};
/// The identification part of a run, for samples already in memory (physics crate).
pub use grapple_physics::identify::session::{Identification, Identified, identify_samples};
pub use pace::{Pace, PaceError};
pub use progress::Progress;
pub use simulate::{ScenarioSource, SimulateError, Simulated, simulate_recording};

use grapple_io::align::{AlignReport, AlignedFile, AlignedSample, FileAlignOptions, PipelineError};
use grapple_io::mapping::Mapping;
use grapple_io::mcap_read::{LostChunk, McapReader};
use grapple_physics::identify::condition::Conditioner;
use grapple_physics::identify::{Fanout, IdentifyConfig, Preset, RunReport, Sink, SummaryRow};
use grapple_physics::model::{LoadOptions, RobotModel, load_model_with};
use grapple_physics::telemetry::InertialParameters;
use grapple_rerun::{RerunSink, RerunTarget};
use grapple_sink::parquet::ParquetSink;
use grapple_sink::report::{ReportSeries, write_report};
use grapple_sink::{RunInfo, RunResults};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Aligned samples per batch handed from the reading thread to the identifying one.
pub const BATCH_SAMPLES: usize = 256;

/// Batches the channel between the two threads holds at most (the reader waits beyond).
const CHANNEL_BATCHES: usize = 8;

/// Where the identification settings come from.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigSource {
    /// A named preset.
    Preset(Preset),
    /// A configuration file (TOML, `schemas/identify.schema.json`).
    File(PathBuf),
    /// Settings given directly, with the name the report and the tables show.
    Given {
        /// The settings.
        config: Box<IdentifyConfig>,
        /// Their name.
        name: String,
    },
}

impl Default for ConfigSource {
    /// The `grapple` preset.
    fn default() -> Self {
        ConfigSource::Preset(Preset::Grapple)
    }
}

/// What a run writes besides its summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sinks {
    /// Stream to a Rerun viewer or an `.rrd` file.
    pub rerun: Option<RerunTarget>,
    /// Write the Parquet tables into this directory.
    pub parquet: Option<PathBuf>,
    /// Write the report (`summary.md`, plots) into this directory.
    pub report: Option<PathBuf>,
}

/// How to identify one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// The identification settings.
    pub config: ConfigSource,
    /// Analysis model file (TOML or URDF) instead of the recording's attachment.
    pub model: Option<PathBuf>,
    /// The URDF link of `model` that is the grasped object (`None`: the default rule).
    pub object_link: Option<String>,
    /// Topic mapping file (TOML).
    pub mapping: Option<PathBuf>,
    /// Stop at the first damaged chunk (an error, [`RunError::Interrupted`]) instead of
    /// skipping it and reporting it in [`Outcome::lost`].
    pub strict: bool,
    /// Identify from this time on, s after the first aligned sample (earlier samples are
    /// read but not used).
    pub from: Option<f64>,
    /// Identify up to this time, s after the first aligned sample.
    pub to: Option<f64>,
    /// Summary span: mean over the last this many seconds (instead of the config's).
    pub last: Option<f64>,
    /// Rerun, Parquet, report.
    pub sinks: Sinks,
    /// Show a progress bar on stderr when it is a terminal.
    pub progress: bool,
    /// 1: read, align and identify on the calling thread; 2: read and align on a second
    /// thread; 3 or more: also run the bias compensation's copies on a third (the results
    /// are the same bit for bit; docs/design.md section 7).
    pub threads: usize,
    /// Replay at this multiple of recording speed: a sample at recording time t is not
    /// identified (nor sent to a sink) before wall time (t - t_first) / factor after the
    /// first one (`--pace`, docs/design.md section 7). `None`: as fast as it goes. The
    /// results are the same either way.
    pub pace: Option<Pace>,
}

impl Default for RunOptions {
    /// The `grapple` preset, the recording's model and topics, no sinks, no progress bar,
    /// three threads, no pacing.
    fn default() -> Self {
        Self {
            config: ConfigSource::default(),
            model: None,
            object_link: None,
            mapping: None,
            strict: false,
            from: None,
            to: None,
            last: None,
            sinks: Sinks::default(),
            progress: false,
            threads: 3,
            pace: None,
        }
    }
}

/// What one identification produced: everything `grapple identify` prints and the sinks
/// were given.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The recording.
    pub file: PathBuf,
    /// What the recording says about itself.
    pub facts: RecordingFacts,
    /// The analysis model used.
    pub model: RobotModel,
    /// The effective settings.
    pub config: IdentifyConfig,
    /// Their name: the preset's, or the configuration file's path.
    pub config_name: String,
    /// The paper's Table 6 as rows.
    pub summary: Vec<SummaryRow>,
    /// Windows, rejections, ill-conditioned stretches, final estimates, intervals.
    pub report: RunReport,
    /// What the aligner decided.
    pub align: AlignReport,
    /// The topic each role was read from (`base` -> `/spacecraft/odom`).
    pub topics: BTreeMap<String, String>,
    /// Byte offset where reading of a truncated file stopped; the results cover the data
    /// before it.
    pub stopped_at: Option<u64>,
    /// The damaged chunks skipped (file, byte offset, log-time range, messages lost); the
    /// aligner marked each as a gap.
    pub lost: Vec<LostChunk>,
    /// Sinks that could not do their part (the run went on without them).
    pub warnings: Vec<String>,
    /// A recording in object storage: the bytes fetched, and the object's size.
    pub fetched: Option<Fetched>,
}

/// What reading a recording in object storage cost (docs/design.md section 19).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fetched {
    /// Bytes fetched from the store.
    pub bytes: u64,
    /// The object's size, bytes.
    pub size: u64,
}

impl Outcome {
    /// The end-of-run results as the sinks see them.
    pub fn results(&self) -> RunResults<'_> {
        RunResults {
            summary: &self.summary,
            report: &self.report,
            align_report: self.align.to_text(),
            topics: self.topics.clone(),
            lost: &self.lost,
            stopped_at: self.stopped_at,
        }
    }

    /// True when data was lost: a damaged chunk skipped or the file truncated.
    pub fn is_lossy(&self) -> bool {
        !self.lost.is_empty() || self.stopped_at.is_some()
    }
}

/// Identifies the recording at `source` as `options` say; see [`identify_recording_with`].
pub fn identify_recording(source: &Path, options: &RunOptions) -> Result<Outcome, RunError> {
    identify_recording_with(source, options, &mut grapple_physics::identify::NullSink)
}

/// Identifies the recording at `source` as `options` say, every row also to `extra`.
///
/// Opens the recording once and reads its facts, resolves the model (`options.model`, else
/// the attachment) and the settings, aligns the telemetry, identifies the samples between `options.from`
/// and `options.to`, and writes the sinks. A run that fails part way, or forms no window,
/// is an error that still carries its results ([`RunError::partial`]).
pub fn identify_recording_with(
    source: &Path,
    options: &RunOptions,
    extra: &mut dyn Sink,
) -> Result<Outcome, RunError> {
    if remote::is_remote(source) {
        let recording = remote::open_remote(&source.to_string_lossy(), options.strict)?;
        let first_log_ns = recording.reader.message_span_ns().map(|(start, _)| start);
        let skip = options.from.zip(first_log_ns).map(|(from, start)| SkipArm {
            handle: recording.reader.chunk_skip(),
            before_ns: skip_mark(start, from),
        });
        let fetched = |r: &remote::RemoteRecording| Fetched {
            bytes: r.fetched(),
            size: r.size,
        };
        return match identify_reader(&recording.reader, source, options, extra, skip) {
            Ok(mut o) => {
                o.fetched = Some(fetched(&recording));
                Ok(o)
            }
            Err(mut e) => {
                if let Some(p) = e.partial_mut() {
                    p.fetched = Some(fetched(&recording));
                }
                Err(e)
            }
        };
    }
    // One open: the facts, the first joint state and the aligned stream all read `reader`.
    let reader = facts::open_recording(source, options.strict)?;
    identify_reader(&reader, source, options, extra, None)
}

/// Log time, ns, before which a remote read skips whole chunks for a stretch starting
/// `from` s into a recording whose first message is at `first_log_ns`: [`SKIP_MARGIN_S`]
/// before the earliest the stretch can start (the timeline's origin is at or after the
/// first message).
fn skip_mark(first_log_ns: u64, from: f64) -> u64 {
    let ahead_s = (from - SKIP_MARGIN_S).max(0.0);
    first_log_ns.saturating_add((ahead_s * 1e9) as u64)
}

/// Seconds of data a remote read keeps before `--from` (the aligner's look-back and the
/// spread of log times around header stamps).
const SKIP_MARGIN_S: f64 = 5.0;

/// The chunk skip of a remote read, set once the first sample is read.
#[derive(Debug, Clone)]
struct SkipArm {
    handle: grapple_io::mcap_read::ChunkSkip,
    before_ns: u64,
}

/// [`identify_recording_with`] on the open recording `reader`; `skip`, for a remote
/// read, marks the chunks before the stretch as not to be read.
fn identify_reader(
    reader: &McapReader,
    source: &Path,
    options: &RunOptions,
    extra: &mut dyn Sink,
    skip: Option<SkipArm>,
) -> Result<Outcome, RunError> {
    let file = source.to_path_buf();
    let facts = facts::facts_of(reader)?;
    let (model, model_warnings) = analysis_model(reader, options, &facts)?;
    let (config, config_name) = resolve_config(source, options)?;
    let mut samples = open_aligned(reader, options, &model)?;
    let facts_damaged = facts.damaged.clone();
    let info = RunInfo {
        scenario: facts.scenario.clone(),
        truth: facts.truth,
        ..RunInfo::new(source, model.clone(), &config_name, &config)
    };
    let mut sinks = RunSinks::open(&file, &options.sinks, &info)?;
    let span = Span {
        from: options.from,
        to: options.to,
        skip,
    };
    let mut feed = Feed {
        progress: Progress::new(
            options.progress,
            &info.recording,
            span.origin(),
            span.total(facts.duration_s()),
        ),
        pacer: options.pace.map(pace::Pacer::new),
    };
    let run = Identification::new(model.clone(), config.clone());
    let (identified, end) = identify_stream(
        &mut samples,
        span,
        options.threads,
        run,
        &mut sinks.fanout(extra),
        &mut feed,
        facts.truth.as_ref(),
    );
    feed.progress.finish();
    let mut outcome = Outcome {
        file: file.clone(),
        facts,
        model,
        config,
        config_name,
        summary: identified.summary,
        report: identified.report,
        align: samples.report().clone(),
        topics: role_topics(&samples),
        stopped_at: samples.stopped_at(),
        lost: all_lost(&facts_damaged, samples.lost()),
        warnings: Vec::new(),
        fetched: None,
    };
    let mut warnings = model_warnings;
    sinks.finish(&file, &info, &outcome, &mut warnings)?;
    outcome.warnings = warnings;
    if let Some(error) = end.failure {
        return Err(RunError::Interrupted {
            file,
            time: end.last_t,
            error: Box::new(error),
            partial: Box::new(outcome),
        });
    }
    if outcome.report.windows == 0 {
        let why = diagnose::diagnose(&outcome.align, &outcome.topics, outcome.config.window.dt);
        return Err(RunError::NoWindows {
            file,
            from: options.from,
            to: options.to,
            partial: Box::new(outcome),
            why: Box::new(why),
        });
    }
    Ok(outcome)
}

/// What the identifying loop does besides identifying: the progress bar, moved after each
/// batch, and the pacing (`--pace`), which holds each sample back until it is due.
struct Feed {
    progress: Progress,
    pacer: Option<pace::Pacer>,
}

/// Identifies the samples of `span` as `threads` say ([`stream`]), every row to `sink`,
/// at the pace of `feed`; with two threads or more the spike filter's raw-force half runs
/// on the reading thread, and with three or more the bias compensation's copies run on a
/// third (docs/design.md section 7).
fn identify_stream(
    samples: &mut AlignedFile,
    span: Span,
    threads: usize,
    mut run: Identification,
    sink: &mut dyn Sink,
    feed: &mut Feed,
    truth: Option<&InertialParameters>,
) -> (Identified, ReadEnd) {
    if threads > 2 {
        run.identifier_mut().bias_compensation_on_own_thread();
    }
    let upstream = if threads > 1 {
        run.identifier_mut().take_force_conditioner()
    } else {
        None
    };
    let mut end = stream(samples, span, threads, upstream, |batch| {
        let t = batch.last().map(|s| s.t);
        for s in batch {
            if let Some(p) = feed.pacer.as_mut() {
                p.wait(s.t);
            }
            run.push(s, sink);
        }
        if let Some(t) = t {
            feed.progress.at(t);
        }
    });
    if let Some(c) = end.upstream.take() {
        run.identifier_mut().absorb_force_conditioner(c);
    }
    (run.finish(sink, truth), end)
}

/// The analysis model: the file `options.model` (with the reader's warnings), else the
/// attachment of the recording `reader` has open.
fn analysis_model(
    reader: &McapReader,
    options: &RunOptions,
    facts: &RecordingFacts,
) -> Result<(RobotModel, Vec<String>), RunError> {
    let source = reader.path();
    match &options.model {
        Some(path) => {
            let options = LoadOptions {
                object_link: options.object_link.clone(),
                held_positions: first_joint_positions(reader),
            };
            load_model_with(path, &options)
                .map(|l| (l.model, l.warnings))
                .map_err(|error| RunError::Model {
                    file: source.to_path_buf(),
                    path: path.clone(),
                    error,
                })
        }
        None => facts
            .model
            .clone()
            .map(|m| (m, Vec::new()))
            .ok_or_else(|| RunError::NoModel {
                file: source.to_path_buf(),
            }),
    }
}

/// Joint positions of the recording's first `sensor_msgs/JointState` message, by name
/// (rad or m): where a URDF model's joints off the chain are held. Empty when the
/// recording has none or it cannot be read (the run itself then reports why).
fn first_joint_positions(reader: &McapReader) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let Ok(messages) = reader.messages() else {
        return out;
    };
    for m in messages {
        let Ok(m) = m else { break };
        if grapple_io::topics::JOINT_STATE_SCHEMA != m.channel.schema_name
            && m.channel.schema_name != "sensor_msgs/JointState"
        {
            continue;
        }
        if let Ok(grapple_physics::telemetry::Payload::Joints(j)) =
            grapple_io::ros2::decode(&m.channel.schema_name, &m.data)
        {
            out.extend(j.names.into_iter().zip(j.position.iter().copied()));
        }
        break;
    }
    out
}

/// Reads and checks the configuration file `path` (TOML, `schemas/identify.schema.json`)
/// for the recording `file`; the error names the file and, for a bad value, its key.
pub fn read_config(path: &Path, file: &Path) -> Result<IdentifyConfig, RunError> {
    let text = std::fs::read_to_string(path).map_err(|error| RunError::ConfigRead {
        file: file.to_path_buf(),
        path: path.to_path_buf(),
        error,
    })?;
    IdentifyConfig::from_toml_str(&text).map_err(|reason| RunError::Config {
        file: file.to_path_buf(),
        what: format!("config {}", path.display()),
        reason,
    })
}

/// The settings `options` ask for, with their name, and the span checked.
pub fn resolve_config(
    source: &Path,
    options: &RunOptions,
) -> Result<(IdentifyConfig, String), RunError> {
    let file = || source.to_path_buf();
    let (mut config, name) = match &options.config {
        ConfigSource::File(path) => (read_config(path, source)?, path.display().to_string()),
        ConfigSource::Preset(p) => (IdentifyConfig::preset(*p), p.name().to_string()),
        ConfigSource::Given { config, name } => (config.as_ref().clone(), name.clone()),
    };
    for (option, v) in [("--from", options.from), ("--to", options.to)] {
        if let Some(value) = v
            && !value.is_finite()
        {
            return Err(RunError::Time {
                file: file(),
                option,
                value,
            });
        }
    }
    if let (Some(from), Some(to)) = (options.from, options.to)
        && from >= to
    {
        return Err(RunError::EmptySpan {
            file: file(),
            from,
            to,
        });
    }
    if let Some(last) = options.last {
        config.summary_span = last;
        config.validate().map_err(|reason| RunError::Config {
            file: file(),
            what: format!("--last {last}"),
            reason,
        })?;
    }
    Ok((config, name))
}

/// The aligned samples of the recording `reader` has open, with the model's joint order.
fn open_aligned(
    reader: &McapReader,
    options: &RunOptions,
    model: &RobotModel,
) -> Result<AlignedFile, RunError> {
    let source = reader.path();
    let mapping = match &options.mapping {
        Some(path) => Some(Mapping::from_file(path).map_err(|error| RunError::Mapping {
            file: source.to_path_buf(),
            path: path.clone(),
            error: Box::new(error),
        })?),
        None => None,
    };
    let align = FileAlignOptions {
        mapping,
        joint_names: model.joint_names(),
        fixed_frames: model_frames(model),
        ..Default::default()
    };
    grapple_io::align::align_reader(reader, align).map_err(|error| RunError::Align {
        file: source.to_path_buf(),
        error: Box::new(error),
    })
}

/// The model's named frames (URDF fixed-joint links, sensor mounts) as fixed transforms
/// `body <- frame`, so a wrench reported in one needs no `/tf_static` (docs/design.md
/// section 18). Translation in m, in the body's frame (origin at its joint).
fn model_frames(model: &RobotModel) -> Vec<grapple_io::decode::Transform> {
    use grapple_physics::model::FrameBody;
    model
        .frames
        .iter()
        .map(|f| grapple_io::decode::Transform {
            stamp_ns: None,
            parent: match f.body {
                FrameBody::Chain(i) => model.body(i).name.clone(),
                FrameBody::Object => model.object.name.clone(),
            },
            child: f.name.clone(),
            translation: f.placement.translation,
            rotation: nalgebra::UnitQuaternion::from_rotation_matrix(&f.placement.rotation),
        })
        .collect()
}

/// The topic of each role, as the reader resolved them.
/// The damaged records outside chunks found at open, then the chunks the reader skipped
/// (a record both found is listed once, as the reader's).
fn all_lost(damaged: &[LostChunk], read: &[LostChunk]) -> Vec<LostChunk> {
    damaged
        .iter()
        .filter(|d| !read.iter().any(|l| l.offset == d.offset))
        .chain(read)
        .cloned()
        .collect()
}

fn role_topics(samples: &AlignedFile) -> BTreeMap<String, String> {
    samples
        .roles()
        .map(|rm| {
            rm.roles
                .iter()
                .map(|(role, rt)| (role.name().to_string(), rt.topic.clone()))
                .collect()
        })
        .unwrap_or_default()
}

/// The sinks of one run.
struct RunSinks {
    series: Option<ReportSeries>,
    parquet: Option<ParquetSink>,
    rerun: Option<RerunSink>,
    report_dir: Option<PathBuf>,
    warnings: Vec<String>,
}

impl RunSinks {
    /// Opens the sinks `sinks` asks for. A Rerun sink that cannot open is a warning.
    fn open(file: &Path, sinks: &Sinks, info: &RunInfo) -> Result<Self, RunError> {
        let parquet = match &sinks.parquet {
            Some(dir) => {
                Some(
                    ParquetSink::create(dir, info).map_err(|error| RunError::Parquet {
                        file: file.to_path_buf(),
                        error,
                    })?,
                )
            }
            None => None,
        };
        let mut warnings = Vec::new();
        let rerun = match &sinks.rerun {
            Some(target) => match RerunSink::new(target.clone(), info) {
                Ok(s) => Some(s),
                Err(e) => {
                    warnings.push(format!(
                        "Rerun sink unavailable ({e}); identification goes on without it"
                    ));
                    None
                }
            },
            None => None,
        };
        Ok(Self {
            series: sinks.report.as_ref().map(|_| ReportSeries::default()),
            parquet,
            rerun,
            report_dir: sinks.report.clone(),
            warnings,
        })
    }

    /// The streaming sinks and `extra`, as one.
    fn fanout<'a>(&'a mut self, extra: &'a mut dyn Sink) -> Fanout<'a> {
        let mut list: Vec<&mut dyn Sink> = Vec::new();
        if let Some(s) = self.series.as_mut() {
            list.push(s);
        }
        if let Some(p) = self.parquet.as_mut() {
            list.push(p);
        }
        if let Some(r) = self.rerun.as_mut() {
            list.push(r);
        }
        list.push(extra);
        Fanout(list)
    }

    /// Writes the end-of-run parts; adds to `warnings` those of sinks that could not do
    /// their part.
    fn finish(
        self,
        file: &Path,
        info: &RunInfo,
        outcome: &Outcome,
        warnings: &mut Vec<String>,
    ) -> Result<(), RunError> {
        warnings.extend(self.warnings);
        let results = outcome.results();
        if let Some(p) = self.parquet {
            p.finish(&results).map_err(|error| RunError::Parquet {
                file: file.to_path_buf(),
                error,
            })?;
        }
        if let Some(Err(e)) = self.rerun.map(|r| r.finish(&results)) {
            warnings.push(format!("Rerun sink: {e}"));
        }
        if let (Some(dir), Some(series)) = (&self.report_dir, &self.series) {
            write_report(dir, info, &results, series).map_err(|error| RunError::Report {
                file: file.to_path_buf(),
                error,
            })?;
        }
        Ok(())
    }
}

/// The stretch of the aligned timeline identified.
#[derive(Debug, Clone)]
struct Span {
    from: Option<f64>,
    to: Option<f64>,
    /// A remote read's chunk skip, armed at the first sample.
    skip: Option<SkipArm>,
}

impl Span {
    /// Whether a sample at `t` is before the span.
    fn before(&self, t: f64) -> bool {
        self.from.is_some_and(|f| t < f)
    }

    /// Whether a sample at `t` is past the span (reading stops there).
    fn past(&self, t: f64) -> bool {
        self.to.is_some_and(|to| t > to)
    }

    /// Where the span starts on the aligned timeline, s.
    fn origin(&self) -> f64 {
        self.from.unwrap_or(0.0).max(0.0)
    }

    /// The span's length, s, for a recording `duration` seconds long (when known).
    fn total(&self, duration: Option<f64>) -> Option<f64> {
        let end = match (self.to, duration) {
            (Some(to), Some(d)) => to.min(d),
            (Some(to), None) => to,
            (None, d) => d?,
        };
        Some((end - self.origin()).max(0.0))
    }
}

/// How reading ended.
struct ReadEnd {
    /// The error that stopped it, if any (every sample before it was delivered).
    failure: Option<PipelineError>,
    /// Aligned time of the last sample of the span read, s.
    last_t: Option<f64>,
    /// The raw-force spike filter that ran on the reading thread, flushed.
    upstream: Option<Conditioner>,
}

/// Reads the aligned samples of `span` from `samples` and hands them to `deliver` in
/// batches of [`BATCH_SAMPLES`] until it returns false; stops at the first sample past
/// the span or the first error.
fn read_batches(
    samples: &mut AlignedFile,
    span: Span,
    mut deliver: impl FnMut(Vec<AlignedSample>) -> bool,
) -> (Option<PipelineError>, Option<f64>) {
    let mut batch = Vec::with_capacity(BATCH_SAMPLES);
    let (mut failure, mut last_t) = (None, None);
    let mut skip = span.skip.clone();
    for s in samples.by_ref() {
        if let Some(arm) = skip.take() {
            arm.handle.skip_before(arm.before_ns);
        }
        match s {
            Ok(s) if span.before(s.t) => {}
            Ok(s) if span.past(s.t) => break,
            Ok(s) => {
                last_t = Some(s.t);
                batch.push(s);
                if batch.len() == BATCH_SAMPLES {
                    let full = std::mem::replace(&mut batch, Vec::with_capacity(BATCH_SAMPLES));
                    if !deliver(full) {
                        return (None, last_t);
                    }
                }
            }
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    if !batch.is_empty() {
        deliver(batch);
    }
    (failure, last_t)
}

/// Hands the aligned samples of `span` to `consume` in batches, in order: read on this
/// thread (`threads` 1) or on a second one, through a bounded channel. On the second
/// thread the samples pass through `upstream` (the raw-force half of the spike filter)
/// first; it is flushed at the end and handed back.
fn stream(
    samples: &mut AlignedFile,
    span: Span,
    threads: usize,
    upstream: Option<Conditioner>,
    mut consume: impl FnMut(Vec<AlignedSample>),
) -> ReadEnd {
    if threads <= 1 {
        let (failure, last_t) = read_batches(samples, span, |b| {
            consume(b);
            true
        });
        return ReadEnd {
            failure,
            last_t,
            upstream,
        };
    }
    std::thread::scope(|scope| {
        let (tx, rx) = std::sync::mpsc::sync_channel(CHANNEL_BATCHES);
        let reader = std::thread::Builder::new()
            .name("grapple-read".into())
            .spawn_scoped(scope, move || {
                let mut upstream = upstream;
                let (failure, last_t) = read_batches(samples, span, |b| {
                    let b = match upstream.as_mut() {
                        Some(c) => b.into_iter().flat_map(|s| c.push(s)).collect(),
                        None => b,
                    };
                    b.is_empty() || tx.send(b).is_ok()
                });
                if let Some(c) = upstream.as_mut() {
                    let rest = c.finish();
                    if !rest.is_empty() {
                        let _ = tx.send(rest);
                    }
                }
                ReadEnd {
                    failure,
                    last_t,
                    upstream,
                }
            })
            .expect("spawn the reading thread");
        for batch in rx {
            consume(batch);
        }
        match reader.join() {
            Ok(end) => end,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
