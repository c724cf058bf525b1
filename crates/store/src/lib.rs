//! Recordings and outputs in object storage, through the `object_store` crate (the one
//! the official `mcap` CLI reads buckets with). See docs/design.md section 19.
//!
//! A [`Location`] is what a command line names: a local path, or a URL with one of the
//! schemes `s3://`, `gs://`, `az://` (also `abfs://`, `azure://`), `http(s)://` and
//! `file://`. A [`Remote`] is an open URL: it reads an object whole or by byte ranges,
//! lists a prefix, and writes objects so that a reader never sees a partial one.
//!
//! Credentials and endpoints come from each provider's standard environment variables
//! (`AWS_*`, `GOOGLE_*`, `AZURE_*`), read by the `object_store` builders; they are never
//! printed: an error names the URL without its user, password or query
//! ([`display_url`]), and any secret-looking variable's value is cut from its text.
//!
//! The calls block: a small tokio runtime, shared by the process, runs them.

mod error;
mod remote;
mod upload;

pub use error::StoreError;
pub use remote::{ObjectInfo, Remote};
pub use upload::{files_under, upload_file, upload_tree};

use std::path::PathBuf;

/// Where a command reads or writes: a local path or an object-storage URL.
#[derive(Debug, Clone)]
pub enum Location {
    /// A path on this machine.
    Local(PathBuf),
    /// An object (or a prefix) in a store.
    Remote(Remote),
}

/// The URL schemes [`Location::parse`] opens as remote.
pub const SCHEMES: &[&str] = &[
    "s3", "s3a", "gs", "az", "abfs", "abfss", "azure", "adl", "http", "https", "file",
];

/// Whether `text` names a URL of one of [`SCHEMES`] (`scheme://...`), not a local path.
pub fn is_url(text: &str) -> bool {
    text.split_once("://")
        .is_some_and(|(scheme, _)| SCHEMES.contains(&scheme.to_ascii_lowercase().as_str()))
}

impl Location {
    /// A URL of one of [`SCHEMES`] is opened as a [`Remote`] (its credentials from the
    /// environment); anything else is a local path.
    pub fn parse(text: &str) -> Result<Self, StoreError> {
        if is_url(text) {
            Remote::open(text).map(Location::Remote)
        } else {
            Ok(Location::Local(PathBuf::from(text)))
        }
    }
}

/// `url` as it may be printed: without user, password, query or fragment (a presigned
/// URL's signature is in its query).
pub fn display_url(url: &str) -> String {
    match url::Url::parse(url) {
        Ok(mut u) => {
            let _ = u.set_username("");
            let _ = u.set_password(None);
            u.set_query(None);
            u.set_fragment(None);
            u.to_string()
        }
        Err(_) => url.split(['?', '#']).next().unwrap_or(url).to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_are_told_from_paths() {
        assert!(is_url("s3://bucket/a.mcap"));
        assert!(is_url("GS://bucket/a.mcap"));
        assert!(is_url("file:///tmp/a.mcap"));
        assert!(!is_url("/tmp/s3://x"));
        assert!(!is_url("recordings/paper-3dof.mcap"));
        assert!(!is_url("ftp://host/a.mcap"));
    }

    #[test]
    fn a_printed_url_carries_no_secret() {
        let shown = display_url("https://user:hunter2@host/a.mcap?X-Amz-Signature=abc#f");
        assert_eq!(shown, "https://host/a.mcap");
        assert_eq!(display_url("s3://bucket/key"), "s3://bucket/key");
    }
}
