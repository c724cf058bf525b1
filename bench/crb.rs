//! Cramér-Rao bound of the grasped object's inertial parameters under the simulator's paper
//! noise (docs/design.md section 14, "What the force sensors' noise allows").
//!
//! For `paper-3dof` and `paper-7dof` with `--noise paper` (as `grapple simulate` runs them):
//! the noise-free truth at every sample; the object's Newton-Euler regressor per sample,
//! `[f; tau] = Y(w, wdot, acc) pi` (object frame U, torque about the grasp point `p_U`, no
//! gravity); the Fisher information `J = sum Y^T R^-1 Y` of the wrench readings under the
//! paper noise's Gaussian part (white + coloured, its banded covariance exactly; the
//! impulses counted as known); `J^-1` mapped to the reported parameters (m, a, I about the
//! centroid) by the delta method and scaled as `bench/campaign.py` scales errors. Kinematics
//! are taken as known exactly, so the base channels' noise is left out: a lower bound.
//!
//! Usage: `cargo run --release -p grapple-bench --example crb` (about 4 s); `-- --check N`
//! instead compares the bound with weighted LS on `N` noisy simulator runs per preset; the
//! check that the regressor reproduces the simulator's wrenches:
//! `cargo test -p grapple-bench --example crb`.

use grapple_physics::kinematics::inertia_rate_matrix;
use grapple_physics::model::{
    Object, RobotModel, ScenarioPreset, inertia_from_vector, inertia_to_vector, preset,
};
use grapple_physics::sim::free_floating::{FreeFloating, TrueState};
use grapple_physics::sim::noise::{COLOURED_DELAY, IMPULSES, NoiseSpec};
use grapple_physics::sim::scenario::Scenario;
use grapple_physics::sim::sensors::{self, SignalMagnitudes};
use grapple_physics::telemetry::{Payload, Role, Sample, Wrench};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The regressor of one wrench reading: 6 rows (force N, torque N m) by the 10 parameters.
type Regressor = SMatrix<f64, 6, 10>;
/// Ten parameters, or one row of a regressor.
type Params = SVector<f64, 10>;
/// A 10 x 10 information or covariance matrix.
type Info = SMatrix<f64, 10, 10>;

/// The reported parameters' names, in `identify::output::PARAMETER_NAMES` order.
const NAMES: [&str; 10] = [
    "m", "ax", "ay", "az", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz",
];
/// Seeds per campaign: the bound's "worst of" count.
const SEEDS: usize = 100;
/// Monte Carlo trials for the worst over a kind's components.
const TRIALS: usize = 4001;

/// The object's motion at one sample, object frame U (origin `p_U`, docs/design.md section 10).
#[derive(Debug, Clone, Copy)]
struct Motion {
    /// Angular rate `^U w`, rad/s.
    w: Vector3<f64>,
    /// Angular acceleration `^U wdot`, rad/s^2.
    wd: Vector3<f64>,
    /// Acceleration of the grasp point `R_U^T pddot_U`, m/s^2 (no gravity in orbit).
    acc: Vector3<f64>,
}

/// The object's exact motion at `s`, object frame: the simulator's forward-recursion
/// accelerations (link n's centre of mass and angular acceleration) carried rigidly to
/// `p_U`, with no use of the object's own parameters.
fn object_motion(model: &RobotModel, s: &TrueState) -> Motion {
    let n = model.dof();
    let link = &s.kinematics.bodies[n];
    let o = &s.kinematics.object;
    let (w, wd) = (o.angular_velocity, s.accelerations.angular[n]);
    let r = o.joint - link.com;
    let acc = s.accelerations.com[n] + wd.cross(&r) + w.cross(&w.cross(&r));
    let rt = o.rotation.transpose();
    Motion {
        w: rt * w,
        wd: rt * wd,
        acc: rt * acc,
    }
}

/// Newton-Euler regressor of a rigid body about a body-fixed point (Atkeson, An and
/// Hollerbach 1986, IJRR 5(3), Eq 6-9; Pinocchio's `bodyRegressor` with the classical
/// acceleration), for `pi = [m, m a, I_o#]` (`I_o` about `p_U`, `#` as Eq 17):
///
/// ```text
/// f   = m acc + ([wd]x + [w]x[w]x) (m a)
/// tau = -[acc]x (m a) + (#(wd) + [w]x #(w)) I_o#          (about p_U)
/// ```
fn regressor(m: &Motion) -> Regressor {
    let wx = m.w.cross_matrix();
    let mut y = Regressor::zeros();
    y.fixed_view_mut::<3, 1>(0, 0).copy_from(&m.acc);
    y.fixed_view_mut::<3, 3>(0, 1)
        .copy_from(&(m.wd.cross_matrix() + wx * wx));
    y.fixed_view_mut::<3, 3>(3, 1)
        .copy_from(&(-m.acc.cross_matrix()));
    y.fixed_view_mut::<3, 6>(3, 4)
        .copy_from(&(inertia_rate_matrix(&m.wd) + wx * inertia_rate_matrix(&m.w)));
    y
}

/// `pi = [m, m a, I_o#]` of the object: `I_o = I_c + m (|a|^2 1 - a a^T)` about `p_U`.
fn standard_parameters(o: &Object) -> Params {
    let a = o.a;
    let io = o.inertia + (Matrix3::identity() * a.norm_squared() - a * a.transpose()) * o.mass;
    let ma = a * o.mass;
    let i = inertia_to_vector(&io);
    Params::from_column_slice(&[o.mass, ma.x, ma.y, ma.z, i[0], i[1], i[2], i[3], i[4], i[5]])
}

/// `d pi / d theta` at the truth, `theta = [m, a, I_c#]` the reported parameters.
fn parameter_jacobian(o: &Object) -> Info {
    let (m, a) = (o.mass, o.a);
    let shift = |a: &Vector3<f64>| Matrix3::identity() * a.norm_squared() - a * a.transpose();
    let mut g = Info::zeros();
    g[(0, 0)] = 1.0;
    g.fixed_view_mut::<3, 1>(1, 0).copy_from(&a);
    g.fixed_view_mut::<6, 1>(4, 0)
        .copy_from(&inertia_to_vector(&shift(&a)));
    for j in 0..3 {
        let e = Vector3::ith(j, 1.0);
        g[(1 + j, 1 + j)] = m;
        let d = Matrix3::identity() * (2.0 * a[j]) - e * a.transpose() - a * e.transpose();
        g.fixed_view_mut::<6, 1>(4, 1 + j)
            .copy_from(&(inertia_to_vector(&d) * m));
    }
    g.fixed_view_mut::<6, 6>(4, 4)
        .copy_from(&Matrix6::<f64>::identity());
    g
}

/// The wrench map from the object frame (torque about `p_U`) to the wrist reading's frame,
/// link n (torque about `p_n`): `f_n = R f`, `tau_n = R tau + d x R f`, `R = R_n^T R_U`,
/// `d = R_n^T (p_U - p_n)`. The wrist reading is this of the object's wrench plus link n's
/// own known Newton-Euler part (docs/design.md section 3).
fn wrist_map(model: &RobotModel, s: &TrueState) -> Matrix6<f64> {
    let link = &s.kinematics.bodies[model.dof()];
    let o = &s.kinematics.object;
    let r = link.rotation.transpose() * o.rotation;
    let d = link.rotation.transpose() * (o.joint - link.joint);
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    x.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(d.cross_matrix() * r));
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    x
}

/// One sample's regressors: the contact reading (object frame, about `p_U`) and the wrist
/// reading less link n's known part (link n frame, about `p_n`).
struct Rows {
    contact: Regressor,
    wrist: Regressor,
}

/// The rows at every contact-sensor sample of the noise-free run (`k / rate`, s, as the
/// simulator's sensor schedule lays them; the wrist samples at the same times).
fn truth_rows(scenario: &Scenario, model: &RobotModel) -> Vec<Rows> {
    let rate = scenario.rate(&scenario.sensors.contact);
    assert_eq!(rate, scenario.rate(&scenario.sensors.wrist), "one schedule");
    let count = (scenario.duration * rate + 1e-9).floor() as usize + 1;
    let mut sim = FreeFloating::new(
        model.clone(),
        scenario.trajectory.clone(),
        scenario.max_step,
    );
    (0..count)
        .map(|k| {
            let s = sim.state_at(k as f64 / rate);
            let y = regressor(&object_motion(model, &s));
            Rows {
                contact: y,
                wrist: wrist_map(model, &s) * y,
            }
        })
        .collect()
}

/// One wrench component's noise (docs/design.md section 16): `e_i = M (s_w x1_i + s_c (x2_i
/// + 0.01 x2_{i-lag}))`, variance `M^2 (s_w^2 + s_c^2 (1 + 1e-4 [i >= lag]))`, covariance
/// `0.01 M^2 s_c^2` between samples `lag` apart, none otherwise.
#[derive(Debug, Clone, Copy)]
struct ComponentNoise {
    /// Variance of the first `lag` samples, channel unit squared.
    first: f64,
    /// Variance of the rest.
    rest: f64,
    /// Covariance at lag `lag`.
    lagged: f64,
    /// The coloured term's delay, samples.
    lag: usize,
}

impl ComponentNoise {
    /// The noise of a component with signal magnitude `m` sampled every `period` s.
    fn new(spec: NoiseSpec, m: f64, period: f64) -> Self {
        let (w, c) = (spec.white, spec.coloured);
        Self {
            first: m * m * (w * w + c * c),
            rest: m * m * (w * w + c * c * 1.0001),
            lagged: m * m * 0.01 * c * c,
            lag: (COLOURED_DELAY / period).round().max(1.0) as usize,
        }
    }
}

/// `Y^T R^-1 Y` of one component's rows `ys` under `noise`: `R` splits into `lag`
/// interleaved tridiagonal blocks; each is factored `L L^T` (`L` bidiagonal) and the
/// information is `Z^T Z`, `Z = L^-1 Y`, by forward substitution.
fn component_information(ys: &[Params], noise: &ComponentNoise) -> Info {
    let mut j = Info::zeros();
    for r in 0..noise.lag {
        let mut prev: Option<(f64, Params)> = None;
        for (i, y) in ys.iter().enumerate().skip(r).step_by(noise.lag) {
            let d = if i < noise.lag {
                noise.first
            } else {
                noise.rest
            };
            let (l, z) = match prev {
                None => (d.sqrt(), y / d.sqrt()),
                Some((lp, zp)) => {
                    let s = noise.lagged / lp;
                    let l = (d - s * s).sqrt();
                    (l, (y - zp * s) / l)
                }
            };
            j += z * z.transpose();
            prev = Some((l, z));
        }
    }
    j
}

/// A group of wrench readings the bound is computed on: rows 0-2 force, 3-5 torque.
struct ReadingSet {
    name: &'static str,
    contact: std::ops::Range<usize>,
    wrist: std::ops::Range<usize>,
}

/// The three groups: the contact wrench alone, what the contact method reads (contact
/// force and wrist wrench; docs/design.md section 3), and every wrench reading.
const SETS: [ReadingSet; 3] = [
    ReadingSet {
        name: "contact f+tau",
        contact: 0..6,
        wrist: 0..0,
    },
    ReadingSet {
        name: "contact f + wrist f+tau",
        contact: 0..3,
        wrist: 0..6,
    },
    ReadingSet {
        name: "all four",
        contact: 0..6,
        wrist: 0..6,
    },
];

/// Per wrench component (contact 0-5, wrist 6-11) its information over the run.
fn informations(rows: &[Rows], mags: &SignalMagnitudes, scenario: &Scenario) -> Vec<Info> {
    let spec = scenario.noise.force_spec();
    let period = 1.0 / scenario.rate(&scenario.sensors.contact);
    let m = [
        mags.contact_force,
        mags.contact_torque,
        mags.wrist_force,
        mags.wrist_torque,
    ];
    (0..12)
        .map(|c| {
            let (k, row) = (c / 3, c % 6);
            let ys: Vec<Params> = rows
                .iter()
                .map(|r| {
                    let y = if c < 6 { &r.contact } else { &r.wrist };
                    y.row(row).transpose()
                })
                .collect();
            component_information(&ys, &ComponentNoise::new(spec, m[k][c % 3], period))
        })
        .collect()
}

/// The scale of each reported parameter's error as `bench/campaign.py` states it: % of the
/// true mass and of each true principal moment, mm for the centroid, % of the largest true
/// principal moment for the products (per unit of the parameter).
fn error_scales(o: &Object) -> Params {
    let i = inertia_to_vector(&o.inertia);
    let largest = i[0].abs().max(i[3].abs()).max(i[5].abs());
    Params::from_fn(|k, _| match k {
        0 => 100.0 / o.mass,
        1..=3 => 1000.0,
        4 | 7 | 9 => 100.0 / i[k - 4].abs(),
        _ => 100.0 / largest,
    })
}

/// The bound's covariance of the reported parameters' errors (campaign units) from the
/// information `j` on `pi`: `(S^-1 G^T J G S^-1)^-1`, `G` = [`parameter_jacobian`],
/// `S` = [`error_scales`].
fn error_covariance(j: &Info, o: &Object) -> Info {
    let g = parameter_jacobian(o);
    let s_inv = Info::from_diagonal(&error_scales(o).map(|s| 1.0 / s));
    let je = s_inv * g.transpose() * j * g * s_inv;
    je.cholesky()
        .expect("information positive definite")
        .inverse()
}

/// The median of the largest of `n` independent `|N(0, 1)|`: `z` with
/// `erf(z / sqrt 2)^n = 1/2` (by bisection; 0.674 for `n = 1`, 2.70 for 100).
fn median_worst(n: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if libm::erf(mid / std::f64::consts::SQRT_2).powi(n as i32) < 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The parameter kinds of the issue's targets: name, indices, target (campaign units).
const KINDS: [(&str, &[usize], f64); 4] = [
    ("mass", &[0], 0.1),
    ("centroid", &[1, 2, 3], 0.5),
    ("principal", &[4, 7, 9], 0.4),
    ("products", &[5, 6, 8], 0.3),
];

/// Monte Carlo, over [`TRIALS`] campaigns of [`SEEDS`] draws from `N(0, cov)`, of each
/// kind's worst `|error|` over its components and the seeds (correlations kept): its
/// median, and the fraction of campaigns whose worst meets the kind's target.
fn kind_worst(cov: &Info) -> [(f64, f64); 4] {
    let l = cov.cholesky().expect("covariance positive definite").l();
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let mut worst: Vec<[f64; 4]> = (0..TRIALS)
        .map(|_| {
            let mut w = [0.0f64; 4];
            for _ in 0..SEEDS {
                let e = l * Params::from_fn(|_, _| StandardNormal.sample(&mut rng));
                for (k, (_, idx, _)) in KINDS.iter().enumerate() {
                    w[k] = idx.iter().fold(w[k], |m, &i| m.max(e[i].abs()));
                }
            }
            w
        })
        .collect();
    std::array::from_fn(|k| {
        worst.sort_by(|a, b| a[k].total_cmp(&b[k]));
        let met = worst.iter().filter(|w| w[k] <= KINDS[k].2).count();
        (worst[TRIALS / 2][k], met as f64 / TRIALS as f64)
    })
}

/// Measured contact LS, grapple preset, 100 seeds 60001-60100 (`bench/campaign.sh 100 60001`
/// on `b5328fe`, docs/design.md section 14): worst and mean `|error|` per parameter, campaign
/// units.
fn measured(p: ScenarioPreset) -> [(f64, f64); 10] {
    match p {
        ScenarioPreset::Paper3Dof => [
            (0.124, 0.0424),
            (1.62, 0.49),
            (0.556, 0.173),
            (0.399, 0.122),
            (1.38, 0.419),
            (0.45, 0.148),
            (0.449, 0.145),
            (0.892, 0.305),
            (0.201, 0.072),
            (1.63, 0.536),
        ],
        _ => [
            (0.134, 0.0411),
            (0.521, 0.137),
            (0.747, 0.216),
            (0.418, 0.14),
            (0.325, 0.107),
            (0.123, 0.035),
            (0.0886, 0.0326),
            (0.315, 0.112),
            (0.175, 0.0697),
            (0.127, 0.0442),
        ],
    }
}

/// The bound's covariance (campaign units) of a preset's run, one per [`SETS`] entry.
fn preset_covariances(p: ScenarioPreset) -> (RobotModel, Vec<Info>) {
    let model = preset(p);
    let scenario = Scenario::preset(p);
    let mags = sensors::run(&scenario, &model, |_| Ok::<(), ()>(()), |_| {})
        .expect("the emitter never fails");
    let rows = truth_rows(&scenario, &model);
    let infos = informations(&rows, &mags, &scenario);
    let covs = SETS
        .iter()
        .map(|set| {
            let sum = |r: &std::ops::Range<usize>, off: usize| {
                r.clone().fold(Info::zeros(), |j, c| j + infos[c + off])
            };
            error_covariance(&(sum(&set.contact, 0) + sum(&set.wrist, 6)), &model.object)
        })
        .collect();
    (model, covs)
}

/// Prints a preset's table: per parameter the measured worst and mean, and per reading set
/// the bound's sd, the median worst of 100 and the mean `|error|`; then per kind.
fn print_preset(p: ScenarioPreset) {
    let (_, covs) = preset_covariances(p);
    let z = median_worst(SEEDS);
    let mean = (2.0 / std::f64::consts::PI).sqrt();
    println!("\n## {} (paper noise)\n", p.name());
    print!("| parameter | measured worst | measured mean |");
    for s in &SETS {
        print!(" {}: sd, worst of {SEEDS}, mean |e| |", s.name);
    }
    println!("\n|---|---|---|---|---|---|");
    for (k, (w, m)) in measured(p).iter().enumerate() {
        print!("| {} | {w} | {m} |", NAMES[k]);
        for c in &covs {
            let sd = c[(k, k)].sqrt();
            print!(" {}, {}, {} |", sig3(sd), sig3(z * sd), sig3(mean * sd));
        }
        println!();
    }
    print_kinds(p, &covs);
}

/// `x` to three significant figures.
fn sig3(x: f64) -> String {
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// Per kind: target, measured worst, and each set's Monte Carlo median worst of 100 with
/// the chance that an estimator at the bound meets the target.
fn print_kinds(p: ScenarioPreset, covs: &[Info]) {
    let meas = measured(p);
    let worst: Vec<[(f64, f64); 4]> = covs.iter().map(kind_worst).collect();
    let sets = SETS.map(|s| s.name).join(" / ");
    println!(
        "\n| kind | target | measured worst | CRB median worst of {SEEDS} (P worst <= target): {sets} |"
    );
    println!("|---|---|---|---|");
    for (k, (name, idx, target)) in KINDS.iter().enumerate() {
        let m = idx.iter().fold(0.0f64, |a, &i| a.max(meas[i].0));
        let b: Vec<String> = worst
            .iter()
            .map(|w| format!("{} ({:.0} %)", sig3(w[k].0), 100.0 * w[k].1))
            .collect();
        println!("| {name} | {target} | {m} | {} |", b.join(" / "));
    }
}

/// A wrench as `[f; tau]`.
fn stacked(w: &Wrench) -> Vector6<f64> {
    Vector6::new(
        w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z,
    )
}

/// The simulator's noisy contact readings of one run, in time order (object frame, about `p_U`).
fn noisy_contact(scenario: &Scenario, model: &RobotModel) -> Vec<Vector6<f64>> {
    let mut out = Vec::new();
    let keep = |s: Sample| {
        if let (false, Role::Contact, Payload::Wrench(w)) =
            (s.channel.truth, s.channel.role, &s.payload)
        {
            out.push(stacked(w));
        }
        Ok::<(), ()>(())
    };
    sensors::run(scenario, model, keep, |_| {}).expect("the emitter never fails");
    out
}

/// Weighted LS of `pi` on contact readings with the exact regressors (weight `1 / var` per
/// component), leaving out the samples in `skip` (the impulses, as the spike filter does).
fn weighted_ls(rows: &[Rows], readings: &[Vector6<f64>], var: &[f64; 6], skip: &[usize]) -> Params {
    let (mut n, mut r) = (Info::zeros(), Params::zeros());
    for (k, (row, b)) in rows.iter().zip(readings).enumerate() {
        if skip.contains(&k) {
            continue;
        }
        for c in 0..6 {
            let y = row.contact.row(c).transpose();
            n += y * y.transpose() / var[c];
            r += y * (b[c] / var[c]);
        }
    }
    n.cholesky()
        .expect("normal equations positive definite")
        .solve(&r)
}

/// The reported parameters `theta = [m, a, I_c#]` of `pi = [m, m a, I_o#]`.
fn reported(pi: &Params) -> Params {
    let m = pi[0];
    let a = Vector3::new(pi[1], pi[2], pi[3]) / m;
    let io = inertia_from_vector(&pi.fixed_rows::<6>(4).into_owned());
    let ic = io - (Matrix3::identity() * a.norm_squared() - a * a.transpose()) * m;
    let i = inertia_to_vector(&ic);
    Params::from_column_slice(&[m, a.x, a.y, a.z, i[0], i[1], i[2], i[3], i[4], i[5]])
}

/// The check that the bound is the simulator's: `seeds` noisy runs (seeds 70001 on),
/// each identified by weighted LS on the contact readings with exact kinematics (an
/// efficient estimator for this data); their rms error against the contact-wrench bound.
fn check(p: ScenarioPreset, seeds: u64) {
    let model = preset(p);
    let mut scenario = Scenario::preset(p);
    let mags = sensors::run(&scenario, &model, |_| Ok::<(), ()>(()), |_| {})
        .expect("the emitter never fails");
    let rows = truth_rows(&scenario, &model);
    let rate = scenario.rate(&scenario.sensors.contact);
    let skip: Vec<usize> = IMPULSES
        .iter()
        .map(|(t, _)| (t * rate).round() as usize)
        .collect();
    let spec = scenario.noise.force_spec();
    let m = [mags.contact_force, mags.contact_torque];
    let var: [f64; 6] =
        std::array::from_fn(|c| ComponentNoise::new(spec, m[c / 3][c % 3], 1.0 / rate).rest);
    let truth = reported(&standard_parameters(&model.object));
    let scale = error_scales(&model.object);
    let mut ss = Params::zeros();
    for seed in 70001..70001 + seeds {
        scenario.seed = seed;
        let e = (reported(&weighted_ls(
            &rows,
            &noisy_contact(&scenario, &model),
            &var,
            &skip,
        )) - truth)
            .component_mul(&scale);
        ss += e.component_mul(&e);
    }
    let (_, covs) = preset_covariances(p);
    println!(
        "\n{}: {seeds} seeds, rms error of weighted LS / CRB sd (contact f+tau):",
        p.name()
    );
    for k in 0..10 {
        let rms = (ss[k] / seeds as f64).sqrt();
        let sd = covs[0][(k, k)].sqrt();
        println!(
            "  {:4} {} / {} = {:.2}",
            NAMES[k],
            sig3(rms),
            sig3(sd),
            rms / sd
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(n) = args
        .iter()
        .position(|a| a == "--check")
        .and_then(|i| args.get(i + 1))
    {
        let n: u64 = n.parse().expect("--check N: a number of seeds");
        for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
            check(p, n);
        }
        return;
    }
    println!(
        "Cramér-Rao bound, contact wrench and wrist readings, paper noise (Gaussian part), \
         known kinematics; campaign units (% of m, mm, % of each principal moment, % of the \
         largest); median worst of {SEEDS} = {:.4} sd",
        median_worst(SEEDS)
    );
    for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
        print_preset(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grapple_physics::kinematics::world_inertia;
    use grapple_physics::sim::sensors::sensor_readings;
    use grapple_physics::sim::trajectory::CosineAcceleration;

    /// Link n's own Newton-Euler part of the wrist reading, link n frame (torque about `p_n`).
    fn wrist_known(model: &RobotModel, s: &TrueState) -> Vector6<f64> {
        let n = model.dof();
        let (link, body) = (&s.kinematics.bodies[n], model.body(n));
        let f = s.accelerations.com[n] * body.mass;
        let i = world_inertia(&link.rotation, &body.inertia);
        let (w, wd) = (link.angular_velocity, s.accelerations.angular[n]);
        let tau = i * wd + w.cross(&(i * w)) + (link.com - link.joint).cross(&f);
        let rt = link.rotation.transpose();
        let (f, tau) = (rt * f, rt * tau);
        Vector6::new(f.x, f.y, f.z, tau.x, tau.y, tau.z)
    }

    fn relative(got: Vector6<f64>, want: Vector6<f64>) -> f64 {
        (got - want).norm() / want.norm()
    }

    /// `Y pi_true` is the simulator's noise-free contact reading, and through the wrist map
    /// (plus link n's part) its wrist reading, to 1e-9 relative: the proof that the
    /// regressor, its frames and `pi` are right.
    #[test]
    fn the_regressor_reproduces_the_simulators_wrenches() {
        let mut worst = 0.0f64;
        for p in [ScenarioPreset::Paper3Dof, ScenarioPreset::Paper7Dof] {
            let model = preset(p);
            let pi = standard_parameters(&model.object);
            let mut sim = FreeFloating::new(model.clone(), CosineAcceleration::default(), 2.5e-3);
            for t in [0.35, 1.3, 12.05, 47.9, 99.995] {
                let s = sim.state_at(t);
                let (_, c, w) = sensor_readings(&s);
                let y = regressor(&object_motion(&model, &s));
                let (contact, wrist) = (stacked(&c), stacked(&w));
                let e = relative(y * pi, contact);
                assert!(e < 1e-9, "{} contact at {t}: {e:e}", p.name());
                worst = worst.max(e);
                let e = relative(
                    wrist_map(&model, &s) * y * pi + wrist_known(&model, &s),
                    wrist,
                );
                assert!(e < 1e-9, "{} wrist at {t}: {e:e}", p.name());
                worst = worst.max(e);
            }
        }
        eprintln!("largest relative residual: {worst:e}");
    }

    /// With no lagged covariance the banded information is the white sum; the parameter
    /// Jacobian matches central differences of `pi(theta)`; the worst-of-n median is right.
    #[test]
    fn the_bound_s_pieces_are_right() {
        let ys: Vec<Params> = (0..50)
            .map(|i| Params::from_fn(|k, _| ((i * 7 + k * 3) % 11) as f64 - 5.0))
            .collect();
        let noise = ComponentNoise {
            first: 2.0,
            rest: 2.0,
            lagged: 0.0,
            lag: 3,
        };
        let white = ys
            .iter()
            .fold(Info::zeros(), |j, y| j + y * y.transpose() / 2.0);
        assert!((component_information(&ys, &noise) - white).norm() < 1e-12 * white.norm());
        let o = preset(ScenarioPreset::Paper7Dof).object;
        let g = parameter_jacobian(&o);
        for j in [0, 2, 6] {
            let h = 1e-6;
            let bump = |d: f64| {
                let mut q = o.clone();
                match j {
                    0 => q.mass += d,
                    1..=3 => q.a[j - 1] += d,
                    _ => q.inertia[(0, 2)] += d,
                }
                if j == 6 {
                    q.inertia[(2, 0)] += d;
                }
                standard_parameters(&q)
            };
            let fd = (bump(h) - bump(-h)) / (2.0 * h);
            assert!(
                (fd - g.column(j)).norm() < 1e-6 * g.column(j).norm().max(1.0),
                "column {j}"
            );
        }
        assert!((median_worst(1) - 0.674_49).abs() < 1e-4);
    }
}
