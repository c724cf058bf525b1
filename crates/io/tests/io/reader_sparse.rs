//! The reader over a sparse copy (docs/design.md section 19): a local file of the
//! recording's size whose bytes a fetch copies in from the committed recording as the
//! reader asks. The messages are the whole file's; the fetch is asked for a window that
//! doubles while the reading goes on in order, not once per chunk; a skip mark keeps
//! the chunks before it unfetched.

use grapple_io::mcap_read::{Fetch, McapReader, ReadOptions};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

fn recording() -> PathBuf {
    grapple_testkit::workspace_root().join("recordings/paper-3dof.mcap")
}

/// A sparse copy of `source` in `dir`, and the fetch calls and bytes it has made.
fn sparse_copy(source: &Path, dir: &Path) -> (PathBuf, Fetch, Arc<AtomicU64>, Arc<AtomicU64>) {
    let size = std::fs::metadata(source).unwrap().len();
    let local = dir.join("copy.mcap");
    let out = File::create(&local).unwrap();
    out.set_len(size).unwrap();
    let from = File::open(source).unwrap();
    let (calls, bytes) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let (c, b) = (calls.clone(), bytes.clone());
    let have: Mutex<Vec<std::ops::Range<u64>>> = Mutex::new(Vec::new());
    let fetch = Fetch::new(move |offset, len, ahead| {
        // As a store would: nothing when the asked bytes are there (within one earlier
        // fetch), else the asked bytes and those ahead.
        let mut have = have.lock().unwrap();
        if have
            .iter()
            .any(|r| r.start <= offset && offset + len <= r.end)
        {
            return Ok(());
        }
        let len = (offset + len + ahead).min(size) - offset;
        let mut buf = vec![0u8; len as usize];
        from.read_exact_at(&mut buf, offset)?;
        out.write_all_at(&buf, offset)?;
        have.push(offset..offset + len);
        c.fetch_add(1, Ordering::Relaxed);
        b.fetch_add(len, Ordering::Relaxed);
        Ok(())
    });
    (local, fetch, calls, bytes)
}

/// `(log time, channel, bytes)` of every message.
fn messages(reader: &McapReader) -> Vec<(u64, u16, Vec<u8>)> {
    reader
        .messages()
        .unwrap()
        .map(|m| m.unwrap())
        .map(|m| (m.log_time_ns, m.channel.id, m.data.to_vec()))
        .collect()
}

#[test]
fn a_sparse_copy_reads_the_whole_files_messages_in_few_fetches() {
    let dir = tempfile::tempdir().unwrap();
    let source = recording();
    let whole = McapReader::open(&source, ReadOptions::default()).unwrap();
    let (local, fetch, calls, bytes) = sparse_copy(&source, dir.path());
    let sparse = McapReader::open_sparse(&local, &source, fetch, ReadOptions::default()).unwrap();
    let expected = messages(&whole);
    assert!(expected.len() > 100_000, "{}", expected.len());
    assert_eq!(messages(&sparse), expected);
    let size = std::fs::metadata(&source).unwrap().len();
    let (calls, bytes) = (calls.load(Ordering::Relaxed), bytes.load(Ordering::Relaxed));
    // The head, the footer, the summary, the model, then a window of 1, 2, 4, ... of the
    // 44 chunks (about 225 kB each): 6 fetches cover the 9.7 MB. A fetch per chunk
    // would be 44.
    assert!(calls <= 4 + 6 + 2, "{calls} fetches");
    assert!(bytes <= size, "{bytes} of {size}");
}

#[test]
fn chunks_before_the_skip_mark_are_never_fetched() {
    let dir = tempfile::tempdir().unwrap();
    let source = recording();
    let whole = McapReader::open(&source, ReadOptions::default()).unwrap();
    let (start, end) = whole.message_span_ns().unwrap();
    let mark = start + (end - start) * 3 / 4;
    let (local, fetch, _, bytes) = sparse_copy(&source, dir.path());
    let sparse = McapReader::open_sparse(&local, &source, fetch, ReadOptions::default()).unwrap();
    sparse.chunk_skip().skip_before(mark);
    let got = messages(&sparse);
    let size = std::fs::metadata(&source).unwrap().len();
    let bytes = bytes.load(Ordering::Relaxed);
    assert!(bytes * 2 < size, "{bytes} of {size} fetched");
    // Every message at or after the mark is there, as in the whole file.
    let late = |v: &[(u64, u16, Vec<u8>)]| {
        v.iter()
            .filter(|m| m.0 >= mark)
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(late(&got), late(&messages(&whole)));
    assert!(got.len() < messages(&whole).len());
}
