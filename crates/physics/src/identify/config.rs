//! Identification settings: the `paper` preset (faithful to the paper) and the `grapple`
//! preset (the default, robust). Read from TOML (`schemas/identify.schema.json`).

use super::condition::HampelConfig;
use super::integrate::Rule;
use super::lane::{Form, RowWeights};
use super::output::{MOMENTUM_PHYSICAL_UNSTATED, Method, OmittedLane};
use super::regressor::{ContactFrame, Window};
use super::sensitivity::SpacecraftUncertainty;
use super::simex::BiasCompensation;
use super::smooth::{Extent, SmoothConfig};
use super::windows::{Stride, WindowConfig};
use crate::estimate::{EstimatorKind, StepSettings, Tuning};
use crate::key_error::KeyError;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A named configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// The paper: two-step, trapezoid, no conditioning, RLS and RLS-APSA with Table 5.
    Paper,
    /// grapple's default: Hampel spike rejection, Savitzky-Golay smoothing of the base
    /// channels, the object-frame contact form, Simpson, 0.2 s windows sliding by 2 samples, the
    /// one-step form; LS, RLS and physically consistent LS (the momentum method's only with
    /// a stated spacecraft-model uncertainty, [`IdentifyConfig::omitted_lanes`]).
    Grapple,
}

impl Preset {
    /// Both presets.
    pub const ALL: [Self; 2] = [Self::Grapple, Self::Paper];

    /// `paper` or `grapple`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Grapple => "grapple",
        }
    }

    /// Parses `paper` or `grapple`.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == s)
    }

    /// The preset's estimators, before [`IdentifyConfig::lanes`] applies the default-lane
    /// rule to them.
    pub fn estimators(self) -> Vec<EstimatorKind> {
        match self {
            Self::Paper => vec![EstimatorKind::Rls, EstimatorKind::RlsApsa],
            Self::Grapple => vec![
                EstimatorKind::Ls,
                EstimatorKind::Rls,
                EstimatorKind::PhysicalLs,
            ],
        }
    }
}

/// The TOML form of the configuration: every field optional, filled from the preset.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    /// `paper` or `grapple` (default `grapple`).
    pub preset: Option<String>,
    /// Window length, s.
    pub dt: Option<f64>,
    /// Samples between window starts (sliding windows); 0 = disjoint windows; absent =
    /// the preset's. Prefer `stride_s`, which does not depend on the sample rate.
    pub stride: Option<usize>,
    /// Time between window starts, s (sliding windows, rounded to whole samples); 0 =
    /// disjoint windows. Not together with `stride`.
    pub stride_s: Option<f64>,
    /// `trapezoid` or `simpson`.
    pub rule: Option<Rule>,
    /// `two-step` or `one-step`.
    pub form: Option<Form>,
    /// `world` or `object`: the frame of the contact method's equations.
    pub contact_frame: Option<ContactFrame>,
    /// Methods to run.
    pub methods: Option<Vec<Method>>,
    /// Estimators to run (`ls`, `rls`, `apsa`, `rls-apsa`, `tls`, `rtls`, `ls-physical`) on
    /// every method, as listed; absent: the preset's, with the momentum method's
    /// `ls-physical` only when `[spacecraft_uncertainty]` is stated
    /// ([`IdentifyConfig::omitted_lanes`]).
    pub estimators: Option<Vec<EstimatorKind>>,
    /// Hampel filter: `false` to disable, or a table.
    pub hampel: Option<HampelFile>,
    /// Summary span: mean over the last this many seconds.
    pub summary_span: Option<f64>,
    /// Savitzky-Golay half-width (samples) for the base channels; 0 disables. Prefer
    /// `smooth_s`, which does not depend on the sample rate.
    pub smooth_half_width: Option<usize>,
    /// Savitzky-Golay half-width (samples) for the base attitude; absent = the larger of
    /// `smooth_half_width` and 50; 0 leaves the attitude unsmoothed.
    pub smooth_attitude_half_width: Option<usize>,
    /// Savitzky-Golay half-width for the base rates, s; 0 disables all smoothing. Not
    /// together with `smooth_half_width`.
    pub smooth_s: Option<f64>,
    /// Savitzky-Golay half-width for the base attitude, s; 0 leaves it unsmoothed. Not
    /// together with `smooth_attitude_half_width`.
    pub smooth_attitude_s: Option<f64>,
    /// Condition number above which a stretch is reported as ill-conditioned.
    pub condition_threshold: Option<f64>,
    /// Windows used to fix the one-step row weights before estimation starts.
    pub weight_windows: Option<usize>,
    /// Batch length of the batch-means 95% intervals (one-step LS lanes), s; 0 = none.
    pub batch_s: Option<f64>,
    /// The spacecraft model's stated uncertainty, propagated into the intervals
    /// (docs/design.md section 14); absent: the intervals are random error only.
    pub spacecraft_uncertainty: Option<SpacecraftUncertainty>,
    /// Bias compensation of the base-rate noise (docs/design.md section 14): `false` to
    /// disable, `true` for the defaults, or a table ([`BiasCompensation`]).
    pub bias_compensation: Option<toml::Value>,
    /// Estimator settings over Table 5: `[tuning.<estimator>]` for both steps,
    /// `[tuning.step1.<estimator>]` / `[tuning.step2.<estimator>]` for one.
    pub tuning: Option<toml::Table>,
}

/// A document that does not parse, or names an unknown key: the key where the parser
/// can tell (`toml`'s message names it), else `config`.
fn toml_error(e: toml::de::Error) -> KeyError {
    KeyError::new("config", e.to_string().trim_end())
}

/// Applies the smoothing keys of `f` (samples or seconds, not both) to `c`.
fn apply_smoothing(c: &mut IdentifyConfig, f: &ConfigFile) -> Result<(), KeyError> {
    let rates = match (f.smooth_half_width, f.smooth_s) {
        (Some(_), Some(_)) => {
            return Err(KeyError::new(
                "smooth_half_width, smooth_s",
                "give one of them, not both",
            ));
        }
        (Some(n), None) => Some(Extent::Samples(n)),
        (None, Some(x)) => Some(Extent::Seconds(x)),
        (None, None) => None,
    };
    let attitude = match (f.smooth_attitude_half_width, f.smooth_attitude_s) {
        (Some(_), Some(_)) => {
            return Err(KeyError::new(
                "smooth_attitude_half_width, smooth_attitude_s",
                "give one of them, not both",
            ));
        }
        (Some(n), None) => Some(Extent::Samples(n)),
        (None, Some(x)) => Some(Extent::Seconds(x)),
        (None, None) => None,
    };
    match rates {
        Some(e) if e.is_zero() => c.smooth = None,
        Some(e) => {
            // The attitude keeps at least the default width (50 samples, 0.25 s).
            c.smooth = Some(SmoothConfig {
                half_width: e,
                attitude_half_width: match e {
                    Extent::Samples(n) => Extent::Samples(n.max(50)),
                    Extent::Seconds(x) => Extent::Seconds(x.max(0.25)),
                },
                ..SmoothConfig::default()
            })
        }
        None => {}
    }
    if let (Some(e), Some(sm)) = (attitude, c.smooth.as_mut()) {
        sm.attitude_half_width = e;
    }
    Ok(())
}

/// Hampel settings in the TOML form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum HampelFile {
    /// `hampel = false` disables it, `true` uses defaults.
    Enabled(bool),
    /// `[hampel] half_width = 15, threshold = 8.0`.
    Settings {
        /// Samples each side.
        half_width: usize,
        /// Threshold in scaled MADs.
        threshold: f64,
    },
}

/// Reads `bias_compensation`: `false` (off), `true` (the defaults) or a table; the error
/// names the key and the field.
fn bias_compensation(v: &toml::Value) -> Result<Option<BiasCompensation>, KeyError> {
    match v {
        toml::Value::Boolean(on) => Ok(on.then(BiasCompensation::default)),
        v => v
            .clone()
            .try_into()
            .map(Some)
            .map_err(|e: toml::de::Error| {
                KeyError::new("bias_compensation", e.to_string().trim_end())
            }),
    }
}

/// Complete identification settings.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyConfig {
    /// Windows and integration rule.
    pub window: WindowConfig,
    /// Spike rejection, `None` for off.
    pub hampel: Option<HampelConfig>,
    /// Base-channel smoothing, `None` for off.
    pub smooth: Option<SmoothConfig>,
    /// Two-step or one-step.
    pub form: Form,
    /// Methods run side by side.
    pub methods: Vec<Method>,
    /// Estimators run on every method, less the lanes [`Self::omitted_lanes`] leaves out
    /// of a preset's list ([`Self::lanes`]).
    pub estimators: Vec<EstimatorKind>,
    /// Whether `estimators` was stated (config key `estimators`, [`Self::set_estimators`])
    /// rather than taken from the preset: a stated list runs on every method as it is.
    pub estimators_stated: bool,
    /// Windows used to fix the one-step row weights before estimation starts.
    pub weight_windows: usize,
    /// Summary span, s.
    pub summary_span: f64,
    /// Ill-conditioning threshold on the Jacobi-scaled information matrix.
    pub condition_threshold: f64,
    /// Estimator settings per step (Table 5 in both presets).
    pub tuning: Tuning,
    /// Batch length for the batch-means 95% intervals of one-step LS lanes, s; 0 = none.
    pub batch_s: f64,
    /// The spacecraft model's stated uncertainty (one standard deviation of each error),
    /// propagated into every interval by re-solving (docs/design.md section 14); `None` in
    /// both presets: the intervals are then random error only.
    pub spacecraft_uncertainty: Option<SpacecraftUncertainty>,
    /// Bias compensation of the base-rate noise by simulation-extrapolation
    /// (docs/design.md section 14); on for the contact method in the grapple preset, `None`
    /// (off) in the paper preset.
    pub bias_compensation: Option<BiasCompensation>,
}

impl IdentifyConfig {
    /// The settings of a preset.
    pub fn preset(p: Preset) -> Self {
        match p {
            Preset::Paper => Self {
                window: WindowConfig {
                    dt: 0.1,
                    stride: Stride::Hop,
                    rule: Rule::Trapezoid,
                    contact_frame: ContactFrame::World,
                },
                hampel: None,
                smooth: None,
                form: Form::TwoStep,
                methods: vec![Method::Contact, Method::Momentum],
                estimators: p.estimators(),
                estimators_stated: false,
                weight_windows: 1,
                summary_span: 10.0,
                condition_threshold: 1e8,
                tuning: Tuning::default(),
                batch_s: 10.0,
                spacecraft_uncertainty: None,
                bias_compensation: None,
            },
            Preset::Grapple => Self {
                window: WindowConfig {
                    dt: 0.2,
                    stride: Stride::Seconds(0.01),
                    rule: Rule::Quintic,
                    contact_frame: ContactFrame::Object,
                },
                hampel: Some(HampelConfig::default()),
                smooth: Some(SmoothConfig::default()),
                form: Form::OneStep,
                methods: vec![Method::Contact, Method::Momentum],
                estimators: p.estimators(),
                estimators_stated: false,
                weight_windows: 10,
                summary_span: 10.0,
                condition_threshold: 1e8,
                tuning: Tuning::default(),
                batch_s: 10.0,
                spacecraft_uncertainty: None,
                bias_compensation: Some(BiasCompensation::default()),
            },
        }
    }

    /// The complete configuration as TOML that [`Self::from_toml_str`] reads back to the
    /// same settings (every key written, the tuning in full), for reports and for
    /// re-running an analysis exactly.
    pub fn to_toml(&self) -> String {
        let hampel = match self.hampel {
            None => HampelFile::Enabled(false),
            Some(h) => HampelFile::Settings {
                half_width: h.half_width,
                threshold: h.threshold,
            },
        };
        let tuning = toml::Value::try_from(&self.tuning)
            .ok()
            .and_then(|v| v.as_table().cloned());
        // Default estimators are written as the preset they come from (every other key is
        // written in full), so that reading the text back applies the default-lane rule
        // again; a stated list is written as stated.
        let default_of = self.default_estimators_of();
        let file = ConfigFile {
            preset: Some(default_of.unwrap_or(Preset::Grapple).name().into()),
            dt: Some(self.window.dt),
            stride: match self.window.stride {
                Stride::Samples(n) => Some(n),
                _ => None,
            },
            stride_s: match self.window.stride {
                Stride::Hop => Some(0.0),
                Stride::Seconds(s) => Some(s),
                Stride::Samples(_) => None,
            },
            rule: Some(self.window.rule),
            form: Some(self.form),
            contact_frame: Some(self.window.contact_frame),
            methods: Some(self.methods.clone()),
            estimators: match default_of {
                Some(_) => None,
                None => Some(self.estimators.clone()),
            },
            hampel: Some(hampel),
            summary_span: Some(self.summary_span),
            smooth_half_width: match self.smooth.map(|s| s.half_width) {
                Some(Extent::Samples(n)) => Some(n),
                _ => None,
            },
            smooth_attitude_half_width: match self.smooth.map(|s| s.attitude_half_width) {
                Some(Extent::Samples(n)) => Some(n),
                _ => None,
            },
            smooth_s: match self.smooth.map(|s| s.half_width) {
                None => Some(0.0),
                Some(Extent::Seconds(x)) => Some(x),
                Some(Extent::Samples(_)) => None,
            },
            smooth_attitude_s: match self.smooth.map(|s| s.attitude_half_width) {
                Some(Extent::Seconds(x)) => Some(x),
                _ => None,
            },
            condition_threshold: Some(self.condition_threshold),
            weight_windows: Some(self.weight_windows),
            batch_s: Some(self.batch_s),
            spacecraft_uncertainty: self.spacecraft_uncertainty,
            bias_compensation: Some(
                self.bias_compensation
                    .as_ref()
                    .and_then(|b| toml::Value::try_from(b).ok())
                    .unwrap_or(toml::Value::Boolean(false)),
            ),
            tuning,
        };
        toml::to_string(&file).unwrap_or_default()
    }

    /// Reads a TOML configuration on top of its preset.
    pub fn from_toml_str(text: &str) -> Result<Self, KeyError> {
        let f: ConfigFile = toml::from_str(text).map_err(toml_error)?;
        let preset = match f.preset.as_deref() {
            None => Preset::Grapple,
            Some(name) => Preset::from_name(name).ok_or_else(|| {
                KeyError::new(
                    "preset",
                    format!("unknown preset '{name}' (paper, grapple)"),
                )
            })?,
        };
        let mut c = Self::preset(preset);
        c.window.dt = f.dt.unwrap_or(c.window.dt);
        apply_smoothing(&mut c, &f)?;
        match (f.stride, f.stride_s) {
            (Some(_), Some(_)) => {
                return Err(KeyError::new(
                    "stride, stride_s",
                    "give one of them, not both",
                ));
            }
            (Some(0), None) => c.window.stride = Stride::Hop,
            (Some(n), None) => c.window.stride = Stride::Samples(n),
            (None, Some(0.0)) => c.window.stride = Stride::Hop,
            (None, Some(s)) => c.window.stride = Stride::Seconds(s),
            (None, None) => {}
        }
        c.window.rule = f.rule.unwrap_or(c.window.rule);
        c.form = f.form.unwrap_or(c.form);
        c.window.contact_frame = f.contact_frame.unwrap_or(c.window.contact_frame);
        c.methods = f.methods.unwrap_or(c.methods);
        if let Some(e) = f.estimators {
            c.set_estimators(e);
        }
        c.summary_span = f.summary_span.unwrap_or(c.summary_span);
        c.condition_threshold = f.condition_threshold.unwrap_or(c.condition_threshold);
        c.batch_s = f.batch_s.unwrap_or(c.batch_s);
        c.spacecraft_uncertainty = f.spacecraft_uncertainty.or(c.spacecraft_uncertainty);
        c.weight_windows = f.weight_windows.unwrap_or(c.weight_windows);
        if let Some(v) = &f.bias_compensation {
            c.bias_compensation = bias_compensation(v)?;
        }
        match f.hampel {
            Some(HampelFile::Enabled(false)) => c.hampel = None,
            Some(HampelFile::Enabled(true)) => c.hampel = Some(HampelConfig::default()),
            Some(HampelFile::Settings {
                half_width,
                threshold,
            }) => {
                c.hampel = Some(HampelConfig {
                    half_width,
                    threshold,
                })
            }
            None => {}
        }
        if let Some(t) = &f.tuning {
            apply_tuning(&mut c.tuning, t)?;
        }
        c.validate()?;
        Ok(c)
    }

    /// States the estimators: they run on every method as listed, whatever the
    /// spacecraft-model statement (explicit beats default, [`Self::omitted_lanes`]).
    pub fn set_estimators(&mut self, estimators: Vec<EstimatorKind>) {
        self.estimators = estimators;
        self.estimators_stated = true;
    }

    /// The preset whose list `estimators` is, when it was not stated: the default lanes
    /// (a list no preset has was set by hand, and counts as stated).
    fn default_estimators_of(&self) -> Option<Preset> {
        if self.estimators_stated {
            return None;
        }
        Preset::ALL
            .into_iter()
            .find(|p| p.estimators() == self.estimators)
    }

    /// The lanes of the default estimators that the run leaves out, and why
    /// (docs/design.md section 14, "Physically consistent LS"): with the estimators taken
    /// from a preset and no `[spacecraft_uncertainty]` stated, the momentum method's
    /// `ls-physical` lane. The momentum fit is then biased by the spacecraft model's error,
    /// and projecting a biased fit onto the physical set moves it further from the truth:
    /// on 100 `paper-3dof` seeds with drawn 5 % spacecraft-model errors the lane ended
    /// further from the truth than momentum LS by more than LS's own half-width in 13 to 49
    /// of 100 runs (by parameter), and in none of them with that 5 % stated. The contact
    /// method keeps its lane; a stated estimator list (config `estimators`,
    /// [`Self::set_estimators`]) runs on every method as it is.
    pub fn omitted_lanes(&self) -> Vec<OmittedLane> {
        let omit = self.default_estimators_of().is_some()
            && self.spacecraft_uncertainty.is_none()
            && self.methods.contains(&Method::Momentum)
            && self.estimators.contains(&EstimatorKind::PhysicalLs);
        if !omit {
            return Vec::new();
        }
        vec![OmittedLane {
            method: Method::Momentum,
            estimator: EstimatorKind::PhysicalLs,
            reason: MOMENTUM_PHYSICAL_UNSTATED,
        }]
    }

    /// The lanes (method x estimator) the run has, in configuration order: every method
    /// with every estimator, less [`Self::omitted_lanes`] (docs/design.md section 14).
    pub fn lanes(&self) -> Vec<(Method, EstimatorKind)> {
        let omitted = self.omitted_lanes();
        self.methods
            .iter()
            .flat_map(|&m| self.estimators.iter().map(move |&e| (m, e)))
            .filter(|&(m, e)| !omitted.iter().any(|o| o.method == m && o.estimator == e))
            .collect()
    }

    /// The estimators `method` runs ([`Self::lanes`]), in configuration order.
    pub fn estimators_of(&self, method: Method) -> Vec<EstimatorKind> {
        self.lanes()
            .into_iter()
            .filter(|(m, _)| *m == method)
            .map(|(_, e)| e)
            .collect()
    }

    /// Checks every value the pipeline divides by, sizes buffers with or loops over; the
    /// error names the key (`summary_span: must be positive, got -3`). Also bounds sizes so
    /// that a typo cannot exhaust memory or make a run quadratic.
    pub fn validate(&self) -> Result<(), KeyError> {
        let c = self;
        let dt = c.window.dt;
        if !(dt.is_finite() && dt > 0.0 && dt <= 60.0) {
            return Err(KeyError::new(
                "dt",
                format!("must be in (0, 60] s, got {dt}"),
            ));
        }
        match c.window.stride {
            Stride::Seconds(s) if !(s.is_finite() && s > 0.0 && s <= 60.0) => {
                return Err(KeyError::new(
                    "stride_s",
                    format!("must be in (0, 60] s, got {s}"),
                ));
            }
            Stride::Samples(n) if n > 1_000_000 => {
                return Err(KeyError::new(
                    "stride",
                    format!("at most 1000000 samples, got {n}"),
                ));
            }
            _ => {}
        }
        if !(c.summary_span.is_finite() && c.summary_span > 0.0) {
            return Err(KeyError::new(
                "summary_span",
                format!("must be positive, got {}", c.summary_span),
            ));
        }
        if !(c.condition_threshold.is_finite() && c.condition_threshold > 1.0) {
            return Err(KeyError::new(
                "condition_threshold",
                format!("must be above 1, got {}", c.condition_threshold),
            ));
        }
        if !(c.batch_s.is_finite() && c.batch_s >= 0.0) {
            return Err(KeyError::new(
                "batch_s",
                format!("must be >= 0, got {}", c.batch_s),
            ));
        }
        if let Some(b) = &c.bias_compensation {
            if b.replicates > 64 {
                return Err(KeyError::new(
                    "bias_compensation.replicates",
                    format!("at most 64, got {}", b.replicates),
                ));
            }
            if !(b.estimate_s.is_finite() && (0.0..=600.0).contains(&b.estimate_s)) {
                return Err(KeyError::new(
                    "bias_compensation.estimate_s",
                    format!("must be in [0, 600] s, got {}", b.estimate_s),
                ));
            }
        }
        if let Some(u) = &c.spacecraft_uncertainty {
            for (key, v, most) in [
                ("spacecraft_uncertainty.mass", u.mass, 0.5),
                ("spacecraft_uncertainty.centroid", u.centroid, 10.0),
                ("spacecraft_uncertainty.inertia", u.inertia, 0.5),
            ] {
                if !(v.is_finite() && (0.0..=most).contains(&v)) {
                    return Err(KeyError::new(
                        key,
                        format!("must be in [0, {most}], got {v}"),
                    ));
                }
            }
        }
        if !(1..=100_000).contains(&c.weight_windows) {
            return Err(KeyError::new(
                "weight_windows",
                format!("must be 1 to 100000, got {}", c.weight_windows),
            ));
        }
        if let Some(sm) = &c.smooth {
            for (key, e) in [
                ("smooth_half_width / smooth_s", sm.half_width),
                (
                    "smooth_attitude_half_width / smooth_attitude_s",
                    sm.attitude_half_width,
                ),
            ] {
                match e {
                    Extent::Samples(n) if n > 1000 => {
                        return Err(KeyError::new(key, format!("at most 1000 samples, got {n}")));
                    }
                    Extent::Seconds(x) if !(x.is_finite() && (0.0..=10.0).contains(&x)) => {
                        return Err(KeyError::new(key, format!("must be in [0, 10] s, got {x}")));
                    }
                    _ => {}
                }
            }
        }
        if let Some(h) = &c.hampel
            && !((1..=1000).contains(&h.half_width) && h.threshold.is_finite() && h.threshold > 0.0)
        {
            return Err(KeyError::new(
                "hampel",
                format!(
                    "half_width must be 1 to 1000 and threshold positive, got {} and {}",
                    h.half_width, h.threshold
                ),
            ));
        }
        c.tuning.validate().map_err(|e| e.prefixed("tuning"))?;
        if c.methods.is_empty() || c.estimators.is_empty() {
            return Err(KeyError::new("methods, estimators", "must not be empty"));
        }
        if c.form == Form::TwoStep && c.estimators.contains(&EstimatorKind::PhysicalLs) {
            return Err(KeyError::new(
                "estimators",
                "ls-physical needs form = \"one-step\" (the physical set is one of all ten parameters)",
            ));
        }
        Ok(())
    }
}

/// Applies a `[tuning]` table: estimator tables at its top level to both steps first, then
/// those under `step1` / `step2` to their step. Each table overlays the current settings
/// key by key (nested tables merge), so `[tuning.rls-apsa] two_way = true` changes only
/// that flag.
fn apply_tuning(tuning: &mut Tuning, table: &toml::Table) -> Result<(), KeyError> {
    for (key, value) in table.iter().filter(|(k, _)| !k.starts_with("step")) {
        for step in [&mut tuning.step1, &mut tuning.step2] {
            overlay_estimator(step, key, value, &format!("tuning.{key}"))?;
        }
    }
    for (key, value) in table.iter().filter(|(k, _)| k.starts_with("step")) {
        let step = match key.as_str() {
            "step1" => &mut tuning.step1,
            "step2" => &mut tuning.step2,
            _ => {
                return Err(KeyError::new(
                    format!("tuning.{key}"),
                    "unknown step (step1, step2)",
                ));
            }
        };
        let Some(inner) = value.as_table() else {
            return Err(KeyError::new(
                format!("tuning.{key}"),
                "must be a table of estimator settings",
            ));
        };
        for (name, v) in inner {
            overlay_estimator(step, name, v, &format!("tuning.{key}.{name}"))?;
        }
    }
    Ok(())
}

/// Overlays the settings of estimator `name` in `step` with `patch`.
fn overlay_estimator(
    step: &mut StepSettings,
    name: &str,
    patch: &toml::Value,
    path: &str,
) -> Result<(), KeyError> {
    let mut all = toml::Value::try_from(&*step).map_err(|e| KeyError::new(path, e.to_string()))?;
    let root = all.as_table_mut().expect("settings serialize to a table");
    let Some(current) = root.get_mut(name) else {
        return Err(KeyError::new(
            path,
            format!("unknown estimator '{name}' (ls, rls, apsa, rls-apsa, tls, rtls)"),
        ));
    };
    if !patch.is_table() {
        return Err(KeyError::new(path, "must be a table of settings"));
    }
    merge(current, patch);
    *step = all
        .try_into()
        .map_err(|e: toml::de::Error| KeyError::new(path, e.message()))?;
    Ok(())
}

/// Merges `patch` into `base`: tables key by key, recursively; anything else replaces. A
/// one-key base table whose key the patch does not name is an enum variant
/// (`{ auto = { factor = 1e6 } }`): the patch picks another variant and replaces it.
fn merge(base: &mut toml::Value, patch: &toml::Value) {
    match (base, patch) {
        (toml::Value::Table(b), toml::Value::Table(p))
            if b.len() == 1 && !p.keys().any(|k| b.contains_key(k)) =>
        {
            *b = p.clone();
        }
        (toml::Value::Table(b), toml::Value::Table(p)) => {
            for (k, v) in p {
                match b.get_mut(k) {
                    Some(slot) if slot.is_table() && v.is_table() => merge(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, p) => *b = p.clone(),
    }
}

/// Root-mean-square of a set of vectors' entries.
fn rms<'a>(v: impl Iterator<Item = &'a f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for x in v {
        s += x * x;
        n += 1;
    }
    if n == 0 { 0.0 } else { (s / n as f64).sqrt() }
}

/// One-step row weights per method (index = `Method as usize`): each block scaled to unit
/// RMS right-hand side over the given windows.
pub fn row_weights(windows: &[Window]) -> [RowWeights; 2] {
    let inv = |r: f64| {
        if r > 0.0 && r.is_finite() {
            1.0 / r
        } else {
            1.0
        }
    };
    let weights = |m: Method| RowWeights {
        linear: inv(rms(windows.iter().flat_map(|w| w.rows(m).b1.iter()))),
        angular: inv(rms(windows.iter().flat_map(|w| w.rows(m).c.iter()))),
    };
    [weights(Method::Momentum), weights(Method::Contact)]
}

/// The weighted one-step regressor rows (6 x 10) of a method, for identifiability tracking.
pub fn one_step_rows(w: &Window, method: Method, weights: RowWeights) -> DMatrix<f64> {
    let rows = w.rows(method);
    let (a1, g, a2) = (rows.a1, rows.g, rows.a2);
    let mut a = DMatrix::zeros(6, 10);
    for r in 0..3 {
        for k in 0..4 {
            a[(r, k)] = a1[(r, k)] * weights.linear;
        }
        for k in 0..3 {
            a[(3 + r, 1 + k)] = g[(r, k)] * weights.angular;
        }
        for k in 0..6 {
            a[(3 + r, 4 + k)] = a2[(r, k)] * weights.angular;
        }
    }
    a
}

#[cfg(test)]
#[path = "config_tests.rs"]
mod tests;
