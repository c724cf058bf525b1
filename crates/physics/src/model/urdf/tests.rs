//! Reader and writer tests: the presets' files, vendor-style descriptions (origin
//! rotations, fixed joints, off-path fingers) and the errors that name a link or joint.

use super::*;
use crate::model::{Body, FrameBody, ScenarioPreset, from_toml_str, preset, to_toml_string};
use nalgebra::Rotation3;

fn close(a: &RobotModel, b: &RobotModel) -> bool {
    let near = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300) || x == y;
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

/// A vendor-style description: a spacecraft, a massless flange and the arm's base on
/// fixed joints with rotations, two revolute joints with origin rotations, a hand on a
/// fixed joint, two prismatic fingers (one mimic) and the payload on a fixed joint.
const VENDOR: &str = r#"<?xml version="1.0"?>
<robot name="vendor">
  <link name="sat"><inertial><origin xyz="0 0 0.1"/><mass value="500"/>
    <inertia ixx="100" iyy="120" izz="90" ixy="1" ixz="0" iyz="0"/></inertial></link>
  <link name="flange"/>
  <joint name="mount" type="fixed"><parent link="sat"/><child link="flange"/>
    <origin xyz="1 0 0.5" rpy="0.3 -0.2 0.1"/></joint>
  <link name="l0"><inertial><origin xyz="0 0.01 0.02"/><mass value="2"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.015" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/l0.dae"/></geometry></visual></link>
  <joint name="flange_l0" type="fixed"><parent link="flange"/><child link="l0"/>
    <origin xyz="0 0 0.05" rpy="0 0 1.2"/></joint>
  <link name="l1"><inertial><origin xyz="0.02 0 0.1" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.05" iyy="0.04" izz="0.03" ixy="0.001" ixz="-0.002" iyz="0.003"/></inertial>
    <collision><geometry><mesh filename="missing.stl"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="l0"/><child link="l1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <link name="l2"><inertial><origin xyz="0 0.1 0"/><mass value="2"/>
    <inertia ixx="0.03" iyy="0.01" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.2" rpy="-1.5707963267948966 0 0"/><axis xyz="0 1 0"/></joint>
  <link name="hand"><inertial><origin xyz="0 0 0.03"/><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.002" izz="0.0015" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="hand_joint" type="fixed"><parent link="l2"/><child link="hand"/>
    <origin xyz="0 0 0.1" rpy="0 0 -0.7853981633974483"/></joint>
  <link name="finger"><inertial><origin xyz="0 0.01 0"/><mass value="0.02"/>
    <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="finger_joint" type="prismatic"><parent link="hand"/><child link="finger"/>
    <origin xyz="0 0 0.06"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  <link name="finger2"><inertial><origin xyz="0 -0.01 0"/><mass value="0.02"/>
    <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="finger_joint2" type="prismatic"><parent link="hand"/><child link="finger2"/>
    <origin xyz="0 0 0.06"/><axis xyz="0 -1 0"/><mimic joint="finger_joint"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  <link name="payload"><inertial><origin xyz="0.2 0 0.1"/><mass value="40"/>
    <inertia ixx="2" iyy="3" izz="4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="grip" type="fixed"><parent link="hand"/><child link="payload"/>
    <origin xyz="0 0 0.2" rpy="0.1 0.2 0.3"/></joint>
</robot>
"#;

fn rpy(r: f64, p: f64, y: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(r, p, y)
}

#[test]
fn vendor_description_folds_fixed_and_off_path_links() {
    let l = from_urdf_str_with(VENDOR, &LoadOptions::default()).unwrap();
    let m = &l.model;
    assert_eq!(m.joint_names(), ["j1", "j2"]);
    assert_eq!(
        (m.base.name.as_str(), m.object.name.as_str()),
        ("sat", "payload")
    );
    assert_eq!(m.base.mass, 502.0);
    assert!((m.links[1].body.mass - 2.54).abs() < 1e-15);
    assert_eq!(m.object.mass, 40.0);
    let names: Vec<&str> = m.frames.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["flange", "l0", "hand", "finger", "finger2"]);
    assert_eq!(m.frame("hand").unwrap().body, FrameBody::Chain(2));
    assert_eq!(l.warnings.len(), 2, "{:?}", l.warnings);
    for (w, j) in l.warnings.iter().zip(["finger_joint", "finger_joint2"]) {
        assert!(
            w.contains(&format!("'{j}'")) && w.contains("prismatic") && w.contains("'l2'"),
            "{w}"
        );
    }
    // Joint 1's frame: the mount and flange rotations, then its own origin rpy.
    let r1 = rpy(0.3, -0.2, 0.1) * rpy(0.0, 0.0, 1.2) * rpy(0.0, 0.0, 0.5);
    let d = (m.links[0].origin_rotation.matrix() - r1.matrix())
        .abs()
        .max();
    assert!(d < 1e-15, "{d}");
}

#[test]
fn vendor_chain_poses_and_mass_match_the_urdf_composed_by_hand() {
    use crate::kinematics::{BaseState, forward};
    use nalgebra::{DVector, Vector3};
    let m = from_urdf_str(VENDOR).unwrap();
    let q = [0.7, -0.4];
    let k = forward(
        &m,
        &BaseState::at_rest(),
        &DVector::from_row_slice(&q),
        &DVector::zeros(2),
    );
    // Compose the URDF's transforms directly: (R, p) of each link frame in the world.
    let step = |(r, p): (Rotation3<f64>, Vector3<f64>), xyz: [f64; 3], o: Rotation3<f64>| {
        (r * o, p + r * Vector3::from(xyz))
    };
    let sat = (Rotation3::identity(), Vector3::zeros());
    let flange = step(sat, [1.0, 0.0, 0.5], rpy(0.3, -0.2, 0.1));
    let l0 = step(flange, [0.0, 0.0, 0.05], rpy(0.0, 0.0, 1.2));
    let j1 = step(l0, [0.0, 0.0, 0.3], rpy(0.0, 0.0, 0.5));
    let l1 = (j1.0 * rpy(0.0, 0.0, q[0]), j1.1);
    let j2 = step(
        l1,
        [0.1, 0.0, 0.2],
        rpy(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
    );
    let l2 = (j2.0 * rpy(0.0, q[1], 0.0), j2.1);
    let hand = step(
        l2,
        [0.0, 0.0, 0.1],
        rpy(0.0, 0.0, -std::f64::consts::FRAC_PI_4),
    );
    let payload = step(hand, [0.0, 0.0, 0.2], rpy(0.1, 0.2, 0.3));
    for (b, (r, p)) in k.bodies[1..].iter().zip([l1, l2]) {
        assert!((b.rotation - r.matrix()).abs().max() < 1e-14);
        assert!((b.joint - p).norm() < 1e-14);
    }
    assert!((k.object.rotation - payload.0.matrix()).abs().max() < 1e-14);
    assert!((k.object.joint - payload.1).norm() < 1e-14);
    // Every link's mass at its own centre of mass (fingers at 0) gives the same total
    // first moment as the merged bodies.
    let finger = step(hand, [0.0, 0.0, 0.06], Rotation3::identity());
    let links = [
        (500.0, sat, [0.0, 0.0, 0.1]),
        (2.0, l0, [0.0, 0.01, 0.02]),
        (3.0, l1, [0.02, 0.0, 0.1]),
        (2.0, l2, [0.0, 0.1, 0.0]),
        (0.5, hand, [0.0, 0.0, 0.03]),
        (0.02, finger, [0.0, 0.01, 0.0]),
        (0.02, finger, [0.0, -0.01, 0.0]),
        (40.0, payload, [0.2, 0.0, 0.1]),
    ];
    let direct: Vector3<f64> = links
        .iter()
        .map(|(mass, (r, p), c)| (p + r * Vector3::from(*c)) * *mass)
        .sum();
    let mut merged = k.object.com * m.object.mass;
    for (i, b) in k.bodies.iter().enumerate() {
        merged += b.com * m.body(i).mass;
    }
    assert!((merged - direct).norm() < 1e-12, "{merged} {direct}");
}

fn rotation_close(a: &Rotation3<f64>, b: &Rotation3<f64>) -> bool {
    (a.matrix() - b.matrix()).abs().max() < 1e-15
}

#[test]
fn vendor_model_round_trips_through_urdf_and_toml() {
    let m = from_urdf_str(VENDOR).unwrap();
    for back in [
        from_urdf_str(&to_urdf_string(&m)).unwrap(),
        from_toml_str(&to_toml_string(&m)).unwrap(),
    ] {
        assert!(close(&back, &m), "{back:?}");
        for (p, q) in back.links.iter().zip(&m.links) {
            assert!(rotation_close(&p.origin_rotation, &q.origin_rotation));
        }
        assert!(rotation_close(
            &back.object.grasp_rotation,
            &m.object.grasp_rotation
        ));
        assert_eq!(back.frames.len(), m.frames.len());
        for (f, g) in back.frames.iter().zip(&m.frames) {
            assert_eq!((&f.name, f.body), (&g.name, g.body));
            assert!(rotation_close(&f.placement.rotation, &g.placement.rotation));
            assert!((f.placement.translation - g.placement.translation).norm() < 1e-15);
        }
    }
}

fn error_of(text: &str, object: Option<&str>) -> ModelError {
    let options = LoadOptions {
        object_link: object.map(str::to_string),
        ..Default::default()
    };
    from_urdf_str_with(text, &options).unwrap_err()
}

#[test]
fn each_error_names_the_link_or_joint() {
    let camera = VENDOR.replace(
        "</robot>",
        r#"<link name="camera"><inertial><mass value="0.1"/>
    <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="cam_joint" type="fixed"><parent link="hand"/><child link="camera"/></joint>
</robot>"#,
    );
    let e = error_of(&camera, None);
    assert!(
        e.to_string().contains("camera") && e.to_string().contains("payload"),
        "{e}"
    );
    assert!(
        from_urdf_str_with(
            &camera,
            &LoadOptions {
                object_link: Some("payload".into()),
                ..Default::default()
            }
        )
        .is_ok()
    );
    let prismatic = VENDOR.replace(
        r#"<joint name="j2" type="continuous">"#,
        r#"<joint name="j2" type="prismatic">"#,
    );
    let e = error_of(&prismatic, None);
    assert_eq!((e.body.as_str(), e.field.as_str()), ("j2", "type"), "{e}");
    assert!(e.reason.contains("prismatic"), "{e}");
    let no_inertial = VENDOR.replace(
        r#"<inertial><origin xyz="0.02 0 0.1" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.05" iyy="0.04" izz="0.03" ixy="0.001" ixz="-0.002" iyz="0.003"/></inertial>"#,
        "",
    );
    let e = error_of(&no_inertial, None);
    assert_eq!(
        (e.body.as_str(), e.field.as_str()),
        ("l1", "inertial"),
        "{e}"
    );
    let cycle = VENDOR.replace(
        "</robot>",
        r#"<joint name="back" type="fixed"><parent link="l2"/><child link="sat"/></joint>
</robot>"#,
    );
    let e = error_of(&cycle, None);
    assert!(
        e.to_string().contains("cycle") && e.to_string().contains("sat"),
        "{e}"
    );
    let ghost = VENDOR.replace(
        r#"<parent link="l1"/><child link="l2"/>"#,
        r#"<parent link="ghost"/><child link="l2"/>"#,
    );
    let e = error_of(&ghost, None);
    assert_eq!((e.body.as_str(), e.field.as_str()), ("j2", "parent"), "{e}");
    assert!(e.reason.contains("'ghost'"), "{e}");
    let e = error_of(VENDOR, Some("nothing"));
    assert_eq!(e.body, "nothing", "{e}");
    let e = error_of(VENDOR, Some("l2"));
    assert_eq!(e.body, "j2", "{e}");
    let mimic = VENDOR.replace(
        r#"<origin xyz="0.1 0 0.2" rpy="-1.5707963267948966 0 0"/><axis xyz="0 1 0"/>"#,
        r#"<origin xyz="0.1 0 0.2" rpy="-1.5707963267948966 0 0"/><axis xyz="0 1 0"/><mimic joint="j1"/>"#,
    );
    let e = error_of(&mimic, None);
    assert_eq!((e.body.as_str(), e.field.as_str()), ("j2", "mimic"), "{e}");
    for e in [
        error_of(&camera, None),
        error_of(&prismatic, None),
        error_of(&cycle, None),
    ] {
        assert!(!e.to_string().contains('\n'), "{e}");
    }
}

#[test]
fn off_chain_joints_are_held_at_the_stated_positions() {
    let at = |held: &[(&str, f64)]| {
        let options = LoadOptions {
            held_positions: held.iter().map(|(n, q)| (n.to_string(), *q)).collect(),
            ..Default::default()
        };
        from_urdf_str_with(VENDOR, &options).unwrap()
    };
    let zero = at(&[]);
    // finger_joint2 mimics finger_joint: the fingers open 0.03 m each, along +y and -y
    // (their axes) in the hand frame.
    let open = at(&[("finger_joint", 0.03), ("j1", 1.0)]);
    let y = |l: &LoadedModel, name: &str| l.model.frame(name).unwrap().placement.translation;
    let hand = open.model.frame("hand").unwrap().placement;
    let shift = |l: &LoadedModel, f: &str| hand.rotation.inverse() * (y(l, f) - y(&zero, f));
    let s1 = shift(&open, "finger");
    assert!(
        (s1 - nalgebra::Vector3::new(0.0, 0.03, 0.0)).norm() < 1e-15,
        "{s1}"
    );
    assert!((shift(&open, "finger2") - nalgebra::Vector3::new(0.0, -0.03, 0.0)).norm() < 1e-15);
    assert!(
        open.warnings[0].contains("held rigid at 0.03"),
        "{:?}",
        open.warnings
    );
    // The chain joint's value changes nothing. The fingers open symmetrically: the body's
    // centre of mass stays; about the hand's z its inertia grows by 2 m (y1^2 - y0^2), the
    // fingers' centres moving from y = ±0.01 to ±0.04.
    assert_eq!(open.model.links[0], zero.model.links[0]);
    let (b, b0) = (&open.model.links[1].body, &zero.model.links[1].body);
    assert!((b.a - b0.a).norm() < 1e-15);
    let hz = hand.rotation * nalgebra::Vector3::z();
    let grow = hz.dot(&((b.inertia - b0.inertia) * hz));
    assert!(
        (grow - 2.0 * 0.02 * (0.04f64.powi(2) - 0.01f64.powi(2))).abs() < 1e-15,
        "{grow}"
    );
}
