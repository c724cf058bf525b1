//! `IdentifyConfig::from_toml_str`: presets, the `[tuning]` overlay and its errors.

use super::*;
use crate::estimate::InitialCovariance;

fn parse(text: &str) -> IdentifyConfig {
    IdentifyConfig::from_toml_str(text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn error(text: &str) -> String {
    IdentifyConfig::from_toml_str(text)
        .expect_err(text)
        .to_string()
}

#[test]
fn no_tuning_is_table5_in_both_presets() {
    assert_eq!(parse("").tuning, Tuning::default());
    assert_eq!(parse("preset = \"paper\"").tuning, Tuning::default());
}

#[test]
fn a_tuning_table_changes_only_what_it_names() {
    let c = parse("[tuning.rls-apsa]\ntwo_way = true\n[tuning.rls-apsa.apsa]\nmemory = 4\n");
    let mut want = Tuning::default();
    for s in [&mut want.step1, &mut want.step2] {
        s.rls_apsa.two_way = true;
        s.rls_apsa.apsa.memory = 4;
    }
    assert_eq!(c.tuning, want);
    assert_eq!(c.tuning.step1.rls_apsa.apsa.mu, 1e-5, "Table 5 stays");
}

#[test]
fn step_tables_override_the_shared_one() {
    let c = parse("[tuning.rls]\nlambda = 0.99\n[tuning.step2.rls]\nlambda = 0.98\n");
    assert_eq!(
        (c.tuning.step1.rls.lambda, c.tuning.step2.rls.lambda),
        (0.99, 0.98)
    );
}

#[test]
fn an_enum_setting_switches_variant() {
    let c = parse("[tuning.rls]\ninitial_covariance = { scaled = 1e4 }\n");
    assert_eq!(
        c.tuning.step2.rls.initial_covariance,
        InitialCovariance::Scaled(1e4)
    );
    let c = parse("[tuning.rtls]\nmode = { inverse_power = { iterations = 3 } }\n");
    assert_eq!(
        c.tuning.step1.rtls.mode,
        crate::estimate::TlsMode::InversePower { iterations: 3 }
    );
}

#[test]
fn bad_tuning_names_the_field() {
    let e = error("[tuning.rsl]\nlambda = 0.9\n");
    assert!(e.starts_with("tuning.rsl: unknown estimator 'rsl'"), "{e}");
    let e = error("[tuning.rls]\nlamda = 0.9\n");
    assert!(e.starts_with("tuning.rls:") && e.contains("lamda"), "{e}");
    let e = error("[tuning.step1.apsa]\nmemory = 0\n");
    assert_eq!(
        e,
        "tuning.step1.apsa.memory: must be 1 to 1000 blocks, got 0"
    );
    let e = error("[tuning.apsa]\nmemory = 1000000000\n");
    assert!(e.contains("memory: must be 1 to 1000"), "{e}");
    let e = error("[tuning.step3.rls]\nlambda = 0.9\n");
    assert!(e.starts_with("tuning.step3: unknown step"), "{e}");
    let e = error("[tuning.rls]\nlambda = 1.5\n");
    assert_eq!(e, "tuning.step1.rls.lambda: must be in (0, 1], got 1.5");
    let e = error("[hampel]\nhalf_width = 0\nthreshold = 8.0\n");
    assert!(e.starts_with("hampel:"), "{e}");
    assert!(error("summary_span = nan\n").starts_with("summary_span:"));
    assert!(error("smooth_half_width = 100000\n").starts_with("smooth_half_width"));
    assert!(error("dt = 1e9\n").starts_with("dt:"));
    assert!(error("condition_threshold = -1.0\n").starts_with("condition_threshold:"));
    assert!(error("batch_s = -10.0\n").starts_with("batch_s:"));
    assert!(error("[tuning.rls-apsa]\nrho_1 = inf\n").contains("rho_1"));
}

#[test]
fn identify_config_example_in_schemas_readme_parses() {
    let readme = include_str!("../../../../schemas/README.md");
    let section = &readme[readme.find("## Identification config").unwrap()..];
    let start = section.find("```toml\n").unwrap() + "```toml\n".len();
    let block = &section[start..start + section[start..].find("```").unwrap()];
    let c = parse(block);
    assert_eq!(c.estimators.len(), 4);
    assert!(c.tuning.step1.rls_apsa.two_way && c.tuning.step2.rls_apsa.two_way);
    assert_eq!(c.tuning.step1.rls_apsa.rho_1, 1e-3);
    assert_eq!(c.tuning.step2.rls_apsa.rho_1, 0.01);
    assert_eq!(
        c.tuning.step2.rls.initial_covariance,
        InitialCovariance::Auto { factor: 1e8 }
    );
}

#[test]
fn to_toml_reads_back_to_the_same_settings() {
    let tuned = parse("preset = \"paper\"\n[tuning.step2.rls-apsa]\ntwo_way = true\n");
    for c in [
        IdentifyConfig::preset(Preset::Grapple),
        IdentifyConfig::preset(Preset::Paper),
        tuned,
    ] {
        let text = c.to_toml();
        assert_eq!(parse(&text), c, "{text}");
    }
}

#[test]
fn errors_carry_the_key_and_the_reason() {
    let e = IdentifyConfig::from_toml_str("[tuning.rls]\nlambda = 1.5\n").unwrap_err();
    assert_eq!(e.key, "tuning.step1.rls.lambda");
    assert_eq!(e.reason, "must be in (0, 1], got 1.5");
    let e = IdentifyConfig::from_toml_str("dt = -1.0\n").unwrap_err();
    assert_eq!(
        (e.key.as_str(), e.reason.as_str()),
        ("dt", "must be in (0, 60] s, got -1")
    );
}

#[test]
fn widths_in_samples_and_in_seconds_both_read_back() {
    use super::super::smooth::Extent;
    use super::super::windows::Stride;
    let samples = parse("stride = 3\nsmooth_half_width = 12\nsmooth_attitude_half_width = 40\n");
    assert_eq!(samples.window.stride, Stride::Samples(3));
    let sm = samples.smooth.expect("smoothing on");
    assert_eq!(sm.half_width, Extent::Samples(12));
    assert_eq!(sm.attitude_half_width, Extent::Samples(40));
    let seconds = parse("stride_s = 0.02\nsmooth_s = 0.1\n");
    assert_eq!(seconds.window.stride, Stride::Seconds(0.02));
    let sm = seconds.smooth.expect("smoothing on");
    assert_eq!(sm.half_width, Extent::Seconds(0.1));
    // the attitude keeps at least the default 0.25 s
    assert_eq!(sm.attitude_half_width, Extent::Seconds(0.25));
    assert_eq!(parse("stride_s = 0.0\n").window.stride, Stride::Hop);
    assert_eq!(parse("smooth_s = 0.0\n").smooth, None);
    for c in [samples, seconds] {
        assert_eq!(parse(&c.to_toml()), c);
    }
}

#[test]
fn a_width_in_both_units_is_an_error_naming_both_keys() {
    assert!(error("stride = 2\nstride_s = 0.01\n").starts_with("stride, stride_s:"));
    assert!(
        error("smooth_half_width = 2\nsmooth_s = 0.01\n")
            .starts_with("smooth_half_width, smooth_s:")
    );
    assert!(error("stride_s = -1.0\n").starts_with("stride_s:"));
    assert!(error("smooth_s = 100.0\n").starts_with("smooth_half_width / smooth_s:"));
    assert!(error("rule = \"cubic\"\n").contains("rule"));
}

/// `[spacecraft_uncertainty]`: read, partial tables default to 0, round-tripped by
/// `to_toml`, unknown keys and out-of-range values named.
#[test]
fn spacecraft_uncertainty_reads_round_trips_and_names_bad_values() {
    assert_eq!(parse("").spacecraft_uncertainty, None);
    let c = parse("[spacecraft_uncertainty]\nmass = 0.05\ncentroid = 0.02\n");
    assert_eq!(
        c.spacecraft_uncertainty,
        Some(SpacecraftUncertainty {
            mass: 0.05,
            centroid: 0.02,
            inertia: 0.0
        })
    );
    assert_eq!(parse(&c.to_toml()), c);
    assert!(
        error("[spacecraft_uncertainty]\nmass = -0.1\n")
            .starts_with("spacecraft_uncertainty.mass: must be in [0, 0.5], got -0.1")
    );
    assert!(error("[spacecraft_uncertainty]\nmas = 0.1\n").contains("mas"));
}

/// `bias_compensation`: on for the contact method in the grapple preset, off in the paper
/// preset; `false` disables, a partial table keeps the other defaults, it round-trips
/// through `to_toml`, and a bad value names its key.
#[test]
fn bias_compensation_reads_round_trips_and_names_bad_values() {
    let on = parse("")
        .bias_compensation
        .expect("on in the grapple preset");
    assert_eq!(
        (on.replicates, on.methods.clone()),
        (4, vec![Method::Contact])
    );
    assert_eq!(parse("preset = \"paper\"\n").bias_compensation, None);
    assert_eq!(parse("bias_compensation = false\n").bias_compensation, None);
    assert_eq!(
        parse("preset = \"paper\"\nbias_compensation = true\n").bias_compensation,
        Some(on)
    );
    let c = parse("[bias_compensation]\nreplicates = 8\nmethods = [\"contact\", \"momentum\"]\n");
    let b = c.bias_compensation.clone().expect("a table");
    assert_eq!((b.replicates, b.estimate_s, b.seed), (8, 2.0, 1));
    assert_eq!(b.methods, vec![Method::Contact, Method::Momentum]);
    assert_eq!(parse(&c.to_toml()), c);
    assert_eq!(
        parse(&parse("bias_compensation = false").to_toml()).bias_compensation,
        None
    );
    assert!(
        error("[bias_compensation]\nreplicates = 100\n")
            .starts_with("bias_compensation.replicates: at most 64, got 100"),
        "{}",
        error("[bias_compensation]\nreplicates = 100\n")
    );
    assert!(
        error("[bias_compensation]\nestimate_s = -1.0\n")
            .starts_with("bias_compensation.estimate_s")
    );
    assert!(error("[bias_compensation]\ncopies = 3\n").contains("copies"));
}

fn momentum_and_contact(c: &IdentifyConfig) -> (Vec<EstimatorKind>, Vec<EstimatorKind>) {
    (
        c.estimators_of(Method::Momentum),
        c.estimators_of(Method::Contact),
    )
}

/// The default-lane rule (docs/design.md section 14): the grapple preset's momentum method
/// runs `ls-physical` only with `[spacecraft_uncertainty]` stated, the contact method
/// always; a stated estimator list runs on both methods as it is.
#[test]
fn momentum_ls_physical_is_a_default_lane_only_with_a_stated_spacecraft_uncertainty() {
    use EstimatorKind::{Ls, PhysicalLs, Rls};
    let stated = "[spacecraft_uncertainty]\nmass = 0.05\ncentroid = 0.0289\n";
    let explicit = "estimators = [\"ls\", \"rls\", \"ls-physical\"]\n";
    // No statement, the preset's estimators: the momentum lane is left out, and said so.
    for c in [IdentifyConfig::preset(Preset::Grapple), parse("")] {
        assert_eq!(
            momentum_and_contact(&c),
            (vec![Ls, Rls], vec![Ls, Rls, PhysicalLs])
        );
        let omitted = c.omitted_lanes();
        assert_eq!(omitted.len(), 1);
        assert_eq!(
            (omitted[0].method, omitted[0].estimator),
            (Method::Momentum, PhysicalLs)
        );
        assert_eq!(
            omitted[0].describe(),
            "momentum ls-physical: not run (no [spacecraft_uncertainty] stated; a physical \
             projection of a biased fit moves it further from the truth, docs/design.md \
             section 14)"
        );
        assert_eq!(c.lanes().len(), 5);
    }
    // Stated: both methods run it.
    let c = parse(stated);
    assert_eq!(
        momentum_and_contact(&c),
        (vec![Ls, Rls, PhysicalLs], vec![Ls, Rls, PhysicalLs])
    );
    assert!(c.omitted_lanes().is_empty());
    // An explicit list, even the preset's own, beats the default: both methods run it.
    for c in [parse(explicit), {
        let mut c = IdentifyConfig::preset(Preset::Grapple);
        c.set_estimators(vec![Ls, Rls, PhysicalLs]);
        c
    }] {
        assert!(c.estimators_stated);
        assert_eq!(
            momentum_and_contact(&c),
            (vec![Ls, Rls, PhysicalLs], vec![Ls, Rls, PhysicalLs])
        );
        assert!(c.omitted_lanes().is_empty());
    }
    // A list that is no preset's was set by hand: it runs as it is.
    let mut c = IdentifyConfig::preset(Preset::Grapple);
    c.estimators = vec![PhysicalLs, Ls];
    assert_eq!(c.estimators_of(Method::Momentum), vec![PhysicalLs, Ls]);
    // The paper preset has no physical lane to leave out.
    assert!(
        IdentifyConfig::preset(Preset::Paper)
            .omitted_lanes()
            .is_empty()
    );
    // Written out and read back, each keeps its lanes: default lanes stay default.
    for text in ["", stated, explicit, "preset = \"paper\"\n"] {
        let c = parse(text);
        let back = parse(&c.to_toml());
        assert_eq!(back, c, "{text}");
        assert_eq!(back.lanes(), c.lanes(), "{text}");
    }
}
