//! Conditioning between the aligner and the identifiers: a Hampel filter (median and MAD
//! over a sliding window) on every measured channel before any differencing (DESIGN.md
//! section 8). A component further than `threshold` scaled MADs from its window's median is
//! replaced by the median; every rejected sample is recorded with its channel and time.
//! Delays the stream by `half_width` aligned samples; holds a bounded buffer.

use crate::align::{AlignedSample, TimedWrench};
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
            half_width: 4,
            threshold: 5.0,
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

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Hampel test of element `mid` of `series` (3 components each): the replacement value
/// and its score, or `None` if it is not an outlier.
fn hampel(series: &[Vector3<f64>], mid: usize, threshold: f64) -> Option<(Vector3<f64>, f64)> {
    if series.len() < 3 {
        return None;
    }
    let mut out = series[mid];
    let mut worst = 0.0f64;
    for k in 0..3 {
        let mut col: Vec<f64> = series.iter().map(|v| v[k]).collect();
        let med = median(&mut col);
        let mut dev: Vec<f64> = series.iter().map(|v| (v[k] - med).abs()).collect();
        let mad = 1.4826 * median(&mut dev);
        let d = (series[mid][k] - med).abs();
        let scale = series.iter().map(|v| v[k].abs()).fold(0.0, f64::max);
        let score = if mad > 1e-9 * scale {
            d / mad
        } else if d > 1e-6 * scale {
            f64::INFINITY
        } else {
            0.0
        };
        if score > threshold {
            out[k] = med;
            worst = worst.max(score);
        }
    }
    (worst > 0.0).then_some((out, worst.min(f64::MAX)))
}

/// Streaming Hampel conditioner over aligned samples.
pub struct Conditioner {
    config: HampelConfig,
    buffer: VecDeque<AlignedSample>,
    rejected: Vec<Rejected>,
    counts: std::collections::BTreeMap<&'static str, usize>,
    segment: Option<usize>,
}

impl Conditioner {
    /// A conditioner with `config`.
    pub fn new(config: HampelConfig) -> Self {
        Self {
            config,
            buffer: VecDeque::new(),
            rejected: Vec::new(),
            counts: Default::default(),
            segment: None,
        }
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
        self.buffer.push_back(s);
        let k = self.config.half_width;
        if self.buffer.len() > k {
            let mid = self.buffer.len() - 1 - k;
            self.filter_at(mid);
            if self.buffer.len() > 2 * k {
                out.extend(self.buffer.pop_front());
            }
        }
        out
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
        self.buffer.drain(..).collect()
    }

    fn filter_at(&mut self, mid: usize) {
        let th = self.config.threshold;
        let t = self.buffer[mid].t;
        let lin: Vec<_> = self.buffer.iter().map(|s| s.base.linear_velocity).collect();
        if let Some((v, score)) = hampel(&lin, mid, th) {
            self.buffer[mid].base.linear_velocity = v;
            self.reject(mid, "base.linear_velocity", t, score);
        }
        let ang: Vec<_> = self
            .buffer
            .iter()
            .map(|s| s.base.angular_velocity)
            .collect();
        if let Some((v, score)) = hampel(&ang, mid, th) {
            self.buffer[mid].base.angular_velocity = v;
            self.reject(mid, "base.angular_velocity", t, score);
        }
        let q_mid = self.buffer[mid].base.orientation;
        let att: Vec<_> = self
            .buffer
            .iter()
            .map(|s| (q_mid.inverse() * s.base.orientation).scaled_axis())
            .collect();
        if let Some((v, score)) = hampel(&att, mid, th) {
            self.buffer[mid].base.orientation = q_mid * UnitQuaternion::from_scaled_axis(v);
            self.reject(mid, "base.attitude", t, score);
        }
        self.filter_raw(mid, |s| &mut s.raw_wrist, ["wrist.force", "wrist.torque"]);
        self.filter_raw(
            mid,
            |s| &mut s.raw_contact,
            ["contact.force", "contact.torque"],
        );
    }

    /// Tests the raw force samples carried by buffer entry `mid` against the raw samples of
    /// the whole buffer (about the same time span).
    fn filter_raw(
        &mut self,
        mid: usize,
        field: fn(&mut AlignedSample) -> &mut Vec<TimedWrench>,
        names: [&'static str; 2],
    ) {
        let mut all: Vec<TimedWrench> = Vec::new();
        let mut start = 0;
        for (i, s) in self.buffer.iter_mut().enumerate() {
            if i == mid {
                start = all.len();
            }
            all.extend(field(s).iter().copied());
        }
        let count = field(&mut self.buffer[mid]).len();
        let k = self.config.half_width;
        let mut hits = Vec::new();
        for j in start..start + count {
            let lo = j.saturating_sub(k);
            let hi = (j + k + 1).min(all.len());
            let f: Vec<_> = all[lo..hi].iter().map(|w| w.wrench.force).collect();
            let tq: Vec<_> = all[lo..hi].iter().map(|w| w.wrench.torque).collect();
            let mut w = all[j];
            if let Some((v, s)) = hampel(&f, j - lo, self.config.threshold) {
                w.wrench.force = v;
                hits.push((names[0], w.t, s));
            }
            if let Some((v, s)) = hampel(&tq, j - lo, self.config.threshold) {
                w.wrench.torque = v;
                hits.push((names[1], w.t, s));
            }
            field(&mut self.buffer[mid])[j - start] = w;
        }
        for (c, t, s) in hits {
            self.reject(mid, c, t, s);
        }
    }
}
