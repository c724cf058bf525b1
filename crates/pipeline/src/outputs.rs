//! Outputs named by URL (`--parquet`, `--report`, `--out`): written to a local staging
//! folder as for a local run, then uploaded, data files first and a manifest last
//! (docs/design.md section 19). Each object is whole when it appears (one PUT, or a
//! multipart upload completed last); a reader who finds `_manifest.json` finds every
//! file it lists.

use grapple_store::{Remote, StoreError, upload_tree};
use std::collections::BTreeMap;
use std::path::Path;

/// The manifest of an upload: every file's key and size. Its leading `_` keeps Hive-style
/// dataset readers (pyarrow, Spark, DuckDB globs of `*.parquet`) from taking it as data.
pub const MANIFEST: &str = "_manifest.json";

/// A local folder standing in for a URL until [`Staged::publish`].
#[derive(Debug)]
pub struct Staged {
    stage: tempfile::TempDir,
    dest: Remote,
}

impl Staged {
    /// A staging folder for `dest` when it is a URL; `None` for a local path.
    pub fn for_output(dest: &Path) -> Result<Option<Self>, StoreError> {
        let text = dest.to_string_lossy();
        if !grapple_store::is_url(&text) {
            return Ok(None);
        }
        let dest = Remote::open(&text)?;
        let stage = tempfile::Builder::new()
            .prefix("grapple-out-")
            .tempdir()
            .map_err(|e| StoreError::new(dest.url(), format!("staging folder: {e}")))?;
        Ok(Some(Self { stage, dest }))
    }

    /// The local folder to write into.
    pub fn local(&self) -> &Path {
        self.stage.path()
    }

    /// The URL the folder goes to.
    pub fn url(&self) -> &str {
        self.dest.url()
    }

    /// Uploads the folder: every file, then [`MANIFEST`] listing them. Returns the files
    /// and bytes uploaded (the manifest included).
    pub fn publish(self) -> Result<(usize, u64), StoreError> {
        let files = manifest_entries(self.stage.path())
            .map_err(|e| StoreError::new(self.dest.url(), format!("staging folder: {e}")))?;
        let doc = serde_json::json!({
            "files": files
                .iter()
                .map(|(key, bytes)| serde_json::json!({ "key": key, "bytes": bytes }))
                .collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&doc).unwrap_or_default();
        std::fs::write(self.stage.path().join(MANIFEST), text)
            .map_err(|e| StoreError::new(self.dest.url(), format!("manifest: {e}")))?;
        upload_tree(self.stage.path(), &self.dest, &[MANIFEST])
    }

    /// Uploads the folder with the files `last` (keys, such as a shard's manifest, which
    /// lists the others) after every other file, and no [`MANIFEST`].
    pub fn upload_last(self, last: &[&str]) -> Result<(usize, u64), StoreError> {
        upload_tree(self.stage.path(), &self.dest, last)
    }

    /// For `batch merge` of a batch in object storage: downloads the shard manifests
    /// (`shards/*.json`) into the staging folder and returns the size of every object
    /// under the URL, by key, to check the manifests against.
    pub fn fetch_shards(&self) -> Result<BTreeMap<String, u64>, StoreError> {
        let listed = self.dest.list()?;
        let base = format!("{}/", self.dest.url().trim_end_matches('/'));
        let mut sizes = BTreeMap::new();
        for o in listed {
            let Some(key) = o.remote.url().strip_prefix(&base) else {
                continue;
            };
            if key.starts_with("shards/") && key.ends_with(".json") {
                let local = self.stage.path().join(key);
                if let Some(dir) = local.parent() {
                    std::fs::create_dir_all(dir).map_err(|e| {
                        StoreError::new(o.remote.url(), format!("staging folder: {e}"))
                    })?;
                }
                o.remote.download_to(&local)?;
            }
            sizes.insert(key.to_string(), o.size);
        }
        if !sizes.keys().any(|k| k.starts_with("shards/")) {
            return Err(StoreError::new(
                self.dest.url(),
                "no shard manifests under shards/ (run the shards first)",
            ));
        }
        Ok(sizes)
    }

    /// After a merge: uploads what it wrote (the campaign tables, plots and
    /// `summary.md`), not the shard manifests it read, then [`MANIFEST`].
    pub fn publish_merged(self) -> Result<(usize, u64), StoreError> {
        let shards = self.stage.path().join("shards");
        std::fs::remove_dir_all(&shards)
            .map_err(|e| StoreError::new(self.dest.url(), format!("staging folder: {e}")))?;
        self.publish()
    }
}

/// `(key, bytes)` of every file under `root` but a manifest, sorted by key.
fn manifest_entries(root: &Path) -> std::io::Result<Vec<(String, u64)>> {
    let mut files = grapple_store::files_under(root)?;
    files.retain(|(key, _)| key != MANIFEST);
    Ok(files)
}

/// Replaces each URL among `sinks`' Parquet and report folders with a staging folder (one
/// per distinct URL), returned to be published after the run.
pub fn stage_sinks(sinks: &mut crate::run::Sinks) -> Result<Vec<Staged>, StoreError> {
    let mut staged: Vec<(std::path::PathBuf, Staged)> = Vec::new();
    for dir in [&mut sinks.parquet, &mut sinks.report]
        .into_iter()
        .flatten()
    {
        if let Some((_, s)) = staged.iter().find(|(url, _)| url == dir) {
            *dir = s.local().to_path_buf();
        } else if let Some(s) = Staged::for_output(dir)? {
            let url = std::mem::replace(dir, s.local().to_path_buf());
            staged.push((url, s));
        }
    }
    Ok(staged.into_iter().map(|(_, s)| s).collect())
}
