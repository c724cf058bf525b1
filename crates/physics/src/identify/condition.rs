//! Conditioning between the aligner and the identifiers: a Hampel filter (median and MAD
//! over a sliding window) on every measured channel before any differencing (docs/design.md
//! sections 8 and 12). Each component is first detrended by a robust local parabola (through the
//! medians of three groups of the window), so a steep or curving smooth signal is not taken
//! for a spike; a component further than `threshold` scaled MADs from the median of the
//! detrended window is replaced by the trend plus that median. Every rejected sample is recorded with its
//! channel and time. The defaults (±15 samples, 8 MADs) catch every impulse of the paper's
//! noise model and nearly nothing else: on `paper-3dof.mcap` and `paper-7dof.mcap` 28 of
//! 28 impulse samples and 1 other sample each.
//! Delays the stream by `half_width` aligned samples; holds a bounded buffer.

use crate::telemetry::{AlignedSample, TimedWrench};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;
use std::collections::VecDeque;

/// Hampel filter settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HampelConfig {
    /// Samples each side of the one tested.
    pub half_width: usize,
    /// Rejection threshold in units of the scaled MAD (1.4826 MAD ~ one standard deviation).
    pub threshold: f64,
}

impl Default for HampelConfig {
    fn default() -> Self {
        Self {
            half_width: 15,
            threshold: 8.0,
        }
    }
}

/// One rejected sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rejected {
    /// Channel: `base.attitude`, `base.linear_velocity`, `base.angular_velocity`,
    /// `wrist.force`, `wrist.torque`, `contact.force`, `contact.torque`.
    pub channel: &'static str,
    /// Time, s on the aligned timeline.
    pub t: f64,
    /// Absolute time of the sample, ns since the Unix epoch (the recording's clock).
    pub time_ns: u64,
    /// Largest deviation from the median, in scaled MADs.
    pub score: f64,
}

/// The median of `v` (reorders it; linear time).
fn median(v: &mut [f64]) -> f64 {
    let n = v.len();
    if n > 0 && v.iter().all(|x| x.is_finite()) {
        if n % 2 == 1 && n <= RANK_SELECT_MAX {
            return kth_smallest_by_rank(v, n / 2);
        }
        let m = select_finite(v, n / 2);
        if n % 2 == 1 {
            return m;
        }
        return 0.5 * (v[..n / 2].iter().copied().fold(f64::NEG_INFINITY, f64::max) + m);
    }
    let (lower, m, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let m = *m;
    if n % 2 == 1 {
        m
    } else {
        0.5 * (lower.iter().copied().fold(f64::NEG_INFINITY, f64::max) + m)
    }
}

/// Longest run [`kth_smallest_by_rank`] selects in: its cost grows as the square of the
/// length, a quickselect's linearly, but it has no branch that depends on the data, which
/// the filter's windows of 31 samples pay for in mispredictions.
const RANK_SELECT_MAX: usize = 48;

/// The `k`-th smallest (from 0) of finite values, `v` unchanged: a value `x` with fewer
/// than `k + 1` values below it and at least `k + 1` at or below it (the sorted run holds
/// `x` at ranks `below .. below + equal`). The same value as [`select_finite`] (up to the
/// sign of a zero, which compares equal, as there).
fn kth_smallest_by_rank(v: &[f64], k: usize) -> f64 {
    for &x in v {
        let (below, equal) = v.iter().fold((0usize, 0usize), |(b, e), &y| {
            (b + usize::from(y < x), e + usize::from(y == x))
        });
        if below <= k && k < below + equal {
            return x;
        }
    }
    v[k.min(v.len() - 1)]
}

/// The `k`-th smallest of finite values (Hoare's quickselect with a median-of-three
/// pivot), leaving every smaller value before index `k`. The same value as a selection
/// by `total_cmp` (up to the sign of a zero), at a fraction of its cost on the short
/// windows of the filter.
fn select_finite(v: &mut [f64], k: usize) -> f64 {
    let (mut lo, mut hi) = (0, v.len() - 1);
    while hi > lo {
        let m = lo + (hi - lo) / 2;
        // median of three to v[m]
        if v[m] < v[lo] {
            v.swap(m, lo);
        }
        if v[hi] < v[lo] {
            v.swap(hi, lo);
        }
        if v[hi] < v[m] {
            v.swap(hi, m);
        }
        let pivot = v[m];
        let (mut i, mut j) = (lo, hi);
        loop {
            while v[i] < pivot {
                i += 1;
            }
            while pivot < v[j] {
                j -= 1;
            }
            if i <= j {
                v.swap(i, j);
                i += 1;
                if j == 0 {
                    break;
                }
                j -= 1;
            }
            if i > j {
                break;
            }
        }
        // v[lo..=j] <= pivot <= v[i..=hi], and v[j+1..i] == pivot
        if k <= j {
            hi = j;
        } else if k >= i {
            lo = i;
        } else {
            return v[k];
        }
    }
    v[k]
}

/// Buffers reused by every Hampel test (no allocation per sample).
#[derive(Default)]
struct Scratch {
    col: Vec<f64>,
    res: Vec<f64>,
    group: Vec<f64>,
    /// The window indices `0, 1, 2, ...` as `f64` (the trend's abscissae).
    xs: Vec<f64>,
}

/// Which samples of a window make the robust trend's three groups: for a window of `n`
/// samples tested at `mid`, per group the window indices it takes (ascending; the tested
/// sample belongs to none) and the index its median is placed at. Windows under 7 samples
/// have no groups (the plain median).
#[derive(Debug, Clone, PartialEq, Default)]
struct GroupPlan {
    n: usize,
    mid: usize,
    members: [Vec<usize>; 3],
    middle: [usize; 3],
    /// When the window moves on by one sample: the old window's indices of the samples
    /// that leave each group, and the new window's indices of those that enter it.
    leaves: [Vec<usize>; 3],
    enters: [Vec<usize>; 3],
    /// The window indices in no group: the tested sample, and the last sample of a group
    /// whose count is even.
    others: Vec<usize>,
}

impl GroupPlan {
    fn new(n: usize, mid: usize) -> Self {
        let mut plan = Self {
            n,
            mid,
            ..Self::default()
        };
        if n < 7 {
            return plan;
        }
        for g in 0..3 {
            let (lo, hi) = (g * n / 3, (g + 1) * n / 3);
            let mut count = hi - lo - usize::from((lo..hi).contains(&mid));
            // An odd group has a middle sample, where a monotone stretch puts its median.
            if count.is_multiple_of(2) {
                count -= 1;
            }
            plan.members[g] = (lo..hi).filter(|&j| j != mid).take(count).collect();
            plan.middle[g] = plan.members[g][count / 2];
            let m = &plan.members[g];
            // The old window's sample j sits at j - 1 in the new one.
            plan.leaves[g] = m
                .iter()
                .copied()
                .filter(|&j| j == 0 || !m.contains(&(j - 1)))
                .collect();
            plan.enters[g] = m
                .iter()
                .copied()
                .filter(|&j| !m.contains(&(j + 1)))
                .collect();
        }
        plan.others = (0..n)
            .filter(|j| !plan.members.iter().any(|m| m.contains(j)))
            .collect();
        plan
    }
}

/// The sorted values of the three groups of the last window of one component, so that the
/// next window, the same samples moved on by one, updates them instead of selecting anew
/// (a few insertions into sorted runs of about `n / 3` instead of three selections). The
/// result is the same bit for bit: the median of a sorted odd run is its middle value.
#[derive(Debug, Clone, Default)]
pub(crate) struct TrendCache {
    col: Vec<f64>,
    plan: GroupPlan,
    sorted: [Vec<f64>; 3],
    /// Where the next window's residual median is expected (the last one computed).
    guess: Option<MedianGuess>,
}

fn sorted_remove(v: &mut Vec<f64>, x: f64) {
    if let Some(i) = v.iter().position(|y| y.to_bits() == x.to_bits()) {
        v.remove(i);
    }
}

fn sorted_insert(v: &mut Vec<f64>, x: f64) {
    let i = v.partition_point(|y| y.total_cmp(&x).is_lt());
    v.insert(i, x);
}

/// Replaces `old` by `new` in the sorted run `v` in place, moving `new` to its place by
/// swaps: the run that a removal and an insertion give (the order by `total_cmp` is total,
/// so a sorted run of given values is unique), without shifting the whole run.
fn sorted_replace(v: &mut Vec<f64>, old: f64, new: f64) {
    let Some(mut i) = v.iter().position(|y| y.to_bits() == old.to_bits()) else {
        return sorted_insert(v, new);
    };
    v[i] = new;
    while i > 0 && v[i - 1].total_cmp(&new).is_gt() {
        v.swap(i - 1, i);
        i -= 1;
    }
    while i + 1 < v.len() && v[i + 1].total_cmp(&new).is_lt() {
        v.swap(i, i + 1);
        i += 1;
    }
}

impl TrendCache {
    /// The window's scale, [`largest_magnitude`] of `col`, from the ends of the sorted
    /// groups and the samples in no group (the largest magnitude of a sorted run is at one
    /// of its ends): the same value, without a pass over the window. Only right after
    /// [`TrendCache::nodes`] returned the nodes of `col`; `None` when a group ends in a NaN
    /// (which the scale ignores, and `total_cmp` sorts to the ends).
    fn scale(&self, col: &[f64]) -> Option<f64> {
        let mut m = 0.0f64;
        for v in &self.sorted {
            let (Some(a), Some(b)) = (v.first(), v.last()) else {
                continue;
            };
            if a.is_nan() || b.is_nan() {
                return None;
            }
            m = m.max(a.abs()).max(b.abs());
        }
        Some(self.plan.others.iter().fold(m, |m, &j| m.max(col[j].abs())))
    }

    /// The three `(index, median)` nodes of the window `col` tested at `mid`.
    fn nodes(&mut self, col: &[f64], mid: usize) -> Option<[(f64, f64); 3]> {
        let n = col.len();
        if n < 7 {
            return None;
        }
        let slid = self.plan.n == n
            && self.plan.mid == mid
            && self.col.len() == n
            && col[..n - 1]
                .iter()
                .zip(&self.col[1..])
                // `&`, no early exit: the comparison vectorises.
                .fold(true, |same, (a, b)| same & (a.to_bits() == b.to_bits()));
        if slid {
            for g in 0..3 {
                let (leaves, enters) = (&self.plan.leaves[g], &self.plan.enters[g]);
                let v = &mut self.sorted[g];
                if leaves.len() == enters.len() {
                    for (&l, &e) in leaves.iter().zip(enters) {
                        sorted_replace(v, self.col[l], col[e]);
                    }
                    continue;
                }
                for &j in leaves {
                    sorted_remove(v, self.col[j]);
                }
                for &j in enters {
                    sorted_insert(v, col[j]);
                }
            }
        } else {
            if self.plan.n != n || self.plan.mid != mid {
                self.plan = GroupPlan::new(n, mid);
            }
            for g in 0..3 {
                let v = &mut self.sorted[g];
                v.clear();
                v.extend(self.plan.members[g].iter().map(|&j| col[j]));
                v.sort_by(f64::total_cmp);
            }
        }
        self.col.clear();
        self.col.extend_from_slice(col);
        Some([0, 1, 2].map(|g| {
            let v = &self.sorted[g];
            (self.plan.middle[g] as f64, v[v.len() / 2])
        }))
    }
}

/// The parabola through three nodes `(x_i, y_i)`, in Lagrange form with its denominators
/// divided into the `y_i` once: `c_0 (x - x_1)(x - x_2) + c_1 (x - x_0)(x - x_2) +
/// c_2 (x - x_0)(x - x_1)`, always evaluated in that order, so that the detrended window and
/// the replacement value are those of the definition bit for bit (docs/design.md section 12).
#[derive(Debug, Clone, Copy)]
struct Parabola {
    x: [f64; 3],
    c: [f64; 3],
}

impl Parabola {
    fn through(nodes: [(f64, f64); 3]) -> Self {
        let [(x0, y0), (x1, y1), (x2, y2)] = nodes;
        Self {
            x: [x0, x1, x2],
            c: [
                y0 / ((x0 - x1) * (x0 - x2)),
                y1 / ((x1 - x0) * (x1 - x2)),
                y2 / ((x2 - x0) * (x2 - x1)),
            ],
        }
    }

    /// The value at `x` (a window index as `f64`).
    #[inline]
    fn at(&self, x: f64) -> f64 {
        let ([x0, x1, x2], [c0, c1, c2]) = (self.x, self.c);
        c0 * (x - x1) * (x - x2) + c1 * (x - x0) * (x - x2) + c2 * (x - x0) * (x - x1)
    }
}

/// The parabola through three nodes, as a function of the window index.
#[cfg(test)]
fn parabola(nodes: [(f64, f64); 3]) -> impl Fn(usize) -> f64 {
    let p = Parabola::through(nodes);
    move |j| p.at(j as f64)
}

/// The robust local trend of one component: the parabola through the medians of three
/// consecutive groups of the window (the tested sample `mid` belongs to none), each placed
/// at its middle index. On a monotone stretch a group's median is the value at that index,
/// so the trend follows any smooth signal to third order and a spike cannot move it.
/// Windows under 7 samples fall back to the plain median.
#[cfg(test)]
fn robust_trend(col: &[f64], mid: usize, scratch: &mut Vec<f64>) -> impl Fn(usize) -> f64 {
    parabola(trend_nodes(col, mid, scratch))
}

/// The nodes of the robust trend (the parabola of `robust_trend`), by selection.
fn trend_nodes(col: &[f64], mid: usize, scratch: &mut Vec<f64>) -> [(f64, f64); 3] {
    let n = col.len();
    let plan = GroupPlan::new(n, mid);
    if n >= 7 {
        [0, 1, 2].map(|g| {
            scratch.clear();
            scratch.extend(plan.members[g].iter().map(|&j| col[j]));
            (plan.middle[g] as f64, median(scratch))
        })
    } else {
        scratch.clear();
        scratch.extend_from_slice(col);
        let m = median(scratch);
        [(0.0, m), (1.0, m), (2.0, m)]
    }
}

/// Where the median of a component's detrended window is expected: the last median
/// computed for it and a half-width around it (from its last scaled MAD). A guess only
/// saves work; [`screen`] checks that the median lies in its bracket.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MedianGuess {
    median: f64,
    half_width: f64,
}

/// Half-width of a [`MedianGuess`] in scaled MADs. The narrower the bracket, the more
/// samples its counts pass, while it still holds the next window's median; with 0.3 the
/// residual median fell from 19.8 % to 5.4 % of a `--threads 1` run of 60 s of paper-7dof
/// at 1 kHz (`perf`).
const GUESS_HALF_WIDTH: f64 = 0.3;

impl MedianGuess {
    /// The bracket `[a, b]`, in the component's unit.
    fn bracket(self) -> (f64, f64) {
        (self.median - self.half_width, self.median + self.half_width)
    }
}

/// The counts of [`screen`] against the bracket `[a, b]` of a [`MedianGuess`]: whether
/// they pass the sample, whether every residual is finite, and how many residuals lie below
/// `a` and above `b` (which [`median_by_bracket`] uses when they do not pass it).
#[derive(Debug, Clone, Copy)]
struct Screen {
    passes: bool,
    finite: bool,
    below: usize,
    above: usize,
}

/// Whether the Hampel test of the sample whose detrended value is `r_mid` cannot flag it
/// (`passes` of the [`Screen`] returned with the counts), decided from counts against the
/// bracket `[a, b]` of `guess`, without the median `med` of the residuals `res` or their
/// MAD (docs/design.md section 12). It passes the sample only when:
/// * the bracket holds the median: fewer than half the residuals lie below `a` and fewer
///   than half above `b` (the lower and upper middle order statistics are then in it);
/// * so `d = |r_mid - med| <= D = max(|r_mid - a|, |r_mid - b|)`, and every residual
///   within `y` of the median lies in `(a - y, b + y)`; when at most `(n - 1) / 2` do,
///   the median of the deviations is at least `y`. With `y = max(D / threshold,
///   2e-9 scale) / 1.4826`, the MAD then exceeds `1e-9 scale` and `d / MAD <= threshold`:
///   the full test ([`hampel`]) would not flag the sample. The interval is widened by a
///   relative `1e-9` (and `1e-12` on `y`) to cover rounding, which only makes the screen
///   more cautious.
fn screen(res: &[f64], r_mid: f64, guess: MedianGuess, threshold: f64, scale: f64) -> Screen {
    let n = res.len();
    let (a, b) = guess.bracket();
    let big_d = (r_mid - a).abs().max((r_mid - b).abs());
    let y = (big_d / threshold).max(2e-9 * scale) / 1.4826 * (1.0 + 1e-12);
    let slack = 1e-9 * (y + a.abs().max(b.abs()));
    let (lo, hi) = (a - y - slack, b + y + slack);
    if !(lo.is_finite() && hi.is_finite()) {
        return Screen {
            passes: false,
            finite: false,
            below: 0,
            above: 0,
        };
    }
    let (mut below, mut above, mut near, mut finite) = (0usize, 0usize, 0usize, 0usize);
    // Branch-free (`&`, not `&&`), so that the loop vectorises.
    for &r in res {
        below += usize::from(r < a);
        above += usize::from(r > b);
        near += usize::from((r > lo) & (r < hi));
        finite += usize::from(r.abs() < f64::INFINITY);
    }
    // Lower middle order statistic (index (n - 1) / 2) at least a; upper (n / 2) at most b.
    let bracketed = below <= (n - 1) / 2 && above <= n - 1 - n / 2;
    // Every residual finite: a NaN has no place in the counts' order.
    Screen {
        passes: finite == n && bracketed && near <= (n - 1) / 2,
        finite: finite == n,
        below,
        above,
    }
}

/// The median of the residuals `res` after a failed [`Screen`] against `[a, b]`: the
/// same value as [`median`], selected among the residuals on the median's side of the
/// bracket only (`buf` holds them). It falls back to [`median`] (reordering `res`) for an
/// even count, a residual that is not finite, and a median of zero, whose sign a
/// selection by value does not fix; any other value is fixed by its rank.
fn median_by_bracket(
    res: &mut [f64],
    (a, b): (f64, f64),
    counts: Screen,
    buf: &mut Vec<f64>,
) -> f64 {
    let n = res.len();
    if n.is_multiple_of(2) || !counts.finite || a > b {
        return median(res);
    }
    let k = n / 2;
    let inside = n - counts.below - counts.above;
    buf.clear();
    let rank = if k < counts.below {
        buf.extend(res.iter().filter(|r| **r < a));
        k
    } else if k < counts.below + inside {
        buf.extend(res.iter().filter(|r| !(**r < a || **r > b)));
        k - counts.below
    } else {
        buf.extend(res.iter().filter(|r| **r > b));
        k - counts.below - inside
    };
    let m = if buf.len() <= RANK_SELECT_MAX {
        kth_smallest_by_rank(buf, rank)
    } else {
        select_finite(buf, rank)
    };
    if m == 0.0 { median(res) } else { m }
}

/// The largest `|x|` of `v` (0 for an empty slice; NaNs ignored, as by `f64::max`), in
/// four independent running maxima so that the loop vectorises; the maximum of the same
/// values in any order is the same value.
fn largest_magnitude(v: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for i in 0..4 {
            m[i] = m[i].max(c[i].abs());
        }
    }
    rest.iter()
        .fold(m[0].max(m[1]).max(m[2].max(m[3])), |a, x| a.max(x.abs()))
}

/// Hampel test of element `mid` of `series` (3 components each, evenly spaced), after
/// removing a robust local parabola so that a steep but smooth signal is not mistaken for a
/// spike: the replacement value and its score, or `None` if it is not an outlier.
fn hampel(
    series: &[Vector3<f64>],
    mid: usize,
    threshold: f64,
    scratch: &mut Scratch,
    mut cache: Option<&mut [TrendCache; 3]>,
) -> Option<(Vector3<f64>, f64)> {
    if series.len() < 3 {
        return None;
    }
    let mut out = series[mid];
    let mut worst = 0.0f64;
    let Scratch {
        col,
        res,
        group,
        xs,
    } = scratch;
    if xs.len() < series.len() {
        xs.clear();
        xs.extend((0..series.len()).map(|j| j as f64));
    }
    for k in 0..3 {
        col.clear();
        col.extend(series.iter().map(|v| v[k]));
        let cached = cache
            .as_deref_mut()
            .and_then(|c| Some((c[k].nodes(col, mid)?, c[k].scale(col))));
        let (nodes, scale) = match cached {
            Some((nodes, scale)) => (nodes, scale),
            None => (trend_nodes(col, mid, group), None),
        };
        let trend = Parabola::through(nodes);
        res.clear();
        res.extend(col.iter().zip(xs.iter()).map(|(v, &x)| v - trend.at(x)));
        let r_mid = res[mid];
        let scale = scale.unwrap_or_else(|| largest_magnitude(col));
        let guess = cache.as_deref_mut().map(|c| &mut c[k].guess);
        if let Some((med, score)) = residual_outlier(res, r_mid, threshold, scale, guess, group) {
            out[k] = trend.at(xs[mid]) + med;
            worst = worst.max(score);
        }
    }
    (worst > 0.0).then_some((out, worst.min(f64::MAX)))
}

/// The Hampel test of one detrended component (`res`, reordered; `r_mid` the tested
/// sample's residual, `scale` the largest magnitude of the component in the window):
/// `Some((median, score))` when the sample is an outlier. With a cache, `guess` is its
/// [`MedianGuess`]: tried first ([`screen`]; on failure its counts narrow the median's
/// selection, [`median_by_bracket`], in the scratch `buf`), and set to this window's
/// median (and, when the MAD is computed, its half-width) otherwise.
fn residual_outlier(
    res: &mut [f64],
    r_mid: f64,
    threshold: f64,
    scale: f64,
    guess: Option<&mut Option<MedianGuess>>,
    buf: &mut Vec<f64>,
) -> Option<(f64, f64)> {
    let known = guess.as_deref().copied().flatten();
    let med = match known {
        Some(g) => {
            let counts = screen(res, r_mid, g, threshold, scale);
            if counts.passes {
                return None;
            }
            median_by_bracket(res, g.bracket(), counts, buf)
        }
        None => median(res),
    };
    for e in res.iter_mut() {
        *e = (*e - med).abs();
    }
    let d = (r_mid - med).abs();
    // Nearly every sample passes: decide that without the MAD's selection. The median
    // of the deviations is at least `y` when at most (n - 1) / 2 of them fall below
    // it; then the MAD exceeds 1e-9 scale and d / MAD <= threshold, so the full test
    // below would not flag the sample either (the 1e-12 covers the rounding of y). A
    // cache without a guess yet goes on to the MAD, which the guess's half-width needs.
    let y = (d / threshold).max(2e-9 * scale) / 1.4826 * (1.0 + 1e-12);
    let first_guess = guess.as_deref().is_some_and(|g| g.is_none());
    if !first_guess && res.iter().filter(|e| **e < y).count() <= (res.len() - 1) / 2 {
        if let (Some(g), Some(known)) = (guess, known) {
            *g = Some(MedianGuess {
                median: med,
                ..known
            });
        }
        return None;
    }
    let mad = 1.4826 * median(res);
    if let Some(g) = guess {
        *g = Some(MedianGuess {
            median: med,
            half_width: GUESS_HALF_WIDTH * mad,
        });
    }
    let score = if mad > 1e-9 * scale {
        d / mad
    } else if d > 1e-6 * scale {
        f64::INFINITY
    } else {
        0.0
    };
    (score > threshold).then_some((med, score))
}

/// Which channels a [`Conditioner`] tests. Channels are independent (a window holds one
/// channel's samples, a replacement changes only its own channel), so a [`Channels::Raw`]
/// conditioner followed by a [`Channels::Base`] one gives what one [`Channels::All`]
/// gives; the two halves can run on two threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels {
    /// Every channel.
    All,
    /// The base state: linear and angular velocity, attitude.
    Base,
    /// The raw force samples: wrist and contact, force and torque.
    Raw,
}

/// Streaming Hampel conditioner over aligned samples.
pub struct Conditioner {
    config: HampelConfig,
    channels: Channels,
    buffer: VecDeque<AlignedSample>,
    rejected: Vec<Rejected>,
    counts: std::collections::BTreeMap<&'static str, usize>,
    segment: Option<usize>,
    scratch: Scratch,
    series: Vec<Vector3<f64>>,
    torques: Vec<Vector3<f64>>,
    raw: Vec<TimedWrench>,
    /// Sorted groups of the last window, per channel (in [`CHANNELS`] order) and component.
    trend: [[TrendCache; 3]; 7],
    /// The attitude chart: buffered attitudes as rotation vectors from `chart_ref`.
    chart: VecDeque<Vector3<f64>>,
    chart_ref: UnitQuaternion<f64>,
    /// Samples pushed since the chart's reference was chosen.
    since_rebase: usize,
}

/// The channels tested, in the order of [`Conditioner`]'s caches.
const CHANNELS: [&str; 7] = [
    "base.linear_velocity",
    "base.angular_velocity",
    "base.attitude",
    "wrist.force",
    "wrist.torque",
    "contact.force",
    "contact.torque",
];

/// Indices into [`CHANNELS`].
const BASE_LINEAR: usize = 0;
const BASE_ANGULAR: usize = 1;
const BASE_ATTITUDE: usize = 2;
const WRIST_FORCE: usize = 3;
const WRIST_TORQUE: usize = 4;
const CONTACT_FORCE: usize = 5;
const CONTACT_TORQUE: usize = 6;

/// The position of a channel name in [`CHANNELS`] (the order of rejections at one time).
pub fn channel_index(name: &str) -> usize {
    CHANNELS.iter().position(|c| *c == name).unwrap_or(0)
}

impl Conditioner {
    /// A conditioner of every channel with `config`.
    pub fn new(config: HampelConfig) -> Self {
        Self::for_channels(config, Channels::All)
    }

    /// A conditioner of `channels` with `config`.
    pub fn for_channels(config: HampelConfig, channels: Channels) -> Self {
        Self {
            config,
            channels,
            buffer: VecDeque::new(),
            rejected: Vec::new(),
            counts: Default::default(),
            segment: None,
            scratch: Scratch::default(),
            series: Vec::new(),
            torques: Vec::new(),
            raw: Vec::new(),
            trend: Default::default(),
            chart: VecDeque::new(),
            chart_ref: UnitQuaternion::identity(),
            since_rebase: 0,
        }
    }

    /// The channels this conditioner tests.
    pub fn channels(&self) -> Channels {
        self.channels
    }

    /// Every rejected sample so far, in time order per channel.
    pub fn rejected(&self) -> &[Rejected] {
        &self.rejected
    }

    /// Rejected-sample count per channel.
    pub fn counts(&self) -> &std::collections::BTreeMap<&'static str, usize> {
        &self.counts
    }

    /// Records a rejection at timeline time `t`; `anchor` is a buffered sample whose
    /// `(t, time_ns)` pair converts `t` to the recording's clock.
    fn reject(&mut self, anchor: usize, channel: &'static str, t: f64, score: f64) {
        let a = &self.buffer[anchor];
        let offset_ns = ((t - a.t) * 1e9).round() as i128;
        let time_ns = (a.time_ns as i128 + offset_ns).clamp(0, u64::MAX as i128) as u64;
        *self.counts.entry(channel).or_default() += 1;
        self.rejected.push(Rejected {
            channel,
            t,
            time_ns,
            score,
        });
    }

    /// Feeds one sample; returns the samples that are now conditioned (delayed).
    pub fn push(&mut self, s: AlignedSample) -> Vec<AlignedSample> {
        let mut out = Vec::new();
        if self.segment.is_some_and(|seg| seg != s.segment) {
            out.extend(self.drain());
        }
        self.segment = Some(s.segment);
        let k = self.config.half_width;
        if self.channels != Channels::Raw {
            self.chart_push(&s);
        }
        self.buffer.push_back(s);
        if self.buffer.len() > k {
            let mid = self.buffer.len() - 1 - k;
            self.filter_at(mid);
            if self.buffer.len() > 2 * k {
                out.extend(self.buffer.pop_front());
                if !self.chart.is_empty() {
                    self.chart.pop_front();
                }
            }
        }
        out
    }

    /// Adds the attitude of `s`, about to be buffered, to the chart (choosing a new
    /// reference, inside the window, every `2 half_width + 1` samples).
    fn chart_push(&mut self, s: &AlignedSample) {
        let k = self.config.half_width;
        if self.buffer.is_empty() || self.since_rebase > 2 * k {
            self.chart_ref = self
                .buffer
                .get(self.buffer.len().saturating_sub(k + 1))
                .unwrap_or(s)
                .base
                .orientation;
            let inv = self.chart_ref.inverse();
            self.chart.clear();
            self.chart.extend(
                self.buffer
                    .iter()
                    .map(|b| (inv * b.base.orientation).scaled_axis()),
            );
            self.since_rebase = 0;
        }
        self.chart
            .push_back((self.chart_ref.inverse() * s.base.orientation).scaled_axis());
        self.since_rebase += 1;
    }

    /// Flushes the samples still held (end of stream or of a segment).
    pub fn finish(&mut self) -> Vec<AlignedSample> {
        self.drain()
    }

    fn drain(&mut self) -> Vec<AlignedSample> {
        // The last half-width samples are tested against the neighbours they have.
        let k = self.config.half_width;
        let n = self.buffer.len();
        for mid in n.saturating_sub(k)..n {
            self.filter_at(mid);
        }
        self.chart.clear();
        self.buffer.drain(..).collect()
    }

    fn filter_at(&mut self, mid: usize) {
        if self.channels != Channels::Raw {
            self.filter_base_channels(mid);
        }
        if self.channels != Channels::Base {
            self.filter_raw(mid, |s| &mut s.raw_wrist, [WRIST_FORCE, WRIST_TORQUE]);
            self.filter_raw(mid, |s| &mut s.raw_contact, [CONTACT_FORCE, CONTACT_TORQUE]);
        }
    }

    fn filter_base_channels(&mut self, mid: usize) {
        self.filter_base(
            mid,
            BASE_LINEAR,
            |s| s.base.linear_velocity,
            |s, v| s.base.linear_velocity = v,
        );
        self.filter_base(
            mid,
            BASE_ANGULAR,
            |s| s.base.angular_velocity,
            |s, v| s.base.angular_velocity = v,
        );
        // The attitude as rotation vectors in the chart at a nearby reference.
        self.series.clear();
        self.series.extend(self.chart.iter().copied());
        let th = self.config.threshold;
        let cache = &mut self.trend[BASE_ATTITUDE];
        if let Some((v, score)) = hampel(&self.series, mid, th, &mut self.scratch, Some(cache)) {
            self.chart[mid] = v;
            self.buffer[mid].base.orientation =
                self.chart_ref * UnitQuaternion::from_scaled_axis(v);
            let t = self.buffer[mid].t;
            self.reject(mid, CHANNELS[BASE_ATTITUDE], t, score);
        }
    }

    /// Tests one base channel of buffer entry `mid` (`get` reads it as a 3-vector from
    /// each buffered sample, `set` writes the replacement back) and records a rejection.
    fn filter_base(
        &mut self,
        mid: usize,
        channel: usize,
        get: impl Fn(&AlignedSample) -> Vector3<f64>,
        set: impl FnOnce(&mut AlignedSample, Vector3<f64>),
    ) {
        self.series.clear();
        self.series.extend(self.buffer.iter().map(get));
        let th = self.config.threshold;
        let cache = &mut self.trend[channel];
        if let Some((v, score)) = hampel(&self.series, mid, th, &mut self.scratch, Some(cache)) {
            set(&mut self.buffer[mid], v);
            let t = self.buffer[mid].t;
            self.reject(mid, CHANNELS[channel], t, score);
        }
    }

    /// Tests the raw force samples carried by buffer entry `mid` against the raw samples of
    /// the whole buffer (about the same time span).
    fn filter_raw(
        &mut self,
        mid: usize,
        field: fn(&mut AlignedSample) -> &mut Vec<TimedWrench>,
        [force, torque]: [usize; 2],
    ) {
        let mut all = std::mem::take(&mut self.raw);
        all.clear();
        let mut start = 0;
        for (i, s) in self.buffer.iter_mut().enumerate() {
            if i == mid {
                start = all.len();
            }
            all.extend(field(s).iter().copied());
        }
        let count = field(&mut self.buffer[mid]).len();
        let (k, th) = (self.config.half_width, self.config.threshold);
        let mut hits = Vec::new();
        for j in start..start + count {
            let lo = j.saturating_sub(k);
            let hi = (j + k + 1).min(all.len());
            self.series.clear();
            self.series
                .extend(all[lo..hi].iter().map(|w| w.wrench.force));
            self.torques.clear();
            self.torques
                .extend(all[lo..hi].iter().map(|w| w.wrench.torque));
            let mut w = all[j];
            let cache = &mut self.trend[force];
            if let Some((v, s)) = hampel(&self.series, j - lo, th, &mut self.scratch, Some(cache)) {
                w.wrench.force = v;
                hits.push((CHANNELS[force], w.t, s));
            }
            let cache = &mut self.trend[torque];
            if let Some((v, s)) = hampel(&self.torques, j - lo, th, &mut self.scratch, Some(cache))
            {
                w.wrench.torque = v;
                hits.push((CHANNELS[torque], w.t, s));
            }
            field(&mut self.buffer[mid])[j - start] = w;
        }
        self.raw = all;
        for (c, t, s) in hits {
            self.reject(mid, c, t, s);
        }
    }
}

#[cfg(test)]
mod tests;
