//! Aligner: puts every sensor role on one timeline (DESIGN.md section 7). (in progress)

use crate::telemetry::{BaseState, Wrench};
use nalgebra::DVector;

/// A raw wrench sample, time in seconds on the aligned timeline (offset-corrected).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedWrench {
    /// Time, s since the timeline origin.
    pub t: f64,
    /// The wrench, sensor frame.
    pub wrench: Wrench,
}

/// One step of the common timeline: every role interpolated to `t`, plus the raw force
/// samples that arrived since the previous step, for the identifiers' integrals.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignedSample {
    /// Time, s since the timeline origin (the first aligned stamp).
    pub t: f64,
    /// Absolute time of `t`, ns since the Unix epoch.
    pub time_ns: u64,
    /// Segment index: increments after each gap the aligner would not bridge.
    pub segment: usize,
    /// Spacecraft state (orientation by slerp, rates linear), as `telemetry::BaseState`.
    pub base: BaseState,
    /// Joint angles, rad, model chain order.
    pub joint_position: DVector<f64>,
    /// Joint rates, rad/s, model chain order.
    pub joint_velocity: DVector<f64>,
    /// Wrist wrench at `t`, link n frame, torque about `p_n`.
    pub wrist: Wrench,
    /// Contact wrench at `t`, object frame.
    pub contact: Wrench,
    /// Raw wrist samples with time in `(previous t, t]`.
    pub raw_wrist: Vec<TimedWrench>,
    /// Raw contact samples with time in `(previous t, t]`.
    pub raw_contact: Vec<TimedWrench>,
}
