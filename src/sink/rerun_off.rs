//! The Rerun sink when grapple is built without its `rerun` feature (the fuzz crate's
//! build): the same names, a `--rerun` target that parses, and a sink that cannot open,
//! so a run asking for Rerun goes on without it (one warning). The real sink:
//! `src/sink/rerun.rs`.

use crate::identify::Sink;
use crate::sink::{RunInfo, RunResults};

pub use super::rerun_target::{RerunTarget, TargetError};

/// Errors of the Rerun sink.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// This build has no Rerun support.
    #[error("Rerun: {0}")]
    Open(String),
}

/// A sink that never opens (this build has no Rerun).
pub struct RerunSink;

impl RerunSink {
    /// Always fails: grapple was built without the `rerun` feature.
    pub fn new(_target: RerunTarget, _info: &RunInfo) -> Result<Self, RerunError> {
        Err(RerunError::Open(
            "grapple was built without the `rerun` feature".into(),
        ))
    }

    /// Nothing to send.
    pub fn finish(self, _results: &RunResults) -> Result<(), RerunError> {
        Ok(())
    }
}

impl Sink for RerunSink {}
