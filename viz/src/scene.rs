//! The 3D scene under `scene/`: spacecraft, links, grasp point, the object's true and
//! estimated centre of mass and inertia ellipsoids, contact-force and wrist-wrench arrows.
//! Logged at a reduced rate (at most one frame per [`SCENE_PERIOD`] of recording time).
//!
//! Arrow scales are chosen once per run so the largest force (torque) of the first
//! [`SCALE_SPAN`] s is about half the robot's size, rounded to 1, 2 or 5 times a power of
//! ten newtons (newton metres) per metre; the scale is in each arrow's label
//! (`contact force, 1 m = 50 N`, in the stack above the grasp point, after the objects'
//! names: [`Stacks::at`]), and an arrow longer than the robot's size is
//! shortened to it. An estimate that is not a physical body has no ellipsoid: a red flag marks its
//! centre of mass instead (`scene/object/{method}/not_physical`).

use super::RerunError;
use super::labels::{LabelBox, Screen, merged_labels};
use super::tracks::{Kind, Track};
use ::rerun::blueprint::components::Eye3DKind;
use ::rerun::components::FillMode;
use ::rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D;
use ::rerun::{
    Arrows3D, Boxes3D, Color, Ellipsoids3D, LineStrips3D, Points3D, Quaternion, RecordingStream,
    ViewCoordinates,
};
use grapple_io::align::AlignedSample;
use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{Method, Parameters};
use grapple_physics::kinematics::{ChainKinematics, forward};
use grapple_physics::model::{RobotModel, inertia_from_vector};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Recording time between two scene frames, s (10 Hz).
pub const SCENE_PERIOD: f64 = 0.1;
/// Recording time whose largest force and torque set the arrow scales, s.
pub const SCALE_SPAN: f64 = 5.0;

/// The arrows: entity path, colour, what they show, and whether a torque (else a force).
const ARROWS: [(&str, [u8; 3], &str, bool); 3] = [
    (
        "scene/forces/contact",
        [240, 70, 70],
        "contact force",
        false,
    ),
    (
        "scene/forces/wrist_force",
        [240, 150, 200],
        "wrist force",
        false,
    ),
    (
        "scene/forces/wrist_torque",
        [170, 110, 240],
        "wrist torque",
        true,
    ),
];

/// Colour of the flag on a non-physical estimate.
const FLAG_COLOR: [u8; 3] = [230, 30, 30];

/// The arrow scale for magnitudes up to `largest` on a robot of size `size` (m): the
/// magnitude per metre, `largest / (size / 2)` rounded up to 1, 2 or 5 times a power of ten
/// (1 when `largest` is 0 or not finite).
pub fn per_metre(largest: f64, size: f64) -> f64 {
    let raw = largest / (0.5 * size.max(1e-3));
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * p)
        .find(|v| *v >= raw * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

/// `1 m = 50 N`-style text of a scale (magnitude per metre, its unit).
fn scale_text(per_m: f64, unit: &str) -> String {
    let decimals = (-per_m.log10().floor()).max(0.0) as usize;
    format!("1 m = {per_m:.decimals$} {unit}")
}

/// Colour of the truth in every view.
pub(super) const TRUTH_COLOR: [u8; 3] = [90, 200, 110];

/// Hues of each method's lanes, one per estimator in configuration order (then again):
/// contact cold (blue, violet, cyan, ...), momentum warm (orange, red, gold, ...), none of
/// them the truth's green or the flag's red, so that the lanes of one method are told apart
/// at a glance (viz/README.md, "Layout").
const LANE_COLORS: [[[u8; 3]; 4]; 2] = [
    [
        [70, 140, 255],
        [190, 110, 255],
        [0, 215, 230],
        [120, 120, 255],
    ],
    [
        [255, 140, 40],
        [255, 80, 150],
        [235, 215, 40],
        [200, 110, 60],
    ],
];

/// Colour of the lane of the `k`-th estimator of method `m`; `k = 0` is the method's colour
/// (the scene's ellipsoid and the identifiability line).
pub fn lane_color(m: Method, k: usize) -> [u8; 3] {
    let row = match m {
        Method::Contact => 0,
        Method::Momentum => 1,
    };
    LANE_COLORS[row][k % 4]
}

/// Line width of the lane drawn `rank`-th in its plot, px: the first widest (4.5, then
/// 2.75, then 1.25), so lanes on the same values still show each colour's edges. The
/// viewer draws a plot's series in the order of their entity paths, so `rank` is the
/// estimator's name's place among the run's (`ls`, `ls-physical`, `rls`), not its place in
/// the configuration.
pub(super) fn lane_width(rank: usize) -> f32 {
    [4.5, 2.75, 1.25][rank.min(2)]
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

/// A viewer point (world frame, m) as a vector, the inverse of [`p3`] up to `f32` rounding.
pub(super) fn v3(p: [f32; 3]) -> Vector3<f64> {
    Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]))
}

fn p3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

/// Semi-axes and axes (object frame) of the uniform solid ellipsoid with this mass and
/// inertia about its centre (a semi-axis is at least 10 % of the largest, so a lamina shows
/// as a disc that stays visible edge-on); `None` when the inertia is not physical.
pub fn inertia_ellipsoid(mass: f64, inertia: &Matrix3<f64>) -> Option<([f64; 3], Matrix3<f64>)> {
    if mass.is_nan() || mass <= 0.0 || !inertia.iter().all(|x| x.is_finite()) {
        return None;
    }
    let e = inertia.symmetric_eigen();
    let l = e.eigenvalues;
    let tol = 1e-9 * l.iter().map(|x| x.abs()).sum::<f64>();
    let mut axes = [0.0; 3];
    for (i, a) in axes.iter_mut().enumerate() {
        let s = l[(i + 1) % 3] + l[(i + 2) % 3] - l[i];
        if s.is_nan() || s < -tol {
            return None;
        }
        *a = (2.5 * s.max(0.0) / mass).sqrt();
    }
    // A lamina (one moment the sum of the other two) still shows, as a thin disc.
    let floor = 0.1 * axes.iter().copied().fold(0.0, f64::max);
    for a in &mut axes {
        *a = a.max(floor);
    }
    let mut v = e.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    Some((axes, v))
}

/// Half sizes of the uniform box with the spacecraft's mass and inertia (principal, base
/// frame diagonal), m, with a floor so a point-like model still shows.
pub fn box_half_sizes(model: &RobotModel) -> [f32; 3] {
    let m = model.base.mass.max(1e-9);
    let d = model.base.inertia.diagonal();
    let mut h = [0.25f32; 3];
    for (i, x) in h.iter_mut().enumerate() {
        let s = d[(i + 1) % 3] + d[(i + 2) % 3] - d[i];
        if s > 0.0 {
            *x = ((1.5 * s / m).sqrt() as f32).max(0.05);
        }
    }
    h
}

/// Scene state: the rate limiter, the latest estimate per method, the buffered rows.
#[derive(Debug)]
pub(super) struct Scene {
    half: [f32; 3],
    last: Option<f64>,
    /// Estimator whose estimate each method shows (none: no estimates shown).
    pub(super) shown: Option<EstimatorKind>,
    /// Its position among the run's estimators (for its lane colour).
    shown_index: usize,
    estimates: Vec<(Method, Parameters)>,
    chain: [Track; 7],
    /// The arrows' labels, in the stack above the grasp point ([`Stacks::at`]).
    arrow_labels: [Track; 3],
    /// The labels of the joints and of the grasp point, merged frame by frame where they
    /// would overlap ([`joint_labels`]).
    joint_labels: Track,
    /// The spacecraft's name, left of its box on screen ([`Stacks::corner`]; on the box's
    /// centre it sat under the arm's first joints, at the corner nearest the eye beside
    /// the arrows' labels).
    base_label: Track,
    /// Per shown object (truth, then methods): its label, colour and com / inertia / flag
    /// tracks.
    objects: Vec<SceneObject>,
    /// Arrow scales (force in N per m, torque in N m per m), fixed after [`SCALE_SPAN`] s.
    per_metre: Option<[f64; 2]>,
    first: Option<f64>,
    /// From the first frame ([`view`]): the camera (eye position and look target, world
    /// frame, m) and the label stack above the grasp point, with the robot's size.
    view: Option<(Eye, Stacks)>,
}

/// One object shown in the scene (the truth or one method's estimate).
#[derive(Debug)]
struct SceneObject {
    key: String,
    /// Its line in the stack of labels above the grasp point ([`Stacks::at`]).
    slot: usize,
    com: Track,
    inertia: Track,
    /// The flag on a non-physical estimate (none for the truth).
    flag: Option<Track>,
    /// Its name, in its line of the label stack.
    label: Track,
    /// `{key}: NOT PHYSICAL`, in line `slot + LABEL_SLOTS - 1` while the flag is up (the
    /// truth, slot 0, has none).
    flag_label: Option<Track>,
}

/// A camera: eye position and look target, world frame, m ([`camera`]).
pub type Eye = ([f32; 3], [f32; 3]);

/// Line of the label stack where the arrows' scales start: after the objects' names and
/// the two not-physical notes.
pub const ARROW_SLOT: usize = LABEL_SLOTS + 2;

/// Lines of the label stack taken by the objects' names (truth and two methods); the
/// not-physical notes take the next ones.
const LABEL_SLOTS: usize = 3;

/// Pixels the label stack is moved right of the grasp point on screen: about half the
/// widest stack label (`contact force, 1 m = 5000 N`, 180 px), so that the stack starts
/// at the grasp point and stays clear of the arm, which reaches it from the spacecraft on
/// the left (centred on it, a 7-dof arm's shoulder label met the arrows' scales).
pub const STACK_SHIFT_PX: f64 = 90.0;

/// Pixels between two lines of a label stack on screen: a label's background is 22 px
/// high (at 8 % of the robot's size, some 22 px, the backgrounds touched).
pub const STACK_LINE_PX: f64 = 28.0;

/// The label stack above the grasp point (where it starts, its line spacing and its shift
/// to the right on screen) and the place of the spacecraft's name, fixed from the first
/// frame ([`view`]).
#[derive(Debug, Clone, Copy)]
pub struct Stacks {
    /// Size of the robot, m ([`robot_size`]).
    pub size: f64,
    /// Height of a line, m (at least [`STACK_LINE_PX`] on screen over the stack).
    pub step: f64,
    /// World vector moving the stack [`STACK_SHIFT_PX`] right on screen, m.
    pub shift: Vector3<f64>,
    /// The grasp point in the first frame (world frame, m): the stack stays there while
    /// the arm moves (following the grasp point, it met the joints' labels when a 7-dof
    /// arm folded).
    pub anchor: Vector3<f64>,
    /// Where the spacecraft's name is from its centre (world frame, m): left on screen by
    /// 1.25 times its box's half diagonal, away from the grasp point the arm reaches on
    /// the right ([`base_corner`]; a corner of the box swings with the spacecraft's
    /// attitude).
    pub corner: Vector3<f64>,
}

impl Stacks {
    /// The stack of a robot of size `size` (m) seen from `eye` in frame `k`; without an
    /// eye, unshifted with a line per 10 % of the size (the corner is set by [`view`]).
    pub fn new(k: &ChainKinematics, size: f64, eye: Option<Eye>) -> Self {
        let Some(eye) = eye else {
            return Self {
                size,
                step: 0.1 * size,
                shift: Vector3::zeros(),
                anchor: k.object.joint,
                corner: Vector3::zeros(),
            };
        };
        let screen = Screen::new(eye.0, eye.1);
        let shift = screen.rightwards(&k.object.joint, STACK_SHIFT_PX);
        // The fewest pixels per metre up over the stack's extent (a quarter of the size
        // to twice that above the grasp point; the view looks down, so they differ along
        // a stack).
        let px = [0.25, 0.5, 0.75, 1.0]
            .map(|f| screen.px_per_metre_up(&(k.object.joint + shift + Vector3::z() * (f * size))))
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        Self {
            size,
            step: if px > 0.0 && px.is_finite() {
                STACK_LINE_PX / px
            } else {
                0.1 * size
            },
            shift,
            anchor: k.object.joint,
            corner: Vector3::zeros(),
        }
    }

    /// Where line `slot` of the stack is: above the first frame's grasp point by a
    /// quarter of the size, one [`Stacks::step`] per line up (the objects' names, their
    /// not-physical notes, then the arrows' scales from [`ARROW_SLOT`]), moved right by
    /// [`Stacks::shift`], so that no two labels overlap however close the points they
    /// name are, and none meets the joints' labels below (a stack below the grasp point
    /// met a vertical arm's shoulder).
    pub fn at(&self, slot: usize) -> [f32; 3] {
        let off = Vector3::z() * (0.25 * self.size + self.step * slot as f64);
        p3(&(self.anchor + off + self.shift))
    }
}

impl Scene {
    /// A scene for `model`, showing `shown` estimator's estimates (the `shown_index`-th of
    /// the run's estimators).
    pub(super) fn new(
        model: &RobotModel,
        shown: Option<EstimatorKind>,
        shown_index: usize,
    ) -> Self {
        let chain = [
            Track::new("scene/spacecraft", Kind::Box),
            Track::new("scene/links", Kind::Strip),
            Track::new("scene/joints", Kind::Points),
            Track::new("scene/grasp", Kind::Points),
            Track::new(ARROWS[0].0, Kind::Arrows),
            Track::new(ARROWS[1].0, Kind::Arrows),
            Track::new(ARROWS[2].0, Kind::Arrows),
        ];
        let arrow_labels = ARROWS.map(|a| Track::new(format!("{}_label", a.0), Kind::Points));
        Self {
            arrow_labels,
            joint_labels: Track::new("scene/joint_labels", Kind::Points),
            base_label: Track::new("scene/spacecraft_label", Kind::Points),
            half: box_half_sizes(model),
            last: None,
            shown,
            shown_index,
            estimates: Vec::new(),
            chain,
            objects: Vec::new(),
            per_metre: None,
            first: None,
            view: None,
        }
    }

    /// Size of the robot, m ([`Stacks::size`], from the first frame; 1 before it).
    fn size(&self) -> f64 {
        self.view.map_or(1.0, |(_, stacks)| stacks.size)
    }

    /// Static data: the 3D view's up axis.
    pub(super) fn send_static(rec: &RecordingStream) -> Result<(), RerunError> {
        rec.log_static("scene", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        Ok(())
    }

    /// Remembers the latest estimate of `method` (shown estimator only).
    pub(super) fn estimate(&mut self, method: Method, estimator: EstimatorKind, p: &Parameters) {
        if Some(estimator) != self.shown {
            return;
        }
        match self.estimates.iter_mut().find(|(m, _)| *m == method) {
            Some(e) => e.1 = *p,
            None => self.estimates.push((method, *p)),
        }
    }

    /// Buffers a frame for `s` if one is due. Samples whose joint count does not match the
    /// model are skipped.
    pub(super) fn sample(
        &mut self,
        rec: &RecordingStream,
        model: &RobotModel,
        truth: Option<&Parameters>,
        s: &AlignedSample,
    ) -> Result<(), RerunError> {
        if self
            .last
            .is_some_and(|l| s.t < l + SCENE_PERIOD * (1.0 - 1e-9))
        {
            return Ok(());
        }
        let n = model.dof();
        if s.joint_position.len() != n || s.joint_velocity.len() != n {
            return Ok(());
        }
        let k = forward(model, &s.base, &s.joint_position, &s.joint_velocity);
        let (eye, stacks) = *self.view.get_or_insert_with(|| view(&k, self.half));
        self.first.get_or_insert(s.t);
        if self.last.is_none() {
            self.statics(rec, model)?;
        }
        self.last = Some(s.t);
        self.chain(s.t, &k, &stacks);
        self.joint_label_row(s.t, model, &k, (eye, &stacks));
        self.wrenches(s.t, &k, s, &stacks);
        let shown = truth
            .map(|t| ("truth".to_string(), TRUTH_COLOR, *t))
            .into_iter()
            .chain(
                self.estimates
                    .iter()
                    .map(|(m, p)| (m.name().to_string(), lane_color(*m, self.shown_index), *p)),
            );
        let shown: Vec<_> = shown.collect();
        for (key, color, p) in shown {
            let i = match self.objects.iter().position(|o| o.key == key) {
                Some(i) => i,
                None => {
                    let slot = self.objects.len();
                    let o = self.new_object(rec, key, color, slot)?;
                    self.objects.push(o);
                    self.objects.len() - 1
                }
            };
            object(s.t, &mut self.objects[i], &k, &p, &stacks);
        }
        if self.per_metre.is_none() && self.first.is_some_and(|f| s.t >= f + SCALE_SPAN) {
            self.fix_scales(rec)?;
        }
        Ok(())
    }

    /// The 3D view's camera once the first frame is known: orbiting a point between the
    /// spacecraft and the object, from the side and above, far enough to see the whole
    /// spacecraft, arm and object ([`camera`]).
    pub(super) fn eye(&self) -> Option<EyeControls3D> {
        let ((position, target), _) = self.view?;
        Some(
            EyeControls3D::new()
                .with_kind(Eye3DKind::Orbital)
                .with_position(position)
                .with_look_target(target)
                .with_eye_up([0.0, 0.0, 1.0]),
        )
    }

    /// The tracks and static styles of a newly shown object, named in line `slot` of the
    /// label stack (its centre of mass and flag carry no label of their own).
    fn new_object(
        &self,
        rec: &RecordingStream,
        key: String,
        color: [u8; 3],
        slot: usize,
    ) -> Result<SceneObject, RerunError> {
        let truth = key == "truth";
        let name = if truth {
            key.clone()
        } else {
            format!("{key} {}", self.shown.map_or("", EstimatorKind::name))
        };
        let dot = |c: [u8; 3], r: f32| {
            Points3D::update_fields()
                .with_radii([r])
                .with_colors([rgb(c)])
        };
        let path = |leaf: &str| format!("scene/object/{key}/{leaf}");
        rec.log_static(path("com"), &dot(color, 0.04))?;
        let e = Ellipsoids3D::update_fields()
            .with_colors([rgb(color)])
            .with_fill_mode(FillMode::MajorWireframe);
        rec.log_static(path("inertia"), &e)?;
        rec.log_static(path("label"), &dot(color, 0.015).with_labels([name]))?;
        let (flag, flag_label) = if truth {
            (None, None)
        } else {
            rec.log_static(path("not_physical"), &dot(FLAG_COLOR, 0.12))?;
            let text = format!("{key}: NOT PHYSICAL");
            rec.log_static(
                path("not_physical_label"),
                &dot(FLAG_COLOR, 0.015).with_labels([text]),
            )?;
            (
                Some(Track::new(path("not_physical"), Kind::Points)),
                Some(Track::new(path("not_physical_label"), Kind::Points)),
            )
        };
        Ok(SceneObject {
            com: Track::new(path("com"), Kind::Points),
            inertia: Track::new(path("inertia"), Kind::Ellipsoid),
            label: Track::new(path("label"), Kind::Points),
            flag,
            flag_label,
            slot,
            key,
        })
    }

    /// Fixes the arrow scales from the frames buffered so far and labels the arrows (in the
    /// stack above the grasp point: the contact and wrist forces start at nearly the same
    /// point and pull opposite ways, so labels on the arrows sat on each other).
    fn fix_scales(&mut self, rec: &RecordingStream) -> Result<(), RerunError> {
        let size = self.size();
        let mut largest = [0.0f64; 2];
        for (t, a) in self.chain[4..].iter().zip(ARROWS) {
            let i = usize::from(a.3);
            largest[i] = largest[i].max(t.max_b());
        }
        let per = largest.map(|l| per_metre(l, size));
        for (path, c, what, torque) in ARROWS {
            let text = if torque {
                scale_text(per[1], "N m")
            } else {
                scale_text(per[0], "N")
            };
            let arrows = Arrows3D::update_fields()
                .with_colors([rgb(c)])
                .with_radii([0.015]);
            rec.log_static(path, &arrows)?;
            let label = Points3D::update_fields()
                .with_radii([0.015])
                .with_colors([rgb(c)])
                .with_labels([format!("{what}, {text}")]);
            rec.log_static(format!("{path}_label"), &label)?;
        }
        self.per_metre = Some(per);
        Ok(())
    }

    /// Sends the buffered frames; the arrows only once their scale is fixed (after
    /// [`SCALE_SPAN`] s, or now when `last`).
    pub(super) fn flush(&mut self, rec: &RecordingStream, last: bool) -> Result<(), RerunError> {
        if last && self.per_metre.is_none() && !self.chain[4].is_empty() {
            self.fix_scales(rec)?;
        }
        let cap = self.size();
        for (i, t) in self.chain.iter_mut().enumerate() {
            if i >= 4 {
                let Some(per) = self.per_metre else { continue };
                let torque = ARROWS[i - 4].3;
                t.scale_b(1.0 / per[usize::from(torque)], cap);
            }
            t.flush(rec)?;
        }
        self.base_label.flush(rec)?;
        self.joint_labels.flush(rec)?;
        if self.per_metre.is_some() {
            for t in &mut self.arrow_labels {
                t.flush(rec)?;
            }
        }
        for o in &mut self.objects {
            o.com.flush(rec)?;
            o.inertia.flush(rec)?;
            o.label.flush(rec)?;
            for f in [&mut o.flag, &mut o.flag_label].into_iter().flatten() {
                f.flush(rec)?;
            }
        }
        Ok(())
    }

    fn chain(&mut self, t: f64, k: &ChainKinematics, stacks: &Stacks) {
        let b0 = &k.bodies[0];
        self.chain[0].row(t, &[p3(&b0.com)], &[], Some(quat(&b0.rotation)));
        self.base_label
            .row(t, &[p3(&base_corner(k, stacks))], &[], None);
        let mut strip = vec![p3(&b0.com)];
        for b in &k.bodies[1..] {
            strip.push(p3(&b.joint));
            strip.push(p3(&b.com));
        }
        strip.push(p3(&k.object.joint));
        self.chain[1].strip(t, strip);
        let joints: Vec<[f32; 3]> = k.bodies[1..].iter().map(|b| p3(&b.joint)).collect();
        self.chain[2].row(t, &joints, &[], None);
        self.chain[3].row(t, &[p3(&k.object.joint)], &[], None);
    }

    /// The joints' and the grasp point's labels of frame `k` at time `t` ([`joint_labels`]).
    fn joint_label_row(
        &mut self,
        t: f64,
        model: &RobotModel,
        k: &ChainKinematics,
        (eye, stacks): (Eye, &Stacks),
    ) {
        let shown = (self.shown.map_or("", EstimatorKind::name), self.shown_index);
        let fixed = fixed_labels(k, stacks, eye, &model.base.name, shown);
        let (at, texts): (Vec<[f32; 3]>, Vec<String>) = joint_labels(model, k, eye, &fixed)
            .into_iter()
            .map(|(p, l)| (p3(&p), l))
            .unzip();
        self.joint_labels.labelled(t, &at, &texts);
    }

    /// What does not move: sizes, colours, names (static, logged with the first frame).
    fn statics(&self, rec: &RecordingStream, model: &RobotModel) -> Result<(), RerunError> {
        // A wireframe, so the arm and the object in front of or behind it stay visible.
        let body = Boxes3D::update_fields()
            .with_half_sizes([self.half])
            .with_colors([rgb(BASE_COLOR)])
            .with_fill_mode(FillMode::MajorWireframe)
            .with_radii([0.01]);
        rec.log_static("scene/spacecraft", &body)?;
        let name = Points3D::update_fields()
            .with_radii([0.02])
            .with_colors([rgb(BASE_COLOR)])
            .with_labels([model.base.name.as_str()]);
        rec.log_static("scene/spacecraft_label", &name)?;
        let links = LineStrips3D::update_fields()
            .with_radii([0.04])
            .with_colors([Color::from_rgb(60, 60, 70)]);
        rec.log_static("scene/links", &links)?;
        rec.log_static(
            "scene/joints",
            &Points3D::update_fields().with_radii([0.04]),
        )?;
        let grasp = Points3D::update_fields()
            .with_radii([0.05])
            .with_colors([Color::from_rgb(255, 230, 80)]);
        rec.log_static("scene/grasp", &grasp)?;
        let labels = Points3D::update_fields()
            .with_radii([0.01])
            .with_colors([rgb(JOINT_LABEL_COLOR)]);
        rec.log_static("scene/joint_labels", &labels)?;
        Ok(())
    }

    fn wrenches(&mut self, t: f64, k: &ChainKinematics, s: &AlignedSample, stacks: &Stacks) {
        let last = &k.bodies[k.bodies.len() - 1];
        // In N and N m (world frame); scaled to metres when sent.
        let fc = k.object.rotation * s.contact.force;
        let fw = last.rotation * s.wrist.force;
        let tw = last.rotation * s.wrist.torque;
        self.chain[4].row(t, &[p3(&k.object.joint)], &[p3(&fc)], None);
        self.chain[5].row(t, &[p3(&last.joint)], &[p3(&fw)], None);
        self.chain[6].row(t, &[p3(&last.joint)], &[p3(&tw)], None);
        for (i, l) in self.arrow_labels.iter_mut().enumerate() {
            l.row(t, &[stacks.at(ARROW_SLOT + i)], &[], None);
        }
    }
}

/// The labels of the joints and of the grasp point in frame `k`, seen by the viewer from
/// `eye` ([`camera`]): a point whose label would overlap an earlier one's on screen (a
/// 7-dof arm's coincident shoulder axes, its wrist, the last joint beside the grasp point,
/// an arm folding) adds its name to that one (`joint1, 2`) and has none, and none
/// overlaps the `fixed` labels (the spacecraft's and the stack's, [`fixed_labels`];
/// `labels::merged_labels`, docs/design.md section 7). Merged anew every frame, as the
/// arm moves. Returns each label's point (world frame, m) and text.
pub fn joint_labels(
    model: &RobotModel,
    k: &ChainKinematics,
    eye: Eye,
    fixed: &[LabelBox],
) -> Vec<(Vector3<f64>, String)> {
    let screen = Screen::new(eye.0, eye.1);
    let mut at: Vec<Vector3<f64>> = k.bodies[1..].iter().map(|b| b.joint).collect();
    let mut names: Vec<String> = model.links.iter().map(|l| l.joint_name.clone()).collect();
    names.truncate(at.len());
    at.truncate(names.len());
    at.push(k.object.joint);
    names.push("grasp".into());
    let labels = merged_labels(&screen, &at, &names, fixed);
    at.into_iter()
        .zip(labels)
        .filter(|(_, l)| !l.is_empty())
        .collect()
}

/// The labels that do not merge, as the viewer draws them in frame `k` seen from `eye`
/// with the label stacks `stacks` (fixed from the first frame): the spacecraft's name
/// (`base`) left of its box, the objects' names and not-physical
/// notes in the stack above the grasp point (`shown`, the estimator the scene shows), and
/// the arrows' scales above them (their longest text).
pub fn fixed_labels(
    k: &ChainKinematics,
    stacks: &Stacks,
    eye: Eye,
    base: &str,
    shown: (&str, usize),
) -> Vec<LabelBox> {
    let screen = Screen::new(eye.0, eye.1);
    let up = |slot: usize| v3(stacks.at(slot));
    let mut labels = vec![(base_corner(k, stacks), base.to_string(), BASE_COLOR)];
    labels.push((up(0), "truth".to_string(), TRUTH_COLOR));
    for (i, m) in [Method::Contact, Method::Momentum].iter().enumerate() {
        let (name, color) = (m.name(), lane_color(*m, shown.1));
        labels.push((up(1 + i), format!("{name} {}", shown.0), color));
        let note = format!("{name}: NOT PHYSICAL");
        labels.push((up(i + LABEL_SLOTS), note, FLAG_COLOR));
    }
    for (i, a) in ARROWS.iter().enumerate() {
        let text = format!("{}, 1 m = 5000 N{}", a.2, if a.3 { " m" } else { "" });
        labels.push((up(ARROW_SLOT + i), text, a.1));
    }
    labels
        .iter()
        .filter_map(|(p, t, c)| screen.label_box(p, t).map(|b| b.with_color(*c)))
        .collect()
}

/// Colour of the spacecraft's box and name.
const BASE_COLOR: [u8; 3] = [90, 90, 110];

/// Colour of the joints' and the grasp point's labels.
pub const JOINT_LABEL_COLOR: [u8; 3] = [240, 150, 200];

/// Where the spacecraft's name is in frame `k`: [`Stacks::corner`] from its centre
/// (world frame, m).
fn base_corner(k: &ChainKinematics, stacks: &Stacks) -> Vector3<f64> {
    k.bodies[0].com + stacks.corner
}

/// The camera and the label stack of frame `k` (spacecraft box of half sizes `half`):
/// the stack's shift and line height are measured from a camera framing it unshifted,
/// then from the camera framing it shifted ([`camera`]), which is the one returned; the
/// spacecraft's name goes left of its box as that camera sees it.
pub fn view(k: &ChainKinematics, half: [f32; 3]) -> (Eye, Stacks) {
    let size = robot_size(k, half);
    let first = camera(k, half, &Stacks::new(k, size, None));
    let eye = camera(k, half, &Stacks::new(k, size, Some(first)));
    let mut stacks = Stacks::new(k, size, Some(eye));
    let h = half.map(f64::from);
    let diagonal = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let screen = Screen::new(eye.0, eye.1);
    stacks.corner = -screen.rightwards(&k.bodies[0].com, 1.0).normalize() * (1.25 * diagonal);
    (eye, stacks)
}

/// Eye position and look target for frame `k` (world frame, z up): the look target is
/// the centre of the box around the spacecraft (half sizes `half`), the joints, the
/// object and its label `stacks`; the eye looks at it from the -y side and above
/// (direction (0.45, -1, 0.6)) at 2.4 times the box's half diagonal, which keeps the box
/// in a 55 degree field of view.
pub fn camera(k: &ChainKinematics, half: [f32; 3], stacks: &Stacks) -> Eye {
    let c = k.bodies[0].com;
    let h = v3(half);
    // The label stack above the grasp point ([`Stacks::at`]: eight lines, a line more for
    // the text below the last), and its right end (the widest label's half width past
    // its middle, about the shift again).
    let (top, bottom) = (v3(stacks.at(ARROW_SLOT + 3)), v3(stacks.at(0)));
    let points = k.bodies.iter().flat_map(|b| [b.joint, b.com]).chain([
        k.object.joint,
        k.object.com,
        top,
        top + stacks.shift,
        bottom + stacks.shift,
        c + h,
        c - h,
    ]);
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for p in points {
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    let target = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).norm()).max(0.5);
    let eye = target + Vector3::new(0.45, -1.0, 0.6).normalize() * (2.4 * radius);
    (p3(&eye), p3(&target))
}

/// Size of the robot in frame `k`: the largest distance from the spacecraft's centre to a
/// joint, the grasp point or the object's centre of mass, plus the spacecraft's half
/// diagonal `half`; at least 0.5 m.
fn robot_size(k: &ChainKinematics, half: [f32; 3]) -> f64 {
    let c = k.bodies[0].com;
    let reach = k
        .bodies
        .iter()
        .flat_map(|b| [b.joint, b.com])
        .chain([k.object.joint, k.object.com])
        .map(|p| (p - c).norm())
        .fold(0.0, f64::max);
    let h = half
        .iter()
        .map(|x| f64::from(*x).powi(2))
        .sum::<f64>()
        .sqrt();
    (reach + h).max(0.5)
}

/// Centre of mass (point) and inertia ellipsoid of `p`, placed on the grasped object, and
/// its name in the label stack; when the inertia is not physical, an empty ellipsoid row,
/// the flag at the centre of mass and the note in the stack (of `stacks`).
fn object(t: f64, o: &mut SceneObject, k: &ChainKinematics, p: &Parameters, stacks: &Stacks) {
    let r_u = k.object.rotation;
    let com = k.object.joint + r_u * Vector3::from(p.com);
    o.com.row(t, &[p3(&com)], &[], None);
    o.label.row(t, &[stacks.at(o.slot)], &[], None);
    let ellipsoid = p
        .mass
        .and_then(|m| inertia_ellipsoid(m, &inertia_from_vector(&p.inertia.into())));
    match ellipsoid {
        Some((axes, v)) => {
            let half = [axes[0] as f32, axes[1] as f32, axes[2] as f32];
            o.inertia
                .row(t, &[p3(&com)], &[half], Some(quat(&(r_u * v))));
        }
        None => o.inertia.row(t, &[], &[], None),
    }
    let flagged = ellipsoid.is_none();
    if let Some(f) = &mut o.flag {
        let pts: &[[f32; 3]] = if flagged { &[p3(&com)] } else { &[] };
        f.row(t, pts, &[], None);
    }
    if let Some(f) = &mut o.flag_label {
        let at = [stacks.at(o.slot + LABEL_SLOTS - 1)];
        f.row(t, if flagged { &at } else { &[] }, &[], None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipsoid_of_a_sphere_and_of_a_lamina() {
        // Solid sphere of radius 0.5: I = 2/5 m r^2.
        let (a, _) =
            inertia_ellipsoid(10.0, &Matrix3::from_diagonal_element(0.4 * 10.0 * 0.25)).unwrap();
        assert!(a.iter().all(|x| (x - 0.5).abs() < 1e-12), "{a:?}");
        // The paper's object: Iyy = Ixx + Izz, a flat disc.
        let (a, v) = inertia_ellipsoid(
            100.0,
            &Matrix3::from_diagonal(&Vector3::new(10.0, 20.0, 10.0)),
        )
        .unwrap();
        assert!((v.determinant() - 1.0).abs() < 1e-12);
        assert!(
            a.iter()
                .filter(|x| (**x - 0.5f64.sqrt()).abs() < 1e-9)
                .count()
                == 2,
            "{a:?}"
        );
        assert!(
            inertia_ellipsoid(1.0, &Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 5.0))).is_none()
        );
        assert!(inertia_ellipsoid(-1.0, &Matrix3::identity()).is_none());
        // A lamina of zero thickness keeps a tenth of its largest semi-axis.
        let (a, _) =
            inertia_ellipsoid(1.0, &Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 2.0))).unwrap();
        let max = a.iter().copied().fold(0.0, f64::max);
        assert!(a.iter().any(|x| (x - 0.1 * max).abs() < 1e-12), "{a:?}");
    }

    /// The kinematics of `recordings/{name}.mcap` every `every` s (the true model of its
    /// scenario metadata, measured joints), with the model.
    fn frames(name: &str, every: f64) -> (RobotModel, Vec<(f64, ChainKinematics)>) {
        use grapple_io::align::{FileAlignOptions, align_reader};
        use grapple_io::mcap_read::McapReader;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../recordings/{name}.mcap"));
        let reader = McapReader::open(&path, Default::default()).unwrap();
        let meta = reader
            .summary_metadata()
            .into_iter()
            .find(|m| m.name == "grapple.scenario")
            .unwrap();
        let model =
            grapple_physics::model::from_toml_str(&meta.entries["true_model_toml"]).unwrap();
        let opts = FileAlignOptions {
            joint_names: model.joint_names(),
            ..Default::default()
        };
        let mut out: Vec<(f64, ChainKinematics)> = Vec::new();
        for s in align_reader(&reader, opts).unwrap() {
            let s = s.unwrap();
            if out.last().is_none_or(|(t, _)| s.t >= t + every) {
                let k = forward(&model, &s.base, &s.joint_position, &s.joint_velocity);
                out.push((s.t, k));
            }
        }
        (model, out)
    }

    #[test]
    fn no_scene_label_overlaps_another_on_the_demo_recordings() {
        for name in ["paper-7dof", "panda-spacecraft", "paper-3dof"] {
            let (model, frames) = frames(name, 5.0);
            let half = box_half_sizes(&model);
            let first = &frames[0].1;
            let (eye, stacks) = view(first, half);
            let base = model.base.name.clone();
            let screen = Screen::new(eye.0, eye.1);
            for (t, k) in &frames {
                let mut boxes = fixed_labels(k, &stacks, eye, &base, ("rls", 1));
                let labels = joint_labels(&model, k, eye, &boxes);
                let names = labels
                    .iter()
                    .map(|(_, l)| l.split(", ").count())
                    .sum::<usize>();
                assert_eq!(names, model.dof() + 1, "{name} at {t} s: {labels:?}");
                boxes.extend(labels.iter().filter_map(|(p, l)| screen.label_box(p, l)));
                for (i, a) in boxes.iter().enumerate() {
                    for b in &boxes[..i] {
                        assert!(!a.overlaps(b), "{name} at {t} s: {a:?} overlaps {b:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn arrow_scales_are_one_two_or_five_times_a_power_of_ten() {
        // 300 N on a 3 m robot: 200 N/m would make it 1.5 m, 500 N/m makes it 0.6 m.
        assert_eq!(per_metre(300.0, 3.0), 200.0);
        assert_eq!(per_metre(301.0, 3.0), 500.0);
        assert_eq!(per_metre(0.7, 2.0), 1.0);
        assert!((per_metre(0.03, 2.0) - 0.05).abs() < 1e-15);
        assert_eq!(per_metre(0.0, 2.0), 1.0);
        assert_eq!(per_metre(f64::NAN, 2.0), 1.0);
        assert_eq!(scale_text(50.0, "N"), "1 m = 50 N");
        assert_eq!(scale_text(0.05, "N m"), "1 m = 0.05 N m");
    }
}
