//! The Rerun sink when grapple is built without its `rerun` feature (the fuzz crate's
//! build): the same names, a `--rerun` target that parses, and a sink that cannot open,
//! so a run asking for Rerun goes on without it (one warning). The real sink:
//! `src/sink/rerun.rs`.

use crate::identify::Sink;
use crate::sink::{RunInfo, RunResults};
use std::path::PathBuf;

/// Where the Rerun data would go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Start a viewer.
    Spawn,
    /// Stream to a running viewer.
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

impl RerunTarget {
    /// Parses `spawn`, `connect`, `connect=URL` or `save=FILE.rrd`.
    pub fn parse(s: &str) -> Result<Self, TargetError> {
        let s = s.trim();
        match s.split_once('=') {
            None if s == "spawn" => Ok(Self::Spawn),
            None if s == "connect" => Ok(Self::Connect(None)),
            Some(("connect", url)) if !url.trim().is_empty() => {
                Ok(Self::Connect(Some(url.trim().to_string())))
            }
            Some(("save", file)) if !file.trim().is_empty() => {
                Ok(Self::Save(PathBuf::from(file.trim())))
            }
            _ => Err(TargetError {
                value: s.to_string(),
                reason: "expected spawn, connect, connect=URL or save=FILE.rrd".into(),
            }),
        }
    }
}

/// A Rerun target that is not understood.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}`: {reason}")]
pub struct TargetError {
    /// The value given.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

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
