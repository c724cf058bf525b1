//! The streaming aligner: push samples, pull aligned samples. See docs/design.md section 17.

use super::buffer::{Bracket, RoleStream, Value};
use super::report::{AlignReport, EventKind};
use super::{AlignConfig, AlignedSample, TimedWrench};
use grapple_physics::telemetry::{BaseState, Payload, Role, Sample, Wrench};
use nalgebra::DVector;
use std::collections::{BTreeMap, VecDeque};

/// A joint of the model that a joint-state message does not name, or names twice.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
enum MissingJoint {
    #[error("no joint `{0}`")]
    Missing(String),
    #[error("joint `{0}` named twice")]
    Twice(String),
}

/// Streaming aligner over the four sensor roles (see the module docs).
#[derive(Debug)]
pub struct Aligner {
    config: AlignConfig,
    joint_names: Vec<String>,
    recording_names: Option<Vec<String>>,
    perm: Option<(Vec<String>, Vec<usize>)>,
    streams: Vec<RoleStream>,
    timeline: VecDeque<u64>,
    next_fixed: Option<u64>,
    origin: Option<u64>,
    last_segs: Option<[u32; 4]>,
    skipped: bool,
    segment: usize,
    ready: VecDeque<AlignedSample>,
    report: AlignReport,
    finished: bool,
    window_ns: u64,
    /// Scratch for the times one release hands over.
    released: Vec<u64>,
}

fn index(role: Role) -> Option<usize> {
    Role::SENSORS.iter().position(|r| *r == role)
}

impl Aligner {
    /// A new aligner; `joint_names` are the model's joints in chain order (empty: keep the
    /// recording's order).
    pub fn new(config: AlignConfig, joint_names: Vec<String>) -> Self {
        let window = (config.reorder_window_s.max(0.0) * 1e9) as u64;
        let streams = Role::SENSORS
            .iter()
            .map(|r| RoleStream::new(*r, window, config.max_gap_periods, config.max_raw))
            .collect();
        let report = AlignReport {
            max_events: config.max_events,
            ..Default::default()
        };
        Self {
            config,
            joint_names,
            recording_names: None,
            perm: None,
            streams,
            timeline: VecDeque::new(),
            next_fixed: None,
            origin: None,
            last_segs: None,
            skipped: false,
            segment: 0,
            ready: VecDeque::new(),
            report,
            finished: false,
            window_ns: window,
            released: Vec::new(),
        }
    }

    /// The recording's joint names in model chain order (from the mapping file).
    pub fn with_recording_joint_names(mut self, names: Vec<String>) -> Self {
        self.recording_names = Some(names);
        self
    }

    /// Topic names to quote in the report.
    pub fn with_topics(mut self, topics: BTreeMap<Role, String>) -> Self {
        self.report.topics = topics;
        self
    }

    /// The report so far.
    pub fn report(&self) -> &AlignReport {
        &self.report
    }

    /// Mutable report (the pipeline adds reader notes).
    pub fn report_mut(&mut self) -> &mut AlignReport {
        &mut self.report
    }

    /// Pushes a sample using its header stamp as its time.
    pub fn push_sample(&mut self, s: &Sample) {
        self.push(s.channel.role, s.stamp_ns, &s.payload);
    }

    /// Pushes one sample of `role` at `time_ns` (offset-corrected, ns since the epoch).
    /// Payloads that do not fit the role, and the object-inertia role, are ignored.
    pub fn push(&mut self, role: Role, time_ns: u64, payload: &Payload) {
        let Some(i) = index(role) else { return };
        if self.finished {
            return;
        }
        let value = match (role, payload) {
            (Role::Base, Payload::Base(b)) => Value::Base(*b),
            (Role::Wrist | Role::Contact, Payload::Wrench(w)) => Value::Wrench(*w),
            (Role::Joints, Payload::Joints(j)) => {
                if let Err(missing) = self.remap(&j.names) {
                    self.report
                        .record(EventKind::JointNames, role, time_ns, missing.to_string());
                    return;
                }
                let perm = self.perm.as_ref().map_or(&[][..], |(_, p)| p.as_slice());
                self.streams[i].joints(perm, &j.position, &j.velocity)
            }
            _ => return,
        };
        self.streams[i].push(time_ns, value, &mut self.report);
        let newest = self
            .streams
            .iter()
            .filter_map(RoleStream::newest)
            .max()
            .unwrap_or(0);
        let upto = newest.saturating_sub(self.window_ns);
        if self.release_all(upto) {
            self.process();
        }
    }

    /// Releases every stream up to `upto` and feeds the base's times to the timeline;
    /// true when anything was released.
    fn release_all(&mut self, upto: u64) -> bool {
        let mut any = false;
        for k in 0..self.streams.len() {
            self.released.clear();
            let n = self.streams[k].release(upto, &mut self.report, &mut self.released);
            any |= n > 0;
            if Role::SENSORS[k] == Role::Base {
                if self.config.period_s.is_none() {
                    self.timeline.extend(self.released.iter().copied());
                } else if self.next_fixed.is_none() {
                    self.next_fixed = self.released.first().copied();
                }
            }
        }
        any
    }

    /// Sets `perm` to the model-order indices into a message's names; an error naming a
    /// missing joint. The permutation is cached for the last name list seen.
    fn remap(&mut self, names: &[String]) -> Result<(), MissingJoint> {
        if self
            .perm
            .as_ref()
            .is_some_and(|(n, _)| n.as_slice() == names)
        {
            return Ok(());
        }
        let wanted = self.recording_names.as_ref().unwrap_or(&self.joint_names);
        let named = |n: &String| names.iter().filter(|x| *x == n).count();
        let twice = if wanted.is_empty() {
            names.iter().find(|n| named(n) > 1)
        } else {
            wanted.iter().find(|n| named(n) > 1)
        };
        if let Some(n) = twice {
            return Err(MissingJoint::Twice(n.clone()));
        }
        let p: Vec<usize> = if wanted.is_empty() {
            (0..names.len()).collect()
        } else {
            wanted
                .iter()
                .map(|w| {
                    names
                        .iter()
                        .position(|n| n == w)
                        .ok_or_else(|| MissingJoint::Missing(w.clone()))
                })
                .collect::<Result<_, _>>()?
        };
        self.perm = Some((names.to_vec(), p));
        Ok(())
    }

    /// Samples held in the aligner's buffers (reorder windows, histories, raw wrenches,
    /// pending timeline points, ready output): bounded, independent of recording length.
    pub fn buffered(&self) -> usize {
        self.streams.iter().map(RoleStream::len).sum::<usize>()
            + self.timeline.len()
            + self.ready.len()
    }

    /// Marks a hole in the input (a chunk the reader skipped, described by `what`): in
    /// every role the samples pushed so far and those after are not bridged (a gap, a new
    /// segment).
    pub fn mark_hole(&mut self, what: &str) {
        for s in &mut self.streams {
            s.mark_hole(what);
        }
    }

    /// Next ready aligned sample, if any.
    pub fn pop(&mut self) -> Option<AlignedSample> {
        self.ready.pop_front()
    }

    /// Ends the input: releases the reorder windows and decides every remaining point.
    pub fn finish(&mut self) {
        if self.finished {
            return;
        }
        self.release_all(u64::MAX);
        self.finished = true;
        self.process();
        self.report.segments = if self.report.emitted > 0 {
            self.segment as u64 + 1
        } else {
            0
        };
    }

    fn next_point(&self) -> Option<u64> {
        match self.config.period_s {
            None => self.timeline.front().copied(),
            Some(_) => {
                let t = self.next_fixed?;
                let past_end = self.streams[0].last_released().is_none_or(|e| t > e);
                (!(self.finished && past_end)).then_some(t)
            }
        }
    }

    fn advance(&mut self) {
        match self.config.period_s {
            None => {
                self.timeline.pop_front();
            }
            Some(p) => {
                let step = ((p.max(1e-9)) * 1e9).round() as u64;
                self.next_fixed = self.next_fixed.and_then(|t| t.checked_add(step.max(1)));
            }
        }
    }

    fn process(&mut self) {
        let now = self
            .streams
            .iter()
            .filter_map(RoleStream::last_released)
            .max()
            .unwrap_or(0);
        while let Some(t) = self.next_point() {
            // Each role's value at `t`, in `Role::SENSORS` order.
            let mut values: [Option<Value>; 4] = [const { None }; 4];
            let mut outside = Vec::new();
            for (s, value) in self.streams.iter().zip(&mut values) {
                match s.bracket(t, self.finished, now) {
                    Bracket::Pending => return,
                    Bracket::Outside(why) => outside.push((s.role, why)),
                    Bracket::Inside(lo, hi, a) => *value = Some(lo.v.lerp(&hi.v, a)),
                }
            }
            if outside.is_empty() {
                let segs = [0, 1, 2, 3].map(|i| self.streams[i].seg_at(t));
                if self.last_segs.is_some_and(|l| l != segs)
                    || (self.skipped && self.last_segs.is_some())
                {
                    self.segment += 1;
                }
                self.last_segs = Some(segs);
                self.skipped = false;
                self.emit(t, values);
            } else {
                // The raw wrenches up to a skipped point go with it.
                for i in 2..4 {
                    self.streams[i].take_raw(t);
                }
                self.skipped = true;
                for (role, why) in outside {
                    self.report.record(EventKind::Skipped, role, t, why);
                }
            }
            for s in &mut self.streams {
                s.prune(t);
            }
            self.advance();
        }
    }

    /// Emits the aligned sample at `t` from the roles' `values` (in `Role::SENSORS` order)
    /// and the raw wrist and contact wrenches up to `t`, which it takes.
    fn emit(&mut self, t: u64, values: [Option<Value>; 4]) {
        let origin = *self.origin.get_or_insert(t);
        let secs = |x: u64| (x as i128 - origin as i128) as f64 * 1e-9;
        let zero = Wrench {
            force: nalgebra::Vector3::zeros(),
            torque: nalgebra::Vector3::zeros(),
        };
        let mut base = BaseState::at_rest();
        let (mut jp, mut jv) = (DVector::zeros(0), DVector::zeros(0));
        let mut wrenches = [zero; 2];
        let mut n_wrenches = 0;
        for v in values.into_iter().flatten() {
            match v {
                Value::Base(b) => base = b,
                Value::Joints(p, v) => (jp, jv) = (p, v),
                Value::Wrench(w) => {
                    if let Some(slot) = wrenches.get_mut(n_wrenches) {
                        *slot = w;
                    }
                    n_wrenches += 1;
                }
            }
        }
        let mut timed = |i: usize| -> Vec<TimedWrench> {
            self.streams[i]
                .take_raw(t)
                .map(|(s, w)| TimedWrench {
                    t: secs(s),
                    wrench: w,
                })
                .collect()
        };
        let (raw_wrist, raw_contact) = (timed(2), timed(3));
        self.report.emitted += 1;
        self.ready.push_back(AlignedSample {
            t: secs(t),
            time_ns: t,
            segment: self.segment,
            base,
            joint_position: jp,
            joint_velocity: jv,
            wrist: wrenches[0],
            contact: wrenches[1],
            raw_wrist,
            raw_contact,
        });
    }
}
