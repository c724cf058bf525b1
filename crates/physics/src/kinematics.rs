//! Forward kinematics and robot momentum of a free-floating chain (docs/design.md section 2).
//!
//! The chain is general: joint `i` turns body `i-1`'s frame by its fixed origin rotation
//! `^{i-1}R_o,i`, then by `Rot(k_i, theta_i)` with `k_i` in that joint frame, so
//! `R_i = R_{i-1} ^{i-1}R_o,i Rot(k_i, theta_i)` and `w_i = w_{i-1} + R_{i-1} ^{i-1}R_o,i k_i
//! thetadot_i`. An origin rotation that is exactly the identity is skipped.
//!
//! All vectors are in the world (inertial) frame unless a name says otherwise; rotations map
//! body frame to world. Units: m, m/s, rad/s, kg m/s, kg m^2/s.

use crate::model::{Link, RobotModel};
pub use crate::telemetry::BaseState;
use nalgebra::{DVector, Matrix3, Rotation3, Vector3};

/// Position, attitude and velocities of one body, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyKinematics {
    /// `R_i`, body -> world.
    pub rotation: Matrix3<f64>,
    /// `p_i`: joint i (for the base, its reference point), m.
    pub joint: Vector3<f64>,
    /// `pdot_i`, m/s.
    pub joint_velocity: Vector3<f64>,
    /// `r_i`: centre of mass, m.
    pub com: Vector3<f64>,
    /// `rdot_i`, m/s.
    pub com_velocity: Vector3<f64>,
    /// `w_i`, rad/s.
    pub angular_velocity: Vector3<f64>,
}

/// Kinematics of the whole chain and of the grasped object, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainKinematics {
    /// Bodies 0 (spacecraft) ..= n (last link).
    pub bodies: Vec<BodyKinematics>,
    /// The object: `joint` is the grasp point `p_U`, `rotation` is `R_U`, `com` is `r_U`
    /// (computed with the model's `^U a_U`).
    pub object: BodyKinematics,
}

/// The part of one body's kinematics that the base twist and the joint rates do not touch,
/// world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// `R_i`, body -> world.
    pub rotation: Matrix3<f64>,
    /// `p_i`, m.
    pub joint: Vector3<f64>,
    /// `r_i`, m.
    pub com: Vector3<f64>,
    /// `R_i a_i`, from `p_i` to `r_i`, m.
    pub a: Vector3<f64>,
    /// Joint i's axis, world (zero for the base).
    pub axis: Vector3<f64>,
    /// `R_{i-1} b_{i-1}`, from `r_{i-1}` to `p_i`, m (zero for the base).
    pub lever: Vector3<f64>,
}

/// The chain's kinematics less every velocity: what depends only on the base's position
/// and attitude and the joint angles ([`pose`]); [`velocities`] adds the rest.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainPose {
    /// Bodies 0 (spacecraft) ..= n (last link).
    pub bodies: Vec<BodyPose>,
    /// The object: `rotation` is `R_U`, `joint` the grasp point `p_U`, `com` `r_U`, `a`
    /// `R_U ^U a_U`, `lever` `R_n b_n` (from `r_n` to `p_U`); no axis.
    pub object: BodyPose,
}

/// The pose of every body from the base's position and attitude and the joint angles
/// (Eqs 1-9 without the rates).
pub fn pose(model: &RobotModel, base: &BaseState, theta: &DVector<f64>) -> ChainPose {
    let n = model.dof();
    assert_eq!(theta.len(), n, "joint angle count does not match the model");
    let r0 = base.orientation.to_rotation_matrix().into_inner();
    let p0 = base.position;
    let a0 = r0 * model.base.a;
    let mut bodies = Vec::with_capacity(n + 1);
    bodies.push(BodyPose {
        rotation: r0,
        joint: p0,
        com: p0 + a0,
        a: a0,
        axis: Vector3::zeros(),
        lever: Vector3::zeros(),
    });
    for (i, link) in model.links.iter().enumerate() {
        let prev = bodies[i];
        let lever = prev.rotation * model.body(i).b;
        let frame = joint_frame(link, &prev.rotation);
        let axis = frame * link.axis.into_inner();
        let rotation = frame * Rotation3::from_axis_angle(&link.axis, theta[i]).into_inner();
        let joint = prev.com + lever;
        let a = rotation * link.body.a;
        bodies.push(BodyPose {
            rotation,
            joint,
            com: joint + a,
            a,
            axis,
            lever,
        });
    }
    let last = bodies[n];
    let lever = last.rotation * model.body(n).b;
    let grasp = last.com + lever;
    let rotation = last.rotation * model.object.grasp_rotation.matrix();
    let a = rotation * model.object.a;
    let object = BodyPose {
        rotation,
        joint: grasp,
        com: grasp + a,
        a,
        axis: Vector3::zeros(),
        lever,
    };
    ChainPose { bodies, object }
}

/// The velocities `(pdot_i, rdot_i, w_i)` of every body of `pose` in chain order, from the
/// base twist (base frame) and the joint rates, each from the one before: `f` gets
/// body `i`, its pose and its velocities.
pub fn each_velocity(
    pose: &ChainPose,
    base: &BaseState,
    theta_dot: &DVector<f64>,
    mut f: impl FnMut(usize, &BodyPose, [Vector3<f64>; 3]),
) {
    let b0 = &pose.bodies[0];
    let w0 = b0.rotation * base.angular_velocity;
    let pd0 = b0.rotation * base.linear_velocity;
    let mut prev = [pd0, pd0 + w0.cross(&b0.a), w0];
    f(0, b0, prev);
    for (i, b) in pose.bodies.iter().enumerate().skip(1) {
        let [_, com_velocity, angular_velocity] = prev;
        let joint_velocity = com_velocity + angular_velocity.cross(&b.lever);
        let w = angular_velocity + b.axis * theta_dot[i - 1];
        prev = [joint_velocity, joint_velocity + w.cross(&b.a), w];
        f(i, b, prev);
    }
}

/// The grasp point's velocity `pdot_U` and the last link's (the object's) angular
/// velocity `w_n` from the velocities of the last body, `[pdot_n, rdot_n, w_n]`.
pub fn grasp_velocity(pose: &ChainPose, last: [Vector3<f64>; 3]) -> (Vector3<f64>, Vector3<f64>) {
    let [_, com_velocity, w] = last;
    (com_velocity + w.cross(&pose.object.lever), w)
}

/// The kinematics of every body: `pose` with the velocities from the base twist and the
/// joint rates ([`each_velocity`]).
pub fn velocities(pose: &ChainPose, base: &BaseState, theta_dot: &DVector<f64>) -> ChainKinematics {
    assert_eq!(
        theta_dot.len(),
        pose.bodies.len() - 1,
        "joint rate count does not match the model"
    );
    let mut bodies = Vec::with_capacity(pose.bodies.len());
    each_velocity(pose, base, theta_dot, |_, b, [jv, cv, w]| {
        bodies.push(BodyKinematics {
            rotation: b.rotation,
            joint: b.joint,
            joint_velocity: jv,
            com: b.com,
            com_velocity: cv,
            angular_velocity: w,
        })
    });
    let last = bodies[bodies.len() - 1];
    let (grasp_velocity, w) = grasp_velocity(
        pose,
        [
            last.joint_velocity,
            last.com_velocity,
            last.angular_velocity,
        ],
    );
    let o = &pose.object;
    let object = BodyKinematics {
        rotation: o.rotation,
        joint: o.joint,
        joint_velocity: grasp_velocity,
        com: o.com,
        com_velocity: grasp_velocity + w.cross(&o.a),
        angular_velocity: w,
    };
    ChainKinematics { bodies, object }
}

/// Computes the kinematics of every body from the base state and joint angles and rates
/// (Eqs 1-9). `theta`, `theta_dot` in rad and rad/s, one entry per joint in chain order.
/// The same bit for bit as [`pose`] then [`velocities`], which it is.
pub fn forward(
    model: &RobotModel,
    base: &BaseState,
    theta: &DVector<f64>,
    theta_dot: &DVector<f64>,
) -> ChainKinematics {
    velocities(&pose(model, base, theta), base, theta_dot)
}

/// `R_{i-1} ^{i-1}R_o,i`: joint `i`'s frame in world, from the previous body's rotation
/// `parent` (body -> world). Exactly `parent` when the origin rotation is the identity.
pub fn joint_frame(link: &Link, parent: &Matrix3<f64>) -> Matrix3<f64> {
    match link.origin_matrix() {
        None => *parent,
        Some(o) => parent * o,
    }
}

/// Linear and angular momentum, world frame (zero by default).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Momentum {
    /// Linear momentum, kg m/s.
    pub linear: Vector3<f64>,
    /// Angular momentum about the point named where it is computed, kg m^2/s.
    pub angular: Vector3<f64>,
}

/// World-frame inertia `R I R^T` of a body-frame tensor.
pub fn world_inertia(rotation: &Matrix3<f64>, inertia: &Matrix3<f64>) -> Matrix3<f64> {
    rotation * inertia * rotation.transpose()
}

/// Robot momentum `P_K` (Eq 13) and `L_K^p` about the grasp point `p_U` (spacecraft and
/// links, not the object).
pub fn robot_momentum(model: &RobotModel, k: &ChainKinematics) -> Momentum {
    let p_u = k.object.joint;
    let mut m = Momentum::default();
    for (i, b) in k.bodies.iter().enumerate() {
        let velocities = [b.joint_velocity, b.com_velocity, b.angular_velocity];
        add_momentum(
            &mut m,
            model.body(i),
            (&b.rotation, &b.com),
            velocities,
            &p_u,
        );
    }
    m
}

/// Adds one body's momentum to `m`, as [`robot_momentum`] sums it: of the body's rotation
/// and centre of mass `(R_i, r_i)` and its velocities `[pdot, rdot, w]`
/// ([`each_velocity`]), angular about `p_u`.
pub fn add_momentum(
    m: &mut Momentum,
    body: &crate::model::Body,
    (rotation, com): (&Matrix3<f64>, &Vector3<f64>),
    [_, com_velocity, w]: [Vector3<f64>; 3],
    p_u: &Vector3<f64>,
) {
    let p = com_velocity * body.mass;
    m.linear += p;
    m.angular += world_inertia(rotation, &body.inertia) * w + (com - p_u).cross(&p);
}

/// The object's momentum, angular part about the grasp point `p_U`, from the model's
/// object parameters.
pub fn object_momentum(model: &RobotModel, k: &ChainKinematics) -> Momentum {
    let o = &k.object;
    let p = o.com_velocity * model.object.mass;
    let angular = world_inertia(&o.rotation, &model.object.inertia) * o.angular_velocity
        + (o.com - o.joint).cross(&p);
    Momentum { linear: p, angular }
}

/// Skew matrix `[v]x` with `[v]x u = v x u` (Eq 15).
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    v.cross_matrix()
}

/// The 3x6 matrix `#(w)` of Eq 16, with `I w = #(w) I#` for `I# = [Ixx Ixy Ixz Iyy Iyz Izz]`.
pub fn inertia_rate_matrix(w: &Vector3<f64>) -> nalgebra::Matrix3x6<f64> {
    let (x, y, z) = (w[0], w[1], w[2]);
    nalgebra::Matrix3x6::new(
        x, y, z, 0.0, 0.0, 0.0, //
        0.0, x, 0.0, y, z, 0.0, //
        0.0, 0.0, x, 0.0, y, z,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ScenarioPreset, inertia_from_vector, inertia_to_vector, preset};

    fn zeros(n: usize) -> DVector<f64> {
        DVector::zeros(n)
    }

    #[test]
    fn straight_3dof_arm_at_rest_has_hand_checkable_positions() {
        let m = preset(ScenarioPreset::Paper3Dof);
        let k = forward(&m, &BaseState::at_rest(), &zeros(3), &zeros(3));
        // p_1 = r_0 + b_0 = (1,0,0); each link adds a = b = 0.2 along x.
        for (b, x) in k.bodies.iter().zip([0.0, 1.0, 1.4, 1.8]) {
            assert!(
                (b.joint - Vector3::new(x, 0.0, 0.0)).norm() < 1e-15,
                "{}",
                b.joint
            );
        }
        assert!((k.object.joint - Vector3::new(2.2, 0.0, 0.0)).norm() < 1e-15);
        assert!((k.object.com - Vector3::new(2.7, 0.0, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn joint_one_quarter_turn_swings_the_arm_to_y() {
        let m = preset(ScenarioPreset::Paper3Dof);
        let theta = DVector::from_vec(vec![std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
        let k = forward(&m, &BaseState::at_rest(), &theta, &zeros(3));
        // joint 1 at (1,0,0) rotates about z: the rest of the arm points along +y.
        assert!((k.object.joint - Vector3::new(1.0, 1.2, 0.0)).norm() < 1e-14);
        assert!((k.object.com - Vector3::new(1.0, 1.7, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn joint_rate_gives_rigid_rotation_velocities() {
        let m = preset(ScenarioPreset::Paper3Dof);
        let rate = DVector::from_vec(vec![2.0, 0.0, 0.0]);
        let k = forward(&m, &BaseState::at_rest(), &zeros(3), &rate);
        // Everything beyond joint 1 turns about z through (1,0,0) at 2 rad/s.
        let w = Vector3::new(0.0, 0.0, 2.0);
        for b in &k.bodies[1..] {
            assert_eq!(b.angular_velocity, w);
            let expect = w.cross(&(b.com - Vector3::new(1.0, 0.0, 0.0)));
            assert!((b.com_velocity - expect).norm() < 1e-14);
        }
        let expect_u = w.cross(&(k.object.com - Vector3::new(1.0, 0.0, 0.0)));
        assert!((k.object.com_velocity - expect_u).norm() < 1e-14);
    }

    #[test]
    fn rigid_base_rotation_momentum_matches_composite_inertia() {
        // Joints locked, base spinning about z at w: the robot's angular momentum about the
        // grasp point is sum(I_i w + m_i (r_i - p_U) x (w x r_i)).
        let m = preset(ScenarioPreset::Paper3Dof);
        let mut base = BaseState::at_rest();
        base.angular_velocity = Vector3::new(0.0, 0.0, 0.3);
        let k = forward(&m, &base, &zeros(3), &zeros(3));
        let mom = robot_momentum(&m, &k);
        let w = Vector3::new(0.0, 0.0, 0.3);
        let p_u = Vector3::new(2.2, 0.0, 0.0);
        let (mut lin, mut ang) = (Vector3::zeros(), Vector3::zeros());
        for (i, b) in k.bodies.iter().enumerate() {
            let body = m.body(i);
            let v = w.cross(&b.com);
            lin += body.mass * v;
            ang += body.inertia * w + body.mass * (b.com - p_u).cross(&v);
        }
        assert!((mom.linear - lin).norm() < 1e-12);
        assert!((mom.angular - ang).norm() < 1e-12);
        // Only the centres' y-velocities: m_i * 0.3 * x_i.
        let expect_py = 0.3 * (5.0 * 1.2 + 10.0 * 1.6 + 5.0 * 2.0);
        assert!((mom.linear.y - expect_py).abs() < 1e-12);
    }

    #[test]
    fn inertia_rate_matrix_matches_tensor_product() {
        let i = inertia_from_vector(&crate::model::InertiaVector::new(
            3.0, 0.1, -0.2, 4.0, 0.3, 5.0,
        ));
        let w = Vector3::new(0.7, -1.1, 0.4);
        assert!((inertia_rate_matrix(&w) * inertia_to_vector(&i) - i * w).norm() < 1e-15);
    }
}
