//! Streaming window builder: turns aligned samples into [`Window`]s of length `dt`, hopping
//! (disjoint windows) or sliding (a new window every `stride`), with the force and
//! kinematic integrals read off running integrals of the raw samples (docs/design.md
//! section 11): a window costs the same whatever its length or the sample rate. Holds only
//! the samples of the open windows.

use super::integrate::{Rule, RunningIntegral};
use super::regressor::{
    self, BodyIntegrand, ContactFrame, ContactIntegrand, StatePoint, StatePose, Window,
    WindowIntegrals, WristIntegrand,
};
use crate::model::RobotModel;
use crate::telemetry::AlignedSample;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use std::collections::VecDeque;

/// How windows are laid on the timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowConfig {
    /// Window length, s (the paper's integration period, 0.1 s).
    pub dt: f64,
    /// How far apart window starts are.
    pub stride: Stride,
    /// Force integration rule (also for the object-frame kinematic integrals).
    pub rule: Rule,
    /// The frame of the contact method's equations.
    pub contact_frame: ContactFrame,
}

/// The distance between the starts of consecutive windows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stride {
    /// Disjoint windows: the stride is the window length.
    Hop,
    /// A fixed number of aligned samples.
    Samples(usize),
    /// A time, s, rounded to whole samples of the timeline (at least one): the same
    /// windows per second at any sample rate.
    Seconds(f64),
}

impl Stride {
    /// The stride in samples on a timeline with `period` s between samples, for windows
    /// of `len` samples.
    pub fn samples(self, period: f64, len: usize) -> usize {
        match self {
            Self::Hop => len,
            Self::Samples(n) => n,
            Self::Seconds(s) => (s / period).round() as usize,
        }
        .max(1)
    }
}

/// Builds windows from a stream of aligned samples.
pub struct WindowBuilder {
    model: RobotModel,
    config: WindowConfig,
    /// Window length and stride in samples, once the timeline's spacing is known.
    len: Option<(usize, usize)>,
    segment: Option<usize>,
    /// State points of the open windows; `states[k]` has index `front_index + k`.
    states: VecDeque<StatePoint>,
    front_index: usize,
    contact: RunningIntegral<ContactIntegrand>,
    wrist: RunningIntegral<WristIntegrand>,
    /// Object-frame kinematic integrands at the aligned samples (object frame only).
    body: RunningIntegral<BodyIntegrand>,
    index: usize,
    start_index: usize,
    skipped: usize,
    /// Force integrals of the last window laid, taken by [`Self::take_forces`].
    laid: Option<WindowForces>,
    /// The pose of the last sample [`Self::push`] took, taken by [`Self::take_pose`].
    pose: Option<StatePose>,
    /// `None`: the full builder. `Some`: a kinematic-only one ([`Self::kinematic`]), with
    /// the newest raw contact and wrist times it would hold, for the same timing.
    kinematic: Option<ForceClock>,
}

/// The force integrals of one window as its builder laid it (`forces` `None` when the
/// window was skipped for want of force samples): what the bias compensation's copies take
/// from the identifier instead of integrating the same raw samples again (docs/design.md
/// section 14, "Bias compensation of the base-rate noise").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowForces {
    /// Start, s.
    pub t0: f64,
    /// End, s.
    pub t1: f64,
    /// Contact and wrist integrals over `[t0, t1]`.
    pub forces: Option<(ContactIntegrand, WristIntegrand)>,
}

/// A window laid by a kinematic-only builder: its end states and its object-frame
/// kinematic integral (`None` when it cannot be formed); completed by [`Self::complete`]
/// with the [`WindowForces`] of the same window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowEnds {
    /// The state at the start.
    pub s0: StatePoint,
    /// The state at the end.
    pub s1: StatePoint,
    /// The kinematic integral over the window.
    pub body: Option<BodyIntegrand>,
    /// The frame of the contact method's equations.
    pub frame: ContactFrame,
}

impl WindowEnds {
    /// The window, with the force integrals `f` of the same span; `None` when either side
    /// could not form it or `f` is of another span.
    pub fn complete(&self, f: &WindowForces) -> Option<Window> {
        let (contact, wrist) = f.forces?;
        if f.t0 != self.s0.t || f.t1 != self.s1.t {
            return None;
        }
        let integrals = WindowIntegrals {
            contact,
            wrist,
            body: self.body?,
        };
        Some(regressor::window(
            &self.s0, &self.s1, &integrals, self.frame,
        ))
    }
}

/// The newest raw contact and wrist sample times a full builder would hold (the rule of
/// [`super::integrate::takes`]), and whether its state points need the robot momentum.
#[derive(Debug, Clone, Copy, Default)]
struct ForceClock {
    contact: Option<f64>,
    wrist: Option<f64>,
    momentum: bool,
}

impl ForceClock {
    fn push(last: &mut Option<f64>, t: f64) {
        if super::integrate::takes(*last, t) {
            *last = Some(t);
        }
    }
}

fn slerp(r0: &Matrix3<f64>, r1: &Matrix3<f64>, s: f64) -> Matrix3<f64> {
    let q0 = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r0));
    let q1 = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r1));
    q0.try_slerp(&q1, s, 1e-12)
        .unwrap_or(q0)
        .to_rotation_matrix()
        .into_inner()
}

impl WindowBuilder {
    /// A builder using the analysis `model` for kinematics and link n's parameters.
    pub fn new(model: RobotModel, config: WindowConfig) -> Self {
        Self {
            model,
            config,
            len: None,
            segment: None,
            states: VecDeque::new(),
            front_index: 0,
            contact: RunningIntegral::new(config.rule),
            wrist: RunningIntegral::new(config.rule),
            body: RunningIntegral::new(config.rule),
            index: 0,
            start_index: 0,
            skipped: 0,
            laid: None,
            pose: None,
            kinematic: None,
        }
    }

    /// A builder of the windows' kinematic parts only ([`Self::push_kinematic`]): no force
    /// integrals, its windows laid at the same samples as [`Self::new`]'s; `momentum`
    /// false leaves the robot momentum out of its state points.
    pub fn kinematic(model: RobotModel, config: WindowConfig, momentum: bool) -> Self {
        Self {
            kinematic: Some(ForceClock {
                momentum,
                ..ForceClock::default()
            }),
            ..Self::new(model, config)
        }
    }

    /// The force integrals of the window the last [`Self::push`] laid (also when it was
    /// skipped), once.
    pub fn take_forces(&mut self) -> Option<WindowForces> {
        self.laid.take()
    }

    /// The [`StatePose`] of the sample the last [`Self::push`] took, once (what the bias
    /// compensation's copies of that sample share).
    pub fn take_pose(&mut self) -> Option<StatePose> {
        self.pose.take()
    }

    /// Windows that could not be formed (a force stream had no sample around an endpoint).
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Window length in samples, once known.
    pub fn window_samples(&self) -> Option<usize> {
        self.len.map(|(len, _)| len)
    }

    fn reset(&mut self) {
        self.states.clear();
        self.front_index = 0;
        self.contact.clear();
        self.wrist.clear();
        self.body.clear();
        self.index = 0;
        self.start_index = 0;
        if let Some(c) = &mut self.kinematic {
            (c.contact, c.wrist) = (None, None);
        }
    }

    /// Feeds one aligned sample; returns the window that became complete, if any.
    pub fn push(&mut self, s: &AlignedSample) -> Option<Window> {
        let pose = regressor::state_pose(&self.model, &s.base, &s.joint_position);
        let (prev, p) = self.advance(s, Some(&pose));
        self.pose = Some(pose);
        self.integrate_forces(s, prev, &p);
        self.store(p);
        let out = self.try_window();
        self.prune();
        out
    }

    /// Feeds one aligned sample to a [`Self::kinematic`] builder; returns the ends of the
    /// window that became complete, if any, at the same sample as [`Self::push`] would.
    /// `pose`, the [`StatePose`] of `s`, spares its state point the pose.
    pub fn push_kinematic(
        &mut self,
        s: &AlignedSample,
        pose: Option<&StatePose>,
    ) -> Option<WindowEnds> {
        let (prev, p) = self.advance(s, pose);
        if let Some(c) = &mut self.kinematic {
            let keep = |t: f64| prev.is_some() || t >= s.t;
            for raw in s.raw_contact.iter().filter(|r| keep(r.t)) {
                ForceClock::push(&mut c.contact, raw.t);
            }
            for raw in s.raw_wrist.iter().filter(|r| keep(r.t)) {
                ForceClock::push(&mut c.wrist, raw.t);
            }
        }
        self.store(p);
        let out = self.try_ends();
        self.prune();
        out
    }

    /// Starts a new segment when `s` is in one, and returns the newest state point held
    /// before `s` and `s`'s own (from `pose`, `s`'s, when given); fixes the window length
    /// at the second sample.
    fn advance(
        &mut self,
        s: &AlignedSample,
        pose: Option<&StatePose>,
    ) -> (Option<StatePoint>, StatePoint) {
        if self.segment != Some(s.segment) {
            self.segment = Some(s.segment);
            self.reset();
        }
        let momentum = self.kinematic.is_none_or(|c| c.momentum);
        let p = match pose {
            Some(pose) => regressor::state_point_from(
                &self.model,
                s.t,
                pose,
                &s.base,
                &s.joint_velocity,
                momentum,
            ),
            None => regressor::state_point_with(
                &self.model,
                s.t,
                &s.base,
                (&s.joint_position, &s.joint_velocity),
                momentum,
            ),
        };
        let prev = self.states.back().copied();
        if let Some(q) = prev
            && self.len.is_none()
            && s.t > q.t
        {
            let period = s.t - q.t;
            let len = ((self.config.dt / period).round() as usize).max(1);
            self.len = Some((len, self.config.stride.samples(period, len)));
        }
        (prev, p)
    }

    /// Pushes the raw samples of `s` to the force integrals.
    fn integrate_forces(&mut self, s: &AlignedSample, prev: Option<StatePoint>, p: &StatePoint) {
        // Raw samples since the previous aligned sample; a segment's first sample keeps
        // only those at its own time. The attitude chain at a raw sample's time is the slerp
        // between the two aligned samples around it (world frame only: the object-frame
        // integrands need no attitude).
        let q = prev.unwrap_or(*p);
        let keep = |t: f64| prev.is_some() || t >= s.t;
        let frac = |t: f64| {
            if s.t > q.t {
                ((t - q.t) / (s.t - q.t)).clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        for raw in s.raw_contact.iter().filter(|r| keep(r.t)) {
            let v = match self.config.contact_frame {
                ContactFrame::World => {
                    let u = frac(raw.t);
                    let ru = slerp(&q.object_rotation, &p.object_rotation, u);
                    let rn = slerp(&q.link_rotation, &p.link_rotation, u);
                    regressor::contact_integrand(&self.model, &raw.wrench, &ru, &rn)
                }
                ContactFrame::Object => {
                    regressor::contact_integrand_object(&self.model, &raw.wrench)
                }
            };
            self.contact.push(raw.t, v);
        }
        for raw in s.raw_wrist.iter().filter(|r| keep(r.t)) {
            let v = match self.config.contact_frame {
                ContactFrame::World => {
                    let rn = slerp(&q.link_rotation, &p.link_rotation, frac(raw.t));
                    regressor::wrist_integrand(&self.model, &raw.wrench, &rn)
                }
                ContactFrame::Object => regressor::wrist_integrand_object(&self.model, &raw.wrench),
            };
            self.wrist.push(raw.t, v);
        }
    }

    /// Pushes the state point `p` (and its kinematic integrand, object frame).
    fn store(&mut self, p: StatePoint) {
        if self.config.contact_frame == ContactFrame::Object {
            self.body.push(p.t, p.body_integrand());
        }
        self.states.push_back(p);
        self.index += 1;
    }

    /// The state point of aligned sample `index`, if held.
    fn state(&self, index: usize) -> Option<&StatePoint> {
        self.states.get(index.checked_sub(self.front_index)?)
    }

    /// The end states of the window starting at `start_index` once the force streams (as
    /// `last_c`, `last_w` give their newest times) reach past its end, or a newer sample
    /// is held; moves the start on by the stride.
    fn lay(
        &mut self,
        last_c: Option<f64>,
        last_w: Option<f64>,
    ) -> Option<(StatePoint, StatePoint, Option<BodyIntegrand>)> {
        let (len, stride) = self.len?;
        let s0 = *self.state(self.start_index)?;
        let s1 = *self.state(self.start_index + len)?;
        let last_c = last_c.unwrap_or(f64::NEG_INFINITY);
        let last_w = last_w.unwrap_or(f64::NEG_INFINITY);
        let newest = self.states.back()?.t;
        if (last_c < s1.t || last_w < s1.t) && newest <= s1.t {
            return None; // wait for the force samples past the window's end
        }
        self.start_index += stride;
        let body = match self.config.contact_frame {
            ContactFrame::World => Some(BodyIntegrand::default()),
            ContactFrame::Object => self.body.integral(s0.t, s1.t),
        };
        Some((s0, s1, body))
    }

    /// Emits the window starting at `start_index` once the force streams reach past its end.
    fn try_window(&mut self) -> Option<Window> {
        let (s0, s1, body) = self.lay(self.contact.last_time(), self.wrist.last_time())?;
        let forces = self
            .contact
            .integral(s0.t, s1.t)
            .zip(self.wrist.integral(s0.t, s1.t));
        self.laid = Some(WindowForces {
            t0: s0.t,
            t1: s1.t,
            forces,
        });
        match (forces, body) {
            (Some((contact, wrist)), Some(body)) => Some(regressor::window(
                &s0,
                &s1,
                &WindowIntegrals {
                    contact,
                    wrist,
                    body,
                },
                self.config.contact_frame,
            )),
            _ => {
                self.skipped += 1;
                None
            }
        }
    }

    /// [`Self::try_window`] of a kinematic-only builder.
    fn try_ends(&mut self) -> Option<WindowEnds> {
        let clock = self.kinematic?;
        let (s0, s1, body) = self.lay(clock.contact, clock.wrist)?;
        Some(WindowEnds {
            s0,
            s1,
            body,
            frame: self.config.contact_frame,
        })
    }

    fn prune(&mut self) {
        while self.front_index < self.start_index && !self.states.is_empty() {
            self.states.pop_front();
            self.front_index += 1;
        }
        let Some(first) = self.states.front() else {
            return;
        };
        let t = first.t;
        self.contact.prune_before(t);
        self.wrist.prune_before(t);
        self.body.prune_before(t);
    }
}
