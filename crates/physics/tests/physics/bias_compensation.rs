//! The bias compensation of the base-rate noise (config `[bias_compensation]`,
//! docs/design.md section 14, "Bias compensation of the base-rate noise"): copies of the
//! data with more base-twist noise, extrapolated back to none.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::session::Identified;
use grapple_physics::identify::{BiasCompensation, IdentifyConfig, Method, NullSink, Preset};
use grapple_physics::model::{RobotModel, ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;
use grapple_physics::telemetry::AlignedSample;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Noise-free `duration` seconds of `p`, the truth model.
fn noise_free(p: ScenarioPreset, duration: f64) -> (RobotModel, Vec<AlignedSample>) {
    let truth = preset(p);
    let mut sc = Scenario::preset(p);
    sc.noise = NoiseLevel::None;
    sc.duration = duration;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    (truth, samples)
}

/// The contact method's LS lane in the grapple preset, compensated or not.
fn contact_ls(compensated: bool) -> IdentifyConfig {
    let mut cfg = IdentifyConfig::preset(Preset::Grapple);
    cfg.methods = vec![Method::Contact];
    cfg.estimators = vec![EstimatorKind::Ls];
    cfg.batch_s = 2.0;
    cfg.bias_compensation = compensated.then(BiasCompensation::default);
    cfg
}

fn run(model: &RobotModel, cfg: IdentifyConfig, samples: Vec<AlignedSample>) -> Identified {
    grapple_testkit::identify(model, cfg, samples, &mut NullSink)
}

/// The summary's errors against the truth, ten parameters in their units.
fn errors(out: &Identified) -> Vec<f64> {
    out.summary
        .iter()
        .map(|r| r.error_abs.expect("truth"))
        .collect()
}

/// Noise-free data stay exact: the fourth differences are the signal's (about 1e-7 of
/// each peak), below the meter's floor, so the copies add no noise and the summary is the
/// plain one to 1e-8 of each parameter's scale.
#[test]
fn noise_free_data_are_left_as_they_are() {
    let (truth, samples) = noise_free(ScenarioPreset::Paper3Dof, 8.0);
    let plain = run(&truth, contact_ls(false), samples.clone());
    let comp = run(&truth, contact_ls(true), samples);
    assert!(plain.report.bias_compensation.is_empty());
    let c = &comp.report.bias_compensation;
    assert_eq!(c.len(), 1);
    assert_eq!((c[0].method, c[0].replicates), (Method::Contact, 4));
    // Below the noise floor (1e-6 of each peak): no noise measured, none added.
    assert_eq!(c[0].noise_sd, [0.0; 6]);
    for (a, b) in plain.summary.iter().zip(&comp.summary) {
        assert_eq!(a.parameter, b.parameter);
        // In % of the parameter's error scale (the mass, |a_U|, the largest principal moment).
        let (pa, pb) = (
            a.error_percent.expect("truth"),
            b.error_percent.expect("truth"),
        );
        assert!(
            (pa - pb).abs() <= 1e-6,
            "{}: {} vs {} ({pa} vs {pb} %)",
            a.parameter,
            a.mean,
            b.mean
        );
    }
}

/// Each component's peak absolute value of the base twist `[v_0, w_0]` over `samples`.
fn twist_peaks(samples: &[AlignedSample]) -> [f64; 6] {
    std::array::from_fn(|k| {
        samples
            .iter()
            .map(|s| {
                let (v, w) = (s.base.linear_velocity, s.base.angular_velocity);
                [v.x, v.y, v.z, w.x, w.y, w.z][k].abs()
            })
            .fold(0.0, f64::max)
    })
}

/// White noise of `level` times each component's peak on the base twist, seeded.
fn with_base_noise(samples: &[AlignedSample], level: f64, seed: u64) -> Vec<AlignedSample> {
    let peak = twist_peaks(samples);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    samples
        .iter()
        .map(|s| {
            let e: [f64; 6] = std::array::from_fn(|k| {
                let z: f64 = StandardNormal.sample(&mut rng);
                level * peak[k] * z
            });
            let mut s = s.clone();
            s.base.linear_velocity += Vector3::new(e[0], e[1], e[2]);
            s.base.angular_velocity += Vector3::new(e[3], e[4], e[5]);
            s
        })
        .collect()
}

/// Base-twist noise at three times the paper's (4.2 % of each peak, white), on clean
/// force readings, so that the bias it causes (quadratic in it) stands above the random
/// error. Over four seeds the compensated mass and principal inertias are nearer the
/// truth than the plain ones (measured: 0.09 to 0.6 of the plain error; a shift of the
/// wrong sign, or twice the size, is further), and the meter reads the noise that was
/// added to within 5 %.
#[test]
fn the_compensation_removes_the_bias_of_base_rate_noise() {
    let (truth, clean) = noise_free(ScenarioPreset::Paper3Dof, 30.0);
    let level = 3.0 * 0.01 * 2f64.sqrt();
    let peak = twist_peaks(&clean);
    let (mut plain, mut comp) = ([0.0; 10], [0.0; 10]);
    for seed in 1..=4 {
        let noisy = with_base_noise(&clean, level, seed);
        let p = run(&truth, contact_ls(false), noisy.clone());
        let c = run(&truth, contact_ls(true), noisy);
        let sd = c.report.bias_compensation[0].noise_sd;
        for k in 0..6 {
            let added = level * peak[k];
            assert!(
                (sd[k] / added - 1.0).abs() < 0.05,
                "seed {seed} component {k}: measured {} added {added}",
                sd[k]
            );
        }
        for (k, (a, b)) in errors(&p).iter().zip(errors(&c)).enumerate() {
            plain[k] += a / 4.0;
            comp[k] += b / 4.0;
        }
    }
    eprintln!("plain {plain:?}\ncompensated {comp:?}");
    for k in [0, 4, 7, 9] {
        assert!(
            comp[k].abs() < 0.7 * plain[k].abs(),
            "parameter {k}: compensated {} plain {}",
            comp[k],
            plain[k]
        );
    }
}

/// The copies' kinematic-only windows, completed with the identifier's force integrals,
/// are the full builder's windows bit for bit, in both contact frames; and they are laid at
/// the same samples (docs/design.md section 14, "Bias compensation of the base-rate
/// noise"). Without the robot momentum and with each sample's shared pose
/// (`state_pose`), the contact rows are still the full builder's bit for bit.
#[test]
fn kinematic_windows_with_the_identifiers_forces_are_the_full_windows() {
    use grapple_physics::identify::regressor::{ContactFrame, state_pose};
    use grapple_physics::identify::windows::WindowBuilder;
    let truth = preset(ScenarioPreset::Paper7Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper7Dof);
    sc.duration = 3.0;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    for frame in [ContactFrame::Object, ContactFrame::World] {
        let mut config = IdentifyConfig::preset(Preset::Grapple).window;
        config.contact_frame = frame;
        let mut full = WindowBuilder::new(truth.clone(), config);
        let mut kinematic = WindowBuilder::kinematic(truth.clone(), config, true);
        let mut posed = WindowBuilder::kinematic(truth.clone(), config, false);
        let mut windows = 0;
        for s in &samples {
            let w = full.push(s);
            let e = kinematic.push_kinematic(s, None);
            let pose = state_pose(&truth, &s.base, &s.joint_position);
            let p = posed.push_kinematic(s, Some(&pose));
            let f = full.take_forces();
            assert_eq!(e.is_some(), f.is_some(), "laid at the same sample");
            assert_eq!(p.is_some(), f.is_some(), "laid at the same sample, posed");
            if let (Some(e), Some(p), Some(f)) = (e, p, f) {
                assert_eq!(e.complete(&f), w, "{frame:?} at {}", s.t);
                let contact = p.complete(&f).map(|w| w.contact);
                assert_eq!(contact, w.map(|w| w.contact), "posed, {frame:?} at {}", s.t);
                windows += usize::from(w.is_some());
            }
        }
        assert!(windows > 200, "{windows}");
    }
}
