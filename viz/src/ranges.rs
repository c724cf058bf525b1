//! The y ranges of the estimate and error plots, readable from the first frame (see
//! `viz/README.md`, "Layout", and docs/design.md section 7, "What the viewer shows"):
//!
//! * before any data, each error panel spans the method's expected error
//!   ([`expected_error`]) around 0 %, and each estimate panel the same band around the truth;
//! * as the run goes, both are replaced by a [`robust_range`] of the points after the
//!   start-up transient ([`TRANSIENT_S`]), re-sent only when the lanes would leave the
//!   panel or fill less than a [`FLATTENED`] of it ([`YRanges::changed`]): each re-send
//!   re-activates the blueprint, which resets a live viewer's tab and zoom;
//! * at the end, the ranges of the whole run (a saved `.rrd` has them at its start:
//!   `held::HeldFile`).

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

/// The y ranges sent so far, by plot title.
#[derive(Debug, Default)]
pub(super) struct YRanges {
    sent: Vec<(String, (f64, f64))>,
}

impl YRanges {
    /// The entries of `wanted` (plot title, range) to send: all of them when `force`, else
    /// those never sent, those reaching out of the sent range by more than [`OUTSIDE`] of
    /// its span (a lane would leave the panel) and those spanning less than [`FLATTENED`] of
    /// it (the lanes a flat line). A range the data sits in is kept: every re-send makes
    /// the viewer copy the blueprint anew, which in a live viewer resets the tab the user
    /// picked and the zoom (docs/design.md section 7). Remembers them as sent.
    pub(super) fn changed(
        &mut self,
        wanted: Vec<(String, (f64, f64))>,
        force: bool,
    ) -> Vec<(String, Property)> {
        let mut out = Vec::new();
        for (title, r) in wanted {
            let i = self.sent.iter().position(|(t, _)| *t == title);
            let moved = i.is_none_or(|i| {
                let (lo, hi) = self.sent[i].1;
                let tol = OUTSIDE * (hi - lo);
                r.0 < lo - tol || r.1 > hi + tol || r.1 - r.0 < FLATTENED * (hi - lo)
            });
            if !(force || moved) {
                continue;
            }
            match i {
                Some(i) => self.sent[i].1 = r,
                None => self.sent.push((title.clone(), r)),
            }
            let axis = ScalarAxis::new().with_range(Range1D::new(r.0, r.1));
            out.push((title, Property::YRange(axis)));
        }
        out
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
        let mut y = YRanges::default();
        assert_eq!(y.changed(vec![("a".into(), (lo, hi))], false).len(), 1);
        assert!(
            y.changed(vec![("a".into(), (lo, hi * 1.05))], false)
                .is_empty()
        );
        assert_eq!(
            y.changed(vec![("a".into(), (lo, 2.0 * hi))], false).len(),
            1
        );
        assert_eq!(y.changed(vec![("a".into(), (lo, 2.0 * hi))], true).len(), 1);
        // Inside the sent range and over more than a tenth of it: kept (a re-send resets
        // a live viewer's tab); a tenth or less: re-sent, to unflatten the lanes.
        let mut y = YRanges::default();
        y.changed(vec![("b".into(), (-1.0, 1.0))], true);
        assert!(y.changed(vec![("b".into(), (-0.5, 0.3))], false).is_empty());
        assert!(y.changed(vec![("b".into(), (-1.1, 0.0))], false).is_empty());
        assert_eq!(y.changed(vec![("b".into(), (-0.1, 0.08))], false).len(), 1);
        assert_eq!(y.changed(vec![("b".into(), (0.0, 0.5))], false).len(), 1);
    }
}
