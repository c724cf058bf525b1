//! Bounded-memory estimate series for the plots: a [`Sink`] that keeps, per lane, at most
//! `cap` evenly spaced points (stride doubling) plus the latest one, and the switching events.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{EstimateRow, EventRow, IdentifiabilityRow, Method, Sink};
use std::collections::BTreeMap;

/// A list that keeps every `stride`-th pushed item and halves itself (doubling the stride)
/// when it reaches `cap`, so it holds between `cap / 2` and `cap` evenly spaced items.
#[derive(Debug, Clone)]
pub struct Decimated<T> {
    items: Vec<T>,
    last: Option<T>,
    stride: u64,
    seen: u64,
    cap: usize,
}

impl<T: Clone> Decimated<T> {
    /// Empty, keeping at most `cap` (at least 2) items.
    pub fn new(cap: usize) -> Self {
        Self {
            items: Vec::new(),
            last: None,
            stride: 1,
            seen: 0,
            cap: cap.max(2),
        }
    }

    /// Offers one item.
    pub fn push(&mut self, item: T) {
        if self.seen.is_multiple_of(self.stride) {
            self.items.push(item.clone());
            if self.items.len() >= self.cap {
                let mut i = 0;
                self.items.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
        }
        self.seen += 1;
        self.last = Some(item);
    }

    /// The kept items in push order, ending with the latest pushed item.
    pub fn items(&self) -> Vec<T> {
        let mut v = self.items.clone();
        if !(self.seen.saturating_sub(1)).is_multiple_of(self.stride) || v.is_empty() {
            v.extend(self.last.clone());
        }
        v
    }
}

/// One kept point of a lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeriesPoint {
    /// Window end, s.
    pub t: f64,
    /// The ten parameters ([`grapple_physics::identify::output::PARAMETER_NAMES`] order); mass is
    /// NaN while unknown.
    pub values: [f64; 10],
    /// Residual norms of step 1 and step 2.
    pub residuals: [f64; 2],
}

/// A solver switch, for the vertical marks on the plots.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchMark {
    /// Time, s.
    pub t: f64,
}

/// The decimated series of one lane (method x estimator).
#[derive(Debug, Clone)]
pub struct LaneSeries {
    /// Method.
    pub method: Method,
    /// Estimator.
    pub estimator: EstimatorKind,
    /// Kept points.
    pub points: Decimated<SeriesPoint>,
    /// Switches (at most `cap` kept).
    pub switches: Vec<SwitchMark>,
}

/// Collects what the report plots, in bounded memory.
#[derive(Debug, Clone)]
pub struct ReportSeries {
    cap: usize,
    /// Keyed by method and estimator name (the plots' lane order).
    lanes: BTreeMap<(Method, &'static str), LaneSeries>,
    conditions: BTreeMap<Method, Decimated<(f64, f64)>>,
}

impl Default for ReportSeries {
    /// At most 2000 points per lane.
    fn default() -> Self {
        Self::new(2000)
    }
}

impl ReportSeries {
    /// Keeps at most `cap` points per lane.
    pub fn new(cap: usize) -> Self {
        Self {
            cap,
            lanes: BTreeMap::new(),
            conditions: BTreeMap::new(),
        }
    }

    fn lane(&mut self, method: Method, estimator: EstimatorKind) -> &mut LaneSeries {
        let cap = self.cap;
        self.lanes
            .entry((method, estimator.name()))
            .or_insert_with(|| LaneSeries {
                method,
                estimator,
                points: Decimated::new(cap),
                switches: Vec::new(),
            })
    }

    /// The lanes, sorted by method then estimator.
    pub fn lanes(&self) -> impl Iterator<Item = &LaneSeries> {
        self.lanes.values()
    }

    /// Condition-number series `(t, condition)` of `method`.
    pub fn condition(&self, method: Method) -> Vec<(f64, f64)> {
        self.conditions
            .get(&method)
            .map(Decimated::items)
            .unwrap_or_default()
    }
}

impl Sink for ReportSeries {
    fn estimate(&mut self, row: &EstimateRow) {
        let values = row.parameters.values_nan_mass();
        let p = SeriesPoint {
            t: row.t,
            values,
            residuals: [row.residual_step1, row.residual_step2],
        };
        self.lane(row.method, row.estimator).points.push(p);
    }

    fn event(&mut self, row: &EventRow) {
        let cap = self.cap;
        let lane = self.lane(row.method, row.estimator);
        if lane.switches.len() < cap {
            let e = &row.event;
            lane.switches.push(SwitchMark { t: e.t });
        }
    }

    fn identifiability(&mut self, row: &IdentifiabilityRow) {
        let cap = self.cap;
        self.conditions
            .entry(row.method)
            .or_insert_with(|| Decimated::new(cap))
            .push((row.t, row.condition));
    }
}

#[cfg(test)]
mod tests {
    use super::Decimated;

    #[test]
    fn decimation_is_bounded_even_and_keeps_the_last() {
        let mut d = Decimated::new(100);
        for i in 0..100_000u64 {
            d.push(i);
        }
        let v = d.items();
        assert!(v.len() <= 101 && v.len() >= 50, "{}", v.len());
        assert_eq!(v[0], 0);
        assert_eq!(*v.last().unwrap(), 99_999);
        let gaps: Vec<u64> = v
            .windows(2)
            .take(v.len() - 2)
            .map(|w| w[1] - w[0])
            .collect();
        assert!(gaps.iter().all(|g| *g == gaps[0]));
    }
}
