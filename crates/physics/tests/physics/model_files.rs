//! Robot model files: the shipped TOML and URDF presets, round trips, the errors every rule
//! produces, garbage input, and the JSON Schema against the Rust structs.
//!
//! `GRAPPLE_WRITE_MODEL_FILES=1 cargo test --test integration model_files::` rewrites
//! `recordings/models/*.{toml,urdf}` from the presets before checking them.

use grapple_physics::model::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde_json::Value;
use std::path::PathBuf;

const PRESETS: [ScenarioPreset; 2] = [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof];

fn root() -> PathBuf {
    grapple_testkit::workspace_root().to_path_buf()
}

fn model_path(p: ScenarioPreset, ext: &str) -> PathBuf {
    root()
        .join("recordings/models")
        .join(format!("{}.{ext}", p.name()))
}

fn near(x: f64, y: f64) -> bool {
    x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs())
}

/// Same model, numbers equal to 1e-12 relative (exact where the format is exact). Offsets
/// that should be zero but carry rounding from `(a + b) - a` compare with a 1e-15 m floor.
fn assert_same(got: &RobotModel, want: &RobotModel, what: &str) {
    let vec = |g: &Vector3<f64>, w: &Vector3<f64>, f: &str| {
        for k in 0..3 {
            assert!(
                near(g[k], w[k]) || (g[k] - w[k]).abs() < 1e-15,
                "{what}: {f}: {g} vs {w}"
            );
        }
    };
    let mat = |g: &Matrix3<f64>, w: &Matrix3<f64>, f: &str| {
        for (x, y) in g.iter().zip(w.iter()) {
            assert!(near(*x, *y), "{what}: {f}: {g} vs {w}");
        }
    };
    let body = |g: &Body, w: &Body| {
        assert_eq!(g.name, w.name, "{what}");
        assert!(near(g.mass, w.mass), "{what}: {} mass", w.name);
        vec(&g.a, &w.a, &format!("{} a", w.name));
        vec(&g.b, &w.b, &format!("{} b", w.name));
        mat(&g.inertia, &w.inertia, &format!("{} inertia", w.name));
    };
    assert_eq!(got.name, want.name, "{what}");
    body(&got.base, &want.base);
    assert_eq!(got.links.len(), want.links.len(), "{what}");
    for (g, w) in got.links.iter().zip(&want.links) {
        assert_eq!(g.joint_name, w.joint_name, "{what}");
        vec(&g.axis, &w.axis, &format!("{} axis", w.joint_name));
        body(&g.body, &w.body);
    }
    let (g, w) = (&got.object, &want.object);
    assert_eq!(g.name, w.name, "{what}");
    assert!(near(g.mass, w.mass), "{what}: object mass");
    vec(&g.a, &w.a, "object a");
    mat(&g.inertia, &w.inertia, "object inertia");
    mat(
        g.grasp_rotation.matrix(),
        w.grasp_rotation.matrix(),
        "object grasp rotation",
    );
}

#[test]
fn shipped_files_load_to_the_presets() {
    if std::env::var_os("GRAPPLE_WRITE_MODEL_FILES").is_some() {
        std::fs::create_dir_all(root().join("recordings/models")).unwrap();
        for p in PRESETS {
            std::fs::write(model_path(p, "toml"), to_toml_string(&preset(p))).unwrap();
            std::fs::write(model_path(p, "urdf"), to_urdf_string(&preset(p))).unwrap();
        }
    }
    for p in PRESETS {
        let want = preset(p);
        let toml = load_model(&model_path(p, "toml")).unwrap();
        assert_eq!(
            toml,
            want,
            "{}.toml must load to exactly the preset",
            p.name()
        );
        let urdf = load_model(&model_path(p, "urdf")).unwrap();
        assert_same(&urdf, &want, &format!("{}.urdf", p.name()));
        // The shipped URDF numbers are printed so that they load bit for bit.
        assert_eq!(urdf, want, "{}.urdf", p.name());
    }
}

#[test]
fn toml_round_trip_is_exact() {
    for p in PRESETS {
        let m = preset(p);
        assert_eq!(from_toml_str(&to_toml_string(&m)).unwrap(), m);
    }
    // Awkward numbers, products of inertia and a rotated grasp.
    let mut m = preset(ScenarioPreset::Paper7Dof);
    m.base.mass = 1606.0 * (1.0 + 1.0 / 3.0);
    m.base.a = Vector3::new(0.1 + 0.2, -1e-17, 123456789.12345679);
    m.links[2].body.inertia[(0, 1)] = 1.0 / 7.0;
    m.links[2].body.inertia[(1, 0)] = 1.0 / 7.0;
    m.links[1].axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    m.object.grasp_rotation = Rotation3::from_euler_angles(0.1, 0.2, 0.3);
    let back = from_toml_str(&to_toml_string(&m)).unwrap();
    let d = (back.object.grasp_rotation.matrix() - m.object.grasp_rotation.matrix())
        .abs()
        .max();
    assert!(d <= 1e-15, "grasp rotation off by {d}");
    let mut back_same_rot = back.clone();
    back_same_rot.object.grasp_rotation = m.object.grasp_rotation;
    assert_eq!(back_same_rot, m);
}

#[test]
fn urdf_round_trip_and_rotations() {
    let mut m = preset(ScenarioPreset::Paper7Dof);
    m.object.grasp_rotation = Rotation3::from_euler_angles(0.4, -0.2, 1.3);
    let back = from_urdf_str(&to_urdf_string(&m)).unwrap();
    assert_same(&back, &m, "urdf round trip");

    // An inertial frame rotated by 90 degrees about z swaps ixx and iyy in the link frame.
    let text = to_urdf_string(&preset(ScenarioPreset::Paper3Dof)).replacen(
        "<origin xyz=\"0.2 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"10\"/>",
        "<origin xyz=\"0.2 0 0\" rpy=\"0 0 1.5707963267948966\"/>\n      <mass value=\"10\"/>",
        1,
    );
    let rotated = from_urdf_str(&text).unwrap();
    let i = rotated.links[1].body.inertia;
    let want = Matrix3::from_diagonal(&Vector3::new(0.2, 0.1, 0.2));
    assert!((i - want).abs().max() < 1e-15, "{i}");
}

/// The preset as a TOML table, to edit and write back.
fn preset_table(p: ScenarioPreset) -> toml::Table {
    toml::from_str(&to_toml_string(&preset(p))).unwrap()
}

fn link_table(t: &mut toml::Table, i: usize) -> &mut toml::Table {
    t["links"].as_array_mut().unwrap()[i]
        .as_table_mut()
        .unwrap()
}

fn toml_error(t: &toml::Table) -> ModelError {
    from_toml_str(&toml::to_string(t).unwrap()).unwrap_err()
}

fn inertia_value(d: [f64; 3], p: [f64; 3]) -> toml::Value {
    let mut t = toml::Table::new();
    for (k, v) in ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"]
        .iter()
        .zip(d.iter().chain(&p))
    {
        t.insert(k.to_string(), toml::Value::Float(*v));
    }
    toml::Value::Table(t)
}

fn assert_names(e: &ModelError, body: &str, field: &str, reason: &str) {
    assert_eq!((e.body.as_str(), e.field.as_str()), (body, field), "{e}");
    assert!(e.reason.contains(reason), "expected '{reason}' in: {e}");
}

#[test]
fn toml_validation_errors_name_body_and_field() {
    // Non-positive mass.
    for mass in [0.0, -5.0] {
        let mut t = preset_table(ScenarioPreset::Paper3Dof);
        link_table(&mut t, 1).insert("mass".into(), toml::Value::Float(mass));
        assert_names(&toml_error(&t), "link2", "mass", "positive");
    }
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    t["object"]
        .as_table_mut()
        .unwrap()
        .insert("mass".into(), toml::Value::Float(-1.0));
    assert_names(&toml_error(&t), "object", "mass", "positive");

    // Not positive definite.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    t["base"]
        .as_table_mut()
        .unwrap()
        .insert("inertia".into(), inertia_value([1.0, -1.0, 1.0], [0.0; 3]));
    assert_names(
        &toml_error(&t),
        "spacecraft",
        "inertia",
        "positive definite",
    );
    let mut t = preset_table(ScenarioPreset::Paper7Dof);
    link_table(&mut t, 3).insert(
        "inertia".into(),
        inertia_value([1.0, 1.0, 1.0], [2.0, 0.0, 0.0]),
    );
    assert_names(&toml_error(&t), "link4", "inertia", "positive definite");

    // Triangle inequality.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    t["object"]
        .as_table_mut()
        .unwrap()
        .insert("inertia".into(), inertia_value([1.0, 1.0, 3.0], [0.0; 3]));
    assert_names(&toml_error(&t), "object", "inertia", "triangle");

    // Zero joint axis.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    let zero = toml::Value::Array(vec![toml::Value::Float(0.0); 3]);
    link_table(&mut t, 2).insert("axis".into(), zero);
    assert_names(&toml_error(&t), "link3", "axis", "zero");

    // A non-unit axis is normalised.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    let two = toml::Value::Array(
        vec![0.0, 0.0, 2.0]
            .into_iter()
            .map(toml::Value::Float)
            .collect(),
    );
    link_table(&mut t, 0).insert("axis".into(), two);
    assert_eq!(
        from_toml_str(&toml::to_string(&t).unwrap()).unwrap(),
        preset(ScenarioPreset::Paper3Dof)
    );

    // Duplicate joint names.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    link_table(&mut t, 2).insert("joint".into(), toml::Value::String("joint1".into()));
    assert_names(&toml_error(&t), "link3", "joint", "twice");

    // Wrong format version.
    let mut t = preset_table(ScenarioPreset::Paper3Dof);
    t.insert("format_version".into(), toml::Value::Integer(2));
    assert_names(
        &toml_error(&t),
        "top level",
        "format_version",
        "unsupported",
    );
    t.remove("format_version");
    assert_names(&toml_error(&t), "top level", "format_version", "missing");
}

#[test]
fn toml_syntax_and_type_errors_name_table_and_key() {
    let text = to_toml_string(&preset(ScenarioPreset::Paper3Dof));

    // Unknown fields, at every level.
    let e =
        from_toml_str(&text.replacen("joint = \"joint2\"", "joint = \"joint2\"\ncolour = 3", 1))
            .unwrap_err();
    assert_names(&e, "[[links]] #2", "colour", "unknown field");
    assert!(e.reason.contains("line 2"), "{e}"); // line 2x: the reason carries the position
    let e = from_toml_str(&text.replacen(
        "format_version = 1",
        "format_version = 1\nauthor = \"x\"",
        1,
    ))
    .unwrap_err();
    assert_names(&e, "top level", "author", "unknown field");
    let e = from_toml_str(&text.replacen("ixy = 0.0", "ixy = 0.0, ixw = 1.0", 1)).unwrap_err();
    assert_names(&e, "[base]", "inertia.ixw", "unknown field");
    let e = from_toml_str(&text.replacen("grasp_rpy", "grasp_rpy_deg", 1)).unwrap_err();
    assert_names(&e, "[object]", "grasp_rpy_deg", "unknown field");

    // Wrong types and missing fields.
    let e = from_toml_str(&text.replacen("mass = 5.0", "mass = \"five\"", 1)).unwrap_err();
    assert_names(&e, "[[links]] #1", "mass", "");
    assert!(
        e.reason.contains("line") && e.reason.contains("column"),
        "{e}"
    );
    let e = from_toml_str(&text.replacen("a = [0.5, 0.0, 0.0]", "a = [0.5, 0.0]", 1)).unwrap_err();
    assert_names(&e, "[object]", "a", "");
    let e = from_toml_str(&text.replacen("b = [1.0, 0.0, 0.0]\n", "", 1)).unwrap_err();
    assert_eq!(e.field, "b", "{e}");
    assert!(e.body.contains("base"), "{e}");

    // Syntax errors.
    let e = from_toml_str(&text.replacen("mass = 10.0", "mass = = 10.0", 1)).unwrap_err();
    assert!(e.reason.contains("line"), "{e}");
}

fn urdf_3dof() -> String {
    to_urdf_string(&preset(ScenarioPreset::Paper3Dof))
}

#[test]
fn urdf_structure_errors_name_link_and_joint() {
    // A branch: link1 gets a second, moving child off the chain: held rigid at 0 and
    // merged into link1, with a warning naming its joint; its frame is kept.
    let branch = urdf_3dof().replacen(
        "</robot>",
        "  <link name=\"camera\">\n    <inertial><mass value=\"1\"/>\
         <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial>\n  </link>\n\
         <joint name=\"camera_joint\" type=\"revolute\"><parent link=\"link1\"/>\
         <child link=\"camera\"/><axis xyz=\"0 0 1\"/>\
         <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n</robot>",
        1,
    );
    let loaded = from_urdf_str_with(&branch, &LoadOptions::default()).unwrap();
    assert_eq!(loaded.model.links[0].body.mass, 6.0);
    assert_eq!(
        loaded.model.frame("camera").unwrap().body,
        FrameBody::Chain(1)
    );
    assert_eq!(loaded.warnings.len(), 1);
    assert!(
        loaded.warnings[0].contains("'camera_joint'"),
        "{:?}",
        loaded.warnings
    );

    // A prismatic joint.
    let prismatic = urdf_3dof().replacen(
        "<joint name=\"joint2\" type=\"continuous\">",
        "<joint name=\"joint2\" type=\"prismatic\">",
        1,
    );
    assert_names(
        &from_urdf_str(&prismatic).unwrap_err(),
        "joint2",
        "type",
        "prismatic",
    );
    let floating = urdf_3dof().replacen(
        "<joint name=\"joint1\" type=\"continuous\">",
        "<joint name=\"joint1\" type=\"floating\">",
        1,
    );
    assert_names(
        &from_urdf_str(&floating).unwrap_err(),
        "joint1",
        "type",
        "floating",
    );

    // No fixed object at the end: no link qualifies as the object.
    let no_object = urdf_3dof().replacen("type=\"fixed\"", "type=\"continuous\"", 1);
    assert_names(
        &from_urdf_str(&no_object).unwrap_err(),
        "spacecraft",
        "object_link",
        "--object-link",
    );

    // A fixed joint in the middle of the chain folds link2 into link1.
    let mid_fixed = urdf_3dof().replacen(
        "<joint name=\"joint2\" type=\"continuous\">",
        "<joint name=\"joint2\" type=\"fixed\">",
        1,
    );
    let m = from_urdf_str(&mid_fixed).unwrap();
    assert_eq!(m.joint_names(), ["joint1", "joint3"]);
    assert_eq!(m.links[0].body.mass, 15.0);
    assert_eq!(m.frame("link2").unwrap().body, FrameBody::Chain(1));

    // Two roots.
    let two_roots = urdf_3dof().replacen(
        "</robot>",
        "  <link name=\"debris\"><inertial><mass value=\"1\"/>\
         <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\n</robot>",
        1,
    );
    let e = from_urdf_str(&two_roots).unwrap_err();
    assert_eq!(e.field, "root", "{e}");
    assert!(
        e.reason.contains("spacecraft") && e.reason.contains("debris"),
        "{e}"
    );

    // No root: the chain closes on the spacecraft.
    let no_root = urdf_3dof().replacen(
        "</robot>",
        "<joint name=\"back\" type=\"fixed\"><parent link=\"object\"/>\
         <child link=\"spacecraft\"/></joint></robot>",
        1,
    );
    assert_names(
        &from_urdf_str(&no_root).unwrap_err(),
        "spacecraft",
        "parent",
        "cycle",
    );

    // A chain joint named like the writer's grasp joint still round-trips.
    let mut m = preset(ScenarioPreset::Paper3Dof);
    m.links[2].joint_name = "grasp".into();
    assert_eq!(from_urdf_str(&to_urdf_string(&m)).unwrap(), m);

    // Links in a loop of their own, not connected to the spacecraft.
    let inertial = "<inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" \
                    iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial>";
    let island = urdf_3dof().replacen(
        "</robot>",
        &format!(
            "<link name=\"p\">{inertial}</link><link name=\"q\">{inertial}</link>\
             <joint name=\"pq\" type=\"continuous\"><parent link=\"p\"/><child link=\"q\"/></joint>\
             <joint name=\"qp\" type=\"continuous\"><parent link=\"q\"/><child link=\"p\"/></joint>\
             </robot>"
        ),
        1,
    );
    let e = from_urdf_str(&island).unwrap_err();
    assert!(e.body == "p" || e.body == "q", "{e}");
    assert!(e.reason.contains("cycle"), "{e}");

    // A joint origin with a rotation is the joint's origin rotation.
    let rotated = urdf_3dof().replacen(
        "<origin xyz=\"0.4 0 0\" rpy=\"0 0 0\"/>\n    <axis xyz=\"0 1 0\"/>",
        "<origin xyz=\"0.4 0 0\" rpy=\"0 0.1 0\"/>\n    <axis xyz=\"0 1 0\"/>",
        1,
    );
    let m = from_urdf_str(&rotated).unwrap();
    let want = Rotation3::from_euler_angles(0.0, 0.1, 0.0);
    assert_eq!(m.links[1].origin_rotation, want);
    assert!(m.links[0].origin_matrix().is_none() && m.links[2].origin_matrix().is_none());

    // Missing inertial.
    let text = urdf_3dof();
    let start = text.find("<link name=\"link2\">").unwrap();
    let end = start + text[start..].find("</link>").unwrap() + "</link>".len();
    let no_inertial = format!("{}<link name=\"link2\"/>{}", &text[..start], &text[end..]);
    assert_names(
        &from_urdf_str(&no_inertial).unwrap_err(),
        "link2",
        "inertial",
        "no <inertial>",
    );

    // A zero joint axis, a bad mass, a link named twice, an undefined child.
    let zero_axis = urdf_3dof().replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1);
    assert_names(
        &from_urdf_str(&zero_axis).unwrap_err(),
        "joint1",
        "axis",
        "zero",
    );
    let bad_mass = urdf_3dof().replacen("<mass value=\"10\"/>", "<mass value=\"-10\"/>", 1);
    assert_names(
        &from_urdf_str(&bad_mass).unwrap_err(),
        "link2",
        "mass",
        "positive",
    );
    let bad_inertia = urdf_3dof().replacen("ixx=\"10\"", "ixx=\"40\"", 1);
    assert_names(
        &from_urdf_str(&bad_inertia).unwrap_err(),
        "object",
        "inertia",
        "triangle",
    );
    let undefined = urdf_3dof().replacen("<child link=\"link3\"/>", "<child link=\"link9\"/>", 1);
    assert_names(
        &from_urdf_str(&undefined).unwrap_err(),
        "joint3",
        "child",
        "not defined",
    );
}

#[test]
fn garbage_is_an_error_not_a_panic() {
    let junk: Vec<String> = vec![
        String::new(),
        " \n\t ".into(),
        "garbage".into(),
        "[[[".into(),
        "name = ".into(),
        "\u{0}\u{1}\u{7f}\u{fffd}".into(),
        "<robot".into(),
        "<robot name=\"r\"></robot>".into(),
        "<robot name=\"r\"><link name=\"a\"/></robot>".into(),
        "<?xml version=\"1.0\"?><robot><joint name=\"j\" type=\"revolute\"/></robot>".into(),
        "<robot><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\">\
         <parent link=\"a\"/><child link=\"b\"/></joint><joint name=\"k\" type=\"fixed\">\
         <parent link=\"b\"/><child link=\"a\"/></joint></robot>"
            .into(),
        "<robot><link name=\"a\"><inertial><mass value=\"x\"/></inertial></link></robot>".into(),
        "{\"name\": 1}".into(),
        to_toml_string(&preset(ScenarioPreset::Paper3Dof))[..200].to_string(),
        urdf_3dof()[..300].to_string(),
    ];
    for text in &junk {
        assert!(from_toml_str(text).is_err(), "toml accepted {text:?}");
        assert!(from_urdf_str(text).is_err(), "urdf accepted {text:?}");
    }

    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let e = load_model(&missing).unwrap_err();
    assert!(e.body.contains("nope.toml") && e.field == "file", "{e}");
    for name in ["empty.toml", "empty.urdf", "empty.URDF", "empty"] {
        let path = dir.path().join(name);
        std::fs::write(&path, "").unwrap();
        let e = load_model(&path).unwrap_err();
        assert!(e.body.contains(name), "{name}: {e}");
    }
    let binary = dir.path().join("binary.toml");
    std::fs::write(&binary, [0xff_u8, 0xfe, 0x00, 0x12]).unwrap();
    assert!(
        load_model(&binary)
            .unwrap_err()
            .body
            .contains("binary.toml")
    );
    // A syntax error in a file names the file and the table.
    let bad = dir.path().join("bad.toml");
    let text =
        to_toml_string(&preset(ScenarioPreset::Paper3Dof)).replacen("mass = 5.0", "mass = [", 1);
    std::fs::write(&bad, text).unwrap();
    let e = load_model(&bad).unwrap_err();
    assert!(e.body.contains("bad.toml"), "{e}");
    // The extension decides the format.
    let as_urdf = dir.path().join("model.urdf");
    std::fs::write(&as_urdf, to_toml_string(&preset(ScenarioPreset::Paper3Dof))).unwrap();
    assert!(load_model(&as_urdf).is_err());
    let as_toml = dir.path().join("model.robot");
    std::fs::write(&as_toml, to_toml_string(&preset(ScenarioPreset::Paper3Dof))).unwrap();
    assert_eq!(
        load_model(&as_toml).unwrap(),
        preset(ScenarioPreset::Paper3Dof)
    );
}

// ---- JSON Schema -------------------------------------------------------------------------

fn schema() -> Value {
    let text = std::fs::read_to_string(root().join("schemas/model.schema.json")).unwrap();
    serde_json::from_str(&text).expect("schemas/model.schema.json is not valid JSON")
}

fn resolve<'a>(s: &'a Value, root: &'a Value) -> &'a Value {
    match s.get("$ref").and_then(Value::as_str) {
        Some(r) => {
            let name = r
                .strip_prefix("#/$defs/")
                .unwrap_or_else(|| panic!("unsupported $ref {r}"));
            &root["$defs"][name]
        }
        None => s,
    }
}

/// A small structural validator: type, const, exclusiveMinimum, properties, required,
/// additionalProperties false, items, minItems, maxItems. With `exact`, every schema
/// property must also be present in the instance (the written presets carry every field).
fn check(inst: &Value, s: &Value, root: &Value, path: &str, exact: bool, errs: &mut Vec<String>) {
    let s = resolve(s, root);
    let ty = s["type"]
        .as_str()
        .unwrap_or_else(|| panic!("{path}: schema has no type"));
    let ok = match ty {
        "object" => inst.is_object(),
        "array" => inst.is_array(),
        "string" => inst.is_string(),
        "number" => inst.is_number(),
        "integer" => inst.is_i64() || inst.is_u64(),
        other => panic!("{path}: unexpected type {other}"),
    };
    if !ok {
        errs.push(format!("{path}: expected {ty}, got {inst}"));
        return;
    }
    if let Some(c) = s.get("const")
        && c != inst
    {
        errs.push(format!("{path}: expected {c}, got {inst}"));
    }
    let min = s.get("exclusiveMinimum").and_then(Value::as_f64);
    if let (Some(min), Some(x)) = (min, inst.as_f64())
        && x <= min
    {
        errs.push(format!("{path}: {x} is not above {min}"));
    }
    if let Some(obj) = inst.as_object() {
        let props = s["properties"]
            .as_object()
            .unwrap_or_else(|| panic!("{path}: no properties"));
        assert_eq!(
            s["additionalProperties"],
            Value::Bool(false),
            "{path}: additionalProperties"
        );
        for (k, v) in obj {
            match props.get(k) {
                Some(ps) => check(v, ps, root, &format!("{path}.{k}"), exact, errs),
                None => errs.push(format!("{path}: field {k} is not in the schema")),
            }
        }
        for r in s["required"].as_array().into_iter().flatten() {
            let r = r.as_str().unwrap();
            assert!(
                props.contains_key(r),
                "{path}: required {r} is not a property"
            );
            if !obj.contains_key(r) {
                errs.push(format!("{path}: required field {r} is missing"));
            }
        }
        if exact {
            // The general chain's keys are written only when a model has them (the
            // vendor model's document checks them below).
            for k in props
                .keys()
                .filter(|k| !GENERAL_CHAIN_KEYS.contains(&k.as_str()))
            {
                if !obj.contains_key(k) {
                    errs.push(format!(
                        "{path}: schema property {k} is not written by Rust"
                    ));
                }
            }
        }
    }
    if let Some(arr) = inst.as_array() {
        let n = arr.len() as u64;
        if s.get("minItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| n < m)
        {
            errs.push(format!("{path}: too few items"));
        }
        if s.get("maxItems")
            .and_then(Value::as_u64)
            .is_some_and(|m| n > m)
        {
            errs.push(format!("{path}: too many items"));
        }
        for (i, v) in arr.iter().enumerate() {
            check(v, &s["items"], root, &format!("{path}[{i}]"), exact, errs);
        }
    }
}

/// Schema keys that only general chains write (origin rotations, named frames).
const GENERAL_CHAIN_KEYS: [&str; 2] = ["origin_rpy", "frames"];

/// The Panda on a spacecraft, read from its vendor URDF.
fn panda() -> RobotModel {
    let options = LoadOptions {
        object_link: Some("object".into()),
        ..Default::default()
    };
    load_model_with(
        &root().join("recordings/models/panda-spacecraft.urdf"),
        &options,
    )
    .unwrap()
    .model
}

fn preset_json(p: ScenarioPreset) -> Value {
    let table: toml::Table = toml::from_str(&to_toml_string(&preset(p))).unwrap();
    serde_json::to_value(table).unwrap()
}

#[test]
fn schema_matches_the_rust_structs() {
    let root = schema();
    assert_eq!(
        root["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    for p in PRESETS {
        let inst = preset_json(p);
        // Every field written is in the schema, every schema field is written, types agree.
        let mut errs = Vec::new();
        check(&inst, &root, &root, "$", true, &mut errs);
        assert!(errs.is_empty(), "{}: {errs:#?}", p.name());
        // The serde form of ModelFile is the same document.
        let serde_form = serde_json::to_value(ModelFile::from_model(&preset(p))).unwrap();
        assert_eq!(serde_form, inst);
    }

    // A general chain writes the optional keys, and they are in the schema.
    let m = panda();
    let table: toml::Table = toml::from_str(&to_toml_string(&m)).unwrap();
    let inst = serde_json::to_value(table).unwrap();
    let mut errs = Vec::new();
    check(&inst, &root, &root, "$", false, &mut errs);
    assert!(errs.is_empty(), "panda: {errs:#?}");
    assert!(inst["links"][1].get("origin_rpy").is_some(), "{inst}");
    assert!(!inst["frames"].as_array().unwrap().is_empty(), "{inst}");
    assert_eq!(
        serde_json::to_value(ModelFile::from_model(&m)).unwrap(),
        inst
    );

    // The validator is not vacuous: an unknown field fails it.
    let mut inst = preset_json(ScenarioPreset::Paper3Dof);
    inst["links"][0]["colour"] = Value::from(1);
    let mut errs = Vec::new();
    check(&inst, &root, &root, "$", false, &mut errs);
    assert_eq!(errs.len(), 1, "{errs:?}");

    // `required` in the schema is exactly what the Rust reader requires: remove each field
    // in turn; the reader must refuse exactly the fields the schema lists as required.
    let base = preset_json(ScenarioPreset::Paper3Dof);
    let mut paths: Vec<Vec<String>> = Vec::new();
    collect_paths(&base, &mut Vec::new(), &mut paths);
    for path in paths {
        let mut inst = base.clone();
        let parent =
            path[..path.len() - 1]
                .iter()
                .fold(&mut inst, |v, k| match k.parse::<usize>() {
                    Ok(i) => &mut v[i],
                    Err(_) => &mut v[k.as_str()],
                });
        parent
            .as_object_mut()
            .unwrap()
            .remove(&path[path.len() - 1]);
        let table: toml::Table = serde_json::from_value(inst.clone()).unwrap();
        let rust_ok = parse_model_file(&toml::to_string(&table).unwrap()).is_ok();
        let mut errs = Vec::new();
        check(&inst, &root, &root, "$", false, &mut errs);
        assert_eq!(
            rust_ok,
            errs.is_empty(),
            "removing {path:?}: schema says {errs:?}"
        );
    }
}

/// Paths of every object member (array indices as numbers).
fn collect_paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                out.push(prefix.clone());
                collect_paths(x, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(i.to_string());
                collect_paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}
