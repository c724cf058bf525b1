//! Recordings in object storage (docs/design.md section 19). An indexed recording is read
//! through a sparse local copy: the footer and summary first, then only the chunks the
//! run reads (a stretch given by `--from` skips the chunks before it, `--to` stops the
//! reading). An unindexed one is streamed to a local copy, then scanned.

use super::RunError;
use grapple_io::mcap_read::{Fetch, McapReader, ReadMode, ReadOptions};
use grapple_store::{Remote, StoreError};
use std::fs::File;
use std::ops::Range;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A remote recording open for reading: the reader over its local copy, which lives as
/// long as this does.
#[derive(Debug)]
pub struct RemoteRecording {
    /// The reader (errors name the URL).
    pub reader: McapReader,
    /// The object.
    pub remote: Remote,
    /// The object's size, bytes.
    pub size: u64,
    /// Where the local copy is (removed on drop).
    _spool: tempfile::TempDir,
}

impl RemoteRecording {
    /// Bytes fetched from the store so far.
    pub fn fetched(&self) -> u64 {
        self.remote.fetched_bytes()
    }
}

/// The `RunError` of a store error about `url`.
pub fn store_error(url: &str) -> impl Fn(StoreError) -> RunError + '_ {
    move |error| RunError::Store {
        file: PathBuf::from(url),
        error,
    }
}

/// Opens the recording at `url`: by ranges when it has a chunk index, else streamed whole.
pub fn open_remote(url: &str, strict: bool) -> Result<RemoteRecording, RunError> {
    let to_run = store_error(url);
    let remote = Remote::open(url).map_err(&to_run)?;
    let size = remote.head().map_err(&to_run)?.size;
    let spool = tempfile::Builder::new()
        .prefix("grapple-remote-")
        .tempdir()
        .map_err(|e| to_run(StoreError::new(remote.url(), format!("local copy: {e}"))))?;
    let local = spool.path().join(spool_name(&remote));
    let options = ReadOptions {
        strict,
        ..Default::default()
    };
    let shown = PathBuf::from(remote.url());
    let read = |error| RunError::Read {
        file: shown.clone(),
        error,
    };
    let file = File::create(&local)
        .and_then(|f| f.set_len(size).map(|()| f))
        .map_err(|e| to_run(StoreError::new(remote.url(), format!("local copy: {e}"))))?;
    let fetch = sparse_fetch(remote.clone(), file, size);
    let reader = McapReader::open_sparse(&local, &shown, fetch, options).map_err(read)?;
    let reader = if reader.mode() == ReadMode::Indexed {
        reader
    } else {
        drop(reader);
        remote.download_to(&local).map_err(&to_run)?;
        McapReader::open_named(&local, &shown, options).map_err(read)?
    };
    Ok(RemoteRecording {
        reader,
        remote,
        size,
        _spool: spool,
    })
}

/// A whole local copy of the recording at `source` when it is a URL (`None` for a local
/// path): the object streamed into a temporary folder, removed on drop.
pub fn local_copy(source: &Path) -> Result<Option<LocalCopy>, RunError> {
    let text = source.to_string_lossy();
    if !grapple_store::is_url(&text) {
        return Ok(None);
    }
    let to_run = store_error(&text);
    let remote = Remote::open(&text).map_err(&to_run)?;
    let dir = tempfile::Builder::new()
        .prefix("grapple-remote-")
        .tempdir()
        .map_err(|e| to_run(StoreError::new(remote.url(), format!("local copy: {e}"))))?;
    let path = dir.path().join(spool_name(&remote));
    remote.download_to(&path).map_err(&to_run)?;
    Ok(Some(LocalCopy { _dir: dir, path }))
}

/// The local copy's file name: the object's, else `recording.mcap`.
fn spool_name(remote: &Remote) -> &str {
    match remote.file_name() {
        "" => "recording.mcap",
        n => n,
    }
}

/// A whole local copy of a remote recording ([`local_copy`]).
#[derive(Debug)]
pub struct LocalCopy {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl LocalCopy {
    /// The copy's path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The fetch of a sparse copy `file` (the object's `size` bytes long) of `remote`: an
/// asked range not all there is read from the store, with the bytes ahead of it the
/// reader hints at, less what is already there, and written in place.
fn sparse_fetch(remote: Remote, file: File, size: u64) -> Fetch {
    let present: Arc<Mutex<Vec<Range<u64>>>> = Arc::new(Mutex::new(Vec::new()));
    Fetch::new(move |offset, len, ahead| {
        let end = offset.saturating_add(len).min(size);
        if offset >= end {
            return Ok(());
        }
        let mut have = present.lock().unwrap_or_else(|p| p.into_inner());
        if missing(&have, offset..end).is_empty() {
            return Ok(());
        }
        let missing = missing(&have, offset..end.saturating_add(ahead).min(size));
        let parts = remote
            .get_ranges(&missing)
            .map_err(|e| std::io::Error::other(e.reason))?;
        for (range, bytes) in missing.iter().zip(parts) {
            file.write_all_at(&bytes, range.start)?;
            insert(&mut have, range.clone());
        }
        Ok(())
    })
}

/// The parts of `want` not covered by `have` (sorted, disjoint ranges).
fn missing(have: &[Range<u64>], want: Range<u64>) -> Vec<Range<u64>> {
    let mut out = Vec::new();
    let mut at = want.start;
    for r in have
        .iter()
        .filter(|r| r.end > want.start && r.start < want.end)
    {
        if r.start > at {
            out.push(at..r.start);
        }
        at = at.max(r.end);
    }
    if at < want.end {
        out.push(at..want.end);
    }
    out
}

/// Adds `new` to the sorted, disjoint ranges `have`, merging where they touch.
fn insert(have: &mut Vec<Range<u64>>, new: Range<u64>) {
    have.push(new);
    have.sort_by_key(|r| r.start);
    let mut merged: Vec<Range<u64>> = Vec::with_capacity(have.len());
    for r in have.drain(..) {
        match merged.last_mut() {
            Some(last) if r.start <= last.end => last.end = last.end.max(r.end),
            _ => merged.push(r),
        }
    }
    *have = merged;
}

/// Whether `text` names a recording in object storage rather than a local path.
pub fn is_remote(text: &Path) -> bool {
    grapple_store::is_url(&text.to_string_lossy())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_missing_bytes_are_fetched() {
        let mut have = Vec::new();
        insert(&mut have, 10..20);
        insert(&mut have, 30..40);
        assert_eq!(missing(&have, 0..50), vec![0..10, 20..30, 40..50]);
        assert_eq!(missing(&have, 12..18), Vec::<Range<u64>>::new());
        insert(&mut have, 20..30);
        assert_eq!(have, vec![10..40]);
        assert_eq!(missing(&have, 35..45), vec![40..45]);
    }
}
