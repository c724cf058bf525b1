//! The identification equations of DESIGN.md section 3 in their consistent form: per-sample
//! quantities (kinematic state, force integrands) and the per-window deltas and integrals
//! that make the regressor rows of both methods. World frame; SI units.

use super::integrate::{Rule, integrate};
use crate::kinematics::{BaseState, forward, inertia_rate_matrix, robot_momentum, world_inertia};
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
}

/// Computes the state point of an aligned sample with the analysis model.
pub fn state_point(
    model: &RobotModel,
    t: f64,
    base: &BaseState,
    theta: &DVector<f64>,
    theta_dot: &DVector<f64>,
) -> StatePoint {
    let k = forward(model, base, theta, theta_dot);
    let n = model.dof();
    let o = &k.object;
    let ru = o.rotation;
    let wu = o.angular_velocity;
    let mom = robot_momentum(model, &k);
    let last = &k.bodies[n];
    StatePoint {
        t,
        grasp_velocity: o.joint_velocity,
        wu_cross_ru: wu.cross_matrix() * ru,
        inertia_rate: ru * inertia_rate_matrix(&(ru.transpose() * wu)),
        link_n_momentum: world_inertia(&last.rotation, &model.body(n).inertia)
            * last.angular_velocity,
        robot_linear: mom.linear,
        robot_angular: mom.angular,
        pk_cross_ru: mom.linear.cross_matrix() * ru,
        object_rotation: ru,
        link_rotation: last.rotation,
    }
}

/// Integrand of one contact-force sample: `[f_U (3), -b_n x f_U (3), -[f_U]x R_U (9, column-major)]`.
pub type ContactIntegrand = SVector<f64, 15>;

/// Integrand of one wrist sample: `n_n - a_n x f_n`, N m.
pub type WristIntegrand = Vector3<f64>;

/// The contact integrand from a contact reading (object frame) and the rotations at its time.
pub fn contact_integrand(
    model: &RobotModel,
    contact: &Wrench,
    ru: &Matrix3<f64>,
    rn: &Matrix3<f64>,
) -> ContactIntegrand {
    let f = ru * contact.force;
    let b = rn * model.body(model.dof()).b;
    let g = -(f.cross_matrix() * ru);
    let mut v = ContactIntegrand::zeros();
    v.fixed_rows_mut::<3>(0).copy_from(&f);
    v.fixed_rows_mut::<3>(3).copy_from(&(-b.cross(&f)));
    v.fixed_rows_mut::<9>(6).copy_from_slice(g.as_slice());
    v
}

/// The wrist integrand from a wrist reading (link n frame, torque about `p_n`).
pub fn wrist_integrand(model: &RobotModel, wrist: &Wrench, rn: &Matrix3<f64>) -> WristIntegrand {
    let f = rn * wrist.force;
    let a = rn * model.body(model.dof()).a;
    rn * wrist.torque - a.cross(&f)
}

/// Everything one window contributes to the regressors, both methods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Start and end, s.
    pub t0: f64,
    /// End, s.
    pub t1: f64,
    /// `b1 = delta pdot_U`, m/s.
    pub b1: Vector3<f64>,
    /// Step-1 regressor of the contact method, `[int f_U dt, -delta([w_U]x R_U)]`.
    pub a1_contact: Matrix3x4<f64>,
    /// Step-1 regressor of the momentum method, `[-delta P_K, -delta([w_U]x R_U)]`.
    pub a1_momentum: Matrix3x4<f64>,
    /// Step-2 regressor `delta(R_U #(R_U^T w_U))`, shared by both methods.
    pub a2: Matrix3x6<f64>,
    /// Contact method: `b2 = c - G a` with `c = int(n_n - a_n x f_n - b_n x f_U) dt - delta(I_n^w w_n)`.
    pub c_contact: Vector3<f64>,
    /// Contact method: `G = -int [f_U]x R_U dt`.
    pub g_contact: Matrix3<f64>,
    /// Momentum method: `c = -delta L_K^p`.
    pub c_momentum: Vector3<f64>,
    /// Momentum method: `G = delta([P_K]x R_U)`.
    pub g_momentum: Matrix3<f64>,
}

/// Builds a window from its two end states and the integrand samples spanning it (each
/// list starts at `t0` and ends at `t1`, endpoints already interpolated).
pub fn window(
    s0: &StatePoint,
    s1: &StatePoint,
    contact: (&[f64], &[ContactIntegrand]),
    wrist: (&[f64], &[WristIntegrand]),
    rule: Rule,
) -> Window {
    let ic = integrate(contact.0, contact.1, rule);
    let iw = integrate(wrist.0, wrist.1, rule);
    let f_int = Vector3::new(ic[0], ic[1], ic[2]);
    let bf_int = Vector3::new(ic[3], ic[4], ic[5]);
    let g = Matrix3::from_column_slice(&ic.as_slice()[6..15]);
    let d_wr = s1.wu_cross_ru - s0.wu_cross_ru;
    let mut a1c = Matrix3x4::zeros();
    a1c.set_column(0, &f_int);
    a1c.fixed_view_mut::<3, 3>(0, 1).copy_from(&(-d_wr));
    let mut a1m = a1c;
    a1m.set_column(0, &(-(s1.robot_linear - s0.robot_linear)));
    Window {
        t0: s0.t,
        t1: s1.t,
        b1: s1.grasp_velocity - s0.grasp_velocity,
        a1_contact: a1c,
        a1_momentum: a1m,
        a2: s1.inertia_rate - s0.inertia_rate,
        c_contact: iw + bf_int - (s1.link_n_momentum - s0.link_n_momentum),
        g_contact: g,
        c_momentum: -(s1.robot_angular - s0.robot_angular),
        g_momentum: s1.pk_cross_ru - s0.pk_cross_ru,
    }
}
