//! The two scenarios of the paper (Tables 1 and 2) as robot models (docs/design.md section 5).

use super::{Body, Link, Object, RobotModel};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// A built-in robot model: the simulator's scenario presets (identification's named
/// configurations are [`crate::identify::Preset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioPreset {
    /// Table 1: 1000 kg spacecraft, 3-DOF arm (axes z, y, x), 100 kg object.
    Paper3Dof,
    /// Table 2: 1606 kg spacecraft, 7-DOF arm (axes z, y, z, y, z, y, z), 500 kg object.
    Paper7Dof,
}

impl ScenarioPreset {
    /// Looks a preset up by its CLI name (`paper-3dof`, `paper-7dof`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "paper-3dof" => Some(Self::Paper3Dof),
            "paper-7dof" => Some(Self::Paper7Dof),
            _ => None,
        }
    }

    /// The preset's CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper3Dof => "paper-3dof",
            Self::Paper7Dof => "paper-7dof",
        }
    }
}

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

/// Inertia from principal entries and products `(Ixy, Ixz, Iyz)`.
fn inertia(d: [f64; 3], p: [f64; 3]) -> Matrix3<f64> {
    Matrix3::new(d[0], p[0], p[1], p[0], d[1], p[2], p[1], p[2], d[2])
}

fn body(name: &str, mass: f64, a: Vector3<f64>, b: Vector3<f64>, i: Matrix3<f64>) -> Body {
    Body {
        name: name.to_string(),
        mass,
        inertia: i,
        a,
        b,
    }
}

fn link(i: usize, axis: Vector3<f64>, body: Body) -> Link {
    Link::new(&format!("joint{i}"), Unit::new_normalize(axis), body)
}

/// The true model of a preset.
pub fn preset(p: ScenarioPreset) -> RobotModel {
    match p {
        ScenarioPreset::Paper3Dof => paper_3dof(),
        ScenarioPreset::Paper7Dof => paper_7dof(),
    }
}

fn paper_3dof() -> RobotModel {
    let x = v(1.0, 0.0, 0.0);
    let y = v(0.0, 1.0, 0.0);
    let z = v(0.0, 0.0, 1.0);
    let ab = v(0.2, 0.0, 0.0);
    RobotModel {
        name: "paper-3dof".into(),
        base: body(
            "spacecraft",
            1000.0,
            v(0.0, 0.0, 0.0),
            x,
            inertia([1000.0, 1000.0, 500.0], [0.0; 3]),
        ),
        links: vec![
            link(
                1,
                z,
                body("link1", 5.0, ab, ab, inertia([0.1, 0.1, 0.05], [0.0; 3])),
            ),
            link(
                2,
                y,
                body("link2", 10.0, ab, ab, inertia([0.1, 0.2, 0.2], [0.0; 3])),
            ),
            link(
                3,
                x,
                body("link3", 5.0, ab, ab, inertia([0.1, 0.1, 0.05], [0.0; 3])),
            ),
        ],
        object: Object {
            name: "object".into(),
            mass: 100.0,
            a: v(0.5, 0.0, 0.0),
            inertia: inertia([10.0, 20.0, 10.0], [0.0; 3]),
            grasp_rotation: Rotation3::identity(),
        },
        frames: Vec::new(),
    }
}

fn paper_7dof() -> RobotModel {
    let y = v(0.0, 1.0, 0.0);
    let z = v(0.0, 0.0, 1.0);
    let small = inertia([0.028, 0.028, 0.0116], [0.00044, 0.0, 0.0]);
    let long = inertia([5.96, 5.96, 0.609], [0.0, 0.0, 0.2537]);
    RobotModel {
        name: "paper-7dof".into(),
        base: body(
            "spacecraft",
            1606.0,
            v(0.0, 0.0, 0.043),
            v(0.135, 0.0, 0.0),
            inertia([905.0, 2340.0, 2550.0], [0.0; 3]),
        ),
        links: vec![
            link(
                1,
                z,
                body("link1", 6.75, v(0.0, 0.0, 0.043), v(0.135, 0.0, 0.0), small),
            ),
            link(
                2,
                y,
                body("link2", 6.75, v(0.0, 0.0, 0.032), v(0.135, 0.0, 0.0), small),
            ),
            link(
                3,
                z,
                body(
                    "link3",
                    16.5,
                    v(0.0, 0.891, 0.041),
                    v(0.0, 0.891, 0.139),
                    long,
                ),
            ),
            link(
                4,
                y,
                body(
                    "link4",
                    16.5,
                    v(0.891, 0.0, 0.041),
                    v(0.891, 0.0, 0.139),
                    long,
                ),
            ),
            link(
                5,
                z,
                body("link5", 6.75, v(0.0, 0.0, 0.041), v(0.0, 0.0, 0.139), small),
            ),
            link(
                6,
                y,
                body("link6", 6.75, v(0.0, 0.0, 0.05), v(0.0, 0.0, 0.135), small),
            ),
            link(
                7,
                z,
                body(
                    "link7",
                    6.57,
                    v(0.0, 0.0, 0.045),
                    v(0.0, 0.08, 0.0),
                    inertia([0.0085, 0.0055, 0.01], [0.0; 3]),
                ),
            ),
        ],
        object: Object {
            name: "object".into(),
            mass: 500.0,
            a: v(0.0, -0.25, 0.0),
            inertia: inertia([100.0, 200.0, 200.0], [0.0; 3]),
            grasp_rotation: Rotation3::identity(),
        },
        frames: Vec::new(),
    }
}
