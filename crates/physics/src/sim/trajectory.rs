//! Prescribed joint trajectories (the paper's Table 3 by default). See docs/design.md section 5.

use super::scenario::ScenarioError;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};

/// Joint motion with `thetaddot_i(t) = amplitude_i cos(2 pi frequency_i t)`, starting at rest
/// at zero: `thetadot_i = A/w sin(w t)`, `theta_i = A/w^2 (1 - cos(w t))` with `w = 2 pi f`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CosineAcceleration {
    /// Peak joint acceleration per joint, rad/s^2 (one value applies to every joint).
    pub amplitude: Vec<f64>,
    /// Frequency per joint, Hz (one value applies to every joint).
    pub frequency: Vec<f64>,
}

impl Default for CosineAcceleration {
    /// Table 3: `2 pi cos(pi t)` rad/s^2 on every joint.
    fn default() -> Self {
        Self {
            amplitude: vec![2.0 * std::f64::consts::PI],
            frequency: vec![0.5],
        }
    }
}

/// Joint angles, rates and accelerations at one time, chain order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMotion {
    /// Angles, rad.
    pub position: DVector<f64>,
    /// Rates, rad/s.
    pub velocity: DVector<f64>,
    /// Accelerations, rad/s^2.
    pub acceleration: DVector<f64>,
}

impl CosineAcceleration {
    /// Checks the vectors have one entry or `dof` entries, all finite, frequencies positive.
    pub fn validate(&self, dof: usize) -> Result<(), ScenarioError> {
        for (name, v) in [
            ("amplitude", &self.amplitude),
            ("frequency", &self.frequency),
        ] {
            let key = format!("trajectory.{name}");
            if v.len() != 1 && v.len() != dof {
                return Err(ScenarioError::value(
                    &key,
                    format!("needs 1 or {dof} entries, got {}", v.len()),
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(ScenarioError::value(&key, "has a non-finite entry"));
            }
        }
        if self.frequency.iter().any(|&f| f <= 0.0) {
            return Err(ScenarioError::value(
                "trajectory.frequency",
                "must be positive",
            ));
        }
        Ok(())
    }

    fn pick(v: &[f64], i: usize) -> f64 {
        if v.len() == 1 { v[0] } else { v[i] }
    }

    /// Evaluates the motion of `dof` joints at time `t` (s).
    pub fn at(&self, dof: usize, t: f64) -> JointMotion {
        let mut m = JointMotion {
            position: DVector::zeros(dof),
            velocity: DVector::zeros(dof),
            acceleration: DVector::zeros(dof),
        };
        for i in 0..dof {
            let a = Self::pick(&self.amplitude, i);
            let w = 2.0 * std::f64::consts::PI * Self::pick(&self.frequency, i);
            let (s, c) = (w * t).sin_cos();
            m.acceleration[i] = a * c;
            m.velocity[i] = a / w * s;
            m.position[i] = a / (w * w) * (1.0 - c);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table3_profile_is_consistent() {
        let tr = CosineAcceleration::default();
        let m = tr.at(3, 0.5);
        // theta = (2/pi)(1 - cos(pi/2)) = 2/pi; thetadot = 2 sin(pi/2) = 2; thetaddot = 0.
        assert!((m.position[0] - 2.0 / std::f64::consts::PI).abs() < 1e-15);
        assert!((m.velocity[2] - 2.0).abs() < 1e-15);
        assert!(m.acceleration[1].abs() < 1e-14);
        // Central differences reproduce the derivatives.
        let h = 1e-5;
        let (p, q) = (tr.at(3, 0.3 - h), tr.at(3, 0.3 + h));
        let mid = tr.at(3, 0.3);
        assert!(((q.position[0] - p.position[0]) / (2.0 * h) - mid.velocity[0]).abs() < 1e-8);
        assert!(((q.velocity[0] - p.velocity[0]) / (2.0 * h) - mid.acceleration[0]).abs() < 1e-8);
    }
}
