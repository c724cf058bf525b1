//! TOML model files (format: `schemas/model.schema.json`, described in `schemas/README.md`).
//!
//! A model file is a TOML document with a top-level `name` and `format_version = 1`, a
//! `[base]` table (the spacecraft), one `[[links]]` table per joint in chain order, an
//! `[object]` table and optional `[[frames]]` (named frames fixed to a body). All
//! quantities are SI: kg, m, kg m^2, rad. Every body's constants are in its own frame; a
//! joint's optional `origin_rpy` turns the previous body's frame into the joint frame, in
//! which its axis is given (docs/design.md section 2).
//! Inertia entries are the tensor's matrix entries about the centre of mass (the products
//! `ixy`, `ixz`, `iyz` are the off-diagonal matrix entries, as in URDF), default 0.
//!
//! Reading parses the document, converts it and runs [`RobotModel::validate`]; every error is
//! a [`ModelError`] naming the body and field. A TOML syntax or type error names the table
//! (e.g. `[base]`, `[[links]] #2`, or `top level`) as its body, the key as its field when it
//! can be located, and carries the toml crate's message with line and column as its reason.

use super::{
    Body, FrameBody, Link, ModelError, NamedFrame, Object, Placement, RobotModel, joint_axis,
};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// The model file format version this reader understands and this writer produces.
pub const MODEL_FORMAT_VERSION: u32 = 1;

/// The TOML document form of a [`RobotModel`] (one to one with `schemas/model.schema.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Model name.
    pub name: String,
    /// Format version, must be [`MODEL_FORMAT_VERSION`].
    pub format_version: u32,
    /// Body 0, the spacecraft.
    pub base: BodyTable,
    /// Links 1..n in chain order, each with the joint that drives it.
    pub links: Vec<LinkTable>,
    /// The grasped object.
    pub object: ObjectTable,
    /// Named frames fixed to a body (`[[frames]]`), default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<FrameTable>,
}

/// One `[[frames]]` table: a named frame fixed to a body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameTable {
    /// Frame name.
    pub name: String,
    /// Name of the body it is fixed to (the spacecraft, a link or the object).
    pub body: String,
    /// The frame's origin in the body's frame, m.
    pub xyz: [f64; 3],
    /// Its rotation (frame -> body frame) as URDF roll, pitch, yaw, rad. Default zeros.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// Inertia tensor about a body's centre of mass, in the body frame, kg m^2. The products are
/// the tensor's off-diagonal matrix entries (URDF convention) and default to 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaTable {
    /// Matrix entry (x, x), kg m^2.
    pub ixx: f64,
    /// Matrix entry (y, y), kg m^2.
    pub iyy: f64,
    /// Matrix entry (z, z), kg m^2.
    pub izz: f64,
    /// Matrix entry (x, y), kg m^2.
    #[serde(default)]
    pub ixy: f64,
    /// Matrix entry (x, z), kg m^2.
    #[serde(default)]
    pub ixz: f64,
    /// Matrix entry (y, z), kg m^2.
    #[serde(default)]
    pub iyz: f64,
}

/// The `[base]` table: the spacecraft (body 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyTable {
    /// Body name.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// `^0 a_0`: from the pose origin `p_0` to the centre of mass, base frame, m.
    pub a: [f64; 3],
    /// `^0 b_0`: from the centre of mass to joint 1, base frame, m.
    pub b: [f64; 3],
    /// Inertia about the centre of mass, base frame, kg m^2.
    pub inertia: InertiaTable,
}

/// One `[[links]]` table: joint `i` and the link `i` it drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkTable {
    /// Joint name, as in `sensor_msgs/JointState`.
    pub joint: String,
    /// Joint origin rotation `^{i-1}R_o,i` (joint frame -> frame of body `i-1`) as URDF roll,
    /// pitch, yaw (`R = Rz(yaw) Ry(pitch) Rx(roll)`), rad. Default none (identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin_rpy: Option<[f64; 3]>,
    /// Joint axis `k_i` in the joint frame (body `i-1`'s frame turned by `origin_rpy`;
    /// normalised on reading; must be non-zero).
    pub axis: [f64; 3],
    /// Link name.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// `^i a_i`: from joint `i` to the centre of mass, link frame, m.
    pub a: [f64; 3],
    /// `^i b_i`: from the centre of mass to joint `i+1` (last link: the grasp point), link
    /// frame, m.
    pub b: [f64; 3],
    /// Inertia about the centre of mass, link frame, kg m^2.
    pub inertia: InertiaTable,
}

/// The `[object]` table: the grasped object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectTable {
    /// Object name.
    pub name: String,
    /// Mass `m_U`, kg.
    pub mass: f64,
    /// `^U a_U`: from the grasp point to the centre of mass, object frame, m.
    pub a: [f64; 3],
    /// Inertia about the centre of mass, object frame, kg m^2.
    pub inertia: InertiaTable,
    /// Grasp rotation `R_nU` (object frame to last link frame) as URDF roll, pitch, yaw
    /// (`R = Rz(yaw) Ry(pitch) Rx(roll)`), rad. Default zeros (identity).
    #[serde(default)]
    pub grasp_rpy: [f64; 3],
}

impl InertiaTable {
    /// The symmetric tensor, kg m^2.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.ixx, self.ixy, self.ixz, self.ixy, self.iyy, self.iyz, self.ixz, self.iyz,
            self.izz,
        )
    }

    /// The table of a tensor (upper triangle; the tensor is assumed symmetric), kg m^2.
    pub fn from_matrix(i: &Matrix3<f64>) -> Self {
        Self {
            ixx: i[(0, 0)],
            iyy: i[(1, 1)],
            izz: i[(2, 2)],
            ixy: i[(0, 1)],
            ixz: i[(0, 2)],
            iyz: i[(1, 2)],
        }
    }
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl BodyTable {
    fn from_body(b: &Body) -> Self {
        Self {
            name: b.name.clone(),
            mass: b.mass,
            a: arr(&b.a),
            b: arr(&b.b),
            inertia: InertiaTable::from_matrix(&b.inertia),
        }
    }

    fn to_body(&self) -> Body {
        Body {
            name: self.name.clone(),
            mass: self.mass,
            inertia: self.inertia.matrix(),
            a: Vector3::from(self.a),
            b: Vector3::from(self.b),
        }
    }
}

impl ModelFile {
    /// The document form of a model (the grasp rotation becomes roll, pitch, yaw).
    pub fn from_model(m: &RobotModel) -> Self {
        Self {
            name: m.name.clone(),
            format_version: MODEL_FORMAT_VERSION,
            base: BodyTable::from_body(&m.base),
            links: m
                .links
                .iter()
                .map(|l| LinkTable {
                    joint: l.joint_name.clone(),
                    origin_rpy: l
                        .origin_matrix()
                        .map(|_| rotation_to_rpy(&l.origin_rotation)),
                    axis: arr(&l.axis),
                    name: l.body.name.clone(),
                    mass: l.body.mass,
                    a: arr(&l.body.a),
                    b: arr(&l.body.b),
                    inertia: InertiaTable::from_matrix(&l.body.inertia),
                })
                .collect(),
            object: ObjectTable {
                name: m.object.name.clone(),
                mass: m.object.mass,
                a: arr(&m.object.a),
                inertia: InertiaTable::from_matrix(&m.object.inertia),
                grasp_rpy: rotation_to_rpy(&m.object.grasp_rotation),
            },
            frames: m
                .frames
                .iter()
                .map(|f| FrameTable {
                    name: f.name.clone(),
                    body: match f.body {
                        FrameBody::Chain(i) => m.body(i).name.clone(),
                        FrameBody::Object => m.object.name.clone(),
                    },
                    xyz: arr(&f.placement.translation),
                    rpy: rotation_to_rpy(&f.placement.rotation),
                })
                .collect(),
        }
    }

    /// Converts the document to a model and validates it ([`RobotModel::validate`], plus
    /// the format version and distinct body names).
    pub fn to_model(&self) -> Result<RobotModel, ModelError> {
        if self.format_version != MODEL_FORMAT_VERSION {
            return Err(ModelError::new(
                "top level",
                "format_version",
                format!(
                    "unsupported format_version {}: this reader knows {MODEL_FORMAT_VERSION}",
                    self.format_version
                ),
            ));
        }
        let mut links = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let body = BodyTable {
                name: l.name.clone(),
                mass: l.mass,
                a: l.a,
                b: l.b,
                inertia: l.inertia,
            }
            .to_body();
            let origin_rotation = match l.origin_rpy {
                None => Rotation3::identity(),
                Some(rpy) => rpy_rotation(&l.name, "origin_rpy", &rpy)?,
            };
            links.push(Link {
                joint_name: l.joint.clone(),
                origin_rotation,
                axis: unit_axis(&l.name, Vector3::from(l.axis))?,
                body,
            });
        }
        let o = &self.object;
        if !o.grasp_rpy.iter().all(|x| x.is_finite()) {
            return Err(ModelError::new(
                &o.name,
                "grasp_rpy",
                "has a non-finite entry",
            ));
        }
        let [roll, pitch, yaw] = o.grasp_rpy;
        let model = RobotModel {
            name: self.name.clone(),
            base: self.base.to_body(),
            links,
            object: Object {
                name: o.name.clone(),
                mass: o.mass,
                a: Vector3::from(o.a),
                inertia: o.inertia.matrix(),
                grasp_rotation: Rotation3::from_euler_angles(roll, pitch, yaw),
            },
            frames: Vec::new(),
        };
        let mut model = model;
        for f in &self.frames {
            let body = if f.body == model.object.name {
                FrameBody::Object
            } else {
                match (0..=model.dof()).find(|&i| model.body(i).name == f.body) {
                    Some(i) => FrameBody::Chain(i),
                    None => {
                        return Err(ModelError::new(
                            &f.name,
                            "body",
                            format!("no body is named '{}'", f.body),
                        ));
                    }
                }
            };
            if !f.xyz.iter().all(|x| x.is_finite()) {
                return Err(ModelError::new(&f.name, "xyz", "has a non-finite entry"));
            }
            model.frames.push(NamedFrame {
                name: f.name.clone(),
                body,
                placement: Placement {
                    rotation: rpy_rotation(&f.name, "rpy", &f.rpy)?,
                    translation: Vector3::from(f.xyz),
                },
            });
        }
        model.validate()?;
        check_distinct_names(&model)?;
        Ok(model)
    }
}

/// The rotation of URDF roll, pitch, yaw `rpy` (rad): exactly the identity for zeros; an
/// error naming `body`.`field` for a non-finite entry.
pub(super) fn rpy_rotation(
    body: &str,
    field: &str,
    rpy: &[f64; 3],
) -> Result<Rotation3<f64>, ModelError> {
    if !rpy.iter().all(|x| x.is_finite()) {
        return Err(ModelError::new(body, field, "has a non-finite entry"));
    }
    if rpy.iter().all(|&x| x == 0.0) {
        return Ok(Rotation3::identity());
    }
    Ok(Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]))
}

/// Errors if two bodies (spacecraft, links, object) share a name: messages name bodies.
pub(super) fn check_distinct_names(m: &RobotModel) -> Result<(), ModelError> {
    let mut names: Vec<&str> = vec![&m.base.name];
    names.extend(m.links.iter().map(|l| l.body.name.as_str()));
    names.push(&m.object.name);
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(ModelError::new(
                n,
                "name",
                format!("body name '{n}' is used twice"),
            ));
        }
    }
    Ok(())
}

/// A unit joint axis from file values: errors as [`joint_axis`]; a vector that is already
/// unit to within 4 ulp is kept as written, so that written models read back bit for bit.
pub(super) fn unit_axis(body: &str, v: Vector3<f64>) -> Result<Unit<Vector3<f64>>, ModelError> {
    let u = joint_axis(body, v)?;
    if (v.norm() - 1.0).abs() <= 4.0 * f64::EPSILON {
        Ok(Unit::new_unchecked(v))
    } else {
        Ok(u)
    }
}

/// URDF roll, pitch, yaw (rad) of a rotation, chosen (within a few ulp of nalgebra's
/// answer) so that `Rotation3::from_euler_angles` gives the rotation back exactly when
/// possible, else as closely as found.
pub(super) fn rotation_to_rpy(r: &Rotation3<f64>) -> [f64; 3] {
    let (r0, p0, y0) = r.euler_angles();
    // `+ 0.0` turns -0.0 into 0.0, so that the identity is written as zeros.
    let (r0, p0, y0) = (r0 + 0.0, p0 + 0.0, y0 + 0.0);
    let err = |rpy: [f64; 3]| {
        let back = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        (back.matrix() - r.matrix()).abs().max()
    };
    let mut best = [r0, p0, y0];
    let mut best_err = err(best);
    if best_err == 0.0 || !best_err.is_finite() {
        return best;
    }
    let steps = |x: f64| -> [f64; 5] {
        let up = x.next_up();
        let down = x.next_down();
        [x, up, down, up.next_up(), down.next_down()]
    };
    for r in steps(r0) {
        for p in steps(p0) {
            for y in steps(y0) {
                let e = err([r, p, y]);
                if e < best_err {
                    best = [r, p, y];
                    best_err = e;
                    if e == 0.0 {
                        return best;
                    }
                }
            }
        }
    }
    best
}

/// Where a TOML error is, at byte `pos` of the text.
struct Location {
    /// Path of the table the position is in (a header belongs to its own table).
    table: String,
    /// For a position on a table header: the path of the table that holds the header's key.
    header_parent: Option<String>,
    /// The key at or just before the position, if one is found.
    key: Option<String>,
}

fn locate(text: &str, pos: usize) -> Location {
    let mut table = "top level".to_string();
    let mut counts: Vec<(String, usize)> = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let mut header_name = None;
        if let Some(rest) = t.strip_prefix("[[") {
            let name = rest.split("]]").next().unwrap_or("").trim().to_string();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 1));
                    1
                }
            };
            table = format!("[[{name}]] #{n}");
            header_name = Some(name);
        } else if let Some(rest) = t.strip_prefix('[') {
            let name = rest.split(']').next().unwrap_or("").trim().to_string();
            table = format!("[{name}]");
            header_name = Some(name);
        }
        if pos < offset + line.len() {
            let (header_parent, key) = match header_name {
                Some(name) => {
                    let (parent, key) = match name.rsplit_once('.') {
                        Some((parent, key)) => (format!("[{}]", parent.trim()), key.trim()),
                        None => ("top level".to_string(), name.as_str()),
                    };
                    (Some(parent), Some(key.to_string()))
                }
                None => (None, key_near(line, pos - offset)),
            };
            return Location {
                table,
                header_parent,
                key,
            };
        }
        offset += line.len();
    }
    Location {
        table,
        header_parent: None,
        key: None,
    }
}

fn is_key_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// The key at or before column `col` of `line` (`outer.inner` inside an inline table).
fn key_near(line: &str, col: usize) -> Option<String> {
    if !line.is_char_boundary(col) {
        return None;
    }
    let rest = &line[col..];
    let here: String = rest.chars().take_while(|&c| is_key_char(c)).collect();
    let (key, key_pos) = if !here.is_empty() && rest[here.len()..].trim_start().starts_with('=') {
        (here, col)
    } else {
        let prefix = &line[..col];
        let eq = prefix.rfind('=')?;
        let before = prefix[..eq].trim_end();
        let start = before
            .char_indices()
            .rev()
            .take_while(|&(_, c)| is_key_char(c))
            .last()
            .map(|(i, _)| i)?;
        (before[start..].to_string(), start)
    };
    let prefix = &line[..key_pos];
    let depth = prefix.matches('{').count() as i64 - prefix.matches('}').count() as i64;
    if depth > 0 {
        let outer: String = line
            .trim_start()
            .chars()
            .take_while(|&c| is_key_char(c))
            .collect();
        if !outer.is_empty() && outer != key {
            return Some(format!("{outer}.{key}"));
        }
    }
    Some(key)
}

/// The field a toml message names (`missing field `x``, `unknown field `x``).
fn field_in_message(msg: &str) -> Option<String> {
    for pat in [
        "missing field `",
        "unknown field `",
        "duplicate key `",
        "duplicate field `",
    ] {
        if let Some(i) = msg.find(pat) {
            let rest = &msg[i + pat.len()..];
            return rest.split('`').next().map(str::to_string);
        }
    }
    None
}

fn toml_error(text: &str, e: &toml::de::Error) -> ModelError {
    let msg = e.message();
    let loc = match e.span() {
        Some(span) if span.start < text.len() => locate(text, span.start),
        _ => Location {
            table: "top level".to_string(),
            header_parent: None,
            key: None,
        },
    };
    let named = field_in_message(msg);
    // On a header, a missing field belongs to the header's table; anything else (an unknown
    // table, a table where a value belongs) to the table that holds the header's key.
    let (table, key) = match loc.header_parent {
        Some(_) if msg.contains("missing field") => (loc.table, None),
        Some(parent) => (parent, loc.key),
        None => (loc.table, loc.key),
    };
    let field = match (key, named) {
        (Some(k), Some(n)) if k == n || k.ends_with(&format!(".{n}")) => k,
        (_, Some(n)) => n,
        (Some(k), None) => k,
        (None, None) => "toml".to_string(),
    };
    ModelError::new(&table, &field, e.to_string().trim_end())
}

/// Only the version, read first so that a newer file gets a clear message.
#[derive(Deserialize)]
struct VersionProbe {
    format_version: Option<toml::Value>,
}

/// Parses a TOML model document into its table form, without converting or validating.
pub fn parse_model_file(text: &str) -> Result<ModelFile, ModelError> {
    if text.trim().is_empty() {
        return Err(ModelError::new(
            "top level",
            "toml",
            "the document is empty",
        ));
    }
    let probe: VersionProbe = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
    match probe.format_version {
        None => {
            return Err(ModelError::new(
                "top level",
                "format_version",
                format!("is missing (this reader knows format_version = {MODEL_FORMAT_VERSION})"),
            ));
        }
        Some(toml::Value::Integer(v)) if v == i64::from(MODEL_FORMAT_VERSION) => {}
        Some(v) => {
            return Err(ModelError::new(
                "top level",
                "format_version",
                format!("unsupported format_version {v}: this reader knows {MODEL_FORMAT_VERSION}"),
            ));
        }
    }
    toml::from_str(text).map_err(|e| toml_error(text, &e))
}

/// Parses and validates a TOML model (SI units; see the module docs for the format).
pub fn from_toml_str(text: &str) -> Result<RobotModel, ModelError> {
    parse_model_file(text)?.to_model()
}

fn fmt_f64(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        // Debug prints the shortest representation that round-trips, always with a `.` or
        // an exponent, which TOML reads as a float.
        format!("{x:?}")
    }
}

fn fmt_vec(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", fmt_f64(v[0]), fmt_f64(v[1]), fmt_f64(v[2]))
}

fn fmt_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn fmt_inertia(i: &InertiaTable) -> String {
    format!(
        "{{ ixx = {}, iyy = {}, izz = {}, ixy = {}, ixz = {}, iyz = {} }}",
        fmt_f64(i.ixx),
        fmt_f64(i.iyy),
        fmt_f64(i.izz),
        fmt_f64(i.ixy),
        fmt_f64(i.ixz),
        fmt_f64(i.iyz)
    )
}

/// Writes a model as TOML that [`from_toml_str`] reads back exactly: every number is printed
/// in its shortest round-trip form; the grasp rotation goes through roll, pitch, yaw, which
/// reproduce it exactly where a nearby angle triple does (always for the identity), else to
/// about 1e-16.
pub fn to_toml_string(model: &RobotModel) -> String {
    let f = ModelFile::from_model(model);
    let mut s = String::new();
    let _ = writeln!(s, "# grapple robot model (schemas/model.schema.json).");
    let _ = writeln!(
        s,
        "# SI units: kg, m, kg m^2, rad. Body constants in the body's frame, joint axes in the"
    );
    let _ = writeln!(
        s,
        "# previous body's frame, inertia about the centre of mass."
    );
    let _ = writeln!(s, "name = {}", fmt_str(&f.name));
    let _ = writeln!(s, "format_version = {}", f.format_version);
    let _ = writeln!(s, "\n[base]");
    let _ = writeln!(s, "name = {}", fmt_str(&f.base.name));
    let _ = writeln!(s, "mass = {}", fmt_f64(f.base.mass));
    let _ = writeln!(s, "a = {}", fmt_vec(&f.base.a));
    let _ = writeln!(s, "b = {}", fmt_vec(&f.base.b));
    let _ = writeln!(s, "inertia = {}", fmt_inertia(&f.base.inertia));
    for l in &f.links {
        let _ = writeln!(s, "\n[[links]]");
        let _ = writeln!(s, "joint = {}", fmt_str(&l.joint));
        if let Some(rpy) = &l.origin_rpy {
            let _ = writeln!(s, "origin_rpy = {}", fmt_vec(rpy));
        }
        let _ = writeln!(s, "axis = {}", fmt_vec(&l.axis));
        let _ = writeln!(s, "name = {}", fmt_str(&l.name));
        let _ = writeln!(s, "mass = {}", fmt_f64(l.mass));
        let _ = writeln!(s, "a = {}", fmt_vec(&l.a));
        let _ = writeln!(s, "b = {}", fmt_vec(&l.b));
        let _ = writeln!(s, "inertia = {}", fmt_inertia(&l.inertia));
    }
    let o = &f.object;
    let _ = writeln!(s, "\n[object]");
    let _ = writeln!(s, "name = {}", fmt_str(&o.name));
    let _ = writeln!(s, "mass = {}", fmt_f64(o.mass));
    let _ = writeln!(s, "a = {}", fmt_vec(&o.a));
    let _ = writeln!(s, "inertia = {}", fmt_inertia(&o.inertia));
    let _ = writeln!(s, "grasp_rpy = {}", fmt_vec(&o.grasp_rpy));
    for fr in &f.frames {
        let _ = writeln!(s, "\n[[frames]]");
        let _ = writeln!(s, "name = {}", fmt_str(&fr.name));
        let _ = writeln!(s, "body = {}", fmt_str(&fr.body));
        let _ = writeln!(s, "xyz = {}", fmt_vec(&fr.xyz));
        let _ = writeln!(s, "rpy = {}", fmt_vec(&fr.rpy));
    }
    s
}

/// Loads a model file with the default options (URDF if the extension is `.urdf`, TOML
/// otherwise; see [`super::load_model_with`]); warnings are dropped.
pub fn load_model(path: &Path) -> Result<RobotModel, ModelError> {
    super::load_model_with(path, &super::LoadOptions::default()).map(|l| l.model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ScenarioPreset, preset};

    #[test]
    fn presets_round_trip_exactly() {
        for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
            let m = preset(p);
            let text = to_toml_string(&m);
            assert_eq!(from_toml_str(&text).unwrap(), m, "{text}");
        }
    }

    #[test]
    fn rotated_grasp_round_trips() {
        let mut m = preset(ScenarioPreset::Paper3Dof);
        m.object.grasp_rotation = Rotation3::from_euler_angles(0.3, -1.1, 2.9);
        let back = from_toml_str(&to_toml_string(&m)).unwrap();
        let d = (back.object.grasp_rotation.matrix() - m.object.grasp_rotation.matrix())
            .abs()
            .max();
        assert!(d <= 1e-15, "{d}");
    }

    #[test]
    fn syntax_errors_name_table_and_key() {
        let text = to_toml_string(&preset(ScenarioPreset::Paper3Dof));
        let bad = text.replacen("mass = 10.0", "mass = \"ten\"", 1);
        let e = from_toml_str(&bad).unwrap_err();
        assert_eq!(
            (e.body.as_str(), e.field.as_str()),
            ("[[links]] #2", "mass"),
            "{e}"
        );
        assert!(e.reason.contains("line"), "{e}");
        let bad = text.replacen("ixz = 0.0", "ixq = 0.0", 1);
        let e = from_toml_str(&bad).unwrap_err();
        assert_eq!(
            (e.body.as_str(), e.field.as_str()),
            ("[base]", "inertia.ixq"),
            "{e}"
        );
        let e = from_toml_str(&text.replacen("[object]", "[objekt]", 1)).unwrap_err();
        assert_eq!(
            (e.body.as_str(), e.field.as_str()),
            ("top level", "objekt"),
            "{e}"
        );
        let e = from_toml_str(&text.replacen("name = \"object\"\n", "", 1)).unwrap_err();
        assert_eq!(
            (e.body.as_str(), e.field.as_str()),
            ("[object]", "name"),
            "{e}"
        );
        let e = from_toml_str(" \n").unwrap_err();
        assert!(e.reason.contains("empty"), "{e}");
    }

    #[test]
    fn integers_are_accepted_for_floats() {
        let text = to_toml_string(&preset(ScenarioPreset::Paper3Dof))
            .replace("mass = 1000.0", "mass = 1000");
        assert_eq!(
            from_toml_str(&text).unwrap(),
            preset(ScenarioPreset::Paper3Dof)
        );
    }
}
