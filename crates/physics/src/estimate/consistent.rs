//! Physically consistent least squares (the `ls-physical` estimator, docs/design.md
//! section 14): the least-squares estimate of the one-step identification parameters
//! `theta = [1/m, a, I#]` with its inertia constrained to the set of physical bodies,
//! which is convex in `theta`: `1/m > 0` and the second moment of the mass about the
//! centroid `Sigma = tr(I)/2 * 1 - I` positive semi-definite (equivalent to an inertia
//! that is positive semi-definite and meets the triangle inequality, Wensing, Kim and
//! Slotine 2017).
//!
//! When the LS mass is positive, the mass and centroid are kept as LS has them and only
//! the inertia is projected: the minimum of the LS cost over `I#` with `1/m, a` held. A
//! projection of all ten parameters lets a badly nonphysical inertia drag the mass and
//! centroid with it through their correlation in `N`: on `paper-3dof`, whose momentum fit
//! is biased by the spacecraft model's errors, it moved the mass from LS's 107 kg to
//! 136 kg (truth 100 kg). Held, the lane is never further from the truth than LS in mass
//! and centroid. When the LS mass is not positive, all ten are projected.
//!
//! The LS cost `f(theta) = theta^T N theta - 2 r^T theta` over the accumulated normal
//! equations is a convex quadratic and the set a spectrahedron, so the problem is a small
//! semidefinite program. It is solved in `theta` itself by the barrier method (Boyd and
//! Vandenberghe 2004, section 11.3): for a weight `t` growing by [`T_GROWTH`], the minimum
//! of `t f + phi`, `phi` the log barrier of the set (`barrier.rs`), is found by damped
//! Newton steps from the last, until the gap bound `NU / t` is [`REL_GAP`] of the cost's
//! excess over LS. Every iterate is strictly inside, so the estimate is a body the
//! verdict accepts (a rod or a point mass is approached, never returned), a plate lands on
//! its face of the boundary to the gap, and no parameterisation can hold the solve at a
//! point that is not the minimum. When the unconstrained LS estimate is already a physical
//! body it *is* the answer, returned unchanged (exact on noise-free data).
//!
//! From one window to the next the solution stays on the same face of the set (for the
//! 3-DOF plate, `Sigma` of rank 2), so each window first tries the face step (`face.rs`):
//! Newton's method on that face's optimality conditions from the previous solution,
//! accepted only with a certificate that it is as close to the least cost as the barrier
//! path's end. The barrier path is followed where it is not.

mod barrier;
mod face;

use super::{BatchLs, Estimator, LsConfig, Solver, Update};
use crate::model::{check_inertia, inertia_from_vector, inertia_to_vector};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};

type Vec10 = SVector<f64, 10>;
type Mat10 = SMatrix<f64, 10, 10>;

/// Growth of the barrier weight `t` from one centring to the next.
const T_GROWTH: f64 = 16.0;

/// The solve stops when the gap bound `NU / t` is this fraction of the cost's excess over
/// the LS minimum, `f(theta) - f(theta_LS)`.
const REL_GAP: f64 = 1e-10;

/// Centrings allowed in one solve (ample: each multiplies `t` by [`T_GROWTH`]).
const MAX_CENTRINGS: usize = 40;

/// A warm start re-enters the barrier path this factor below the final weight (two
/// growth steps), where the previous solution is close to the new central point.
const WARM_BACK_OFF: f64 = T_GROWTH * T_GROWTH;

/// Condition (smallest over largest eigenvalue of the Jacobi-scaled normal matrix over
/// the parameters solved for) below which the data do not determine them.
const UNDETERMINED: f64 = 1e-12;

/// Parameters `[1/m, a]` held at the LS estimate when its mass is positive.
const HELD: usize = 4;

/// Batch least squares whose estimate is the nearest physical body in the LS metric with
/// LS's mass and centroid (module docs). Ten parameters `[1/m (1/kg), a (m), I# (kg m^2)]`, object frame.
#[derive(Debug, Clone)]
pub struct ConsistentLs {
    ls: BatchLs,
    /// The last constrained solution (the warm start).
    warm: Option<Vec10>,
    theta: DVector<f64>,
}

impl ConsistentLs {
    /// An empty estimator with these LS settings.
    pub fn new(cfg: LsConfig) -> Self {
        Self {
            ls: BatchLs::new(10, cfg),
            warm: None,
            theta: DVector::zeros(10),
        }
    }
}

impl Estimator for ConsistentLs {
    fn name(&self) -> &'static str {
        "ls-physical"
    }
    fn dim(&self) -> usize {
        10
    }
    fn update(&mut self, t: f64, a: &DMatrix<f64>, b: &DVector<f64>) -> Update {
        let u = self.ls.update(t, a, b);
        let unconstrained = Vec10::from_iterator(self.ls.estimate().iter().copied());
        if is_physical(unconstrained.as_slice()) {
            self.theta = DVector::from_column_slice(unconstrained.as_slice());
            self.warm = None;
        } else {
            let n = Mat10::from_iterator(self.ls.normal_matrix().iter().copied());
            let r = n * unconstrained;
            let theta = solve(&n, &r, &unconstrained, self.warm);
            self.theta = DVector::from_column_slice(theta.as_slice());
            self.warm = Some(theta);
        }
        // The a-priori residual is the LS one (of the unconstrained solution).
        u
    }
    fn estimate(&self) -> DVector<f64> {
        self.theta.clone()
    }
    fn active_solver(&self) -> Solver {
        Solver::Ls
    }
    fn counts(&self) -> (u64, u64) {
        self.ls.counts()
    }
}

/// Whether `theta = [1/m, a, I#]` is a physical body: finite, positive mass, and an
/// inertia that passes [`check_inertia`] (the test the identification's verdict uses).
pub fn is_physical(theta: &[f64]) -> bool {
    theta.len() == 10
        && theta.iter().all(|x| x.is_finite())
        && theta[0] > 0.0
        && check_inertia(
            "object",
            &inertia_from_vector(&SVector::from_column_slice(&theta[4..])),
        )
        .is_ok()
}

/// `Sigma = tr(I)/2 * 1 - I` of an inertia about the centroid (kg m^2).
fn second_moment(i: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * (0.5 * i.trace()) - i
}

/// A strictly interior starting point from the unconstrained estimate: `1/m` by its
/// magnitude, `Sigma` with its eigenvalues raised to at least 1e-3 of the largest
/// magnitude (the inertia `I = tr(Sigma) 1 - Sigma` of that).
fn interior_start(theta: &Vec10) -> Vec10 {
    let mut start = *theta;
    start[0] = theta[0].abs().max(1e-12);
    let i = inertia_from_vector(&theta.fixed_rows::<6>(4).into_owned());
    let eig = second_moment(&i).symmetric_eigen();
    let floor = 1e-3 * eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
    let d = eig.eigenvalues.map(|v| v.max(floor));
    let sigma = eig.eigenvectors * Matrix3::from_diagonal(&d) * eig.eigenvectors.transpose();
    let inertia = Matrix3::identity() * sigma.trace() - sigma;
    start
        .fixed_rows_mut::<6>(4)
        .copy_from(&inertia_to_vector(&inertia));
    start
}

/// The change of the LS cost from `a` to `b`, `(b - a)^T (N (a + b) - 2 r)`: exact to
/// rounding of the change itself, where the difference of two costs would lose it.
fn cost_change(n: &Mat10, r: &Vec10, a: &Vec10, b: &Vec10) -> f64 {
    (b - a).dot(&(n * (a + b) - 2.0 * r))
}

/// The LS cost `theta^T N theta - 2 r^T theta` (the constant `b^T b` left out).
#[cfg(test)]
fn cost(n: &Mat10, r: &Vec10, theta: &Vec10) -> f64 {
    theta.dot(&(n * theta)) - 2.0 * r.dot(theta)
}

/// The cost's excess over the LS minimum at `theta`, `f(theta) - f(theta_LS)`, floored
/// at the smallest positive number.
fn excess(n: &Mat10, r: &Vec10, unconstrained: &Vec10, theta: &Vec10) -> f64 {
    cost_change(n, r, unconstrained, theta).max(f64::MIN_POSITIVE)
}

/// How many leading parameters the solve holds at their LS values: [`HELD`] (`1/m` and
/// `a`) when the LS mass is positive, so that only the inertia is projected; none (the
/// full ten-parameter projection) when it is not.
fn held_count(unconstrained: &Vec10) -> usize {
    if unconstrained[0] > 0.0 && unconstrained[0].is_finite() {
        HELD
    } else {
        0
    }
}

/// `theta` with its first `held` parameters replaced by the LS estimate's.
fn with_held(theta: &Vec10, unconstrained: &Vec10, held: usize) -> Vec10 {
    let mut out = *theta;
    out.rows_mut(0, held)
        .copy_from(&unconstrained.rows(0, held));
    out
}

/// Minimises the LS cost over physical bodies whose first `held_count` parameters are
/// the LS estimate's (module docs). From the previous solution `warm` (its held
/// parameters updated) the face step is tried first (`face.rs`); where it is not
/// certified, the barrier path is taken up from [`WARM_BACK_OFF`] below the
/// weight the gap rule asks for there; when that path fails to centre, or there is no
/// previous solution, it is followed from [`interior_start`] of the LS estimate.
fn solve(n: &Mat10, r: &Vec10, unconstrained: &Vec10, warm: Option<Vec10>) -> Vec10 {
    let held = held_count(unconstrained);
    let start = with_held(&interior_start(unconstrained), unconstrained, held);
    if !determined(n, held) {
        return start;
    }
    let warm = warm
        .map(|w| with_held(&w, unconstrained, held))
        .filter(|w| barrier::value(w).is_some());
    if let Some(previous) = warm {
        if let Some(theta) = face::step(n, r, unconstrained, &previous, held) {
            return theta;
        }
        let t = barrier::NU / (REL_GAP * excess(n, r, unconstrained, &previous));
        if let Ok(theta) = follow_path(n, r, unconstrained, previous, t / WARM_BACK_OFF, held) {
            return theta;
        }
    }
    let t = barrier::NU / excess(n, r, unconstrained, &start);
    match follow_path(n, r, unconstrained, start, t, held) {
        Ok(theta) => theta,
        // A path that stopped short: its last point if it costs no more than the start.
        Err(last) if cost_change(n, r, &start, &last) <= 0.0 => last,
        Err(_) => start,
    }
}

/// Whether the data determine the parameters the solve moves (those after the first
/// `held`): the Jacobi-scaled block of `N` over them has its smallest eigenvalue above
/// [`UNDETERMINED`] of its largest. When they do not (joints at rest leave the inertia
/// unexcited), `t f + phi` is unbounded below along the undetermined directions and the
/// solve is skipped: the estimate is [`interior_start`] of LS, a body.
fn determined(n: &Mat10, held: usize) -> bool {
    let k = 10 - held;
    let block = n.view((held, held), (k, k));
    let d = block.diagonal();
    if !d.iter().all(|x| *x > 0.0 && x.is_finite()) {
        return false;
    }
    let scale = d.map(|x| 1.0 / x.sqrt());
    let scaled = DMatrix::from_fn(k, k, |i, j| block[(i, j)] * scale[i] * scale[j]);
    let e = scaled.symmetric_eigenvalues();
    e.min() > UNDETERMINED * e.max()
}

/// The barrier path from `theta` at weight `t`: centre, stop once the gap bound `NU / t`
/// is [`REL_GAP`] of the cost's excess over LS, else raise `t` by [`T_GROWTH`]. `Err`
/// holds the last (interior) point when a centring fails or [`MAX_CENTRINGS`] run out.
fn follow_path(
    n: &Mat10,
    r: &Vec10,
    unconstrained: &Vec10,
    mut theta: Vec10,
    mut t: f64,
    held: usize,
) -> Result<Vec10, Vec10> {
    for _ in 0..MAX_CENTRINGS {
        let (next, centred) = barrier::centre(n, r, t, theta, held);
        theta = next;
        if !centred {
            return Err(theta);
        }
        if barrier::NU / t <= REL_GAP * excess(n, r, unconstrained, &theta) {
            return Ok(theta);
        }
        t *= T_GROWTH;
    }
    Err(theta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A body: mass 50 kg, centroid (0.1, -0.2, 0.3) m, and an inertia about it.
    fn body(i: [f64; 6]) -> Vec10 {
        let mut th = Vec10::zeros();
        th[0] = 1.0 / 50.0;
        th[1] = 0.1;
        th[2] = -0.2;
        th[3] = 0.3;
        th.fixed_rows_mut::<6>(4)
            .copy_from(&SVector::<f64, 6>::from_column_slice(&i));
        th
    }

    /// Rows `a` (6 x 10, columns of very different scales) with `b = a theta + noise`.
    fn feed(est: &mut ConsistentLs, truth: &Vec10, noise: f64, seed: u64) -> Vec10 {
        feed_towards(est, |_| *truth, noise, seed, |_| {})
    }

    /// As [`feed`], the rows' answer at update `k` being `target(k)` (a body or not).
    /// `after(est)` runs after each update.
    fn feed_towards(
        est: &mut ConsistentLs,
        target: impl Fn(usize) -> Vec10,
        noise: f64,
        seed: u64,
        mut after: impl FnMut(&ConsistentLs),
    ) -> Vec10 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let g = Normal::new(0.0, 1.0).unwrap();
        let mut ls = BatchLs::new(10, LsConfig::default());
        let scales = [100.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1];
        for k in 0..200 {
            let a = DMatrix::from_fn(6, 10, |_, c| g.sample(&mut rng) * scales[c]);
            let th = DVector::from_column_slice(target(k).as_slice());
            let b = &a * th + DVector::from_fn(6, |_, _| noise * g.sample(&mut rng));
            est.update(k as f64, &a, &b);
            ls.update(k as f64, &a, &b);
            after(est);
        }
        Vec10::from_iterator(ls.estimate().iter().copied())
    }

    #[test]
    fn the_interior_start_is_inside_and_keeps_a_physical_estimate() {
        let th = body([10.0, 0.5, -0.3, 12.0, 0.2, 15.0]);
        assert!((interior_start(&th) - th).amax() < 1e-12);
        let outside = body([0.7, 14.6, -1.6, -30.5, -14.2, -28.6]);
        let start = interior_start(&outside);
        assert!(is_physical(start.as_slice()), "{start}");
        assert!(barrier::value(&start).is_some());
    }

    #[test]
    fn noise_free_physical_data_give_the_truth_exactly() {
        let truth = body([10.0, 0.5, -0.3, 12.0, 0.2, 15.0]);
        let mut est = ConsistentLs::new(LsConfig::default());
        feed(&mut est, &truth, 0.0, 1);
        let e = Vec10::from_iterator(est.estimate().iter().copied());
        assert!(((e - truth).component_div(&truth.map(|x| x.abs().max(1e-3)))).amax() < 1e-9);
    }

    /// A thin plate (`Sigma_zz = 0`, Izz = Ixx + Iyy) with noise: the LS estimate falls
    /// outside the physical set on some seeds; the constrained one is physical on every
    /// seed, on the boundary (triangle gap ~0) when LS was outside, with LS's mass and
    /// centroid bit for bit, never worse in the LS cost than the true inertia with them,
    /// and close to the truth.
    #[test]
    fn a_plate_lands_on_the_boundary_not_across_it() {
        let truth = body([10.0, 0.0, 0.0, 20.0, 0.0, 30.0]);
        let mut outside = 0;
        for seed in 0..20 {
            let mut est = ConsistentLs::new(LsConfig::default());
            let ls = feed(&mut est, &truth, 0.05, seed);
            let e = Vec10::from_iterator(est.estimate().iter().copied());
            assert!(is_physical(e.as_slice()), "seed {seed}: {e}");
            if !is_physical(ls.as_slice()) {
                outside += 1;
                let i = inertia_from_vector(&e.fixed_rows::<6>(4).into_owned());
                let s = second_moment(&i).symmetric_eigen().eigenvalues.min();
                assert!(s.abs() < 1e-7 * 30.0, "seed {seed}: Sigma_min {s}");
            }
            assert_eq!(e.rows(0, HELD), ls.rows(0, HELD), "seed {seed}");
            let n = Mat10::from_iterator(est.ls.normal_matrix().iter().copied());
            let r = n * ls;
            // Not worse than the true inertia (a physical body) with LS's mass and centroid.
            let rival = with_held(&truth, &ls, HELD);
            assert!(cost(&n, &r, &e) <= cost(&n, &r, &rival) + 1e-9 * cost(&n, &r, &ls).abs());
            assert!((e[9] - 30.0).abs() < 0.5, "seed {seed}: Izz {}", e[9]);
        }
        assert!(outside >= 3, "only {outside} LS estimates were outside");
    }

    /// The face step from the previous window's solution reaches the barrier path's own
    /// answer: on plate data whose LS estimate is outside, the certified face point and the
    /// path followed from the start agree in cost to the gap and in inertia to 1e-6 kg m^2.
    #[test]
    fn the_face_step_agrees_with_the_barrier_path() {
        let truth = body([10.0, 0.0, 0.0, 20.0, 0.0, 30.0]);
        let mut compared = 0;
        for seed in 0..20 {
            let mut est = ConsistentLs::new(LsConfig::default());
            let ls = feed(&mut est, &truth, 0.05, seed);
            let Some(warm) = est.warm else { continue };
            let n = Mat10::from_iterator(est.ls.normal_matrix().iter().copied());
            let r = n * ls;
            let face = face::step(&n, &r, &ls, &warm, HELD).expect("a certified face point");
            let start = with_held(&interior_start(&ls), &ls, HELD);
            let t = barrier::NU / excess(&n, &r, &ls, &start);
            let path = follow_path(&n, &r, &ls, start, t, HELD).unwrap_or_else(|last| last);
            let gap = REL_GAP * excess(&n, &r, &ls, &path);
            assert!(
                cost_change(&n, &r, &path, &face) <= gap + 1e-15,
                "seed {seed}"
            );
            assert!(
                cost_change(&n, &r, &face, &path) <= gap + 1e-15,
                "seed {seed}"
            );
            assert!((face - path).amax() < 1e-6, "seed {seed}: {face} vs {path}");
            assert!(is_physical(face.as_slice()) && barrier::value(&face).is_some());
            compared += 1;
        }
        assert!(compared >= 3, "only {compared} seeds ended outside");
    }

    /// Data whose LS mass is negative: nothing can be held, and the projection of all ten
    /// parameters gives a body with a positive mass.
    #[test]
    fn a_negative_ls_mass_is_projected_in_full() {
        let mut truth = body([0.7, 14.6, -1.6, -30.5, -14.2, -28.6]);
        truth[0] = -0.02;
        let mut est = ConsistentLs::new(LsConfig::default());
        let ls = feed(&mut est, &truth, 0.05, 4);
        assert!(ls[0] < 0.0, "{ls}");
        let e = Vec10::from_iterator(est.estimate().iter().copied());
        assert!(is_physical(e.as_slice()), "{e}");
    }

    /// Rows that never excite the inertia (joints at rest): the LS cost is flat in it, the
    /// barrier problem unbounded, and the estimate is the eigenvalue-floored LS body,
    /// found without a path to follow (which took seconds per window here before).
    #[test]
    fn an_unexcited_inertia_gives_a_body_without_a_solve() {
        let mut est = ConsistentLs::new(LsConfig::default());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let g = Normal::new(0.0, 1.0).unwrap();
        for k in 0..50 {
            let a = DMatrix::from_fn(6, 10, |_, c| if c < 4 { g.sample(&mut rng) } else { 0.0 });
            let b = DVector::from_fn(6, |_, _| g.sample(&mut rng));
            est.update(k as f64, &a, &b);
            let e = Vec10::from_iterator(est.estimate().iter().copied());
            assert!(e.iter().all(|x| x.is_finite()), "update {k}: {e}");
        }
        let n = Mat10::from_iterator(est.ls.normal_matrix().iter().copied());
        assert!(!determined(&n, HELD) && !determined(&n, 0));
    }

    /// Data of a point mass (no inertia at all, outside the strict physical set): the
    /// estimate is still a body the verdict accepts, with inertia near zero.
    #[test]
    fn a_degenerate_optimum_is_still_a_body() {
        let truth = body([0.0; 6]);
        for seed in 0..5 {
            let mut est = ConsistentLs::new(LsConfig::default());
            feed(&mut est, &truth, 0.05, seed);
            let e = Vec10::from_iterator(est.estimate().iter().copied());
            assert!(is_physical(e.as_slice()), "seed {seed}: {e}");
            assert!(e.rows(4, 6).amax() < 0.1, "seed {seed}: {e}");
        }
    }

    /// Rows whose answer lies far outside the physical set and drifts (as the momentum
    /// method's does on 3-DOF with a wrong spacecraft model): the estimate is a body at
    /// every update and its inertia (what the solve decides; the mass and centroid are
    /// LS's) moves with the data at every update (the Levenberg-Marquardt solve it replaces
    /// returned its warm start unchanged there for 98 of the 100 seconds of `paper-3dof`).
    #[test]
    fn a_lane_far_outside_follows_its_data() {
        let target = |k: usize| {
            let drift = 0.01 * k as f64;
            body([0.7 + drift, 14.6, -1.6 - drift, -30.5, -14.2 + drift, -28.6])
        };
        let mut est = ConsistentLs::new(LsConfig::default());
        let mut seen: Vec<Vec10> = Vec::new();
        feed_towards(&mut est, target, 0.05, 3, |e| {
            seen.push(Vec10::from_iterator(e.estimate().iter().copied()));
        });
        for (k, e) in seen.iter().enumerate().skip(2) {
            assert!(is_physical(e.as_slice()), "update {k}: {e}");
            assert!(
                e.rows(4, 6) != seen[k - 1].rows(4, 6),
                "update {k}: the inertia did not move"
            );
        }
    }
}
