//! One-line errors that name the URL and never a secret (docs/design.md section 19).

use std::fmt;

/// Environment variables whose values are secrets: cut from any error text.
const SECRET_VARIABLES: &[&str] = &[
    "AWS_SECRET_ACCESS_KEY",
    "AWS_SESSION_TOKEN",
    "AZURE_STORAGE_ACCOUNT_KEY",
    "AZURE_STORAGE_ACCESS_KEY",
    "AZURE_STORAGE_SAS_KEY",
    "AZURE_CLIENT_SECRET",
    "GOOGLE_SERVICE_ACCOUNT_KEY",
];

/// A store operation that failed: the URL (printable, see [`crate::display_url`]) and
/// why, on one line.
#[derive(Debug)]
pub struct StoreError {
    /// The object or prefix, as printed.
    pub url: String,
    /// Why, one line, with no secret in it.
    pub reason: String,
    /// Whether the object (or prefix) does not exist.
    pub not_found: bool,
}

impl fmt::Display for StoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.url, self.reason)
    }
}

impl std::error::Error for StoreError {}

impl StoreError {
    /// An error about `url` (already printable) for `reason`.
    pub fn new(url: &str, reason: impl Into<String>) -> Self {
        Self {
            url: url.to_string(),
            reason: one_line(&reason.into()),
            not_found: false,
        }
    }

    /// An `object_store` error about `url`, in words a user acts on.
    pub(crate) fn from_store(url: &str, doing: &str, e: &object_store::Error) -> Self {
        use object_store::Error as E;
        let (what, not_found) = match e {
            E::NotFound { .. } => ("no such object".to_string(), true),
            E::PermissionDenied { .. } => (format!("access denied: {}", chain(e)), false),
            E::Unauthenticated { .. } => (format!("not authenticated: {}", chain(e)), false),
            _ => (chain(e), false),
        };
        Self {
            url: url.to_string(),
            reason: one_line(&format!("{doing}: {what}")),
            not_found,
        }
    }
}

/// The error and its sources, joined by ": " (repeats dropped).
fn chain(e: &dyn std::error::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut next: Option<&dyn std::error::Error> = Some(e);
    while let Some(err) = next {
        let text = err.to_string();
        if !parts.iter().any(|p| p.contains(&text)) {
            parts.push(text);
        }
        next = err.source();
    }
    parts.join(": ")
}

/// `text` on one line, with every secret variable's value cut out.
fn one_line(text: &str) -> String {
    let mut out = text.split_whitespace().collect::<Vec<_>>().join(" ");
    out = out.trim_end_matches(':').to_string();
    for var in SECRET_VARIABLES {
        if let Ok(secret) = std::env::var(var)
            && secret.len() >= 4
        {
            out = out.replace(&secret, "<secret>");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reason_is_one_line() {
        let e = StoreError::new("s3://b/k", "first\nsecond\n  third");
        assert_eq!(e.to_string(), "s3://b/k: first second third");
    }
}
