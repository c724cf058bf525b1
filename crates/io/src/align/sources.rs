//! Base-state sources other than one Odometry topic, and sensor frames: turns poses,
//! twists, TF transforms and IMU samples into the `BaseState` samples the aligner takes,
//! and moves a wrench reported in a sensor frame into the link or object frame.
//! See docs/design.md section 18.
//!
//! * PoseStamped + TwistStamped: each pose is paired with the twist at its time (linear
//!   interpolation between the two nearest twists, exact at a twist's own stamp). The twist
//!   is taken in the base frame when its `frame_id` is the base frame (REP 105) or empty,
//!   rotated into it when its `frame_id` is the pose's (world) frame, and refused otherwise.
//! * TF: the world -> base chain is composed at the stamps of the chain's lowest dynamic
//!   edge (the other dynamic edges interpolated, static edges as they are); the body rate
//!   comes from an Imu (rotated from the Imu's frame into the base frame by TF), or its
//!   attitude from the Imu when asked (refused when REP 145 marks it unavailable).
//! * What nothing records is differentiated: linear velocity `R^T dp/dt` and body rate
//!   `2 vec(q* dq/dt)` by a 13-point finite-difference stencil on the samples' own stamps
//!   (Fornberg weights; central inside, one-sided at the ends), which is exact to
//!   about 1e-12 for motions well below the sample rate, and passes noise through
//!   amplified (`1.28 / period` on white position noise inside, more at the ends). Reported in the run's notes.

use super::EventKind;
use crate::decode::{ImuSample, StampedPose, StampedTwist, Transform};
use crate::mapping::{AttitudeSource, BaseKind, BaseSpec};
use crate::tf::{Lookup, TfError, TfTree, body_frame};
use grapple_physics::telemetry::{BaseState, Wrench};
use nalgebra::{Isometry3, Quaternion, UnitQuaternion, Vector3, Vector4};
use std::collections::VecDeque;

/// Half-width of the differentiation stencil (samples each side): 13 points keep the
/// one-sided ends as exact as the centre (9 points: 5e-9 at the first and last samples).
const HALF: usize = 6;
/// Extra reorder window the aligner gets when the base is differentiated, s: covers the
/// stencil's lag (`HALF` samples) down to a 12 Hz base rate.
pub const LAG_S: f64 = 0.5;
/// A pose spacing longer than this many times the shortest nearby spacing is a gap the
/// differentiation stencil does not straddle (the aligner's `max_gap_periods` default).
const GAP_PERIODS: u64 = 5;
/// Pending TF stamps held while waiting for a chain to become connected before failing.
const MAX_PENDING: usize = 200;

/// Why the base state or a wrench frame cannot be made: one line naming topic or frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SourceError {
    /// A TF lookup failed.
    #[error("{what}: {source}")]
    Tf {
        /// What was looked up (`base pose world -> base_link`, `topic /wrist/wrench`).
        what: String,
        /// Cause.
        source: Box<TfError>,
    },
    /// A message has an unusable frame or field.
    #[error("topic `{topic}`: {reason}")]
    Topic {
        /// Topic.
        topic: String,
        /// What is wrong.
        reason: String,
    },
}

#[derive(Debug, Clone, Copy)]
struct Rate {
    t: u64,
    linear: Option<Vector3<f64>>,
    angular: Option<Vector3<f64>>,
    orientation: Option<UnitQuaternion<f64>>,
    /// Rotate linear/angular by the pose's R^T (given in the world frame).
    world: bool,
}

/// Topics of the source, for error messages.
#[derive(Debug, Clone, Default)]
pub struct SourceTopics {
    /// Twist or Imu topic.
    pub rate: String,
    /// TF topics.
    pub tf: String,
}

/// The assembler (see the module docs).
#[derive(Debug)]
pub struct Sources {
    spec: BaseSpec,
    topics: SourceTopics,
    tree: TfTree,
    poses: VecDeque<(u64, Vector3<f64>, UnitQuaternion<f64>)>,
    /// Index in `poses` of the next pose to emit.
    next: usize,
    rates: VecDeque<Rate>,
    pending: VecDeque<u64>,
    ready: VecDeque<(u64, BaseState)>,
    world: Option<String>,
    /// The base (body) frame: the mapping's, else taken from the file.
    base: Option<String>,
    /// Why `base` was taken from the file (`None`: the mapping named it, or not yet known).
    base_reason: Option<String>,
    imu_frame: Option<String>,
    finished: bool,
    /// Poses dropped since the last [`Sources::take_drops`]: why, and the pose's time
    /// (ns, file clock).
    drops: Vec<(EventKind, u64)>,
}

impl Sources {
    /// A new assembler for `spec`; `fixed` are named fixed frames beyond `/tf_static`
    /// (the model's, e.g. URDF fixed joints), in the same form as TF transforms.
    pub fn new(spec: BaseSpec, topics: SourceTopics, fixed: &[Transform]) -> Self {
        let mut tree = TfTree::default();
        for t in fixed {
            tree.add_static(t);
        }
        tree.sources = topics
            .tf
            .split(", ")
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        if !fixed.is_empty() {
            tree.sources.push("the model's frames".into());
        }
        let world = spec.world_frame.clone();
        let base = spec.base_frame.clone();
        Self {
            spec,
            topics,
            tree,
            poses: VecDeque::new(),
            next: 0,
            rates: VecDeque::new(),
            pending: VecDeque::new(),
            ready: VecDeque::new(),
            world,
            base,
            base_reason: None,
            imu_frame: None,
            finished: false,
            drops: Vec::new(),
        }
    }

    /// The base (body) frame, with the reason when it was taken from the file rather than
    /// the mapping (docs/design.md section 18); `None` while not known.
    pub fn base_frame(&self) -> Option<(&str, Option<&str>)> {
        Some((self.base.as_deref()?, self.base_reason.as_deref()))
    }

    fn base(&self) -> &str {
        self.base.as_deref().unwrap_or("")
    }

    /// The TF tree (for inspect and wrench frames).
    pub fn tree(&self) -> &TfTree {
        &self.tree
    }

    /// Which velocities are differentiated, in words (empty when none): for the notes.
    pub fn differentiated(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if self.diff_linear() {
            v.push("linear velocity");
        }
        if self.diff_angular() {
            v.push("angular velocity");
        }
        v
    }

    fn diff_linear(&self) -> bool {
        match self.spec.kind {
            BaseKind::Odometry => false,
            BaseKind::PoseTwist => self.spec.twist.is_none(),
            BaseKind::Tf => true,
        }
    }

    fn diff_angular(&self) -> bool {
        match self.spec.kind {
            BaseKind::Odometry => false,
            BaseKind::PoseTwist => self.spec.twist.is_none(),
            BaseKind::Tf => self.spec.imu.is_none(),
        }
    }

    fn uses_rates(&self) -> bool {
        !(self.diff_linear() && self.diff_angular()) || self.spec.attitude == AttitudeSource::Imu
    }

    /// Static transforms (from `/tf_static`).
    pub fn push_static(&mut self, ts: &[Transform]) {
        for t in ts {
            self.tree.add_static(t);
        }
    }

    /// Dynamic transforms (from `/tf`); `t_msg` is the message's time (used for
    /// transforms without a stamp).
    pub fn push_tf(&mut self, ts: &[Transform], t_msg: u64) -> Result<(), SourceError> {
        let mut added = Vec::new();
        for t in ts {
            let time = t.stamp_ns.unwrap_or(t_msg);
            if self.tree.add_dynamic(t, time) {
                added.push((t.child.as_str(), time));
            }
        }
        if self.base.is_none() {
            self.choose_tf_base()?;
        }
        for (child, time) in added {
            if self.is_driver(child) {
                self.pending.push_back(time);
            }
        }
        self.resolve_pending()?;
        self.emit();
        Ok(())
    }

    /// Takes the base frame from the TF tree when the mapping names none
    /// ([`body_frame`]); an error when the tree cannot tell.
    fn choose_tf_base(&mut self) -> Result<(), SourceError> {
        match body_frame(&self.tree, self.imu_frame.as_deref()) {
            Ok((f, why)) => {
                self.base_reason = Some(format!("from {}: {why}", self.topics.tf));
                self.base = Some(f);
                Ok(())
            }
            Err(c) if c.is_empty() => Ok(()),
            Err(c) => Err(SourceError::Topic {
                topic: self.topics.tf.clone(),
                reason: format!(
                    "cannot tell the base frame among the frames /tf moves: {}; set base_frame in [base_source]",
                    c.join(", ")
                ),
            }),
        }
    }

    /// True when `frame` is the lowest frame of the base's chain with a dynamic edge.
    fn is_driver(&self, frame: &str) -> bool {
        let mut cur = self.base().to_owned();
        for _ in 0..64 {
            if self.tree.is_dynamic_edge(&cur) {
                return cur == frame;
            }
            match self.tree.parent(&cur) {
                Some(p) => cur = p,
                None => return false,
            }
        }
        false
    }

    fn world_frame(&self) -> String {
        self.world
            .clone()
            .unwrap_or_else(|| self.tree.root(self.base()))
    }

    fn resolve_pending(&mut self) -> Result<(), SourceError> {
        while let Some(&t) = self.pending.front() {
            let world = self.world_frame();
            match self.tree.lookup(&world, self.base(), t) {
                Ok(Lookup::Found(iso)) => {
                    self.pending.pop_front();
                    self.poses
                        .push_back((t, iso.translation.vector, iso.rotation));
                    self.tree.prune(t);
                }
                Ok(Lookup::Pending) => break,
                Ok(Lookup::Before) => {
                    self.pending.pop_front();
                    self.drops.push((EventKind::BeforeTf, t));
                }
                Err(source) => {
                    if self.finished || self.pending.len() > MAX_PENDING {
                        return Err(SourceError::Tf {
                            what: format!(
                                "base pose `{world}` -> `{}` from {}",
                                self.base(),
                                self.topics.tf
                            ),
                            source: Box::new(source),
                        });
                    }
                    break;
                }
            }
        }
        Ok(())
    }

    /// A pose (PoseStamped); its `frame_id` is the world frame.
    pub fn push_pose(
        &mut self,
        topic: &str,
        t: u64,
        frame_id: &str,
        p: &StampedPose,
    ) -> Result<(), SourceError> {
        match &self.world {
            None => self.world = Some(frame_id.to_owned()),
            Some(w) if w != frame_id && !frame_id.is_empty() => {
                return Err(SourceError::Topic {
                    topic: topic.into(),
                    reason: format!(
                        "pose in frame `{frame_id}`, but the world frame is `{w}` (header.frame_id)"
                    ),
                });
            }
            _ => {}
        }
        if self.poses.back().is_some_and(|(tb, _, _)| *tb >= t) {
            self.drops.push((EventKind::Late, t));
            return Ok(());
        }
        self.poses.push_back((t, p.position, p.orientation));
        self.emit();
        Ok(())
    }

    /// A twist (TwistStamped): base frame (REP 105) or world frame.
    pub fn push_twist(
        &mut self,
        topic: &str,
        t: u64,
        frame_id: &str,
        tw: &StampedTwist,
    ) -> Result<(), SourceError> {
        let world = if frame_id.is_empty() || frame_id == self.base() {
            false
        } else if self.world.as_deref() == Some(frame_id) {
            true
        } else if self.base.is_none() {
            // The body frame by whatever name the twist gives it (REP 105: twist in the
            // child frame).
            self.base = Some(frame_id.to_owned());
            self.base_reason = Some(format!(
                "from {topic}: the twist's frame_id, not the pose's frame"
            ));
            false
        } else {
            return Err(SourceError::Topic {
                topic: topic.into(),
                reason: format!(
                    "twist in frame `{frame_id}` (header.frame_id), neither the base frame `{}` (REP 105: twist in the child frame) nor the world frame `{}`",
                    self.base(),
                    self.world.as_deref().unwrap_or("?")
                ),
            });
        };
        self.push_rate(Rate {
            t,
            linear: Some(tw.linear),
            angular: Some(tw.angular),
            orientation: None,
            world,
        });
        Ok(())
    }

    /// An Imu sample: body rate (rotated from its frame into the base frame) and, when
    /// the attitude source is the Imu, its orientation.
    pub fn push_imu(
        &mut self,
        topic: &str,
        t: u64,
        frame_id: &str,
        imu: &ImuSample,
    ) -> Result<(), SourceError> {
        if self.spec.attitude == AttitudeSource::Imu && imu.orientation.is_none() {
            return Err(SourceError::Topic {
                topic: topic.into(),
                reason: "orientation_covariance[0] = -1: the Imu has no orientation (REP 145), so it cannot be the attitude source; set attitude = \"tf\" in [base_source]".into(),
            });
        }
        if !self.diff_angular() && imu.angular_velocity.is_none() {
            return Err(SourceError::Topic {
                topic: topic.into(),
                reason:
                    "angular_velocity_covariance[0] = -1: the Imu has no angular velocity (REP 145)"
                        .into(),
            });
        }
        if self.imu_frame.is_none() && !frame_id.is_empty() {
            self.imu_frame = Some(frame_id.to_owned());
        }
        self.push_rate(Rate {
            t,
            linear: None,
            angular: imu.angular_velocity,
            orientation: imu.orientation,
            world: false,
        });
        Ok(())
    }

    fn push_rate(&mut self, r: Rate) {
        if self.rates.back().is_some_and(|b| b.t >= r.t) {
            return;
        }
        self.rates.push_back(r);
        self.emit();
    }

    /// Ends the input: emits what can still be emitted; a TF chain that never connected
    /// is an error now.
    pub fn finish(&mut self) -> Result<(), SourceError> {
        self.finished = true;
        self.resolve_pending()?;
        if let Some(&t) = self.pending.front() {
            let world = self.world_frame();
            if let Err(source) = self.tree.lookup(&world, self.base(), t) {
                return Err(SourceError::Tf {
                    what: format!(
                        "base pose `{world}` -> `{}` from {}",
                        self.base(),
                        self.topics.tf
                    ),
                    source: Box::new(source),
                });
            }
        }
        self.emit();
        Ok(())
    }

    /// The poses dropped since the last call: why, and when (ns, file clock).
    pub fn take_drops(&mut self) -> Vec<(EventKind, u64)> {
        std::mem::take(&mut self.drops)
    }

    /// The next base state, with its time.
    pub fn pop(&mut self) -> Option<(u64, BaseState)> {
        self.ready.pop_front()
    }

    /// The rate sample at `t`: `Some(None)` when `t` is outside the data for good,
    /// `None` when not yet known.
    fn rate_at(&self, t: u64) -> Option<Option<Rate>> {
        let k = self.rates.partition_point(|r| r.t <= t);
        if k == 0 {
            return if self.rates.is_empty() && !self.finished {
                None
            } else {
                Some(None)
            };
        }
        let a = self.rates[k - 1];
        if a.t == t {
            return Some(Some(a));
        }
        let Some(b) = self.rates.get(k) else {
            return if self.finished { Some(None) } else { None };
        };
        let f = (t - a.t) as f64 / (b.t - a.t) as f64;
        let lerp = |x: Option<Vector3<f64>>, y: Option<Vector3<f64>>| Some(x?.lerp(&y?, f));
        Some(Some(Rate {
            t,
            linear: lerp(a.linear, b.linear),
            angular: lerp(a.angular, b.angular),
            orientation: match (a.orientation, b.orientation) {
                (Some(x), Some(y)) => Some(x.slerp(&y, f)),
                _ => None,
            },
            world: a.world,
        }))
    }

    fn emit(&mut self) {
        while self.next < self.poses.len() {
            let i = self.next;
            let differ = self.diff_linear() || self.diff_angular();
            if differ && !self.finished && i + HALF >= self.poses.len() {
                return;
            }
            let (t, p, q) = self.poses[i];
            let rate = if self.uses_rates() {
                match self.rate_at(t) {
                    None => return,
                    Some(None) => {
                        self.drops.push((EventKind::NoRate, t));
                        self.next += 1;
                        continue;
                    }
                    Some(Some(r)) => Some(r),
                }
            } else {
                None
            };
            if differ && {
                let (a, b) = self.gap_free(i);
                b - a < 3
            } {
                self.drops.push((EventKind::Isolated, t));
                self.next += 1;
                continue;
            }
            let (dv, dw) = if differ {
                self.differentiate(i)
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            let mut q = q;
            if let Some(o) = rate
                .and_then(|r| r.orientation)
                .filter(|_| self.spec.attitude == AttitudeSource::Imu)
            {
                q = o * self.imu_rotation().inverse();
            }
            let rot = |v: Vector3<f64>, world: bool| if world { q.inverse() * v } else { v };
            let linear = if self.diff_linear() {
                dv
            } else {
                rate.and_then(|r| r.linear.map(|v| rot(v, r.world)))
                    .unwrap_or(dv)
            };
            let angular = if self.diff_angular() {
                dw
            } else {
                match rate {
                    Some(r) if self.spec.kind == BaseKind::Tf => {
                        self.imu_rotation() * r.angular.unwrap_or_default()
                    }
                    Some(r) => r.angular.map(|v| rot(v, r.world)).unwrap_or(dw),
                    None => dw,
                }
            };
            self.ready.push_back((
                t,
                BaseState {
                    position: p,
                    orientation: q,
                    linear_velocity: linear,
                    angular_velocity: angular,
                },
            ));
            self.next += 1;
            // Keep the stencil's left half; rates before this time are no longer needed.
            while self.next > HALF {
                self.poses.pop_front();
                self.next -= 1;
            }
            while self.rates.len() > 1 && self.rates[1].t <= t {
                self.rates.pop_front();
            }
        }
    }

    /// Rotation imu -> base (identity when the Imu reports in the base frame or the TF
    /// tree cannot tell).
    fn imu_rotation(&self) -> UnitQuaternion<f64> {
        match &self.imu_frame {
            Some(f) if f != self.base() => match self.tree.lookup(self.base(), f, 0) {
                Ok(Lookup::Found(i)) => i.rotation,
                _ => UnitQuaternion::identity(),
            },
            _ => UnitQuaternion::identity(),
        }
    }

    /// The poses around `i` not separated from it by a gap: `[a, b)`, where a gap is a
    /// spacing over `GAP_PERIODS` times the shortest spacing near `i` (the aligner's rule,
    /// docs/design.md section 17), so the stencil never straddles one.
    fn gap_free(&self, i: usize) -> (usize, usize) {
        let n = self.poses.len();
        let (lo, hi) = (i.saturating_sub(2 * HALF), (i + 2 * HALF + 1).min(n));
        let step = (lo + 1..hi)
            .map(|k| self.poses[k].0 - self.poses[k - 1].0)
            .filter(|d| *d > 0)
            .min()
            .unwrap_or(1);
        let limit = step.saturating_mul(GAP_PERIODS);
        let gap = |k: usize| self.poses[k].0 - self.poses[k - 1].0 > limit;
        let a = (lo + 1..=i).rev().find(|&k| gap(k)).unwrap_or(lo);
        let b = (i + 1..hi).find(|&k| gap(k)).unwrap_or(hi);
        (a, b)
    }

    /// (linear velocity, base frame; body rate) at pose `i` by the stencil, over the
    /// gap-free poses around it.
    fn differentiate(&self, i: usize) -> (Vector3<f64>, Vector3<f64>) {
        let (a, b) = self.gap_free(i);
        let width = (2 * HALF + 1).min(b - a);
        let lo = i.saturating_sub(HALF).max(a).min(b - width);
        let (t0, p0, q0) = self.poses[i];
        let x: Vec<f64> = (lo..lo + width)
            .map(|k| (self.poses[k].0 as i128 - t0 as i128) as f64 * 1e-9)
            .collect();
        if width < 2 {
            return (Vector3::zeros(), Vector3::zeros());
        }
        let w = fornberg_d1(&x);
        let q0v = q0.as_vector();
        let mut dp = Vector3::zeros();
        let mut dq = Vector4::zeros();
        for (j, wj) in w.iter().enumerate() {
            let (_, p, q) = self.poses[lo + j];
            dp += (p - p0) * *wj;
            let mut qv = *q.as_vector();
            if qv.dot(q0v) < 0.0 {
                qv = -qv;
            }
            dq += (qv - q0v) * *wj;
        }
        let v = q0.inverse() * dp;
        let qdot = Quaternion::from(dq);
        let w_body = (q0.quaternion().conjugate() * qdot).imag() * 2.0;
        (v, w_body)
    }

    /// Moves a wrench measured in `from` into `to` by the static transform `to <- from`:
    /// force rotated, torque rotated and shifted to `to`'s origin (`n + r x f`, `r` the
    /// sensor origin in `to`).
    pub fn wrench_into(
        &self,
        topic: &str,
        w: &Wrench,
        from: &str,
        to: &str,
    ) -> Result<Wrench, SourceError> {
        let iso: Isometry3<f64> = match self.tree.lookup(to, from, 0) {
            Ok(Lookup::Found(i)) => i,
            Ok(_) => {
                return Err(SourceError::Topic {
                    topic: topic.into(),
                    reason: format!(
                        "frame `{from}` is tied to `{to}` only by moving transforms (/tf); a sensor frame must be static"
                    ),
                });
            }
            Err(source) => {
                return Err(SourceError::Tf {
                    what: format!("topic `{topic}` (header.frame_id `{from}`, wanted `{to}`)"),
                    source: Box::new(source),
                });
            }
        };
        let force = iso.rotation * w.force;
        let torque = iso.rotation * w.torque + iso.translation.vector.cross(&force);
        Ok(Wrench { force, torque })
    }
}

/// Finite-difference weights for the first derivative at 0 from samples at `x`
/// (Fornberg 1988).
fn fornberg_d1(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let m = 1usize;
    let mut c = vec![[0.0f64; 2]; n];
    let mut c1 = 1.0;
    let mut c4 = x[0];
    c[0][0] = 1.0;
    for i in 1..n {
        let mn = i.min(m);
        let mut c2 = 1.0;
        let c5 = c4;
        c4 = x[i];
        for j in 0..i {
            let c3 = x[i] - x[j];
            c2 *= c3;
            if j == i - 1 {
                for k in (1..=mn).rev() {
                    c[i][k] = c1 * (k as f64 * c[i - 1][k - 1] - c5 * c[i - 1][k]) / c2;
                }
                c[i][0] = -c1 * c5 * c[i - 1][0] / c2;
            }
            for k in (1..=mn).rev() {
                c[j][k] = (c4 * c[j][k] - k as f64 * c[j][k - 1]) / c3;
            }
            c[j][0] = c4 * c[j][0] / c3;
        }
        c1 = c2;
    }
    c.iter().map(|r| r[1]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pose-only source over two stretches 1 s apart whose motions differ (as across a
    /// lost chunk): the stencil stays on each side, so both velocities come out exact.
    #[test]
    fn stencil_does_not_straddle_a_gap() {
        let spec = BaseSpec {
            kind: BaseKind::PoseTwist,
            pose: Some("/pose".into()),
            ..Default::default()
        };
        let mut s = Sources::new(spec, SourceTopics::default(), &[]);
        let v = |t: f64| if t < 0.5 { 1.0 } else { -2.0 };
        let q = UnitQuaternion::identity();
        for k in 0..60u64 {
            let t = k as f64 * 0.01 + if k >= 30 { 1.0 } else { 0.0 };
            let p = StampedPose {
                position: Vector3::new(v(t) * t, 0.0, 0.0),
                orientation: q,
            };
            s.push_pose("/pose", (t * 1e9).round() as u64, "world", &p)
                .unwrap();
        }
        s.finish().unwrap();
        let mut n = 0;
        while let Some((t, b)) = s.pop() {
            let want = v(t as f64 * 1e-9);
            assert!((b.linear_velocity.x - want).abs() < 1e-6, "{t}: {b:?}");
            n += 1;
        }
        assert_eq!(n, 60);
    }

    #[test]
    fn stencil_is_exact_on_polynomials() {
        let x: Vec<f64> = (-4..=4)
            .map(|k| k as f64 * 0.005 + 0.0001 * (k as f64).powi(2))
            .collect();
        let w = fornberg_d1(&x);
        // d/dx of x^3 + 2x at 0 is 2.
        let d: f64 = w
            .iter()
            .zip(&x)
            .map(|(w, x)| w * (x.powi(3) + 2.0 * x))
            .sum();
        assert!((d - 2.0).abs() < 1e-9, "{d}");
        let one_sided = fornberg_d1(&x[..5]);
        let x4 = x[4];
        let d: f64 = one_sided
            .iter()
            .zip(&x[..5])
            .map(|(w, xi)| w * (xi - x4).powi(2))
            .sum();
        // d/dx (x - x4)^2 at 0 = -2 x4
        assert!((d + 2.0 * x4).abs() < 1e-9, "{d}");
    }
}
