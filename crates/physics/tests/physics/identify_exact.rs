//! Noise-free data identifies exactly (docs/design.md section 3): batch LS on both methods, both
//! presets, against the true parameters, in the two-step and one-step forms.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::integrate::Rule;
use grapple_physics::identify::regressor::ContactFrame;
use grapple_physics::identify::{Form, IdentifyConfig, Method, NullSink, Preset as IdPreset};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;

fn run(p: ScenarioPreset, form: Form, rule: Rule, duration: f64) -> Vec<(Method, [f64; 3])> {
    run_with(p, form, rule, duration, 0.005, ContactFrame::World, |_| {})
}

/// As [`run`], with the scenario sampled every `period` s instead of the presets' 5 ms.
fn run_sampled(
    p: ScenarioPreset,
    form: Form,
    rule: Rule,
    duration: f64,
    period: f64,
) -> Vec<(Method, [f64; 3])> {
    run_with(p, form, rule, duration, period, ContactFrame::World, |_| {})
}

/// The general run: contact equations in `frame`, every aligned sample passed through
/// `alter` first.
fn run_with(
    p: ScenarioPreset,
    form: Form,
    rule: Rule,
    duration: f64,
    period: f64,
    frame: ContactFrame,
    alter: impl Fn(&mut grapple_physics::telemetry::AlignedSample),
) -> Vec<(Method, [f64; 3])> {
    let truth = preset(p);
    let mut sc = Scenario::preset(p);
    sc.noise = NoiseLevel::None;
    sc.duration = duration;
    sc.sample_period = period;
    let mut samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    samples.iter_mut().for_each(alter);
    let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
    cfg.form = form;
    cfg.window.rule = rule;
    cfg.window.contact_frame = frame;
    cfg.estimators = vec![EstimatorKind::Ls];
    let report = grapple_testkit::identify(&truth, cfg, samples, &mut NullSink).report;
    assert!(report.windows > 30, "{} windows", report.windows);
    let ip = grapple_testkit::object_truth(&truth);
    report
        .final_estimates
        .iter()
        .map(|r| (r.method, grapple_testkit::worst_error(&r.parameters, &ip)))
        .collect()
}

#[test]
fn noise_free_batch_ls_is_exact_3dof() {
    for form in [Form::TwoStep, Form::OneStep] {
        let errs = run(ScenarioPreset::Paper3Dof, form, Rule::Simpson, 4.0);
        for (m, e) in errs {
            let tol = if m == Method::Momentum { 1e-9 } else { 1e-6 };
            assert!(e.iter().all(|x| *x < tol), "{form:?} {m:?}: {e:?}");
            eprintln!("3dof {form:?} {m:?} simpson {e:?}");
        }
    }
    for (m, e) in run(
        ScenarioPreset::Paper3Dof,
        Form::TwoStep,
        Rule::Trapezoid,
        4.0,
    ) {
        // docs/design.md: the trapezoid rule's own error is ~4e-4 on inertia at 200 Hz.
        let tol = if m == Method::Momentum { 1e-9 } else { 1e-3 };
        assert!(e.iter().all(|x| *x < tol), "{m:?}: {e:?}");
        eprintln!("3dof two-step {m:?} trapezoid {e:?}");
    }
}

#[test]
fn noise_free_batch_ls_is_exact_7dof() {
    for (m, e) in run(ScenarioPreset::Paper7Dof, Form::TwoStep, Rule::Simpson, 4.0) {
        let tol = if m == Method::Momentum { 1e-9 } else { 1e-6 };
        assert!(e.iter().all(|x| *x < tol), "{m:?}: {e:?}");
        eprintln!("7dof {m:?} simpson {e:?}");
    }
    for (m, e) in run(
        ScenarioPreset::Paper7Dof,
        Form::TwoStep,
        Rule::Trapezoid,
        4.0,
    ) {
        // docs/design.md: the trapezoid rule's own error is ~4e-4 on inertia at 200 Hz.
        let tol = if m == Method::Momentum { 1e-9 } else { 1e-3 };
        assert!(e.iter().all(|x| *x < tol), "{m:?}: {e:?}");
        eprintln!("7dof {m:?} trapezoid {e:?}");
    }
}

/// The contact method's trapezoid error is the rule's own truncation error: halving the
/// sample period divides it by 4 (h^2) on every parameter group, and at 400 Hz it is under
/// 1e-4. At the presets' 200 Hz it is 1.8e-4 (3-DOF) and 3.7e-4 (7-DOF) on inertia, as
/// docs/design.md section 3 measured; Simpson's rule removes it (the tests above).
#[test]
fn trapezoid_error_is_second_order_in_the_sample_period() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        let contact = |h: f64| {
            run_sampled(p, Form::TwoStep, Rule::Trapezoid, 4.0, h)
                .into_iter()
                .find(|(m, _)| *m == Method::Contact)
                .map(|(_, e)| e)
                .expect("contact lane")
        };
        let (coarse, fine) = (contact(0.005), contact(0.0025));
        for k in 0..3 {
            let ratio = coarse[k] / fine[k];
            assert!(
                (3.8..4.2).contains(&ratio),
                "{p:?} group {k}: ratio {ratio}"
            );
        }
        assert!(coarse[2] > 1e-4, "{p:?}: 200 Hz inertia error {coarse:?}");
        assert!(fine.iter().all(|e| *e < 1e-4), "{p:?}: 400 Hz {fine:?}");
        eprintln!("{p:?} trapezoid 200 Hz {coarse:?}, 400 Hz {fine:?}");
    }
}

/// The object-frame contact equations identify noise-free data as exactly as the world
/// form (Simpson: under 1e-6), in both forms and on both presets.
#[test]
fn object_frame_contact_method_is_exact() {
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        for form in [Form::TwoStep, Form::OneStep] {
            let errs = run_with(
                p,
                form,
                Rule::Simpson,
                4.0,
                0.005,
                ContactFrame::Object,
                |_| {},
            );
            let (_, e) = errs.iter().find(|(m, _)| *m == Method::Contact).unwrap();
            assert!(e.iter().all(|x| *x < 1e-6), "{p:?} {form:?}: {e:?}");
            eprintln!("{p:?} {form:?} object frame {e:?}");
        }
    }
}

/// The object-frame contact method never uses the base attitude: a wrong, jittery attitude
/// (a 0.3 rad offset plus a 10 mrad wobble at 37 Hz) leaves its estimate exact, while the
/// world form is thrown off. The momentum method is unaffected too: with zero total
/// momentum, rotating every world vector by the same wrong attitude keeps its equations.
#[test]
fn object_frame_contact_method_ignores_the_base_attitude() {
    let wrong = |s: &mut grapple_physics::telemetry::AlignedSample| {
        let wobble = 0.01 * (2.0 * std::f64::consts::PI * 37.0 * s.t).sin();
        let r = nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(
            0.3 + wobble,
            -wobble,
            0.5 * wobble,
        ));
        s.base.orientation = r * s.base.orientation;
    };
    let p = ScenarioPreset::Paper7Dof;
    let run = |frame| run_with(p, Form::OneStep, Rule::Simpson, 4.0, 0.005, frame, wrong);
    let (object, world) = (run(ContactFrame::Object), run(ContactFrame::World));
    let get = |v: &[(Method, [f64; 3])], m| v.iter().find(|(k, _)| *k == m).unwrap().1;
    let o = get(&object, Method::Contact);
    assert!(o.iter().all(|x| *x < 1e-6), "object frame {o:?}");
    let w = get(&world, Method::Contact);
    assert!(w.iter().any(|x| *x > 1e-3), "world frame {w:?}");
    let m = get(&object, Method::Momentum);
    assert!(m.iter().all(|x| *x < 1e-9), "momentum {m:?}");
    eprintln!("wrong attitude: object frame {o:?}, world frame {w:?}, momentum {m:?}");
}
