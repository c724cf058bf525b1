//! The physically consistent LS lane (`ls-physical`, docs/design.md section 14): exact on
//! noise-free data wherever LS is, a physical body at every window, and with a 95 %
//! interval like every default one-step lane.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::{
    IdentifyConfig, MOMENTUM_PHYSICAL_UNSTATED, Method, Physical, Preset as IdPreset,
    RANDOM_ERROR_ONLY, SpacecraftUncertainty,
};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::{Scenario, analysis_model};

/// Noise-free, both presets' robots (the 3-DOF object is a thin plate on the physical
/// boundary): the physical lane identifies both methods to 1e-6 and is
/// a physical body at every window once the data determine all ten parameters.
#[test]
fn physical_lane_is_exact_and_physical_on_noise_free_data() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        let truth = preset(p);
        let mut sc = Scenario::preset(p);
        sc.noise = NoiseLevel::None;
        sc.duration = 6.0;
        let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
        // The grapple preset without its filters (the smoother bends even noise-free data
        // by ~1e-4, docs/design.md section 12): what is tested is the estimator.
        let mut cfg = IdentifyConfig::preset(IdPreset::Grapple);
        cfg.hampel = None;
        cfg.smooth = None;
        cfg.set_estimators(vec![EstimatorKind::PhysicalLs, EstimatorKind::Ls]);
        let mut rows = grapple_testkit::Rows::default();
        let out = grapple_testkit::identify(&truth, cfg, samples, &mut rows);
        let ip = grapple_testkit::object_truth(&truth);
        for m in [Method::Contact, Method::Momentum] {
            let last = out
                .report
                .final_estimates
                .iter()
                .find(|r| r.method == m && r.estimator == EstimatorKind::PhysicalLs)
                .expect("a physical lane per method");
            let e = grapple_testkit::worst_error(&last.parameters, &ip);
            assert!(e.iter().all(|x| *x < 1e-6), "{p:?} {m:?}: {e:?}");
            let lane: Vec<_> = rows
                .estimates
                .iter()
                .filter(|r| r.method == m && r.estimator == EstimatorKind::PhysicalLs)
                .collect();
            // After the first second every window's estimate is a body (before it the
            // normal equations are still rank-deficient and the mass may be unknown).
            let late = lane.iter().filter(|r| r.t > 1.0);
            for r in late {
                assert_eq!(
                    r.physical,
                    Physical::Yes,
                    "{p:?} {m:?} at {} s: {:?}",
                    r.t,
                    r.physical_reason
                );
            }
        }
    }
}

/// Under noise the unconstrained LS estimate of the plate often leaves the physical set;
/// the physical lane never does, every default lane carries an interval, and the
/// physical lane's summary stays within the LS interval of the LS summary.
#[test]
fn physical_lane_stays_physical_and_close_to_ls_under_noise() {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.duration = 40.0;
    sc.seed = 7;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    let cfg = IdentifyConfig::preset(IdPreset::Grapple);
    let mut rows = grapple_testkit::Rows::default();
    let out = grapple_testkit::identify(&truth, cfg, samples, &mut rows);
    let unphysical = rows
        .estimates
        .iter()
        .filter(|r| r.estimator == EstimatorKind::PhysicalLs && r.t > 5.0)
        .filter(|r| r.physical != Physical::Yes)
        .count();
    assert_eq!(unphysical, 0);
    let summary = &out.summary;
    for est in [
        EstimatorKind::Ls,
        EstimatorKind::Rls,
        EstimatorKind::PhysicalLs,
    ] {
        let n = summary
            .iter()
            .filter(|r| r.method == Method::Contact && r.estimator == est)
            .filter(|r| r.ci95.is_some_and(|c| c > 0.0 && c.is_finite()))
            .count();
        assert_eq!(n, 10, "{est:?}: {n} of 10 parameters have an interval");
    }
    for r in summary
        .iter()
        .filter(|r| r.method == Method::Contact && r.estimator == EstimatorKind::PhysicalLs)
    {
        let ls = summary
            .iter()
            .find(|s| {
                s.method == Method::Contact
                    && s.estimator == EstimatorKind::Ls
                    && s.parameter == r.parameter
            })
            .unwrap();
        assert!(
            (r.mean - ls.mean).abs() <= ls.ci95.unwrap(),
            "{}: physical {} vs LS {} +- {}",
            r.parameter,
            r.mean,
            ls.mean,
            ls.ci95.unwrap()
        );
    }
}

/// The momentum method on 3-DOF with the preset's spacecraft-model errors: its LS estimate
/// lies far outside the physical set (Iyy and Izz near -30 kg m^2) and moves window by
/// window.
/// - The physical lane must move with it: no run of windows with the lane's inertia (what
///   its solve decides; its mass and centroid are LS's) bit for bit unchanged while LS's
///   changed. (The Levenberg-Marquardt solve held its warm start from 1.34 s to the end of
///   `paper-3dof`, 9867 windows.)
/// - On that biased fit it must not move further from the truth than LS beyond LS's own
///   95 % half-width, in any parameter: its mass and centroid are LS's (the ten-parameter
///   projection took the mass from 107 kg to 136 kg, truth 100 kg), and its inertia is no
///   further than LS's.
#[test]
fn no_physical_lane_is_frozen_while_its_ls_moves_nor_further_from_the_truth() {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.duration = 12.0;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    // Identified with the recording's analysis model: the spacecraft's mass and centroid
    // wrong as the preset states, which biases the momentum method.
    let errors = sc.errors_applied().expect("the preset's model errors");
    let analysis = analysis_model(&truth, &errors);
    let mut cfg = IdentifyConfig::preset(IdPreset::Grapple);
    cfg.set_estimators(vec![EstimatorKind::PhysicalLs, EstimatorKind::Ls]);
    // Four batches in 12 s, so that the summary has intervals.
    cfg.batch_s = 3.0;
    let mut rows = grapple_testkit::Rows::default();
    let out = grapple_testkit::identify(&analysis, cfg, samples, &mut rows);
    for m in [Method::Contact, Method::Momentum] {
        let lane = |e: EstimatorKind| -> Vec<(f64, Vec<u64>)> {
            rows.estimates
                .iter()
                .filter(|r| r.method == m && r.estimator == e && r.t > 2.0)
                .map(|r| (r.t, r.parameters.inertia.map(f64::to_bits).to_vec()))
                .collect()
        };
        let (physical, ls) = (lane(EstimatorKind::PhysicalLs), lane(EstimatorKind::Ls));
        assert_eq!(physical.len(), ls.len(), "{m:?}");
        assert!(physical.len() > 500, "{m:?}: {} windows", physical.len());
        let mut run = 0;
        for k in 1..physical.len() {
            let held = physical[k].1 == physical[k - 1].1 && ls[k].1 != ls[k - 1].1;
            run = if held { run + 1 } else { 0 };
            assert!(
                run < 3,
                "{m:?}: the physical lane held still to {} s while LS moved",
                physical[k].0
            );
        }
    }
    let summary = |e: EstimatorKind| -> Vec<_> {
        out.summary
            .iter()
            .filter(|r| r.method == Method::Momentum && r.estimator == e)
            .collect()
    };
    let (physical, ls) = (
        summary(EstimatorKind::PhysicalLs),
        summary(EstimatorKind::Ls),
    );
    assert_eq!(physical.len(), 10);
    let outside = ls.iter().filter(|r| r.physical != Physical::Yes).count();
    assert!(
        outside == 10,
        "the momentum LS of this test must be nonphysical"
    );
    for (p, l) in physical.iter().zip(&ls) {
        assert_eq!(p.parameter, l.parameter);
        // Said beside every interval: a bias every batch shares is not in it.
        assert_eq!(l.ci95_covers, Some(RANDOM_ERROR_ONLY), "{}", l.parameter);
        if ["m", "ax", "ay", "az"].contains(&p.parameter) {
            assert_eq!(p.mean.to_bits(), l.mean.to_bits(), "{}", p.parameter);
            continue;
        }
        let truth = l.truth.expect("the recording's truth");
        let half_width = l.ci95.expect("an LS interval");
        assert!(
            (p.mean - truth).abs() <= (l.mean - truth).abs() + half_width,
            "{}: physical {} further from {truth} than LS {} +- {half_width}",
            p.parameter,
            p.mean,
            l.mean
        );
    }
}

/// The default-lane rule on a run (docs/design.md section 14): with the grapple preset and
/// no `[spacecraft_uncertainty]`, the momentum method has no `ls-physical` lane (no row, no
/// summary, and the report says why) while the contact method has one; with the
/// uncertainty stated, or the estimators listed explicitly, the momentum method has it.
#[test]
fn momentum_ls_physical_runs_by_default_only_with_a_stated_spacecraft_uncertainty() {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 2.0;
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    let run = |cfg: IdentifyConfig| {
        let mut rows = grapple_testkit::Rows::default();
        let out = grapple_testkit::identify(&truth, cfg, samples.clone(), &mut rows);
        let has = |m: Method| {
            let rows = rows
                .estimates
                .iter()
                .any(|r| r.method == m && r.estimator == EstimatorKind::PhysicalLs);
            let summary = out
                .summary
                .iter()
                .any(|r| r.method == m && r.estimator == EstimatorKind::PhysicalLs);
            assert_eq!(rows, summary, "{m:?}");
            rows
        };
        (has(Method::Momentum), has(Method::Contact), out.report)
    };
    let (momentum, contact, report) = run(IdentifyConfig::preset(IdPreset::Grapple));
    assert!(
        !momentum && contact,
        "momentum {momentum}, contact {contact}"
    );
    assert_eq!(report.omitted_lanes.len(), 1);
    let o = &report.omitted_lanes[0];
    assert_eq!(
        (o.method, o.estimator, o.reason),
        (
            Method::Momentum,
            EstimatorKind::PhysicalLs,
            MOMENTUM_PHYSICAL_UNSTATED
        )
    );
    let mut stated = IdentifyConfig::preset(IdPreset::Grapple);
    stated.spacecraft_uncertainty = Some(SpacecraftUncertainty {
        mass: 0.05,
        ..Default::default()
    });
    let mut explicit = IdentifyConfig::preset(IdPreset::Grapple);
    explicit.set_estimators(explicit.estimators.clone());
    for (name, cfg) in [("stated", stated), ("explicit", explicit)] {
        let (momentum, contact, report) = run(cfg);
        assert!(
            momentum && contact,
            "{name}: momentum {momentum}, contact {contact}"
        );
        assert!(report.omitted_lanes.is_empty(), "{name}");
    }
}
