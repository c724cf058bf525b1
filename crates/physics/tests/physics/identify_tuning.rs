//! The `[tuning]` table of an identify config reaches the estimators: a hybrid whose
//! switching threshold can never be met stays RLS (no switch events, estimates equal to the
//! RLS lane's bit for bit), while Table 5's threshold switches.

use grapple_physics::estimate::EstimatorKind;
use grapple_physics::identify::session::Identified;
use grapple_physics::identify::{IdentifyConfig, Method};
use grapple_physics::model::{ScenarioPreset, preset};
use grapple_physics::sim::noise::NoiseLevel;
use grapple_physics::sim::scenario::Scenario;

/// The run of `config` on 6 s of noise-free paper-3dof, with its switch events.
fn run(config: &str) -> (Identified, grapple_testkit::Rows) {
    let truth = preset(ScenarioPreset::Paper3Dof);
    let mut sc = Scenario::preset(ScenarioPreset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 6.0;
    let cfg = IdentifyConfig::from_toml_str(config).unwrap();
    let mut rows = grapple_testkit::Rows::default();
    let samples = grapple_testkit::aligned_samples(&sc, &truth, false);
    (
        grapple_testkit::identify(&truth, cfg, samples, &mut rows),
        rows,
    )
}

/// The last estimate of `estimator` on the contact method.
fn last(run: &Identified, estimator: EstimatorKind) -> Vec<f64> {
    let r = run
        .report
        .final_estimates
        .iter()
        .find(|r| r.estimator == estimator && r.method == Method::Contact)
        .unwrap();
    r.parameters.values().to_vec()
}

#[test]
fn tuning_reaches_the_hybrid() {
    let base = "preset = \"paper\"\nmethods = [\"contact\"]\n";
    let (table5, rows) = run(base);
    assert!(
        !rows.events.is_empty(),
        "Table 5's rho_1 switches on clean data"
    );
    let (hybrid, rls) = (EstimatorKind::RlsApsa, EstimatorKind::Rls);
    assert_ne!(last(&table5, hybrid), last(&table5, rls));

    let (never, rows) = run(&format!("{base}[tuning.rls-apsa]\nrho_1 = 1e-300\n"));
    assert!(
        rows.events.is_empty(),
        "{} switch events",
        rows.events.len()
    );
    assert_eq!(last(&never, hybrid), last(&never, rls));
}
