//! Vendor arms on a spacecraft identify their object as exactly as the presets do
//! (docs/design.md sections 2 and 3): noise-free batch LS, both methods, both forms
//! (momentum 1e-9, contact with Simpson's rule 1e-6), on every composite of
//! `vendor_pinocchio`; and the grapple preset's paper-noise targets (mass 1%, centroid
//! 5 mm, inertia 2%, as `rates` states them) on the Panda for three seeds.

use crate::common;
use crate::vendor_pinocchio::{ARMS, model, urdf};

use grapple::estimate::EstimatorKind;
use grapple::identify::integrate::Rule;
use grapple::identify::{Form, IdentifyConfig, Method, NullSink, Preset as IdPreset};
use grapple::model::ScenarioPreset;
use grapple::sim::noise::NoiseLevel;
use grapple::sim::scenario::Scenario;

/// The paper's scenario settings (Table 3, 200 Hz, paper noise, 5% model error) on `arm`.
fn scenario(arm: &str) -> Scenario {
    let mut s = Scenario::preset(ScenarioPreset::Paper7Dof);
    s.name = format!("{arm}-spacecraft");
    s.model = urdf(arm).display().to_string();
    s.object_link = Some("object".into());
    s
}

/// Worst noise-free batch-LS errors per method of `arm` over both forms, sampled every
/// `period` s for 4 s, force integrals by `rule`.
fn noise_free_errors(arm: &str, period: f64, rule: Rule) -> Vec<(Method, [f64; 3])> {
    let truth = model(arm);
    let mut sc = scenario(arm);
    sc.noise = NoiseLevel::None;
    sc.duration = 4.0;
    sc.sample_period = period;
    sc.max_step = sc.max_step.min(period);
    let samples = common::aligned_samples(&sc, &truth, false);
    let mut out: Vec<(Method, [f64; 3])> = Vec::new();
    for form in [Form::TwoStep, Form::OneStep] {
        let mut cfg = IdentifyConfig::preset(IdPreset::Paper);
        cfg.form = form;
        cfg.window.rule = rule;
        cfg.estimators = vec![EstimatorKind::Ls];
        let report = common::identify(&truth, cfg, samples.clone(), &mut NullSink).report;
        assert!(report.windows > 30, "{} windows", report.windows);
        for r in &report.final_estimates {
            let e = common::worst_error(&r.parameters, &common::object_truth(&truth));
            match out.iter_mut().find(|(m, _)| *m == r.method) {
                Some((_, w)) => (0..3).for_each(|k| w[k] = w[k].max(e[k])),
                None => out.push((r.method, e)),
            }
        }
    }
    out
}

/// Momentum: 1e-9 at the presets' 200 Hz. Contact: Simpson's rule is its only error
/// (docs/design.md section 3): under 1e-6 at 400 Hz and with the sixth-order rule at
/// 200 Hz; at 200 Hz Simpson gives up to 1.4e-6 on the Panda's light object's inertia
/// (0.3 kg m^2), under 2e-6 on every arm.
#[test]
fn noise_free_vendor_arms_identify_exactly() {
    for arm in ARMS {
        for (period, rule, contact_tol) in [
            (0.005, Rule::Simpson, 2e-6),
            (0.0025, Rule::Simpson, 1e-6),
            (0.005, Rule::Quintic, 1e-6),
        ] {
            for (m, e) in noise_free_errors(arm, period, rule) {
                let tol = if m == Method::Momentum {
                    1e-9
                } else {
                    contact_tol
                };
                eprintln!("{arm} {} Hz {rule:?} {m:?}: {e:?}", 1.0 / period);
                assert!(
                    e.iter().all(|x| *x < tol),
                    "{arm} {period} {rule:?} {m:?}: {e:?}"
                );
            }
        }
    }
}

/// Final contact-LS error of the grapple preset on the Panda under paper noise with the
/// 5% spacecraft-model error: `[mass %, centroid mm, worst inertia entry % of its true
/// value or of the largest moment]` (the measure of `rates::paper_noise_error`).
fn panda_paper_noise_error(seed: u64) -> [f64; 3] {
    let truth = model("panda");
    let mut sc = scenario("panda");
    sc.seed = seed;
    common::paper_noise_error(&truth, &sc)
}

#[test]
fn panda_paper_noise_targets_hold_on_three_seeds() {
    for seed in 1..=3 {
        let e = panda_paper_noise_error(seed);
        eprintln!(
            "panda seed {seed} paper noise: mass {:.3}%, centroid {:.2} mm, inertia {:.3}%",
            e[0], e[1], e[2]
        );
        assert!(e[0] < 1.0 && e[1] < 5.0 && e[2] < 2.0, "seed {seed}: {e:?}");
    }
}

fn grapple(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_grapple"))
        .args(args)
        .output()
        .unwrap()
}

/// The command line on vendor files: `--model` a vendor URDF (default object rule) prints
/// the off-chain joints it held rigid; a Kinova without `object_link` (its two massive
/// fingertips also qualify) and an object link behind a prismatic finger joint each fail
/// with one line naming the links or the joint.
#[test]
fn vendor_files_on_the_command_line() {
    let rec =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/panda-spacecraft.mcap");
    let panda = urdf("panda");
    let o = grapple(&[
        "identify",
        rec.to_str().unwrap(),
        "--model",
        panda.to_str().unwrap(),
        "--json",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("'panda_finger_joint1' (prismatic)") && err.contains("'panda_finger_joint2'"),
        "{err}"
    );
    let o = grapple(&[
        "identify",
        rec.to_str().unwrap(),
        "--model",
        panda.to_str().unwrap(),
        "--object-link",
        "panda_leftfinger",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("panda_finger_joint1") && err.contains("prismatic"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("kinova.toml");
    std::fs::write(
        &scenario,
        format!(
            "name = \"kinova\"\nmodel = {:?}\nduration = 1.0\nnoise = \"none\"\n",
            urdf("kinova").display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("k.mcap");
    let o = grapple(&[
        "simulate",
        "--scenario",
        scenario.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("j2s6s200_link_finger_tip_1")
            && err.contains("object")
            && err.contains("--object-link"),
        "{err}"
    );
    assert!(!out.exists());
    let o = grapple(&[
        "simulate",
        "--scenario",
        scenario.to_str().unwrap(),
        "--object-link",
        "object",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
