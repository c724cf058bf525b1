//! Verdict lanes without flapping: the physical verdict of each lane (method x estimator)
//! and the conditioning verdict of each method change in the event log only once the new
//! verdict has held for [`VERDICT_DWELL`] s of recording time (a minimum dwell time).
//!
//! The rule: a lane's first verdict is its state. A raw change starts a run of the new
//! verdict; when that run reaches [`VERDICT_DWELL`] s and its verdict differs from the
//! state, it becomes the state and is reported, stamped at the time the run began. A run
//! that ends sooner is not reported. Every reported run held at least the dwell time, so two
//! reports of one lane are at least [`VERDICT_DWELL`] s apart. Every raw change is still
//! kept ([`Output::Raw`], one row of the Parquet `events` table each, with whether it was
//! reported and how long it held), and the per-window verdicts are in `estimates` and
//! `identifiability`.

/// How long a new verdict must hold before it is reported, s of recording time.
pub const VERDICT_DWELL: f64 = 10.0;

/// One raw change of a lane's verdict, known once the run it started has ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawChange {
    /// When the new verdict began (the first row with it), s.
    pub t: f64,
    /// The verdict before.
    pub from: bool,
    /// The new verdict.
    pub to: bool,
    /// How long it held: to the next raw change, or to the lane's last row, s.
    pub held: f64,
    /// Whether this change was reported (held at least the dwell time and changed the state).
    pub reported: bool,
}

/// What a row of a lane gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// The lane's first verdict, at its first row (time, verdict).
    Initial(f64, bool),
    /// The state changed: `to` began at `t` and has now held the dwell time; `raw` raw
    /// changes happened since the previous report (this one included).
    Report {
        /// When the new verdict began, s.
        t: f64,
        /// The new state.
        to: bool,
        /// Raw changes since the previous report or the start, this one included.
        raw: usize,
    },
    /// A raw change whose run has ended.
    Raw(RawChange),
}

#[derive(Debug, Clone, Copy)]
struct Run {
    verdict: bool,
    since: f64,
    /// The verdict before (none for the first run).
    from: Option<bool>,
    /// Whether this run has held the dwell time (or is the first run).
    resolved: bool,
    /// Whether this run was reported.
    reported: bool,
    last: f64,
}

/// The dwell filter of one verdict lane. Verdicts are booleans (`true`: physical, or
/// ill-conditioned; the caller names them).
#[derive(Debug, Clone)]
pub struct Dwell {
    dwell: f64,
    state: Option<bool>,
    run: Option<Run>,
    raw_since_report: usize,
}

impl Default for Dwell {
    /// A filter with [`VERDICT_DWELL`].
    fn default() -> Self {
        Self::new(VERDICT_DWELL)
    }
}

impl Dwell {
    /// A filter that reports a verdict once it has held `dwell` s.
    pub fn new(dwell: f64) -> Self {
        Self {
            dwell,
            state: None,
            run: None,
            raw_since_report: 0,
        }
    }

    /// The reported state (none before the first row).
    pub fn state(&self) -> Option<bool> {
        self.state
    }

    /// The lane's verdict at `t` (s, non-decreasing): what it gives, in time order of
    /// resolution (at most two outputs).
    pub fn push(&mut self, t: f64, verdict: bool) -> Vec<Output> {
        let mut out = Vec::new();
        let Some(run) = &mut self.run else {
            self.state = Some(verdict);
            self.run = Some(Run {
                verdict,
                since: t,
                from: None,
                resolved: true,
                reported: true,
                last: t,
            });
            out.push(Output::Initial(t, verdict));
            return out;
        };
        if run.verdict != verdict {
            out.extend(run.raw(t).map(Output::Raw));
            self.raw_since_report += 1;
            *run = Run {
                verdict,
                since: t,
                from: Some(run.verdict),
                resolved: false,
                reported: false,
                last: t,
            };
        }
        run.last = t;
        if !run.resolved && t - run.since >= self.dwell * (1.0 - 1e-12) {
            run.resolved = true;
            // A run back to the state that held the dwell time reports nothing.
            run.reported = self.state != Some(verdict);
            if run.reported {
                self.state = Some(verdict);
                out.push(Output::Report {
                    t: run.since,
                    to: verdict,
                    raw: self.raw_since_report,
                });
                self.raw_since_report = 0;
            }
        }
        out
    }

    /// The end of the lane: the raw change of the last run, if it was one.
    pub fn finish(&mut self) -> Option<RawChange> {
        let run = self.run.take()?;
        let last = run.last;
        run.raw(last)
    }
}

impl Run {
    /// The raw change this run was (none for the first run), ended at `end`.
    fn raw(&self, end: f64) -> Option<RawChange> {
        self.from.map(|from| RawChange {
            t: self.since,
            from,
            to: self.verdict,
            held: end - self.since,
            reported: self.reported,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feeds `(t, verdict)` rows and returns the reports and the raw changes.
    fn feed(rows: &[(f64, bool)]) -> (Vec<(f64, bool, usize)>, Vec<RawChange>) {
        let mut d = Dwell::new(10.0);
        let (mut reports, mut raw) = (Vec::new(), Vec::new());
        for &(t, v) in rows {
            for o in d.push(t, v) {
                match o {
                    Output::Report { t, to, raw: n } => reports.push((t, to, n)),
                    Output::Raw(r) => raw.push(r),
                    Output::Initial(..) => {}
                }
            }
        }
        raw.extend(d.finish());
        (reports, raw)
    }

    #[test]
    fn flapping_is_not_reported_and_every_raw_change_is_kept() {
        // Bad for 5 s, then alternating every 0.5 s until 30 s, then good to 50 s.
        let rows: Vec<(f64, bool)> = (0..=500)
            .map(|i| {
                let v = if i < 50 {
                    false
                } else if i < 300 {
                    ((i - 50) / 5) % 2 == 0
                } else {
                    true
                };
                (f64::from(i) * 0.1, v)
            })
            .collect();
        let (reports, raw) = feed(&rows);
        // The good stretch began at 30 s and held 10 s at 40 s: one report, stamped 30 s.
        assert_eq!(reports.len(), 1, "{reports:?}");
        assert!((reports[0].0 - 30.0).abs() < 1e-9, "{reports:?}");
        assert!(reports[0].1);
        assert_eq!(reports[0].2, raw.len());
        // Raw changes: 5.0, 5.5, ..., 30.0 s (51 of them), each kept once, in order.
        assert_eq!(raw.len(), 51);
        assert!(raw.windows(2).all(|w| w[0].t < w[1].t));
        assert_eq!(raw.iter().filter(|r| r.reported).count(), 1);
        assert!(raw[..50].iter().all(|r| (r.held - 0.5).abs() < 1e-9));
        assert!((raw[50].held - 20.0).abs() < 1e-9);
    }

    #[test]
    fn reports_are_at_least_the_dwell_apart() {
        // Runs of 10, 3, 12, 9.9 and 15 s.
        let mut rows = Vec::new();
        let mut t = 0.0;
        for (len, v) in [
            (10.0, true),
            (3.0, false),
            (12.0, true),
            (9.9, false),
            (15.0, true),
        ] {
            let end: f64 = t + len;
            while t < end - 1e-9 {
                rows.push((t, v));
                t += 0.1;
            }
        }
        let (reports, raw) = feed(&rows);
        assert!(reports.is_empty(), "{reports:?}");
        assert_eq!(raw.len(), 4);
        let (reports, _) = feed(&rows.iter().map(|&(t, v)| (t, !v)).collect::<Vec<_>>());
        assert!(reports.is_empty());
        // A lane that changes once and holds it: reported at the change's time.
        let rows: Vec<(f64, bool)> = (0..300).map(|i| (f64::from(i) * 0.1, i >= 50)).collect();
        let (reports, raw) = feed(&rows);
        assert_eq!(reports.len(), 1);
        assert!((reports[0].0 - 5.0).abs() < 1e-9);
        assert_eq!(raw.len(), 1);
        assert!(raw[0].reported);
        for w in reports.windows(2) {
            assert!(w[1].0 - w[0].0 >= 10.0);
        }
    }
}
