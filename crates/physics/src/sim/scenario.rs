//! Scenarios: what to simulate (model, trajectory, duration), how the sensors sample and
//! how noisy they are, and the analysis model's errors. Read from TOML
//! (`schemas/scenario.schema.json`) or built from a preset name.
//! See docs/design.md sections 5 and 16.

use super::noise::{NoiseChannel, NoiseLevel};
use super::trajectory::CosineAcceleration;
use crate::model::{LoadOptions, LoadedModel, ModelError, RobotModel, ScenarioPreset, preset};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Timing of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorTiming {
    /// Sample rate, Hz; `None` uses the scenario's `1 / sample_period`.
    pub rate: Option<f64>,
    /// Standard deviation of the header-stamp jitter, s.
    pub stamp_jitter: f64,
    /// Constant offset of the sensor clock (header stamp minus true time), s.
    pub clock_offset: f64,
    /// Delay from sampling to logging (log time minus true time), s.
    pub latency: f64,
}

impl Default for SensorTiming {
    fn default() -> Self {
        Self {
            rate: None,
            stamp_jitter: 0.0,
            clock_offset: 0.0,
            latency: 0.0,
        }
    }
}

/// Timing of the four sensors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sensors {
    /// Spacecraft odometry.
    pub base: SensorTiming,
    /// Joint encoders.
    pub joints: SensorTiming,
    /// Wrist force/torque sensor.
    pub wrist: SensorTiming,
    /// Contact force sensor.
    pub contact: SensorTiming,
}

/// Errors of the analysis model attached to the recording (the paper's 5%).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelErrors {
    /// Relative error of the spacecraft mass (0.05 = 5% high).
    pub base_mass: f64,
    /// Shift of `^0a_0` as a fraction of `|^0a_0 + ^0b_0|`, along (1,1,1)/sqrt(3); joint 1's
    /// mount point stays exact.
    pub base_centroid: f64,
}

impl Default for ModelErrors {
    fn default() -> Self {
        Self {
            base_mass: 0.05,
            base_centroid: 0.05,
        }
    }
}

/// A complete simulation scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name written into the recording.
    pub name: String,
    /// The true model: a preset name (`paper-3dof`, `paper-7dof`) or a model file path
    /// (TOML or URDF, relative to the working directory).
    pub model: String,
    /// The URDF link that is the grasped object; `None` uses the default rule
    /// (`grapple::model::urdf` docs, README).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_link: Option<String>,
    /// Length of the run, s.
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Default sensor sample period, s (the paper's tau = 0.005).
    #[serde(default = "default_period")]
    pub sample_period: f64,
    /// Longest integration step, s.
    #[serde(default = "default_step")]
    pub max_step: f64,
    /// Seed of every random draw.
    #[serde(default)]
    pub seed: u64,
    /// Noise preset.
    #[serde(default = "default_noise")]
    pub noise: NoiseLevel,
    /// Analysis-model errors; `None` attaches the true model. Applied only with noise,
    /// unless `model_errors_without_noise` is set.
    #[serde(default = "default_errors")]
    pub model_errors: Option<ModelErrors>,
    /// Apply `model_errors` even to a noise-free run.
    #[serde(default)]
    pub model_errors_without_noise: bool,
    /// The channels the noise goes on (docs/design.md section 16); `None`, every noisy
    /// channel. For finding which channel an effect comes from: the others read the truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_channels: Option<Vec<NoiseChannel>>,
    /// Joint trajectory.
    #[serde(default)]
    pub trajectory: CosineAcceleration,
    /// Sensor timing.
    #[serde(default)]
    pub sensors: Sensors,
    /// Time of t = 0, ns since the Unix epoch (default 2026-01-01T00:00:00Z).
    #[serde(default = "default_start")]
    pub start_time_ns: u64,
}

fn default_duration() -> f64 {
    100.0
}
fn default_period() -> f64 {
    0.005
}
fn default_step() -> f64 {
    0.005 / 2.0
}
fn default_noise() -> NoiseLevel {
    NoiseLevel::Paper
}
fn default_errors() -> Option<ModelErrors> {
    Some(ModelErrors::default())
}
fn default_start() -> u64 {
    1_767_225_600_000_000_000
}

impl Scenario {
    /// The scenario of a preset model with the paper's settings (Table 3, tau = 0.005 s,
    /// 100 s, paper noise, 5% model error).
    pub fn preset(p: ScenarioPreset) -> Self {
        Self {
            name: p.name().to_string(),
            model: p.name().to_string(),
            object_link: None,
            duration: default_duration(),
            sample_period: default_period(),
            max_step: default_step(),
            seed: 0,
            noise: default_noise(),
            model_errors: default_errors(),
            model_errors_without_noise: false,
            noise_channels: None,
            trajectory: CosineAcceleration::default(),
            sensors: Sensors::default(),
            start_time_ns: default_start(),
        }
    }

    /// Parses a scenario TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        toml::from_str(text).map_err(ScenarioError::Toml)
    }

    /// Checks the numbers are usable for a model with `dof` joints.
    pub fn validate(&self, dof: usize) -> Result<(), ScenarioError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ScenarioError::value(
                    name,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        pos("duration", self.duration)?;
        pos("sample_period", self.sample_period)?;
        pos("max_step", self.max_step)?;
        for (name, s) in self.sensor_list() {
            if let Some(r) = s.rate {
                pos(&format!("sensors.{name}.rate"), r)?;
            }
            for (field, v) in [
                ("stamp_jitter", s.stamp_jitter),
                ("clock_offset", s.clock_offset),
                ("latency", s.latency),
            ] {
                if !v.is_finite() || (field != "clock_offset" && v < 0.0) {
                    return Err(ScenarioError::value(
                        &format!("sensors.{name}.{field}"),
                        format!(
                            "must be finite{}, got {v}",
                            if field == "clock_offset" {
                                ""
                            } else {
                                " and not negative"
                            }
                        ),
                    ));
                }
            }
        }
        self.trajectory.validate(dof)
    }

    /// The four sensors with their names.
    pub fn sensor_list(&self) -> [(&'static str, SensorTiming); 4] {
        [
            ("base", self.sensors.base),
            ("joints", self.sensors.joints),
            ("wrist", self.sensors.wrist),
            ("contact", self.sensors.contact),
        ]
    }

    /// Sample rate of a sensor, Hz.
    pub fn rate(&self, s: &SensorTiming) -> f64 {
        s.rate.unwrap_or(1.0 / self.sample_period)
    }

    /// Whether the attached model carries the errors.
    pub fn errors_applied(&self) -> Option<ModelErrors> {
        if self.noise != NoiseLevel::None || self.model_errors_without_noise {
            self.model_errors
        } else {
            None
        }
    }
}

/// The analysis model: the true model with the spacecraft's mass and centroid errors
/// (docs/design.md section 5). Joint 1's mount point `^0a_0 + ^0b_0` is kept exact.
pub fn analysis_model(truth: &RobotModel, errors: &ModelErrors) -> RobotModel {
    let mut m = truth.clone();
    let mount = truth.base.a + truth.base.b;
    m.base.mass *= 1.0 + errors.base_mass;
    m.base.a += Vector3::new(1.0, 1.0, 1.0).normalize() * (errors.base_centroid * mount.norm());
    m.base.b = mount - m.base.a;
    m
}

/// The true model a scenario names: a preset, else a model file (its URDF object link
/// `object_link`, default rule if `None`), with the reader's warnings.
pub fn resolve_model(name: &str, object_link: Option<&str>) -> Result<LoadedModel, ModelError> {
    match ScenarioPreset::from_name(name) {
        Some(p) => Ok(LoadedModel {
            model: preset(p),
            warnings: Vec::new(),
        }),
        None => crate::model::load_model_with(
            std::path::Path::new(name),
            &LoadOptions {
                object_link: object_link.map(str::to_string),
                ..Default::default()
            },
        ),
    }
}

/// A scenario that cannot be used: the TOML does not read, or a value is out of range
/// (with its key and why, as in [`ModelError`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The document does not parse or has an unknown key.
    #[error("{0}")]
    Toml(toml::de::Error),
    /// A value out of range.
    #[error("{key} {reason}")]
    Value {
        /// Its key, e.g. `duration` or `sensors.wrist.latency`.
        key: String,
        /// What is wrong, as a predicate (`must be positive and finite, got -1`).
        reason: String,
    },
}

impl ScenarioError {
    /// A value error for `key`.
    pub fn value(key: &str, reason: impl Into<String>) -> Self {
        ScenarioError::Value {
            key: key.to_string(),
            reason: reason.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analysis_model_keeps_the_mount_point() {
        let truth = preset(ScenarioPreset::Paper3Dof);
        let m = analysis_model(&truth, &ModelErrors::default());
        assert!((m.base.mass - 1050.0).abs() < 1e-9);
        assert!(((m.base.a + m.base.b) - (truth.base.a + truth.base.b)).norm() < 1e-15);
        let shift = m.base.a - truth.base.a;
        assert!((shift.norm() - 0.05).abs() < 1e-15);
        assert!((shift.x - shift.z).abs() < 1e-15);
    }

    #[test]
    fn scenario_toml_reads_defaults_and_rejects_unknown_fields() {
        let s = Scenario::from_toml_str("name = \"x\"\nmodel = \"paper-7dof\"\nnoise = \"B\"\n")
            .unwrap();
        assert_eq!(s.noise, NoiseLevel::B);
        assert_eq!(s.duration, 100.0);
        assert_eq!(s.noise_channels, None);
        let s = Scenario::from_toml_str(
            "name = \"x\"\nmodel = \"m\"\nnoise_channels = [\"base.angular_velocity\", \"wrist.torque\"]\n",
        )
        .unwrap();
        assert_eq!(
            s.noise_channels,
            Some(vec![
                NoiseChannel::BaseAngularVelocity,
                NoiseChannel::WristTorque
            ])
        );
        let e = Scenario::from_toml_str(
            "name = \"x\"\nmodel = \"m\"\nnoise_channels = [\"base.rate\"]\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("base.rate"), "{e}");
        let e =
            Scenario::from_toml_str("name = \"x\"\nmodel = \"m\"\nnoize = \"B\"\n").unwrap_err();
        assert!(e.to_string().contains("noize"), "{e}");
        let mut s = Scenario::preset(ScenarioPreset::Paper3Dof);
        s.sensors.wrist.rate = Some(-1.0);
        assert_eq!(
            s.validate(3).unwrap_err(),
            ScenarioError::value("sensors.wrist.rate", "must be positive and finite, got -1")
        );
    }
}
