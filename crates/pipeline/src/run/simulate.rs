//! A scenario simulated into an MCAP recording: every sensor sample and its truth, the
//! attached analysis model (the true model with the scenario's model errors), the true
//! model and the scenario as metadata.

use grapple_io::mcap_write::{RecordingMeta, RecordingWriter, WriteError, WriteSummary};
use grapple_physics::model::{ModelError, ScenarioPreset, to_toml_string};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::{Scenario, ScenarioError, resolve_model};
use grapple_physics::sim::sensors;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// What can stop a simulation. Each names the scenario or the file.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The scenario's model cannot be loaded.
    #[error("scenario {scenario}: model: {error}")]
    Model {
        /// The scenario's name.
        scenario: String,
        /// Which body and field, and why.
        error: ModelError,
    },
    /// The scenario's numbers are not usable.
    #[error("scenario {scenario}: {error}")]
    Scenario {
        /// The scenario's name.
        scenario: String,
        /// Which key, and why.
        error: ScenarioError,
    },
    /// The scenario cannot be stored as JSON metadata.
    #[error("scenario {scenario}: {error}")]
    Json {
        /// The scenario's name.
        scenario: String,
        /// The cause.
        error: serde_json::Error,
    },
    /// The scenario file cannot be read.
    #[error("cannot read scenario file {}: {error}", path.display())]
    ScenarioRead {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// The scenario file is not a scenario.
    #[error("scenario file {}: {error}", path.display())]
    ScenarioFile {
        /// The file.
        path: PathBuf,
        /// Which key, and why.
        error: ScenarioError,
    },
    /// Writing the recording failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// Where a scenario comes from: a preset's name (`paper-3dof`, `paper-7dof`), else a
/// scenario TOML file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScenarioSource {
    /// A built-in scenario.
    Preset(ScenarioPreset),
    /// A scenario file.
    File(PathBuf),
}

impl ScenarioSource {
    /// A preset when `s` names one, else the file `s`.
    pub fn parse(s: &str) -> Result<Self, std::convert::Infallible> {
        Ok(match ScenarioPreset::from_name(s) {
            Some(p) => ScenarioSource::Preset(p),
            None => ScenarioSource::File(PathBuf::from(s)),
        })
    }

    /// The scenario.
    pub fn load(&self) -> Result<Scenario, SimulateError> {
        match self {
            ScenarioSource::Preset(p) => Ok(Scenario::preset(*p)),
            ScenarioSource::File(path) => {
                let text =
                    std::fs::read_to_string(path).map_err(|error| SimulateError::ScenarioRead {
                        path: path.clone(),
                        error,
                    })?;
                Scenario::from_toml_str(&text).map_err(|error| SimulateError::ScenarioFile {
                    path: path.clone(),
                    error,
                })
            }
        }
    }
}

/// What a simulation wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Simulated {
    /// The recording: path, messages per topic, size.
    pub recording: WriteSummary,
    /// The name of the true model simulated.
    pub model: String,
    /// What the model reader decided (URDF bodies held rigid and merged), one line each.
    pub warnings: Vec<String>,
}

/// Simulates `s` into the recording at `path` (written to a temporary file and renamed
/// when complete), with a progress bar on a terminal unless `quiet`.
pub fn simulate_recording(
    s: &Scenario,
    path: &Path,
    quiet: bool,
) -> Result<Simulated, SimulateError> {
    let loaded = resolve_model(&s.model, s.object_link.as_deref()).map_err(|error| {
        SimulateError::Model {
            scenario: s.name.clone(),
            error,
        }
    })?;
    let truth = loaded.model;
    s.validate(truth.dof())
        .map_err(|error| SimulateError::Scenario {
            scenario: s.name.clone(),
            error,
        })?;
    let attached = s.analysis_model(&truth);
    let frames = grapple_io::topics::Frames {
        wrist: truth
            .links
            .last()
            .map(|l| l.body.name.clone())
            .unwrap_or_default(),
        ..Default::default()
    };
    let meta = RecordingMeta {
        model_toml: Some(to_toml_string(&attached).into_bytes()),
        scenario: scenario_metadata(s, &to_toml_string(&truth))?,
        frames,
        attachment_time_ns: s.start_time_ns,
        topics: BTreeMap::new(),
    };
    let mut writer = RecordingWriter::create(path, &meta)?;
    let bar = progress_bar(s, quiet);
    let passes = if s.noise == NoiseLevel::None { 1 } else { 2 };
    let tenths = (s.duration * 10.0) as u64;
    let mut pass = 0u64;
    let mut last = f64::INFINITY;
    sensors::run(
        s,
        &truth,
        |sample| writer.write(&sample),
        |t| {
            if t < last {
                pass += 1;
            }
            last = t;
            bar.set_length(tenths * passes);
            bar.set_position(((pass - 1) as f64 * s.duration * 10.0 + t * 10.0) as u64);
        },
    )?;
    bar.finish_and_clear();
    Ok(Simulated {
        recording: writer.finish()?,
        model: truth.name,
        warnings: loaded.warnings,
    })
}

/// The `grapple.scenario` metadata: the scenario as JSON, the true model as TOML, and
/// one-line entries for people (name, seed, noise, duration, model errors, generator).
fn scenario_metadata(
    s: &Scenario,
    true_model_toml: &str,
) -> Result<BTreeMap<String, String>, SimulateError> {
    let json = serde_json::to_string(s).map_err(|error| SimulateError::Json {
        scenario: s.name.clone(),
        error,
    })?;
    let model_errors = s.errors_applied().map_or("none".into(), |e| {
        let mut line = format!(
            "base_mass {} base_centroid {}",
            e.base_mass, e.base_centroid
        );
        if e.base_inertia != 0.0 {
            line += &format!(" base_inertia {}", e.base_inertia);
        }
        if e.drawn {
            line += " (drawn per seed)";
        }
        line
    });
    Ok(BTreeMap::from([
        ("json".to_string(), json),
        ("true_model_toml".to_string(), true_model_toml.to_string()),
        ("name".to_string(), s.name.clone()),
        ("seed".to_string(), s.seed.to_string()),
        ("noise".to_string(), noise_line(s)),
        ("duration".to_string(), s.duration.to_string()),
        ("model_errors".to_string(), model_errors),
        (
            "generator".to_string(),
            format!("grapple {}", env!("CARGO_PKG_VERSION")),
        ),
    ]))
}

/// The noise level, and the channels it is on when the scenario names them
/// (`paper on base.angular_velocity, contact.force`), for `inspect` and people.
fn noise_line(s: &Scenario) -> String {
    match &s.noise_channels {
        None => s.noise.name().to_string(),
        Some(channels) => format!(
            "{} on {}",
            s.noise.name(),
            channels
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Simulated time in tenths of a second over every pass; hidden when `quiet` or stderr
/// is not a terminal.
fn progress_bar(s: &Scenario, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new((s.duration * 10.0) as u64);
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} (0.1 s) {eta}") {
        b.set_style(style);
    }
    b.set_message(format!("simulating {}", s.name));
    b
}
