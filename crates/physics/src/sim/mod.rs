//! Simulator of post-capture manoeuvres (docs/design.md section 5): free-floating dynamics with
//! prescribed joint motion, then a sensor layer with the paper's noise model. Produces
//! [`crate::telemetry::Sample`]s; knows nothing of MCAP.

pub mod dynamics;
pub mod free_floating;
pub mod noise;
pub mod scenario;
pub mod sensors;
pub mod trajectory;
