//! Writes that a reader never sees half done (docs/design.md section 19): a small object
//! is one PUT, a large one a multipart upload that becomes visible only when it is
//! completed; a tree's manifest goes up after every data file.

use crate::remote::block_on;
use crate::{Remote, StoreError};
use futures::StreamExt;
use object_store::{ObjectStoreExt, PutPayload, WriteMultipart};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Objects up to this size are one PUT; larger ones a multipart upload of parts this big.
const PART_BYTES: usize = 8 << 20;

/// Uploads running at once in [`upload_tree`].
const CONCURRENT_UPLOADS: usize = 8;

/// Uploads the local file `local` to `dest`, atomically: readers see the old object (or
/// none) until the new one is whole. A failed multipart upload is aborted.
pub fn upload_file(local: &Path, dest: &Remote) -> Result<u64, StoreError> {
    block_on(upload(local, dest))
}

async fn upload(local: &Path, dest: &Remote) -> Result<u64, StoreError> {
    let io =
        |e: std::io::Error| StoreError::new(dest.url(), format!("read {}: {e}", local.display()));
    let size = std::fs::metadata(local).map_err(io)?.len();
    if size as usize <= PART_BYTES {
        let data = std::fs::read(local).map_err(io)?;
        dest.store()
            .put(dest.path(), PutPayload::from(data))
            .await
            .map_err(|e| StoreError::from_store(dest.url(), "write", &e))?;
        return Ok(size);
    }
    let upload = dest
        .store()
        .put_multipart(dest.path())
        .await
        .map_err(|e| StoreError::from_store(dest.url(), "start upload", &e))?;
    let mut writer = WriteMultipart::new_with_chunk_size(upload, PART_BYTES);
    let mut file = std::fs::File::open(local).map_err(io)?;
    let mut buf = vec![0u8; PART_BYTES];
    loop {
        let n = file.read(&mut buf).map_err(io);
        let n = match n {
            Ok(n) => n,
            Err(e) => {
                let _ = writer.abort().await;
                return Err(e);
            }
        };
        if n == 0 {
            break;
        }
        if let Err(e) = writer.wait_for_capacity(4).await {
            return Err(StoreError::from_store(dest.url(), "upload part", &e));
        }
        writer.write(&buf[..n]);
    }
    writer
        .finish()
        .await
        .map_err(|e| StoreError::from_store(dest.url(), "complete upload", &e))?;
    Ok(size)
}

/// Uploads every file under `local` to the same relative key under `dest`, in key order,
/// those named in `last` (relative paths such as `manifest.json`) after all the others
/// are complete, so that a reader who finds them finds everything they list. Returns the
/// number of files and bytes.
pub fn upload_tree(local: &Path, dest: &Remote, last: &[&str]) -> Result<(usize, u64), StoreError> {
    let files = files_under(local)
        .map_err(|e| StoreError::new(dest.url(), format!("list {}: {e}", local.display())))?;
    let files: Vec<String> = files.into_iter().map(|(key, _)| key).collect();
    let (late, early): (Vec<_>, Vec<_>) =
        files.into_iter().partition(|r| last.contains(&r.as_str()));
    let mut total = (0usize, 0u64);
    for group in [early, late] {
        let results: Vec<Result<u64, StoreError>> = block_on(
            futures::stream::iter(group.iter().map(|rel| {
                let target = dest.join(rel);
                let source = local.join(rel);
                async move { upload(&source, &target).await }
            }))
            .buffer_unordered(CONCURRENT_UPLOADS)
            .collect(),
        );
        for r in results {
            total.1 += r?;
            total.0 += 1;
        }
    }
    Ok(total)
}

/// The files under `root` as `(key, bytes)`: `/`-separated paths relative to it, sorted.
pub fn files_under(root: &Path) -> std::io::Result<Vec<(String, u64)>> {
    let mut out = Vec::new();
    let mut stack: Vec<PathBuf> = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir)? {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                stack.push(path);
            } else if let Ok(rel) = path.strip_prefix(root) {
                let parts: Vec<_> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy())
                    .collect();
                out.push((parts.join("/"), entry.metadata()?.len()));
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tree_goes_up_with_its_manifest_and_reads_back() {
        let src = tempfile::tempdir().unwrap();
        let dst = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(src.path().join("t/recording=a")).unwrap();
        std::fs::write(src.path().join("t/recording=a/part-0.parquet"), b"data").unwrap();
        std::fs::write(src.path().join("manifest.json"), b"{}").unwrap();
        let big = vec![7u8; PART_BYTES + 5];
        std::fs::write(src.path().join("big.bin"), &big).unwrap();
        let dest = Remote::open(&format!("file://{}/out", dst.path().display())).unwrap();
        let (n, bytes) = upload_tree(src.path(), &dest, &["manifest.json"]).unwrap();
        assert_eq!((n, bytes), (3, 4 + 2 + big.len() as u64));
        let back = std::fs::read(dst.path().join("out/t/recording=a/part-0.parquet")).unwrap();
        assert_eq!(back, b"data");
        assert_eq!(std::fs::read(dst.path().join("out/big.bin")).unwrap(), big);
        let listed: Vec<String> = dest
            .list()
            .unwrap()
            .iter()
            .map(|o| o.remote.url().to_string())
            .collect();
        assert_eq!(listed.len(), 3, "{listed:?}");
        assert!(listed[0].ends_with("/out/big.bin"), "{listed:?}");
    }
}
