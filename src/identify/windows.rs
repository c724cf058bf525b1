//! Streaming window builder: turns aligned samples into [`Window`]s of length `dt`, hopping
//! (disjoint windows) or sliding (a new window every `stride` samples), from the raw force
//! samples inside each window with interpolated endpoints. Holds only one window of data.

use super::integrate::Rule;
use super::regressor::{
    self, BodyIntegrand, ContactFrame, ContactIntegrand, StatePoint, Window, WristIntegrand,
};
use crate::align::AlignedSample;
use crate::model::RobotModel;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use std::collections::VecDeque;

/// How windows are laid on the timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowConfig {
    /// Window length, s (the paper's integration period, 0.1 s).
    pub dt: f64,
    /// Samples between window starts; `None` hops (stride = window length).
    pub stride: Option<usize>,
    /// Force integration rule (also for the object-frame kinematic integrals).
    pub rule: Rule,
    /// The frame of the contact method's equations.
    pub contact_frame: ContactFrame,
}

/// Builds windows from a stream of aligned samples.
pub struct WindowBuilder {
    model: RobotModel,
    config: WindowConfig,
    len: Option<usize>,
    segment: Option<usize>,
    states: VecDeque<(usize, StatePoint)>,
    contact: VecDeque<(f64, ContactIntegrand)>,
    wrist: VecDeque<(f64, WristIntegrand)>,
    /// Object-frame kinematic integrands at the aligned samples (object frame only).
    body: VecDeque<(f64, BodyIntegrand)>,
    index: usize,
    start_index: usize,
    skipped: usize,
}

fn slerp(r0: &Matrix3<f64>, r1: &Matrix3<f64>, s: f64) -> Matrix3<f64> {
    let q0 = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r0));
    let q1 = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r1));
    q0.try_slerp(&q1, s, 1e-12)
        .unwrap_or(q0)
        .to_rotation_matrix()
        .into_inner()
}

/// Linear interpolation of an integrand series at `t` (which lies inside it).
fn at<T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>>(
    series: &VecDeque<(f64, T)>,
    t: f64,
) -> Option<T> {
    let j = series.iter().position(|(ti, _)| *ti >= t)?;
    let (t1, v1) = series[j];
    if t1 == t || j == 0 {
        return (t1 == t).then_some(v1);
    }
    let (t0, v0) = series[j - 1];
    let s = (t - t0) / (t1 - t0);
    Some(v0 * (1.0 - s) + v1 * s)
}

/// The samples of `series` inside `[t0, t1]`, endpoints interpolated.
fn span<T: Copy + std::ops::Add<Output = T> + std::ops::Mul<f64, Output = T>>(
    series: &VecDeque<(f64, T)>,
    t0: f64,
    t1: f64,
) -> Option<(Vec<f64>, Vec<T>)> {
    let (v0, v1) = (at(series, t0)?, at(series, t1)?);
    let mut ts = vec![t0];
    let mut vs = vec![v0];
    for &(t, v) in series.iter().filter(|(t, _)| *t > t0 && *t < t1) {
        ts.push(t);
        vs.push(v);
    }
    ts.push(t1);
    vs.push(v1);
    Some((ts, vs))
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
            contact: VecDeque::new(),
            wrist: VecDeque::new(),
            body: VecDeque::new(),
            index: 0,
            start_index: 0,
            skipped: 0,
        }
    }

    /// Windows that could not be formed (a force stream had no sample around an endpoint).
    pub fn skipped(&self) -> usize {
        self.skipped
    }

    /// Window length in samples, once known.
    pub fn window_samples(&self) -> Option<usize> {
        self.len
    }

    fn reset(&mut self) {
        self.states.clear();
        self.contact.clear();
        self.wrist.clear();
        self.body.clear();
        self.index = 0;
        self.start_index = 0;
    }

    /// Feeds one aligned sample; returns the window that became complete, if any.
    pub fn push(&mut self, s: &AlignedSample) -> Option<Window> {
        if self.segment != Some(s.segment) {
            self.segment = Some(s.segment);
            self.reset();
        }
        let p = regressor::state_point(
            &self.model,
            s.t,
            &s.base,
            &s.joint_position,
            &s.joint_velocity,
        );
        let prev = self.states.back().map(|&(_, q)| q);
        if let Some(q) = prev
            && self.len.is_none()
            && s.t > q.t
        {
            self.len = Some(((self.config.dt / (s.t - q.t)).round() as usize).max(1));
        }
        // Raw samples since the previous aligned sample; a segment's first sample keeps
        // only those at its own time. The attitude chain at a raw sample's time is the slerp
        // between the two aligned samples around it (world frame only: the object-frame
        // integrands need no attitude).
        let q = prev.unwrap_or(p);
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
            self.contact.push_back((raw.t, v));
        }
        for raw in s.raw_wrist.iter().filter(|r| keep(r.t)) {
            let v = match self.config.contact_frame {
                ContactFrame::World => {
                    let rn = slerp(&q.link_rotation, &p.link_rotation, frac(raw.t));
                    regressor::wrist_integrand(&self.model, &raw.wrench, &rn)
                }
                ContactFrame::Object => regressor::wrist_integrand_object(&self.model, &raw.wrench),
            };
            self.wrist.push_back((raw.t, v));
        }
        if self.config.contact_frame == ContactFrame::Object {
            self.body.push_back((p.t, p.body_integrand()));
        }
        self.states.push_back((self.index, p));
        self.index += 1;
        let out = self.try_window();
        self.prune();
        out
    }

    /// Emits the window starting at `start_index` once the force streams reach past its end.
    fn try_window(&mut self) -> Option<Window> {
        let len = self.len?;
        let end = self.start_index + len;
        let s0 = self.states.iter().find(|(i, _)| *i == self.start_index)?.1;
        let s1 = self.states.iter().find(|(i, _)| *i == end)?.1;
        let last_c = self.contact.back().map_or(f64::NEG_INFINITY, |x| x.0);
        let last_w = self.wrist.back().map_or(f64::NEG_INFINITY, |x| x.0);
        let newest = self.states.back()?.1.t;
        if (last_c < s1.t || last_w < s1.t) && newest <= s1.t {
            return None; // wait for the force samples past the window's end
        }
        self.start_index += self.config.stride.unwrap_or(len).max(1);
        match (
            span(&self.contact, s0.t, s1.t),
            span(&self.wrist, s0.t, s1.t),
        ) {
            (Some((tc, c)), Some((tw, w))) => {
                let (tb, b) = match self.config.contact_frame {
                    ContactFrame::World => (Vec::new(), Vec::new()),
                    ContactFrame::Object => span(&self.body, s0.t, s1.t)?,
                };
                Some(regressor::window(
                    &s0,
                    &s1,
                    (&tc, &c),
                    (&tw, &w),
                    (&tb, &b),
                    self.config.rule,
                    self.config.contact_frame,
                ))
            }
            _ => {
                self.skipped += 1;
                None
            }
        }
    }

    fn prune(&mut self) {
        while self
            .states
            .front()
            .is_some_and(|(i, _)| *i < self.start_index)
        {
            self.states.pop_front();
        }
        let Some(&(_, first)) = self.states.front() else {
            return;
        };
        for q in [
            &mut self.contact as &mut dyn Prune,
            &mut self.wrist,
            &mut self.body,
        ] {
            q.prune_before(first.t);
        }
    }
}

trait Prune {
    fn prune_before(&mut self, t: f64);
}

impl<T> Prune for VecDeque<(f64, T)> {
    /// Drops samples before `t`, keeping the last one before it for interpolation.
    fn prune_before(&mut self, t: f64) {
        while self.len() > 1 && self[1].0 <= t {
            self.pop_front();
        }
    }
}
