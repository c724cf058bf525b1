//! Scenarios: what to simulate (model, trajectory, duration), how the sensors sample and
//! how noisy they are, and the analysis model's errors. Read from TOML
//! (`schemas/scenario.schema.json`) or built from a preset name.
//! See docs/design.md sections 5 and 16.

use super::noise::{NoiseChannel, NoiseLevel};
use super::trajectory::CosineAcceleration;
use crate::model::{
    LoadOptions, LoadedModel, ModelError, RobotModel, ScenarioPreset, SpacecraftMove, preset,
};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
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

/// Errors of the analysis model attached to the recording (the paper's 5%; docs/design.md
/// sections 5 and 14). Fixed by default: the same errors on every seed. `drawn` makes them
/// a spacecraft model known to the stated uncertainty: each seed draws its own errors, with
/// the fields as one standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelErrors {
    /// Relative error of the spacecraft mass (0.05 = 5% high); drawn: its standard
    /// deviation.
    pub base_mass: f64,
    /// Shift of `^0a_0` as a fraction of `|^0a_0 + ^0b_0|`, along (1,1,1)/sqrt(3); joint 1's
    /// mount point stays exact. Drawn: the shift's root-mean-square length, each axis
    /// `N(0, (base_centroid |^0a_0 + ^0b_0|)^2 / 3)` in the spacecraft frame, m.
    pub base_centroid: f64,
    /// Relative error of the spacecraft's inertia tensor, all of it scaled (0.05 = 5%
    /// high); drawn: its standard deviation. Default 0 (and then not written, so that a
    /// scenario without it serialises as before).
    #[serde(skip_serializing_if = "is_zero")]
    pub base_inertia: f64,
    /// Draw the errors per seed (`seed`'s own random stream) instead of applying them as
    /// given. Written only when set.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub drawn: bool,
}

impl Default for ModelErrors {
    fn default() -> Self {
        Self {
            base_mass: 0.05,
            base_centroid: 0.05,
            base_inertia: 0.0,
            drawn: false,
        }
    }
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// The random stream of the drawn model errors (the noise channels use 1 to 7).
const MODEL_ERROR_STREAM: u64 = 100;

impl ModelErrors {
    /// The errors applied to `truth` on `seed`: as given, or drawn from `seed`'s own stream.
    pub fn applied(&self, truth: &RobotModel, seed: u64) -> SpacecraftMove {
        let mount = (truth.base.a + truth.base.b).norm();
        if !self.drawn {
            return SpacecraftMove {
                mass: self.base_mass,
                centroid: Vector3::new(1.0, 1.0, 1.0).normalize() * (self.base_centroid * mount),
                inertia: self.base_inertia,
            };
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(MODEL_ERROR_STREAM);
        let mut draw = || -> f64 { StandardNormal.sample(&mut rng) };
        let axis = self.base_centroid * mount / 3f64.sqrt();
        SpacecraftMove {
            mass: self.base_mass * draw(),
            centroid: Vector3::new(draw(), draw(), draw()) * axis,
            inertia: self.base_inertia * draw(),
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

    /// The model a recording of this scenario attaches for analysis: `truth` with the
    /// spacecraft-model errors of [`Scenario::errors_applied`] (drawn on this seed when
    /// they are `drawn`), else `truth` itself.
    pub fn analysis_model(&self, truth: &RobotModel) -> RobotModel {
        match self.errors_applied() {
            Some(e) => e.applied(truth, self.seed).apply(truth),
            None => truth.clone(),
        }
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

/// The analysis model: the true model with the spacecraft's mass and centroid errors as
/// given, on any seed (docs/design.md section 5). Joint 1's mount point `^0a_0 + ^0b_0` is
/// kept exact. [`Scenario::analysis_model`] also draws them.
pub fn analysis_model(truth: &RobotModel, errors: &ModelErrors) -> RobotModel {
    errors.applied(truth, 0).apply(truth)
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

    /// Drawn errors: the same on one seed, others on another, of the stated size over
    /// many seeds; the mount point exact and the model physical on each.
    #[test]
    fn drawn_model_errors_are_per_seed_and_of_the_stated_size() {
        let truth = preset(ScenarioPreset::Paper7Dof);
        let mut s = Scenario::preset(ScenarioPreset::Paper7Dof);
        s.model_errors = Some(ModelErrors {
            base_inertia: 0.05,
            drawn: true,
            ..ModelErrors::default()
        });
        let mount = (truth.base.a + truth.base.b).norm();
        let (mut mass, mut centroid, mut inertia) = (0.0, 0.0, 0.0);
        let n = 2000;
        for seed in 0..n {
            s.seed = seed;
            let m = s.analysis_model(&truth);
            assert_eq!(m, s.analysis_model(&truth), "seed {seed}");
            assert!(((m.base.a + m.base.b) - (truth.base.a + truth.base.b)).norm() < 1e-14);
            assert!(m.base.mass > 0.0, "seed {seed}: mass {}", m.base.mass);
            crate::model::check_inertia("spacecraft", &m.base.inertia)
                .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
            mass += (m.base.mass / truth.base.mass - 1.0).powi(2);
            centroid += (m.base.a - truth.base.a).norm_squared() / (mount * mount);
            inertia += (m.base.inertia[(1, 1)] / truth.base.inertia[(1, 1)] - 1.0).powi(2);
        }
        s.seed = 1;
        let one = s.analysis_model(&truth);
        s.seed = 2;
        assert_ne!(one.base.mass, s.analysis_model(&truth).base.mass);
        // Root mean squares within 5 % of the stated 0.05 (2000 draws: about 1.6 % each).
        for (what, ms) in [("mass", mass), ("centroid", centroid), ("inertia", inertia)] {
            let rms = (ms / n as f64).sqrt();
            assert!((rms / 0.05 - 1.0).abs() < 0.05, "{what}: rms {rms}");
        }
        // Not drawn: the fixed errors whatever the seed.
        s.model_errors = Some(ModelErrors::default());
        assert_eq!(
            s.analysis_model(&truth),
            analysis_model(&truth, &ModelErrors::default())
        );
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
