//! Parquet export of an identification run: one zstd-compressed file per table in
//! an output directory, layouts in `schemas/tables.md`.
//!
//! * Streamed tables (`telemetry`, `estimates`, `residuals`, `events`, `identifiability`)
//!   are written as the run goes: every [`ParquetOptions::batch_rows`] rows become one row
//!   group, so memory does not grow with the recording.
//! * End-of-run tables (`summary`, `rejections`, `ill_conditioned`, `lost_chunks`) are
//!   written by [`ParquetSink::finish`].
//! * Units and frames are in the Arrow field metadata (`unit`, `frame`); the recording name,
//!   its scenario and the run's settings are in the file key-value metadata (`grapple.*`).
//! * Atomic: each file is written under a hidden temporary name in the same directory and
//!   renamed after an fsync at `finish`. A killed run leaves no file under a final name that
//!   is incomplete; an error or a drop removes the temporary files.

pub mod schema;
pub mod table;

pub use table::{Row, TableWriter, write_atomic};

use super::{RunInfo, RunResults};
use crate::verdicts::{Dwell, Output, RawChange, VERDICT_DWELL};
use grapple_io::align::AlignedSample;
use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{
    EstimateRow, EventRow, IdentifiabilityRow, Method, Physical, Sink,
};
use std::path::{Path, PathBuf};

/// What can go wrong while exporting.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A file system operation failed.
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    /// The Parquet or Arrow writer of a table failed.
    #[error("table {0}: {1}")]
    Parquet(String, String),
    /// A row did not match its table's schema (a bug, reported rather than panicking).
    #[error("schema: {0}")]
    Schema(String),
}

/// Writer settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ParquetOptions {
    /// Rows buffered per table before they are written as one row group.
    pub batch_rows: usize,
    /// zstd level (1-22).
    pub zstd_level: i32,
}

impl Default for ParquetOptions {
    /// 8192 rows per row group, zstd level 3.
    fn default() -> Self {
        Self {
            batch_rows: 8192,
            zstd_level: 3,
        }
    }
}

/// One finished table.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSummary {
    /// Table name (the file stem).
    pub name: String,
    /// Final path.
    pub path: PathBuf,
    /// Rows written.
    pub rows: u64,
}

/// What [`ParquetSink::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ExportSummary {
    /// The tables, in the order written.
    pub tables: Vec<TableSummary>,
}

impl ExportSummary {
    /// Rows of the table `name`, if it was written.
    pub fn rows(&self, name: &str) -> Option<u64> {
        self.tables.iter().find(|t| t.name == name).map(|t| t.rows)
    }
}

/// The names of all tables a [`ParquetSink`] writes, in order.
pub const TABLES: [&str; 9] = [
    "telemetry",
    "estimates",
    "residuals",
    "events",
    "identifiability",
    "summary",
    "rejections",
    "ill_conditioned",
    "lost_chunks",
];

/// The file key-value metadata of a run: `grapple.recording`, `grapple.recording_path`,
/// `grapple.scenario` (JSON object), `grapple.config`, `grapple.config_toml` (the
/// effective configuration), `grapple.methods`,
/// `grapple.estimators`, `grapple.omitted_lanes` (JSON, when a lane of those is left out:
/// `[{"method", "estimator", "reason"}]`), `grapple.truth` (JSON, when known),
/// `grapple.version`.
pub fn file_metadata(info: &RunInfo) -> Vec<(String, String)> {
    let mut md = vec![
        ("grapple.recording".to_string(), info.recording.clone()),
        (
            "grapple.recording_path".to_string(),
            info.path.display().to_string(),
        ),
        (
            "grapple.scenario".to_string(),
            serde_json::to_string(&info.scenario).unwrap_or_default(),
        ),
        ("grapple.config".to_string(), info.config_name.clone()),
        ("grapple.config_toml".to_string(), info.config_toml.clone()),
        ("grapple.methods".to_string(), info.method_names().join(",")),
        (
            "grapple.estimators".to_string(),
            info.estimator_names().join(","),
        ),
        (
            "grapple.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ];
    if !info.omitted_lanes.is_empty() {
        md.push((
            "grapple.omitted_lanes".to_string(),
            serde_json::to_string(&info.omitted_lanes).unwrap_or_default(),
        ));
    }
    if let Some(t) = &info.truth {
        let p = grapple_physics::identify::Parameters::from_truth(t).values();
        let obj: serde_json::Map<String, serde_json::Value> =
            grapple_physics::identify::output::PARAMETER_NAMES
                .iter()
                .zip(p)
                .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
                .collect();
        md.push((
            "grapple.truth".to_string(),
            serde_json::Value::Object(obj).to_string(),
        ));
    }
    md
}

/// Streams a run into Parquet tables in one directory.
pub struct ParquetSink {
    dir: PathBuf,
    metadata: Vec<(String, String)>,
    options: ParquetOptions,
    telemetry: TableWriter,
    estimates: TableWriter,
    residuals: TableWriter,
    events: TableWriter,
    identifiability: TableWriter,
    /// Dwell filters of the physical verdict per lane and of the conditioning per method.
    verdicts: Vec<(VerdictLane, Dwell)>,
    error: Option<ExportError>,
}

/// Whose verdict a dwell filter follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum VerdictLane {
    Physical(Method, EstimatorKind),
    Conditioning(Method),
}

impl ParquetSink {
    /// Starts the tables in `dir` (created if missing) with default options.
    pub fn create(dir: &Path, info: &RunInfo) -> Result<Self, ExportError> {
        Self::create_with(dir, info, ParquetOptions::default())
    }

    /// Starts the tables in `dir` with `options`.
    pub fn create_with(
        dir: &Path,
        info: &RunInfo,
        options: ParquetOptions,
    ) -> Result<Self, ExportError> {
        std::fs::create_dir_all(dir).map_err(|e| ExportError::Io(dir.to_path_buf(), e))?;
        let metadata = file_metadata(info);
        let open = |name: &str, s: arrow::datatypes::Schema| {
            let mut md = metadata.clone();
            md.push(("grapple.table".into(), name.into()));
            TableWriter::create(&dir.join(format!("{name}.parquet")), s, &md, &options)
        };
        Ok(Self {
            telemetry: open("telemetry", schema::telemetry(&info.model.joint_names()))?,
            estimates: open("estimates", schema::estimates())?,
            residuals: open("residuals", schema::residuals())?,
            events: open("events", schema::events())?,
            identifiability: open("identifiability", schema::identifiability())?,
            dir: dir.to_path_buf(),
            metadata,
            options,
            verdicts: Vec::new(),
            error: None,
        })
    }

    /// The first error a streamed row ran into, if any (rows after it are dropped).
    pub fn error(&self) -> Option<&ExportError> {
        self.error.as_ref()
    }

    fn record(&mut self, r: Result<(), ExportError>) {
        if let (Err(e), None) = (r, &self.error) {
            self.error = Some(e);
        }
    }

    fn table(&self, name: &str, s: arrow::datatypes::Schema) -> Result<TableWriter, ExportError> {
        let mut md = self.metadata.clone();
        md.push(("grapple.table".into(), name.into()));
        TableWriter::create(
            &self.dir.join(format!("{name}.parquet")),
            s,
            &md,
            &self.options,
        )
    }

    /// Feeds a verdict to its lane's dwell filter and writes the raw changes it resolves.
    fn verdict(&mut self, lane: VerdictLane, t: f64, verdict: bool) {
        let i = match self.verdicts.iter().position(|(l, _)| *l == lane) {
            Some(i) => i,
            None => {
                self.verdicts.push((lane, Dwell::default()));
                self.verdicts.len() - 1
            }
        };
        for out in self.verdicts[i].1.push(t, verdict) {
            if let Output::Raw(c) = out {
                self.verdict_row(lane, &c);
            }
        }
    }

    /// One raw verdict change as an `events` row (see `schemas/tables.md`).
    fn verdict_row(&mut self, lane: VerdictLane, c: &RawChange) {
        let (kind, method, estimator, names) = match lane {
            VerdictLane::Physical(m, e) => ("physical", m, e.name(), ["not-physical", "physical"]),
            VerdictLane::Conditioning(m) => (
                "conditioning",
                m,
                "",
                ["well-conditioned", "ill-conditioned"],
            ),
        };
        let r = self.events.push(|row| {
            row.f64(c.t).str(method.name()).str(estimator).i32(0);
            row.str(names[usize::from(c.from)])
                .str(names[usize::from(c.to)])
                .str("dwell")
                .f64(VERDICT_DWELL)
                .f64(c.held);
            row.i64(0).str(kind).bool(c.reported);
        });
        self.record(r);
    }

    /// Writes the end-of-run tables and renames every table to its final name.
    pub fn finish(mut self, results: &RunResults) -> Result<ExportSummary, ExportError> {
        for i in 0..self.verdicts.len() {
            let lane = self.verdicts[i].0;
            if let Some(c) = self.verdicts[i].1.finish() {
                self.verdict_row(lane, &c);
            }
        }
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let mut summary = self.table("summary", schema::summary())?;
        for r in results.summary {
            summary.push(|row| {
                row.str(r.method.name())
                    .str(r.estimator.name())
                    .str(r.parameter)
                    .str(r.unit)
                    .f64(r.mean);
                row.opt_f64(r.truth)
                    .opt_f64(r.error_percent)
                    .opt_f64(r.error_abs)
                    .opt_f64(r.ci95)
                    .opt_str(r.ci95_covers)
                    .str(r.physical.name())
                    .opt_str(r.physical_reason.as_deref())
                    .opt_f64(r.nearest_physical);
            })?;
        }
        let mut rejections = self.table("rejections", schema::rejections())?;
        for r in &results.report.rejected {
            let src = results.source_of(r.channel);
            rejections.push(|row| {
                row.str(r.channel)
                    .str(&src.topic)
                    .str(&src.field)
                    .f64(r.t)
                    .i64(i64::try_from(r.time_ns).unwrap_or(i64::MAX))
                    .f64(r.score);
            })?;
        }
        let mut ill = self.table("ill_conditioned", schema::ill_conditioned())?;
        for r in &results.report.ill_conditioned {
            ill.push(|row| {
                row.str(r.method.name()).f64(r.from).f64(r.to).f64(r.worst);
            })?;
        }
        let mut lost = self.table("lost_chunks", schema::lost_chunks())?;
        let int = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        for l in results.lost {
            lost.push(|row| {
                row.str(&l.file.display().to_string())
                    .i64(int(l.offset))
                    .i64(int(l.length))
                    .i64(int(l.start_ns))
                    .i64(int(l.end_ns))
                    .opt_i64(l.messages.map(int))
                    .str(&l.reason);
            })?;
        }
        let mut out = ExportSummary::default();
        for t in [
            self.telemetry,
            self.estimates,
            self.residuals,
            self.events,
            self.identifiability,
            summary,
            rejections,
            ill,
            lost,
        ] {
            out.tables.push(t.finish()?);
        }
        Ok(out)
    }
}

impl Sink for ParquetSink {
    fn aligned(&mut self, s: &AlignedSample) {
        if self.error.is_some() {
            return;
        }
        let b = &s.base;
        let q = b.orientation.quaternion();
        let (w, c) = (&s.wrist, &s.contact);
        let r = self.telemetry.push(|row| {
            row.f64(s.t)
                .i64(i64::try_from(s.time_ns).unwrap_or(i64::MAX))
                .i32(i32::try_from(s.segment).unwrap_or(i32::MAX));
            for v in [b.position.x, b.position.y, b.position.z, q.w, q.i, q.j, q.k] {
                row.f64(v);
            }
            for v in b.linear_velocity.iter().chain(b.angular_velocity.iter()) {
                row.f64(*v);
            }
            row.list_f64(s.joint_position.as_slice())
                .list_f64(s.joint_velocity.as_slice());
            for v in w
                .force
                .iter()
                .chain(w.torque.iter())
                .chain(c.force.iter())
                .chain(c.torque.iter())
            {
                row.f64(*v);
            }
            row.i32(s.raw_wrist.len().min(i32::MAX as usize) as i32)
                .i32(s.raw_contact.len().min(i32::MAX as usize) as i32);
        });
        self.record(r);
    }

    fn estimate(&mut self, e: &EstimateRow) {
        if self.error.is_some() {
            return;
        }
        let p = e.parameters.values();
        let window = i64::try_from(e.window).unwrap_or(i64::MAX);
        let r = self.estimates.push(|row| {
            row.f64(e.t)
                .i64(window)
                .str(e.method.name())
                .str(e.estimator.name())
                .opt_f64(e.parameters.mass);
            for v in &p[1..] {
                row.f64(*v);
            }
            row.str(e.solver_step1.name())
                .str(e.solver_step2.name())
                .f64(e.residual_step1)
                .f64(e.residual_step2);
            row.str(e.physical.name())
                .opt_str(e.physical_reason.as_deref());
        });
        self.record(r);
        self.verdict(
            VerdictLane::Physical(e.method, e.estimator),
            e.t,
            e.physical == Physical::Yes,
        );
        for (step, res) in [(1, e.residual_step1), (2, e.residual_step2)] {
            let r = self.residuals.push(|row| {
                row.f64(e.t)
                    .i64(window)
                    .str(e.method.name())
                    .str(e.estimator.name())
                    .i32(step)
                    .f64(res);
            });
            self.record(r);
        }
    }

    fn event(&mut self, e: &EventRow) {
        if self.error.is_some() {
            return;
        }
        let ev = &e.event;
        let criterion = serde_json::to_value(ev.criterion)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let r = self.events.push(|row| {
            row.f64(ev.t)
                .str(e.method.name())
                .str(e.estimator.name())
                .i32(i32::from(e.step));
            row.str(ev.from.name())
                .str(ev.to.name())
                .str(&criterion)
                .f64(ev.threshold)
                .f64(ev.value);
            row.i64(i64::try_from(ev.update_index).unwrap_or(i64::MAX))
                .str("switch")
                .bool(true);
        });
        self.record(r);
    }

    fn identifiability(&mut self, i: &IdentifiabilityRow) {
        if self.error.is_some() {
            return;
        }
        let r = self.identifiability.push(|row| {
            row.f64(i.t)
                .str(i.method.name())
                .f64(i.condition)
                .bool(i.ill_conditioned);
        });
        self.record(r);
        self.verdict(VerdictLane::Conditioning(i.method), i.t, i.ill_conditioned);
    }
}
