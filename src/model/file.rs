//! TOML model files (format: `schemas/model.schema.json`).
use super::{ModelError, RobotModel};

/// The TOML document form of a [`RobotModel`].
pub struct ModelFile;

/// Parses and validates a TOML model.
pub fn from_toml_str(_text: &str) -> Result<RobotModel, ModelError> {
    todo!()
}

/// Writes a model as TOML that [`from_toml_str`] reads back exactly.
pub fn to_toml_string(_model: &RobotModel) -> String {
    todo!()
}

/// Loads a model file: TOML, or URDF by extension `.urdf`.
pub fn load_model(_path: &std::path::Path) -> Result<RobotModel, ModelError> {
    todo!()
}
