//! Integration of sampled signals over windows (docs/design.md section 11), as running
//! (prefix) integrals: each sample stores the integral from the stream's first sample to
//! itself, so the integral over any window `[t0, t1]` is `C(t1) - C(t0)`, two lookups and a
//! partial interval at each end, whatever the window's length or the sample rate.
//!
//! Three rules, each integrating interval `[t_{j-1}, t_j]` with the polynomial through the
//! nearest samples (centred on the interval, one-sided at the ends of the stream):
//! * trapezoid: the line through its two samples (second order);
//! * Simpson: the cubic through `t_{j-2} .. t_{j+1}` (fourth order, exact for cubics like
//!   Simpson's rule; unlike composite Simpson it has no pairing of intervals, so it can
//!   be summed once and shared by every window);
//! * quintic: the quintic through `t_{j-3} .. t_{j+2}` (sixth order).
//!
//! A window endpoint between two samples integrates the same polynomial up to the endpoint.
//! Every polynomial is built in coordinates local to its interval (`t - t_{j-1}`), so the
//! size of the absolute time, an hour into a recording, costs no precision; an endpoint a
//! rounding error away from a sample leaves a negligible partial interval, not a
//! near-singular node.

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::ops::{Add, Mul, Sub};

/// The integration rule for force integrals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Rule {
    /// Trapezoid rule (the paper's implicit choice), second order.
    Trapezoid,
    /// Fourth order, like Simpson's rule: per interval, the cubic through the four nearest
    /// samples.
    Simpson,
    /// Sixth order: per interval, the quintic through the six nearest samples. Exact for
    /// quintics; at 100 Hz as exact as the fourth-order rule at 200 Hz or better.
    Quintic,
}

impl Rule {
    /// Samples in each interval's polynomial.
    pub fn points(self) -> usize {
        match self {
            Self::Trapezoid => 2,
            Self::Simpson => 4,
            Self::Quintic => 6,
        }
    }
}

/// Most samples in one polynomial.
const MAX_POINTS: usize = 6;

/// Values that can be integrated: vectors of a fixed size over `f64`.
pub trait Integrand:
    Copy + Default + Add<Output = Self> + Sub<Output = Self> + Mul<f64, Output = Self>
{
}

impl<T> Integrand for T where
    T: Copy + Default + Add<Output = T> + Sub<Output = T> + Mul<f64, Output = T>
{
}

/// Weights `w` such that `sum w_j f(x_j)` integrates, over `[a, b]`, the polynomial through
/// the points `(x_j, f_j)` (distinct `x`, given in local coordinates near zero; at most
/// [`MAX_POINTS`]).
fn lagrange_weights(x: &[f64], a: f64, b: f64) -> [f64; MAX_POINTS] {
    let n = x.len().min(MAX_POINTS);
    let mut w = [0.0; MAX_POINTS];
    for j in 0..n {
        // Monomial coefficients of prod_{p != j} (x - x_p), lowest degree first.
        let mut c = [0.0; MAX_POINTS];
        c[0] = 1.0;
        let mut deg = 0;
        let mut denom = 1.0;
        for (p, &xp) in x[..n].iter().enumerate() {
            if p == j {
                continue;
            }
            for k in (0..=deg).rev() {
                c[k + 1] += c[k];
                c[k] *= -xp;
            }
            deg += 1;
            denom *= x[j] - xp;
        }
        // Integral of sum c_k x^k over [a, b], by Horner on the primitive.
        let prim = |t: f64| {
            let mut s = 0.0;
            for k in (0..n).rev() {
                s = s * t + c[k] / (k + 1) as f64;
            }
            s * t
        };
        w[j] = (prim(b) - prim(a)) / denom;
    }
    w
}

/// The weights of the last closed interval, kept while the spacing repeats.
#[derive(Debug, Clone, Copy, Default)]
struct WeightCache {
    /// Offsets of the stencil's samples from the interval's start, s.
    offsets: [f64; MAX_POINTS],
    len: usize,
    weights: [f64; MAX_POINTS],
}

impl WeightCache {
    /// Offsets may differ by this fraction of the interval and reuse the weights.
    const TOLERANCE: f64 = 1e-9;

    fn get(&mut self, x: &[f64], b: f64) -> [f64; MAX_POINTS] {
        let same = x.len() == self.len
            && x.iter()
                .zip(&self.offsets)
                .all(|(p, q)| (p - q).abs() <= Self::TOLERANCE * b);
        if !same {
            self.weights = lagrange_weights(x, 0.0, b);
            self.offsets[..x.len()].copy_from_slice(x);
            self.len = x.len();
        }
        self.weights
    }
}

/// One sample of a running integral: its time, value, and the integral from the stream's
/// first sample to it (`None` until the samples its interval needs have arrived).
#[derive(Debug, Clone, Copy)]
struct Node<T> {
    t: f64,
    f: T,
    prefix: Option<T>,
}

/// The running integral of one sampled signal, for windows over its recent past.
///
/// Samples are pushed in strictly increasing time (a sample at or before the last one is
/// ignored); [`Self::integral`] answers for any `[t0, t1]` inside the held samples;
/// [`Self::prune_before`] drops what no later window needs. Holds only the samples of the
/// open windows.
#[derive(Debug, Clone)]
pub struct RunningIntegral<T> {
    rule: Rule,
    nodes: VecDeque<Node<T>>,
    cache: WeightCache,
}

/// Samples closer than this to the previous one are dropped (a duplicate stamp), s.
const MIN_SPACING: f64 = 1e-9;

/// Whether [`RunningIntegral::push`] takes a sample at `t` after the newest one at `last`:
/// a finite time more than [`MIN_SPACING`] later. A stream's newest accepted time, tracked
/// with this rule, is the [`RunningIntegral::last_time`] of the samples it would hold.
pub fn takes(last: Option<f64>, t: f64) -> bool {
    t.is_finite() && !last.is_some_and(|last| t <= last + MIN_SPACING)
}

impl<T: Integrand> RunningIntegral<T> {
    /// An empty running integral with `rule`.
    pub fn new(rule: Rule) -> Self {
        Self {
            rule,
            nodes: VecDeque::new(),
            cache: WeightCache::default(),
        }
    }

    /// Drops every sample.
    pub fn clear(&mut self) {
        self.nodes.clear();
    }

    /// Time of the newest sample, s.
    pub fn last_time(&self) -> Option<f64> {
        self.nodes.back().map(|n| n.t)
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Appends the sample `f` at time `t`, s.
    pub fn push(&mut self, t: f64, f: T) {
        if !takes(self.last_time(), t) {
            return;
        }
        let prefix = self.nodes.is_empty().then(T::default);
        self.nodes.push_back(Node { t, f, prefix });
        // Close every interval whose polynomial's samples are now all present.
        let n = self.nodes.len();
        let mut j = self
            .nodes
            .iter()
            .rposition(|x| x.prefix.is_some())
            .unwrap_or(0)
            + 1;
        while j < n {
            let Some((start, m)) = self.stencil(j, true) else {
                break;
            };
            let x = self.offsets((start, m), j);
            let w = self
                .cache
                .get(&x[..m], self.nodes[j].t - self.nodes[j - 1].t);
            let base = self.nodes[j - 1].prefix.unwrap_or_default();
            let step = self.weighted(start, m, &w);
            self.nodes[j].prefix = Some(base + step);
            j += 1;
        }
    }

    /// The stencil `(first index, samples)` of interval `j` (from `t_{j-1}` to `t_j`): the
    /// centred one once its samples have all arrived; with `closed_only` off, else the
    /// one-sided one at the newest samples (fewer samples while the stream is short).
    fn stencil(&self, j: usize, closed_only: bool) -> Option<(usize, usize)> {
        let n = self.nodes.len();
        let p = self.rule.points();
        if j == 0 || j >= n {
            return None;
        }
        if n >= p {
            let start = j.saturating_sub(p / 2).min(n - p);
            // Centred (or at the stream's start) means the last sample it wants is here.
            if j + p / 2 <= n || !closed_only {
                return Some((start, p));
            }
            return None;
        }
        (!closed_only).then_some((0, n))
    }

    /// The times of the stencil's samples from the start of interval `j`, s.
    fn offsets(&self, (start, m): (usize, usize), j: usize) -> [f64; MAX_POINTS] {
        let origin = self.nodes[j - 1].t;
        let mut x = [0.0; MAX_POINTS];
        for (k, xk) in x[..m].iter_mut().enumerate() {
            *xk = self.nodes[start + k].t - origin;
        }
        x
    }

    /// `sum w_k f_{start + k}` over `m` samples.
    fn weighted(&self, start: usize, m: usize, w: &[f64; MAX_POINTS]) -> T {
        (0..m).fold(T::default(), |acc, k| acc + self.nodes[start + k].f * w[k])
    }

    /// Integral of interval `j`'s polynomial (the `stencil`) from `t_{j-1}` to `t`.
    fn partial(&self, (start, m): (usize, usize), j: usize, t: f64) -> T {
        let x = self.offsets((start, m), j);
        let w = lagrange_weights(&x[..m], 0.0, t - self.nodes[j - 1].t);
        self.weighted(start, m, &w)
    }

    /// The integral from the stream's first sample to `t`, s (inside the held samples).
    fn prefix_at(&self, t: f64) -> Option<T> {
        let first = self.nodes.front()?;
        let last = self.nodes.back()?;
        if t < first.t || t > last.t {
            return None;
        }
        // The interval (t_{j-1}, t_j] that holds t; t at the first sample is j = 1.
        let j = self.nodes.partition_point(|x| x.t < t).max(1);
        if j >= self.nodes.len() {
            return Some(T::default()); // a single sample: t is it
        }
        if t == self.nodes[j].t
            && let Some(p) = self.nodes[j].prefix
        {
            return Some(p);
        }
        // Intervals at the newest samples are not closed yet: integrate them with the
        // one-sided stencil, from the last closed sample on.
        let closed = self.nodes.range(..j).rposition(|x| x.prefix.is_some())?;
        let mut sum = self.nodes[closed].prefix?;
        for k in closed + 1..j {
            sum = sum + self.partial(self.stencil(k, false)?, k, self.nodes[k].t);
        }
        if t == self.nodes[j - 1].t {
            return Some(sum);
        }
        Some(sum + self.partial(self.stencil(j, false)?, j, t))
    }

    /// The integral over `[t0, t1]`, s, or `None` if the held samples do not span it.
    pub fn integral(&self, t0: f64, t1: f64) -> Option<T> {
        Some(self.prefix_at(t1)? - self.prefix_at(t0)?)
    }

    /// Drops samples that no integral from `t` on needs (the stencils of the interval
    /// holding `t` keep theirs).
    pub fn prune_before(&mut self, t: f64) {
        let j = self.nodes.partition_point(|x| x.t < t);
        // Interval j (t_{j-1}, t_j] holds t; its stencil starts `points` samples before it
        // at the earliest (one-sided, at the newest samples).
        let keep_from = j.saturating_sub(self.rule.points());
        for _ in 0..keep_from {
            self.nodes.pop_front();
        }
    }
}

/// Integrates samples `(t_j, f_j)` (increasing times) from the first to the last time with
/// `rule`, through a [`RunningIntegral`]. Fewer than two samples integrate to zero.
#[cfg(test)]
fn integrate<T: Integrand>(t: &[f64], f: &[T], rule: Rule) -> T {
    let n = t.len().min(f.len());
    if n < 2 {
        return T::default();
    }
    let mut r = RunningIntegral::new(rule);
    for j in 0..n {
        r.push(t[j], f[j]);
    }
    r.integral(t[0], t[n - 1]).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpson_is_exact_for_cubics_on_uneven_grids() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5, 0.55, 0.7];
        let f: Vec<f64> = t
            .iter()
            .map(|x| 1.0 + 2.0 * x - 3.0 * x * x + x * x * x)
            .collect();
        let prim = |x: f64| x + x * x - x * x * x + x.powi(4) / 4.0;
        assert!((integrate(&t, &f, Rule::Simpson) - prim(0.7)).abs() < 1e-15);
        // Any sub-window, endpoints between samples.
        let mut r = RunningIntegral::new(Rule::Simpson);
        t.iter().zip(&f).for_each(|(t, f)| r.push(*t, *f));
        for (a, b) in [(0.05, 0.6), (0.12, 0.26), (0.3, 0.7), (0.0, 0.01)] {
            let e = r.integral(a, b).unwrap() - (prim(b) - prim(a));
            assert!(e.abs() < 1e-15, "[{a}, {b}]: {e}");
        }
    }

    #[test]
    fn quintic_is_exact_for_quintics_on_uneven_grids() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5, 0.55, 0.7, 0.72, 0.9, 1.0];
        let g = |x: f64| 1.0 - x + 2.0 * x.powi(3) - 3.0 * x.powi(4) + x.powi(5);
        let prim = |x: f64| x - x * x / 2.0 + x.powi(4) / 2.0 - 0.6 * x.powi(5) + x.powi(6) / 6.0;
        let f: Vec<f64> = t.iter().map(|x| g(*x)).collect();
        let mut r = RunningIntegral::new(Rule::Quintic);
        t.iter().zip(&f).for_each(|(t, f)| r.push(*t, *f));
        for (a, b) in [(0.0, 1.0), (0.05, 0.6), (0.31, 0.99), (0.7, 0.72)] {
            let e = r.integral(a, b).unwrap() - (prim(b) - prim(a));
            assert!(e.abs() < 1e-14, "[{a}, {b}]: {e}");
        }
        // the cubic rule is not exact for it
        let e = integrate(&t, &f, Rule::Simpson) - prim(1.0);
        assert!(e.abs() > 1e-6, "{e}");
    }

    #[test]
    fn quintic_error_shrinks_as_h_to_the_sixth() {
        let err = |n: usize| {
            let t: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
            let f: Vec<f64> = t.iter().map(|x| (3.0 * x).sin()).collect();
            (integrate(&t, &f, Rule::Quintic) - (1.0 - 3f64.cos()) / 3.0).abs()
        };
        let ratio = err(40) / err(80);
        assert!((56.0..72.0).contains(&ratio), "{ratio}");
    }

    #[test]
    fn trapezoid_is_not_exact_for_quadratics() {
        let t = [0.0, 0.1, 0.2, 0.35];
        let f: Vec<f64> = t.iter().map(|x| x * x).collect();
        assert!((integrate(&t, &f, Rule::Simpson) - 0.35f64.powi(3) / 3.0).abs() < 1e-15);
        // The trapezoid's error is h^2/12 * (b - a) * f''.
        let e = integrate(&t, &f, Rule::Trapezoid) - 0.35f64.powi(3) / 3.0;
        assert!(e > 1e-4, "{e}");
    }

    #[test]
    fn simpson_error_shrinks_as_h_to_the_fourth() {
        let err = |n: usize| {
            let t: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
            let f: Vec<f64> = t.iter().map(|x| x.sin()).collect();
            (integrate(&t, &f, Rule::Simpson) - (1.0 - 1f64.cos())).abs()
        };
        let ratio = err(40) / err(80);
        assert!(
            (14.0..18.0).contains(&ratio),
            "{ratio} ({:e} / {:e})",
            err(40),
            err(80)
        );
    }

    /// An hour into a recording at 5 kHz, a window of a cubic integrates as exactly as at
    /// the start, and an endpoint a rounding error away from a sample changes nothing.
    #[test]
    fn late_windows_are_as_exact_as_early_ones() {
        for (origin, rule) in [
            (0.0, Rule::Simpson),
            (3600.0, Rule::Simpson),
            (3600.0, Rule::Quintic),
        ] {
            let h = 2e-4;
            let g = |x: f64| 2.0 + x - 4.0 * x * x + 3.0 * x * x * x;
            let prim = |x: f64| 2.0 * x + x * x / 2.0 - 4.0 * x.powi(3) / 3.0 + 0.75 * x.powi(4);
            let mut r = RunningIntegral::new(rule);
            for k in 0..2000 {
                let t = origin + k as f64 * h;
                r.push(t, g(t - origin));
            }
            let a = origin + 0.1 + 1e-13;
            let b = origin + 0.3 - 1e-13;
            let exact = prim(b - origin) - prim(a - origin);
            let got = r.integral(a, b).unwrap();
            assert!(
                ((got - exact) / exact).abs() < 1e-9,
                "origin {origin}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn pruned_integral_keeps_recent_windows() {
        let mut r = RunningIntegral::new(Rule::Simpson);
        let mut full = RunningIntegral::new(Rule::Simpson);
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            r.push(t, t.cos());
            full.push(t, t.cos());
            r.prune_before(t - 0.05);
        }
        assert!(r.len() < 60, "{}", r.len());
        let (a, b) = (0.9505, 0.9985);
        assert_eq!(r.integral(a, b), full.integral(a, b));
        assert!(r.integral(0.5, 0.9).is_none());
    }
}
