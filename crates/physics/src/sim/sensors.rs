//! The sensor layer: samples the true state on each sensor's schedule, stamps it (rate,
//! jitter, clock offset, latency) and adds the scenario's noise. Emits measured and truth
//! [`Sample`]s in time order. See docs/design.md sections 5 and 16.

use super::free_floating::{FreeFloating, TrueState};
use super::noise::{NoiseChannel, NoiseSpec, VectorNoise};
use super::scenario::{Scenario, SensorTiming};
use crate::model::RobotModel;
use crate::telemetry::{
    BaseState, Channel, InertialParameters, JointState, Payload, Role, Sample, Wrench,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Per-component peak absolute values of every noisy signal over a run (the "signal
/// magnitude" the noise is scaled by).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SignalMagnitudes {
    /// Peak rotation angle of the base from its initial attitude, rad.
    pub attitude: f64,
    /// Base linear velocity (base frame), m/s.
    pub base_linear: [f64; 3],
    /// Base angular velocity (base frame), rad/s.
    pub base_angular: [f64; 3],
    /// Contact force (object frame), N.
    pub contact_force: [f64; 3],
    /// Contact torque (object frame), N m.
    pub contact_torque: [f64; 3],
    /// Wrist force (link n frame), N.
    pub wrist_force: [f64; 3],
    /// Wrist torque (link n frame), N m.
    pub wrist_torque: [f64; 3],
}

fn peak(acc: &mut [f64; 3], v: &Vector3<f64>) {
    for k in 0..3 {
        acc[k] = acc[k].max(v[k].abs());
    }
}

/// Sensor-frame readings of a true state: base state, contact wrench (object frame, torque
/// about `p_U`), wrist wrench (link n frame, torque about `p_n`).
pub fn sensor_readings(s: &TrueState) -> (BaseState, Wrench, Wrench) {
    let ru = s.kinematics.object.rotation.transpose();
    let rn = s
        .kinematics
        .bodies
        .last()
        .map_or(nalgebra::Matrix3::identity(), |b| b.rotation.transpose());
    let w = &s.wrenches;
    let contact = Wrench {
        force: ru * w.contact_force,
        torque: ru * w.contact_torque,
    };
    let wrist = Wrench {
        force: rn * w.wrist_force,
        torque: rn * w.wrist_torque,
    };
    (s.base, contact, wrist)
}

/// One sensor's schedule and stamping state.
struct Schedule {
    role: Role,
    timing: SensorTiming,
    period: f64,
    next: usize,
    count: usize,
    jitter: Option<(Normal<f64>, ChaCha8Rng)>,
}

impl Schedule {
    fn time(&self) -> Option<f64> {
        (self.next < self.count).then_some(self.next as f64 * self.period)
    }
}

fn to_ns(start: u64, t: f64) -> u64 {
    let ns = (t * 1e9).round();
    if ns >= 0.0 {
        start.saturating_add(ns as u64)
    } else {
        start.saturating_sub((-ns) as u64)
    }
}

/// Noise generators of the noisy channels.
struct Noises {
    attitude: VectorNoise,
    base_linear: VectorNoise,
    base_angular: VectorNoise,
    contact: [VectorNoise; 2],
    wrist: [VectorNoise; 2],
}

/// Runs a scenario on `truth` and hands every sample, in time order, to `emit`. With noise,
/// the run is made twice: once to find the signal magnitudes, once to emit. `progress`
/// gets the simulated time (s) now and then. Returns the magnitudes used.
pub fn run<E>(
    scenario: &Scenario,
    truth: &RobotModel,
    mut emit: impl FnMut(Sample) -> Result<(), E>,
    mut progress: impl FnMut(f64),
) -> Result<SignalMagnitudes, E> {
    let mags = signal_magnitudes(scenario, truth)?;
    let mut noises = Noises::new(scenario, &mags);
    emit(object_truth(scenario, truth))?;
    let names = truth.joint_names();
    let start = scenario.start_time_ns;
    pass(
        scenario,
        truth,
        |sched, s| {
            let t = s.t;
            let stamp = t
                + sched.timing.clock_offset
                + sched.jitter.as_mut().map_or(0.0, |(d, r)| d.sample(r));
            let log = to_ns(start, t + sched.timing.latency);
            let (measured, true_payload) = noises.measure(sched.role, s, &names);
            emit(Sample {
                channel: Channel {
                    role: sched.role,
                    truth: false,
                },
                log_time_ns: log,
                stamp_ns: to_ns(start, stamp),
                payload: measured,
            })?;
            emit(Sample {
                channel: Channel {
                    role: sched.role,
                    truth: true,
                },
                log_time_ns: log,
                stamp_ns: to_ns(start, t),
                payload: true_payload,
            })
        },
        &mut progress,
    )?;
    Ok(mags)
}

/// The peaks of every noisy signal over a noise-free pass (none without noise).
fn signal_magnitudes<E>(scenario: &Scenario, truth: &RobotModel) -> Result<SignalMagnitudes, E> {
    let mut m = SignalMagnitudes::default();
    if scenario.noise.base_spec().is_none() && scenario.noise.force_spec().is_none() {
        return Ok(m);
    }
    pass(
        scenario,
        truth,
        |_, s| {
            let (b, c, w) = sensor_readings(s);
            m.attitude = m.attitude.max(b.orientation.angle());
            peak(&mut m.base_linear, &b.linear_velocity);
            peak(&mut m.base_angular, &b.angular_velocity);
            peak(&mut m.contact_force, &c.force);
            peak(&mut m.contact_torque, &c.torque);
            peak(&mut m.wrist_force, &w.force);
            peak(&mut m.wrist_torque, &w.torque);
            Ok::<(), E>(())
        },
        |_| {},
    )?;
    Ok(m)
}

/// The true object parameters, once at the start.
fn object_truth(scenario: &Scenario, truth: &RobotModel) -> Sample {
    let o = &truth.object;
    Sample {
        channel: Channel {
            role: Role::ObjectInertia,
            truth: true,
        },
        log_time_ns: scenario.start_time_ns,
        stamp_ns: scenario.start_time_ns,
        payload: Payload::Inertia(InertialParameters {
            mass: o.mass,
            com: o.a,
            inertia: o.inertia,
        }),
    }
}

impl Noises {
    /// The generators of a scenario, scaled by the signal magnitudes, one random stream
    /// per channel.
    fn new(scenario: &Scenario, mags: &SignalMagnitudes) -> Self {
        let make = |channel: NoiseChannel, mag: [f64; 3]| {
            let (spec, role) = match channel {
                NoiseChannel::BaseAttitude
                | NoiseChannel::BaseLinearVelocity
                | NoiseChannel::BaseAngularVelocity => (scenario.noise.base_spec(), Role::Base),
                NoiseChannel::ContactForce | NoiseChannel::ContactTorque => {
                    (scenario.noise.force_spec(), Role::Contact)
                }
                NoiseChannel::WristForce | NoiseChannel::WristTorque => {
                    (scenario.noise.force_spec(), Role::Wrist)
                }
            };
            let spec = match &scenario.noise_channels {
                Some(list) if !list.contains(&channel) => NoiseSpec::NONE,
                _ => spec,
            };
            let period = 1.0 / scenario.rate(&timing(scenario, role));
            VectorNoise::new(spec, mag, period, scenario.seed, channel.stream())
        };
        Self {
            attitude: make(NoiseChannel::BaseAttitude, [mags.attitude; 3]),
            base_linear: make(NoiseChannel::BaseLinearVelocity, mags.base_linear),
            base_angular: make(NoiseChannel::BaseAngularVelocity, mags.base_angular),
            contact: [
                make(NoiseChannel::ContactForce, mags.contact_force),
                make(NoiseChannel::ContactTorque, mags.contact_torque),
            ],
            wrist: [
                make(NoiseChannel::WristForce, mags.wrist_force),
                make(NoiseChannel::WristTorque, mags.wrist_torque),
            ],
        }
    }

    /// The measured and the true payload of sensor `role` at the true state `s` (`names`:
    /// the joint names).
    fn measure(&mut self, role: Role, s: &TrueState, names: &[String]) -> (Payload, Payload) {
        let t = s.t;
        let (base, contact, wrist) = sensor_readings(s);
        match role {
            Role::Base => {
                let d = self.attitude.next(t);
                let mut b = base;
                b.orientation =
                    base.orientation * UnitQuaternion::from_scaled_axis(Vector3::from(d));
                b.linear_velocity += Vector3::from(self.base_linear.next(t));
                b.angular_velocity += Vector3::from(self.base_angular.next(t));
                (Payload::Base(b), Payload::Base(base))
            }
            Role::Joints => {
                let j = JointState {
                    names: names.to_vec(),
                    position: s.joints.position.clone(),
                    velocity: s.joints.velocity.clone(),
                };
                (Payload::Joints(j.clone()), Payload::Joints(j))
            }
            Role::Wrist | Role::Contact => {
                let (w, n) = if role == Role::Wrist {
                    (wrist, &mut self.wrist)
                } else {
                    (contact, &mut self.contact)
                };
                let noisy = Wrench {
                    force: w.force + Vector3::from(n[0].next(t)),
                    torque: w.torque + Vector3::from(n[1].next(t)),
                };
                (Payload::Wrench(noisy), Payload::Wrench(w))
            }
            Role::ObjectInertia => unreachable!("not a scheduled sensor"),
        }
    }
}

fn timing(scenario: &Scenario, role: Role) -> SensorTiming {
    match role {
        Role::Base => scenario.sensors.base,
        Role::Joints => scenario.sensors.joints,
        Role::Wrist => scenario.sensors.wrist,
        _ => scenario.sensors.contact,
    }
}

/// One simulation pass over the merged sensor schedules.
fn pass<E>(
    scenario: &Scenario,
    truth: &RobotModel,
    mut each: impl FnMut(&mut Schedule, &TrueState) -> Result<(), E>,
    mut progress: impl FnMut(f64),
) -> Result<(), E> {
    let mut sim = FreeFloating::new(
        truth.clone(),
        scenario.trajectory.clone(),
        scenario.max_step,
    );
    let mut schedules: Vec<Schedule> = Role::SENSORS
        .iter()
        .enumerate()
        .map(|(i, &role)| {
            let timing = timing(scenario, role);
            let rate = scenario.rate(&timing);
            let jitter = (timing.stamp_jitter > 0.0).then(|| {
                let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
                rng.set_stream(100 + i as u64);
                (
                    Normal::new(0.0, timing.stamp_jitter).expect("validated jitter"),
                    rng,
                )
            });
            Schedule {
                role,
                timing,
                period: 1.0 / rate,
                next: 0,
                count: (scenario.duration * rate + 1e-9).floor() as usize + 1,
                jitter,
            }
        })
        .collect();
    let mut state: Option<TrueState> = None;
    let mut last_report = 0.0;
    let next = |schedules: &[Schedule]| {
        schedules
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.time().map(|t| (i, t)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    while let Some((i, t)) = next(&schedules) {
        if state.as_ref().is_none_or(|s| s.t != t) {
            state = Some(sim.state_at(t));
        }
        let s = state.as_ref().expect("state was just computed");
        each(&mut schedules[i], s)?;
        schedules[i].next += 1;
        if t - last_report >= 1.0 {
            last_report = t;
            progress(t);
        }
    }
    progress(scenario.duration);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ScenarioPreset, preset};
    use crate::sim::noise::NoiseLevel;
    use crate::telemetry::{Payload, Role};

    /// Paper noise on the base angular velocity and the contact force only: those two
    /// differ from the truth on every sample, every other channel reads it exactly.
    #[test]
    fn noise_channels_put_the_noise_on_the_named_channels_only() {
        let truth = preset(ScenarioPreset::Paper3Dof);
        let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
        sc.noise = NoiseLevel::Paper;
        sc.duration = 1.0;
        sc.noise_channels = Some(vec![
            NoiseChannel::BaseAngularVelocity,
            NoiseChannel::ContactForce,
        ]);
        let mut pending: Option<Sample> = None;
        let mut counts = [0usize; 3];
        run(
            &sc,
            &truth,
            |s: Sample| -> Result<(), ()> {
                if !s.channel.truth {
                    pending = Some(s);
                    return Ok(());
                }
                let Some(m) = pending.take() else {
                    return Ok(());
                };
                match (m.payload, s.payload) {
                    (Payload::Base(m), Payload::Base(t)) => {
                        assert_ne!(m.angular_velocity, t.angular_velocity);
                        assert_eq!(m.linear_velocity, t.linear_velocity);
                        assert_eq!(m.orientation, t.orientation);
                        counts[0] += 1;
                    }
                    (Payload::Wrench(m), Payload::Wrench(t)) if s.channel.role == Role::Contact => {
                        assert_ne!(m.force, t.force);
                        assert_eq!(m.torque, t.torque);
                        counts[1] += 1;
                    }
                    (Payload::Wrench(m), Payload::Wrench(t)) => {
                        assert_eq!((m.force, m.torque), (t.force, t.torque));
                        counts[2] += 1;
                    }
                    (m, t) => assert_eq!(m, t),
                }
                Ok(())
            },
            |_| {},
        )
        .unwrap();
        assert!(counts.iter().all(|&n| n >= 200), "{counts:?}");
    }
}
