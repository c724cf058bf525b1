//! The spacecraft model's stated uncertainty (config `[spacecraft_uncertainty]`,
//! docs/design.md section 14): the re-solves against the moved models give the change of
//! the estimate that a wrong spacecraft model causes, and widen the intervals by it.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::sensitivity::{SIGMA_POINT, SpacecraftUncertainty};
use grapple_physics::identify::{
    IdentifyConfig, Method, Preset as IdPreset, RANDOM_ERROR_ONLY, WITH_SPACECRAFT_MODEL,
};
use grapple_physics::model::{ScenarioPreset, SpacecraftMove, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;
use nalgebra::Vector3;

/// Noise-free 3-DOF data identified against a spacecraft 5 % too heavy (or with a 5 %
/// too large inertia): the estimate is exact at the true model, so to first order the
/// momentum LS error is the change per stated standard deviation (the central difference
/// of the two sigma points) divided by 1.05 (the deviation is 5 % of the wrong model). A re-solve that goes wrong (a model not moved, windows paired wrongly,
/// other row weights) breaks the agreement.
#[test]
fn a_stated_move_predicts_the_error_of_a_model_that_wrong() {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 8.0;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    for (name, wrong, stated) in [
        (
            "mass",
            SpacecraftMove {
                mass: 0.05,
                centroid: Vector3::zeros(),
                inertia: 0.0,
            },
            SpacecraftUncertainty {
                mass: 0.05,
                ..Default::default()
            },
        ),
        (
            "inertia",
            SpacecraftMove {
                mass: 0.0,
                centroid: Vector3::zeros(),
                inertia: 0.05,
            },
            SpacecraftUncertainty {
                inertia: 0.05,
                ..Default::default()
            },
        ),
    ] {
        let analysis = wrong.apply(&truth);
        let mut cfg = IdentifyConfig::preset(IdPreset::Grapple);
        cfg.hampel = None;
        cfg.smooth = None;
        cfg.methods = vec![Method::Momentum];
        cfg.estimators = vec![EstimatorKind::Ls];
        cfg.batch_s = 2.0;
        cfg.spacecraft_uncertainty = Some(stated);
        let out = grapple_testkit::identify(
            &analysis,
            cfg,
            samples.clone(),
            &mut grapple_physics::identify::NullSink,
        );
        let s = &out.report.spacecraft_model;
        assert_eq!(s.len(), 1, "{name}: one method");
        assert_eq!(s[0].shifts.len(), 1, "{name}: one move stated");
        assert_eq!(s[0].shifts[0].name, name);
        // The central difference per standard deviation.
        let (plus, minus) = (s[0].shifts[0].plus, s[0].shifts[0].minus);
        let shift: [f64; 10] = std::array::from_fn(|k| (plus[k] - minus[k]) / (2.0 * SIGMA_POINT));
        let rows: Vec<_> = out.summary.iter().collect();
        assert_eq!(rows.len(), 10);
        let centroid_largest = (1..4).map(|k| shift[k].abs()).fold(0.0, f64::max);
        let mut moved = 0;
        for (k, r) in rows.iter().enumerate() {
            let (error, predicted) = (r.error_abs.expect("truth"), shift[k] / 1.05);
            eprintln!(
                "DEBUG {name} {} ratio {} rel-to-centroid-largest {}",
                r.parameter,
                error / predicted,
                (error - predicted).abs() / centroid_largest
            );
            // First order: the centroid is a ratio of estimated moments and the inertia
            // is taken about it, so the estimate is not linear in the model. Measured:
            // within 1 % on m and the inertia, within 5 % of the largest centroid shift.
            let tolerance = if (1..4).contains(&k) {
                0.15 * centroid_largest
            } else {
                0.03 * predicted.abs()
            };
            assert!(
                (error - predicted).abs() <= tolerance,
                "{name} {}: error {error}, shift / 1.05 {predicted}",
                r.parameter
            );
            moved += usize::from(shift[k] != 0.0);
            // The interval: the random part (batch means) widened by 1.96 sigma of the
            // model, and it says so.
            let random = out.report.uncertainty[0].half_width_95[k];
            let ci = r.ci95.expect("an interval");
            let expected = random.hypot(1.959963984540054 * s[0].sigma[k]);
            assert!(
                (ci - expected).abs() <= 1e-12 * expected,
                "{name} {}",
                r.parameter
            );
            assert!(ci > random, "{name} {}", r.parameter);
            assert_eq!(r.ci95_covers, Some(WITH_SPACECRAFT_MODEL));
        }
        assert_eq!(moved, 10, "{name}: the move changed {moved} parameters");
    }
}

/// The contact method needs the spacecraft only through its kinematics, the momentum
/// method through its momentum: the same stated uncertainty moves the momentum estimate
/// far more. Without a statement the intervals stay random error only.
#[test]
fn the_spacecraft_model_weighs_on_the_momentum_method() {
    let truth = preset(ScenarioPreset::Paper7Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper7Dof);
    sc.duration = 12.0;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    let analysis = sc.analysis_model(&truth);
    let mut cfg = IdentifyConfig::preset(IdPreset::Grapple);
    cfg.estimators = vec![EstimatorKind::Ls];
    cfg.batch_s = 3.0;
    let plain = grapple_testkit::identify(
        &analysis,
        cfg.clone(),
        samples.clone(),
        &mut grapple_physics::identify::NullSink,
    );
    assert!(plain.report.spacecraft_model.is_empty());
    assert!(
        plain
            .summary
            .iter()
            .all(|r| r.ci95_covers == Some(RANDOM_ERROR_ONLY))
    );
    cfg.spacecraft_uncertainty = Some(SpacecraftUncertainty {
        mass: 0.05,
        centroid: 0.02,
        inertia: 0.05,
    });
    let stated = grapple_testkit::identify(
        &analysis,
        cfg,
        samples,
        &mut grapple_physics::identify::NullSink,
    );
    // The estimates themselves do not change.
    for (a, b) in plain.summary.iter().zip(&stated.summary) {
        assert_eq!(a.mean.to_bits(), b.mean.to_bits(), "{}", a.parameter);
        // Wider where the model weighs (not visibly so for the contact mass).
        assert!(b.ci95 >= a.ci95, "{} {}", b.method.name(), b.parameter);
        if b.method == Method::Momentum {
            assert!(b.ci95 > a.ci95, "momentum {}", b.parameter);
        }
    }
    let sigma = |m: Method| {
        stated
            .report
            .spacecraft_model
            .iter()
            .find(|s| s.method == m)
            .expect("both methods")
            .sigma
    };
    let (momentum, contact) = (sigma(Method::Momentum), sigma(Method::Contact));
    for k in 0..10 {
        assert!(
            momentum[k] > 10.0 * contact[k],
            "parameter {k}: sigma momentum {} contact {}",
            momentum[k],
            contact[k]
        );
    }
}
