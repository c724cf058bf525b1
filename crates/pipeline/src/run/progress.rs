//! The progress bar of one identification on a terminal: recording time done of the
//! total, the rate in recording seconds per wall second, and the time left.

use indicatif::{ProgressBar, ProgressState, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Wall time between two updates of the bar (the loop asks once per batch of samples).
const UPDATE_EVERY: Duration = Duration::from_millis(100);

/// Progress of a run in recording time; hidden unless asked for and stderr is a terminal.
pub struct Progress {
    bar: Option<ProgressBar>,
    /// Aligned time the bar counts from, s.
    origin: f64,
    last_update: Instant,
}

/// Writes `ms` milliseconds as seconds with one decimal.
fn seconds(ms: u64) -> String {
    format!("{:.1}", ms as f64 * 1e-3)
}

impl Progress {
    /// A bar for the aligned time from `origin` on, `total` seconds of it when known.
    /// Shown only when `show` and stderr is a terminal.
    pub fn new(show: bool, name: &str, origin: f64, total: Option<f64>) -> Self {
        let bar = (show && std::io::stderr().is_terminal()).then(|| bar(name, total));
        Self {
            bar,
            origin,
            last_update: Instant::now(),
        }
    }

    /// The run has reached aligned time `t`, s. Redraws at most every [`UPDATE_EVERY`].
    pub fn at(&mut self, t: f64) {
        let Some(bar) = &self.bar else { return };
        let now = Instant::now();
        if now.duration_since(self.last_update) < UPDATE_EVERY {
            return;
        }
        self.last_update = now;
        let ms = ((t - self.origin).max(0.0) * 1e3) as u64;
        bar.set_position(bar.length().map_or(ms, |len| ms.min(len)));
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// The bar: position and length in milliseconds of recording time.
fn bar(name: &str, total: Option<f64>) -> ProgressBar {
    let done = |s: &ProgressState, w: &mut dyn std::fmt::Write| {
        let _ = match s.len() {
            Some(len) => write!(w, "{} / {} s", seconds(s.pos()), seconds(len)),
            None => write!(w, "{} s", seconds(s.pos())),
        };
    };
    let rate = |s: &ProgressState, w: &mut dyn std::fmt::Write| {
        let _ = write!(w, "{:.1} s/s", s.per_sec() * 1e-3);
    };
    let (pb, template) = match total {
        Some(total) if total > 0.0 => (
            ProgressBar::new((total * 1e3) as u64),
            "{msg} [{bar:30}] {done} of recording, {rate}, ETA {eta}",
        ),
        _ => (
            ProgressBar::new_spinner(),
            "{msg} {spinner} {done} of recording, {rate}",
        ),
    };
    if let Ok(style) = ProgressStyle::with_template(template) {
        pb.set_style(
            style
                .with_key("done", done)
                .with_key("rate", rate)
                .progress_chars("=> "),
        );
    }
    pb.set_message(format!("identify {name}"));
    pb
}
