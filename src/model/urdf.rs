//! URDF model files.
//!
//! Mapping (docs/design.md section 2; SI units, URDF conventions):
//!
//! * the root link is the spacecraft; its frame origin is `p_0`;
//! * a single chain of `revolute` or `continuous` joints follows; link `i`'s frame origin is
//!   its joint `p_i`, and joint origins carry no rotation (`rpy` zero), so every joint frame
//!   is aligned with its parent's and the joint `<axis>` is `k_i` in the frame of body `i-1`;
//! * `<inertial><origin xyz>` of body `i` is `^i a_i`; an inertial `rpy` rotates the given
//!   tensor into the link frame (`I = R I' R^T`);
//! * the origin `xyz` of the joint after body `i` is `^i a_i + ^i b_i`; for the last link
//!   that joint is `fixed`, leads to the object link, its `xyz` is the grasp point and its
//!   `rpy` the grasp rotation `R_nU`;
//! * the object's `<inertial><origin xyz>` is `^U a_U`.
//!
//! Joint names come from the URDF joint names, body names from the link names.

use super::file::{check_distinct_names, rotation_to_rpy, unit_axis};
use super::{Body, Link, ModelError, Object, RobotModel};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::fmt::Write as _;

/// Largest joint-origin `rpy` entry (rad) that is taken as zero.
const RPY_ZERO: f64 = 1e-12;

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

fn rpy_rotation(rpy: &[f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

fn is_zero_rpy(rpy: &[f64; 3]) -> bool {
    rpy.iter().all(|x| x.abs() <= RPY_ZERO)
}

/// Mass, `a` (link frame) and inertia (link frame) of a link's `<inertial>`.
fn inertial(link: &urdf_rs::Link) -> Result<(f64, Vector3<f64>, Matrix3<f64>), ModelError> {
    let ine = &link.inertial;
    let i = &ine.inertia;
    let entries = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
    if ine.mass.value == 0.0 && entries.iter().all(|&x| x == 0.0) {
        return Err(ModelError::new(
            &link.name,
            "inertial",
            "has no <inertial> (or an all-zero one): every body needs mass and inertia",
        ));
    }
    let rpy = &ine.origin.rpy.0;
    if !rpy.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(
            &link.name,
            "inertial.origin.rpy",
            "has a non-finite entry",
        ));
    }
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let tensor = if rpy.iter().all(|&x| x == 0.0) {
        tensor
    } else {
        let r = rpy_rotation(rpy);
        let rotated = r.matrix() * tensor * r.matrix().transpose();
        (rotated + rotated.transpose()) * 0.5
    };
    Ok((ine.mass.value, v3(&ine.origin.xyz.0), tensor))
}

/// A body of the chain while walking it: its link, inertial data and driving joint.
struct ChainBody<'a> {
    link: &'a urdf_rs::Link,
    mass: f64,
    a: Vector3<f64>,
    inertia: Matrix3<f64>,
    /// The joint that drives it; `None` for the spacecraft.
    joint: Option<&'a urdf_rs::Joint>,
}

/// The chain from the spacecraft to the object, as walked.
struct Chain<'a> {
    /// The spacecraft, then the links in order.
    bodies: Vec<ChainBody<'a>>,
    /// `^i b_i` of each body: from its centre of mass to the next joint.
    b: Vec<Vector3<f64>>,
    /// The object's link.
    object: &'a urdf_rs::Link,
    /// `R_nU`, from the fixed joint's `rpy`.
    grasp_rotation: Rotation3<f64>,
}

/// Parses a URDF robot: root link = spacecraft, a single chain of revolute (or continuous)
/// joints, the object a link fixed to the last link (see the module docs for the frames).
/// Errors name the link or joint at fault, then everything [`RobotModel::validate`] checks.
pub fn from_urdf_str(text: &str) -> Result<RobotModel, ModelError> {
    let robot = parse(text)?;
    let model_name = if robot.name.is_empty() {
        "robot".to_string()
    } else {
        robot.name.clone()
    };
    check_links_and_joints(&robot)?;
    let root = root_link(&robot, &model_name)?;
    let chain = walk_chain(&robot, root)?;
    if let Some(stray) = robot.links.iter().find(|l| {
        l.name != chain.object.name && !chain.bodies.iter().any(|c| c.link.name == l.name)
    }) {
        return Err(ModelError::new(
            &stray.name,
            "parent",
            "link is not connected to the spacecraft (its joints form a loop)",
        ));
    }
    let model = assemble(model_name, chain)?;
    model.validate()?;
    check_distinct_names(&model)?;
    Ok(model)
}

/// The link named `name`.
fn find_link<'a>(robot: &'a urdf_rs::Robot, name: &str) -> Option<&'a urdf_rs::Link> {
    robot.links.iter().find(|l| l.name == name)
}

/// The joints whose parent is the link `name`.
fn child_joints<'a>(robot: &'a urdf_rs::Robot, name: &str) -> Vec<&'a urdf_rs::Joint> {
    robot
        .joints
        .iter()
        .filter(|j| j.parent.link == name)
        .collect()
}

/// Every link and joint is defined once, every joint's links exist, and no link has two
/// parents.
fn check_links_and_joints(robot: &urdf_rs::Robot) -> Result<(), ModelError> {
    for (i, l) in robot.links.iter().enumerate() {
        if robot.links[..i].iter().any(|o| o.name == l.name) {
            return Err(ModelError::new(&l.name, "name", "link is defined twice"));
        }
    }
    for (i, j) in robot.joints.iter().enumerate() {
        if robot.joints[..i].iter().any(|o| o.name == j.name) {
            return Err(ModelError::new(&j.name, "name", "joint is defined twice"));
        }
        if find_link(robot, &j.parent.link).is_none() {
            return Err(ModelError::new(
                &j.name,
                "parent",
                format!("parent link '{}' is not defined", j.parent.link),
            ));
        }
        if find_link(robot, &j.child.link).is_none() {
            return Err(ModelError::new(
                &j.name,
                "child",
                format!("child link '{}' is not defined", j.child.link),
            ));
        }
        if let Some(other) = robot.joints[..i]
            .iter()
            .find(|o| o.child.link == j.child.link)
        {
            return Err(ModelError::new(
                &j.child.link,
                "parent",
                format!(
                    "link is the child of two joints ('{}' and '{}')",
                    other.name, j.name
                ),
            ));
        }
    }
    Ok(())
}

/// The one link that is no joint's child: the spacecraft.
fn root_link<'a>(
    robot: &'a urdf_rs::Robot,
    model_name: &str,
) -> Result<&'a urdf_rs::Link, ModelError> {
    let roots: Vec<&urdf_rs::Link> = robot
        .links
        .iter()
        .filter(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
        .collect();
    match roots.as_slice() {
        [] if robot.links.is_empty() => {
            Err(ModelError::new(model_name, "link", "the URDF has no links"))
        }
        [] => Err(ModelError::new(
            model_name,
            "root",
            "no root link (every link is a child: the joints form a loop)",
        )),
        [root] => Ok(*root),
        many => {
            let names: Vec<&str> = many.iter().map(|l| l.name.as_str()).collect();
            Err(ModelError::new(
                names[0],
                "root",
                format!(
                    "several root links ({}): the model needs one spacecraft",
                    names.join(", ")
                ),
            ))
        }
    }
}

/// The single joint out of `link`.
fn next_joint<'a>(
    robot: &'a urdf_rs::Robot,
    link: &urdf_rs::Link,
) -> Result<&'a urdf_rs::Joint, ModelError> {
    match child_joints(robot, &link.name).as_slice() {
        [] => Err(ModelError::new(
            &link.name,
            "children",
            "the chain ends without an object: the last link needs a fixed joint to the \
             object link",
        )),
        [j] => Ok(*j),
        many => {
            let names: Vec<&str> = many.iter().map(|j| j.name.as_str()).collect();
            Err(ModelError::new(
                &link.name,
                "children",
                format!(
                    "link has {} child joints ({}): the model needs a single chain",
                    many.len(),
                    names.join(", ")
                ),
            ))
        }
    }
}

/// The grasp rotation of the fixed joint `joint` to the object `child`, which must end
/// the chain.
fn object_joint(
    robot: &urdf_rs::Robot,
    joint: &urdf_rs::Joint,
    child: &urdf_rs::Link,
) -> Result<Rotation3<f64>, ModelError> {
    if let Some(j) = child_joints(robot, &child.name).first() {
        return Err(ModelError::new(
            &joint.name,
            "type",
            format!(
                "a fixed joint is only allowed to the object at the end of the chain, \
                 but link '{}' has the child joint '{}'",
                child.name, j.name
            ),
        ));
    }
    let rpy = &joint.origin.rpy.0;
    if !rpy.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(
            &joint.name,
            "origin.rpy",
            "has a non-finite entry",
        ));
    }
    Ok(rpy_rotation(rpy))
}

/// Walks the chain from the spacecraft `root` through revolute joints to the fixed joint
/// of the object.
fn walk_chain<'a>(
    robot: &'a urdf_rs::Robot,
    root: &'a urdf_rs::Link,
) -> Result<Chain<'a>, ModelError> {
    let (mass, a, inertia) = inertial(root)?;
    let mut bodies = vec![ChainBody {
        link: root,
        mass,
        a,
        inertia,
        joint: None,
    }];
    let mut b = Vec::new();
    let (mut current, mut a_current) = (root, a);
    loop {
        let next = next_joint(robot, current)?;
        let xyz = v3(&next.origin.xyz.0);
        if !xyz.iter().all(|x| x.is_finite()) {
            return Err(ModelError::new(
                &next.name,
                "origin.xyz",
                "has a non-finite entry",
            ));
        }
        b.push(xyz - a_current);
        let child = find_link(robot, &next.child.link).ok_or_else(|| {
            ModelError::new(
                &next.name,
                "child",
                format!("child link '{}' is not defined", next.child.link),
            )
        })?;
        match next.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                if !is_zero_rpy(&next.origin.rpy.0) {
                    return Err(ModelError::new(
                        &next.name,
                        "origin.rpy",
                        format!(
                            "must be zero (the model has no fixed joint rotations), got {:?}",
                            next.origin.rpy.0
                        ),
                    ));
                }
                let (mass, a, inertia) = inertial(child)?;
                bodies.push(ChainBody {
                    link: child,
                    mass,
                    a,
                    inertia,
                    joint: Some(next),
                });
                (current, a_current) = (child, a);
            }
            urdf_rs::JointType::Fixed => {
                let grasp_rotation = object_joint(robot, next, child)?;
                return Ok(Chain {
                    bodies,
                    b,
                    object: child,
                    grasp_rotation,
                });
            }
            ref other => {
                return Err(ModelError::new(
                    &next.name,
                    "type",
                    format!(
                        "{} joints are not supported: only revolute or continuous joints, and one \
                         fixed joint to the object",
                        format!("{other:?}").to_lowercase()
                    ),
                ));
            }
        }
    }
}

/// The model of a walked chain: bodies with their `b`, links with their unit axes, and the
/// object.
fn assemble(name: String, chain: Chain<'_>) -> Result<RobotModel, ModelError> {
    let (om, oa, oi) = inertial(chain.object)?;
    let mut bodies = Vec::with_capacity(chain.bodies.len());
    let mut links = Vec::with_capacity(chain.bodies.len() - 1);
    for (c, b) in chain.bodies.iter().zip(chain.b) {
        let body = Body {
            name: c.link.name.clone(),
            mass: c.mass,
            inertia: c.inertia,
            a: c.a,
            b,
        };
        match c.joint {
            None => bodies.push(body),
            Some(joint) => {
                let axis = unit_axis(&joint.name, v3(&joint.axis.xyz.0))?;
                links.push(Link {
                    joint_name: joint.name.clone(),
                    axis,
                    body,
                });
            }
        }
    }
    let Some(base) = bodies.pop() else {
        return Err(ModelError::new(&name, "root", "no root link"));
    };
    Ok(RobotModel {
        name,
        base,
        links,
        object: Object {
            name: chain.object.name.clone(),
            mass: om,
            a: oa,
            inertia: oi,
            grasp_rotation: chain.grasp_rotation,
        },
    })
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// The joint origin `a + b` (m), nudged by a few ulp where that makes the reader's
/// `origin - a` give `b` back exactly.
fn joint_origin(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|k, _| {
        let s = a[k] + b[k];
        let (mut up, mut down) = (s, s);
        for _ in 0..8 {
            for c in [up, down] {
                if c - a[k] == b[k] {
                    return c;
                }
            }
            up = up.next_up();
            down = down.next_down();
        }
        s
    })
}

fn fmt3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

fn write_inertial(s: &mut String, mass: f64, a: &Vector3<f64>, i: &Matrix3<f64>) {
    let _ = writeln!(s, "    <inertial>");
    let _ = writeln!(s, "      <origin xyz=\"{}\" rpy=\"0 0 0\"/>", fmt3(a));
    let _ = writeln!(s, "      <mass value=\"{mass}\"/>");
    let _ = writeln!(
        s,
        "      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" iyz=\"{}\" izz=\"{}\"/>",
        i[(0, 0)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 1)],
        i[(1, 2)],
        i[(2, 2)]
    );
    let _ = writeln!(s, "    </inertial>");
}

/// Writes a model as URDF that [`from_urdf_str`] reads back (numbers in shortest round-trip
/// form; `b` is written as the joint origin `a + b`, chosen so that `origin - a` gives `b`
/// back exactly where a nearby value does, else to within an ulp).
/// Joints are written as `continuous`; the object hangs off the last link by a fixed joint
/// named `grasp` (with `_` appended while a joint of the chain has that name). SI units.
pub fn to_urdf_string(model: &RobotModel) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<!-- grapple robot model (see schemas/README.md). SI units: kg, m, kg m^2, rad. -->"
    );
    let _ = writeln!(s, "<robot name=\"{}\">", xml_escape(&model.name));
    let bodies: Vec<&Body> = std::iter::once(&model.base)
        .chain(model.links.iter().map(|l| &l.body))
        .collect();
    for b in &bodies {
        let _ = writeln!(s, "  <link name=\"{}\">", xml_escape(&b.name));
        write_inertial(&mut s, b.mass, &b.a, &b.inertia);
        let _ = writeln!(s, "  </link>");
    }
    let o = &model.object;
    let _ = writeln!(s, "  <link name=\"{}\">", xml_escape(&o.name));
    write_inertial(&mut s, o.mass, &o.a, &o.inertia);
    let _ = writeln!(s, "  </link>");
    for (k, l) in model.links.iter().enumerate() {
        let parent = bodies[k];
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"continuous\">",
            xml_escape(&l.joint_name)
        );
        let _ = writeln!(s, "    <parent link=\"{}\"/>", xml_escape(&parent.name));
        let _ = writeln!(s, "    <child link=\"{}\"/>", xml_escape(&l.body.name));
        let _ = writeln!(
            s,
            "    <origin xyz=\"{}\" rpy=\"0 0 0\"/>",
            fmt3(&joint_origin(&parent.a, &parent.b))
        );
        let _ = writeln!(s, "    <axis xyz=\"{}\"/>", fmt3(&l.axis));
        let _ = writeln!(s, "  </joint>");
    }
    let last = bodies[bodies.len() - 1];
    let rpy = rotation_to_rpy(&o.grasp_rotation);
    let mut grasp = "grasp".to_string();
    while model.links.iter().any(|l| l.joint_name == grasp) {
        grasp.push('_');
    }
    let _ = writeln!(
        s,
        "  <joint name=\"{}\" type=\"fixed\">",
        xml_escape(&grasp)
    );
    let _ = writeln!(s, "    <parent link=\"{}\"/>", xml_escape(&last.name));
    let _ = writeln!(s, "    <child link=\"{}\"/>", xml_escape(&o.name));
    let _ = writeln!(
        s,
        "    <origin xyz=\"{}\" rpy=\"{} {} {}\"/>",
        fmt3(&joint_origin(&last.a, &last.b)),
        rpy[0],
        rpy[1],
        rpy[2]
    );
    let _ = writeln!(s, "  </joint>");
    let _ = writeln!(s, "</robot>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ScenarioPreset, preset};

    fn close(a: &RobotModel, b: &RobotModel) -> bool {
        let near =
            |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300) || x == y;
        let body = |p: &Body, q: &Body| {
            p.name == q.name
                && near(p.mass, q.mass)
                && p.a
                    .iter()
                    .zip(q.a.iter())
                    .all(|(x, y)| near(*x, *y) || (x - y).abs() < 1e-15)
                && p.b
                    .iter()
                    .zip(q.b.iter())
                    .all(|(x, y)| near(*x, *y) || (x - y).abs() < 1e-15)
                && p.inertia
                    .iter()
                    .zip(q.inertia.iter())
                    .all(|(x, y)| near(*x, *y))
        };
        a.name == b.name
            && body(&a.base, &b.base)
            && a.links.len() == b.links.len()
            && a.links.iter().zip(&b.links).all(|(p, q)| {
                p.joint_name == q.joint_name && p.axis == q.axis && body(&p.body, &q.body)
            })
            && a.object.a == b.object.a
            && a.object.mass == b.object.mass
            && a.object.inertia == b.object.inertia
    }

    #[test]
    fn presets_round_trip() {
        for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
            let m = preset(p);
            let text = to_urdf_string(&m);
            let back = from_urdf_str(&text).unwrap();
            assert_eq!(back, m, "{text}");
        }
    }

    #[test]
    fn awkward_offsets_round_trip() {
        let mut m = preset(ScenarioPreset::Paper7Dof);
        for (k, l) in m.links.iter_mut().enumerate() {
            let x = (k as f64 + 1.0) / 7.0;
            l.body.a = Vector3::new(x, 0.1 * x, -0.3 / x);
            l.body.b = Vector3::new(1.0 / 3.0, x * x, 1e-9 * x);
        }
        m.object.grasp_rotation = Rotation3::from_euler_angles(0.5, 0.25, -2.0);
        let back = from_urdf_str(&to_urdf_string(&m)).unwrap();
        assert!(close(&back, &m), "{back:?}");
        for (p, q) in back.links.iter().zip(&m.links) {
            // The URDF stores only a + b: b reads back to within an ulp of a + b.
            for k in 0..3 {
                let ulp = f64::EPSILON * (q.body.a[k] + q.body.b[k]).abs();
                assert!((p.body.b[k] - q.body.b[k]).abs() <= ulp, "{}", q.body.name);
            }
        }
        let d = (back.object.grasp_rotation.matrix() - m.object.grasp_rotation.matrix())
            .abs()
            .max();
        assert!(d <= 1e-15, "{d}");
    }

    #[test]
    fn garbage_is_an_error() {
        for text in [
            "",
            "   ",
            "<robot",
            "not xml at all",
            "<robot name=\"x\"></robot>",
            "<a><b></a>",
        ] {
            assert!(from_urdf_str(text).is_err(), "{text}");
        }
    }
}
