//! grapple's Rerun sink (the `grapple-rerun` crate, with its blueprint): streams a run to a viewer (`spawn`, `connect[=URL]`) or to an `.rrd`
//! file (`save=FILE.rrd`) with the rerun crate 0.36.3; the viewer must be the same version
//! (`pip install rerun-sdk==0.36.3` or `cargo install rerun-cli@0.36.3`).
//!
//! Everything is on the `time` timeline (recording time, s). Entity paths:
//!
//! | path | content |
//! |---|---|
//! | `estimates/{p}/{method}/{estimator}` | estimate of parameter `p` (`m ax ay az Ixx Ixy Ixz Iyy Iyz Izz`), one row per window |
//! | `estimates/{p}/truth` | the true value (recordings with truth), one row per window |
//! | `estimates/{p}/switches/{method}/{estimator}` | a marker at each solver switch of the step `p` belongs to |
//! | `errors/{p}/{method}/{estimator}` | error in % (as in the summary table), recordings with truth |
//! | `errors/{p}/truth` | the zero line of the error plots, with the truth's rows |
//! | `residuals/{method}/step{1,2}/{estimator}` | norm of the a-priori residual (Eq 75); none for `ls-physical` beside `ls` (it is LS's) |
//! | `identifiability/{method}` | log10 of the condition number, per window |
//! | `physical/{method}/{estimator}` | 1 when the estimate is a physical body, else 0 |
//! | `events/switches` | text log: one entry per solver switch |
//! | `events/spikes` | text log: one warning per sample the spike filter replaced, at its time (topic, field, score, stamp; at most 1000) |
//! | `events/physical`, `events/conditioning` | text log: an estimate became (non-)physical, a method's data became ill- or well-conditioned |
//! | `telemetry/base/{angular,linear}_velocity`, `telemetry/joints/{position,velocity}`, `telemetry/{wrist,contact}/{force,torque}` | the aligned samples, several values per row |
//! | `scene/...` | the 3D scene ([`scene`]), at most 10 frames per second |
//! | `summary` | the summary table, markdown, at the end |
//!
//! Per-window series hold at most one row per [`lanes::SERIES_PERIOD`] (0.05 s) of recording
//! time per lane (every window of the paper preset; a row with a solver switch always goes).
//! Series are buffered and sent with `send_columns` in batches ([`columns::BATCH_ROWS`]
//! rows, and all of them every [`FLUSH_PERIOD`] s of recording time). If the viewer is not
//! there or goes away, the sink warns once on stderr and turns itself off.

pub mod blueprint;
pub mod columns;
mod connection;
mod held;
pub mod labels;
pub mod lanes;
mod properties;
pub mod ranges;
pub mod scene;
mod summary;
pub mod target;
mod tracks;

use ::rerun::{RecordingStream, RecordingStreamBuilder};
use columns::{Columns, SeriesId, Style};
use connection::Health;
use grapple_io::align::AlignedSample;
use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{EstimateRow, EventRow, IdentifiabilityRow, Parameters, Sink};
use grapple_sink::{RunInfo, RunResults};
use lanes::Lanes;
use scene::Scene;
use std::sync::Arc;
use std::time::Duration;

/// Recording time between two flushes of every buffered series, s.
pub const FLUSH_PERIOD: f64 = 10.0;

/// How long the sink waits for a viewer to accept the connection.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);

/// Estimators whose estimate the 3D scene shows, in order of preference.
const SCENE_ESTIMATORS: [EstimatorKind; 6] = [
    EstimatorKind::RlsApsa,
    EstimatorKind::Rls,
    EstimatorKind::Rtls,
    EstimatorKind::Tls,
    EstimatorKind::Apsa,
    EstimatorKind::Ls,
];

pub use target::{RerunTarget, TargetError};

/// Errors of the Rerun sink. A missing viewer is not one (it is a warning).
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The `--rerun` value or the URL is not understood.
    #[error("--rerun {0}")]
    Target(#[from] TargetError),
    /// The file could not be written.
    #[error("Rerun: {0}")]
    Open(String),
    /// The recording stream failed.
    #[error("Rerun: {0}")]
    Stream(#[from] ::rerun::RecordingStreamError),
    /// A batch could not be serialised.
    #[error("Rerun: {0}")]
    Serialize(#[from] ::rerun::SerializationError),
    /// The blueprint's view properties could not be built.
    #[error("Rerun blueprint: {0}")]
    Blueprint(String),
}

/// The view properties known before any data, sent with the blueprint `sent`: every plot
/// over the whole run ([`properties::whole_run`]), the event log's columns, and the y
/// `ranges` from the methods' expected errors ([`ranges`]).
fn initial_properties(
    sent: &properties::SentBlueprint,
    ranges: Vec<(String, properties::Property)>,
) -> Vec<(String, properties::Property)> {
    let mut props: Vec<(String, properties::Property)> = sent
        .time_series()
        .into_iter()
        .map(|v| (v, properties::Property::XRange(properties::whole_run())))
        .collect();
    props.push((
        blueprint::EVENTS.to_string(),
        properties::Property::LogColumns(blueprint::event_columns()),
    ));
    props.extend(ranges);
    props
}

/// Colours of the x, y and z lanes of the Telemetry tab's vector plots (base twist, wrist
/// and contact wrenches; `telemetry/...`, docs/design.md section 7).
pub const TELEMETRY_XYZ_COLORS: [[u8; 3]; 3] = [[230, 80, 80], [80, 200, 80], [80, 130, 240]];

/// Colours of the `n` joints' lanes of the Telemetry tab's joint plots, in chain order:
/// one blue, lightened towards white along the chain.
pub fn telemetry_joint_colors(n: usize) -> Vec<[u8; 3]> {
    (0..n)
        .map(|i| lanes::shade([90, 160, 255], i, n.max(1)))
        .collect()
}

/// Series ids of the aligned telemetry.
struct Telemetry {
    ids: [SeriesId; 8],
}

/// Streams a run to Rerun: see the module docs for what goes where.
pub struct RerunSink {
    rec: Option<RecordingStream>,
    health: Arc<Health>,
    save: bool,
    info: RunInfo,
    columns: Columns,
    scene: Scene,
    lanes: Lanes,
    telemetry: Option<Telemetry>,
    last_flush: Option<f64>,
    /// The blueprint as sent (for the scene's camera and the error plots' y ranges).
    blueprint: Option<properties::SentBlueprint>,
    /// The plots' y ranges as sent.
    yranges: ranges::YRanges,
    /// The saved file, while its messages are held (`RerunTarget::Save`).
    held: Option<Arc<held::HeldFile>>,
    eye_sent: bool,
}

impl RerunSink {
    /// Opens the stream to `target` for the run `info` and sends the blueprint. A viewer
    /// that cannot be reached is reported once on stderr and gives a sink that does nothing.
    pub fn new(target: RerunTarget, info: &RunInfo) -> Result<Self, RerunError> {
        let builder = RecordingStreamBuilder::new("grapple")
            .recording_name(format!("{} ({})", info.recording, info.config_name));
        let opened = connection::open(&target, builder, CONNECT_TIMEOUT)?;
        let truth = info.truth.as_ref().map(Parameters::from_truth);
        let shown = SCENE_ESTIMATORS
            .into_iter()
            .find(|e| info.estimators.contains(e))
            .or_else(|| info.estimators.first().copied());
        let shown_index = info
            .estimators
            .iter()
            .position(|e| Some(*e) == shown)
            .unwrap_or(0);
        let save = matches!(target, RerunTarget::Save(_));
        let mut sink = Self {
            rec: opened.rec,
            health: opened.health,
            save,
            info: info.clone(),
            columns: Columns::default(),
            scene: Scene::new(&info.model, shown, shown_index),
            lanes: Lanes::new(
                truth,
                info.estimators.clone(),
                info.omitted_lanes
                    .iter()
                    .map(|o| (o.method, o.estimator))
                    .collect(),
            ),
            telemetry: None,
            last_flush: None,
            blueprint: None,
            yranges: ranges::YRanges::new(!save),
            held: opened.held,
            eye_sent: false,
        };
        let a_priori = sink.lanes.a_priori_ranges(&info.methods);
        let ranges = sink.yranges.changed(a_priori, true);
        let setup = |rec: &RecordingStream| -> Result<properties::SentBlueprint, RerunError> {
            rec.set_log_tick_enabled(false);
            rec.set_log_time_enabled(false);
            let bp = properties::send(
                rec,
                &blueprint::blueprint(&info.methods, info.truth.is_some()),
                |sent| initial_properties(sent, ranges),
            )?;
            Scene::send_static(rec)?;
            let doc = grapple_sink::report::header_markdown(info);
            rec.log_static(
                "summary",
                &::rerun::TextDocument::new(doc).with_media_type(::rerun::MediaType::markdown()),
            )?;
            Ok(bp)
        };
        if let Some(rec) = &sink.rec {
            match setup(rec) {
                Ok(bp) => sink.blueprint = Some(bp),
                Err(e) => sink.fail(e),
            }
        }
        Ok(sink)
    }

    /// Sends the y ranges of the data so far that moved (all of them when `all`).
    fn send_ranges(&mut self, rec: &RecordingStream, all: bool) -> Result<(), RerunError> {
        let props = self.yranges.changed(self.lanes.data_ranges(), all);
        if let (Some(bp), false) = (&mut self.blueprint, props.is_empty()) {
            bp.set(rec, &props)?;
        }
        Ok(())
    }

    /// Warnings printed so far (0, or 1 once the viewer was found missing or gone).
    pub fn warnings(&self) -> usize {
        self.health.warnings()
    }

    /// True while data still goes somewhere.
    pub fn is_active(&self) -> bool {
        self.rec.is_some() && !self.health.is_dead()
    }

    /// Rows logged so far per series entity path (scene and text entities excluded).
    pub fn series_rows(&self) -> Vec<(String, u64)> {
        self.columns.rows()
    }

    fn fail(&mut self, e: RerunError) {
        self.health.fail(&format!("logging stopped: {e}"));
    }

    /// Runs `f` with the live stream; turns the sink off on error.
    fn with(&mut self, f: impl FnOnce(&mut Self, &RecordingStream) -> Result<(), RerunError>) {
        if self.health.is_dead() {
            return;
        }
        let Some(rec) = self.rec.take() else { return };
        let r = f(self, &rec);
        self.rec = Some(rec);
        if let Err(e) = r {
            self.fail(e);
        }
    }

    fn telemetry_ids(&mut self, rec: &RecordingStream) -> Result<[SeriesId; 8], RerunError> {
        if let Some(t) = &self.telemetry {
            return Ok(t.ids);
        }
        let xyz = |c: [[u8; 3]; 3]| Style::Lines {
            names: vec!["x".into(), "y".into(), "z".into()],
            colors: c.to_vec(),
            width: 1.5,
        };
        let rgbc = TELEMETRY_XYZ_COLORS;
        let names = self.info.model.joint_names();
        let palette = telemetry_joint_colors(names.len());
        let joints = || Style::Lines {
            names: names.clone(),
            colors: palette.clone(),
            width: 1.5,
        };
        let n = names.len();
        let spec = [
            ("telemetry/base/angular_velocity", 3, xyz(rgbc)),
            ("telemetry/base/linear_velocity", 3, xyz(rgbc)),
            ("telemetry/joints/position", n, joints()),
            ("telemetry/joints/velocity", n, joints()),
            ("telemetry/wrist/force", 3, xyz(rgbc)),
            ("telemetry/wrist/torque", 3, xyz(rgbc)),
            ("telemetry/contact/force", 3, xyz(rgbc)),
            ("telemetry/contact/torque", 3, xyz(rgbc)),
        ];
        let ids = spec.map(|(p, w, s)| self.columns.add(p.to_string(), w, s));
        self.columns.send_styles(rec)?;
        self.telemetry = Some(Telemetry { ids });
        Ok(ids)
    }

    /// Sends the end-of-run summary, flushes everything and closes the stream. Only a
    /// file that cannot be written is an error; a lost viewer was already reported.
    pub fn finish(mut self, results: &RunResults) -> Result<(), RerunError> {
        self.with(|s, rec| {
            s.lanes.finish();
            s.columns.flush(rec)?;
            s.scene.flush(rec, true)?;
            // A file gets the whole run's ranges; a live viewer only those its lanes
            // would leave (a re-send sets it back to the Mass tab: at the end of a stream
            // the web live check found its Identifiability tab reset so).
            let live = s.yranges.live();
            s.send_ranges(rec, !live)?;
            summary::send_rejections(rec, results)?;
            rec.log_static(
                "summary",
                &::rerun::TextDocument::new(grapple_sink::report::summary_markdown(
                    &s.info, results,
                ))
                .with_media_type(::rerun::MediaType::markdown()),
            )?;
            Ok(())
        });
        let Some(rec) = self.rec.take() else {
            return Ok(());
        };
        if self.health.is_dead() {
            if let Some(held) = self.held.take() {
                drop(rec);
                let _ = held.close();
                return Ok(());
            }
            std::thread::spawn(move || drop(rec));
            return Ok(());
        }
        let flushed = rec.flush_with_timeout(Duration::from_secs(60));
        match flushed {
            Err(e) if self.save => {
                return Err(RerunError::Open(format!(
                    "could not write the recording: {e}"
                )));
            }
            Err(e) => self
                .health
                .fail(&format!("the viewer did not take all data ({e})")),
            Ok(()) => {}
        }
        drop(rec);
        if let Some(held) = self.held.take() {
            held.close()
                .map_err(|e| RerunError::Open(format!("could not write the recording: {e}")))?;
        }
        Ok(())
    }
}

impl Sink for RerunSink {
    fn aligned(&mut self, s: &AlignedSample) {
        self.with(|me, rec| {
            let ids = me.telemetry_ids(rec)?;
            let b = &s.base;
            let rows: [&[f64]; 8] = [
                b.angular_velocity.as_slice(),
                b.linear_velocity.as_slice(),
                s.joint_position.as_slice(),
                s.joint_velocity.as_slice(),
                s.wrist.force.as_slice(),
                s.wrist.torque.as_slice(),
                s.contact.force.as_slice(),
                s.contact.torque.as_slice(),
            ];
            for (id, v) in ids.iter().zip(rows) {
                me.columns.push(rec, *id, s.t, v)?;
            }
            let truth = me.lanes.truth().copied();
            me.scene.sample(rec, &me.info.model, truth.as_ref(), s)?;
            if !me.eye_sent
                && let (Some(eye), Some(bp)) = (me.scene.eye(), &mut me.blueprint)
            {
                me.eye_sent = true;
                bp.set(
                    rec,
                    &[(
                        "Scene".to_string(),
                        properties::Property::Eye(Box::new(eye)),
                    )],
                )?;
            }
            if me.last_flush.is_none_or(|l| s.t >= l + FLUSH_PERIOD) {
                me.last_flush = Some(s.t);
                me.columns.flush(rec)?;
                me.scene.flush(rec, false)?;
                me.send_ranges(rec, false)?;
            }
            Ok(())
        });
    }

    fn estimate(&mut self, row: &EstimateRow) {
        self.with(|me, rec| {
            me.scene
                .estimate(row.method, row.estimator, &row.parameters);
            me.lanes.estimate(&mut me.columns, rec, row)
        });
    }

    fn event(&mut self, row: &EventRow) {
        self.with(|me, rec| me.lanes.event(&mut me.columns, rec, row));
    }

    fn identifiability(&mut self, row: &IdentifiabilityRow) {
        self.with(|me, rec| me.lanes.identifiability(&mut me.columns, rec, row));
    }
}
