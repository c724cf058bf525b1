//! A sparse local copy of a remote recording (docs/design.md section 19): a local file of
//! the object's size whose bytes are fetched as the reader needs them, by a [`Fetch`] the
//! caller gives. The reader asks for the magic, the footer, the summary and DataEnd at
//! open, each metadata record it parses, each attachment it looks at, and each chunk it
//! decodes; a chunk that ends before the [`ChunkSkip`] mark is neither fetched nor read.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// The caller's fetch `(offset, len, ahead)`: makes bytes `[offset, offset + len)` of the
/// local copy hold the object's bytes: a no-op where they already do; else it fetches
/// what is missing of `[offset, offset + len + ahead)`, the `ahead` bytes being those the
/// reader will ask for next.
pub type FetchFn = dyn Fn(u64, u64, u64) -> std::io::Result<()> + Send + Sync;

/// A shared [`FetchFn`].
#[derive(Clone)]
pub struct Fetch(Arc<FetchFn>);

impl fmt::Debug for Fetch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Fetch")
    }
}

impl Fetch {
    /// Wraps the caller's fetch.
    pub fn new(f: impl Fn(u64, u64, u64) -> std::io::Result<()> + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }

    /// Fetches `[offset, offset + len)`.
    pub(crate) fn ensure(&self, offset: u64, len: u64) -> std::io::Result<()> {
        self.ensure_ahead(offset, len, 0)
    }

    /// Fetches `[offset, offset + len)`, with the `ahead` bytes after it if a fetch is
    /// needed at all.
    pub(crate) fn ensure_ahead(&self, offset: u64, len: u64, ahead: u64) -> std::io::Result<()> {
        if len == 0 {
            return Ok(());
        }
        (self.0)(offset, len, ahead)
    }
}

/// Fetches `[offset, offset + len)` when there is a fetch (a sparse copy); nothing for a
/// whole local file.
pub(crate) fn ensure(fetch: Option<&Fetch>, offset: u64, len: u64) -> std::io::Result<()> {
    fetch.map_or(Ok(()), |f| f.ensure(offset, len))
}

/// A log time, ns since the Unix epoch, before which whole chunks may be skipped: a chunk
/// whose last message is older is not read (nor counted lost). Zero, the default, skips
/// nothing. Shared by a reader and its message iterators, so a caller who learns where
/// its stretch begins only after the first messages can set it while reading.
#[derive(Debug, Clone, Default)]
pub struct ChunkSkip(Arc<AtomicU64>);

impl ChunkSkip {
    /// Skip the chunks whose messages all have log time before `log_ns`.
    pub fn skip_before(&self, log_ns: u64) {
        self.0.store(log_ns, Ordering::Relaxed);
    }

    /// Whether a chunk whose last message is at `end_ns` is skipped.
    pub(crate) fn skips(&self, end_ns: u64) -> bool {
        end_ns < self.0.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mark_skips_only_older_chunks() {
        let skip = ChunkSkip::default();
        assert!(!skip.skips(0));
        let shared = skip.clone();
        shared.skip_before(1_000);
        assert!(skip.skips(999));
        assert!(!skip.skips(1_000));
    }
}
