//! The `[tuning]` table of an identify config reaches the estimators: a hybrid whose
//! switching threshold can never be met stays RLS (no switch events, estimates equal to the
//! RLS lane's bit for bit), while Table 5's threshold switches.

use crate::common;

use grapple::identify::{EstimateRow, EventRow, Identifier, IdentifyConfig, Sink};
use grapple::model::{Preset, preset};
use grapple::sim::noise::NoiseLevel;
use grapple::sim::scenario::Scenario;

#[derive(Default)]
struct Rows {
    estimates: Vec<EstimateRow>,
    events: Vec<EventRow>,
}

impl Sink for Rows {
    fn estimate(&mut self, row: &EstimateRow) {
        self.estimates.push(row.clone());
    }
    fn event(&mut self, row: &EventRow) {
        self.events.push(row.clone());
    }
}

fn run(config: &str) -> Rows {
    let truth = preset(Preset::Paper3Dof);
    let mut sc = Scenario::preset(Preset::Paper3Dof);
    sc.noise = NoiseLevel::None;
    sc.duration = 6.0;
    let cfg = IdentifyConfig::from_toml_str(config).unwrap();
    let mut id = Identifier::new(truth.clone(), cfg);
    let mut rows = Rows::default();
    for s in common::aligned_samples(&sc, &truth, false) {
        id.push(s, &mut rows);
    }
    id.finish(&mut rows);
    rows
}

/// The last estimate of `estimator` on the contact method.
fn last(rows: &Rows, estimator: &str) -> Vec<f64> {
    let r = rows
        .estimates
        .iter()
        .rev()
        .find(|r| r.estimator == estimator && r.method.name() == "contact")
        .unwrap();
    r.parameters.values().to_vec()
}

#[test]
fn tuning_reaches_the_hybrid() {
    let base = "preset = \"paper\"\nmethods = [\"contact\"]\n";
    let table5 = run(base);
    assert!(
        !table5.events.is_empty(),
        "Table 5's rho_1 switches on clean data"
    );
    assert_ne!(last(&table5, "rls-apsa"), last(&table5, "rls"));

    let never = run(&format!("{base}[tuning.rls-apsa]\nrho_1 = 1e-300\n"));
    assert!(
        never.events.is_empty(),
        "{} switch events",
        never.events.len()
    );
    assert_eq!(last(&never, "rls-apsa"), last(&never, "rls"));
}
