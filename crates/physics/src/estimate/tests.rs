//! Cross-estimator tests: noise-free exactness, rank deficiency, errors in variables.

use super::testutil::*;
use super::*;
use nalgebra::{DMatrix, DVector};
use rand_distr::{Distribution, Normal};

/// Feeds `data` (at 10 Hz) to a fresh estimator of `kind` for `dim` parameters.
fn run(est: &mut dyn Estimator, data: &[(DMatrix<f64>, DVector<f64>)]) {
    for (k, (a, b)) in data.iter().enumerate() {
        let u = est.update(0.1 * k as f64, a, b);
        assert!(u.rejected.is_none());
        assert!(u.residual.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn every_estimator_is_exact_on_noise_free_data() {
    let th = theta4();
    let data = blocks(&mut rng(20), 3000, 3, &th, None, 0.0);
    // The physical LS needs the ten one-step parameters (tested in its own module).
    for kind in EstimatorKind::ALL
        .into_iter()
        .filter(|k| *k != EstimatorKind::PhysicalLs)
    {
        let mut est: Box<dyn Estimator> = match kind {
            // APSA alone from zero needs a larger step than Table 5's to arrive.
            EstimatorKind::Apsa => Box::new(Apsa::new(
                4,
                ApsaConfig {
                    mu: 5e-3,
                    ..ApsaConfig::default()
                },
            )),
            _ => build(kind, 4, PaperStep::One),
        };
        assert_eq!(est.name(), kind.name());
        assert_eq!(est.dim(), 4);
        run(est.as_mut(), &data);
        let err = (est.estimate() - &th).norm();
        // Sign algorithms end within a few mu of the answer; the rest to rounding.
        let tol = match kind {
            EstimatorKind::Apsa => 5e-2,
            EstimatorKind::RlsApsa => 1e-4,
            _ => 1e-8,
        };
        assert!(err < tol, "{}: error {err:e}", kind.name());
        assert_eq!(est.counts(), (3000, 0));
    }
}

#[test]
fn zero_column_gives_finite_estimates_and_is_flagged() {
    let th = theta4();
    let data = blocks(&mut rng(21), 500, 3, &th, Some(&[1.0, 0.0, 1.0, 1.0]), 0.01);
    let mut tracker = InformationTracker::new(4, InformationConfig::default());
    for (a, _) in &data {
        tracker.push(a);
    }
    let c = tracker.conditioning();
    assert!(
        c.ill_conditioned && c.condition.is_infinite() && c.min_eigenvalue == 0.0,
        "{c:?}"
    );
    for kind in EstimatorKind::ALL {
        let mut est = build(kind, 4, PaperStep::Two);
        run(est.as_mut(), &data);
        let e = est.estimate();
        assert!(e.iter().all(|x| x.is_finite()), "{}: {e}", kind.name());
        if kind != EstimatorKind::Apsa {
            // The identifiable parameters are still found.
            assert!(
                (e[0] - th[0]).abs() < 0.05 && (e[3] - th[3]).abs() < 0.05,
                "{}: {e}",
                kind.name()
            );
        }
    }
}

#[test]
fn non_finite_blocks_are_skipped_by_every_estimator() {
    let th = theta4();
    let data = blocks(&mut rng(22), 50, 3, &th, None, 0.0);
    for kind in EstimatorKind::ALL {
        let mut est = build(kind, 4, PaperStep::One);
        run(est.as_mut(), &data);
        let before = est.estimate();
        let mut bad = data[0].0.clone();
        bad[(0, 0)] = f64::NAN;
        let u = est.update(9.0, &bad, &data[0].1);
        assert_eq!(u.rejected, Some(Rejection::NonFinite));
        let u = est.update(9.0, &data[0].0, &DVector::zeros(2));
        assert_eq!(
            (u.rejected, u.rejected_total, u.accepted_total),
            (Some(Rejection::Shape), 2, 50)
        );
        assert_eq!(est.estimate(), before, "{}", kind.name());
        assert_eq!(est.counts(), (50, 2));
    }
    assert_eq!(
        "RLS-APSA".parse::<EstimatorKind>(),
        Ok(EstimatorKind::RlsApsa)
    );
    assert!("foo".parse::<EstimatorKind>().is_err());
}

/// Errors in variables: `x` true regressors, observed `a = x + noise`, `b = x theta +
/// noise`, every column with noise std `sigma * scale_j`.
fn eiv_blocks(
    seed: u64,
    n: usize,
    th: &DVector<f64>,
    scale: &[f64],
    sigma: f64,
) -> Vec<(DMatrix<f64>, DVector<f64>)> {
    let mut g = rng(seed);
    let nd = Normal::new(0.0, 1.0).unwrap();
    let p = th.len();
    (0..n)
        .map(|_| {
            let x = DMatrix::from_fn(3, p, |_, j| nd.sample(&mut g) * scale[j]);
            let b = &x * th + DVector::from_fn(3, |_, _| sigma * scale[p] * nd.sample(&mut g));
            let a =
                x.map(|v| v) + DMatrix::from_fn(3, p, |_, j| sigma * scale[j] * nd.sample(&mut g));
            (a, b)
        })
        .collect()
}

#[test]
fn tls_is_unbiased_where_ls_attenuates() {
    // Columns in different units; noise std 30 % of each regressor's spread, so LS
    // attenuates every slope by 1 / (1 + 0.09) (-8.3 %).
    let th = DVector::from_vec(vec![2.0, -0.1]);
    let scale = [1.0, 10.0, 1.0];
    let sigma = 0.3;
    let data = eiv_blocks(23, 4000, &th, &scale, sigma);
    let given = ColumnScaling::Given(scale.iter().map(|s| 1.0 / (sigma * s)).collect());
    let mut ls = BatchLs::new(2, LsConfig::default());
    let mut tls = Tls::new(
        2,
        TlsConfig {
            scaling: given.clone(),
            ..TlsConfig::batch()
        },
    );
    let rcfg = TlsConfig {
        scaling: given,
        ..TlsConfig::recursive(1.0)
    };
    let mut rtls = Tls::new(2, rcfg);
    run(&mut ls, &data);
    run(&mut tls, &data);
    run(&mut rtls, &data);
    let rel = |e: DVector<f64>| e.component_div(&th).add_scalar(-1.0);
    let (l, t, r) = (
        rel(ls.estimate()),
        rel(tls.estimate()),
        rel(rtls.estimate()),
    );
    for j in 0..2 {
        assert!(l[j] < -0.06 && l[j] > -0.11, "LS bias {l}");
        assert!(t[j].abs() < 0.02, "TLS bias {t}");
        assert!((r[j] - t[j]).abs() < 1e-6, "RTLS {r} vs TLS {t}");
    }
    // The SVD route agrees with the information-matrix route.
    let blocks: Vec<_> = data.iter().map(|(a, b)| (a, b, 1.0)).collect();
    let (a, b) = stack_scaled(&blocks).unwrap();
    let s: Vec<f64> = scale.iter().map(|s| 1.0 / (sigma * s)).collect();
    let svd = tls_svd(&a, &b, Some(&s)).unwrap();
    assert!((svd - tls.estimate()).norm() < 1e-8 * th.norm());
}

#[test]
fn rms_scaled_tls_is_unbiased_under_proportional_noise() {
    // Noise std 30 % of every column's magnitude (b's too), as in the paper's noise
    // model: RMS column scaling then needs no noise levels at all.
    let th = DVector::from_vec(vec![2.0, -0.1]);
    let scale = [1.0, 10.0, 5.0_f64.sqrt()];
    // 24000 rows: the sampling spread of the small slope is then about 0.7 %.
    let data = eiv_blocks(27, 8000, &th, &scale, 0.3);
    let mut ls = BatchLs::new(2, LsConfig::default());
    let mut tls = Tls::new(2, TlsConfig::batch());
    run(&mut ls, &data);
    run(&mut tls, &data);
    let l = ls.estimate().component_div(&th).add_scalar(-1.0);
    let t = tls.estimate().component_div(&th).add_scalar(-1.0);
    assert!(l.iter().all(|x| *x < -0.06), "LS bias {l}");
    assert!(t.iter().all(|x| x.abs() < 0.025), "TLS bias {t}");
}

#[test]
fn recursive_tls_with_forgetting_tracks_a_change() {
    let th = DVector::from_vec(vec![1.0, 2.0, -1.0]);
    let th2 = DVector::from_vec(vec![1.5, 2.0, -0.5]);
    let mut data = eiv_blocks(24, 300, &th, &[1.0; 4], 0.01);
    data.extend(eiv_blocks(25, 300, &th2, &[1.0; 4], 0.01));
    let mut rtls = Tls::new(3, TlsConfig::recursive(0.95));
    run(&mut rtls, &data);
    assert!(
        rel_err(&rtls.estimate(), &th2) < 0.01,
        "{}",
        rtls.estimate()
    );
}

#[test]
fn residual_rate_rule_and_two_way_return() {
    let th = theta4();
    let cfg = HybridConfig {
        rule: SwitchRule::ResidualRate,
        rho_0: 1e-6,
        two_way: true,
        apsa: ApsaConfig {
            mu: 1e-3,
            ..ApsaConfig::default()
        },
        ..HybridConfig::default()
    };
    let mut h = Hybrid::new(4, cfg);
    let mut data = blocks(&mut rng(10), 200, 3, &th, None, 0.0);
    let th2 = th.map(|x| 2.0 * x);
    data.extend(blocks(&mut rng(11), 200, 3, &th2, None, 0.0));
    for (k, (a, b)) in data.iter().enumerate() {
        h.update(k as f64 * 0.1, a, b);
    }
    let ev = h.events();
    assert!(ev.len() >= 3, "{ev:?}");
    assert_eq!(ev[0].criterion, SwitchCriterion::ResidualRate);
    assert!(ev[0].value < 1e-6 && ev[0].threshold == 1e-6);
    assert_eq!(
        (ev[1].to, ev[1].criterion),
        (Solver::Rls, SwitchCriterion::ResidualJump)
    );
    assert_eq!(ev[1].update_index, 201, "jump at the parameter change");
    assert!(ev[1].value > ev[1].threshold);
    assert_eq!(h.active_solver(), Solver::Apsa);
    assert!((h.estimate() - &th2).norm() < 1e-2, "{}", h.estimate());
}

#[test]
fn hybrid_hold_count_and_minimum_updates_delay_the_switch() {
    // Noise-free: RLS is exact after two blocks, so the residual rate is ~0 from the
    // third on; the switch waits for min_updates (6) and 3 consecutive hits: update 8.
    let th = theta4();
    let cfg = HybridConfig {
        rule: SwitchRule::Either,
        rho_1: 0.0,
        rho_0: 1e-6,
        min_updates: 6,
        consecutive: 3,
        ..HybridConfig::default()
    };
    let data = blocks(&mut rng(26), 100, 3, &th, None, 0.0);
    let mut h = Hybrid::new(4, cfg.clone());
    run(&mut h, &data);
    let ev = h.events();
    assert_eq!(ev.len(), 1, "{ev:?}");
    assert_eq!(
        (ev[0].update_index, ev[0].criterion),
        (8, SwitchCriterion::ResidualRate)
    );
    assert!((ev[0].t - 0.7).abs() < 1e-12);
    // Smoothing ||e||^2 makes its rate decay geometrically instead: a later switch.
    let mut h = Hybrid::new(
        4,
        HybridConfig {
            residual_smoothing: 0.5,
            ..cfg
        },
    );
    run(&mut h, &data);
    let ev = h.events();
    assert_eq!(ev.len(), 1, "{ev:?}");
    assert!(ev[0].update_index > 12 && ev[0].value < 1e-6, "{ev:?}");
}

/// One spelling per lane: the JSON (serde) name of every estimator is the name the table,
/// the report and the Parquet tables print, the built estimator reports it, and it reads
/// back from configurations and the command line.
#[test]
fn every_estimator_has_one_name_in_every_output() {
    for kind in EstimatorKind::ALL {
        let name = kind.name();
        assert_eq!(serde_json::to_value(kind).unwrap(), name, "{kind:?}");
        assert_eq!(build(kind, 10, PaperStep::Two).name(), name, "{kind:?}");
        assert_eq!(name.parse::<EstimatorKind>(), Ok(kind));
        let read: EstimatorKind = serde_json::from_value(serde_json::json!(name)).unwrap();
        assert_eq!(read, kind);
    }
    assert_eq!(EstimatorKind::PhysicalLs.name(), "ls-physical");
}
