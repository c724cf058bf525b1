//! Sinks of an identification run: the Rerun viewer ([`rerun`]), Parquet tables
//! ([`parquet`]) and reports ([`report`]). Each implements [`crate::identify::Sink`] for the
//! streamed rows and has a `finish` for the end-of-run summary. Sinks know the row types,
//! not the physics.

pub mod parquet;
pub mod report;
pub mod rerun;

use crate::identify::{RunReport, SummaryRow};
use crate::model::RobotModel;
use crate::telemetry::InertialParameters;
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
    /// Method names run, e.g. `["contact", "momentum"]`.
    pub methods: Vec<String>,
    /// Estimator names run, e.g. `["ls", "rls", "rls-apsa", "tls"]`.
    pub estimators: Vec<String>,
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
}
