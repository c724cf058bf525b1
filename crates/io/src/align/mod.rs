//! Aligner: puts every sensor role on one timeline (docs/design.md section 17).
//!
//! * Timeline: the base topic's (offset-corrected) stamps by default, or a fixed period
//!   starting at the first base stamp.
//! * Values at a timeline point: vectors by linear interpolation between the two nearest
//!   samples of each role, orientation by slerp; never extrapolated (a point outside a
//!   role's data is skipped and counted).
//! * Gaps: consecutive samples of a role further apart than `max_gap_periods` periods
//!   are not bridged; the stream splits into segments (`AlignedSample::segment`).
//! * Out-of-order samples are re-sorted within `reorder_window_s`; later ones are dropped.
//! * A header stamp that leaves its topic's usual offset to log time by more than
//!   `max_stamp_skew_s` is dropped as an outlier (the file pipeline's check).
//!   Exact duplicates (same role, same time) and samples with NaN/Inf are dropped.
//! * Raw wrist and contact samples with time in `(previous t, t]` travel with each sample
//!   (after a segment break: since the previous timeline point).
//!
//! Every decision is counted in an [`AlignReport`]. Memory is bounded: each role keeps the
//! reorder window plus the samples not yet passed by the timeline.

mod buffer;
mod engine;
mod pipeline;
mod report;
pub mod sources;

pub use engine::Aligner;
pub use pipeline::{AlignedFile, FileAlignOptions, PipelineError, align_file, align_reader};
pub use report::{AlignReport, DroppedGroup, Event, EventKind, RoleCounts, TopicClock};

/// The sample types the aligner hands to identification live in the physics crate.
pub use grapple_physics::telemetry::{AlignedSample, TimedWrench};

/// Aligner settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct AlignConfig {
    /// Fixed timeline period, s (`None`: the base topic's stamps).
    pub period_s: Option<f64>,
    /// A gap longer than this many nominal periods of a role splits the stream (each
    /// role's nominal period: the median spacing of its first 16 samples).
    pub max_gap_periods: f64,
    /// Out-of-order samples are re-sorted within this window, s (it also delays output).
    pub reorder_window_s: f64,
    /// How many instances of each kind of decision the report keeps.
    pub max_events: usize,
    /// Cap on raw wrench samples held per role between two timeline points.
    pub max_raw: usize,
    /// A header stamp further than this from its topic's usual offset to log time is an
    /// outlier and is dropped (file readers only), s. One far-future stamp would otherwise
    /// make every later sample of its topic late.
    pub max_stamp_skew_s: f64,
}

impl Default for AlignConfig {
    /// Base stamps, gaps > 5 periods, 50 ms reorder window, 5 events per kind, stamps
    /// within 1 s of their topic's usual offset to log time.
    fn default() -> Self {
        Self {
            period_s: None,
            max_gap_periods: 5.0,
            reorder_window_s: 0.05,
            max_events: 5,
            max_raw: 100_000,
            max_stamp_skew_s: 1.0,
        }
    }
}
