//! URDF model files.
use super::{ModelError, RobotModel};

/// Parses a URDF robot: root link = spacecraft, a chain of revolute joints, the object a
/// fixed child of the last link.
pub fn from_urdf_str(_text: &str) -> Result<RobotModel, ModelError> {
    todo!()
}
