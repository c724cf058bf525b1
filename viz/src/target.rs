//! The `--rerun` target: where the Rerun data go (docs/design.md section 7).

use std::path::PathBuf;

/// Where the Rerun data goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Start a viewer found on PATH and stream to it.
    Spawn,
    /// Stream to a running viewer over gRPC (`None`: `rerun+http://127.0.0.1:9876/proxy`).
    Connect(Option<String>),
    /// Write an `.rrd` file.
    Save(PathBuf),
}

impl RerunTarget {
    /// Parses `spawn`, `connect`, `connect=URL` or `save=FILE.rrd` (the `--rerun` value).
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

impl std::str::FromStr for RerunTarget {
    type Err = TargetError;
    /// As [`RerunTarget::parse`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// A Rerun target (or its URL) that is not understood.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}`: {reason}")]
pub struct TargetError {
    /// The value given.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}
