//! Physically consistent least squares (the `ls-physical` estimator, docs/design.md
//! section 14): the least-squares estimate of the one-step identification parameters
//! `theta = [1/m, a, I#]` constrained to the set of physical bodies, which is convex in
//! `theta`: `1/m > 0` and the second moment of the mass about the centroid
//! `Sigma = tr(I)/2 * 1 - I` positive semi-definite (equivalent to an inertia that is
//! positive semi-definite and meets the triangle inequality, Wensing, Kim and Slotine 2017).
//!
//! The constraint is built into the parameters, after Rucker and Wensing (2022):
//! `1/m = exp(phi_0)`, `a = phi_1..3` and `Sigma = L L^T` with `L` lower triangular
//! (`phi_4..9`), so every `phi` is a physical body. The diagonal of `L` is left signed
//! rather than logarithmic, so that a body on the boundary (a thin plate, `Sigma` singular)
//! is reached instead of approached for ever; a floor of `1e-9 tr(Sigma)` on `Sigma`'s
//! eigenvalues ([`ETA`]) keeps the inertia strictly positive definite, so a degenerate
//! optimum (a rod, a point) is never returned as one. The LS cost
//! `theta^T N theta - 2 r^T theta` over the accumulated normal equations is then minimised
//! over `phi` by Levenberg-Marquardt. The problem is convex in `theta` and the factorised
//! form has full rank, so its minimum is the global one; and when the unconstrained LS
//! estimate is already a physical body it *is* the answer, returned unchanged (exact on
//! noise-free data).

use super::{BatchLs, Estimator, LsConfig, Solver, Update};
use crate::model::{check_inertia, inertia_from_vector, inertia_to_vector};
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};

type Vec10 = SVector<f64, 10>;
type Mat10 = SMatrix<f64, 10, 10>;

/// Batch least squares whose estimate is the nearest physical body in the LS metric
/// (module docs). Ten parameters `[1/m (1/kg), a (m), I# (kg m^2)]`, object frame.
#[derive(Debug, Clone)]
pub struct ConsistentLs {
    ls: BatchLs,
    /// The last constrained solution, in the factorised parameters (warm start).
    phi: Option<Vec10>,
    theta: DVector<f64>,
}

impl ConsistentLs {
    /// An empty estimator with these LS settings.
    pub fn new(cfg: LsConfig) -> Self {
        Self {
            ls: BatchLs::new(10, cfg),
            phi: None,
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
            self.phi = None;
        } else {
            let n = Mat10::from_iterator(self.ls.normal_matrix().iter().copied());
            let r = n * unconstrained;
            let phi = solve(&n, &r, &unconstrained, self.phi);
            self.theta = DVector::from_column_slice(theta_of(&phi).as_slice());
            self.phi = Some(phi);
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

/// `theta = [1/m, a, I#]` of the factorised parameters `phi`.
fn theta_of(phi: &Vec10) -> Vec10 {
    let sigma = sigma_of(&lower(phi));
    let i = Matrix3::identity() * sigma.trace() - sigma;
    let iv = inertia_to_vector(&i);
    let mut th = Vec10::zeros();
    th[0] = phi[0].exp();
    th.fixed_rows_mut::<3>(1).copy_from(&phi.fixed_rows::<3>(1));
    th.fixed_rows_mut::<6>(4).copy_from(&iv);
    th
}

/// Relative floor of the second moment's eigenvalues: `Sigma = L L^T + ETA tr(L L^T) 1`.
/// It keeps the inertia strictly positive definite and the triangle inequality strict
/// (a rod or a point mass, two or three zero eigenvalues of `L L^T`, is not a body the
/// verdict accepts), while a plate lands on its face of the boundary to 1e-9.
const ETA: f64 = 1e-9;

/// `Sigma = L L^T + ETA tr(L L^T) 1`.
fn sigma_of(l: &Matrix3<f64>) -> Matrix3<f64> {
    let s = l * l.transpose();
    s + Matrix3::identity() * (ETA * s.trace())
}

/// The lower-triangular factor `L` held in `phi_4..9` (row by row).
fn lower(phi: &Vec10) -> Matrix3<f64> {
    Matrix3::new(
        phi[4], 0.0, 0.0, //
        phi[5], phi[6], 0.0, //
        phi[7], phi[8], phi[9],
    )
}

/// Position of each `phi_4..9` entry in `L`.
const L_ENTRIES: [(usize, usize); 6] = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1), (2, 2)];

/// `d theta / d phi` at `phi`.
fn jacobian(phi: &Vec10) -> Mat10 {
    let mut j = Mat10::zeros();
    j[(0, 0)] = phi[0].exp();
    for k in 1..4 {
        j[(k, k)] = 1.0;
    }
    let l = lower(phi);
    for (c, &(p, q)) in L_ENTRIES.iter().enumerate() {
        let mut e = Matrix3::zeros();
        e[(p, q)] = 1.0;
        let d_s = e * l.transpose() + l * e.transpose();
        let d_sigma = d_s + Matrix3::identity() * (ETA * d_s.trace());
        let d_i = Matrix3::identity() * d_sigma.trace() - d_sigma;
        j.fixed_view_mut::<6, 1>(4, 4 + c)
            .copy_from(&inertia_to_vector(&d_i));
    }
    j
}

/// A starting point from the unconstrained estimate: `1/m` by its magnitude, `Sigma`
/// with its negative eigenvalues raised to a small fraction of the largest.
fn start(theta: &Vec10) -> Vec10 {
    let mut phi = Vec10::zeros();
    phi[0] = theta[0].abs().max(1e-12).ln();
    phi.fixed_rows_mut::<3>(1)
        .copy_from(&theta.fixed_rows::<3>(1));
    let i = inertia_from_vector(&theta.fixed_rows::<6>(4).into_owned());
    // L L^T = Sigma - ETA tr(L L^T) 1, with tr(L L^T) = tr(Sigma) / (1 + 3 ETA).
    let sigma = second_moment(&i);
    let shift = ETA * sigma.trace() / (1.0 + 3.0 * ETA);
    let eig = (sigma - Matrix3::identity() * shift).symmetric_eigen();
    let floor = 1e-6 * eig.eigenvalues.amax().max(f64::MIN_POSITIVE);
    let d = eig.eigenvalues.map(|v| v.max(floor));
    let sigma = eig.eigenvectors * Matrix3::from_diagonal(&d) * eig.eigenvectors.transpose();
    let l = sigma
        .cholesky()
        .map(|c| c.l())
        .unwrap_or_else(|| Matrix3::from_diagonal(&d.map(f64::sqrt)));
    for (c, &(p, q)) in L_ENTRIES.iter().enumerate() {
        phi[4 + c] = l[(p, q)];
    }
    phi
}

/// The change of the LS cost from `a` to `b`, `(b - a)^T (N (a + b) - 2 r)`: exact to
/// rounding of the change itself, where the difference of two costs would lose it.
fn cost_change(n: &Mat10, r: &Vec10, a: &Vec10, b: &Vec10) -> f64 {
    (b - a).dot(&(n * (a + b) - 2.0 * r))
}

/// The LS cost `theta^T N theta - 2 r^T theta` (the constant `b^T b` left out).
fn cost(n: &Mat10, r: &Vec10, theta: &Vec10) -> f64 {
    theta.dot(&(n * theta)) - 2.0 * r.dot(theta)
}

/// Minimises the LS cost over `phi` by Levenberg-Marquardt (Marquardt's diagonal scaling,
/// so the parameters' very different units do not matter), from the better of the warm
/// start and [`start`] of the unconstrained estimate.
fn solve(n: &Mat10, r: &Vec10, unconstrained: &Vec10, warm: Option<Vec10>) -> Vec10 {
    let fresh = start(unconstrained);
    let mut phi = match warm {
        Some(w) if cost(n, r, &theta_of(&w)) < cost(n, r, &theta_of(&fresh)) => w,
        _ => fresh,
    };
    let mut mu = 1e-3;
    for _ in 0..200 {
        let theta = theta_of(&phi);
        let j = jacobian(&phi);
        let grad = j.transpose() * (n * theta - r);
        let h = j.transpose() * n * j;
        let mut moved = false;
        let mut converged = false;
        for _ in 0..30 {
            let mut damped = h;
            for k in 0..10 {
                damped[(k, k)] += mu * h[(k, k)].max(1e-300) + 1e-300;
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&-grad)) else {
                mu *= 10.0;
                continue;
            };
            let trial = phi + step;
            let change = cost_change(n, r, &theta, &theta_of(&trial));
            if change.is_finite() && change <= 0.0 {
                phi = trial;
                mu = (mu / 3.0).max(1e-12);
                moved = true;
                // Converged on the step, not on the cost: the cost's own rounding would
                // stop a flat direction at sqrt(eps) of the parameters.
                converged = step.amax() <= 1e-13 * (1.0 + phi.amax());
                break;
            }
            mu *= 4.0;
        }
        if !moved || converged {
            break;
        }
    }
    phi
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
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let g = Normal::new(0.0, 1.0).unwrap();
        let mut ls = BatchLs::new(10, LsConfig::default());
        let scales = [100.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1];
        for k in 0..200 {
            let a = DMatrix::from_fn(6, 10, |_, c| g.sample(&mut rng) * scales[c]);
            let th = DVector::from_column_slice(truth.as_slice());
            let b = &a * th + DVector::from_fn(6, |_, _| noise * g.sample(&mut rng));
            est.update(k as f64, &a, &b);
            ls.update(k as f64, &a, &b);
        }
        Vec10::from_iterator(ls.estimate().iter().copied())
    }

    #[test]
    fn the_factorisation_round_trips_and_its_jacobian_is_right() {
        let th = body([10.0, 0.5, -0.3, 12.0, 0.2, 15.0]);
        let phi = start(&th);
        assert!(
            (theta_of(&phi) - th).amax() < 1e-12,
            "{}",
            theta_of(&phi) - th
        );
        let j = jacobian(&phi);
        for c in 0..10 {
            let mut p = phi;
            let h = 1e-6 * phi[c].abs().max(1e-3);
            p[c] += h;
            let mut m = phi;
            m[c] -= h;
            let numeric = (theta_of(&p) - theta_of(&m)) / (2.0 * h);
            assert!(
                (numeric - j.column(c)).amax() < 1e-6 * (1.0 + numeric.amax()),
                "column {c}: {numeric} vs {}",
                j.column(c)
            );
        }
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
    /// seed, on the boundary (triangle gap ~0) when LS was outside, never worse in the LS
    /// cost than any physical body tried, and close to the truth.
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
            let n = Mat10::from_iterator(est.ls.normal_matrix().iter().copied());
            let r = n * ls;
            // Not worse than the truth (a physical body) in the LS cost.
            assert!(cost(&n, &r, &e) <= cost(&n, &r, &truth) + 1e-9 * cost(&n, &r, &ls).abs());
            assert!((e[9] - 30.0).abs() < 0.5, "seed {seed}: Izz {}", e[9]);
        }
        assert!(outside >= 3, "only {outside} LS estimates were outside");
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
}
