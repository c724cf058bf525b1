//! Sample rate and time into the recording change nothing on noise-free data
//! (docs/design.md section 11): at 100 Hz to 5 kHz, and a stretch that starts an hour into
//! the recording, both presets identify as exactly as at 200 Hz from the start.
//!
//! The late stretch is a short simulation whose timeline origin is moved back by `offset`:
//! every time is then `(stamp - origin) * 1e-9` s with the size, and the rounding, that a
//! sample that far into a real recording has.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::integrate::Rule;
use grapple_physics::identify::{IdentifyConfig, Method, NullSink, Preset as IdPreset};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;

/// Contact-method batch LS error of `config` on noise-free `p`, sampled every `period` s for
/// `duration` s, with the timeline origin `offset` s before the first sample.
fn contact_error(
    p: ScenarioPreset,
    config: &IdentifyConfig,
    period: f64,
    duration: f64,
    offset: f64,
) -> [f64; 3] {
    let truth = preset(p);
    let mut sc = Scenario::preset(p);
    sc.noise = NoiseLevel::None;
    sc.duration = duration;
    sc.sample_period = period;
    sc.max_step = sc.max_step.min(period);
    let mut samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    let origin = sc.start_time_ns - (offset * 1e9) as u64;
    for s in &mut samples {
        s.t = (s.time_ns - origin) as f64 * 1e-9;
        for r in s.raw_wrist.iter_mut().chain(s.raw_contact.iter_mut()) {
            r.t = s.t;
        }
    }
    let mut cfg = config.clone();
    cfg.estimators = vec![EstimatorKind::Ls];
    let report = grapple_testkit::identify(&truth, cfg, samples, &mut NullSink).report;
    assert!(report.windows > 10, "{} windows", report.windows);
    let row = report
        .final_estimates
        .iter()
        .find(|r| r.method == Method::Contact)
        .expect("contact lane");
    grapple_testkit::worst_error(&row.parameters, &grapple_testkit::object_truth(&truth))
}

/// The paper preset with the fourth-order rule (its trapezoid has its own, rate-dependent
/// error) and the grapple preset without its conditioning, which has nothing to do on
/// clean data but bends the manoeuvre slightly (the smoother; docs/design.md section 12).
fn configs() -> [(&'static str, IdentifyConfig); 2] {
    let mut paper = IdentifyConfig::preset(IdPreset::Paper);
    paper.window.rule = Rule::Simpson;
    let mut grapple = IdentifyConfig::preset(IdPreset::Grapple);
    grapple.hampel = None;
    grapple.smooth = None;
    [("paper+simpson", paper), ("grapple", grapple)]
}

/// The failure this guards against: an hour in, at 1 kHz, the contact method's mass was off
/// by 100% (Simpson's weights were computed from cubes of absolute times).
#[test]
fn late_stretch_at_1khz_is_exact() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        for (name, cfg) in configs() {
            for offset in [0.0, 500.0, 3600.0] {
                let e = contact_error(p, &cfg, 0.001, 2.0, offset);
                eprintln!("{p:?} {name} 1 kHz, {offset} s in: {e:?}");
                assert!(
                    e.iter().all(|x| *x < 1e-6),
                    "{p:?} {name} at {offset} s: {e:?}"
                );
            }
        }
    }
}

/// 100 Hz to 5 kHz, late in the recording: every rate is as exact as 200 Hz (the fourth
/// order rule from 200 Hz up; its error at 100 Hz, 16 times that at 200 Hz, is why the
/// grapple preset integrates with the sixth-order rule).
#[test]
fn every_rate_from_100_hz_to_5_khz_is_exact() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        for (name, cfg) in configs() {
            for period in [0.01, 0.005, 0.0002] {
                if period > 0.005 && cfg.window.rule == Rule::Simpson {
                    continue;
                }
                let e = contact_error(p, &cfg, period, 2.0, 3000.0);
                eprintln!("{p:?} {name} {} Hz: {e:?}", 1.0 / period);
                assert!(e.iter().all(|x| *x < 1e-6), "{p:?} {name} {period}: {e:?}");
            }
        }
    }
}

/// The trapezoid stays the paper's rule late in the recording too: its error is its own
/// truncation error (h^2), the same at 0 s and an hour in.
#[test]
fn trapezoid_error_does_not_grow_with_time() {
    let cfg = IdentifyConfig::preset(IdPreset::Paper);
    let early = contact_error(ScenarioPreset::Paper7Dof, &cfg, 0.001, 2.0, 0.0);
    let late = contact_error(ScenarioPreset::Paper7Dof, &cfg, 0.001, 2.0, 3600.0);
    for k in 0..3 {
        assert!(
            (late[k] - early[k]).abs() <= 1e-3 * early[k] + 1e-9,
            "group {k}: {early:?} vs {late:?}"
        );
    }
}

/// Final contact-LS error of the grapple preset (all conditioning on) under the paper's
/// noise, with the 5% spacecraft-model error in the analysis model: `[mass %, centroid mm,
/// worst inertia entry % of its true value or of the largest moment]`.
fn paper_noise_error(p: ScenarioPreset, period: f64, seed: u64) -> [f64; 3] {
    let truth = preset(p);
    let mut sc = Scenario::preset(p);
    sc.sample_period = period;
    sc.max_step = sc.max_step.min(period);
    sc.seed = seed;
    grapple_testkit::paper_noise_error(&truth, &sc)
}

/// The grapple preset's accuracy under the paper's noise (mass 1%, centroid 5 mm, inertia
/// 2%: the 200 Hz targets of `identify_cli`) holds at 1 kHz, where every setting in seconds
/// spans five times the samples.
#[test]
fn paper_noise_targets_hold_at_1_khz() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        let e = paper_noise_error(p, 0.001, 17);
        eprintln!(
            "{p:?} 1 kHz paper noise: mass {:.3}%, centroid {:.2} mm, inertia {:.3}%",
            e[0], e[1], e[2]
        );
        assert!(e[0] < 1.0 && e[1] < 5.0 && e[2] < 2.0, "{p:?}: {e:?}");
    }
}
