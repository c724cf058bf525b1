//! The spacecraft model's share of the error (docs/design.md section 14, "The spacecraft
//! model's uncertainty"): with a stated uncertainty of the spacecraft's mass, centroid and
//! inertia, each is moved by one standard deviation in a copy of the analysis model, the
//! same samples are identified again with one-step LS against each copy, and the changes of
//! the LS summary estimate, taken as independent, give each parameter's standard deviation
//! from the model. A first-order (forward-difference) propagation, `sigma_p^2 = sum_k
//! (theta_p(model + sigma_k e_k) - theta_p(model))^2`, first order (the estimate is not
//! linear in the model: within 2 % on a 5 % move, section 14).

use super::Sink;
use super::config::one_step_rows;
use super::lane::{Form, Lane, RowWeights, Spans};
use super::output::Method;
use super::regressor::Window;
use super::summary::SummaryBuilder;
use super::windows::{WindowBuilder, WindowConfig};
use crate::estimate::{EstimatorKind, Tuning};
use crate::model::RobotModel;
use crate::telemetry::AlignedSample;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The stated uncertainty of the spacecraft model attached to a recording: one standard
/// deviation of each error, the errors independent (config key `[spacecraft_uncertainty]`,
/// docs/design.md section 14).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpacecraftUncertainty {
    /// Relative standard deviation of the spacecraft mass `m_0` (0.05 = 5 %).
    pub mass: f64,
    /// Standard deviation of each component of the spacecraft centroid `^0a_0`, spacecraft
    /// frame, m; joint 1's mount point `^0a_0 + ^0b_0` is held.
    pub centroid: f64,
    /// Relative standard deviation of the spacecraft inertia tensor `^0I_0`, scaled as a
    /// whole (0.05 = 5 %).
    pub inertia: f64,
}

impl SpacecraftUncertainty {
    /// The one-standard-deviation moves of the model, with their names: `mass`,
    /// `centroid.x`, `centroid.y`, `centroid.z`, `inertia`; those stated as 0 left out.
    pub fn moves(&self) -> Vec<(&'static str, ModelMove)> {
        let c = self.centroid;
        [
            ("mass", ModelMove::mass(self.mass)),
            ("centroid.x", ModelMove::centroid(Vector3::x() * c)),
            ("centroid.y", ModelMove::centroid(Vector3::y() * c)),
            ("centroid.z", ModelMove::centroid(Vector3::z() * c)),
            ("inertia", ModelMove::inertia(self.inertia)),
        ]
        .into_iter()
        .filter(|(_, m)| !m.is_zero())
        .collect()
    }
}

/// A change of the spacecraft model: relative mass, centroid shift (spacecraft frame, m),
/// relative inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelMove {
    /// Relative change of `m_0`.
    pub mass: f64,
    /// Shift of `^0a_0`, m.
    pub centroid: Vector3<f64>,
    /// Relative change of `^0I_0`.
    pub inertia: f64,
}

impl ModelMove {
    fn mass(mass: f64) -> Self {
        Self {
            mass,
            centroid: Vector3::zeros(),
            inertia: 0.0,
        }
    }
    fn centroid(centroid: Vector3<f64>) -> Self {
        Self {
            centroid,
            ..Self::mass(0.0)
        }
    }
    fn inertia(inertia: f64) -> Self {
        Self {
            inertia,
            ..Self::mass(0.0)
        }
    }
    fn is_zero(&self) -> bool {
        self.mass == 0.0 && self.centroid == Vector3::zeros() && self.inertia == 0.0
    }

    /// `model` with its spacecraft moved; joint 1's mount point `^0a_0 + ^0b_0` is held.
    pub fn apply(&self, model: &RobotModel) -> RobotModel {
        let mut m = model.clone();
        let mount = model.base.a + model.base.b;
        m.base.mass *= 1.0 + self.mass;
        m.base.inertia *= 1.0 + self.inertia;
        m.base.a += self.centroid;
        m.base.b = mount - m.base.a;
        m
    }
}

/// One method's standard deviations from the spacecraft model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelSensitivity {
    /// Method.
    pub method: Method,
    /// The stated uncertainty.
    pub uncertainty: SpacecraftUncertainty,
    /// Per model move ([`SpacecraftUncertainty::moves`]): its name and the change of the
    /// one-step LS summary estimate, ten parameters in their units.
    pub shifts: Vec<(&'static str, [f64; 10])>,
    /// Standard deviation of each parameter from the spacecraft model, in its unit
    /// (the root sum of squares of `shifts`).
    pub sigma: [f64; 10],
}

/// The LS lanes (one per method) of one analysis model, with their summary.
struct Replay {
    lanes: Vec<Lane>,
    summary: SummaryBuilder,
}

impl Replay {
    fn new(methods: &[Method], tuning: &Tuning, summary_s: f64) -> Self {
        let spans = Spans {
            batch_s: 0.0,
            summary_s,
        };
        Self {
            lanes: methods
                .iter()
                .map(|&m| Lane::new(m, EstimatorKind::Ls, Form::OneStep, tuning, spans))
                .collect(),
            summary: SummaryBuilder::new(summary_s),
        }
    }

    fn feed(&mut self, index: u64, w: &Window, weights: &[RowWeights; 2]) {
        for lane in &mut self.lanes {
            let m = lane.method as usize;
            let rows = one_step_rows(w, lane.method, weights[m]);
            let (row, _) = lane.update(index, w, weights[m], &rows);
            self.summary.estimate(&row);
        }
    }

    fn mean(&self, method: Method) -> Option<[f64; 10]> {
        self.summary.mean(method, EstimatorKind::Ls.name())
    }
}

/// A moved model's window builder, the windows it has made ahead of the identifier's, and
/// its LS lanes.
struct Moved {
    name: &'static str,
    windows: WindowBuilder,
    queue: VecDeque<Window>,
    replay: Replay,
}

/// The re-solves behind [`ModelSensitivity`]: fed the identifier's samples and windows,
/// finished into one sensitivity per method.
pub struct Sensitivity {
    uncertainty: SpacecraftUncertainty,
    methods: Vec<Method>,
    nominal: Replay,
    moved: Vec<Moved>,
}

impl Sensitivity {
    /// Re-solves against `model` moved by each of `uncertainty`'s standard deviations,
    /// with the identifier's windows (`window`), tuning and summary span; `None` when
    /// nothing is stated or no method is one-step.
    pub fn new(
        model: &RobotModel,
        uncertainty: SpacecraftUncertainty,
        methods: &[Method],
        window: WindowConfig,
        tuning: &Tuning,
        summary_s: f64,
    ) -> Option<Self> {
        let moves = uncertainty.moves();
        if moves.is_empty() || methods.is_empty() {
            return None;
        }
        let moved = moves
            .into_iter()
            .map(|(name, mv)| Moved {
                name,
                windows: WindowBuilder::new(mv.apply(model), window),
                queue: VecDeque::new(),
                replay: Replay::new(methods, tuning, summary_s),
            })
            .collect();
        Some(Self {
            uncertainty,
            methods: methods.to_vec(),
            nominal: Replay::new(methods, tuning, summary_s),
            moved,
        })
    }

    /// Feeds one sample (as the identifier's window builder gets it) to the moved models.
    pub fn push(&mut self, s: &AlignedSample) {
        for m in &mut self.moved {
            if let Some(w) = m.windows.push(s) {
                m.queue.push_back(w);
            }
        }
    }

    /// Feeds the identifier's window `w` (number `index`, with its row weights) to the
    /// nominal lanes, and each moved model's window of the same span to its lanes.
    pub fn feed(&mut self, index: u64, w: &Window, weights: &[RowWeights; 2]) {
        self.nominal.feed(index, w, weights);
        for m in &mut self.moved {
            // The builders see the same samples, so their windows come in step; one ahead
            // or behind (it cannot happen) is dropped rather than paired wrongly.
            while m.queue.front().is_some_and(|q| q.t1 < w.t1) {
                m.queue.pop_front();
            }
            if let Some(mw) = m.queue.pop_front().filter(|q| q.t1 == w.t1) {
                m.replay.feed(index, &mw, weights);
            }
        }
    }

    /// One sensitivity per method with a nominal and every moved summary.
    pub fn finish(&self) -> Vec<ModelSensitivity> {
        self.methods
            .iter()
            .filter_map(|&method| {
                let nominal = self.nominal.mean(method)?;
                let shifts = self
                    .moved
                    .iter()
                    .map(|m| {
                        let v = m.replay.mean(method)?;
                        Some((m.name, std::array::from_fn(|k| v[k] - nominal[k])))
                    })
                    .collect::<Option<Vec<(&'static str, [f64; 10])>>>()?;
                let sigma = std::array::from_fn(|k| {
                    shifts.iter().map(|(_, d)| d[k] * d[k]).sum::<f64>().sqrt()
                });
                Some(ModelSensitivity {
                    method,
                    uncertainty: self.uncertainty,
                    shifts,
                    sigma,
                })
            })
            .collect()
    }
}
