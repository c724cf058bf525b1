//! One identification session: an [`Identifier`] with the summary of its estimates, fed
//! aligned samples and finished into the run report and the paper's Table 6 rows
//! (docs/design.md sections 7 and 13). The pipeline crate runs it on a recording's aligned
//! stream; the physics tests run it on simulated samples.

use super::summary::SummaryBuilder;
use super::{Identifier, IdentifyConfig, RunReport, Sink, SummaryRow};
use crate::model::RobotModel;
use crate::telemetry::{AlignedSample, InertialParameters};

/// What identifying a stream of samples gave.
#[derive(Debug, Clone)]
pub struct Identified {
    /// Windows, rejections, ill-conditioned stretches, final estimates, intervals.
    pub report: RunReport,
    /// The paper's Table 6 as rows (errors against the truth when it was given).
    pub summary: Vec<SummaryRow>,
}

/// An identifier with the summary of its estimates: push samples, then finish.
pub struct Identification {
    identifier: Identifier,
    summary: SummaryBuilder,
}

/// The summary and the caller's sink, as one sink (built per sample, allocation-free).
struct WithSummary<'a> {
    summary: &'a mut SummaryBuilder,
    sink: &'a mut dyn Sink,
}

impl Sink for WithSummary<'_> {
    fn aligned(&mut self, s: &AlignedSample) {
        self.sink.aligned(s);
    }
    fn estimate(&mut self, r: &super::EstimateRow) {
        self.summary.estimate(r);
        self.sink.estimate(r);
    }
    fn event(&mut self, r: &super::EventRow) {
        self.sink.event(r);
    }
    fn identifiability(&mut self, r: &super::IdentifiabilityRow) {
        self.sink.identifiability(r);
    }
}

impl Identification {
    /// Identification with `config` against the analysis `model`.
    pub fn new(model: RobotModel, config: IdentifyConfig) -> Self {
        let summary = SummaryBuilder::new(config.summary_span);
        Self {
            identifier: Identifier::new(model, config),
            summary,
        }
    }

    /// The identifier itself, for the pipeline's split of the spike filter across two
    /// threads ([`Identifier::take_force_conditioner`]).
    pub fn identifier_mut(&mut self) -> &mut Identifier {
        &mut self.identifier
    }

    /// Feeds one aligned sample; what it produces goes to the summary and to `sink`.
    pub fn push(&mut self, sample: AlignedSample, sink: &mut dyn Sink) {
        let mut both = WithSummary {
            summary: &mut self.summary,
            sink,
        };
        self.identifier.push(sample, &mut both);
    }

    /// Flushes the identifier (into the summary and `sink`) and summarises: the run
    /// report and the summary rows, with errors against `truth` when it is given.
    pub fn finish(self, sink: &mut dyn Sink, truth: Option<&InertialParameters>) -> Identified {
        let Self {
            identifier,
            mut summary,
        } = self;
        let report = identifier.finish(&mut WithSummary {
            summary: &mut summary,
            sink,
        });
        Identified {
            summary: summary.finish(truth, &report),
            report,
        }
    }
}

/// Identifies `samples` with `config` against the analysis `model`: every row also goes to
/// `sink`; the summary has errors against `truth` when it is given.
pub fn identify_samples(
    model: RobotModel,
    config: IdentifyConfig,
    samples: impl IntoIterator<Item = AlignedSample>,
    sink: &mut dyn Sink,
    truth: Option<&InertialParameters>,
) -> Identified {
    let mut run = Identification::new(model, config);
    for s in samples {
        run.push(s, sink);
    }
    run.finish(sink, truth)
}
