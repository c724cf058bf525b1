//! One role's bounded buffers: the reorder window, the released history the timeline
//! interpolates in, and the raw wrench samples not yet handed over. See docs/design.md section 17.

use super::report::{AlignReport, EventKind};
use grapple_physics::telemetry::{BaseState, Role, Wrench};
use nalgebra::DVector;
use std::collections::VecDeque;
use std::collections::vec_deque::Drain;

/// Joint vector pairs a role keeps for reuse (see [`RoleStream::joints`]): a steady stream
/// frees about one pair per sample it takes, so a few suffice.
const SPARE_JOINTS: usize = 8;

/// A role's value at one time, joints already in model order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Value {
    Base(BaseState),
    Joints(DVector<f64>, DVector<f64>),
    Wrench(Wrench),
}

impl Value {
    /// Linear interpolation (slerp for the orientation), `a` in [0, 1].
    pub fn lerp(&self, other: &Value, a: f64) -> Value {
        match (self, other) {
            (Value::Base(x), Value::Base(y)) => Value::Base(BaseState {
                position: x.position.lerp(&y.position, a),
                orientation: x
                    .orientation
                    .try_slerp(&y.orientation, a, 1e-12)
                    .unwrap_or(x.orientation),
                linear_velocity: x.linear_velocity.lerp(&y.linear_velocity, a),
                angular_velocity: x.angular_velocity.lerp(&y.angular_velocity, a),
            }),
            (Value::Joints(p0, v0), Value::Joints(p1, v1)) if p0.len() == p1.len() => {
                Value::Joints(p0.lerp(p1, a), v0.lerp(v1, a))
            }
            (Value::Wrench(x), Value::Wrench(y)) => Value::Wrench(Wrench {
                force: x.force.lerp(&y.force, a),
                torque: x.torque.lerp(&y.torque, a),
            }),
            _ => self.clone(),
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Value::Base(b) => {
                b.position
                    .iter()
                    .chain(b.orientation.coords.iter())
                    .all(|x| x.is_finite())
                    && b.linear_velocity
                        .iter()
                        .chain(b.angular_velocity.iter())
                        .all(|x| x.is_finite())
            }
            Value::Joints(p, v) => p.iter().chain(v.iter()).all(|x| x.is_finite()),
            Value::Wrench(w) => w.force.iter().chain(w.torque.iter()).all(|x| x.is_finite()),
        }
    }
}

/// A released sample.
#[derive(Debug, Clone)]
pub(crate) struct Stamped {
    pub t: u64,
    pub seg: u32,
    pub v: Value,
}

/// Where a timeline point falls in a role's data.
pub(crate) enum Bracket<'a> {
    /// Between two samples of one segment (`a` in [0, 1]).
    Inside(&'a Stamped, &'a Stamped, f64),
    /// Not coverable without extrapolating or bridging a gap.
    Outside(&'static str),
    /// Not known yet: the role has not reached `t`.
    Pending,
}

/// One role's buffers.
#[derive(Debug)]
pub(crate) struct RoleStream {
    pub role: Role,
    /// Samples not yet released, sorted by time (nearly always appended at the back).
    reorder: VecDeque<(u64, Value)>,
    newest: Option<u64>,
    released: Option<u64>,
    pub history: VecDeque<Stamped>,
    pub raw: VecDeque<(u64, Wrench)>,
    seg: u32,
    spacings: Vec<u64>,
    pub period_ns: Option<u64>,
    window_ns: u64,
    gap_factor: f64,
    max_raw: usize,
    /// A hole in the input (a lost chunk) after this time: the next sample past it starts
    /// a new segment; the text says what was lost.
    hole: Option<(u64, String)>,
    /// Joint vectors of pruned samples, for the next ones (at most [`SPARE_JOINTS`]).
    spare: Vec<(DVector<f64>, DVector<f64>)>,
}

impl RoleStream {
    pub fn new(role: Role, window_ns: u64, gap_factor: f64, max_raw: usize) -> Self {
        Self {
            role,
            reorder: VecDeque::new(),
            newest: None,
            released: None,
            history: VecDeque::new(),
            raw: VecDeque::new(),
            seg: 0,
            spacings: Vec::new(),
            period_ns: None,
            window_ns,
            gap_factor,
            max_raw,
            hole: None,
            spare: Vec::new(),
        }
    }

    /// A joint value in model order: `position[perm[k]]` and `velocity[perm[k]]` at `k`
    /// (NaN where a message has no such entry; rad and rad/s), in the vectors of a sample
    /// pruned before when there is one of that length (no allocation per sample).
    pub fn joints(
        &mut self,
        perm: &[usize],
        position: &DVector<f64>,
        velocity: &DVector<f64>,
    ) -> Value {
        let n = perm.len();
        let (mut p, mut v) = match self.spare.pop() {
            Some((p, v)) if p.len() == n && v.len() == n => (p, v),
            _ => (DVector::zeros(n), DVector::zeros(n)),
        };
        for (k, (p, v)) in perm.iter().zip(p.iter_mut().zip(v.iter_mut())) {
            *p = position.get(*k).copied().unwrap_or(f64::NAN);
            *v = velocity.get(*k).copied().unwrap_or(f64::NAN);
        }
        Value::Joints(p, v)
    }

    /// Keeps a joint value's vectors for [`RoleStream::joints`] (up to [`SPARE_JOINTS`]).
    fn recycle(&mut self, value: Value) {
        if let Value::Joints(p, v) = value
            && self.spare.len() < SPARE_JOINTS
        {
            self.spare.push((p, v));
        }
    }

    /// Marks a hole in the input after the newest sample pushed so far (`what`: the lost
    /// chunk): the samples either side are not bridged.
    pub fn mark_hole(&mut self, what: &str) {
        if let Some(n) = self.newest {
            self.hole = Some((n, what.to_string()));
        }
    }

    /// Accepts a sample into the reorder window (the engine releases it later).
    pub fn push(&mut self, t: u64, v: Value, rep: &mut AlignReport) {
        let role = self.role;
        rep.role_mut(role).received += 1;
        if !v.is_finite() {
            rep.record(EventKind::NonFinite, role, t, "NaN or Inf component");
            self.recycle(v);
            return;
        }
        if let Some(r) = self.released {
            if t == r {
                rep.record(
                    EventKind::Duplicate,
                    role,
                    t,
                    "same time as a released sample",
                );
                self.recycle(v);
                return;
            }
            if t < r {
                rep.record_with(EventKind::Late, role, t, || {
                    format!("{} ns behind the reorder window", r - t)
                });
                self.recycle(v);
                return;
            }
        }
        // Sorted: in-order data lands at the back after one comparison.
        let at = match self.reorder.back() {
            Some((b, _)) if *b < t => self.reorder.len(),
            _ => self.reorder.partition_point(|(s, _)| *s < t),
        };
        if self.reorder.get(at).is_some_and(|(s, _)| *s == t) {
            rep.record(
                EventKind::Duplicate,
                role,
                t,
                "same time as a buffered sample",
            );
            self.recycle(v);
            return;
        }
        if let Some(n) = self.newest
            && t < n
        {
            rep.record_with(EventKind::Reordered, role, t, || {
                format!("{} ns before the newest", n - t)
            });
        }
        self.reorder.insert(at, (t, v));
        self.newest = Some(self.newest.map_or(t, |n| n.max(t)));
    }

    /// Newest time pushed.
    pub fn newest(&self) -> Option<u64> {
        self.newest
    }

    /// Releases every buffered sample with time `<= upto`, appending the released times
    /// to `out`; returns how many were released.
    pub fn release(&mut self, upto: u64, rep: &mut AlignReport, out: &mut Vec<u64>) -> usize {
        let before = out.len();
        while self.reorder.front().is_some_and(|(t, _)| *t <= upto)
            && let Some((t, v)) = self.reorder.pop_front()
        {
            let seg_before = self.seg;
            if let Some(prev) = self.released {
                let dt = t - prev;
                if self.period_ns.is_none() {
                    self.spacings.push(dt);
                    if self.spacings.len() >= 16 {
                        self.spacings.sort_unstable();
                        self.period_ns = Some(self.spacings[8].max(1));
                        rep.role_mut(self.role).period_s = self.period_ns.map(|p| p as f64 * 1e-9);
                        self.spacings = Vec::new();
                    }
                }
                let hole = match &self.hole {
                    Some((h, what)) if prev <= *h && t > *h => Some(what.clone()),
                    _ => None,
                };
                if hole.is_some() {
                    self.hole = None;
                }
                let long = self
                    .period_ns
                    .is_some_and(|p| dt as f64 > self.gap_factor * p as f64);
                if long || hole.is_some() {
                    self.seg += 1;
                    let detail = || match &hole {
                        Some(what) => {
                            format!("{:.6} s without samples ({what})", dt as f64 * 1e-9)
                        }
                        None => format!("{:.6} s without samples", dt as f64 * 1e-9),
                    };
                    rep.record_with(EventKind::Gap, self.role, prev, detail);
                }
            }
            let gap = self.seg != seg_before;
            self.released = Some(t);
            rep.role_mut(self.role).accept(t, gap);
            if let Value::Wrench(w) = &v {
                if self.raw.len() >= self.max_raw {
                    rep.record(EventKind::RawOverflow, self.role, t, "raw buffer full");
                } else {
                    self.raw.push_back((t, *w));
                }
            }
            self.history.push_back(Stamped {
                t,
                seg: self.seg,
                v,
            });
            out.push(t);
        }
        out.len() - before
    }

    /// Samples held in all buffers.
    pub fn len(&self) -> usize {
        self.reorder.len() + self.history.len() + self.raw.len()
    }

    /// Latest released time.
    pub fn last_released(&self) -> Option<u64> {
        self.released
    }

    /// How long past `t` the role may stay silent before `t` is given up on, ns.
    pub fn patience_ns(&self) -> u64 {
        let gap = self
            .period_ns
            .map_or(1_000_000_000, |p| (self.gap_factor * p as f64) as u64);
        gap.saturating_add(self.window_ns)
    }

    /// Where `t` falls; `finished` says no more data will come.
    pub fn bracket(&self, t: u64, finished: bool, now: u64) -> Bracket<'_> {
        let idx = self.history.partition_point(|s| s.t < t);
        let Some(hi) = self.history.get(idx) else {
            if finished || now.saturating_sub(t) > self.patience_ns() {
                return Bracket::Outside("no sample after t (end of data or stalled)");
            }
            return Bracket::Pending;
        };
        if hi.t == t {
            return Bracket::Inside(hi, hi, 0.0);
        }
        let Some(lo) = idx.checked_sub(1).and_then(|i| self.history.get(i)) else {
            return Bracket::Outside("no sample before t");
        };
        if lo.seg != hi.seg {
            return Bracket::Outside("t falls in a gap");
        }
        Bracket::Inside(lo, hi, (t - lo.t) as f64 / (hi.t - lo.t) as f64)
    }

    /// Segment id of the sample at or before `t`.
    pub fn seg_at(&self, t: u64) -> u32 {
        let idx = self.history.partition_point(|s| s.t <= t);
        idx.checked_sub(1)
            .and_then(|i| self.history.get(i))
            .map_or(self.seg, |s| s.seg)
    }

    /// Drops history no later point needs (keeps the last sample `<= t`); their joint
    /// vectors are kept for reuse.
    pub fn prune(&mut self, t: u64) {
        while self.history.len() >= 2 && self.history[1].t <= t {
            if let Some(s) = self.history.pop_front() {
                self.recycle(s.v);
            }
        }
    }

    /// Takes the raw wrench samples with time `<= t`: they leave the buffer even when the
    /// iterator is dropped unread.
    pub fn take_raw(&mut self, t: u64) -> Drain<'_, (u64, Wrench)> {
        let n = self.raw.partition_point(|(s, _)| *s <= t);
        self.raw.drain(..n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(v: &Value) -> (Vec<f64>, Vec<f64>) {
        match v {
            Value::Joints(p, v) => (p.iter().copied().collect(), v.iter().copied().collect()),
            _ => panic!("not joints"),
        }
    }

    /// Values built in recycled vectors are the message's entries in `perm` order, NaN
    /// where it has none, whatever the vectors held; the spare vectors stay few.
    #[test]
    fn joints_in_recycled_vectors_are_the_messages_own() {
        let mut s = RoleStream::new(Role::Joints, 0, 5.0, 10);
        let mut rep = AlignReport::default();
        let mut out = Vec::new();
        for k in 0..40u64 {
            let n = 2 + (k / 10) as usize;
            let q = DVector::from_fn(n + 1, |i, _| (k * 10 + i as u64) as f64);
            let dq = DVector::from_fn(n, |i, _| -((k * 10 + i as u64) as f64));
            let perm: Vec<usize> = (0..n).rev().collect();
            let v = s.joints(&perm, &q, &dq);
            let want_q: Vec<f64> = perm.iter().map(|&i| q[i]).collect();
            let want_dq: Vec<f64> = perm.iter().map(|&i| dq[i]).collect();
            assert_eq!(pair(&v), (want_q, want_dq), "sample {k}");
            let missing = s.joints(&[n + 5], &q, &dq);
            assert!(pair(&missing).0[0].is_nan() && !missing.is_finite());
            s.push(k, missing, &mut rep);
            s.push(k, v, &mut rep);
            s.release(k, &mut rep, &mut out);
            s.prune(k);
            assert!(s.spare.len() <= SPARE_JOINTS);
        }
        assert_eq!(s.history.len(), 1);
        assert_eq!(rep.count(Role::Joints, EventKind::NonFinite), 40);
    }
}
