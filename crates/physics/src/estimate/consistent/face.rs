//! The face step of the `ls-physical` solve (docs/design.md section 14): the minimum of
//! the LS cost on the face of the physical set where the previous window's solution
//! lies, found by Newton's method on that face's optimality conditions and accepted only
//! with a certificate that it is as close to the least cost as the barrier path's end.
//!
//! With `theta = [1/m, a, I#]` (object frame; 1/kg, m, kg m^2) and `Sigma(I#) = tr(I)/2 *
//! 1 - I` (kg m^2, linear in `I#`: `Sigma = sum_k I#_k S_k`), a minimum of the LS cost
//! `f` with `Sigma` of rank 2, null direction `u`, satisfies (the SDP's KKT conditions,
//! the multiplier matrix `Z = lambda u u^T`)
//!
//! ```text
//! 2 (N theta - r)_k = lambda u^T S_k u      (free inertia rows; 0 on free 1/m, a rows)
//! Sigma(theta) u    = 0,   u^T u = 1
//! ```
//!
//! ten equations in `theta`'s free parameters, `lambda` and `u`, solved by Newton's
//! method from the previous solution. A point that satisfies them with `lambda > 0` and
//! `Sigma >= 0` is the minimum (convexity); the step returns it moved inside by the
//! central path's own margin at the barrier's final weight `t_end = NU / (REL_GAP E)`
//! (`E` the excess over LS): `Sigma + s u u^T`, `s = 1 / (t_end lambda)`. It is accepted
//! when the bound on its suboptimality (below) is at most `REL_GAP E`, the barrier path's
//! own stopping rule.

use super::barrier::{NU, sigma, sigma_basis, value};
use super::{Mat10, REL_GAP, Vec10, excess};
use nalgebra::{Cholesky, Const, Matrix3, SMatrix, SVector, Vector3};

type Vec14 = SVector<f64, 14>;
type Mat14 = SMatrix<f64, 14, 14>;

/// Newton iterations allowed on the face's conditions (each certified; two or three
/// suffice from the previous window's solution).
const MAX_NEWTON: usize = 6;

/// An iterate: the parameters, the multiplier `lambda` (LS cost per kg m^2) and the
/// null direction `u` of `Sigma` (unit, object frame).
#[derive(Debug, Clone, Copy)]
struct Iterate {
    theta: Vec10,
    lambda: f64,
    u: Vector3<f64>,
}

/// The minimum of the LS cost of `N, r` over physical bodies with the first `held`
/// parameters fixed, on the rank-2 face nearest `warm` (module docs), or `None` when
/// Newton's method does not reach a certified point (the caller follows the barrier path).
pub(super) fn step(
    n: &Mat10,
    r: &Vec10,
    unconstrained: &Vec10,
    warm: &Vec10,
    held: usize,
) -> Option<Vec10> {
    let metric = Metric::new(n, held)?;
    let mut it = entry(n, r, warm, held);
    for _ in 0..MAX_NEWTON {
        it = newton(n, r, &it, held)?;
        let candidate = certified(n, r, unconstrained, &it, held, &metric);
        if candidate.is_some() {
            return candidate;
        }
    }
    None
}

/// `c_k(u) = u^T S_k u` on the inertia rows of a ten-vector (zero elsewhere): the
/// gradient in `theta` of `u^T Sigma(theta) u`.
fn face_normal(u: &Vector3<f64>) -> Vec10 {
    let mut c = Vec10::zeros();
    for (k, s) in sigma_basis().iter().enumerate() {
        c[4 + k] = u.dot(&(s * u));
    }
    c
}

/// The LS metric on the free parameters: `N` with the rows and columns of the held ones
/// replaced by the identity, factored, and the square roots of its inverse's diagonal.
struct Metric {
    factor: Cholesky<f64, Const<10>>,
    root_diagonal: Vec10,
}

impl Metric {
    fn new(n: &Mat10, held: usize) -> Option<Self> {
        let factor = held_identity(n, held).cholesky()?;
        let root_diagonal = factor.inverse().diagonal().map(|x| x.max(0.0).sqrt());
        Some(Self {
            factor,
            root_diagonal,
        })
    }

    /// `g^T N^-1 g` (zero held rows in `g`).
    fn dual(&self, g: &Vec10) -> f64 {
        g.dot(&self.factor.solve(g)).max(0.0)
    }

    /// The largest `g^T N^-1 g` over `|g_k| <= d_k`: `(sum_k d_k sqrt((N^-1)_kk))^2` (with
    /// `N^-1 = L L^T`, `|L^T g| <= sum_k |g_k| |L^T e_k|`).
    fn dual_bound(&self, d: &Vec10) -> f64 {
        d.dot(&self.root_diagonal).powi(2)
    }
}

/// `N` with the rows and columns of the first `held` parameters replaced by the identity.
fn held_identity(n: &Mat10, held: usize) -> Mat10 {
    let mut m = *n;
    for k in 0..held {
        m.row_mut(k).fill(0.0);
        m.column_mut(k).fill(0.0);
        m[(k, k)] = 1.0;
    }
    m
}

/// The first iterate from the previous solution `warm`: `u` the eigenvector of its
/// `Sigma`'s least eigenvalue, `lambda` the least-squares multiplier of the gradient
/// `2 (N theta - r)` on `c(u)`.
fn entry(n: &Mat10, r: &Vec10, warm: &Vec10, held: usize) -> Iterate {
    let eig = sigma(warm).symmetric_eigen();
    let u = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    let c = face_normal(&u);
    let g = (n * warm - r) * 2.0;
    let lambda = c.rows(held, 10 - held).dot(&g.rows(held, 10 - held)) / c.norm_squared();
    Iterate {
        theta: *warm,
        lambda,
        u,
    }
}

/// One Newton step on the face's conditions (module docs). Unknowns (columns): `theta`
/// 0..10 (the held ones fixed by identity rows), `lambda` 10, `u` 11..14; conditions
/// (rows): stationarity 0..10, `Sigma u` 10..13, `(u^T u - 1) / 2` 13. `None` if the
/// system is singular.
fn newton(n: &Mat10, r: &Vec10, it: &Iterate, held: usize) -> Option<Iterate> {
    let s = sigma(&it.theta);
    let c = face_normal(&it.u);
    let stationarity = (n * it.theta - r) * 2.0 - c * it.lambda;
    let mut f = Vec14::zeros();
    let mut j = Mat14::zeros();
    for row in 0..held {
        j[(row, row)] = 1.0;
    }
    for row in held..10 {
        f[row] = stationarity[row];
        for col in held..10 {
            j[(row, col)] = 2.0 * n[(row, col)];
        }
        j[(row, 10)] = -c[row];
    }
    // d/du of -lambda u^T S_k u is -2 lambda (S_k u)^T; d/d I#_k of Sigma u is S_k u.
    for (k, sk) in sigma_basis().iter().enumerate() {
        let sku = sk * it.u;
        for q in 0..3 {
            j[(4 + k, 11 + q)] = -2.0 * it.lambda * sku[q];
            j[(10 + q, 4 + k)] = sku[q];
        }
    }
    let su = s * it.u;
    for q in 0..3 {
        f[10 + q] = su[q];
        j[(13, 11 + q)] = it.u[q];
        for p in 0..3 {
            j[(10 + q, 11 + p)] = s[(q, p)];
        }
    }
    f[13] = 0.5 * (it.u.norm_squared() - 1.0);
    let d = j.lu().solve(&-f)?;
    d.iter().all(|x| x.is_finite()).then(|| Iterate {
        theta: it.theta + d.fixed_rows::<10>(0),
        lambda: it.lambda + d[10],
        u: it.u + d.fixed_rows::<3>(11),
    })
}

/// `it` moved inside by the central path's margin and certified (module docs), or `None`.
/// With `theta'` the moved point, `E'` its excess, `rho` the residual
/// `2 (N theta' - r) - lambda c(u)` on the free rows and `dual(rho) = rho^T N^-1 rho`:
/// for the minimum `theta*`, by convexity and `u^T Sigma(theta*) u >= 0`,
///
/// ```text
/// f(theta') - f(theta*) <= <grad f(theta'), theta' - theta*>
///                        <= lambda u^T Sigma(theta') u + sqrt(dual(rho)) |theta' - theta*|_N
/// ```
///
/// and `|theta' - theta*|_N <= 2 sqrt(E')` (both lie in the sublevel set of `f` at `E'`
/// over LS, `f(x) - f(theta_LS) = |x - theta_LS|_N^2`). The bound must be at most
/// `REL_GAP E'` plus what the arithmetic resolves ([`resolution`]).
fn certified(
    n: &Mat10,
    r: &Vec10,
    unconstrained: &Vec10,
    it: &Iterate,
    held: usize,
    metric: &Metric,
) -> Option<Vec10> {
    let u = it.u.try_normalize(0.0)?;
    if !(it.lambda > 0.0 && it.lambda.is_finite()) {
        return None;
    }
    let floor = sigma_rounding(&it.theta);
    let margin = (REL_GAP * excess(n, r, unconstrained, &it.theta) / (NU * it.lambda)).max(floor);
    let theta = inside(&it.theta, &u, margin);
    value(&theta)?;
    let e = excess(n, r, unconstrained, &theta);
    let mut rho = (n * theta - r) * 2.0 - face_normal(&u) * it.lambda;
    rho.rows_mut(0, held).fill(0.0);
    let on_face = it.lambda * u.dot(&(sigma(&theta) * u));
    let bound = on_face.max(0.0) + 2.0 * (e * metric.dual(&rho)).sqrt();
    let unresolved =
        it.lambda * floor + 2.0 * (e * metric.dual_bound(&resolution(n, r, &theta, held))).sqrt();
    (bound <= REL_GAP * e + unresolved).then_some(theta)
}

/// A bound on the rounding of the gradient `2 (N theta - r)` on the free rows (zero on
/// the held ones): `2 gamma (|N| |theta| + |r|)`, `gamma = 11 eps` for the ten products
/// and the subtraction. A residual this small is all Newton's method can reach.
fn resolution(n: &Mat10, r: &Vec10, theta: &Vec10, held: usize) -> Vec10 {
    let mut d = (n.abs() * theta.abs() + r.abs()) * (22.0 * f64::EPSILON);
    d.rows_mut(0, held).fill(0.0);
    d
}

/// The least margin (kg m^2) that keeps `Sigma + margin u u^T` positive definite through
/// the rounding of `Sigma` from `I#` and of its Cholesky factor: 16 eps of the largest
/// inertia entry.
fn sigma_rounding(theta: &Vec10) -> f64 {
    16.0 * f64::EPSILON * theta.fixed_rows::<6>(4).amax()
}

/// `theta` with `Sigma` raised by `margin u u^T`: the inertia raised by
/// `margin (1 - u u^T)` (`tr(u u^T) = 1`).
fn inside(theta: &Vec10, u: &Vector3<f64>, margin: f64) -> Vec10 {
    let raise = (Matrix3::identity() - u * u.transpose()) * margin;
    let mut out = *theta;
    for (k, (p, q)) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
        .iter()
        .enumerate()
    {
        out[4 + k] += raise[(*p, *q)];
    }
    out
}
