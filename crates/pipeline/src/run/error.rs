//! What can stop the identification of one recording. Every error names the recording;
//! where it is known, the topic and the time too.

use super::Outcome;
use super::diagnose::NoWindowReport;
use grapple_io::align::PipelineError;
use grapple_io::mapping::MappingError;
use grapple_io::mcap_read::ReadError;
use grapple_physics::model::ModelError;
use grapple_sink::parquet::ExportError;
use grapple_sink::report::ReportError;
use std::path::{Path, PathBuf};

/// Errors of [`super::identify_recording`]. The message of each is complete (it includes
/// its cause's), so print it with `{}`, on one line, as the CLI does. The cause is also
/// kept as [`std::error::Error::source`], for callers that inspect it; do not print the
/// chain as well (anyhow's `{:#}`), or the cause's text appears twice.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The recording's (or an output's) object storage refused or failed: the line names
    /// the URL, never a credential.
    #[error("{error}")]
    Store {
        /// The recording.
        file: PathBuf,
        /// What the store said.
        #[source]
        error: grapple_store::StoreError,
    },
    /// The recording cannot be opened or read (before alignment starts).
    #[error("{error}")]
    Read {
        /// The recording.
        file: PathBuf,
        /// What the reader said.
        #[source]
        error: ReadError,
    },
    /// The `model.toml` attachment is not UTF-8.
    #[error("{}: attachment model.toml is not UTF-8", file.display())]
    AttachmentEncoding {
        /// The recording.
        file: PathBuf,
    },
    /// The `model.toml` attachment is not a valid model.
    #[error("{}: attachment model.toml: {error}", file.display())]
    Attachment {
        /// The recording.
        file: PathBuf,
        /// Which body and field, and why.
        #[source]
        error: ModelError,
    },
    /// The recording has no model attachment and none was given.
    #[error(
        "{}: the recording has no model.toml attachment; give one with --model FILE",
        file.display()
    )]
    NoModel {
        /// The recording.
        file: PathBuf,
    },
    /// The analysis model file given cannot be used.
    #[error("model {}: {error}", path.display())]
    Model {
        /// The recording.
        file: PathBuf,
        /// The model file.
        path: PathBuf,
        /// Which body and field, and why.
        #[source]
        error: ModelError,
    },
    /// The configuration file cannot be read.
    #[error("cannot read config {}: {error}", path.display())]
    ConfigRead {
        /// The recording.
        file: PathBuf,
        /// The configuration file.
        path: PathBuf,
        /// The cause.
        #[source]
        error: std::io::Error,
    },
    /// The configuration (file, or with `last` applied) is not valid.
    #[error("{what}: {reason}")]
    Config {
        /// The recording.
        file: PathBuf,
        /// What was wrong: `config FILE` or `--last N`.
        what: String,
        /// Which key, and why.
        #[source]
        reason: grapple_physics::key_error::KeyError,
    },
    /// `from` or `to` is not a finite number of seconds.
    #[error("{option}: must be a number of seconds, got {value}")]
    Time {
        /// The recording.
        file: PathBuf,
        /// `--from` or `--to`.
        option: &'static str,
        /// The value given.
        value: f64,
    },
    /// `from` is not before `to`.
    #[error("--from {from} s must come before --to {to} s")]
    EmptySpan {
        /// The recording.
        file: PathBuf,
        /// Start, s.
        from: f64,
        /// End, s.
        to: f64,
    },
    /// The topic mapping file cannot be used.
    #[error("mapping {}: {error}", path.display())]
    Mapping {
        /// The recording.
        file: PathBuf,
        /// The mapping file.
        path: PathBuf,
        /// The cause.
        #[source]
        error: Box<MappingError>,
    },
    /// The recording's topics cannot be aligned (roles, schemas) or read.
    #[error("{error}")]
    Align {
        /// The recording.
        file: PathBuf,
        /// The cause.
        #[source]
        error: Box<PipelineError>,
    },
    /// Writing the Parquet tables failed.
    #[error("{error}")]
    Parquet {
        /// The recording.
        file: PathBuf,
        /// The cause.
        #[source]
        error: ExportError,
    },
    /// Writing the report failed.
    #[error("{error}")]
    Report {
        /// The recording.
        file: PathBuf,
        /// The cause.
        #[source]
        error: ReportError,
    },
    /// Reading failed part way; `partial` holds the results of the data before it.
    #[error("{error} (results above cover the data before this point)")]
    Interrupted {
        /// The recording.
        file: PathBuf,
        /// Aligned time of the last sample identified, s.
        time: Option<f64>,
        /// The cause.
        #[source]
        error: Box<PipelineError>,
        /// What the data before the failure gave.
        partial: Box<Outcome>,
    },
    /// Not one window could be formed in the span read: the causes, each naming a role,
    /// its topic and the numbers (docs/design.md section 17).
    #[error(
        "{}: no identification window could be formed{}: {}",
        file.display(),
        span_text(*from, *to),
        why.causes.join("; ")
    )]
    NoWindows {
        /// The recording.
        file: PathBuf,
        /// Start of the span asked for, s.
        from: Option<f64>,
        /// End of the span asked for, s.
        to: Option<f64>,
        /// The (windowless) results.
        partial: Box<Outcome>,
        /// Why: every role's status and the causes.
        why: Box<NoWindowReport>,
    },
}

/// ` between A s and B s` for a span given at either end, else nothing.
fn span_text(from: Option<f64>, to: Option<f64>) -> String {
    match (from, to) {
        (None, None) => String::new(),
        (f, t) => format!(
            " between {} and {}",
            f.map_or("the start".into(), |f| format!("{f} s")),
            t.map_or("the end".into(), |t| format!("{t} s"))
        ),
    }
}

impl RunError {
    /// The recording the error is about.
    pub fn file(&self) -> &Path {
        match self {
            RunError::Read { file, .. }
            | RunError::Store { file, .. }
            | RunError::AttachmentEncoding { file }
            | RunError::Attachment { file, .. }
            | RunError::NoModel { file }
            | RunError::Model { file, .. }
            | RunError::ConfigRead { file, .. }
            | RunError::Config { file, .. }
            | RunError::Time { file, .. }
            | RunError::EmptySpan { file, .. }
            | RunError::Mapping { file, .. }
            | RunError::Align { file, .. }
            | RunError::Parquet { file, .. }
            | RunError::Report { file, .. }
            | RunError::Interrupted { file, .. }
            | RunError::NoWindows { file, .. } => file,
        }
    }

    /// The topic the error is about, when it is about one.
    pub fn topic(&self) -> Option<&str> {
        match self {
            RunError::Align { error, .. } | RunError::Interrupted { error, .. } => match &**error {
                PipelineError::Schema { topic, .. } => Some(topic),
                _ => None,
            },
            _ => None,
        }
    }

    /// Aligned time of the last sample identified before the error, s, when known.
    pub fn time(&self) -> Option<f64> {
        match self {
            RunError::Interrupted { time, .. } => *time,
            _ => None,
        }
    }

    /// Why no window could be formed, for a run that formed none.
    pub fn no_windows(&self) -> Option<&NoWindowReport> {
        match self {
            RunError::NoWindows { why, .. } => Some(why),
            _ => None,
        }
    }

    /// What the run gave before it stopped: the results of a run interrupted part way, or
    /// of one that formed no window; `None` for an error before identification started.
    pub fn partial(&self) -> Option<&Outcome> {
        match self {
            RunError::Interrupted { partial, .. } | RunError::NoWindows { partial, .. } => {
                Some(partial)
            }
            _ => None,
        }
    }

    /// [`RunError::partial`], to amend.
    pub fn partial_mut(&mut self) -> Option<&mut Outcome> {
        match self {
            RunError::Interrupted { partial, .. } | RunError::NoWindows { partial, .. } => {
                Some(partial)
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error;

    /// The cause stays reachable through `source()`, and the message is still complete.
    #[test]
    fn source_is_the_cause_and_the_message_is_unchanged() {
        let file = PathBuf::from("rec.mcap");
        let read = RunError::Read {
            file: file.clone(),
            error: ReadError::NotMcap { file: file.clone() },
        };
        let cause = read.source().and_then(|s| s.downcast_ref::<ReadError>());
        assert!(
            matches!(cause, Some(ReadError::NotMcap { .. })),
            "{cause:?}"
        );
        assert_eq!(
            read.to_string(),
            "rec.mcap: not an MCAP file (bad magic at offset 0)"
        );

        let config = RunError::ConfigRead {
            file: file.clone(),
            path: PathBuf::from("id.toml"),
            error: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        };
        let cause = config
            .source()
            .and_then(|s| s.downcast_ref::<std::io::Error>());
        assert_eq!(cause.map(|e| e.kind()), Some(std::io::ErrorKind::NotFound));
        assert_eq!(
            config.to_string(),
            "cannot read config id.toml: no such file"
        );

        let key = grapple_physics::key_error::KeyError::new("dt", "must be positive");
        let invalid = RunError::Config {
            file,
            what: "--last 0".into(),
            reason: key.clone(),
        };
        let cause = invalid
            .source()
            .and_then(|s| s.downcast_ref::<grapple_physics::key_error::KeyError>());
        assert_eq!(cause, Some(&key));
        assert_eq!(invalid.to_string(), format!("--last 0: {key}"));
    }
}
