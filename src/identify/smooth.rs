//! Savitzky-Golay smoothing of the base channels (attitude, linear and angular velocity)
//! before any differencing. The motion is smooth and oversampled (0.5 Hz manoeuvre at
//! 200 Hz), while base-rate noise at the window ends is what dominates the contact
//! method's error (DESIGN.md section 8): a local cubic over +-`half_width` samples keeps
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

fn apply(w: &[f64], v: &[Vector3<f64>]) -> Vector3<f64> {
    w.iter()
        .zip(v)
        .fold(Vector3::zeros(), |acc, (wi, vi)| acc + vi * *wi)
}

/// Streaming smoother over aligned samples.
pub struct Smoother {
    config: SmoothConfig,
    raw: VecDeque<AlignedSample>,
    emitted: usize,
    segment: Option<usize>,
}

impl Smoother {
    /// A smoother with `config`.
    pub fn new(config: SmoothConfig) -> Self {
        Self {
            config,
            raw: VecDeque::new(),
            emitted: 0,
            segment: None,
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
    fn smoothed(&self, mid: usize) -> AlignedSample {
        let window = |k: usize| {
            let lo = mid.saturating_sub(k);
            let hi = (mid + k + 1).min(self.raw.len());
            let win: Vec<&AlignedSample> = self.raw.range(lo..hi).collect();
            let t: Vec<f64> = win.iter().map(|s| s.t).collect();
            (weights(&t, mid - lo, self.config.order), win)
        };
        let mut s = self.raw[mid].clone();
        let (w, win) = window(self.config.half_width);
        let lin: Vec<_> = win.iter().map(|x| x.base.linear_velocity).collect();
        let ang: Vec<_> = win.iter().map(|x| x.base.angular_velocity).collect();
        s.base.linear_velocity = apply(&w, &lin);
        s.base.angular_velocity = apply(&w, &ang);
        let (w, win) = window(self.config.attitude_half_width);
        let q0 = s.base.orientation;
        let att: Vec<_> = win
            .iter()
            .map(|x| (q0.inverse() * x.base.orientation).scaled_axis())
            .collect();
        s.base.orientation = q0 * UnitQuaternion::from_scaled_axis(apply(&w, &att));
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

    #[test]
    fn white_noise_is_reduced() {
        let w = weights(&(0..25).map(|i| i as f64).collect::<Vec<_>>(), 12, 3);
        let gain: f64 = w.iter().map(|x| x * x).sum();
        assert!(gain < 0.15, "noise variance gain {gain}");
    }
}
