//! grapple's file sinks of an identification run: Parquet tables ([`parquet`]) and reports
//! ([`report`]), with what every sink knows of the run ([`RunInfo`], [`RunResults`]) and
//! the verdict dwell rule ([`verdicts`]); the Rerun viewer sink is the `grapple-rerun`
//! crate (`viz/`). Each implements [`grapple_physics::identify::Sink`] for the streamed
//! rows and has a `finish` for the end-of-run summary. Sinks know the row types, not the
//! physics. See docs/design.md section 7.

pub mod parquet;
pub mod report;
pub mod verdicts;

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{Method, OmittedLane, RunReport, SummaryRow};
use grapple_physics::model::RobotModel;
use grapple_physics::telemetry::InertialParameters;
use std::collections::BTreeMap;

/// What every sink knows about the run.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// Recording name (file stem).
    pub recording: String,
    /// Recording path.
    pub path: std::path::PathBuf,
    /// The recording's `grapple.scenario` metadata, empty when absent.
    pub scenario: BTreeMap<String, String>,
    /// The object's true parameters, when the recording carries them.
    pub truth: Option<InertialParameters>,
    /// The analysis model used (for the 3D scene: link geometry).
    pub model: RobotModel,
    /// Identification preset or config name.
    pub config_name: String,
    /// The complete effective configuration as TOML (`grapple identify --config` reads it
    /// back to the same settings).
    pub config_toml: String,
    /// Methods run, in configuration order.
    pub methods: Vec<Method>,
    /// Estimators run, in configuration order.
    pub estimators: Vec<EstimatorKind>,
    /// The lanes of those estimators the run leaves out, and why
    /// (`IdentifyConfig::omitted_lanes`: the momentum method's `ls-physical` without a
    /// stated spacecraft-model uncertainty, docs/design.md section 14).
    pub omitted_lanes: Vec<OmittedLane>,
}

impl RunInfo {
    /// The run of `cfg` (named `config_name`) on the recording at `path` with the analysis
    /// `model`: recording name from the file stem, configuration fields from `cfg`, no
    /// scenario metadata and no truth (set those with struct update when known).
    pub fn new(
        path: &std::path::Path,
        model: RobotModel,
        config_name: &str,
        cfg: &grapple_physics::identify::IdentifyConfig,
    ) -> Self {
        Self {
            recording: path
                .file_stem()
                .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned()),
            path: path.to_path_buf(),
            scenario: BTreeMap::new(),
            truth: None,
            model,
            config_name: config_name.to_string(),
            config_toml: cfg.to_toml(),
            methods: cfg.methods.clone(),
            estimators: cfg.estimators.clone(),
            omitted_lanes: cfg.omitted_lanes(),
        }
    }

    /// The methods' names, e.g. `["contact", "momentum"]`.
    pub fn method_names(&self) -> Vec<&'static str> {
        self.methods.iter().map(|m| m.name()).collect()
    }

    /// The estimators' names, e.g. `["ls", "rls"]`.
    pub fn estimator_names(&self) -> Vec<&'static str> {
        self.estimators.iter().map(|e| e.name()).collect()
    }
}

/// End-of-run results handed to every sink's `finish`.
#[derive(Debug, Clone)]
pub struct RunResults<'a> {
    /// The Table 6 rows.
    pub summary: &'a [SummaryRow],
    /// Windows, rejections, ill-conditioned stretches, final estimates.
    pub report: &'a RunReport,
    /// The aligner's report as text.
    pub align_report: String,
    /// The topic each role was read from (`base` -> `/spacecraft/odom`), as resolved by the
    /// reader; empty when the run had no recording behind it.
    pub topics: BTreeMap<String, String>,
    /// The damaged chunks the reader skipped.
    pub lost: &'a [grapple_io::mcap_read::LostChunk],
    /// Byte offset where reading of a truncated recording stopped.
    pub stopped_at: Option<u64>,
}

/// Where a rejected sample came from in the recording: topic and ROS 2 message field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SampleSource {
    /// Topic, e.g. `/spacecraft/odom`; the channel's role name when the topic is unknown.
    pub topic: String,
    /// Message field, e.g. `twist.twist.angular`; empty for an unknown channel.
    pub field: String,
}

/// The rejected samples of one topic field, summarised.
#[derive(Debug, Clone, PartialEq)]
pub struct RejectionGroup {
    /// Topic and field.
    pub source: SampleSource,
    /// Samples replaced.
    pub count: usize,
    /// First and last rejection, s on the aligned timeline.
    pub first: f64,
    /// Last rejection, s.
    pub last: f64,
    /// Largest score, scaled MADs.
    pub worst: f64,
}

impl RunResults<'_> {
    /// The rejected samples grouped by topic and field, in topic order.
    pub fn rejection_groups(&self) -> Vec<RejectionGroup> {
        let mut groups: BTreeMap<(String, String), RejectionGroup> = BTreeMap::new();
        for r in &self.report.rejected {
            let source = self.source_of(r.channel);
            let key = (source.topic.clone(), source.field.clone());
            let g = groups.entry(key).or_insert(RejectionGroup {
                source,
                count: 0,
                first: f64::INFINITY,
                last: f64::NEG_INFINITY,
                worst: 0.0,
            });
            g.count += 1;
            g.first = g.first.min(r.t);
            g.last = g.last.max(r.t);
            g.worst = g.worst.max(r.score);
        }
        groups.into_values().collect()
    }

    /// The topic and message field of a conditioning channel (`base.angular_velocity`).
    pub fn source_of(&self, channel: &str) -> SampleSource {
        match grapple_io::topics::ros_field(channel) {
            Some((role, field)) => SampleSource {
                topic: self
                    .topics
                    .get(role.name())
                    .cloned()
                    .unwrap_or_else(|| role.name().to_string()),
                field: field.to_string(),
            },
            None => SampleSource {
                topic: channel.to_string(),
                field: String::new(),
            },
        }
    }
}
