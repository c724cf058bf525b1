//! Savitzky-Golay smoothing of the base channels (attitude, linear and angular velocity)
//! before any differencing. The motion is smooth and oversampled (0.5 Hz manoeuvre at
//! 200 Hz), while base-rate noise at the window ends is what dominates the contact
//! method's error (docs/design.md section 8): a local cubic over +-`half_width` samples keeps
//! a cubic exactly and divides white noise by about sqrt(half_width). It is not free: the
//! manoeuvre's harmonics are bent too. On noise-free `paper-7dof` the grapple preset's
//! object-frame contact LS moves by 0.005% (mass), 0.08 mm and 0.03% (inertia) at ±10,
//! by 0.07%, 1.1 mm and 0.4% at ±20; under the paper's noise ±10 gives the smallest error.
//! Delays the stream by `half_width` samples; holds `2 half_width + 1` samples.

use crate::align::AlignedSample;
use nalgebra::{DMatrix, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// Smoother settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothConfig {
    /// Samples each side.
    pub half_width: usize,
    /// Samples each side for the attitude (it varies slowest and is the noisiest).
    pub attitude_half_width: usize,
    /// Polynomial order (3 = cubic).
    pub order: usize,
}

impl Default for SmoothConfig {
    fn default() -> Self {
        Self {
            half_width: 10,
            attitude_half_width: 50,
            order: 3,
        }
    }
}

/// Weights that evaluate, at time `t[mid]`, the least-squares polynomial of `order` through
/// samples at times `t` (fewer points than order + 1: the sample itself).
fn weights(t: &[f64], mid: usize, order: usize) -> Vec<f64> {
    let n = t.len();
    let p = order.min(n.saturating_sub(1));
    let scale = t
        .iter()
        .map(|x| (x - t[mid]).abs())
        .fold(0.0, f64::max)
        .max(1e-12);
    let v = DMatrix::from_fn(n, p + 1, |i, j| ((t[i] - t[mid]) / scale).powi(j as i32));
    let vtv = v.transpose() * &v;
    match vtv.try_inverse() {
        Some(inv) => {
            let row = inv.row(0) * v.transpose();
            row.iter().copied().collect()
        }
        None => (0..n).map(|i| if i == mid { 1.0 } else { 0.0 }).collect(),
    }
}

/// The weights of the last window of one width, kept while the spacing repeats: on a
/// uniform timeline every interior window has the same offsets, so the least-squares solve
/// runs once per segment end instead of once per sample.
#[derive(Default)]
struct WeightCache {
    /// `t[i] - t[mid]` of the cached window, s.
    offsets: Vec<f64>,
    mid: usize,
    weights: Vec<f64>,
    /// Scratch for the current window's offsets.
    scratch: Vec<f64>,
}

impl WeightCache {
    /// Offsets may differ by this fraction of the window's span and still reuse the
    /// weights (timestamp rounding; the weights then differ by about as much).
    const TOLERANCE: f64 = 1e-9;

    /// Weights for the window `t` (evaluated at `t[mid]`).
    fn get(&mut self, t: impl Iterator<Item = f64> + Clone, mid: usize, order: usize) -> &[f64] {
        let t_mid = t.clone().nth(mid).unwrap_or(0.0);
        self.scratch.clear();
        self.scratch.extend(t.map(|x| x - t_mid));
        let span = self.scratch.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let same = mid == self.mid
            && self.scratch.len() == self.offsets.len()
            && self
                .scratch
                .iter()
                .zip(&self.offsets)
                .all(|(a, b)| (a - b).abs() <= Self::TOLERANCE * span);
        if !same {
            self.weights = weights(&self.scratch, mid, order);
            std::mem::swap(&mut self.offsets, &mut self.scratch);
            self.mid = mid;
        }
        &self.weights
    }
}

/// Streaming smoother over aligned samples.
pub struct Smoother {
    config: SmoothConfig,
    raw: VecDeque<AlignedSample>,
    emitted: usize,
    segment: Option<usize>,
    rates: WeightCache,
    attitude: WeightCache,
}

impl Smoother {
    /// A smoother with `config`.
    pub fn new(config: SmoothConfig) -> Self {
        Self {
            config,
            raw: VecDeque::new(),
            emitted: 0,
            segment: None,
            rates: WeightCache::default(),
            attitude: WeightCache::default(),
        }
    }

    /// Feeds one sample; returns the samples now smoothed.
    pub fn push(&mut self, s: AlignedSample) -> Vec<AlignedSample> {
        let mut out = Vec::new();
        if self.segment.is_some_and(|seg| seg != s.segment) {
            out.extend(self.finish());
        }
        self.segment = Some(s.segment);
        self.raw.push_back(s);
        let k = self.config.half_width.max(self.config.attitude_half_width);
        // Emit the sample that now has k samples after it.
        while self.raw.len() > self.emitted + k {
            let mid = self.emitted;
            out.push(self.smoothed(mid));
            self.emitted += 1;
            if self.emitted > k {
                self.raw.pop_front();
                self.emitted -= 1;
            }
        }
        out
    }

    /// Flushes what is held (end of stream or segment).
    pub fn finish(&mut self) -> Vec<AlignedSample> {
        let out = (self.emitted..self.raw.len())
            .map(|i| self.smoothed(i))
            .collect();
        self.raw.clear();
        self.emitted = 0;
        out
    }

    /// The sample at `mid`, smoothed with the raw samples within `half_width` of it.
    fn smoothed(&mut self, mid: usize) -> AlignedSample {
        let order = self.config.order;
        let range = |k: usize| mid.saturating_sub(k)..(mid + k + 1).min(self.raw.len());
        let mut s = self.raw[mid].clone();

        let r = range(self.config.half_width);
        let win = self.raw.range(r.clone());
        let w = self
            .rates
            .get(win.clone().map(|x| x.t), mid - r.start, order);
        let (mut lin, mut ang) = (Vector3::zeros(), Vector3::zeros());
        for (wi, x) in w.iter().zip(win) {
            lin += x.base.linear_velocity * *wi;
            ang += x.base.angular_velocity * *wi;
        }
        s.base.linear_velocity = lin;
        s.base.angular_velocity = ang;

        let r = range(self.config.attitude_half_width);
        let win = self.raw.range(r.clone());
        let w = self
            .attitude
            .get(win.clone().map(|x| x.t), mid - r.start, order);
        let q0_inv = s.base.orientation.inverse();
        let att = w.iter().zip(win).fold(Vector3::zeros(), |acc, (wi, x)| {
            acc + (q0_inv * x.base.orientation).scaled_axis() * *wi
        });
        s.base.orientation *= UnitQuaternion::from_scaled_axis(att);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_reproduce_cubics_and_sum_to_one() {
        let t: Vec<f64> = (0..9)
            .map(|i| i as f64 * 0.1 + 0.03 * (i % 2) as f64)
            .collect();
        for mid in [0, 4, 8] {
            let w = weights(&t, mid, 3);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let f = |x: f64| 1.0 - 2.0 * x + 0.5 * x * x * x;
            let est: f64 = w.iter().zip(&t).map(|(wi, x)| wi * f(*x)).sum();
            assert!((est - f(t[mid])).abs() < 1e-10, "{est}");
        }
    }

    /// The smoother with its weight cache equals a direct least-squares fit at every
    /// sample, on a uniform timeline with one late sample (the cache must notice the
    /// changed spacing in every window that holds it) and across a segment boundary.
    #[test]
    fn cached_weights_equal_a_fresh_fit_at_every_sample() {
        use crate::telemetry::{BaseState, Wrench};
        let config = SmoothConfig {
            half_width: 4,
            attitude_half_width: 6,
            order: 3,
        };
        let t: Vec<f64> = (0..60)
            .map(|i| i as f64 * 0.005 + if i == 30 { 0.0017 } else { 0.0 })
            .collect();
        let segment = |i: usize| usize::from(i >= 45);
        let rate = |x: f64| Vector3::new(x.sin(), (3.0 * x).cos(), x * x * x - x);
        let attitude =
            |x: f64| UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * x, -x * x, 0.1));
        let zero = Wrench {
            force: Vector3::zeros(),
            torque: Vector3::zeros(),
        };
        let samples: Vec<AlignedSample> = t
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let mut base = BaseState::at_rest();
                base.linear_velocity = rate(x) + Vector3::new(1e-3 * (i % 3) as f64, 0.0, 0.0);
                base.angular_velocity = rate(2.0 * x);
                base.orientation = attitude(x);
                AlignedSample {
                    t: x,
                    time_ns: (x * 1e9) as u64,
                    segment: segment(i),
                    base,
                    joint_position: nalgebra::DVector::zeros(0),
                    joint_velocity: nalgebra::DVector::zeros(0),
                    wrist: zero,
                    contact: zero,
                    raw_wrist: Vec::new(),
                    raw_contact: Vec::new(),
                }
            })
            .collect();
        let mut smoother = Smoother::new(config);
        let mut out = Vec::new();
        for s in samples.clone() {
            out.extend(smoother.push(s));
        }
        out.extend(smoother.finish());
        assert_eq!(out.len(), samples.len());
        for (i, got) in out.iter().enumerate() {
            // the fresh fit: the same segment's samples within the half width
            let fit = |k: usize| {
                let idx: Vec<usize> = (i.saturating_sub(k)..(i + k + 1).min(samples.len()))
                    .filter(|&j| segment(j) == segment(i))
                    .collect();
                let times: Vec<f64> = idx.iter().map(|&j| t[j]).collect();
                let mid = idx.iter().position(|&j| j == i).unwrap();
                (weights(&times, mid, 3), idx)
            };
            let (w, idx) = fit(config.half_width);
            let lin = idx.iter().zip(&w).fold(Vector3::zeros(), |a, (&j, wi)| {
                a + samples[j].base.linear_velocity * *wi
            });
            assert!(
                (got.base.linear_velocity - lin).norm() < 1e-12,
                "sample {i}"
            );
            let (w, idx) = fit(config.attitude_half_width);
            let q0 = samples[i].base.orientation;
            let att = idx.iter().zip(&w).fold(Vector3::zeros(), |a, (&j, wi)| {
                a + (q0.inverse() * samples[j].base.orientation).scaled_axis() * *wi
            });
            let want = q0 * UnitQuaternion::from_scaled_axis(att);
            assert!(got.base.orientation.angle_to(&want) < 1e-12, "sample {i}");
        }
    }

    #[test]
    fn white_noise_is_reduced() {
        let w = weights(&(0..25).map(|i| i as f64).collect::<Vec<_>>(), 12, 3);
        let gain: f64 = w.iter().map(|x| x * x).sum();
        assert!(gain < 0.15, "noise variance gain {gain}");
    }
}
