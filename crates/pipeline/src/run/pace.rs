//! Replay at a multiple of recording speed (`grapple identify --pace FACTOR`, like
//! `ros2 bag play --rate`): the identifying loop holds each aligned sample back until its
//! recording time is due on the wall clock, so a viewer fed with `--rerun spawn | connect`
//! sees the run arrive as it would live (docs/design.md section 7, "What the viewer
//! shows"). Pacing only waits: the samples, their order and every result are those of an
//! unpaced run.

use std::time::{Duration, Instant};

/// A replay speed: recording seconds per wall-clock second (1 = as recorded, 10 = ten
/// times as fast, 0.5 = half speed); finite and above 0 by construction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pace(f64);

/// Why a pacing factor was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PaceError {
    /// Not a number at all.
    #[error("must be a number (times recording speed, 1 = as recorded), got `{0}`")]
    NotANumber(String),
    /// Zero, negative, infinite or NaN.
    #[error("must be a finite number above 0 (times recording speed, 1 = as recorded), got {0}")]
    OutOfRange(f64),
}

impl Pace {
    /// The pace `factor` times recording speed; an error unless it is finite and above 0.
    pub fn new(factor: f64) -> Result<Self, PaceError> {
        if factor.is_finite() && factor > 0.0 {
            Ok(Self(factor))
        } else {
            Err(PaceError::OutOfRange(factor))
        }
    }

    /// Recording seconds per wall-clock second.
    pub fn factor(self) -> f64 {
        self.0
    }

    /// Wall-clock time from the first sample (recording time `start`, s) until the one at
    /// recording time `t` (s) is due: (t - start) / factor; zero for a sample at or
    /// before `start`, and for one so far ahead that the wait is no `Duration`.
    pub fn due_after(self, start: f64, t: f64) -> Duration {
        Duration::try_from_secs_f64((t - start) / self.0).unwrap_or(Duration::ZERO)
    }
}

impl std::str::FromStr for Pace {
    type Err = PaceError;

    /// A factor such as `1`, `10` or `0.5` (the `--pace` value).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let factor: f64 = s
            .trim()
            .parse()
            .map_err(|_| PaceError::NotANumber(s.to_string()))?;
        Self::new(factor)
    }
}

/// Holds samples back to a [`Pace`]: the first sample fixes the origin (its recording
/// time and the wall clock then); each later one waits until its time is due.
#[derive(Debug, Clone)]
pub(crate) struct Pacer {
    pace: Pace,
    origin: Option<(Instant, f64)>,
}

impl Pacer {
    /// A pacer at `pace` with no sample seen yet.
    pub(crate) fn new(pace: Pace) -> Self {
        Self { pace, origin: None }
    }

    /// Sleeps until the sample at recording time `t` (s, aligned time) is due: not before
    /// wall time (t - t_first) / factor after the first sample was.
    pub(crate) fn wait(&mut self, t: f64) {
        let (since, start) = *self.origin.get_or_insert_with(|| (Instant::now(), t));
        let due = since + self.pace.due_after(start, t);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_finite_factors_above_zero_are_paces() {
        assert_eq!("2.5".parse::<Pace>().map(Pace::factor), Ok(2.5));
        assert_eq!(" 1 ".parse::<Pace>().map(Pace::factor), Ok(1.0));
        for bad in ["0", "-1", "inf", "NaN", "-0"] {
            assert!(
                matches!(bad.parse::<Pace>(), Err(PaceError::OutOfRange(_))),
                "{bad}"
            );
        }
        let e = "fast".parse::<Pace>().unwrap_err();
        assert_eq!(e, PaceError::NotANumber("fast".into()));
        assert!(e.to_string().contains("`fast`"), "{e}");
        assert!(Pace::new(0.0).unwrap_err().to_string().contains("above 0"),);
    }

    #[test]
    fn a_sample_is_due_its_recording_time_over_the_factor_after_the_first() {
        let p = Pace::new(4.0).unwrap();
        assert_eq!(p.due_after(10.0, 12.0), Duration::from_millis(500));
        assert_eq!(p.due_after(10.0, 10.0), Duration::ZERO);
        // Before the first sample, or no time at all: no wait, no panic.
        assert_eq!(p.due_after(10.0, 9.0), Duration::ZERO);
        assert_eq!(p.due_after(0.0, f64::NAN), Duration::ZERO);
        let slow = Pace::new(1e-300).unwrap();
        assert_eq!(slow.due_after(0.0, 1e10), Duration::ZERO);
    }

    #[test]
    fn the_pacer_holds_samples_back_until_they_are_due() {
        // 0.3 s of recording at 3x: at least 0.1 s of wall time, and the first sample at
        // once.
        let mut pacer = Pacer::new(Pace::new(3.0).unwrap());
        let start = Instant::now();
        pacer.wait(5.0);
        assert!(start.elapsed() < Duration::from_millis(50));
        for k in 1..=30 {
            pacer.wait(5.0 + 0.01 * f64::from(k));
        }
        let took = start.elapsed();
        assert!(took >= Duration::from_millis(100), "{took:?}");
        assert!(took < Duration::from_secs(2), "{took:?}");
    }
}
