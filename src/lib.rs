//! grapple: identification of a grasped object's inertial parameters from space-robot
//! capture recordings, after Zhang et al., Acta Astronautica 2017 (see docs/design.md).
//!
//! This package is the `grapple` binary; this library is one import path over the
//! workspace's crates, for the command line and the cross-stage tests:
//! - physics (no I/O, `grapple-physics`): [`model`], [`kinematics`], [`sim`],
//!   [`identify`], [`estimate`], and [`telemetry`], the data between stages;
//! - I/O (`grapple-io`): [`io`] (MCAP, ROS messages, TF, mapping) and [`align`];
//! - sinks: [`sink`] (`grapple-sink`: Parquet, reports; `grapple-rerun`: [`sink::rerun`]);
//! - the pipeline (`grapple-pipeline`): [`run`] for one recording, [`batch`] for many.

pub use grapple_io::{self as io, align};
pub use grapple_physics::{estimate, identify, key_error, kinematics, model, sim, telemetry};
pub use grapple_pipeline::{batch, outputs, run};

/// The sinks: Parquet tables and reports (`grapple-sink`) and the Rerun viewer
/// (`grapple-rerun`, as [`sink::rerun`]).
pub mod sink {
    pub use grapple_rerun as rerun;
    pub use grapple_sink::*;
}
