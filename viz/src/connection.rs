//! Opening the recording stream for each [`RerunTarget`], and a gRPC log sink that never
//! blocks identification: it holds messages while the connection is being made, drops
//! them once the viewer is gone, and the user is told once.

use super::held::HeldFile;
use super::{RerunError, RerunTarget};
use ::rerun::log::LogMsg;
use ::rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};
use ::rerun::{RecordingStream, RecordingStreamBuilder};
use std::str::FromStr as _;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Messages held while a gRPC connection is being made (the store info and the blueprint
/// are sent before the first data row).
const MAX_PENDING: usize = 4096;

/// Telling the user, once, that the viewer is not there (or went away).
#[derive(Debug, Default)]
pub(super) struct Health {
    dead: AtomicBool,
    warnings: AtomicUsize,
}

impl Health {
    /// True once the stream is known to lead nowhere.
    pub(super) fn is_dead(&self) -> bool {
        self.dead.load(Ordering::Acquire)
    }

    /// Marks the stream dead; prints `why` as a warning the first time only.
    pub(super) fn fail(&self, why: &str) {
        if !self.dead.swap(true, Ordering::AcqRel) {
            self.warnings.fetch_add(1, Ordering::AcqRel);
            eprintln!("grapple: warning: Rerun: {why}; identification goes on without the viewer");
        }
    }

    /// How many warnings were printed (0 or 1).
    pub(super) fn warnings(&self) -> usize {
        self.warnings.load(Ordering::Acquire)
    }
}

/// A [`GrpcSink`] behind a guard: see the module docs.
struct GuardedSink {
    inner: Arc<GrpcSink>,
    health: Arc<Health>,
    pending: Mutex<Vec<LogMsg>>,
    timeout: Duration,
}

impl GuardedSink {
    fn forward_pending(&self) {
        let pending = std::mem::take(&mut *self.pending.lock().unwrap_or_else(|e| e.into_inner()));
        for m in pending {
            self.inner.send(m);
        }
    }
}

impl LogSink for GuardedSink {
    fn send(&self, msg: LogMsg) {
        if self.health.is_dead() {
            return;
        }
        match self.inner.status() {
            GrpcSinkConnectionState::Connected => {
                self.forward_pending();
                self.inner.send(msg);
            }
            GrpcSinkConnectionState::Connecting { started } => {
                if started.elapsed() > self.timeout {
                    self.health.fail("no viewer answered");
                    return;
                }
                let mut p = self.pending.lock().unwrap_or_else(|e| e.into_inner());
                if p.len() >= MAX_PENDING {
                    drop(p);
                    self.health.fail("the viewer is not accepting data");
                } else {
                    p.push(msg);
                }
            }
            GrpcSinkConnectionState::Disconnected(_) => self.health.fail("the viewer went away"),
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        if self.health.is_dead() {
            return Ok(());
        }
        match self.inner.status() {
            GrpcSinkConnectionState::Connected => {
                self.forward_pending();
                self.inner.flush_blocking(timeout)
            }
            // Held messages go out on connection; the inner sink would wait for its own
            // connect timeout here (5 s).
            GrpcSinkConnectionState::Connecting { .. } => Ok(()),
            GrpcSinkConnectionState::Disconnected(_) => {
                self.health.fail("the viewer went away");
                Err(SinkFlushError::failed("the viewer went away"))
            }
        }
    }
}

/// An open stream, or none when the viewer could not be reached (already warned).
pub(super) struct Opened {
    /// The stream.
    pub(super) rec: Option<RecordingStream>,
    /// Shared with the guarded sink.
    pub(super) health: Arc<Health>,
    /// The saved file (`RerunTarget::Save`), written when the run ends ([`HeldFile`]).
    pub(super) held: Option<Arc<HeldFile>>,
}

/// Opens the stream for `target`. Spawn and connect failures are warnings (returns
/// `rec: None`); a bad URL or an unwritable file is an error.
pub(super) fn open(
    target: &RerunTarget,
    builder: RecordingStreamBuilder,
    timeout: Duration,
) -> Result<Opened, RerunError> {
    let health = Arc::new(Health::default());
    let url = match target {
        RerunTarget::Save(path) => {
            let held = HeldFile::create(path)?;
            let rec = builder.buffered()?;
            rec.set_sink(held.sink());
            return Ok(Opened {
                rec: Some(rec),
                health,
                held: Some(held),
            });
        }
        RerunTarget::Connect(url) => url
            .clone()
            .unwrap_or_else(|| ::rerun::DEFAULT_CONNECT_URL.to_string()),
        RerunTarget::Spawn => {
            let opts = ::rerun::SpawnOptions {
                wait_for_bind: true,
                ..Default::default()
            };
            match ::rerun::spawn(&opts) {
                Ok(info) => format!("rerun+http://127.0.0.1:{}/proxy", info.port),
                Err(e) => {
                    let why = e.to_string();
                    let why = why.lines().next().unwrap_or("").trim_end_matches('.');
                    health.fail(&format!("could not start a viewer ({why}); `pip install rerun-sdk==0.36.3` puts one on PATH"));
                    return Ok(Opened {
                        rec: None,
                        health,
                        held: None,
                    });
                }
            }
        }
    };
    let uri = ::rerun::external::re_uri::ProxyUri::from_str(&url).map_err(|e| {
        RerunError::Target(super::TargetError {
            value: url.clone(),
            reason: format!("not a Rerun gRPC proxy URL (rerun+http://HOST:PORT/proxy): {e}"),
        })
    })?;
    let rec = builder.buffered()?;
    let inner = Arc::new(GrpcSink::new(uri));
    let sink = GuardedSink {
        inner: inner.clone(),
        health: health.clone(),
        pending: Mutex::new(Vec::new()),
        timeout,
    };
    rec.set_sink(Box::new(sink));
    let start = Instant::now();
    loop {
        match inner.status() {
            GrpcSinkConnectionState::Connected => break,
            GrpcSinkConnectionState::Connecting { .. } if start.elapsed() < timeout => {
                std::thread::sleep(Duration::from_millis(10))
            }
            _ => {
                health.fail(&format!(
                    "no viewer at {url} (start one with `rerun`, or use --rerun save=FILE.rrd)"
                ));
                // The client keeps retrying until dropped, and dropping waits for its
                // connect timeout: let that happen off the identification's path.
                drop(inner);
                std::thread::spawn(move || drop(rec));
                return Ok(Opened {
                    rec: None,
                    health,
                    held: None,
                });
            }
        }
    }
    Ok(Opened {
        rec: Some(rec),
        health,
        held: None,
    })
}
