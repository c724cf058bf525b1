//! The paper's measurement noise (Eqs 77-78, Tables 4 and 7; docs/design.md section 16): white
//! `v1`, coloured `v2(t) = x2(t) + 0.01 x2(t - 0.1 s)` and impulses at 30, 35, 40, 55 s, each
//! scaled per component by the channel's signal magnitude (its peak absolute value over
//! the run). Seeded and deterministic.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Noise preset of a scenario. On the command line (`--noise`) the names are read
/// without regard to case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoiseLevel {
    /// Noise-free.
    #[serde(rename = "none")]
    None,
    /// Table 4 and Eqs 77-78 on every noisy channel: white 1%, coloured 1%, impulses.
    #[serde(rename = "paper")]
    Paper,
    /// Table 7 rank A: base channels as `paper`; force sensors white noise 0.1% only.
    A,
    /// Table 7 rank B: base channels as `paper`; force sensors white noise 1% only.
    B,
    /// Table 7 rank C: base channels as `paper`; force sensors white noise 10% only.
    C,
}

impl NoiseLevel {
    /// Every preset, in the order of Table 7 (noise-free first).
    pub const ALL: [Self; 5] = [Self::None, Self::Paper, Self::A, Self::B, Self::C];

    /// Parses `none`, `paper`, `A`, `B`, `C` (case-insensitive).
    pub fn from_name(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Some(Self::None),
            "paper" => Some(Self::Paper),
            "a" => Some(Self::A),
            "b" => Some(Self::B),
            "c" => Some(Self::C),
            _ => None,
        }
    }

    /// The name [`NoiseLevel::from_name`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Paper => "paper",
            Self::A => "A",
            Self::B => "B",
            Self::C => "C",
        }
    }

    /// The noise of a base channel (attitude, base velocities).
    pub fn base_spec(self) -> NoiseSpec {
        match self {
            Self::None => NoiseSpec::NONE,
            _ => NoiseSpec::PAPER,
        }
    }

    /// The noise of a force-sensor channel (contact and wrist wrenches).
    pub fn force_spec(self) -> NoiseSpec {
        let white = |w| NoiseSpec {
            white: w,
            coloured: 0.0,
            impulses: false,
        };
        match self {
            Self::None => NoiseSpec::NONE,
            Self::Paper => NoiseSpec::PAPER,
            Self::A => white(0.001),
            Self::B => white(0.01),
            Self::C => white(0.1),
        }
    }
}

/// A noisy measurement channel (docs/design.md section 16), named as the spike filter's
/// rejections name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoiseChannel {
    /// The base attitude (rotation-vector noise).
    #[serde(rename = "base.attitude")]
    BaseAttitude,
    /// The base linear velocity, base frame, m/s.
    #[serde(rename = "base.linear_velocity")]
    BaseLinearVelocity,
    /// The base angular velocity, base frame, rad/s.
    #[serde(rename = "base.angular_velocity")]
    BaseAngularVelocity,
    /// The contact force, object frame, N.
    #[serde(rename = "contact.force")]
    ContactForce,
    /// The contact torque, object frame, N m.
    #[serde(rename = "contact.torque")]
    ContactTorque,
    /// The wrist force, link n frame, N.
    #[serde(rename = "wrist.force")]
    WristForce,
    /// The wrist torque, link n frame, N m.
    #[serde(rename = "wrist.torque")]
    WristTorque,
}

impl NoiseChannel {
    /// Every channel, in the order of the simulator's random streams (1 to 7).
    pub const ALL: [Self; 7] = [
        Self::BaseAttitude,
        Self::BaseLinearVelocity,
        Self::BaseAngularVelocity,
        Self::ContactForce,
        Self::ContactTorque,
        Self::WristForce,
        Self::WristTorque,
    ];

    /// The name: `base.attitude`, `base.linear_velocity`, `base.angular_velocity`,
    /// `contact.force`, `contact.torque`, `wrist.force`, `wrist.torque`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BaseAttitude => "base.attitude",
            Self::BaseLinearVelocity => "base.linear_velocity",
            Self::BaseAngularVelocity => "base.angular_velocity",
            Self::ContactForce => "contact.force",
            Self::ContactTorque => "contact.torque",
            Self::WristForce => "wrist.force",
            Self::WristTorque => "wrist.torque",
        }
    }

    /// The channel's random stream (1 to 7, docs/design.md section 16): its place in
    /// [`NoiseChannel::ALL`], plus one.
    pub fn stream(self) -> u64 {
        Self::ALL
            .iter()
            .position(|&c| c == self)
            .map_or(0, |i| i as u64 + 1)
    }

    /// The channel of a name [`NoiseChannel::name`] gives.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == s)
    }
}

/// Relative noise levels of one channel, as fractions of the signal magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseSpec {
    /// Standard deviation of the white noise `v1`.
    pub white: f64,
    /// Standard deviation of `x2` in the coloured noise `v2`.
    pub coloured: f64,
    /// Whether the Table 4 impulses are added.
    pub impulses: bool,
}

impl NoiseSpec {
    /// No noise.
    pub const NONE: Self = Self {
        white: 0.0,
        coloured: 0.0,
        impulses: false,
    };
    /// The paper's noise: 1% white, 1% coloured, impulses.
    pub const PAPER: Self = Self {
        white: 0.01,
        coloured: 0.01,
        impulses: true,
    };

    /// True when this adds nothing.
    pub fn is_none(&self) -> bool {
        self.white == 0.0 && self.coloured == 0.0 && !self.impulses
    }
}

/// Table 4: impulse times (s) and strengths (in units of the signal magnitude).
pub const IMPULSES: [(f64, f64); 4] = [(30.0, 1.0), (35.0, -0.5), (40.0, 1.0), (55.0, -0.5)];

/// Delay of the coloured noise's second term, s.
pub const COLOURED_DELAY: f64 = 0.1;

/// Noise generator for one 3-vector channel sampled at a fixed period.
#[derive(Debug, Clone)]
pub struct VectorNoise {
    spec: NoiseSpec,
    magnitude: [f64; 3],
    period: f64,
    delay: usize,
    rng: ChaCha8Rng,
    history: VecDeque<[f64; 3]>,
}

impl VectorNoise {
    /// A generator with per-component signal magnitudes `magnitude`, sample period `period`
    /// (s), seeded by `seed` and the channel's `stream` number.
    pub fn new(spec: NoiseSpec, magnitude: [f64; 3], period: f64, seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        let delay = (COLOURED_DELAY / period).round().max(1.0) as usize;
        Self {
            spec,
            magnitude,
            period,
            delay,
            rng,
            history: VecDeque::with_capacity(delay + 1),
        }
    }

    /// The noise to add to the sample at time `t` (s). Call once per sample, in order.
    pub fn next(&mut self, t: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        if self.spec.is_none() {
            return out;
        }
        let mut draw = || -> f64 { StandardNormal.sample(&mut self.rng) };
        let white = [draw(), draw(), draw()];
        let x2 = [draw(), draw(), draw()];
        let delayed = if self.history.len() == self.delay {
            self.history.pop_front()
        } else {
            None
        };
        self.history.push_back(x2);
        let impulse: f64 = if self.spec.impulses {
            IMPULSES
                .iter()
                .filter(|(ti, _)| (t - ti).abs() < self.period / 2.0)
                .map(|(_, s)| s)
                .sum()
        } else {
            0.0
        };
        for k in 0..3 {
            let coloured = x2[k] + 0.01 * delayed.map_or(0.0, |d| d[k]);
            out[k] = self.magnitude[k]
                * (self.spec.white * white[k] + self.spec.coloured * coloured + impulse);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_noise_has_the_stated_deviation_and_is_seeded() {
        let spec = NoiseSpec {
            white: 0.01,
            coloured: 0.0,
            impulses: false,
        };
        let mut a = VectorNoise::new(spec, [2.0, 4.0, 0.0], 0.005, 7, 1);
        let mut b = VectorNoise::new(spec, [2.0, 4.0, 0.0], 0.005, 7, 1);
        let n = 40_000;
        let mut ss = [0.0; 3];
        for k in 0..n {
            let x = a.next(k as f64 * 0.005);
            assert_eq!(x, b.next(k as f64 * 0.005));
            for i in 0..3 {
                ss[i] += x[i] * x[i];
            }
        }
        let sd: Vec<f64> = ss.iter().map(|s| (s / n as f64).sqrt()).collect();
        assert!((sd[0] - 0.02).abs() < 0.02 * 0.03, "{sd:?}");
        assert!((sd[1] - 0.04).abs() < 0.04 * 0.03, "{sd:?}");
        assert_eq!(sd[2], 0.0);
    }

    #[test]
    fn impulses_land_on_one_sample_each() {
        let spec = NoiseSpec {
            white: 0.0,
            coloured: 0.0,
            impulses: true,
        };
        let mut g = VectorNoise::new(spec, [10.0, 1.0, 1.0], 0.005, 1, 0);
        let hits: Vec<(usize, f64)> = (0..20_001)
            .map(|k| (k, g.next(k as f64 * 0.005)[0]))
            .filter(|(_, x)| *x != 0.0)
            .collect();
        assert_eq!(
            hits,
            vec![(6000, 10.0), (7000, -5.0), (8000, 10.0), (11000, -5.0)]
        );
    }
}
