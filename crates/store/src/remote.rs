//! An open URL: whole and ranged reads, listings and the bytes fetched
//! (docs/design.md section 19).

use crate::StoreError;
use crate::display_url;
use bytes::Bytes;
use futures::StreamExt;
use object_store::path::Path as ObjPath;
use object_store::{BackoffConfig, ObjectStore, ObjectStoreExt, ObjectStoreScheme, RetryConfig};
use std::fmt;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Retries of a failed request, and the time they may take in all: a store that refuses
/// requests is reported in seconds, not after the crate's default three minutes.
const RETRY: RetryConfig = RetryConfig {
    backoff: BackoffConfig {
        init_backoff: Duration::from_millis(100),
        max_backoff: Duration::from_secs(2),
        base: 2.0,
    },
    max_retries: 3,
    retry_timeout: Duration::from_secs(30),
};

/// The process's runtime for store calls (two workers: requests overlap while the
/// calling thread blocks).
fn runtime() -> &'static tokio::runtime::Runtime {
    static RUNTIME: OnceLock<tokio::runtime::Runtime> = OnceLock::new();
    RUNTIME.get_or_init(|| {
        tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("grapple-store")
            .enable_all()
            .build()
            .expect("start the object-store runtime")
    })
}

/// Runs `future` to completion on the store runtime, from a thread outside it.
pub(crate) fn block_on<F: Future>(future: F) -> F::Output {
    runtime().block_on(future)
}

/// An object or prefix in a store, with the store's client.
#[derive(Clone)]
pub struct Remote {
    /// The URL as given, its credentials (if any) included: never printed.
    url: url::Url,
    /// The URL as printed.
    shown: String,
    store: Arc<dyn ObjectStore>,
    path: ObjPath,
    /// Bytes fetched through this client and its clones ([`Remote::fetched_bytes`]).
    fetched: Arc<AtomicU64>,
}

impl fmt::Debug for Remote {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Remote").field("url", &self.shown).finish()
    }
}

/// An object found by [`Remote::list`] or [`Remote::head`].
#[derive(Debug, Clone)]
pub struct ObjectInfo {
    /// The object.
    pub remote: Remote,
    /// Its size, bytes.
    pub size: u64,
}

impl Remote {
    /// Opens the store of `text` (a URL of one of [`crate::SCHEMES`]) with the provider's
    /// standard environment variables: `AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`,
    /// `AWS_REGION`, `AWS_ENDPOINT_URL`, `AWS_ALLOW_HTTP`, ...; `GOOGLE_SERVICE_ACCOUNT`,
    /// ...; `AZURE_STORAGE_ACCOUNT_NAME`, `AZURE_STORAGE_ACCOUNT_KEY`, .... No request is
    /// made.
    pub fn open(text: &str) -> Result<Self, StoreError> {
        let shown = display_url(text);
        let url = url::Url::parse(text)
            .map_err(|e| StoreError::new(&shown, format!("not a URL: {e}")))?;
        let (scheme, path) = ObjectStoreScheme::parse(&url)
            .map_err(|e| StoreError::new(&shown, format!("unsupported URL: {e}")))?;
        let store = build(scheme, &url).map_err(|e| StoreError::from_store(&shown, "open", &e))?;
        Ok(Self {
            url,
            shown,
            store,
            path,
            fetched: Arc::new(AtomicU64::new(0)),
        })
    }

    /// The URL as it may be printed (no credentials, no query).
    pub fn url(&self) -> &str {
        &self.shown
    }

    /// The last segment of the path (an object's file name), empty at a bucket's root.
    pub fn file_name(&self) -> &str {
        self.path.filename().unwrap_or("")
    }

    /// The object `relative` (`a/b.parquet`) under this prefix, on the same client.
    pub fn join(&self, relative: &str) -> Self {
        let mut path = self.path.clone();
        for part in relative.split('/').filter(|p| !p.is_empty()) {
            path = path.join(part);
        }
        let base = self
            .url
            .as_str()
            .split(['?', '#'])
            .next()
            .unwrap_or_default();
        let text = format!(
            "{}/{}",
            base.trim_end_matches('/'),
            relative.trim_start_matches('/')
        );
        let url = url::Url::parse(&text).unwrap_or_else(|_| self.url.clone());
        Self {
            shown: display_url(url.as_str()),
            url,
            store: self.store.clone(),
            path,
            fetched: self.fetched.clone(),
        }
    }

    /// Bytes fetched through this client (and every [`Remote::join`] of it) so far.
    pub fn fetched_bytes(&self) -> u64 {
        self.fetched.load(Ordering::Relaxed)
    }

    fn err(&self, doing: &str, e: &object_store::Error) -> StoreError {
        StoreError::from_store(&self.shown, doing, e)
    }

    /// The object's size (a HEAD request).
    pub fn head(&self) -> Result<ObjectInfo, StoreError> {
        let meta = block_on(self.store.head(&self.path)).map_err(|e| self.err("head", &e))?;
        Ok(ObjectInfo {
            remote: self.clone(),
            size: meta.size,
        })
    }

    /// The objects under this prefix (recursively), sorted by key. An empty listing is an
    /// error that says the prefix holds nothing.
    pub fn list(&self) -> Result<Vec<ObjectInfo>, StoreError> {
        let prefix = (!self.path.as_ref().is_empty()).then_some(&self.path);
        let metas: Vec<_> = block_on(self.store.list(prefix).collect::<Vec<_>>());
        let mut out = Vec::new();
        for meta in metas {
            let meta = meta.map_err(|e| self.err("list", &e))?;
            let relative = meta
                .location
                .as_ref()
                .strip_prefix(self.path.as_ref())
                .unwrap_or(meta.location.as_ref())
                .to_string();
            out.push(ObjectInfo {
                remote: self.join(&relative),
                size: meta.size,
            });
        }
        out.sort_by(|a, b| a.remote.path.cmp(&b.remote.path));
        if out.is_empty() {
            let mut e = StoreError::new(&self.shown, "no objects under this prefix");
            e.not_found = true;
            return Err(e);
        }
        Ok(out)
    }

    /// The bytes of `ranges` (offsets into the object), in order; the store may merge
    /// nearby ranges into one request.
    pub fn get_ranges(&self, ranges: &[Range<u64>]) -> Result<Vec<Bytes>, StoreError> {
        if ranges.is_empty() {
            return Ok(Vec::new());
        }
        let parts = block_on(self.store.get_ranges(&self.path, ranges))
            .map_err(|e| self.err("read", &e))?;
        let n: u64 = parts.iter().map(|b| b.len() as u64).sum();
        self.fetched.fetch_add(n, Ordering::Relaxed);
        Ok(parts)
    }

    /// Streams the whole object into `dest` (created or truncated); returns its size.
    pub fn download_to(&self, dest: &std::path::Path) -> Result<u64, StoreError> {
        use std::io::Write;
        let local = |e: std::io::Error| {
            StoreError::new(&self.shown, format!("write {}: {e}", dest.display()))
        };
        let mut file = std::fs::File::create(dest).map_err(local)?;
        let mut written = 0u64;
        block_on(async {
            let got = self
                .store
                .get(&self.path)
                .await
                .map_err(|e| self.err("read", &e))?;
            let mut stream = got.into_stream();
            while let Some(part) = stream.next().await {
                let part = part.map_err(|e| self.err("read", &e))?;
                file.write_all(&part).map_err(local)?;
                written += part.len() as u64;
                self.fetched.fetch_add(part.len() as u64, Ordering::Relaxed);
            }
            Ok::<(), StoreError>(())
        })?;
        file.flush().map_err(local)?;
        Ok(written)
    }

    /// The whole object in memory (for small objects: manifests).
    pub fn get_bytes(&self) -> Result<Bytes, StoreError> {
        let bytes = block_on(async {
            let got = self.store.get(&self.path).await?;
            got.bytes().await
        })
        .map_err(|e| self.err("read", &e))?;
        self.fetched
            .fetch_add(bytes.len() as u64, Ordering::Relaxed);
        Ok(bytes)
    }

    pub(crate) fn store(&self) -> &Arc<dyn ObjectStore> {
        &self.store
    }

    pub(crate) fn path(&self) -> &ObjPath {
        &self.path
    }
}

/// The client for `scheme`, configured from the environment, with [`RETRY`].
fn build(
    scheme: ObjectStoreScheme,
    url: &url::Url,
) -> Result<Arc<dyn ObjectStore>, object_store::Error> {
    use object_store::{aws, azure, gcp, http, local};
    let text = url.as_str();
    Ok(match scheme {
        ObjectStoreScheme::AmazonS3 => Arc::new(
            aws::AmazonS3Builder::from_env()
                .with_url(text)
                .with_retry(RETRY)
                .build()?,
        ),
        ObjectStoreScheme::GoogleCloudStorage => Arc::new(
            gcp::GoogleCloudStorageBuilder::from_env()
                .with_url(text)
                .with_retry(RETRY)
                .build()?,
        ),
        ObjectStoreScheme::MicrosoftAzure => Arc::new(
            azure::MicrosoftAzureBuilder::from_env()
                .with_url(text)
                .with_retry(RETRY)
                .build()?,
        ),
        ObjectStoreScheme::Http => {
            let origin = url.origin().ascii_serialization();
            Arc::new(
                http::HttpBuilder::new()
                    .with_url(origin)
                    .with_retry(RETRY)
                    .build()?,
            )
        }
        ObjectStoreScheme::Local => Arc::new(local::LocalFileSystem::new()),
        other => {
            return Err(object_store::Error::NotSupported {
                source: format!("the {other:?} scheme").into(),
            });
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_joined_object_keeps_the_bucket() {
        let r = Remote::open("s3://bucket/campaign/").unwrap();
        let child = r.join("runs/a.mcap");
        assert_eq!(child.url(), "s3://bucket/campaign/runs/a.mcap");
        assert_eq!(child.file_name(), "a.mcap");
    }

    #[test]
    fn a_local_url_reads_its_file_by_ranges() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("x.bin");
        std::fs::write(&file, b"0123456789").unwrap();
        let r = Remote::open(&format!("file://{}", file.display())).unwrap();
        assert_eq!(r.head().unwrap().size, 10);
        let parts = r.get_ranges(&[2..4, 7..10]).unwrap();
        assert_eq!(&parts[0][..], b"23");
        assert_eq!(&parts[1][..], b"789");
        assert_eq!(r.fetched_bytes(), 5);
        let missing = Remote::open(&format!("file://{}/nope", dir.path().display())).unwrap();
        let e = missing.head().unwrap_err();
        assert!(e.not_found, "{e}");
        assert!(e.to_string().contains("no such object"), "{e}");
    }
}
