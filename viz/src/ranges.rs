//! The y ranges of the estimate and error plots, readable from the first frame (see
//! `viz/README.md`, "Layout", and docs/design.md section 7, "What the viewer shows"):
//!
//! * before any data, each error panel spans the method's expected error
//!   ([`expected_error`]) around 0 %, and each estimate panel the same band around the truth;
//! * as the run goes, both (and the residual plots) are replaced by a [`robust_range`] of
//!   the points after the start-up transient ([`TRANSIENT_S`]), re-sent only when the
//!   lanes would leave the panel or fill less than a [`FLATTENED`] of it
//!   ([`YRanges::changed`]): each re-send re-activates the blueprint, which resets a live
//!   viewer's tab and zoom, so a live viewer is zoomed in once, on the first data after
//!   the transient, and after that only kept from losing its lanes;
//! * at the end, a file gets the ranges of the whole run (a saved `.rrd` has them at its
//!   start: `held::HeldFile`); a live viewer keeps its own unless a lane would leave
//!   them (a re-send at the end of the stream reset the tab a user had open).

use super::properties::Property;
use ::rerun::components::Range1D;
use ::rerun::external::re_sdk_types::blueprint::archetypes::ScalarAxis;
use grapple_physics::identify::Method;

/// Recording time at the start of a run left out of the data's y ranges, s: the estimates'
/// start-up transient (a contact mass error of 120 % at the first window, 0.1 % after 1 s
/// on the paper presets).
pub const TRANSIENT_S: f64 = 5.0;

/// The error a method is expected to reach, % (as in the summary table), for parameter
/// `k` of `PARAMETER_NAMES` (`m ax ay az`, then the inertia): the half span of its error
/// panels before there is data. Contact: 1 % on mass and centroid, 3 % on the inertia
/// (the paper presets reach 0.1 % and 1 %); momentum: 20 % and 300 % (it carries the
/// spacecraft model's error, design.md section 8).
pub fn expected_error(method: Method, k: usize) -> f64 {
    match (method, k < 4) {
        (Method::Contact, true) => 1.0,
        (Method::Contact, false) => 3.0,
        (Method::Momentum, true) => 20.0,
        (Method::Momentum, false) => 300.0,
    }
}

/// A robust y range of `points` `(t, y)`: the 2nd to 98th percentile of the points in the
/// last 80 % of their time span, with `reference` included, at least `min_span` wide,
/// padded by 10 % on each side (the report's rule). `None` without finite points.
pub fn robust_range(points: &[(f64, f64)], reference: f64, min_span: f64) -> Option<(f64, f64)> {
    let (t0, t1) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let from = t0 + 0.2 * (t1 - t0);
    let mut v: Vec<f64> = points
        .iter()
        .filter(|p| p.0 >= from && p.1.is_finite())
        .map(|p| p.1)
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    let (mut lo, mut hi) = (q(0.02).min(reference), q(0.98).max(reference));
    if hi - lo < min_span {
        let c = 0.5 * (lo + hi);
        (lo, hi) = (c - 0.5 * min_span, c + 0.5 * min_span);
    }
    let pad = 0.1 * (hi - lo);
    Some((lo - pad, hi + pad))
}

/// The points of `points` after the start-up transient (`TRANSIENT_S` after the first).
pub fn settled(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let t0 = points.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    points
        .iter()
        .filter(|p| p.0 >= t0 + TRANSIENT_S)
        .copied()
        .collect()
}

/// Share of a panel's height below which the lanes count as flattened: a range is
/// re-sent when the data's wanted range spans less than this of the range sent.
pub const FLATTENED: f64 = 0.1;

/// Share of the sent range's span by which the data's wanted range may reach out of it
/// before it is re-sent (a lane would leave the panel).
pub const OUTSIDE: f64 = 0.1;

/// Share of a span added on each side of a range sent to a live viewer (of the data's
/// range's span on the first one; of the larger of it and the sent range's after): the
/// lanes first fill half the panel, and a lane drifting on has room before the next
/// re-send, which resets the viewer's tab.
pub const LIVE_HEADROOM: f64 = 0.5;

/// The y ranges sent so far, by plot title.
#[derive(Debug)]
pub(super) struct YRanges {
    sent: Vec<Sent>,
    /// The stream goes to a live viewer (`--rerun spawn` or `connect`), not a file.
    live: bool,
}

/// A plot's y range as sent.
#[derive(Debug)]
struct Sent {
    title: String,
    range: (f64, f64),
    /// A range of the data was sent, not only the one known before the data.
    of_data: bool,
    /// The least span of the ranges sent to a live viewer: [`LIVE_FLOOR`] of the range
    /// known before the data (0 without one).
    floor: f64,
}

/// Share of the span known before the data (the method's expected error) below which a
/// live viewer's range is not zoomed: a lane that swings by more than its first seconds
/// showed (a product of inertia's error, 1 % on paper-3dof between 30 s and 60 s) stays
/// in the panel without a re-send.
pub const LIVE_FLOOR: f64 = 1.0 / 3.0;

impl YRanges {
    /// No range sent yet, for a stream to a live viewer (`live`) or to a file.
    pub(super) fn new(live: bool) -> Self {
        Self {
            sent: Vec::new(),
            live,
        }
    }

    /// Whether the stream goes to a live viewer (not a file).
    pub(super) fn live(&self) -> bool {
        self.live
    }

    /// The entries of `wanted` (plot title, range) to send: all of them when `force` (the
    /// ranges known before the data, and those of the whole run), else those never sent,
    /// those reaching out of the sent range by more than [`OUTSIDE`] of its span (a lane
    /// would leave the panel) and those spanning less than [`FLATTENED`] of it (the lanes
    /// a flat line). A live viewer is zoomed in so only once per plot, on its first range
    /// of the data, and gets the data's ranges widened by [`LIVE_HEADROOM`], at least
    /// [`LIVE_FLOOR`] of the range known before the data. A range the data sits in is
    /// kept: every re-send makes the viewer copy the blueprint anew, which in a live viewer
    /// resets the tab the user picked and the zoom (docs/design.md section 7). Remembers
    /// them as sent.
    pub(super) fn changed(
        &mut self,
        wanted: Vec<(String, (f64, f64))>,
        force: bool,
    ) -> Vec<(String, Property)> {
        let mut out = Vec::new();
        for (title, r) in wanted {
            let i = self.sent.iter().position(|s| s.title == title);
            let moved = i.is_none_or(|i| self.must_resend(&self.sent[i], r));
            if !(force || moved) {
                continue;
            }
            let prior = i.map(|i| &self.sent[i]).filter(|s| s.of_data);
            let floor = i.map_or(0.0, |i| self.sent[i].floor);
            // The ranges known before the data (sent with `force`, first) are round already.
            let r = match (self.live && !force, force && i.is_none()) {
                (true, _) => round_out(live_range(r, prior.map(|s| s.range), floor)),
                (false, true) => r,
                (false, false) => round_out(r),
            };
            match i {
                Some(i) => {
                    self.sent[i].range = r;
                    self.sent[i].of_data |= !force;
                }
                None => self.sent.push(Sent {
                    title: title.clone(),
                    range: r,
                    of_data: !force,
                    floor: if force { LIVE_FLOOR * (r.1 - r.0) } else { 0.0 },
                }),
            }
            let axis = ScalarAxis::new().with_range(Range1D::new(r.0, r.1));
            out.push((title, Property::YRange(axis)));
        }
        out
    }

    /// Whether the data's range `r` must replace the range `sent`: a lane would leave the
    /// panel, or the lanes fill less than [`FLATTENED`] of it (in a live viewer only
    /// before its first range of the data).
    fn must_resend(&self, sent: &Sent, r: (f64, f64)) -> bool {
        let (lo, hi) = sent.range;
        let tol = OUTSIDE * (hi - lo);
        let leaves = r.0 < lo - tol || r.1 > hi + tol;
        let flat = r.1 - r.0 < FLATTENED * (hi - lo);
        leaves || (flat && !(self.live && sent.of_data))
    }
}

/// The range sent to a live viewer for the data's range `r`, after the range of the data
/// sent before (`prior`), if any: `r` widened by [`LIVE_HEADROOM`] and to at least
/// `floor` about its middle, and never narrower than `prior` (a live viewer's ranges
/// only grow after their first zoom); [`round_out`] after.
fn live_range(r: (f64, f64), prior: Option<(f64, f64)>, floor: f64) -> (f64, f64) {
    let span = prior.map_or(0.0, |p| p.1 - p.0).max(r.1 - r.0);
    let h = LIVE_HEADROOM * span;
    let (mut lo, mut hi) = (r.0 - h, r.1 + h);
    if hi - lo < floor {
        let mid = 0.5 * (lo + hi);
        (lo, hi) = (mid - 0.5 * floor, mid + 0.5 * floor);
    }
    prior.map_or((lo, hi), |p| (lo.min(p.0), hi.max(p.1)))
}

/// Steps of the power of ten below a range's span that a range may hold and still have
/// them labelled: the viewer (egui_plot 0.37, `AxisHints::label_spacing` 20..30 points on
/// the y axis) labels the multiples of the smallest power of ten whose step is more than
/// 20 px on screen, fading them in up to 30 px. Eight steps on an inertia error panel of
/// the 1600 x 1000 window (about 175 px of plot) are 22 px apart (faint labels); more fall
/// below 20 px on it and only the next power's multiples are labelled.
pub const MAX_LABELLED_STEPS: f64 = 8.0;

/// `r` with both ends moved out to multiples of the power of ten below its span, then by
/// a tenth of a step more: the viewer labels the multiples of such powers, so a range
/// between them that holds a single one (0 in -0.4..0.94) shows one label, which gives
/// neither a reader nor the tick check its scale, and labels on the panel's very edge
/// are cut off. A range of more than [`MAX_LABELLED_STEPS`] steps has only the next
/// power's multiples labelled (a saved panda-spacecraft's Ixz error panel, -0.31..0.81,
/// showed the single label 0), so it is moved out to hold two of those
/// ([`two_coarse_multiples`]). Every range of the data is sent so, to a file's viewer
/// as to a live one (docs/design.md section 7).
fn round_out(r: (f64, f64)) -> (f64, f64) {
    let span = r.1 - r.0;
    if !(span.is_finite() && span > 0.0) {
        return r;
    }
    let step = 10f64.powf(span.log10().floor());
    // A part in 1e9 of a step is rounding (-0.3 / 0.1 = -3.0000000000000004), not data.
    let (mut lo, mut hi) = ((r.0 / step + 1e-9).floor(), (r.1 / step - 1e-9).ceil());
    // Past the end a tenth of the labelled step: of `step`, or of the next power's when
    // only its multiples are labelled (a tenth of `step` left a `1` at -0.31..1.01's top
    // edge half cut off, and unread).
    let mut pad = (0.1, 0.1);
    if hi - lo > MAX_LABELLED_STEPS {
        (lo, hi) = two_coarse_multiples(lo, hi);
        let on_coarse = |x: f64| if x % 10.0 == 0.0 { 1.0 } else { 0.1 };
        pad = (on_coarse(lo), on_coarse(hi));
    }
    ((lo - pad.0) * step, (hi + pad.1) * step)
}

/// The whole numbers `lo..hi` (more than [`MAX_LABELLED_STEPS`] apart) moved out the
/// least to hold two multiples of 10: one more beside the one inside, on the nearer side,
/// or the two around them when none is inside.
fn two_coarse_multiples(lo: f64, hi: f64) -> (f64, f64) {
    let (first, last) = ((lo / 10.0).ceil() * 10.0, (hi / 10.0).floor() * 10.0);
    if last > first {
        (lo, hi)
    } else if last == first {
        if first + 10.0 - hi <= lo - (first - 10.0) {
            (lo, first + 10.0)
        } else {
            (first - 10.0, hi)
        }
    } else {
        (last, first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transient_is_left_out_and_small_moves_are_not_resent() {
        // 120 % at t = 0 decaying to +-0.1 % noise after 1 s.
        let pts: Vec<(f64, f64)> = (0..2000)
            .map(|i| {
                let t = i as f64 * 0.05;
                (t, 120.0 * (-5.0 * t).exp() + 0.1 * (t * 7.0).sin())
            })
            .collect();
        let (lo, hi) = robust_range(&settled(&pts), 0.0, 0.2).unwrap();
        assert!(lo > -0.2 && hi < 0.2, "{lo} {hi}");
        assert!(settled(&pts[..50]).is_empty());
        let mut y = YRanges::new(false);
        assert_eq!(y.changed(vec![("a".into(), (lo, hi))], false).len(), 1);
        assert!(
            y.changed(vec![("a".into(), (lo, hi * 1.05))], false)
                .is_empty()
        );
        // The range sent was rounded out to -0.21..0.21: twice the top is still inside,
        // three times is not.
        assert!(
            y.changed(vec![("a".into(), (lo, 2.0 * hi))], false)
                .is_empty()
        );
        assert_eq!(
            y.changed(vec![("a".into(), (lo, 3.0 * hi))], false).len(),
            1
        );
        assert_eq!(y.changed(vec![("a".into(), (lo, 2.0 * hi))], true).len(), 1);
        // Inside the sent range and over more than a tenth of it: kept (a re-send resets
        // a live viewer's tab); a tenth or less: re-sent, to unflatten the lanes.
        let mut y = YRanges::new(false);
        y.changed(vec![("b".into(), (-1.0, 1.0))], true);
        assert!(y.changed(vec![("b".into(), (-0.5, 0.3))], false).is_empty());
        assert!(y.changed(vec![("b".into(), (-1.1, 0.0))], false).is_empty());
        assert_eq!(y.changed(vec![("b".into(), (-0.1, 0.08))], false).len(), 1);
        assert_eq!(y.changed(vec![("b".into(), (0.0, 0.5))], false).len(), 1);
    }

    #[test]
    fn a_live_viewer_is_zoomed_in_once_then_only_kept_from_losing_its_lanes() {
        let mut y = YRanges::new(true);
        let send = |y: &mut YRanges, r: (f64, f64)| y.changed(vec![("c".into(), r)], false).len();
        y.changed(vec![("c".into(), (-1.0, 1.0))], true);
        // The first range of the data zooms in, with headroom, to a third of the one known
        // before (2/3 about -0.01, out to multiples of 0.1 and a tenth more); converging
        // further does not.
        assert_eq!(send(&mut y, (-0.1, 0.08)), 1);
        let (lo, hi) = y.sent[0].range;
        assert!(
            (lo + 0.41).abs() < 1e-12 && (hi - 0.41).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(send(&mut y, (-0.005, 0.004)), 0);
        // Drifting within the headroom is not re-sent.
        assert_eq!(send(&mut y, (-0.3, 0.3)), 0);
        // Leaving it, the range grows to the data's widened by half the larger span
        // (-0.51..1.01), out to multiples of 1 and a tenth more.
        assert_eq!(send(&mut y, (-0.1, 0.6)), 1);
        let (lo, hi) = y.sent[0].range;
        assert!(
            (lo + 1.1).abs() < 1e-12 && (hi - 2.1).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(round_out((-0.4, 0.94)), (-1.1, 1.1));
        let (lo, hi) = round_out((99.95, 100.32));
        assert!(
            (lo - 99.89).abs() < 1e-9 && (hi - 100.41).abs() < 1e-9,
            "{lo} {hi}"
        );
        // It never shrinks: back inside, nothing is sent.
        assert_eq!(send(&mut y, (-0.01, 0.01)), 0);
        // A lane leaving the panel is followed.
        assert_eq!(send(&mut y, (-1.5, 0.05)), 1);
        // A file's viewer (not live) is zoomed in again.
        let mut f = YRanges::new(false);
        f.changed(vec![("c".into(), (-1.0, 1.0))], true);
        assert_eq!(send(&mut f, (-0.1, 0.08)), 1);
        assert_eq!(send(&mut f, (-0.005, 0.004)), 1);
    }

    /// The tick labels egui_plot 0.37 draws whole on a y axis `px` points high over `r`:
    /// the multiples of the smallest power of ten more than 20 points apart (its
    /// `label_spacing.min`; `generate_marks` keeps each value once), at least half a line
    /// of text (7 px) inside the panel (one nearer its edge is cut off).
    fn labels_drawn(r: (f64, f64), px: f64) -> Vec<f64> {
        let mut step = 10f64.powf(((r.1 - r.0) / px).log10().ceil());
        while step * px / (r.1 - r.0) <= 20.0 {
            step *= 10.0;
        }
        let first = (r.0 / step).ceil() as i64;
        let last = (r.1 / step).floor() as i64;
        let inside = |v: &f64| {
            let y = (v - r.0) / (r.1 - r.0) * px;
            (7.0..=px - 7.0).contains(&y)
        };
        (first..=last)
            .map(|k| k as f64 * step)
            .filter(inside)
            .collect()
    }

    #[test]
    fn every_rounded_range_gets_two_labels_on_a_small_panel() {
        // The Ixz error panel of a saved panda-spacecraft: its data's range was sent as
        // -0.31..0.81, eleven steps of 0.1, and the viewer labelled 0 only.
        let old = (-0.31, 0.81);
        assert_eq!(labels_drawn(old, 175.0), vec![0.0]);
        // With a tenth of 0.1 past the 1 (-0.31..1.01), the 1 at the top edge was cut.
        assert_eq!(labels_drawn((-0.31, 1.01), 175.0), vec![0.0]);
        let (lo, hi) = round_out((-0.28, 0.71));
        assert!(
            (lo + 0.31).abs() < 1e-12 && (hi - 1.1).abs() < 1e-12,
            "{lo} {hi}"
        );
        assert_eq!(labels_drawn((lo, hi), 175.0), vec![0.0, 1.0]);
        // No multiple of 10 steps inside: the two around are taken.
        let (lo, hi) = round_out((0.12, 0.95));
        assert!(
            (lo + 0.1).abs() < 1e-12 && (hi - 1.1).abs() < 1e-12,
            "{lo} {hi}"
        );
        // Ranges of every size and place, on panels of 175 to 400 px: two labels or more.
        for i in 0..4000 {
            let x = i as f64;
            let span = 10f64.powf((x * 0.618).fract() * 6.0 - 3.0);
            let lo = span * ((x * 0.414).fract() * 20.0 - 10.0);
            let r = round_out((lo, lo + span));
            assert!(r.0 <= lo && r.1 >= lo + span, "{r:?} {lo} {span}");
            for px in [175.0, 250.0, 400.0] {
                let n = labels_drawn(r, px).len();
                assert!(n >= 2, "{r:?} on {px} px: {n} labels ({lo}, span {span})");
            }
        }
    }
}
