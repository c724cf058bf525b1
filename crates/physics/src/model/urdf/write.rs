//! Writing a model as URDF: the spacecraft, the chain (joint origins carry the origin
//! rotation as `rpy`), the object on a fixed joint, and each named frame as a massless link
//! on a fixed joint, which the reader merges back into its body.

use super::super::file::rotation_to_rpy;
use super::super::{Body, FrameBody, RobotModel};
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write as _;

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

/// Writes a model as URDF that [`super::from_urdf_str`] reads back (numbers in shortest
/// round-trip form; `b` is written as the joint origin `a + b`, chosen so that `origin - a`
/// gives `b` back exactly where a nearby value does, else to within an ulp; rotations as
/// `rpy` that reproduce them exactly where a nearby triple does).
/// Joints are written as `continuous`; the object hangs off the last link by a fixed joint
/// named `grasp` (with `_` appended while a joint of the chain has that name); each named
/// frame is a massless link on a fixed joint `<frame>_joint` from its body. SI units.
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
        let rpy = rotation_to_rpy(&l.origin_rotation);
        let _ = writeln!(
            s,
            "    <origin xyz=\"{}\" rpy=\"{} {} {}\"/>",
            fmt3(&joint_origin(&parent.a, &parent.b)),
            rpy[0],
            rpy[1],
            rpy[2]
        );
        let _ = writeln!(s, "    <axis xyz=\"{}\"/>", fmt3(&l.axis));
        let _ = writeln!(s, "  </joint>");
    }
    let last = bodies[bodies.len() - 1];
    let rpy = rotation_to_rpy(&o.grasp_rotation);
    let mut used: Vec<String> = model.joint_names();
    let mut unique = |base: String| {
        let mut name = base;
        while used.contains(&name) {
            name.push('_');
        }
        used.push(name.clone());
        name
    };
    let grasp = unique("grasp".to_string());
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
    for f in &model.frames {
        let parent = match f.body {
            FrameBody::Chain(i) => &model.body(i).name,
            FrameBody::Object => &o.name,
        };
        let rpy = rotation_to_rpy(&f.placement.rotation);
        let _ = writeln!(s, "  <link name=\"{}\"/>", xml_escape(&f.name));
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"fixed\">",
            xml_escape(&unique(format!("{}_joint", f.name)))
        );
        let _ = writeln!(s, "    <parent link=\"{}\"/>", xml_escape(parent));
        let _ = writeln!(s, "    <child link=\"{}\"/>", xml_escape(&f.name));
        let _ = writeln!(
            s,
            "    <origin xyz=\"{}\" rpy=\"{} {} {}\"/>",
            fmt3(&f.placement.translation),
            rpy[0],
            rpy[1],
            rpy[2]
        );
        let _ = writeln!(s, "  </joint>");
    }
    let _ = writeln!(s, "</robot>");
    s
}
