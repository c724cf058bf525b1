//! An outside referee for the `ls-physical` estimator (docs/design.md section 14,
//! "Physically consistent LS"): CVXPY with the Clarabel interior-point solver
//! (`tests/interop/sdp_referee.py`) solves the same semidefinite program from the same
//! normal equations, and grapple's estimate must reach the referee's least cost.
//!
//! The data: windows of one-step rows `b = A theta* + e` for the 3-DOF preset's thin plate
//! (`Iyy = Ixx + Izz`, on the boundary of the physical set, so the LS inertia is outside
//! it about half of the time), fed one window at a time so that both the barrier path and
//! the warm face step (`consistent/face.rs`) are what answer at the checkpoints.

use grapple_physics::estimate::{ConsistentLs, Estimator, LsConfig, is_physical};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde_json::{Value, json};
use std::path::Path;

/// The plate: `[1/m, a, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` of the 3-DOF preset's object
/// (1/kg, m, kg m^2).
const PLATE: [f64; 10] = [0.01, 0.5, 0.0, 0.0, 10.0, 0.0, 0.0, 20.0, 0.0, 10.0];

/// Column scales of the rows: unit-size contributions `A_ij theta*_j`, as the row weights
/// of docs/design.md section 9 make the real rows' blocks.
const SCALE: [f64; 10] = [100.0, 2.0, 2.0, 2.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1];

/// Windows between checkpoints, and checkpoints per run.
const EVERY: usize = 25;
const CHECKPOINTS: usize = 8;

/// One referee case: the normal equations, LS and grapple's estimate, as the script reads.
fn case(n: &DMatrix<f64>, r: &DVector<f64>, grapple: &DVector<f64>) -> Value {
    let ls = n.clone().cholesky().expect("full rank").solve(r);
    let rows: Vec<Vec<f64>> = (0..10)
        .map(|i| (0..10).map(|j| n[(i, j)]).collect())
        .collect();
    json!({
        "n": rows,
        "r": r.as_slice(),
        "ls": ls.as_slice(),
        "grapple": grapple.as_slice(),
    })
}

/// Runs of windows with noise `sd` (in units of a row's unit-size terms), a case at every
/// checkpoint where LS is not a physical body (there grapple solves the program).
fn cases(seeds: std::ops::Range<u64>, sd: f64) -> Vec<Value> {
    let truth = DVector::from_column_slice(&PLATE);
    let mut out = Vec::new();
    for seed in seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        let mut lane = ConsistentLs::new(LsConfig::default());
        let (mut n, mut r) = (DMatrix::zeros(10, 10), DVector::zeros(10));
        for w in 1..=EVERY * CHECKPOINTS {
            let a = DMatrix::from_fn(6, 10, |_, j| SCALE[j] * normal());
            let e = DVector::from_fn(6, |_, _| sd * normal());
            let b = &a * &truth + e;
            lane.update(w as f64 * 0.01, &a, &b);
            n += a.transpose() * &a;
            r += a.transpose() * &b;
            let ls = n.clone().cholesky().map(|c| c.solve(&r));
            let outside = ls.is_some_and(|ls| !is_physical(ls.as_slice()));
            if w % EVERY == 0 && outside {
                out.push(case(&n, &r, &lane.estimate()));
            }
        }
    }
    out
}

/// Where grapple's `ls-physical` estimate stands against the referee's: its cost above
/// the referee's as a part of the referee's excess over LS, and whether it is inside.
fn check(cases: &[Value], verdicts: &[Value]) -> Vec<String> {
    let mut failures = Vec::new();
    for (i, (c, v)) in cases.iter().zip(verdicts).enumerate() {
        let f = |k: &str| v[k].as_f64().unwrap();
        let excess = f("cost_referee") - f("cost_ls");
        let above = (f("cost_grapple") - f("cost_referee")) / excess;
        let scale = c["grapple"].as_array().unwrap()[4..]
            .iter()
            .map(|x| x.as_f64().unwrap().abs())
            .fold(0.0, f64::max);
        let status = v["status"].as_str().unwrap();
        if status != "optimal" {
            failures.push(format!("case {i}: referee {status}"));
        }
        // The referee's gap is set to 1e-12 (relative): a grapple point whose excess is
        // 1e-6 above the referee's is not the minimum.
        if above > 1e-6 {
            failures.push(format!(
                "case {i}: cost above the referee's by {above:.3e} of the excess {excess:.3e}"
            ));
        }
        // The mass and centroid are LS's (grapple's own LS; the test's solve of the same
        // normal equations agrees to rounding).
        if f("held_moved") > 1e-12 {
            failures.push(format!(
                "case {i}: mass or centroid moved by {:.3e}",
                f("held_moved")
            ));
        }
        if f("min_eig_grapple") < -1e-9 * scale {
            failures.push(format!(
                "case {i}: Sigma's least eigenvalue {:.3e}",
                f("min_eig_grapple")
            ));
        }
    }
    failures
}

/// At every checkpoint where LS is outside the physical set, grapple's estimate is a body
/// and its cost is within 1e-6 of the excess of CVXPY/Clarabel's minimum, on two noise
/// levels (about 1 % and 5 % inertia errors of LS).
#[test]
fn physical_ls_reaches_the_minimum_an_outside_sdp_solver_finds() {
    let Some(python) = grapple_testkit::python_with(&["cvxpy", "clarabel", "numpy"]) else {
        return;
    };
    let mut all = cases(0..12, 0.05);
    all.extend(cases(100..106, 0.25));
    assert!(all.len() >= 40, "only {} cases outside the set", all.len());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cases.json");
    std::fs::write(&file, serde_json::to_vec(&all).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/interop/sdp_referee.py");
    let o = std::process::Command::new(&python)
        .arg(&script)
        .arg(&file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let verdicts: Vec<Value> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(verdicts.len(), all.len());
    let failures = check(&all, &verdicts);
    assert!(
        failures.is_empty(),
        "{} of {} cases: {failures:#?}",
        failures.len(),
        all.len()
    );
    let worst = verdicts
        .iter()
        .map(|v| {
            (v["cost_grapple"].as_f64().unwrap() - v["cost_referee"].as_f64().unwrap())
                / (v["cost_referee"].as_f64().unwrap() - v["cost_ls"].as_f64().unwrap())
        })
        .fold(f64::MIN, f64::max);
    eprintln!(
        "{} cases; worst cost above the referee's: {worst:.3e} of the excess",
        all.len()
    );
}
