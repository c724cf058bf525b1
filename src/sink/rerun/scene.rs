//! The 3D scene under `scene/`: spacecraft, links, grasp point, the object's true and
//! estimated centre of mass and inertia ellipsoids, contact-force and wrist-wrench arrows.
//! Logged at a reduced rate (at most one frame per [`SCENE_PERIOD`] of recording time).

use super::RerunError;
use super::tracks::{Kind, Track};
use crate::align::AlignedSample;
use crate::estimate::EstimatorKind;
use crate::identify::{Method, Parameters};
use crate::kinematics::{ChainKinematics, forward};
use crate::model::{RobotModel, inertia_from_vector};
use ::rerun::components::FillMode;
use ::rerun::{
    Arrows3D, Boxes3D, Color, Ellipsoids3D, LineStrips3D, Points3D, Quaternion, RecordingStream,
    ViewCoordinates,
};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Recording time between two scene frames, s (10 Hz).
pub const SCENE_PERIOD: f64 = 0.1;
/// Arrow length per newton, m/N.
pub const FORCE_SCALE: f64 = 1e-2;
/// Arrow length per newton metre, m/(N m).
pub const TORQUE_SCALE: f64 = 1e-1;

/// The arrows and their colours.
const ARROWS: [(&str, [u8; 3]); 3] = [
    ("scene/forces/contact", [240, 70, 70]),
    ("scene/forces/wrist_force", [240, 150, 200]),
    ("scene/forces/wrist_torque", [170, 110, 240]),
];

/// Colour of the truth in every view.
pub(super) const TRUTH_COLOR: [u8; 3] = [90, 200, 110];

/// Colour of a method (shaded per estimator elsewhere).
pub(super) fn method_color(m: Method) -> [u8; 3] {
    match m {
        Method::Contact => [70, 140, 255],
        Method::Momentum => [255, 140, 40],
    }
}

fn rgb(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

fn p3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(r: &Matrix3<f64>) -> Quaternion {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

/// Semi-axes and axes (object frame) of the uniform solid ellipsoid with this mass and
/// inertia about its centre (a semi-axis is at least 2 % of the largest, so a lamina shows
/// as a thin disc); `None` when the inertia is not physical.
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
    let floor = 0.02 * axes.iter().copied().fold(0.0, f64::max);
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
/// frame diagonal), with a floor so a point-like model still shows.
fn box_half_sizes(model: &RobotModel) -> [f32; 3] {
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
    estimates: Vec<(Method, Parameters)>,
    chain: [Track; 7],
    /// Per shown object (truth, then methods): its label, colour and com / inertia tracks.
    objects: Vec<(String, [u8; 3], Track, Track)>,
}

impl Scene {
    /// A scene for `model`, showing `shown` estimator's estimates.
    pub(super) fn new(model: &RobotModel, shown: Option<EstimatorKind>) -> Self {
        let chain = [
            Track::new("scene/spacecraft", Kind::Box),
            Track::new("scene/links", Kind::Strip),
            Track::new("scene/joints", Kind::Points),
            Track::new("scene/grasp", Kind::Points),
            Track::new(ARROWS[0].0, Kind::Arrows),
            Track::new(ARROWS[1].0, Kind::Arrows),
            Track::new(ARROWS[2].0, Kind::Arrows),
        ];
        Self {
            half: box_half_sizes(model),
            last: None,
            shown,
            estimates: Vec::new(),
            chain,
            objects: Vec::new(),
        }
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
        if self.last.is_none() {
            self.statics(rec, model)?;
        }
        self.last = Some(s.t);
        let k = forward(model, &s.base, &s.joint_position, &s.joint_velocity);
        self.chain(s.t, &k);
        self.wrenches(s.t, &k, s);
        let shown = truth
            .map(|t| ("truth".to_string(), TRUTH_COLOR, *t))
            .into_iter()
            .chain(
                self.estimates
                    .iter()
                    .map(|(m, p)| (m.name().to_string(), method_color(*m), *p)),
            );
        let shown: Vec<_> = shown.collect();
        for (key, color, p) in shown {
            let i = match self.objects.iter().position(|o| o.0 == key) {
                Some(i) => i,
                None => {
                    let label = if key == "truth" {
                        key.clone()
                    } else {
                        format!("{key} {}", self.shown.map_or("", EstimatorKind::name))
                    };
                    let com = Points3D::update_fields()
                        .with_radii([0.04])
                        .with_colors([rgb(color)])
                        .with_labels([label]);
                    rec.log_static(format!("scene/object/{key}/com"), &com)?;
                    let e = Ellipsoids3D::update_fields()
                        .with_colors([rgb(color)])
                        .with_fill_mode(FillMode::MajorWireframe);
                    rec.log_static(format!("scene/object/{key}/inertia"), &e)?;
                    let com = Track::new(format!("scene/object/{key}/com"), Kind::Points);
                    let inertia =
                        Track::new(format!("scene/object/{key}/inertia"), Kind::Ellipsoid);
                    self.objects.push((key, color, com, inertia));
                    self.objects.len() - 1
                }
            };
            let o = &mut self.objects[i];
            object(s.t, &mut o.2, &mut o.3, &k, &p);
        }
        Ok(())
    }

    /// Sends the buffered frames.
    pub(super) fn flush(&mut self, rec: &RecordingStream) -> Result<(), RerunError> {
        for t in &mut self.chain {
            t.flush(rec)?;
        }
        for o in &mut self.objects {
            o.2.flush(rec)?;
            o.3.flush(rec)?;
        }
        Ok(())
    }

    fn chain(&mut self, t: f64, k: &ChainKinematics) {
        let b0 = &k.bodies[0];
        self.chain[0].row(t, &[p3(&b0.com)], &[], Some(quat(&b0.rotation)));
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

    /// What does not move: sizes, colours, labels (static, logged with the first frame).
    fn statics(&self, rec: &RecordingStream, model: &RobotModel) -> Result<(), RerunError> {
        let body = Boxes3D::update_fields()
            .with_half_sizes([self.half])
            .with_colors([Color::from_rgb(170, 170, 185)])
            .with_labels([model.base.name.as_str()]);
        rec.log_static("scene/spacecraft", &body)?;
        let links = LineStrips3D::update_fields()
            .with_radii([0.02])
            .with_colors([Color::from_rgb(220, 220, 220)]);
        rec.log_static("scene/links", &links)?;
        let names: Vec<&str> = model.links.iter().map(|l| l.joint_name.as_str()).collect();
        rec.log_static(
            "scene/joints",
            &Points3D::update_fields()
                .with_radii([0.04])
                .with_labels(names),
        )?;
        let grasp = Points3D::update_fields()
            .with_radii([0.05])
            .with_colors([Color::from_rgb(255, 230, 80)])
            .with_labels(["grasp"]);
        rec.log_static("scene/grasp", &grasp)?;
        for (path, c) in ARROWS {
            rec.log_static(path, &Arrows3D::update_fields().with_colors([rgb(c)]))?;
        }
        Ok(())
    }

    fn wrenches(&mut self, t: f64, k: &ChainKinematics, s: &AlignedSample) {
        let last = &k.bodies[k.bodies.len() - 1];
        let fc = k.object.rotation * s.contact.force * FORCE_SCALE;
        let fw = last.rotation * s.wrist.force * FORCE_SCALE;
        let tw = last.rotation * s.wrist.torque * TORQUE_SCALE;
        self.chain[4].row(t, &[p3(&k.object.joint)], &[p3(&fc)], None);
        self.chain[5].row(t, &[p3(&last.joint)], &[p3(&fw)], None);
        self.chain[6].row(t, &[p3(&last.joint)], &[p3(&tw)], None);
    }
}

/// Centre of mass (point) and inertia ellipsoid of `p`, placed on the grasped object (an
/// empty ellipsoid row when the inertia is not physical).
fn object(
    t: f64,
    com_track: &mut Track,
    inertia_track: &mut Track,
    k: &ChainKinematics,
    p: &Parameters,
) {
    let r_u = k.object.rotation;
    let com = k.object.joint + r_u * Vector3::from(p.com);
    com_track.row(t, &[p3(&com)], &[], None);
    let ellipsoid = p
        .mass
        .and_then(|m| inertia_ellipsoid(m, &inertia_from_vector(&p.inertia.into())));
    match ellipsoid {
        Some((axes, v)) => {
            let half = [axes[0] as f32, axes[1] as f32, axes[2] as f32];
            inertia_track.row(t, &[p3(&com)], &[half], Some(quat(&(r_u * v))));
        }
        None => inertia_track.row(t, &[], &[], None),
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
    }
}
