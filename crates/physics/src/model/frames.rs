//! Rigid placements and the named frames fixed to a body (docs/design.md section 2).
//!
//! A [`Placement`] is a frame's pose in a parent frame: `x_parent = R x_child + t`, with
//! `R` child -> parent and `t` the child's origin in the parent frame, m. A URDF link
//! merged into a body (a fixed joint's child, or a link held rigid off the chain) keeps its
//! frame as a [`NamedFrame`] on that body, so later stages (sensor frames) can find it.

use super::ModelError;
use nalgebra::{Rotation3, Vector3};

/// A frame's pose in its parent: rotation child -> parent and the child's origin, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Rotation child frame -> parent frame.
    pub rotation: Rotation3<f64>,
    /// The child frame's origin in the parent frame, m.
    pub translation: Vector3<f64>,
}

impl Placement {
    /// The identity: the child frame is the parent frame.
    pub fn identity() -> Self {
        Self {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// Whether this is exactly the identity.
    pub fn is_identity(&self) -> bool {
        *self.rotation.matrix() == nalgebra::Matrix3::identity()
            && self.translation == Vector3::zeros()
    }

    /// `self * other`: the placement in `self`'s parent of a frame placed by `other` in
    /// `self`'s child. Exactly `other` when `self` is the identity (and vice versa), so
    /// that untouched chains keep their numbers bit for bit.
    pub fn then(&self, other: &Placement) -> Placement {
        if self.is_identity() {
            return *other;
        }
        if other.is_identity() {
            return *self;
        }
        Placement {
            rotation: self.rotation * other.rotation,
            translation: self.transform_point(&other.translation),
        }
    }

    /// A point given in the child frame, in the parent frame, m.
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        if *self.rotation.matrix() == nalgebra::Matrix3::identity() {
            p + self.translation
        } else {
            self.rotation * p + self.translation
        }
    }
}

/// The body a named frame is fixed to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameBody {
    /// Body `i` of the chain: 0 the spacecraft, 1..=n the links.
    Chain(usize),
    /// The grasped object.
    Object,
}

/// A named frame fixed to a body: a URDF link merged into it, or any frame a model file
/// names (e.g. a sensor mount).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedFrame {
    /// Frame name (the URDF link's name).
    pub name: String,
    /// The body it is fixed to.
    pub body: FrameBody,
    /// Its placement in that body's frame (origin at the body's joint `p_i`, the grasp
    /// point for the object).
    pub placement: Placement,
}

impl NamedFrame {
    /// Checks the frame names an existing body of a chain with `dof` joints and its
    /// placement is finite.
    pub(super) fn check(&self, dof: usize) -> Result<(), ModelError> {
        if let FrameBody::Chain(i) = self.body
            && i > dof
        {
            return Err(ModelError::new(
                &self.name,
                "body",
                format!("body {i} does not exist (the chain has {dof} links)"),
            ));
        }
        let p = &self.placement;
        if !(p.rotation.matrix().iter().all(|x| x.is_finite())
            && p.translation.iter().all(|x| x.is_finite()))
        {
            return Err(ModelError::new(&self.name, "placement", "is not finite"));
        }
        Ok(())
    }
}
