//! The error of a settings value: the key, dotted as it is written in the file
//! (`tuning.step1.rls.lambda`, `stride_s`), and why its value cannot be used. The
//! identification config (`identify::config`) and the estimator settings
//! (`estimate::settings`) both report with it.

/// A settings value that cannot be used. Shown as `key: reason`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct KeyError {
    /// The key, dotted.
    pub key: String,
    /// What is wrong with its value, as a predicate (`must be in (0, 1], got 1.5`).
    pub reason: String,
}

impl KeyError {
    /// An error of `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with `prefix.` before the key.
    pub fn prefixed(self, prefix: &str) -> Self {
        Self::new(format!("{prefix}.{}", self.key), self.reason)
    }
}
