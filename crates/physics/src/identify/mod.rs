//! Identification (docs/design.md sections 3, 4 and 8): conditioning, windows, the regressors of
//! both methods, and the estimators run side by side, lane by lane. Streams aligned samples
//! in, estimates and events out through a [`Sink`]. Knows no file format.

pub mod condition;
pub mod config;
mod copies;
pub mod integrate;
pub mod lane;
pub mod output;
pub mod physical;
pub mod regressor;
pub mod sensitivity;
pub mod session;
pub mod simex;
pub mod smooth;
pub mod summary;
pub mod windows;

pub use config::{IdentifyConfig, Preset};
pub use lane::{Form, Lane, RowWeights};
pub use output::{
    EstimateRow, EventRow, IdentifiabilityRow, MOMENTUM_PHYSICAL_UNSTATED, Method, OmittedLane,
    Parameters, Physical, RANDOM_ERROR_ONLY, SummaryRow, WITH_SPACECRAFT_MODEL,
};
pub use sensitivity::{ModelSensitivity, SpacecraftUncertainty};
pub use simex::{BiasCompensation, RateNoiseCompensation};

use crate::estimate::{InformationConfig, InformationTracker};
use crate::model::RobotModel;
use crate::telemetry::AlignedSample;
use condition::Conditioner;
use regressor::Window;
use windows::WindowBuilder;

/// Receives what identification produces, as it is produced.
pub trait Sink {
    /// An aligned (and conditioned) sample the identifiers used.
    fn aligned(&mut self, _sample: &AlignedSample) {}
    /// An estimate of one lane after one window.
    fn estimate(&mut self, _row: &EstimateRow) {}
    /// A solver switch.
    fn event(&mut self, _row: &EventRow) {}
    /// Identifiability of one method at one window.
    fn identifiability(&mut self, _row: &IdentifiabilityRow) {}
}

/// A sink that ignores everything.
pub struct NullSink;
impl Sink for NullSink {}

/// Sends every row to several sinks, in order.
pub struct Fanout<'a>(pub Vec<&'a mut dyn Sink>);

impl Sink for Fanout<'_> {
    fn aligned(&mut self, s: &AlignedSample) {
        self.0.iter_mut().for_each(|k| k.aligned(s));
    }
    fn estimate(&mut self, r: &EstimateRow) {
        self.0.iter_mut().for_each(|k| k.estimate(r));
    }
    fn event(&mut self, r: &EventRow) {
        self.0.iter_mut().for_each(|k| k.event(r));
    }
    fn identifiability(&mut self, r: &IdentifiabilityRow) {
        self.0.iter_mut().for_each(|k| k.identifiability(r));
    }
}

/// An ill-conditioned stretch of one method's data.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IllConditioned {
    /// Method.
    pub method: Method,
    /// Start, s.
    pub from: f64,
    /// End, s (the last window of the stretch).
    pub to: f64,
    /// Worst condition number seen.
    pub worst: f64,
}

/// What a run found beyond the per-window rows.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RunReport {
    /// Windows processed.
    pub windows: u64,
    /// Windows that could not be formed (missing force samples).
    pub windows_skipped: usize,
    /// Samples the Hampel filter replaced, per channel.
    pub rejected_counts: std::collections::BTreeMap<String, usize>,
    /// The rejected samples (channel, time, score).
    pub rejected: Vec<condition::Rejected>,
    /// Ill-conditioned stretches per method.
    pub ill_conditioned: Vec<IllConditioned>,
    /// Final estimate of every lane.
    pub final_estimates: Vec<EstimateRow>,
    /// 95% intervals by batch means, for the lanes that keep them (one-step LS).
    pub uncertainty: Vec<lane::LaneUncertainty>,
    /// Per method, the parameters' standard deviations from the stated spacecraft-model
    /// uncertainty (config `[spacecraft_uncertainty]`); empty when none is stated.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub spacecraft_model: Vec<ModelSensitivity>,
    /// The lanes the configuration's estimators name but the run leaves out, and why
    /// ([`IdentifyConfig::omitted_lanes`]); empty when every method runs every estimator.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub omitted_lanes: Vec<OmittedLane>,
    /// Per compensated method, the base-rate noise's bias removed from every lane's summary
    /// (config `[bias_compensation]`, docs/design.md section 14); empty when off.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub bias_compensation: Vec<RateNoiseCompensation>,
}

/// Row weights before the first windows have fixed them (docs/design.md section 9).
const UNIT_WEIGHTS: [RowWeights; 2] = [RowWeights {
    linear: 1.0,
    angular: 1.0,
}; 2];

/// Windows before the identifiability check reports anything.
const WARM_UP_WINDOWS: u64 = 20;

struct Tracker {
    method: Method,
    info: InformationTracker,
    open: Option<IllConditioned>,
}

/// The streaming identification pipeline.
pub struct Identifier {
    config: IdentifyConfig,
    conditioner: Option<Conditioner>,
    /// The raw-force half of the spike filter, run by the caller upstream and handed back
    /// by [`Identifier::absorb_force_conditioner`].
    upstream: Option<Conditioner>,
    smoother: Option<smooth::Smoother>,
    windows: WindowBuilder,
    lanes: Vec<Lane>,
    trackers: Vec<Tracker>,
    pending: Vec<Window>,
    weights: Option<[RowWeights; 2]>,
    report: RunReport,
    last: Vec<Option<EstimateRow>>,
    /// The re-solves against the moved spacecraft models, when an uncertainty is stated.
    sensitivity: Option<sensitivity::Sensitivity>,
    /// The copies with more base-rate noise, when the bias compensation is on.
    simex: Option<copies::Copies>,
}

impl Identifier {
    /// A pipeline for the analysis `model` (used by the momentum method's inertias and by
    /// both methods' kinematics).
    pub fn new(model: RobotModel, config: IdentifyConfig) -> Self {
        let spans = lane::Spans {
            batch_s: config.batch_s,
            summary_s: config.summary_span,
        };
        // Every method with every estimator, less the default lanes the configuration
        // leaves out (docs/design.md section 14).
        let lanes: Vec<Lane> = config
            .lanes()
            .into_iter()
            .map(|(m, e)| Lane::new(m, e, config.form, &config.tuning, spans))
            .collect();
        let trackers = config
            .methods
            .iter()
            .map(|&method| Tracker {
                method,
                info: InformationTracker::new(
                    10,
                    InformationConfig {
                        lambda: 1.0,
                        jacobi_scaled: true,
                        threshold: config.condition_threshold,
                    },
                ),
                open: None,
            })
            .collect();
        let n = lanes.len();
        let sensitivity = config.spacecraft_uncertainty.and_then(|u| {
            sensitivity::Sensitivity::new(
                &model,
                u,
                &config.methods,
                config.window,
                &config.tuning,
                config.summary_span,
            )
        });
        let simex = config.bias_compensation.clone().and_then(|b| {
            simex::Simex::new(
                b,
                simex::SimexSetup {
                    model: &model,
                    window: config.window,
                    smooth: config.smooth,
                    tuning: &config.tuning,
                    summary_s: config.summary_span,
                    batch_s: config.batch_s,
                },
            )
            .map(|x| copies::Copies::Inline(Box::new(x)))
        });
        let report = RunReport {
            omitted_lanes: config.omitted_lanes(),
            ..RunReport::default()
        };
        Self {
            conditioner: config.hampel.map(Conditioner::new),
            upstream: None,
            smoother: config.smooth.map(smooth::Smoother::new),
            windows: WindowBuilder::new(model, config.window),
            lanes,
            trackers,
            pending: Vec::new(),
            weights: None,
            report,
            last: vec![None; n],
            sensitivity,
            simex,
            config,
        }
    }

    /// Feeds one aligned sample.
    pub fn push(&mut self, sample: AlignedSample, sink: &mut dyn Sink) {
        let ready = match &mut self.conditioner {
            Some(c) => c.push(sample),
            None => vec![sample],
        };
        for s in ready {
            self.smooth_then_consume(s, sink);
        }
    }

    fn smooth_then_consume(&mut self, s: AlignedSample, sink: &mut dyn Sink) {
        if let Some(x) = &mut self.simex {
            x.push(&s, self.weights.as_ref());
        }
        let ready = match &mut self.smoother {
            Some(m) => m.push(s),
            None => vec![s],
        };
        for s in ready {
            self.consume(s, sink);
        }
    }

    fn consume(&mut self, s: AlignedSample, sink: &mut dyn Sink) {
        sink.aligned(&s);
        if let Some(m) = &mut self.sensitivity {
            m.push(&s);
        }
        let w = self.windows.push(&s);
        let (forces, pose) = (self.windows.take_forces(), self.windows.take_pose());
        if let Some(x) = &mut self.simex {
            if let Some(f) = forces {
                x.laid(f);
            }
            // The copies share the smoothed sample's attitude and pose.
            x.smoothed(s, pose, self.weights.as_ref());
        }
        if let Some(w) = w {
            self.window(w, sink);
        }
    }

    fn window(&mut self, w: Window, sink: &mut dyn Sink) {
        if self.weights.is_none() {
            self.pending.push(w);
            if self.pending.len() < self.config.weight_windows.max(1) {
                return;
            }
            self.weights = Some(config::row_weights(&self.pending));
            for w in std::mem::take(&mut self.pending) {
                self.feed(&w, sink);
            }
            return;
        }
        self.feed(&w, sink);
    }

    fn feed(&mut self, w: &Window, sink: &mut dyn Sink) {
        let weights = self.weights.unwrap_or(UNIT_WEIGHTS);
        let index = self.report.windows;
        self.report.windows += 1;
        // The weighted one-step rows of each method (index `Method as usize`), built once per
        // window for the identifiability trackers and the one-step lanes.
        let rows = [Method::Momentum, Method::Contact]
            .map(|m| config::one_step_rows(w, m, weights[m as usize]));
        for t in &mut self.trackers {
            t.info.push(&rows[t.method as usize]);
            let c = t.info.conditioning();
            let row = IdentifiabilityRow {
                t: w.t1,
                method: t.method,
                condition: c.condition,
                ill_conditioned: c.ill_conditioned,
            };
            sink.identifiability(&row);
            // The first windows cannot determine ten parameters yet: not a finding.
            let ill = c.ill_conditioned && index >= WARM_UP_WINDOWS;
            match (&mut t.open, ill) {
                (Some(open), true) => {
                    open.to = w.t1;
                    open.worst = open.worst.max(c.condition);
                }
                (None, true) => {
                    t.open = Some(IllConditioned {
                        method: t.method,
                        from: w.t0,
                        to: w.t1,
                        worst: c.condition,
                    })
                }
                (Some(_), false) => self.report.ill_conditioned.extend(t.open.take()),
                (None, false) => {}
            }
        }
        for (i, lane) in self.lanes.iter_mut().enumerate() {
            let m = lane.method as usize;
            let (row, events) = lane.update(index, w, weights[m], &rows[m]);
            for e in &events {
                sink.event(e);
            }
            sink.estimate(&row);
            self.last[i] = Some(row);
        }
        let fed = sensitivity::FedWindow {
            window: w,
            weights: &weights,
            rows: &rows,
        };
        if let Some(m) = &mut self.sensitivity {
            m.feed(&fed);
        }
        if let Some(x) = &mut self.simex {
            x.feed(&fed);
        }
    }

    /// Splits the spike filter in two (docs/design.md section 12): returns the half that
    /// tests the raw force samples, for the caller to run on the samples before they are
    /// pushed here (on another thread, say), and keeps the half that tests the base state.
    /// The results are those of the whole filter, bit for bit. The caller pushes what the
    /// returned conditioner's `finish` gives, then hands it back with
    /// [`Identifier::absorb_force_conditioner`] so its rejections reach the report. `None`
    /// when the configuration has no spike filter or it was split already.
    pub fn take_force_conditioner(&mut self) -> Option<Conditioner> {
        let h = self.config.hampel?;
        if self.conditioner.as_ref()?.channels() != condition::Channels::All {
            return None;
        }
        self.conditioner = Some(Conditioner::for_channels(h, condition::Channels::Base));
        Some(Conditioner::for_channels(h, condition::Channels::Raw))
    }

    /// Runs the bias compensation's copies on a thread of their own (docs/design.md
    /// sections 12 and 14): they get the same calls in the same order, so the results are
    /// the same bit for bit; the thread is joined when the run finishes. No-op when the
    /// compensation is off.
    pub fn bias_compensation_on_own_thread(&mut self) {
        self.simex = self.simex.take().map(copies::Copies::on_own_thread);
    }

    /// Takes back the conditioner of [`Identifier::take_force_conditioner`], flushed, for
    /// its rejections.
    pub fn absorb_force_conditioner(&mut self, upstream: Conditioner) {
        self.upstream = Some(upstream);
    }

    /// Finishes the bias compensation: its shift goes into the report (for the summary)
    /// and into the batches of every lane of the method (for the intervals). Once, at the
    /// finish: it takes the copies (joining their thread).
    fn compensate_bias(&mut self) {
        let Some(mut x) = self.simex.take().and_then(copies::Copies::into_simex) else {
            return;
        };
        let weights = self.weights.unwrap_or(UNIT_WEIGHTS);
        for shift in x.finish(&weights) {
            for lane in self
                .lanes
                .iter_mut()
                .filter(|l| l.method == shift.report.method)
            {
                lane.shift_batches(&shift.batches);
            }
            self.report.bias_compensation.push(shift.report);
        }
    }

    /// Flushes the conditioner and returns the run report.
    pub fn finish(mut self, sink: &mut dyn Sink) -> RunReport {
        let held = self
            .conditioner
            .as_mut()
            .map(|c| c.finish())
            .unwrap_or_default();
        for s in held {
            self.smooth_then_consume(s, sink);
        }
        let held = self
            .smoother
            .as_mut()
            .map(|m| m.finish())
            .unwrap_or_default();
        for s in held {
            self.consume(s, sink);
        }
        if self.weights.is_none() && !self.pending.is_empty() {
            self.weights = Some(config::row_weights(&self.pending));
            for w in std::mem::take(&mut self.pending) {
                self.feed(&w, sink);
            }
        }
        for t in &mut self.trackers {
            self.report.ill_conditioned.extend(t.open.take());
        }
        // Rejections in time order, channels in a fixed order at one time, whichever way
        // the filter ran.
        for c in self.conditioner.iter().chain(&self.upstream) {
            self.report.rejected.extend_from_slice(c.rejected());
            for (k, v) in c.counts() {
                *self
                    .report
                    .rejected_counts
                    .entry(k.to_string())
                    .or_default() += v;
            }
        }
        self.report
            .rejected
            .sort_by_key(|r| (r.time_ns, condition::channel_index(r.channel)));
        self.report.windows_skipped = self.windows.skipped();
        self.compensate_bias();
        self.report.final_estimates = self.last.into_iter().flatten().collect();
        self.report.uncertainty = self
            .lanes
            .iter_mut()
            .filter_map(Lane::uncertainty)
            .collect();
        self.report.spacecraft_model = self
            .sensitivity
            .as_ref()
            .map(sensitivity::Sensitivity::finish)
            .unwrap_or_default();
        self.report
    }
}
