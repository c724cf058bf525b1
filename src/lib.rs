//! grapple: identification of a grasped object's inertial parameters from space-robot
//! capture recordings, after Zhang et al., Acta Astronautica 2017 (see docs/design.md).
//!
//! Physics (no I/O): [`model`], [`kinematics`], [`sim`], [`identify`], [`estimate`].
//! Data between stages: [`telemetry`]. I/O: [`io`] (MCAP, ROS 2 messages), [`align`],
//! [`sink`] (Rerun, Parquet, reports). The whole pipeline for one recording: [`run`].

pub mod align;
pub mod batch;
pub mod estimate;
pub mod identify;
pub mod io;
pub mod key_error;
pub mod kinematics;
pub mod model;
pub mod run;
pub mod sim;
pub mod sink;
pub mod telemetry;
