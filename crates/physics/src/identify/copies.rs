//! Where the bias compensation's copies run (docs/design.md section 14, "Bias
//! compensation of the base-rate noise"; section 12 for the threads): inline, or on a
//! worker thread of their own that gets the identifier's calls in the order it made them,
//! so that their shifts are the same bit for bit either way.
//!
//! The copies' results are needed only when the run finishes, so nothing waits for the
//! worker until then: the identifier hands it batches of [`BATCH_CALLS`] calls through a
//! bounded channel and joins it at the end.

use super::lane::RowWeights;
use super::regressor::{StatePose, Window};
use super::sensitivity::FedWindow;
use super::simex::{Simex, light};
use super::windows::WindowForces;
use crate::telemetry::AlignedSample;
use nalgebra::DMatrix;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Calls batched per hand-over to the worker: one channel operation per this many calls.
pub const BATCH_CALLS: usize = 256;

/// Batches the worker may hold unread before the identifier waits for it. A smoothed
/// sample's call carries its chain pose (about 2 kB for 7 joints), so this bounds what a
/// lagging worker holds to a few MB.
pub const CHANNEL_BATCHES: usize = 4;

/// One call of the identifier on [`Simex`], with what it borrowed made owned.
enum Call {
    /// [`Simex::push`]; the sample's times and base state only (all that `push` reads).
    Push(AlignedSample, Option<[RowWeights; 2]>),
    /// [`Simex::smoothed`].
    Smoothed(AlignedSample, Option<StatePose>, Option<[RowWeights; 2]>),
    /// [`Simex::laid`].
    Laid(WindowForces),
    /// [`Simex::feed`]: the window, its row weights and its weighted one-step rows.
    Feed(Window, [RowWeights; 2], [DMatrix<f64>; 2]),
}

impl Call {
    /// Makes the call on `x`.
    fn apply(self, x: &mut Simex) {
        match self {
            Call::Push(s, w) => x.push(&s, w.as_ref()),
            Call::Smoothed(s, pose, w) => x.smoothed(s, pose, w.as_ref()),
            Call::Laid(f) => x.laid(f),
            Call::Feed(window, weights, rows) => x.feed(&FedWindow {
                window: &window,
                weights: &weights,
                rows: &rows,
            }),
        }
    }
}

/// A worker thread that owns the copies, and the calls not yet handed to it.
pub struct Worker {
    calls: Vec<Call>,
    tx: SyncSender<Vec<Call>>,
    thread: JoinHandle<Simex>,
}

/// The copies, run inline or on their own thread ([`Copies::on_own_thread`]).
pub enum Copies {
    /// On the identifier's thread.
    Inline(Box<Simex>),
    /// On a worker thread (`None` only while being moved).
    Worker(Option<Worker>),
}

impl Copies {
    /// Moves the copies to a worker thread of their own; no-op when they are there.
    pub fn on_own_thread(&mut self) {
        let Copies::Inline(_) = self else {
            return;
        };
        let Copies::Inline(x) = std::mem::replace(self, Copies::Worker(None)) else {
            unreachable!("matched above");
        };
        let (tx, rx) = sync_channel(CHANNEL_BATCHES);
        let thread = std::thread::Builder::new()
            .name("grapple-simex".into())
            .spawn(move || run(*x, rx))
            .expect("spawn the bias compensation's thread");
        *self = Copies::Worker(Some(Worker {
            calls: Vec::with_capacity(BATCH_CALLS),
            tx,
            thread,
        }));
    }

    /// [`Simex::push`].
    pub fn push(&mut self, s: &AlignedSample, weights: Option<&[RowWeights; 2]>) {
        match self {
            Copies::Inline(x) => x.push(s, weights),
            Copies::Worker(w) => call(w, Call::Push(light(s), weights.copied())),
        }
    }

    /// [`Simex::smoothed`].
    pub fn smoothed(
        &mut self,
        s: AlignedSample,
        pose: Option<StatePose>,
        weights: Option<&[RowWeights; 2]>,
    ) {
        match self {
            Copies::Inline(x) => x.smoothed(s, pose, weights),
            Copies::Worker(w) => call(w, Call::Smoothed(s, pose, weights.copied())),
        }
    }

    /// [`Simex::laid`].
    pub fn laid(&mut self, forces: WindowForces) {
        match self {
            Copies::Inline(x) => x.laid(forces),
            Copies::Worker(w) => call(w, Call::Laid(forces)),
        }
    }

    /// [`Simex::feed`].
    pub fn feed(&mut self, fed: &FedWindow<'_>) {
        match self {
            Copies::Inline(x) => x.feed(fed),
            Copies::Worker(w) => call(w, Call::Feed(*fed.window, *fed.weights, fed.rows.clone())),
        }
    }

    /// The copies with every call made: the worker is handed the rest and joined (its
    /// panic, if any, resumed here).
    pub fn joined(&mut self) -> &mut Simex {
        if let Copies::Worker(w) = self {
            let Worker { calls, tx, thread } = w.take().expect("a worker while not moving");
            if !calls.is_empty() {
                let _ = tx.send(calls);
            }
            drop(tx);
            let x = thread
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            *self = Copies::Inline(Box::new(x));
        }
        match self {
            Copies::Inline(x) => x,
            Copies::Worker(_) => unreachable!("joined above"),
        }
    }
}

/// Queues `c` for the worker, handing the batch over when it is full. A worker that
/// ended early (it panicked) is found at [`Copies::joined`].
fn call(worker: &mut Option<Worker>, c: Call) {
    let w = worker.as_mut().expect("a worker while not moving");
    w.calls.push(c);
    if w.calls.len() >= BATCH_CALLS {
        let full = std::mem::replace(&mut w.calls, Vec::with_capacity(BATCH_CALLS));
        let _ = w.tx.send(full);
    }
}

/// The worker: makes every call it is handed, in order, until the identifier hangs up.
fn run(mut x: Simex, rx: Receiver<Vec<Call>>) -> Simex {
    for batch in rx {
        for c in batch {
            c.apply(&mut x);
        }
    }
    x
}
