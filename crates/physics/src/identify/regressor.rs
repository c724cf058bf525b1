//! The identification equations of docs/design.md section 3 in their consistent form: per-sample
//! quantities (kinematic state, force integrands) and the per-window deltas and integrals
//! that make the regressor rows of both methods. World frame unless [`ContactFrame::Object`]
//! asks for the contact method in the object frame; SI units.
//!
//! The object-frame contact form writes Newton-Euler for the object (with link n, rigidly
//! attached by the grasp) in the object frame U, with `w` and `v` the object's angular
//! velocity and the grasp point's velocity in U, `f` the contact force in U:
//!
//! ```text
//! linear:  (1/m) int f dt - (delta [w]x + int [w]x[w]x dt) a = delta v + int w x v dt
//! angular: (delta #(w) + int [w]x #(w) dt) I# - (int [f]x dt) a
//!             = int (R_Un (n_n - a_n x f_n) - b_n x f) dt - delta(I_n w) - int w x (I_n w) dt
//! ```
//!
//! (`I_n`, `a_n`, `b_n` in U; `R_Un` the constant grasp rotation from link n to U). Every
//! term is a body-frame quantity, so the base attitude cancels out of it: the measured
//! attitude, its noise and its smoothing play no part in the contact method.

use crate::kinematics::{
    BaseState, ChainPose, add_momentum, each_velocity, grasp_velocity, inertia_rate_matrix, pose,
    world_inertia,
};
use crate::model::RobotModel;
use crate::telemetry::Wrench;
use nalgebra::{DVector, Matrix3, Matrix3x4, Matrix3x6, SVector, Vector3};

/// Kinematic quantities at one aligned sample that the window deltas need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatePoint {
    /// Time, s.
    pub t: f64,
    /// `pdot_U`, m/s.
    pub grasp_velocity: Vector3<f64>,
    /// `[w_U]x R_U`.
    pub wu_cross_ru: Matrix3<f64>,
    /// `R_U #(R_U^T w_U)`.
    pub inertia_rate: Matrix3x6<f64>,
    /// `I_n^w w_n`, the last link's own angular momentum, kg m^2/s.
    pub link_n_momentum: Vector3<f64>,
    /// `P_K`, kg m/s.
    pub robot_linear: Vector3<f64>,
    /// `L_K^p`, about the grasp point, kg m^2/s.
    pub robot_angular: Vector3<f64>,
    /// `[P_K]x R_U`.
    pub pk_cross_ru: Matrix3<f64>,
    /// `R_U` (object -> world).
    pub object_rotation: Matrix3<f64>,
    /// `R_n` (link n -> world).
    pub link_rotation: Matrix3<f64>,
    /// The object's angular velocity in its own frame, rad/s.
    pub body_angular_velocity: Vector3<f64>,
    /// The grasp point's velocity in the object frame, m/s.
    pub body_grasp_velocity: Vector3<f64>,
    /// Link n's own angular momentum in the object frame, kg m^2/s.
    pub body_link_n_momentum: Vector3<f64>,
}

/// Integrand of the object-frame kinematic integrals at one aligned sample:
/// `.0 = [[w]x[w]x (9, column-major), w x v (3), w x (I_n w) (3)]`,
/// `.1 = [w]x #(w) (18, column-major)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyIntegrand(pub SVector<f64, 15>, pub SVector<f64, 18>);

impl std::ops::Add for BodyIntegrand {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        Self(self.0 + o.0, self.1 + o.1)
    }
}

impl std::ops::Sub for BodyIntegrand {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        Self(self.0 - o.0, self.1 - o.1)
    }
}

impl std::ops::Mul<f64> for BodyIntegrand {
    type Output = Self;
    #[inline]
    fn mul(self, k: f64) -> Self {
        Self(self.0 * k, self.1 * k)
    }
}

/// Which frame the contact method's equations are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactFrame {
    /// The world (inertial) frame, as in the paper and docs/design.md section 3.
    #[default]
    World,
    /// The object's own frame (module docs): independent of the base attitude.
    Object,
}

impl StatePoint {
    /// The object-frame kinematic integrand at this sample.
    pub fn body_integrand(&self) -> BodyIntegrand {
        let w = self.body_angular_velocity;
        let wx = w.cross_matrix();
        let mut k = BodyIntegrand::default();
        k.0.fixed_rows_mut::<9>(0)
            .copy_from_slice((wx * wx).as_slice());
        k.0.fixed_rows_mut::<3>(9)
            .copy_from(&w.cross(&self.body_grasp_velocity));
        k.0.fixed_rows_mut::<3>(12)
            .copy_from(&w.cross(&self.body_link_n_momentum));
        k.1.copy_from_slice((wx * inertia_rate_matrix(&w)).as_slice());
        k
    }
}

/// Computes the state point of an aligned sample with the analysis model.
pub fn state_point(
    model: &RobotModel,
    t: f64,
    base: &BaseState,
    theta: &DVector<f64>,
    theta_dot: &DVector<f64>,
) -> StatePoint {
    state_point_with(model, t, base, (theta, theta_dot), true)
}

/// [`state_point`], with the robot momentum (`robot_linear`, `robot_angular`,
/// `pk_cross_ru`: the momentum method's only) left at zero unless `momentum`; every other
/// field is the same bit for bit. The bias compensation's copies of the contact method
/// skip it (docs/design.md section 14, "Bias compensation of the base-rate noise").
pub fn state_point_with(
    model: &RobotModel,
    t: f64,
    base: &BaseState,
    (theta, theta_dot): (&DVector<f64>, &DVector<f64>),
    momentum: bool,
) -> StatePoint {
    let pose = state_pose(model, base, theta);
    state_point_from(model, t, &pose, base, theta_dot, momentum)
}

/// [`state_point_with`] from the sample's [`StatePose`] (of the same base attitude and
/// position and joint angles), the same bit for bit, without an allocation: the velocity
/// recursion, the robot momentum summed body by body as it goes (unless `momentum`),
/// and the state point's products.
pub fn state_point_from(
    model: &RobotModel,
    t: f64,
    pose: &StatePose,
    base: &BaseState,
    theta_dot: &DVector<f64>,
    momentum: bool,
) -> StatePoint {
    let chain = &pose.chain;
    assert_eq!(
        theta_dot.len(),
        chain.bodies.len() - 1,
        "joint rate count does not match the model"
    );
    let mut mom = crate::kinematics::Momentum::default();
    let mut last = [Vector3::zeros(); 3];
    each_velocity(chain, base, theta_dot, |i, b, v| {
        if momentum {
            let at = (&b.rotation, &b.com);
            add_momentum(&mut mom, model.body(i), at, v, &chain.object.joint);
        }
        last = v;
    });
    // The object moves with link n: its angular velocity is w_n.
    let (grasp_velocity, wu) = grasp_velocity(chain, last);
    let ru = chain.object.rotation;
    let rn = chain.bodies[chain.bodies.len() - 1].rotation;
    let link_n_momentum = pose.link_n_inertia * wu;
    StatePoint {
        t,
        grasp_velocity,
        wu_cross_ru: wu.cross_matrix() * ru,
        inertia_rate: ru * inertia_rate_matrix(&(ru.transpose() * wu)),
        link_n_momentum,
        robot_linear: mom.linear,
        robot_angular: mom.angular,
        pk_cross_ru: mom.linear.cross_matrix() * ru,
        object_rotation: ru,
        link_rotation: rn,
        body_angular_velocity: ru.transpose() * wu,
        body_grasp_velocity: ru.transpose() * grasp_velocity,
        body_link_n_momentum: ru.transpose() * link_n_momentum,
    }
}

/// What a sample's state point needs that the base twist and the joint rates do not
/// touch: the chain's pose and link n's inertia in the world frame. The bias
/// compensation's copies differ only in the twist, so they share one per sample
/// ([`state_point_from`]; docs/design.md section 14, "Bias compensation of the
/// base-rate noise").
#[derive(Debug, Clone, PartialEq)]
pub struct StatePose {
    chain: ChainPose,
    link_n_inertia: Matrix3<f64>,
}

/// The [`StatePose`] of a sample's base position and attitude and joint angles.
pub fn state_pose(model: &RobotModel, base: &BaseState, theta: &DVector<f64>) -> StatePose {
    let chain = pose(model, base, theta);
    let n = model.dof();
    let link_n_inertia = world_inertia(&chain.bodies[n].rotation, &model.body(n).inertia);
    StatePose {
        chain,
        link_n_inertia,
    }
}

/// Integrand of one contact-force sample: `[f_U (3), -b_n x f_U (3), -[f_U]x R_U (9, column-major)]`.
pub type ContactIntegrand = SVector<f64, 15>;

/// Integrand of one wrist sample: `n_n - a_n x f_n`, N m.
pub type WristIntegrand = Vector3<f64>;

/// The world-frame contact integrand from a contact reading (object frame) and the
/// rotations `R_U`, `R_n` at its time (from the measured attitude chain).
pub fn contact_integrand(
    model: &RobotModel,
    contact: &Wrench,
    ru: &Matrix3<f64>,
    rn: &Matrix3<f64>,
) -> ContactIntegrand {
    let f = ru * contact.force;
    contact_layout(
        &f,
        &(rn * model.body(model.dof()).b),
        &(-(f.cross_matrix() * ru)),
    )
}

/// The object-frame contact integrand: the reading as it is, `b_n` through the constant
/// grasp rotation (`R_U^T R_n = G^T`, since `R_U = R_n G`).
pub fn contact_integrand_object(model: &RobotModel, contact: &Wrench) -> ContactIntegrand {
    let f = contact.force;
    let b = model.object.grasp_rotation.inverse() * model.body(model.dof()).b;
    contact_layout(&f, &b, &(-f.cross_matrix()))
}

/// `[f (3), -b x f (3), g (9, column-major)]`.
fn contact_layout(f: &Vector3<f64>, b: &Vector3<f64>, g: &Matrix3<f64>) -> ContactIntegrand {
    let mut v = ContactIntegrand::zeros();
    v.fixed_rows_mut::<3>(0).copy_from(f);
    v.fixed_rows_mut::<3>(3).copy_from(&(-b.cross(f)));
    v.fixed_rows_mut::<9>(6).copy_from_slice(g.as_slice());
    v
}

/// `n_n - a_n x f_n` of a wrist reading (link n frame, torque about `p_n`), N m.
fn wrist_local(model: &RobotModel, wrist: &Wrench) -> Vector3<f64> {
    wrist.torque - model.body(model.dof()).a.cross(&wrist.force)
}

/// The world-frame wrist integrand, with `R_n` at the reading's time.
pub fn wrist_integrand(model: &RobotModel, wrist: &Wrench, rn: &Matrix3<f64>) -> WristIntegrand {
    rn * wrist_local(model, wrist)
}

/// The object-frame wrist integrand (through the constant grasp rotation).
pub fn wrist_integrand_object(model: &RobotModel, wrist: &Wrench) -> WristIntegrand {
    model.object.grasp_rotation.inverse() * wrist_local(model, wrist)
}

/// One method's regressor rows for one window (docs/design.md section 3 notation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MethodRows {
    /// Step-1 right-hand side, m/s (`delta pdot_U`; object frame: `delta v + int w x v dt`).
    pub b1: Vector3<f64>,
    /// Step-1 regressor of `[1/m, a]`.
    pub a1: Matrix3x4<f64>,
    /// Step-2 regressor of `I#`.
    pub a2: Matrix3x6<f64>,
    /// Step-2 right-hand side without its centroid term, kg m^2/s: `b2 = c - G a`.
    pub c: Vector3<f64>,
    /// Step-2 centroid term `G`.
    pub g: Matrix3<f64>,
}

/// Everything one window contributes to the regressors, both methods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Start, s.
    pub t0: f64,
    /// End, s.
    pub t1: f64,
    /// The contact method's rows (in the frame the window was built in).
    pub contact: MethodRows,
    /// The momentum method's rows (world frame).
    pub momentum: MethodRows,
}

impl Window {
    /// The rows of `method`.
    pub fn rows(&self, method: super::output::Method) -> &MethodRows {
        match method {
            super::output::Method::Contact => &self.contact,
            super::output::Method::Momentum => &self.momentum,
        }
    }
}

/// The integrals of one window's force and kinematic integrands over `[t0, t1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowIntegrals {
    /// Integral of the contact integrand.
    pub contact: ContactIntegrand,
    /// Integral of the wrist integrand.
    pub wrist: WristIntegrand,
    /// Integral of the object-frame kinematic integrand ([`ContactFrame::Object`] only).
    pub body: BodyIntegrand,
}

/// Builds a window from its two end states and the integrals over it (docs/design.md
/// section 3, and section 10 for [`ContactFrame::Object`]); the force integrands must have
/// been built in `frame`.
pub fn window(
    s0: &StatePoint,
    s1: &StatePoint,
    integrals: &WindowIntegrals,
    frame: ContactFrame,
) -> Window {
    let ic = integrals.contact;
    let iw = integrals.wrist;
    let f_int = Vector3::new(ic[0], ic[1], ic[2]);
    let bf_int = Vector3::new(ic[3], ic[4], ic[5]);
    let g = Matrix3::from_column_slice(&ic.as_slice()[6..15]);
    let d_wr = s1.wu_cross_ru - s0.wu_cross_ru;
    let mut a1m = Matrix3x4::zeros();
    a1m.set_column(0, &(-(s1.robot_linear - s0.robot_linear)));
    a1m.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-d_wr));
    let a2_world = s1.inertia_rate - s0.inertia_rate;
    let momentum = MethodRows {
        b1: s1.grasp_velocity - s0.grasp_velocity,
        a1: a1m,
        a2: a2_world,
        c: -(s1.robot_angular - s0.robot_angular),
        g: s1.pk_cross_ru - s0.pk_cross_ru,
    };
    let mut a1c = Matrix3x4::zeros();
    a1c.set_column(0, &f_int);
    let contact = match frame {
        ContactFrame::World => {
            a1c.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-d_wr));
            MethodRows {
                b1: momentum.b1,
                a1: a1c,
                a2: a2_world,
                c: iw + bf_int - (s1.link_n_momentum - s0.link_n_momentum),
                g,
            }
        }
        ContactFrame::Object => {
            let k = integrals.body;
            let ww = Matrix3::from_column_slice(&k.0.as_slice()[0..9]);
            let wv = Vector3::new(k.0[9], k.0[10], k.0[11]);
            let w_hn = Vector3::new(k.0[12], k.0[13], k.0[14]);
            let w_iw = Matrix3x6::from_column_slice(k.1.as_slice());
            let (w0, w1) = (s0.body_angular_velocity, s1.body_angular_velocity);
            let d_wx = w1.cross_matrix() - w0.cross_matrix();
            a1c.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-(d_wx + ww)));
            MethodRows {
                b1: s1.body_grasp_velocity - s0.body_grasp_velocity + wv,
                a1: a1c,
                a2: inertia_rate_matrix(&w1) - inertia_rate_matrix(&w0) + w_iw,
                c: iw + bf_int - (s1.body_link_n_momentum - s0.body_link_n_momentum) - w_hn,
                g,
            }
        }
    };
    Window {
        t0: s0.t,
        t1: s1.t,
        contact,
        momentum,
    }
}
