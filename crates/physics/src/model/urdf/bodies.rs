//! From a checked URDF tree to the model: which body every link belongs to, where its
//! frame sits in that body, and each body's merged inertia (docs/design.md section 2).

use super::super::file::{rpy_rotation, unit_axis};
use super::super::{Body, FrameBody, Link, ModelError, NamedFrame, Object, Placement, RobotModel};
use super::tree::Tree;
use super::{Inertial, inertial, v3};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::collections::BTreeMap;
use urdf_rs::{Joint, JointType};

/// The placement of a joint's origin frame in its parent link's frame (URDF `<origin>`).
fn origin(j: &Joint) -> Result<Placement, ModelError> {
    let xyz = v3(&j.origin.xyz.0);
    if !xyz.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(
            &j.name,
            "origin.xyz",
            "has a non-finite entry",
        ));
    }
    Ok(Placement {
        rotation: rpy_rotation(&j.name, "origin.rpy", &j.origin.rpy.0)?,
        translation: xyz,
    })
}

/// Every link of one body with its placement in the body frame; the first is the body's
/// own link.
struct Group<'a> {
    members: Vec<(&'a urdf_rs::Link, Placement)>,
}

/// Where the walk puts things: bodies `0..=n` then the object (index `n + 1`).
struct Walk<'a> {
    groups: Vec<Group<'a>>,
    /// Placement of joint k's frame (k = 1..=n at index k - 1) in body k-1's frame.
    joint_frames: Vec<Option<Placement>>,
    /// Placement of the object's frame in body n's frame.
    grasp: Option<Placement>,
    /// Named frames of the merged links.
    frames: Vec<NamedFrame>,
    /// One line per moving joint off the chain, held rigid.
    warnings: Vec<String>,
}

/// The position an off-chain joint is held at: its own value in `held`, else its mimic
/// position from the mimicked joint's value, else 0 (rad or m).
fn held_position(j: &Joint, held: &BTreeMap<String, f64>) -> f64 {
    if let Some(q) = held.get(&j.name) {
        return *q;
    }
    match &j.mimic {
        Some(m) => match held.get(&m.joint) {
            Some(q) => m.multiplier.unwrap_or(1.0) * q + m.offset.unwrap_or(0.0),
            None => 0.0,
        },
        None => 0.0,
    }
}

/// The motion of a moving joint held at `q`: a rotation about its axis (revolute,
/// continuous) or a shift along it (prismatic); the identity at 0 or for other types.
fn held_motion(j: &Joint, q: f64) -> Result<Placement, ModelError> {
    if q == 0.0 {
        return Ok(Placement::identity());
    }
    let axis = unit_axis(&j.name, v3(&j.axis.xyz.0))?;
    Ok(match j.joint_type {
        JointType::Revolute | JointType::Continuous => Placement {
            rotation: Rotation3::from_axis_angle(&axis, q),
            translation: Vector3::zeros(),
        },
        JointType::Prismatic => Placement {
            rotation: Rotation3::identity(),
            translation: axis.into_inner() * q,
        },
        _ => Placement::identity(),
    })
}

/// Walks the tree from `root`, giving every link a body and a placement in it; moving
/// joints off the chain are held at `held` (see [`held_position`]).
fn walk<'a>(
    t: &Tree<'a>,
    (root, object): (&'a urdf_rs::Link, &'a urdf_rs::Link),
    moving: &[&'a Joint],
    held: &BTreeMap<String, f64>,
) -> Result<Walk<'a>, ModelError> {
    let n = moving.len();
    let mut w = Walk {
        groups: (0..n + 2)
            .map(|_| Group {
                members: Vec::new(),
            })
            .collect(),
        joint_frames: vec![None; n],
        grasp: None,
        frames: Vec::new(),
        warnings: Vec::new(),
    };
    w.groups[0].members.push((root, Placement::identity()));
    let mut stack: Vec<(&urdf_rs::Link, usize, Placement)> = vec![(root, 0, Placement::identity())];
    while let Some((link, owner, place)) = stack.pop() {
        let mut next = Vec::new();
        for j in t.children(&link.name) {
            let Some(child) = t.link(&j.child.link) else {
                continue;
            };
            let at = place.then(&origin(j)?);
            if let Some(k) = moving.iter().position(|m| m.name == j.name) {
                w.joint_frames[k] = Some(at);
                w.groups[k + 1].members.push((child, Placement::identity()));
                next.push((child, k + 1, Placement::identity()));
            } else if child.name == object.name {
                w.grasp = Some(at);
                w.groups[n + 1].members.push((child, Placement::identity()));
                next.push((child, n + 1, Placement::identity()));
            } else {
                let mut at = at;
                if j.joint_type != JointType::Fixed {
                    let q = held_position(j, held);
                    at = at.then(&held_motion(j, q)?);
                    let into = &w.groups[owner].members[0].0.name;
                    w.warnings.push(format!(
                        "joint '{}' ({}) is off the chain to the object: held rigid at {q}, \
                         its link '{}' merged into '{}'",
                        j.name,
                        format!("{:?}", j.joint_type).to_lowercase(),
                        child.name,
                        into
                    ));
                }
                w.groups[owner].members.push((child, at));
                w.frames.push(NamedFrame {
                    name: child.name.clone(),
                    body: if owner == n + 1 {
                        FrameBody::Object
                    } else {
                        FrameBody::Chain(owner)
                    },
                    placement: at,
                });
                next.push((child, owner, at));
            }
        }
        stack.extend(next.into_iter().rev());
    }
    Ok(w)
}

/// The merged inertial of a body's links in its frame: a single link placed at the body
/// frame keeps its numbers exactly; otherwise masses add, the centre of mass is the
/// mass-weighted mean and each tensor is rotated into the body frame and moved to that
/// centre by the parallel-axis theorem. `None` when no link has an `<inertial>` mass.
fn merge(group: &Group<'_>) -> Result<Option<Inertial>, ModelError> {
    let mut parts: Vec<Inertial> = Vec::new();
    for (link, place) in &group.members {
        let Some((m, c, i)) = inertial(link)? else {
            continue;
        };
        if place.is_identity() {
            parts.push((m, c, i));
        } else {
            let r = place.rotation.matrix();
            parts.push((m, place.transform_point(&c), r * i * r.transpose()));
        }
    }
    if let [one] = parts.as_slice() {
        return Ok(Some(*one));
    }
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    if parts.is_empty() || mass <= 0.0 {
        return Ok(None);
    }
    let com = parts.iter().map(|p| p.1 * p.0).sum::<Vector3<f64>>() / mass;
    let mut inertia = Matrix3::zeros();
    for (m, c, i) in &parts {
        let d = c - com;
        inertia += i + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * *m;
    }
    Ok(Some((mass, com, (inertia + inertia.transpose()) * 0.5)))
}

/// The model of the chain `path` from `root` to `object`, with the warnings of what was
/// held rigid and merged.
pub(super) fn assemble(
    t: &Tree<'_>,
    name: String,
    (root, object): (&urdf_rs::Link, &urdf_rs::Link),
    path: &[&Joint],
    held: &BTreeMap<String, f64>,
) -> Result<(RobotModel, Vec<String>), ModelError> {
    let moving: Vec<&Joint> = path
        .iter()
        .copied()
        .filter(|j| j.joint_type != JointType::Fixed)
        .collect();
    let n = moving.len();
    let w = walk(t, (root, object), &moving, held)?;
    let mut inertials = Vec::with_capacity(n + 2);
    for g in &w.groups {
        let own = g.members[0].0;
        let Some(i) = merge(g)? else {
            return Err(ModelError::new(
                &own.name,
                "inertial",
                "has no <inertial> with a positive mass, nor has any link fixed to it: every \
                 body on the chain and the object need mass and inertia",
            ));
        };
        inertials.push(i);
    }
    let (Some(grasp), true) = (w.grasp, w.joint_frames.iter().all(Option::is_some)) else {
        return Err(ModelError::new(
            &object.name,
            "parent",
            "is not on the chain",
        ));
    };
    let next = |k: usize| -> Placement {
        if k < n {
            w.joint_frames[k].unwrap_or_else(Placement::identity)
        } else {
            grasp
        }
    };
    let body = |k: usize| -> Body {
        let (mass, a, inertia) = inertials[k];
        Body {
            name: w.groups[k].members[0].0.name.clone(),
            mass,
            inertia,
            a,
            b: next(k).translation - a,
        }
    };
    let mut links = Vec::with_capacity(n);
    for (k, j) in moving.iter().enumerate() {
        links.push(Link {
            joint_name: j.name.clone(),
            origin_rotation: next(k).rotation,
            axis: unit_axis(&j.name, v3(&j.axis.xyz.0))?,
            body: body(k + 1),
        });
    }
    let (om, oa, oi) = inertials[n + 1];
    let model = RobotModel {
        name,
        base: body(0),
        links,
        object: Object {
            name: object.name.clone(),
            mass: om,
            a: oa,
            inertia: oi,
            grasp_rotation: grasp.rotation,
        },
        frames: w.frames,
    };
    Ok((model, w.warnings))
}
