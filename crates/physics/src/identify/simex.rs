//! Bias compensation of the base-rate noise by simulation-extrapolation (docs/design.md
//! section 14, "Bias compensation of the base-rate noise"; SIMEX: Cook and Stefanski 1994,
//! "Simulation-extrapolation estimation in parametric measurement error models", JASA 89;
//! Carroll, Ruppert, Stefanski and Crainiceanu 2006, "Measurement Error in Nonlinear
//! Models", chapter 5).
//!
//! The contact rows are nonlinear in the base twist, so its white noise biases the
//! estimate by an amount that is, to leading order, proportional to the noise's variance.
//! The data are identified again `B` times with more white noise of the measured size on
//! the base twist, added before the smoother as the real noise was; the mean change of the
//! LS estimate is the bias of one more noise variance, and the linear extrapolation back
//! through zero variance removes it:
//!
//! ```text
//! sigma_k^2 = sum_i (Delta^4 x_k)_i^2 / (70 n)     per component k of [v_0, w_0] (base frame;
//!                                                  fourth differences of consecutive samples)
//! theta_b   = one-step LS of the data with sigma_add,k e_bk added to x_k, e ~ N(0, 1), b = 1..B
//! rho       = mean_k sigma_k^2 / sigma_add,k^2     (sigma_add: sigma over the first estimate_s;
//!                                                  rho held to [0.5, 2])
//! shift     = -rho (mean_b theta_b - theta)
//! ```
//!
//! The shift is added to every lane's summary and, batch by batch, to the batch-means
//! estimates, so that the interval measures the compensated estimate's own spread.

use super::lane::RowWeights;
use super::output::Method;
use super::regressor::{StatePose, Window, state_pose};
use super::sensitivity::{FedWindow, Replay};
use super::smooth::{Channels, SmoothConfig, Smoother};
use super::windows::{WindowBuilder, WindowConfig, WindowEnds, WindowForces};
use crate::estimate::Tuning;
use crate::model::RobotModel;
use crate::telemetry::{AlignedSample, BaseState};
use nalgebra::{DVector, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Settings of the bias compensation (config key `[bias_compensation]`, docs/design.md
/// section 14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BiasCompensation {
    /// Copies of the data with more base-twist noise (`B`); more copies, less added
    /// scatter (the shift's own variance falls as `1 / B`).
    pub replicates: usize,
    /// Time from the first sample over which the noise is measured before the copies
    /// start, s (the copies lag the identifier by this much).
    pub estimate_s: f64,
    /// The methods compensated.
    pub methods: Vec<Method>,
    /// Seed of the added noise (ChaCha8, one stream per copy).
    pub seed: u64,
}

impl Default for BiasCompensation {
    /// Four copies, two seconds, the contact method, seed 1.
    fn default() -> Self {
        Self {
            replicates: 4,
            estimate_s: 2.0,
            methods: vec![Method::Contact],
            seed: 1,
        }
    }
}

/// What the compensation did to one method (in the run report and `identify --json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RateNoiseCompensation {
    /// Method.
    pub method: Method,
    /// Copies behind the shift.
    pub replicates: usize,
    /// The base twist's measured noise, one standard deviation per component
    /// `[v_x, v_y, v_z, w_x, w_y, w_z]`, base frame, m/s and rad/s.
    pub noise_sd: [f64; 6],
    /// `rho`, the measured noise variance over the added one (module docs).
    pub ratio: f64,
    /// Added to every lane's summary estimate, ten parameters in their units
    /// ([`super::output::PARAMETER_NAMES`] order).
    pub shift: [f64; 10],
}

impl RateNoiseCompensation {
    /// One line for the terminal and the report: what was compensated, from what noise,
    /// and how far the mass moved.
    pub fn describe(&self) -> String {
        let rms =
            |k: usize| (self.noise_sd[k..k + 3].iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        format!(
            "{} lanes' means are compensated for the base-twist noise's bias (SIMEX, {} copies; measured noise {:.3e} m/s linear, {:.3e} rad/s angular, rms per axis; mass moved by {:+.4} kg)",
            self.method.name(),
            self.replicates,
            rms(0),
            rms(3),
            self.shift[0]
        )
    }
}

/// A method's compensation, and the shift of each batch of its batch means (in the order
/// of [`super::lane::Lane::batch_estimates`]; `None` where a copy lacks the batch).
pub struct MethodShift {
    /// The summary's shift and what it came from.
    pub report: RateNoiseCompensation,
    /// Per batch, its shift.
    pub batches: Vec<Option<[f64; 10]>>,
}

/// `s`'s time and base state in a sample of their own, without joint or force data
/// (nothing allocated).
pub(super) fn light(s: &AlignedSample) -> AlignedSample {
    AlignedSample {
        joint_position: DVector::zeros(0),
        joint_velocity: DVector::zeros(0),
        raw_wrist: Vec::new(),
        raw_contact: Vec::new(),
        ..*s
    }
}

/// The base twist `[v_0, w_0]` of a sample, base frame.
fn twist(s: &AlignedSample) -> [f64; 6] {
    let (v, w) = (s.base.linear_velocity, s.base.angular_velocity);
    [v.x, v.y, v.z, w.x, w.y, w.z]
}

/// White-noise variance of each base-twist component from the fourth differences of
/// consecutive samples within a segment: `E (Delta^4 x)^2 = 70 sigma^2` (the binomial
/// weights' squares), while a smooth signal's fourth difference is `O(h^4)`.
#[derive(Debug, Clone, Default)]
struct NoiseMeter {
    last: VecDeque<[f64; 6]>,
    segment: Option<usize>,
    sum: [f64; 6],
    count: usize,
    /// Each component's largest magnitude so far.
    peak: [f64; 6],
}

/// A measured standard deviation below this part of the component's peak is taken as no
/// noise (noise-free data, whose fourth differences are the signal's; float32 rounding
/// is about 3e-8 of the value): the copies add none there. Noise that small would reach
/// a parameter only through directions the data barely excite, where a copy's
/// least-squares solution answers the added noise rather than a bias.
const NOISE_FLOOR: f64 = 1e-6;

impl NoiseMeter {
    fn push(&mut self, s: &AlignedSample) {
        if self.segment != Some(s.segment) {
            self.last.clear();
            self.segment = Some(s.segment);
        }
        let x = twist(s);
        for (p, v) in self.peak.iter_mut().zip(x) {
            *p = p.max(v.abs());
        }
        self.last.push_back(x);
        if self.last.len() > 5 {
            self.last.pop_front();
        }
        if self.last.len() == 5 {
            const BINOMIAL: [f64; 5] = [1.0, -4.0, 6.0, -4.0, 1.0];
            for k in 0..6 {
                let d: f64 = self.last.iter().zip(BINOMIAL).map(|(x, c)| c * x[k]).sum();
                self.sum[k] += d * d;
            }
            self.count += 1;
        }
    }

    /// One standard deviation per component (zeros before five samples, and below
    /// [`NOISE_FLOOR`] of the component's peak).
    fn sd(&self) -> [f64; 6] {
        let n = (70 * self.count.max(1)) as f64;
        std::array::from_fn(|k| {
            let sd = (self.sum[k] / n).sqrt();
            if sd > NOISE_FLOOR * self.peak[k] {
                sd
            } else {
                0.0
            }
        })
    }
}

/// Fourth differences measured before the copies start, however short `estimate_s` is
/// (the variance is then known to about 30 %, which `rho` corrects at the end).
const MIN_DIFFERENCES: usize = 20;

/// The range `rho` is held to. The shift's own scatter grows as `rho` (its linear noise
/// term is `rho` times the copies' response to noise of the added size), so a first
/// estimate far below the run's noise (a quiet start, or noise-free data whose "noise" is
/// the signal's fourth difference, larger where the manoeuvre is) must not be scaled up
/// without bound.
const RATIO_LIMITS: [f64; 2] = [0.5, 2.0];

/// One copy of the data with noise added: its own smoother of the rates, kinematic
/// windows and LS lanes. The noise is on the base twist only, so the copy's smoothed
/// attitude, its pose and the force integrals of its windows are the identifier's
/// ([`Simex::smoothed`], [`WindowForces`]); it integrates only the kinematics.
struct Replicate {
    rng: ChaCha8Rng,
    /// Smooths the copy's base rates ([`Channels::Rates`]).
    smoother: Option<Smoother>,
    /// The copy's samples last smoothed (only their rates are taken), kept to be reused.
    ready: Vec<AlignedSample>,
    /// The copy's smoothed base states waiting for the identifier's smoothed sample of
    /// the same time.
    rates: VecDeque<BaseState>,
    windows: WindowBuilder,
    /// Windows laid and waiting for the identifier's force integrals of the same span.
    ends: VecDeque<WindowEnds>,
    /// The number, in the identifier's windows, of the one `ends`' front pairs with.
    next: usize,
    /// Windows made before the row weights were known.
    waiting: Vec<Window>,
    replay: Replay,
}

impl Replicate {
    /// `s`'s base state with this copy's next draw of noise, of deviations `sd`, added to
    /// the twist.
    fn noisy(&mut self, s: &AlignedSample, sd: &[f64; 6]) -> BaseState {
        let e: [f64; 6] = std::array::from_fn(|k| {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            sd[k] * z
        });
        let mut base = s.base;
        base.linear_velocity += Vector3::new(e[0], e[1], e[2]);
        base.angular_velocity += Vector3::new(e[3], e[4], e[5]);
        base
    }

    /// Smooths the copy's noisy rates of the held sample `s` (times and base state
    /// only: the rates smoother needs nothing else) and queues the base states smoothed
    /// now.
    fn smooth(&mut self, s: &AlignedSample, sd: &[f64; 6]) {
        let light = AlignedSample {
            base: self.noisy(s, sd),
            ..light(s)
        };
        match &mut self.smoother {
            Some(m) => {
                m.push_into(light, &mut self.ready);
                self.rates.extend(self.ready.drain(..).map(|s| s.base));
            }
            None => self.rates.push_back(light.base),
        }
    }

    /// Consumes the identifier's smoothed sample `s` (its pose `pose`) with the twist
    /// of this copy's next smoothed base state; `s`'s twist is overwritten.
    fn consume_next(
        &mut self,
        s: &mut AlignedSample,
        pose: &StatePose,
        weights: Option<&[RowWeights; 2]>,
    ) {
        let b = self.rates.pop_front().expect("a smoothed twist");
        s.base.linear_velocity = b.linear_velocity;
        s.base.angular_velocity = b.angular_velocity;
        self.consume(s, Some(pose), weights);
    }

    fn consume(
        &mut self,
        s: &AlignedSample,
        pose: Option<&StatePose>,
        weights: Option<&[RowWeights; 2]>,
    ) {
        if let Some(e) = self.windows.push_kinematic(s, pose) {
            self.ends.push_back(e);
        }
        if let Some(weights) = weights {
            self.consume_waiting(weights);
        }
    }

    /// Completes the laid windows whose force integrals the identifier has laid
    /// (`forces[k]` is its window number `base + k`): the two builders lay the same
    /// windows in the same order, so they pair one to one.
    fn pair(&mut self, forces: &VecDeque<WindowForces>, base: usize) {
        while let Some(f) = self.next.checked_sub(base).and_then(|k| forces.get(k)) {
            let Some(e) = self.ends.pop_front() else {
                return;
            };
            self.next += 1;
            self.waiting.extend(e.complete(f));
        }
    }

    /// Flushes the copy's rates smoother into its queue.
    fn flush(&mut self) {
        if let Some(m) = &mut self.smoother {
            self.rates.extend(m.finish().into_iter().map(|s| s.base));
        }
    }

    /// Completes and solves the last windows.
    fn finish(
        &mut self,
        weights: &[RowWeights; 2],
        (forces, base): (&VecDeque<WindowForces>, usize),
    ) {
        self.pair(forces, base);
        self.consume_waiting(weights);
    }

    fn consume_waiting(&mut self, weights: &[RowWeights; 2]) {
        for w in std::mem::take(&mut self.waiting) {
            self.replay.feed(&w, weights, None);
        }
    }
}

/// The copies behind [`RateNoiseCompensation`]: fed the identifier's conditioned samples
/// (before its smoother) and its windows, finished into one shift per method.
pub struct Simex {
    config: BiasCompensation,
    meter: NoiseMeter,
    start: Option<f64>,
    /// Samples held until the noise is measured (times and base state only).
    held: Vec<AlignedSample>,
    /// The identifier's smoothed samples, with their poses, waiting for the copies'
    /// smoothed twists of the same time.
    shared: VecDeque<(AlignedSample, Option<StatePose>)>,
    /// The standard deviations added, fixed when the copies start.
    added: Option<[f64; 6]>,
    replicates: Vec<Replicate>,
    /// The analysis model, for the pose of a smoothed sample that comes without one.
    model: RobotModel,
    /// The identifier's own windows, solved by the same one-step LS with batch means.
    nominal: Replay,
    /// The force integrals of the identifier's windows not yet paired by every copy;
    /// the front is its window number `forces_base`.
    forces: VecDeque<WindowForces>,
    forces_base: usize,
}

/// What the copies share with the identifier.
pub struct SimexSetup<'a> {
    /// The analysis model.
    pub model: &'a RobotModel,
    /// The identifier's windows.
    pub window: WindowConfig,
    /// The identifier's smoother.
    pub smooth: Option<SmoothConfig>,
    /// The identifier's tuning.
    pub tuning: &'a Tuning,
    /// Summary span, s.
    pub summary_s: f64,
    /// Batch length of the batch means, s.
    pub batch_s: f64,
}

impl Simex {
    /// The copies of `config`, each like the identifier of `setup`; `None` with no copy
    /// or no method.
    pub fn new(config: BiasCompensation, setup: SimexSetup<'_>) -> Option<Self> {
        if config.replicates == 0 || config.methods.is_empty() {
            return None;
        }
        let replay = || {
            Replay::new(
                &config.methods,
                setup.tuning,
                setup.summary_s,
                setup.batch_s,
            )
        };
        // The copies' state points need the robot momentum only for the momentum method.
        let momentum = config.methods.contains(&Method::Momentum);
        let replicates = (0..config.replicates)
            .map(|b| {
                let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                rng.set_stream(b as u64);
                Replicate {
                    rng,
                    smoother: setup.smooth.map(|c| Smoother::of(c, Channels::Rates)),
                    ready: Vec::new(),
                    rates: VecDeque::new(),
                    windows: WindowBuilder::kinematic(setup.model.clone(), setup.window, momentum),
                    ends: VecDeque::new(),
                    next: 0,
                    waiting: Vec::new(),
                    replay: replay(),
                }
            })
            .collect();
        Some(Self {
            nominal: replay(),
            config,
            meter: NoiseMeter::default(),
            start: None,
            held: Vec::new(),
            added: None,
            replicates,
            shared: VecDeque::new(),
            model: setup.model.clone(),
            forces: VecDeque::new(),
            forces_base: 0,
        })
    }

    /// Feeds one conditioned sample, as the identifier's smoother gets it (before
    /// [`Self::smoothed`] gets it smoothed); `weights` are the identifier's row weights
    /// once fixed.
    pub fn push(&mut self, s: &AlignedSample, weights: Option<&[RowWeights; 2]>) {
        self.meter.push(s);
        let t0 = *self.start.get_or_insert(s.t);
        match self.added {
            Some(sd) => self.push_copies(s, &sd),
            None => {
                self.held.push(light(s));
                if s.t - t0 >= self.config.estimate_s && self.meter.count >= MIN_DIFFERENCES {
                    self.start_copies(weights);
                }
            }
        }
    }

    /// Fixes the added noise at the noise measured so far and feeds the held samples.
    fn start_copies(&mut self, weights: Option<&[RowWeights; 2]>) {
        let sd = self.meter.sd();
        self.added = Some(sd);
        for s in std::mem::take(&mut self.held) {
            self.push_copies(&s, &sd);
        }
        self.drain(weights);
    }

    /// Feeds `s` to every copy's rates smoother with its own noise of deviations `sd`
    /// added.
    fn push_copies(&mut self, s: &AlignedSample, sd: &[f64; 6]) {
        for r in &mut self.replicates {
            r.smooth(s, sd);
        }
    }

    /// Takes the identifier's smoothed sample `s` and its pose (from the identifier's
    /// window builder; computed here when `None`). The added noise is on the twist only,
    /// so every copy's smoothed attitude is `s`'s bit for bit (the smoother's channels
    /// are independent, and the copies' smoothers emit at the same pushes as the
    /// identifier's), and so is its pose: each copy takes `s` with its own smoothed
    /// twist.
    pub fn smoothed(
        &mut self,
        s: AlignedSample,
        pose: Option<StatePose>,
        weights: Option<&[RowWeights; 2]>,
    ) {
        self.shared.push_back((s, pose));
        if self.added.is_some() {
            self.drain(weights);
        }
    }

    /// Consumes the smoothed samples that every copy has the twist of, and pairs the
    /// windows laid.
    fn drain(&mut self, weights: Option<&[RowWeights; 2]>) {
        while self.replicates.iter().all(|r| !r.rates.is_empty()) {
            let Some((mut s, pose)) = self.shared.pop_front() else {
                break;
            };
            let pose = pose.unwrap_or_else(|| state_pose(&self.model, &s.base, &s.joint_position));
            for r in &mut self.replicates {
                r.consume_next(&mut s, &pose, weights);
            }
        }
        self.pair();
    }

    /// Takes the force integrals of a window the identifier's builder laid (skipped ones
    /// too), for the copies' window of the same span.
    pub fn laid(&mut self, forces: WindowForces) {
        self.forces.push_back(forces);
        self.pair();
    }

    /// Pairs every copy's laid windows with the identifier's force integrals, and drops
    /// those every copy has paired.
    fn pair(&mut self) {
        let (forces, base) = (&self.forces, self.forces_base);
        self.replicates
            .iter_mut()
            .for_each(|r| r.pair(forces, base));
        let done = self.replicates.iter().map(|r| r.next).min().unwrap_or(base);
        while self.forces_base < done && self.forces.pop_front().is_some() {
            self.forces_base += 1;
        }
    }

    /// Feeds the identifier's window to the nominal lanes.
    pub fn feed(&mut self, fed: &FedWindow<'_>) {
        self.nominal.feed(fed.window, fed.weights, Some(fed.rows));
    }

    /// Flushes the copies and returns each compensated method's shift.
    pub fn finish(&mut self, weights: &[RowWeights; 2]) -> Vec<MethodShift> {
        if self.added.is_none() {
            self.start_copies(Some(weights));
        }
        for r in &mut self.replicates {
            r.flush();
        }
        self.drain(Some(weights));
        let forces = (&self.forces, self.forces_base);
        for r in &mut self.replicates {
            r.finish(weights, forces);
        }
        let ratio = self.ratio();
        let methods = self.config.methods.clone();
        methods
            .into_iter()
            .filter_map(|m| self.of_method(m, ratio))
            .collect()
    }

    /// `rho`: the measured variance over the added one, averaged over the components that
    /// had noise added (1 when none had: nothing was added, the shift is then 0), and
    /// held within [`RATIO_LIMITS`].
    fn ratio(&self) -> f64 {
        let (measured, added) = (self.meter.sd(), self.added.unwrap_or_default());
        let r: Vec<f64> = (0..6)
            .filter(|&k| added[k] > 0.0)
            .map(|k| (measured[k] / added[k]).powi(2))
            .collect();
        if r.is_empty() {
            return 1.0;
        }
        let [low, high] = RATIO_LIMITS;
        (r.iter().sum::<f64>() / r.len() as f64).clamp(low, high)
    }

    fn of_method(&mut self, method: Method, ratio: f64) -> Option<MethodShift> {
        let nominal = self.nominal.mean(method)?;
        let copies: Vec<[f64; 10]> = self
            .replicates
            .iter()
            .map(|r| r.replay.mean(method))
            .collect::<Option<_>>()?;
        let shift = extrapolated_shift(&nominal, &copies, ratio);
        let batches = self.batch_shifts(method, ratio);
        Some(MethodShift {
            report: RateNoiseCompensation {
                method,
                replicates: copies.len(),
                noise_sd: self.meter.sd(),
                ratio,
                shift,
            },
            batches,
        })
    }

    /// Each batch's shift, from the nominal's and the copies' batch estimates (the same
    /// windows, so the same batches); empty when they do not line up.
    fn batch_shifts(&mut self, method: Method, ratio: f64) -> Vec<Option<[f64; 10]>> {
        let Some(nominal) = self.nominal.batches(method) else {
            return Vec::new();
        };
        let copies: Option<Vec<_>> = self
            .replicates
            .iter_mut()
            .map(|r| r.replay.batches(method))
            .collect();
        let Some(copies) = copies.filter(|c| c.iter().all(|b| b.len() == nominal.len())) else {
            return Vec::new();
        };
        (0..nominal.len())
            .map(|j| {
                let theta: [f64; 10] = nominal[j].as_deref()?.try_into().ok()?;
                let moved: Vec<[f64; 10]> = copies
                    .iter()
                    .map(|c| c[j].as_deref().and_then(|e| e.try_into().ok()))
                    .collect::<Option<_>>()?;
                Some(extrapolated_shift(&theta, &moved, ratio))
            })
            .collect()
    }
}

/// `-rho (mean_b theta_b - theta)` (module docs).
fn extrapolated_shift(theta: &[f64; 10], copies: &[[f64; 10]], ratio: f64) -> [f64; 10] {
    let b = copies.len().max(1) as f64;
    std::array::from_fn(|k| -ratio * (copies.iter().map(|c| c[k]).sum::<f64>() / b - theta[k]))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, w: [f64; 6]) -> AlignedSample {
        let zero = crate::telemetry::Wrench {
            force: Vector3::zeros(),
            torque: Vector3::zeros(),
        };
        AlignedSample {
            t,
            time_ns: (t * 1e9) as u64,
            segment: 0,
            base: BaseState {
                linear_velocity: Vector3::new(w[0], w[1], w[2]),
                angular_velocity: Vector3::new(w[3], w[4], w[5]),
                ..BaseState::at_rest()
            },
            joint_position: DVector::zeros(0),
            joint_velocity: DVector::zeros(0),
            wrist: zero,
            contact: zero,
            raw_wrist: Vec::new(),
            raw_contact: Vec::new(),
        }
    }

    /// White noise of known size on a smooth signal: the fourth differences measure the
    /// noise (within 3 % over 20 000 samples) and not the signal; noise below the floor
    /// (1e-6 of the peak, here 5e-7) reads as none.
    #[test]
    fn the_meter_measures_white_noise_and_ignores_a_smooth_signal() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sd = [0.01, 0.02, 0.0, 1e-3, 2e-3, 5e-7];
        let mut meter = NoiseMeter::default();
        for i in 0..20_000 {
            let t = i as f64 * 0.005;
            let x: [f64; 6] = std::array::from_fn(|k| {
                let z: f64 = StandardNormal.sample(&mut rng);
                (0.5 * t).sin() + 0.2 * (1.3 * t).cos() + sd[k] * z
            });
            meter.push(&sample(t, x));
        }
        let got = meter.sd();
        for k in 0..6 {
            if sd[k] < 1e-6 {
                assert_eq!(got[k], 0.0, "{k}: {got:?}");
            } else {
                assert!((got[k] / sd[k] - 1.0).abs() < 0.03, "{k}: {got:?}");
            }
        }
    }

    /// The extrapolation: a bias linear in the noise variance is removed exactly, and a
    /// ratio scales the step back.
    #[test]
    fn the_linear_extrapolation_removes_a_bias_linear_in_the_variance() {
        // theta(var) = truth + q var; the data have var = 1, a copy var = 1 + 1/rho.
        let (truth, q, rho) = (2.0, 0.3, 0.5);
        let theta = [truth + q; 10];
        let copy = [truth + q * (1.0 + 1.0 / rho); 10];
        let shift = extrapolated_shift(&theta, &[copy, copy], rho);
        assert!(
            shift.iter().all(|s| (theta[0] + s - truth).abs() < 1e-15),
            "{shift:?}"
        );
    }
}
