//! Savitzky-Golay smoothing of the base channels (attitude, linear and angular velocity)
//! before any differencing (docs/design.md section 12). The motion is smooth and
//! oversampled (0.5 Hz manoeuvre at 200 Hz to 5 kHz), while base-rate noise at the window
//! ends is what dominates the contact method's error (docs/design.md section 8): a local
//! cubic over +-`half_width` keeps a cubic exactly and divides white noise by about
//! sqrt(samples in the half width). It is not free: the manoeuvre's harmonics are bent too.
//! On noise-free `paper-7dof` the grapple preset's object-frame contact LS moves by 0.005%
//! (mass), 0.08 mm and 0.03% (inertia) at +-0.05 s, by 0.07%, 1.1 mm and 0.4% at +-0.1 s;
//! under the paper's noise +-0.05 s gives the smallest error.
//!
//! Widths are given in seconds (or samples) and resolved on the timeline's spacing, so a
//! 1 kHz recording averages five times the samples of a 200 Hz one over the same time.
//! Interior samples of a uniform timeline cost O(1) whatever the width: the centre value of
//! a least-squares quadratic or cubic needs only the running sums `sum y` and
//! `sum k^2 y` over the window (`k` the offset from the centre), slid by one sample at a
//! time and recomputed from scratch every [`RESUM`] samples so rounding cannot build up.
//! The attitude is smoothed as rotation vectors in a chart at a reference attitude that
//! moves with the stream (re-chosen every half width, so it stays within the window),
//! then mapped back. Samples near a
//! segment's ends, or in a window with uneven spacing, use the full least-squares weights.
//! Delays the stream by the larger half width; holds `2 half_width + 2` samples.

use crate::telemetry::AlignedSample;
use nalgebra::{DMatrix, SVector, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// A length on the timeline: samples, or seconds resolved to samples on the spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Extent {
    /// A number of samples.
    Samples(usize),
    /// A time, s; `round(time / spacing)` samples.
    Seconds(f64),
}

impl Extent {
    /// The extent in samples on a timeline with `period` s between samples.
    pub fn samples(self, period: f64) -> usize {
        match self {
            Self::Samples(n) => n,
            Self::Seconds(s) if period > 0.0 => (s / period).round() as usize,
            Self::Seconds(_) => 0,
        }
    }

    /// Whether the extent is zero (no smoothing).
    pub fn is_zero(self) -> bool {
        matches!(self, Self::Samples(0)) || matches!(self, Self::Seconds(s) if s == 0.0)
    }
}

/// Smoother settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothConfig {
    /// Half width for the base rates, each side.
    pub half_width: Extent,
    /// Half width for the attitude, each side (it varies slowest and is the noisiest).
    pub attitude_half_width: Extent,
    /// Polynomial order (3 = cubic).
    pub order: usize,
}

impl Default for SmoothConfig {
    /// +-0.05 s for the rates, +-0.25 s for the attitude (10 and 50 samples at 200 Hz),
    /// cubic.
    fn default() -> Self {
        Self {
            half_width: Extent::Seconds(0.05),
            attitude_half_width: Extent::Seconds(0.25),
            order: 3,
        }
    }
}

/// Samples between recomputations of the running sums from scratch.
pub const RESUM: usize = 256;

/// Centre weight `c_k = alpha - beta k^2` of the least-squares quadratic (= cubic) over
/// `2h + 1` evenly spaced samples: `(alpha, beta)`.
fn centre_weights(h: usize) -> (f64, f64) {
    let h = h as f64;
    let d = (2.0 * h - 1.0) * (2.0 * h + 1.0) * (2.0 * h + 3.0);
    (3.0 * (3.0 * h * h + 3.0 * h - 1.0) / d, 15.0 / d)
}

/// Running sums `sum y_j`, `sum k y_j`, `sum k^2 y_j` over a window of `2h + 1` samples,
/// `k = j - centre`.
#[derive(Debug, Clone, Copy)]
struct Sums<const D: usize> {
    /// Absolute index of the centre sample.
    centre: usize,
    /// Slides since the last recomputation.
    slides: usize,
    s: [SVector<f64, D>; 3],
}

impl<const D: usize> Sums<D> {
    /// The sums over `values` (the window, centre at index `h`).
    fn from_window(centre: usize, values: impl Iterator<Item = SVector<f64, D>>, h: usize) -> Self {
        let mut s = [SVector::zeros(); 3];
        for (j, y) in values.enumerate() {
            let k = j as f64 - h as f64;
            s[0] += y;
            s[1] += y * k;
            s[2] += y * (k * k);
        }
        Self {
            centre,
            slides: 0,
            s,
        }
    }

    /// Moves the centre one sample on: `old` leaves at offset `-h`, `new` enters at `h`.
    fn slide(&mut self, old: SVector<f64, D>, new: SVector<f64, D>, h: usize) {
        let [s0, s1, s2] = self.s;
        let h = h as f64;
        let (s0, s1, s2) = (s0, s1 - s0, s2 - s1 * 2.0 + s0);
        self.s = [
            s0 - old + new,
            s1 + old * (h + 1.0) + new * h,
            s2 - old * ((h + 1.0) * (h + 1.0)) + new * (h * h),
        ];
        self.centre += 1;
        self.slides += 1;
    }

    /// The smoothed centre value.
    fn value(&self, h: usize) -> SVector<f64, D> {
        let (alpha, beta) = centre_weights(h);
        self.s[0] * alpha - self.s[2] * beta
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

/// Half widths resolved to samples, and the spacing they were resolved on.
#[derive(Debug, Clone, Copy)]
struct Resolved {
    rates: usize,
    attitude: usize,
    period: f64,
}

/// Streaming smoother over aligned samples.
pub struct Smoother {
    config: SmoothConfig,
    resolved: Option<Resolved>,
    /// Time and base state of the samples in the windows.
    raw: VecDeque<Point>,
    /// The samples not emitted yet (from `raw[emitted]` on), moved out when smoothed.
    pending: VecDeque<AlignedSample>,
    /// Absolute index of `raw[0]`.
    base: usize,
    /// Absolute indices (in `raw`) of samples whose spacing to the previous one is uneven.
    uneven: VecDeque<usize>,
    emitted: usize,
    segment: Option<usize>,
    rates: WeightCache,
    attitude: WeightCache,
    rate_sums: Option<Sums<6>>,
    /// The sums of the attitude's rotation vectors in the chart at `attitude_ref`.
    attitude_sums: Option<Sums<3>>,
    attitude_ref: Option<UnitQuaternion<f64>>,
    /// The channels smoothed; the others pass through as they came.
    channels: Channels,
}

/// Which of a sample's channels a [`Smoother`] smooths. The two are independent (a
/// channel's result depends only on its own values and the times), so a smoother of the
/// rates gives them bit for bit as a smoother of both, and emits at the same pushes (its
/// delay is the larger half width whichever it smooths).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels {
    /// The base rates and the attitude.
    Both,
    /// The base rates only (the attitude passes through).
    Rates,
}

/// What the smoother's windows need of a sample.
#[derive(Debug, Clone, Copy)]
struct Point {
    t: f64,
    base: crate::telemetry::BaseState,
}

/// The base rates of a sample as one vector `[linear, angular]`.
fn rates_of(s: &Point) -> SVector<f64, 6> {
    let (v, w) = (s.base.linear_velocity, s.base.angular_velocity);
    SVector::<f64, 6>::from_column_slice(&[v.x, v.y, v.z, w.x, w.y, w.z])
}

impl Smoother {
    /// A smoother with `config`.
    pub fn new(config: SmoothConfig) -> Self {
        Self::of(config, Channels::Both)
    }

    /// A smoother with `config` of `channels` only.
    pub fn of(config: SmoothConfig, channels: Channels) -> Self {
        Self {
            config,
            resolved: None,
            raw: VecDeque::new(),
            pending: VecDeque::new(),
            base: 0,
            uneven: VecDeque::new(),
            emitted: 0,
            segment: None,
            rates: WeightCache::default(),
            attitude: WeightCache::default(),
            rate_sums: None,
            attitude_sums: None,
            attitude_ref: None,
            channels,
        }
    }

    /// Feeds one sample; returns the samples now smoothed.
    pub fn push(&mut self, s: AlignedSample) -> Vec<AlignedSample> {
        let mut out = Vec::new();
        self.push_into(s, &mut out);
        out
    }

    /// [`Self::push`], appending the samples now smoothed to `out` (a buffer the caller
    /// keeps, so a push allocates nothing).
    pub fn push_into(&mut self, s: AlignedSample, out: &mut Vec<AlignedSample>) {
        if self.segment.is_some_and(|seg| seg != s.segment) {
            out.extend(self.finish());
        }
        self.segment = Some(s.segment);
        if let Some(prev) = self.raw.back() {
            let d = s.t - prev.t;
            let r = *self.resolved.get_or_insert_with(|| Resolved {
                rates: self.config.half_width.samples(d),
                attitude: self.config.attitude_half_width.samples(d),
                period: d,
            });
            if (d - r.period).abs() > 1e-6 * r.period {
                self.uneven.push_back(self.base + self.raw.len());
            }
        }
        self.raw.push_back(Point {
            t: s.t,
            base: s.base,
        });
        self.pending.push_back(s);
        let Some(r) = self.resolved else {
            return;
        };
        let k = r.rates.max(r.attitude);
        // Emit the sample that now has k samples after it.
        while self.raw.len() > self.emitted + k {
            let mid = self.emitted;
            out.push(self.smoothed(mid, r));
            self.emitted += 1;
            // Keep one sample before the window: the running sums slide it out.
            if self.emitted > k + 1 {
                self.raw.pop_front();
                self.base += 1;
                self.emitted -= 1;
                while self.uneven.front().is_some_and(|&j| j <= self.base) {
                    self.uneven.pop_front();
                }
            }
        }
    }

    /// Flushes what is held (end of stream or segment).
    pub fn finish(&mut self) -> Vec<AlignedSample> {
        let r = self.resolved.unwrap_or(Resolved {
            rates: 0,
            attitude: 0,
            period: 0.0,
        });
        let out = (self.emitted..self.raw.len())
            .map(|i| self.smoothed(i, r))
            .collect();
        self.base += self.raw.len();
        self.raw.clear();
        self.pending.clear();
        self.uneven.clear();
        self.emitted = 0;
        self.rate_sums = None;
        self.attitude_sums = None;
        out
    }

    /// Whether the window of half width `h` around `mid` is whole and evenly spaced, and
    /// the polynomial one whose centre weights [`centre_weights`] gives.
    fn uniform(&self, mid: usize, h: usize) -> bool {
        let (lo, hi) = (self.base + mid - h.min(mid), self.base + mid + h);
        h >= 1
            && mid >= h
            && mid + h < self.raw.len()
            && matches!(self.config.order, 2 | 3)
            && !self.uneven.iter().any(|&j| j > lo && j <= hi)
    }

    /// The sample at `mid`, smoothed with the raw samples within the half widths of it.
    fn smoothed(&mut self, mid: usize, r: Resolved) -> AlignedSample {
        let rates = self.smoothed_rates(mid, r.rates);
        let orientation =
            (self.channels == Channels::Both).then(|| self.smoothed_attitude(mid, r.attitude));
        let mut s = self
            .pending
            .pop_front()
            .expect("a pending sample for every emitted one");
        s.base.linear_velocity = Vector3::new(rates[0], rates[1], rates[2]);
        s.base.angular_velocity = Vector3::new(rates[3], rates[4], rates[5]);
        if let Some(q) = orientation {
            s.base.orientation = q;
        }
        s
    }

    fn smoothed_rates(&mut self, mid: usize, h: usize) -> SVector<f64, 6> {
        let uniform = self.uniform(mid, h);
        let window = Window {
            raw: &self.raw,
            base: self.base,
            mid,
            h,
            order: self.config.order,
        };
        window.fit(
            uniform,
            &mut self.rate_sums,
            RESUM,
            &mut self.rates,
            rates_of,
        )
    }

    fn smoothed_attitude(&mut self, mid: usize, h: usize) -> UnitQuaternion<f64> {
        let uniform = self.uniform(mid, h);
        let window = Window {
            raw: &self.raw,
            base: self.base,
            mid,
            h,
            order: self.config.order,
        };
        // The chart's reference moves on whenever the sums are recomputed (every half
        // width, so it stays inside the window); the full fit uses the sample's own.
        let limit = h.clamp(16, RESUM);
        let q_ref = match self.attitude_ref {
            Some(q) if uniform && window.slides_on(self.attitude_sums.as_ref(), limit) => q,
            _ => {
                self.attitude_sums = None;
                self.raw[mid].base.orientation
            }
        };
        self.attitude_ref = Some(q_ref);
        let q_inv = q_ref.inverse();
        let v = window.fit(
            uniform,
            &mut self.attitude_sums,
            limit,
            &mut self.attitude,
            |p: &Point| (q_inv * p.base.orientation).scaled_axis(),
        );
        q_ref * UnitQuaternion::from_scaled_axis(v)
    }
}

/// The window of half width `h` around sample `mid` of a smoother's samples.
struct Window<'a> {
    raw: &'a VecDeque<Point>,
    /// Absolute index of `raw[0]`.
    base: usize,
    mid: usize,
    h: usize,
    order: usize,
}

impl Window<'_> {
    /// Whether `sums`, of the previous window, can slide on to this one (fewer than
    /// `limit` slides since they were computed from scratch).
    fn slides_on<const D: usize>(&self, sums: Option<&Sums<D>>, limit: usize) -> bool {
        sums.is_some_and(|s| s.centre + 1 == self.base + self.mid && s.slides < limit)
    }

    /// The smoothed value of `value` at the window's centre: by running sums (slid from
    /// the previous window's, or recomputed after `limit` slides) when the window is whole
    /// and evenly spaced (`uniform`), else by the full least-squares weights.
    fn fit<const D: usize>(
        &self,
        uniform: bool,
        sums: &mut Option<Sums<D>>,
        limit: usize,
        weights: &mut WeightCache,
        value: impl Fn(&Point) -> SVector<f64, D>,
    ) -> SVector<f64, D> {
        let (raw, mid, h) = (self.raw, self.mid, self.h);
        if uniform {
            let next = match *sums {
                Some(mut s) if self.slides_on(Some(&s), limit) => {
                    s.slide(value(&raw[mid - h - 1]), value(&raw[mid + h]), h);
                    s
                }
                _ => {
                    Sums::from_window(self.base + mid, raw.range(mid - h..=mid + h).map(&value), h)
                }
            };
            *sums = Some(next);
            return next.value(h);
        }
        let range = mid.saturating_sub(h)..(mid + h + 1).min(raw.len());
        let win = raw.range(range.clone());
        let w = weights.get(win.clone().map(|x| x.t), mid - range.start, self.order);
        w.iter()
            .zip(win)
            .fold(SVector::zeros(), |acc, (wi, x)| acc + value(x) * *wi)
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

    /// The smoother (running sums inside, cached weights at the ends) equals a direct
    /// least-squares fit at every sample, on a uniform timeline with one late sample (every
    /// window that holds it must notice the changed spacing), across a segment boundary
    /// and over enough samples for several recomputations of the running sums. The
    /// attitude is fitted in a chart at a reference that moves every [`RESUM`] samples,
    /// the fresh fit in one at each sample: they agree to second order in the window's
    /// rotation, and exactly for a rotation about a fixed axis.
    #[test]
    fn smoother_equals_a_fresh_fit_at_every_sample() {
        for fixed_axis in [false, true] {
            compare_with_fresh_fit(fixed_axis, 1200);
        }
    }

    fn compare_with_fresh_fit(fixed_axis: bool, n: usize) {
        use crate::telemetry::{BaseState, Wrench};
        let config = SmoothConfig {
            half_width: Extent::Samples(4),
            attitude_half_width: Extent::Samples(6),
            order: 3,
        };
        let t: Vec<f64> = (0..n)
            .map(|i| i as f64 * 0.005 + if i == 30 { 0.0017 } else { 0.0 })
            .collect();
        let segment = |i: usize| usize::from(i >= 45);
        let rate = |x: f64| Vector3::new(x.sin(), (3.0 * x).cos(), x * x * x - x);
        let attitude = |x: f64| {
            if fixed_axis {
                UnitQuaternion::from_scaled_axis(Vector3::new(0.6, -0.8, 0.0) * (0.3 * x - x * x))
            } else {
                UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * x, -x * x, 0.1))
            }
        };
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
            let (w, idx) = fit(4);
            let lin = idx.iter().zip(&w).fold(Vector3::zeros(), |a, (&j, wi)| {
                a + samples[j].base.linear_velocity * *wi
            });
            let scale = 1.0 + lin.norm();
            assert!(
                (got.base.linear_velocity - lin).norm() < 1e-11 * scale,
                "sample {i}: {} vs {}",
                got.base.linear_velocity,
                lin
            );
            let (w, idx) = fit(6);
            let q0 = samples[i].base.orientation;
            let att = idx.iter().zip(&w).fold(Vector3::zeros(), |a, (&j, wi)| {
                a + (q0.inverse() * samples[j].base.orientation).scaled_axis() * *wi
            });
            let want = q0 * UnitQuaternion::from_scaled_axis(att);
            let spread = idx
                .iter()
                .map(|&j| q0.angle_to(&samples[j].base.orientation))
                .fold(0.0, f64::max);
            let tol = if fixed_axis {
                1e-12
            } else {
                0.5 * spread * spread
            };
            let err = got.base.orientation.angle_to(&want);
            assert!(err < tol, "sample {i}: {err}");
        }
    }

    #[test]
    fn white_noise_is_reduced() {
        let w = weights(&(0..25).map(|i| i as f64).collect::<Vec<_>>(), 12, 3);
        let gain: f64 = w.iter().map(|x| x * x).sum();
        assert!(gain < 0.15, "noise variance gain {gain}");
    }
}
