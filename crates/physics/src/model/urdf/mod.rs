//! URDF model files, as vendors write them (docs/design.md section 2; SI units, URDF
//! conventions).
//!
//! Reading:
//!
//! * the root link is the spacecraft; its frame origin is `p_0`;
//! * the chain is the path of joints from the root to the **object link**: the link named
//!   by [`LoadOptions::object_link`] (`--object-link`, `object_link` in a scenario), else the
//!   one link that hangs by a fixed joint, has a positive mass and carries no other massive
//!   link below it (none, or several, is an error that lists them);
//! * every `revolute` or `continuous` joint on the path is a joint of the model: its origin
//!   `xyz` is the joint point and its `rpy` the origin rotation `^{i-1}R_o,i`, both in the
//!   frame of the body before it; its `<axis>` is `k_i` in the joint frame. `prismatic`,
//!   `floating`, `planar` or `mimic` joints on the path are errors naming the joint;
//! * `fixed` joints fold their child into the parent body (mass added, centre of mass the
//!   mass-weighted mean, inertia moved by the parallel-axis theorem after rotating it into
//!   the body frame), and the child's frame is kept as a [`NamedFrame`]; so do bodies off
//!   the path (gripper fingers, sensor brackets), held rigid at joint position 0 or at
//!   [`LoadOptions::held_positions`] (each one named in a warning);
//! * the object link (with everything fixed below it) is the object: its frame origin is
//!   the grasp point, its rotation in link n's frame the grasp rotation `R_nU`, and its
//!   `<inertial><origin xyz>` gives `^U a_U`;
//! * `<inertial><origin xyz>` of a body is `^i a_i`; an inertial `rpy` rotates the given
//!   tensor into the link frame (`I = R I' R^T`). Mesh, visual and collision elements are
//!   ignored (their files need not exist).
//!
//! Joint names come from the URDF joint names, body names from the link names. A body of a
//! single link keeps the file's numbers exactly, so the writer's files read back bit for bit.

mod bodies;
mod tree;
mod write;

pub use write::to_urdf_string;

use super::{ModelError, RobotModel};
use nalgebra::{Matrix3, Vector3};
use std::path::Path;

/// How to read a robot description.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// The object link's name; `None` uses the default rule (module docs). For a TOML
    /// model it must name the model's object if given.
    pub object_link: Option<String>,
    /// Positions (rad for revolute, m for prismatic) at which joints off the chain are held
    /// rigid, by joint name (e.g. a recording's first `JointState`); a joint not named here
    /// is held at 0, or, if it mimics a named one, at that joint's mimic position. Chain
    /// joints named here are ignored.
    pub held_positions: std::collections::BTreeMap<String, f64>,
}

/// A model read from a file, with what the reader decided on the user's behalf.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedModel {
    /// The model.
    pub model: RobotModel,
    /// One line per thing the reader did that the user should know (off-path bodies held
    /// rigid and merged, each named).
    pub warnings: Vec<String>,
}

fn parse(text: &str) -> Result<urdf_rs::Robot, ModelError> {
    if text.trim().is_empty() {
        return Err(ModelError::new("urdf", "urdf", "the document is empty"));
    }
    let result = std::panic::catch_unwind(|| urdf_rs::read_from_string(text));
    match result {
        Ok(Ok(robot)) => Ok(robot),
        Ok(Err(e)) => Err(ModelError::new(
            "urdf",
            "urdf",
            format!("cannot parse URDF: {e}"),
        )),
        Err(_) => Err(ModelError::new(
            "urdf",
            "urdf",
            "cannot parse URDF: the XML parser failed",
        )),
    }
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Mass (kg), centre of mass (m) and inertia about it (kg m^2), in one frame.
type Inertial = (f64, Vector3<f64>, Matrix3<f64>);

/// The [`Inertial`] of a link's `<inertial>`, link frame; `None` when it has none (or an
/// all-zero one).
fn inertial(link: &urdf_rs::Link) -> Result<Option<Inertial>, ModelError> {
    let ine = &link.inertial;
    let i = &ine.inertia;
    let entries = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    if ine.mass.value == 0.0 && entries.iter().all(|&x| x == 0.0) {
        return Ok(None);
    }
    let c = v3(&ine.origin.xyz.0);
    if !(c.iter().all(|x| x.is_finite())
        && entries.iter().all(|x| x.is_finite())
        && ine.mass.value.is_finite())
    {
        return Err(ModelError::new(
            &link.name,
            "inertial",
            "has a non-finite entry",
        ));
    }
    let rpy = &ine.origin.rpy.0;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let tensor = if rpy.iter().all(|&x| x == 0.0) {
        tensor
    } else {
        let r = super::file::rpy_rotation(&link.name, "inertial.origin.rpy", rpy)?;
        let rotated = r.matrix() * tensor * r.matrix().transpose();
        (rotated + rotated.transpose()) * 0.5
    };
    Ok(Some((ine.mass.value, c, tensor)))
}

/// Parses a URDF robot with the default options (see the module docs); warnings are
/// dropped. Errors name the link or joint at fault, then everything
/// [`RobotModel::validate`] checks.
pub fn from_urdf_str(text: &str) -> Result<RobotModel, ModelError> {
    from_urdf_str_with(text, &LoadOptions::default()).map(|l| l.model)
}

/// Parses a URDF robot (see the module docs): the chain from the root link to the object
/// link, fixed and off-path links merged, with the warnings of what was merged.
pub fn from_urdf_str_with(text: &str, options: &LoadOptions) -> Result<LoadedModel, ModelError> {
    let robot = parse(text)?;
    let model_name = if robot.name.is_empty() {
        "robot".to_string()
    } else {
        robot.name.clone()
    };
    let t = tree::Tree::new(&robot)?;
    let root = t.root(&model_name)?;
    let object = t.object_link(root, options.object_link.as_deref())?;
    let path = t.path(root, object)?;
    let (model, warnings) = bodies::assemble(
        &t,
        model_name,
        (root, object),
        &path,
        &options.held_positions,
    )?;
    model.validate()?;
    super::file::check_distinct_names(&model)?;
    Ok(LoadedModel { model, warnings })
}

/// Loads a model file with `options`: URDF if the extension is `.urdf` (any case), TOML
/// otherwise. An unreadable file is an error whose body is the path; a syntax error's body
/// is prefixed with the path; validation errors name the body and field as usual.
pub fn load_model_with(path: &Path, options: &LoadOptions) -> Result<LoadedModel, ModelError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ModelError::new(&shown, "file", format!("cannot read: {e}")))?;
    let is_urdf = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    if is_urdf {
        return from_urdf_str_with(&text, options).map_err(|mut e| {
            if e.field == "urdf" {
                e.body = shown.clone();
            }
            e
        });
    }
    let file = super::file::parse_model_file(&text).map_err(|mut e| {
        e.body = format!("{shown} {}", e.body);
        e
    })?;
    let model = file.to_model()?;
    if let Some(name) = &options.object_link
        && *name != model.object.name
    {
        return Err(ModelError::new(
            &shown,
            "object_link",
            format!(
                "'{name}' is not this TOML model's object (it is '{}')",
                model.object.name
            ),
        ));
    }
    Ok(LoadedModel {
        model,
        warnings: Vec::new(),
    })
}

#[cfg(test)]
mod tests;
