//! The spacecraft model's share of the error (docs/design.md section 14, "The spacecraft
//! model's uncertainty"): with a stated uncertainty of the spacecraft's mass, centroid and
//! inertia, each is moved by `+-h` standard deviations (`h = sqrt 3`) in copies of the
//! analysis model, the same samples are identified again with one-step LS against each
//! copy, and the second-order divided-difference rule (Norgaard, Poulsen and Ravn 2000,
//! "New developments in state estimation for nonlinear systems", Automatica 36) turns the
//! changes of the LS summary estimate into each parameter's mean square error from the
//! model, the errors taken as independent and normal:
//!
//! ```text
//! d+_k = theta(p + h sigma_k e_k) - theta(p),   d-_k = theta(p - h sigma_k e_k) - theta(p)
//! var  = sum_k (d+_k - d-_k)^2 / (4 h^2) + (h^2 - 1) (d+_k + d-_k)^2 / (4 h^4)
//! bias = sum_k (d+_k + d-_k) / (2 h^2)
//! sigma_model^2 = var + bias^2
//! ```
//!
//! exact for an estimate quadratic in the model.

use super::config::one_step_rows;
use super::lane::{Form, Lane, RowWeights, Spans};
use super::output::Method;
use super::regressor::Window;
use super::summary::SummaryBuilder;
use super::windows::{WindowBuilder, WindowConfig};
use crate::estimate::{EstimatorKind, Tuning};
use crate::model::{RobotModel, SpacecraftMove};
use crate::telemetry::AlignedSample;
use nalgebra::{DMatrix, Vector3};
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
    pub fn moves(&self) -> Vec<(&'static str, SpacecraftMove)> {
        let c = self.centroid;
        [
            ("mass", mass_move(self.mass)),
            (
                "centroid.x",
                SpacecraftMove {
                    centroid: Vector3::x() * c,
                    ..mass_move(0.0)
                },
            ),
            (
                "centroid.y",
                SpacecraftMove {
                    centroid: Vector3::y() * c,
                    ..mass_move(0.0)
                },
            ),
            (
                "centroid.z",
                SpacecraftMove {
                    centroid: Vector3::z() * c,
                    ..mass_move(0.0)
                },
            ),
            (
                "inertia",
                SpacecraftMove {
                    inertia: self.inertia,
                    ..mass_move(0.0)
                },
            ),
        ]
        .into_iter()
        .filter(|(_, m)| !m.is_zero())
        .collect()
    }
}

/// A move of the mass alone.
fn mass_move(mass: f64) -> SpacecraftMove {
    SpacecraftMove {
        mass,
        centroid: Vector3::zeros(),
        inertia: 0.0,
    }
}

/// The sigma points' distance from the model, in standard deviations (`h^2 = 3`, the
/// kurtosis of the normal distribution: Norgaard et al. 2000).
pub const SIGMA_POINT: f64 = 1.732_050_807_568_877_2;

/// The change of the one-step LS summary estimate when one spacecraft parameter is moved
/// by `+-h` of its standard deviations ([`SIGMA_POINT`]), ten parameters in their units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveShift {
    /// The parameter moved ([`SpacecraftUncertainty::moves`]).
    pub name: &'static str,
    /// At `+h sigma`.
    pub plus: [f64; 10],
    /// At `-h sigma`.
    pub minus: [f64; 10],
}

/// One method's error from the spacecraft model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelSensitivity {
    /// Method.
    pub method: Method,
    /// The stated uncertainty.
    pub uncertainty: SpacecraftUncertainty,
    /// Per stated spacecraft parameter, the estimate's change at its two sigma points.
    pub shifts: Vec<MoveShift>,
    /// Root mean square error of each parameter from the spacecraft model, in its unit
    /// (the module's `sqrt(var + bias^2)`).
    pub sigma: [f64; 10],
}

/// The second-order divided-difference mean square error of one parameter from the
/// changes `(d+, d-)` at the sigma points of each independent input (module docs).
pub fn mean_square_error(shifts: impl Iterator<Item = (f64, f64)> + Clone) -> f64 {
    let h2 = SIGMA_POINT * SIGMA_POINT;
    let var: f64 = shifts
        .clone()
        .map(|(p, m)| (p - m).powi(2) / (4.0 * h2) + (h2 - 1.0) * (p + m).powi(2) / (4.0 * h2 * h2))
        .sum();
    let bias: f64 = shifts.map(|(p, m)| (p + m) / (2.0 * h2)).sum();
    var + bias * bias
}

/// One window as the identifier fed it to its lanes: its number, the window, the row
/// weights per method and the weighted one-step rows it built per method (index
/// `Method as usize`); what the re-solves and the bias compensation's nominal lanes take.
pub struct FedWindow<'a> {
    /// The window.
    pub window: &'a Window,
    /// Row weights per method.
    pub weights: &'a [RowWeights; 2],
    /// Weighted one-step rows per method.
    pub rows: &'a [DMatrix<f64>; 2],
}

/// The one-step LS lanes (one per method) of one analysis model or one copy of the data,
/// with their summary; batch means over `batch_s` seconds unless it is 0.
pub(super) struct Replay {
    lanes: Vec<Lane>,
    summary: SummaryBuilder,
}

impl Replay {
    pub(super) fn new(methods: &[Method], tuning: &Tuning, summary_s: f64, batch_s: f64) -> Self {
        let spans = Spans { batch_s, summary_s };
        Self {
            lanes: methods
                .iter()
                .map(|&m| Lane::new(m, EstimatorKind::Ls, Form::OneStep, tuning, spans))
                .collect(),
            summary: SummaryBuilder::new(summary_s),
        }
    }

    /// Feeds window `w`, with its weighted one-step rows per method when the caller has
    /// them (index `Method as usize`), else built here.
    pub(super) fn feed(
        &mut self,
        w: &Window,
        weights: &[RowWeights; 2],
        rows: Option<&[DMatrix<f64>; 2]>,
    ) {
        for lane in &mut self.lanes {
            let m = lane.method as usize;
            let built;
            let one_step = match rows {
                Some(r) => &r[m],
                None => {
                    built = one_step_rows(w, lane.method, weights[m]);
                    &built
                }
            };
            let values = lane.update_values(w, weights[m], one_step);
            self.summary.add((lane.method, lane.kind), w.t1, values);
        }
    }

    /// The LS summary estimate of `method`.
    pub(super) fn mean(&self, method: Method) -> Option<[f64; 10]> {
        self.summary.mean(method, EstimatorKind::Ls.name())
    }

    /// The batch estimates of `method`'s lane ([`Lane::batch_estimates`]).
    pub(super) fn batches(&mut self, method: Method) -> Option<Vec<Option<Vec<f64>>>> {
        self.lanes
            .iter_mut()
            .find(|l| l.method == method)?
            .batch_estimates()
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
    /// Re-solves against `model` moved by `+-h` of each of `uncertainty`'s standard
    /// deviations, with the identifier's windows (`window`), tuning and summary span;
    /// `None` when nothing is stated or there is no method.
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
            .flat_map(|(name, mv)| [(name, mv, 1.0), (name, mv, -1.0)])
            .map(|(name, mv, sign)| Moved {
                name,
                windows: WindowBuilder::new(mv.scaled(sign * SIGMA_POINT).apply(model), window),
                queue: VecDeque::new(),
                replay: Replay::new(methods, tuning, summary_s, 0.0),
            })
            .collect();
        Some(Self {
            uncertainty,
            methods: methods.to_vec(),
            nominal: Replay::new(methods, tuning, summary_s, 0.0),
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

    /// Feeds the identifier's window to the nominal lanes, and each moved model's window
    /// of the same span to its lanes.
    pub fn feed(&mut self, fed: &FedWindow<'_>) {
        let (w, weights) = (fed.window, fed.weights);
        self.nominal.feed(w, weights, Some(fed.rows));
        for m in &mut self.moved {
            // The builders see the same samples, so their windows come in step; one ahead
            // or behind (it cannot happen) is dropped rather than paired wrongly.
            while m.queue.front().is_some_and(|q| q.t1 < w.t1) {
                m.queue.pop_front();
            }
            if let Some(mw) = m.queue.pop_front().filter(|q| q.t1 == w.t1) {
                m.replay.feed(&mw, weights, None);
            }
        }
    }

    /// One sensitivity per method with a nominal and every moved summary.
    pub fn finish(&self) -> Vec<ModelSensitivity> {
        self.methods
            .iter()
            .filter_map(|&method| self.of_method(method))
            .collect()
    }

    fn of_method(&self, method: Method) -> Option<ModelSensitivity> {
        let nominal = self.nominal.mean(method)?;
        let change = |m: &Moved| -> Option<[f64; 10]> {
            let v = m.replay.mean(method)?;
            Some(std::array::from_fn(|k| v[k] - nominal[k]))
        };
        let mut shifts = Vec::new();
        // `moved` holds each parameter's `+h` copy, then its `-h` copy (`new`).
        for pair in self.moved.chunks(2) {
            let [plus, minus] = pair else { return None };
            shifts.push(MoveShift {
                name: plus.name,
                plus: change(plus)?,
                minus: change(minus)?,
            });
        }
        let sigma = std::array::from_fn(|k| {
            mean_square_error(shifts.iter().map(|s| (s.plus[k], s.minus[k]))).sqrt()
        });
        Some(ModelSensitivity {
            method,
            uncertainty: self.uncertainty,
            shifts,
            sigma,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule is exact for a quadratic response `f = a x + c x^2`, `x ~ N(0, s^2)`:
    /// mean square `a^2 s^2 + 3 c^2 s^4` (variance `a^2 s^2 + 2 c^2 s^4`, mean `c s^2`).
    #[test]
    fn the_mean_square_error_is_exact_for_a_quadratic_response() {
        let (a, c, s) = (2.0, 0.7, 0.3);
        let f = |x: f64| a * x + c * x * x;
        let h = SIGMA_POINT;
        let got = mean_square_error([(f(h * s), f(-h * s))].into_iter());
        let want = a * a * s * s + 3.0 * c * c * s.powi(4);
        assert!((got - want).abs() < 1e-14, "{got} {want}");
        // Linear: the forward difference's square.
        let lin = mean_square_error([(a * h * s, -a * h * s)].into_iter());
        assert!((lin - (a * s).powi(2)).abs() < 1e-14);
    }
}
