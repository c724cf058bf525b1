//! grapple's physics: the robot model (TOML and URDF), kinematics, the simulator, the two
//! identification methods and their estimators, after Zhang et al., Acta Astronautica
//! 2017 (docs/design.md). It knows nothing of MCAP, Rerun or Parquet: its dependencies
//! are nalgebra, serde, toml, rand and urdf-rs, and the compiler holds that boundary.
//!
//! Data between stages: [`telemetry`] (what the simulator produces and the aligner hands
//! to identification, [`telemetry::AlignedSample`]).

pub mod estimate;
pub mod identify;
pub mod key_error;
pub mod kinematics;
pub mod model;
pub mod sim;
pub mod telemetry;
