//! Robot model: the spacecraft base, a serial chain of revolute links and the grasped
//! object, with their inertial parameters in SI units (docs/design.md section 2).
//!
//! Frames: every body's constants (`a`, `b`, inertia) are given in that body's own frame,
//! whose origin is its joint `p_i`. Joint `i`'s frame is body `i-1`'s frame turned by the
//! fixed origin rotation `^{i-1}R_o,i` (URDF `<origin rpy>`, identity for the paper's
//! presets); the joint axis `k_i` is given in that joint frame, and body `i`'s frame is the
//! joint frame turned by `Rot(k_i, theta_i)`. Inertia tensors are about the body's centre
//! of mass.

mod file;
mod frames;
mod presets;
mod urdf;

pub use file::{
    BodyTable, FrameTable, InertiaTable, LinkTable, MODEL_FORMAT_VERSION, ModelFile, ObjectTable,
    from_toml_str, load_model, parse_model_file, to_toml_string,
};
pub use frames::{FrameBody, NamedFrame, Placement};
pub use presets::{ScenarioPreset, preset};
pub use urdf::{
    LoadOptions, LoadedModel, from_urdf_str, from_urdf_str_with, load_model_with, to_urdf_string,
};

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use thiserror::Error;

/// Inertia tensor entries in the paper's order (Eq 17): `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`, kg m^2.
pub type InertiaVector = nalgebra::Vector6<f64>;

/// A rigid body of the chain (the spacecraft or a link).
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name used in messages and model files.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Inertia tensor about the centre of mass, body frame, kg m^2.
    pub inertia: Matrix3<f64>,
    /// `^i a_i`: from joint `i` (for the base: its reference point `p_0`) to the centre of
    /// mass, body frame, m.
    pub a: Vector3<f64>,
    /// `^i b_i`: from the centre of mass to joint `i+1` (for the last link: the grasp point
    /// `p_U`), body frame, m.
    pub b: Vector3<f64>,
}

/// A revolute joint and the link it drives.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// Joint name, as it appears in `sensor_msgs/JointState`.
    pub joint_name: String,
    /// `^{i-1}R_o,i`: the joint's fixed origin rotation, joint frame -> frame of body
    /// `i-1` (URDF `<origin rpy>`), applied before the joint's own rotation. Identity for
    /// the paper's presets (and then skipped in every product, so they compute as before).
    pub origin_rotation: Rotation3<f64>,
    /// Unit joint axis `k_i`, in the joint frame (the previous body's frame turned by
    /// `origin_rotation`).
    pub axis: Unit<Vector3<f64>>,
    /// The link body driven by this joint.
    pub body: Body,
}

impl Link {
    /// A joint without an origin rotation (the paper's form): `k_i` in body `i-1`'s frame.
    pub fn new(joint_name: &str, axis: Unit<Vector3<f64>>, body: Body) -> Self {
        Self {
            joint_name: joint_name.to_string(),
            origin_rotation: Rotation3::identity(),
            axis,
            body,
        }
    }

    /// The origin rotation's matrix, or `None` when it is exactly the identity (so that
    /// products with it can be skipped and the presets compute bit for bit as before).
    pub fn origin_matrix(&self) -> Option<&Matrix3<f64>> {
        let m = self.origin_rotation.matrix();
        if *m == Matrix3::identity() {
            None
        } else {
            Some(m)
        }
    }
}

/// The grasped object.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// Name used in messages and model files.
    pub name: String,
    /// Mass `m_U`, kg.
    pub mass: f64,
    /// `^U a_U`: from the grasp point to the object's centre of mass, object frame, m.
    pub a: Vector3<f64>,
    /// Inertia tensor about the object's centre of mass, object frame, kg m^2.
    pub inertia: Matrix3<f64>,
    /// `R_nU`: rotation from the object frame to the last link's frame.
    pub grasp_rotation: Rotation3<f64>,
}

/// A free-floating space robot holding an object.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Model name (a preset name or the file's own).
    pub name: String,
    /// Body 0, the spacecraft. Its `a` is from the pose origin `p_0` to its centre of mass,
    /// its `b` from the centre of mass to joint 1.
    pub base: Body,
    /// Links 1..n in chain order.
    pub links: Vec<Link>,
    /// The grasped object, fixed to link n at the grasp point.
    pub object: Object,
    /// Named frames fixed to a body (URDF links merged into a body, sensor mounts), each
    /// with its placement in that body's frame. Empty for the paper's presets.
    pub frames: Vec<NamedFrame>,
}

/// A model that breaks a physical or structural rule; the message names body and field.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{body}: {field}: {reason}")]
pub struct ModelError {
    /// Body, link or object the problem is in.
    pub body: String,
    /// Field the problem is in.
    pub field: String,
    /// What is wrong, as a sentence fragment.
    pub reason: String,
}

impl ModelError {
    /// Builds an error for `body`.`field`.
    pub fn new(body: &str, field: &str, reason: impl Into<String>) -> Self {
        Self {
            body: body.to_string(),
            field: field.to_string(),
            reason: reason.into(),
        }
    }
}

/// A change of the spacecraft's model: the simulator's model errors and the sensitivity's
/// moves (docs/design.md sections 5 and 14).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpacecraftMove {
    /// Relative change of the mass `m_0` (0.05 = 5% more).
    pub mass: f64,
    /// Shift of the centroid `^0a_0`, spacecraft frame, m.
    pub centroid: Vector3<f64>,
    /// Relative change of the inertia tensor `^0I_0`, scaled as a whole.
    pub inertia: f64,
}

impl SpacecraftMove {
    /// This move `by` times over.
    pub fn scaled(&self, by: f64) -> Self {
        Self {
            mass: self.mass * by,
            centroid: self.centroid * by,
            inertia: self.inertia * by,
        }
    }

    /// Whether it moves nothing.
    pub fn is_zero(&self) -> bool {
        self.mass == 0.0 && self.centroid == Vector3::zeros() && self.inertia == 0.0
    }

    /// `model` with its spacecraft moved; joint 1's mount point `^0a_0 + ^0b_0` is held.
    pub fn apply(&self, model: &RobotModel) -> RobotModel {
        let mut m = model.clone();
        let mount = model.base.a + model.base.b;
        m.base.mass *= 1.0 + self.mass;
        m.base.inertia *= 1.0 + self.inertia;
        m.base.a += self.centroid;
        m.base.b = mount - m.base.a;
        m
    }
}

impl RobotModel {
    /// Number of joints n.
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// Body `i` of the chain: 0 the spacecraft, 1..=n the links.
    pub fn body(&self, i: usize) -> &Body {
        if i == 0 {
            &self.base
        } else {
            &self.links[i - 1].body
        }
    }

    /// The named frame `name`, if the model has one.
    pub fn frame(&self, name: &str) -> Option<&NamedFrame> {
        self.frames.iter().find(|f| f.name == name)
    }

    /// Joint names in chain order.
    pub fn joint_names(&self) -> Vec<String> {
        self.links.iter().map(|l| l.joint_name.clone()).collect()
    }

    /// Total mass of spacecraft, links and object, kg.
    pub fn total_mass(&self) -> f64 {
        self.base.mass + self.links.iter().map(|l| l.body.mass).sum::<f64>() + self.object.mass
    }

    /// Checks every rule a physical model must meet: positive finite masses, symmetric
    /// positive definite inertias that satisfy the triangle inequality, finite offsets,
    /// at least one link, distinct joint names.
    pub fn validate(&self) -> Result<(), ModelError> {
        check_body(&self.base)?;
        if self.links.is_empty() {
            return Err(ModelError::new(
                &self.name,
                "links",
                "the model has no links",
            ));
        }
        for (i, link) in self.links.iter().enumerate() {
            check_body(&link.body)?;
            if !link.axis.iter().all(|x| x.is_finite()) {
                return Err(ModelError::new(&link.body.name, "axis", "is not finite"));
            }
            if !link.origin_rotation.matrix().iter().all(|x| x.is_finite()) {
                return Err(ModelError::new(
                    &link.body.name,
                    "origin_rpy",
                    "is not finite",
                ));
            }
            if self.links[..i]
                .iter()
                .any(|l| l.joint_name == link.joint_name)
            {
                return Err(ModelError::new(
                    &link.body.name,
                    "joint",
                    format!("joint name '{}' is used twice", link.joint_name),
                ));
            }
        }
        let o = &self.object;
        check_mass(&o.name, o.mass)?;
        check_vector(&o.name, "a", &o.a)?;
        check_inertia(&o.name, &o.inertia)?;
        for (i, f) in self.frames.iter().enumerate() {
            f.check(self.dof())?;
            if self.frames[..i].iter().any(|g| g.name == f.name) {
                return Err(ModelError::new(
                    &f.name,
                    "frame",
                    format!("frame name '{}' is used twice", f.name),
                ));
            }
        }
        Ok(())
    }
}

/// Makes a unit joint axis, or says why it cannot (zero or non-finite).
pub fn joint_axis(body: &str, v: Vector3<f64>) -> Result<Unit<Vector3<f64>>, ModelError> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(body, "axis", "is not finite"));
    }
    Unit::try_new(v, 1e-12).ok_or_else(|| ModelError::new(body, "axis", "is the zero vector"))
}

fn check_body(b: &Body) -> Result<(), ModelError> {
    check_mass(&b.name, b.mass)?;
    check_vector(&b.name, "a", &b.a)?;
    check_vector(&b.name, "b", &b.b)?;
    check_inertia(&b.name, &b.inertia)
}

fn check_mass(body: &str, m: f64) -> Result<(), ModelError> {
    if !m.is_finite() || m <= 0.0 {
        return Err(ModelError::new(
            body,
            "mass",
            format!("must be positive and finite, got {m}"),
        ));
    }
    Ok(())
}

fn check_vector(body: &str, field: &str, v: &Vector3<f64>) -> Result<(), ModelError> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(body, field, "has a non-finite entry"));
    }
    Ok(())
}

/// How far a symmetric inertia tensor `i` (kg m^2) lies outside the physical set, from its
/// principal moments `e`: `(-min e, max_k (e_k - sum of the other two))`, the first
/// positive when it is not positive definite, the second when it breaks the triangle
/// inequality; with the principal moments.
pub fn principal_margins(i: &Matrix3<f64>) -> (f64, f64, Vector3<f64>) {
    let e = i.symmetric_eigenvalues();
    let sum = e.sum();
    let triangle = e
        .iter()
        .map(|x| 2.0 * x - sum)
        .fold(f64::NEG_INFINITY, f64::max);
    (-e.min(), triangle, e)
}

/// Checks that `i` is a physical inertia tensor: finite, symmetric, positive definite, and
/// its principal moments satisfy the triangle inequality (each at most the sum of the others).
pub fn check_inertia(body: &str, i: &Matrix3<f64>) -> Result<(), ModelError> {
    if !i.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(body, "inertia", "has a non-finite entry"));
    }
    let scale = i.abs().max().max(f64::MIN_POSITIVE);
    if (i - i.transpose()).abs().max() > 1e-9 * scale {
        return Err(ModelError::new(body, "inertia", "is not symmetric"));
    }
    let (not_definite, triangle, eig) = principal_margins(i);
    if not_definite >= 0.0 {
        return Err(ModelError::new(
            body,
            "inertia",
            format!(
                "is not positive definite (principal moments {:.6e}, {:.6e}, {:.6e})",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    if triangle > 1e-9 * scale {
        return Err(ModelError::new(
            body,
            "inertia",
            format!(
                "breaks the triangle inequality (principal moments {:.6e}, {:.6e}, {:.6e})",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    Ok(())
}

/// The inertia tensor of the paper's vector form `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (Eq 17).
pub fn inertia_from_vector(v: &InertiaVector) -> Matrix3<f64> {
    Matrix3::new(v[0], v[1], v[2], v[1], v[3], v[4], v[2], v[4], v[5])
}

/// The paper's vector form `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` of a symmetric tensor (Eq 17).
pub fn inertia_to_vector(i: &Matrix3<f64>) -> InertiaVector {
    InertiaVector::new(
        i[(0, 0)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 1)],
        i[(1, 2)],
        i[(2, 2)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_presets_validate() {
        for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
            preset(p).validate().unwrap();
        }
    }

    #[test]
    fn non_physical_inertia_is_named() {
        let mut m = preset(ScenarioPreset::Paper3Dof);
        m.links[1].body.inertia = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0));
        let e = m.validate().unwrap_err();
        assert_eq!(e.body, m.links[1].body.name);
        assert!(e.reason.contains("triangle"), "{e}");
        m.links[1].body.inertia = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        assert!(
            m.validate()
                .unwrap_err()
                .reason
                .contains("positive definite")
        );
    }

    #[test]
    fn bad_mass_and_axis_are_named() {
        let mut m = preset(ScenarioPreset::Paper3Dof);
        m.object.mass = 0.0;
        let e = m.validate().unwrap_err();
        assert_eq!((e.body.as_str(), e.field.as_str()), ("object", "mass"));
        assert!(
            joint_axis("link2", Vector3::zeros())
                .unwrap_err()
                .reason
                .contains("zero")
        );
    }

    #[test]
    fn inertia_vector_round_trips() {
        let v = InertiaVector::new(1.0, 0.1, 0.2, 2.0, 0.3, 3.0);
        assert_eq!(inertia_to_vector(&inertia_from_vector(&v)), v);
    }
}
