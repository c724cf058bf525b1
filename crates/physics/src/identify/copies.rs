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
use std::sync::mpsc::{Receiver, SendError, SyncSender, sync_channel};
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
    /// The copies once every call is made (`None` only if they never reached the thread).
    thread: JoinHandle<Option<Simex>>,
}

/// The copies, run inline or on their own thread ([`Copies::on_own_thread`]).
pub enum Copies {
    /// On the identifier's thread.
    Inline(Box<Simex>),
    /// On a worker thread.
    Worker(Worker),
}

impl Copies {
    /// The copies moved to a worker thread of their own; as they are when they are there
    /// already, or inline (the same results) when no thread can be started. The thread is
    /// started first and handed the copies after, so that a failed start loses nothing.
    pub fn on_own_thread(self) -> Self {
        let Copies::Inline(x) = self else {
            return self;
        };
        let (handover, parcel) = sync_channel::<Box<Simex>>(1);
        let (tx, rx) = sync_channel(CHANNEL_BATCHES);
        let started = std::thread::Builder::new()
            .name("grapple-simex".into())
            .spawn(move || parcel.recv().ok().map(|x| run(*x, rx)));
        let Ok(thread) = started else {
            return Copies::Inline(x);
        };
        match handover.send(x) {
            Ok(()) => Copies::Worker(Worker {
                calls: Vec::with_capacity(BATCH_CALLS),
                tx,
                thread,
            }),
            Err(SendError(x)) => Copies::Inline(x),
        }
    }

    /// [`Simex::push`].
    pub fn push(&mut self, s: &AlignedSample, weights: Option<&[RowWeights; 2]>) {
        match self {
            Copies::Inline(x) => x.push(s, weights),
            Copies::Worker(w) => w.call(Call::Push(light(s), weights.copied())),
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
            Copies::Worker(w) => w.call(Call::Smoothed(s, pose, weights.copied())),
        }
    }

    /// [`Simex::laid`].
    pub fn laid(&mut self, forces: WindowForces) {
        match self {
            Copies::Inline(x) => x.laid(forces),
            Copies::Worker(w) => w.call(Call::Laid(forces)),
        }
    }

    /// [`Simex::feed`].
    pub fn feed(&mut self, fed: &FedWindow<'_>) {
        match self {
            Copies::Inline(x) => x.feed(fed),
            Copies::Worker(w) => w.call(Call::Feed(*fed.window, *fed.weights, fed.rows.clone())),
        }
    }

    /// The copies with every call made: the worker is handed the rest and joined (its
    /// panic, if any, resumed here).
    pub fn into_simex(self) -> Option<Simex> {
        match self {
            Copies::Inline(x) => Some(*x),
            Copies::Worker(Worker { calls, tx, thread }) => {
                if !calls.is_empty() {
                    let _ = tx.send(calls);
                }
                drop(tx);
                thread
                    .join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            }
        }
    }
}

impl Worker {
    /// Queues `c`, handing the batch over when it is full. A worker that ended early (it
    /// panicked) is found at [`Copies::into_simex`].
    fn call(&mut self, c: Call) {
        self.calls.push(c);
        if self.calls.len() >= BATCH_CALLS {
            let full = std::mem::replace(&mut self.calls, Vec::with_capacity(BATCH_CALLS));
            let _ = self.tx.send(full);
        }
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
