//! The `.rrd` of a saved run (`--rerun save=FILE.rrd`), written with its blueprint first.
//!
//! A viewer applies a blueprint property (the plots' y ranges) when it reaches it in the
//! file, and a software-rendered web viewer can take minutes to read a 100 s run. So the
//! messages are held until the run ends, then written with the recording's store info
//! first, then the whole blueprint store (the layout, and the y ranges of the whole run,
//! which the sink sent last), then the data in the order it was logged. A run whose
//! messages outgrow [`HOLD_BYTES`] is written out at that point and streamed from there
//! (its later y ranges arrive as the run goes, as in a live viewer). See `viz/README.md`,
//! "Layout", and docs/design.md section 7, "What the viewer shows".

use super::RerunError;
use ::rerun::StoreKind;
use ::rerun::external::re_log_encoding::{CrateVersion, Encoder, EncodingOptions};
use ::rerun::log::LogMsg;
use ::rerun::sink::{LogSink, SinkFlushError};
use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Arrow data a saved run holds in memory before writing it out, bytes.
pub const HOLD_BYTES: usize = 512 << 20;

type FileEncoder = Encoder<BufWriter<File>>;

#[derive(Default)]
struct State {
    encoder: Option<FileEncoder>,
    /// The held messages; `None` once written out (then messages go straight to the file).
    held: Option<Vec<LogMsg>>,
    bytes: usize,
    error: Option<String>,
}

/// The saved file: see the module docs.
pub(super) struct HeldFile {
    state: Mutex<State>,
}

/// `msgs` with the blueprint store's messages moved up, behind the leading store infos,
/// its activation command last (so that the viewer activates the blueprint with every
/// property in it, as for the initial ones: `properties::send`).
pub(super) fn blueprint_first(msgs: Vec<LogMsg>) -> Vec<LogMsg> {
    let (bp, data): (Vec<_>, Vec<_>) = msgs
        .into_iter()
        .partition(|m| m.store_id().kind() == StoreKind::Blueprint);
    let (activation, bp): (Vec<_>, Vec<_>) = bp
        .into_iter()
        .partition(|m| matches!(m, LogMsg::BlueprintActivationCommand(_)));
    let n = data
        .iter()
        .take_while(|m| matches!(m, LogMsg::SetStoreInfo(_)))
        .count();
    let mut data = data.into_iter();
    let head: Vec<LogMsg> = data.by_ref().take(n).collect();
    head.into_iter()
        .chain(bp)
        .chain(activation)
        .chain(data)
        .collect()
}

fn size(m: &LogMsg) -> usize {
    match m {
        LogMsg::ArrowMsg(_, a) => a.batch.get_array_memory_size(),
        _ => 256,
    }
}

impl State {
    fn append(&mut self, m: &LogMsg) {
        let Some(e) = self.encoder.as_mut() else {
            return;
        };
        if let Err(err) = e.append(m) {
            self.error.get_or_insert(err.to_string());
            self.encoder = None;
        }
    }

    /// Writes the held messages out, blueprint first; later messages are appended.
    fn write_out(&mut self) {
        for m in blueprint_first(self.held.take().unwrap_or_default()) {
            self.append(&m);
        }
    }
}

impl HeldFile {
    /// Creates `path` (an error if it cannot be written) and holds what is sent to it.
    pub(super) fn create(path: &Path) -> Result<Arc<Self>, RerunError> {
        let file = File::create(path)
            .map_err(|e| RerunError::Open(format!("cannot write {}: {e}", path.display())))?;
        let options = EncodingOptions::PROTOBUF_COMPRESSED;
        let encoder = Encoder::new_eager(CrateVersion::LOCAL, options, BufWriter::new(file))
            .map_err(|e| RerunError::Open(format!("cannot write {}: {e}", path.display())))?;
        Ok(Arc::new(Self {
            state: Mutex::new(State {
                encoder: Some(encoder),
                held: Some(Vec::new()),
                ..State::default()
            }),
        }))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, m: LogMsg) {
        let mut s = self.lock();
        s.bytes += size(&m);
        match s.held.as_mut() {
            Some(h) => h.push(m),
            None => return s.append(&m),
        }
        if s.bytes > HOLD_BYTES {
            s.write_out();
        }
    }

    /// Writes what is held, the footer and the end marker, and flushes the file.
    pub(super) fn close(&self) -> Result<(), String> {
        let mut s = self.lock();
        s.write_out();
        if let Some(mut e) = s.encoder.take() {
            let done = e.finish().map_err(|e| e.to_string());
            let flushed = e.into_inner().map_err(|e| e.to_string());
            done?;
            flushed?.flush().map_err(|e| e.to_string())?;
        }
        s.error.take().map_or(Ok(()), Err)
    }

    /// The log sink that feeds this file.
    pub(super) fn sink(self: &Arc<Self>) -> Box<dyn LogSink> {
        Box::new(HeldSink(self.clone()))
    }
}

struct HeldSink(Arc<HeldFile>);

impl LogSink for HeldSink {
    fn send(&self, msg: LogMsg) {
        self.0.push(msg);
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        match &self.0.lock().error {
            Some(e) => Err(SinkFlushError::failed(e.clone())),
            None => Ok(()),
        }
    }
}
