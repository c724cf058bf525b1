//! Free-floating dynamics with prescribed joint motion: the base twist that keeps the total
//! momentum zero, the base and link accelerations, and the wrenches the sensors feel, from
//! Newton-Euler. World frame unless a name says otherwise; SI units.
//! See docs/design.md sections 3 and 5.

use crate::kinematics::{BaseState, ChainKinematics, forward, world_inertia};
use crate::model::RobotModel;
use crate::sim::trajectory::JointMotion;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Linear and angular acceleration of every body, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Accelerations {
    /// Centre-of-mass accelerations of bodies 0..=n, m/s^2.
    pub com: Vec<Vector3<f64>>,
    /// Angular accelerations of bodies 0..=n, rad/s^2.
    pub angular: Vec<Vector3<f64>>,
    /// The object's centre-of-mass acceleration, m/s^2.
    pub object_com: Vector3<f64>,
    /// The base reference point's acceleration `pddot_0`, m/s^2.
    pub base_point: Vector3<f64>,
}

/// The wrenches at the two sensors, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorWrenches {
    /// `f_U`: force the end-effector applies to the object, N.
    pub contact_force: Vector3<f64>,
    /// Torque the end-effector applies to the object, about `p_U`, N m.
    pub contact_torque: Vector3<f64>,
    /// `f_n`: force link n-1 applies to link n through joint n, N.
    pub wrist_force: Vector3<f64>,
    /// `n_n`: torque link n-1 applies to link n, about `p_n`, N m.
    pub wrist_torque: Vector3<f64>,
}

/// Total (robot + object) linear momentum and angular momentum about the world origin.
pub fn total_momentum(model: &RobotModel, k: &ChainKinematics) -> Vector6<f64> {
    let mut lin = Vector3::zeros();
    let mut ang = Vector3::zeros();
    let mut add = |m: f64, inertia: Matrix3<f64>, b: &crate::kinematics::BodyKinematics| {
        let p = b.com_velocity * m;
        lin += p;
        ang += world_inertia(&b.rotation, &inertia) * b.angular_velocity + b.com.cross(&p);
    };
    for (i, b) in k.bodies.iter().enumerate() {
        let body = model.body(i);
        add(body.mass, body.inertia, b);
    }
    add(model.object.mass, model.object.inertia, &k.object);
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

/// The base twist (velocity of `p_0` and angular velocity, base frame) for which the total
/// momentum is zero, given the joint angles and rates. Independent of the base pose, since
/// the momentum equation is invariant under a rigid motion of the whole system.
///
/// With the base at the origin, the momentum is `H [v; w] + h(theta, thetadot)` where `H` is
/// the composite rigid-body inertia of the frozen system about `p_0`; we solve `H x = -h`.
pub fn zero_momentum_base_twist(
    model: &RobotModel,
    motion: &JointMotion,
) -> (Vector3<f64>, Vector3<f64>) {
    let k = forward(
        model,
        &BaseState::at_rest(),
        &motion.position,
        &motion.velocity,
    );
    let h = total_momentum(model, &k);
    let mut mass = 0.0;
    let mut first = Vector3::zeros();
    let mut j = Matrix3::zeros();
    let mut add = |m: f64, inertia: &Matrix3<f64>, b: &crate::kinematics::BodyKinematics| {
        let rx = b.com.cross_matrix();
        mass += m;
        first += b.com * m;
        j += world_inertia(&b.rotation, inertia) - rx * rx * m;
    };
    for (i, b) in k.bodies.iter().enumerate() {
        let body = model.body(i);
        add(body.mass, &body.inertia, b);
    }
    add(model.object.mass, &model.object.inertia, &k.object);
    let cx = first.cross_matrix();
    let mut hm = Matrix6::zeros();
    hm.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * mass));
    hm.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-cx));
    hm.fixed_view_mut::<3, 3>(3, 0).copy_from(&cx);
    hm.fixed_view_mut::<3, 3>(3, 3).copy_from(&j);
    let x = hm.lu().solve(&(-h)).unwrap_or_else(Vector6::zeros);
    (
        Vector3::new(x[0], x[1], x[2]),
        Vector3::new(x[3], x[4], x[5]),
    )
}

/// The system's centre of mass relative to `p_0`, base frame, m (base at the origin, aligned).
pub fn system_com_in_base(model: &RobotModel, motion: &JointMotion) -> Vector3<f64> {
    let k = forward(
        model,
        &BaseState::at_rest(),
        &motion.position,
        &motion.velocity,
    );
    let mut first = k.object.com * model.object.mass;
    for (i, b) in k.bodies.iter().enumerate() {
        first += b.com * model.body(i).mass;
    }
    first / model.total_mass()
}

/// Forward acceleration recursion for a given base point acceleration and base angular
/// acceleration (world frame).
fn accelerations_given(
    model: &RobotModel,
    k: &ChainKinematics,
    motion: &JointMotion,
    base_point: Vector3<f64>,
    base_angular: Vector3<f64>,
) -> Accelerations {
    let n = model.dof();
    let centripetal =
        |w: &Vector3<f64>, wd: &Vector3<f64>, r: &Vector3<f64>| wd.cross(r) + w.cross(&w.cross(r));
    let mut com = Vec::with_capacity(n + 1);
    let mut angular = Vec::with_capacity(n + 1);
    let b0 = &k.bodies[0];
    com.push(base_point + centripetal(&b0.angular_velocity, &base_angular, &(b0.com - b0.joint)));
    angular.push(base_angular);
    for (i, link) in model.links.iter().enumerate() {
        let prev = &k.bodies[i];
        let cur = &k.bodies[i + 1];
        let axis = crate::kinematics::joint_frame(link, &prev.rotation) * link.axis.into_inner();
        let wd = angular[i]
            + axis * motion.acceleration[i]
            + prev.angular_velocity.cross(&axis) * motion.velocity[i];
        let pdd =
            com[i] + centripetal(&prev.angular_velocity, &angular[i], &(cur.joint - prev.com));
        com.push(pdd + centripetal(&cur.angular_velocity, &wd, &(cur.com - cur.joint)));
        angular.push(wd);
    }
    let last = &k.bodies[n];
    let o = &k.object;
    let pdd_u = com[n] + centripetal(&last.angular_velocity, &angular[n], &(o.joint - last.com));
    let object_com = pdd_u + centripetal(&o.angular_velocity, &angular[n], &(o.com - o.joint));
    Accelerations {
        com,
        angular,
        object_com,
        base_point,
    }
}

/// Rate of change of the total momentum (linear; angular about the world origin).
fn momentum_rate(model: &RobotModel, k: &ChainKinematics, acc: &Accelerations) -> Vector6<f64> {
    let mut f = Vector3::zeros();
    let mut t = Vector3::zeros();
    let mut add = |m: f64,
                   inertia: &Matrix3<f64>,
                   b: &crate::kinematics::BodyKinematics,
                   a: &Vector3<f64>,
                   wd: &Vector3<f64>| {
        let iw = world_inertia(&b.rotation, inertia);
        let w = b.angular_velocity;
        f += a * m;
        t += iw * wd + w.cross(&(iw * w)) + b.com.cross(&(a * m));
    };
    for i in 0..=model.dof() {
        let body = model.body(i);
        add(
            body.mass,
            &body.inertia,
            &k.bodies[i],
            &acc.com[i],
            &acc.angular[i],
        );
    }
    let n = model.dof();
    add(
        model.object.mass,
        &model.object.inertia,
        &k.object,
        &acc.object_com,
        &acc.angular[n],
    );
    Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
}

/// All accelerations for prescribed joint motion with no external force or torque: the base
/// acceleration is the one that keeps the total momentum constant.
pub fn accelerations(
    model: &RobotModel,
    k: &ChainKinematics,
    motion: &JointMotion,
) -> Accelerations {
    let z = Vector3::zeros();
    let c = momentum_rate(model, k, &accelerations_given(model, k, motion, z, z));
    // The rate is affine in the base acceleration, through the composite rigid-body inertia
    // of the whole system: every centre of mass gets pddot_0 + wdot_0 x (r_i - p_0).
    let p0 = k.bodies[0].joint;
    let mut m = Matrix6::zeros();
    let mut add = |mass: f64, inertia: &Matrix3<f64>, b: &crate::kinematics::BodyKinematics| {
        let rx = b.com.cross_matrix();
        let dx = (b.com - p0).cross_matrix();
        let mut blk = m.fixed_view_mut::<3, 3>(0, 0);
        blk += Matrix3::identity() * mass;
        let mut blk = m.fixed_view_mut::<3, 3>(0, 3);
        blk -= dx * mass;
        let mut blk = m.fixed_view_mut::<3, 3>(3, 0);
        blk += rx * mass;
        let mut blk = m.fixed_view_mut::<3, 3>(3, 3);
        blk += world_inertia(&b.rotation, inertia) - rx * dx * mass;
    };
    for (i, b) in k.bodies.iter().enumerate() {
        let body = model.body(i);
        add(body.mass, &body.inertia, b);
    }
    add(model.object.mass, &model.object.inertia, &k.object);
    let x = m.lu().solve(&(-c)).unwrap_or_else(Vector6::zeros);
    accelerations_given(
        model,
        k,
        motion,
        Vector3::new(x[0], x[1], x[2]),
        Vector3::new(x[3], x[4], x[5]),
    )
}

/// Newton-Euler for the object and link n: the contact wrench on the object and the wrist
/// wrench on link n (docs/design.md section 3), world frame.
pub fn sensor_wrenches(
    model: &RobotModel,
    k: &ChainKinematics,
    acc: &Accelerations,
) -> SensorWrenches {
    let n = model.dof();
    let o = &k.object;
    let wd = acc.angular[n];
    let i_u = world_inertia(&o.rotation, &model.object.inertia);
    let w_u = o.angular_velocity;
    let f_u = acc.object_com * model.object.mass;
    let a_u = o.com - o.joint;
    // Euler about r_U: d(I w)/dt = n_U' + (p_U - r_U) x f_U.
    let n_u = i_u * wd + w_u.cross(&(i_u * w_u)) + a_u.cross(&f_u);
    let link = &k.bodies[n];
    let body = model.body(n);
    let i_n = world_inertia(&link.rotation, &body.inertia);
    let w_n = link.angular_velocity;
    let f_n = acc.com[n] * body.mass + f_u;
    let a_n = link.com - link.joint;
    let b_n = o.joint - link.com;
    // Euler about r_n: d(I w)/dt = n_n - a_n x f_n - n_U' - b_n x f_U.
    let n_n =
        i_n * acc.angular[n] + w_n.cross(&(i_n * w_n)) + a_n.cross(&f_n) + n_u + b_n.cross(&f_u);
    SensorWrenches {
        contact_force: f_u,
        contact_torque: n_u,
        wrist_force: f_n,
        wrist_torque: n_n,
    }
}
