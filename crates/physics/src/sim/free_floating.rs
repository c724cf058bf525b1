//! Time integration of the free-floating system: the base attitude follows the base angular
//! rate that keeps momentum zero; the base position follows from the fixed system centre of
//! mass. Produces the exact (noise-free) state at any requested time. See docs/design.md section 5.

use super::dynamics::{self, Accelerations, SensorWrenches};
use super::trajectory::{CosineAcceleration, JointMotion};
use crate::kinematics::{BaseState, ChainKinematics, forward};
use crate::model::RobotModel;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// The noise-free state of the system at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct TrueState {
    /// Time, s since the start of the run.
    pub t: f64,
    /// Base pose (world) and twist (base frame).
    pub base: BaseState,
    /// Joint angles, rates and accelerations.
    pub joints: JointMotion,
    /// Kinematics of every body, world frame.
    pub kinematics: ChainKinematics,
    /// Accelerations of every body, world frame.
    pub accelerations: Accelerations,
    /// Sensor wrenches, world frame.
    pub wrenches: SensorWrenches,
}

/// Integrates the base attitude with classical RK4 on the unit quaternion (renormalised
/// after each step), in steps no longer than `max_step`.
#[derive(Debug, Clone)]
pub struct FreeFloating {
    model: RobotModel,
    trajectory: CosineAcceleration,
    max_step: f64,
    t: f64,
    attitude: UnitQuaternion<f64>,
    com_world: Vector3<f64>,
}

impl FreeFloating {
    /// Starts at t = 0 with the base at the world origin, aligned with the world, at rest.
    pub fn new(model: RobotModel, trajectory: CosineAcceleration, max_step: f64) -> Self {
        let m0 = trajectory.at(model.dof(), 0.0);
        let com_world = dynamics::system_com_in_base(&model, &m0);
        Self {
            model,
            trajectory,
            max_step,
            t: 0.0,
            attitude: UnitQuaternion::identity(),
            com_world,
        }
    }

    /// The model being simulated.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    fn attitude_rate(&self, t: f64, q: &Quaternion<f64>) -> Quaternion<f64> {
        let motion = self.trajectory.at(self.model.dof(), t);
        let (_, w) = dynamics::zero_momentum_base_twist(&self.model, &motion);
        q * Quaternion::from_parts(0.0, w) * 0.5
    }

    fn rk4_step(&mut self, h: f64) {
        let t = self.t;
        let q = *self.attitude.quaternion();
        let k1 = self.attitude_rate(t, &q);
        let k2 = self.attitude_rate(t + h / 2.0, &(q + k1 * (h / 2.0)));
        let k3 = self.attitude_rate(t + h / 2.0, &(q + k2 * (h / 2.0)));
        let k4 = self.attitude_rate(t + h, &(q + k3 * h));
        let next = q + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        self.attitude = UnitQuaternion::from_quaternion(next);
        self.t = t + h;
    }

    /// Advances to `t` (s, not before the current time) and returns the state there.
    pub fn state_at(&mut self, t: f64) -> TrueState {
        let span = t - self.t;
        if span > 0.0 {
            let steps = (span / self.max_step).ceil().max(1.0) as usize;
            let h = span / steps as f64;
            for _ in 0..steps {
                self.rk4_step(h);
            }
            self.t = t;
        }
        self.evaluate()
    }

    fn evaluate(&self) -> TrueState {
        let motion = self.trajectory.at(self.model.dof(), self.t);
        let (v, w) = dynamics::zero_momentum_base_twist(&self.model, &motion);
        let com_b = dynamics::system_com_in_base(&self.model, &motion);
        let base = BaseState {
            position: self.com_world - self.attitude * com_b,
            orientation: self.attitude,
            linear_velocity: v,
            angular_velocity: w,
        };
        let kinematics = forward(&self.model, &base, &motion.position, &motion.velocity);
        let accelerations = dynamics::accelerations(&self.model, &kinematics, &motion);
        let wrenches = dynamics::sensor_wrenches(&self.model, &kinematics, &accelerations);
        TrueState {
            t: self.t,
            base,
            joints: motion,
            kinematics,
            accelerations,
            wrenches,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ScenarioPreset, preset};
    use crate::sim::dynamics::total_momentum;

    #[test]
    fn momentum_stays_zero_and_centre_of_mass_fixed() {
        let model = preset(ScenarioPreset::Paper3Dof);
        let mut sim = FreeFloating::new(model.clone(), CosineAcceleration::default(), 1e-3);
        let c0 = sim.com_world;
        for k in 1..=200 {
            let s = sim.state_at(k as f64 * 0.05);
            let p = total_momentum(&model, &s.kinematics);
            assert!(p.norm() < 1e-10, "momentum {p} at t = {}", s.t);
            let mut c = s.kinematics.object.com * model.object.mass;
            for (i, b) in s.kinematics.bodies.iter().enumerate() {
                c += b.com * model.body(i).mass;
            }
            assert!((c / model.total_mass() - c0).norm() < 1e-12);
        }
    }

    #[test]
    fn accelerations_match_finite_differences_of_velocities() {
        let model = preset(ScenarioPreset::Paper7Dof);
        let mut sim = FreeFloating::new(model, CosineAcceleration::default(), 1e-4);
        let h = 1e-4;
        let a = sim.state_at(1.3 - h);
        let b = sim.state_at(1.3);
        let c = sim.state_at(1.3 + h);
        for i in 0..b.kinematics.bodies.len() {
            let fd = (c.kinematics.bodies[i].com_velocity - a.kinematics.bodies[i].com_velocity)
                / (2.0 * h);
            let scale = b.accelerations.com[i].norm().max(1e-3);
            assert!(
                (fd - b.accelerations.com[i]).norm() < 1e-5 * scale,
                "body {i}"
            );
            let fdw = (c.kinematics.bodies[i].angular_velocity
                - a.kinematics.bodies[i].angular_velocity)
                / (2.0 * h);
            assert!(
                (fdw - b.accelerations.angular[i]).norm()
                    < 1e-5 * b.accelerations.angular[i].norm().max(1e-3)
            );
        }
        let fd = (c.kinematics.object.com_velocity - a.kinematics.object.com_velocity) / (2.0 * h);
        assert!(
            (fd - b.accelerations.object_com).norm() < 1e-5 * b.accelerations.object_com.norm()
        );
    }
}
