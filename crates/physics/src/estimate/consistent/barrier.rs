//! The log barrier of the physical set and its centring by damped Newton steps, for the
//! interior-point solve of the `ls-physical` estimator (docs/design.md section 14).
//!
//! With `theta = [1/m, a, I#]` and `Sigma(theta) = tr(I)/2 * 1 - I` (linear in `I#`), the
//! physical set is `{1/m > 0, Sigma > 0}` and its barrier is
//! `phi(theta) = -ln(1/m) - ln det Sigma(theta)`, self-concordant with parameter
//! [`NU`] = 4 (Boyd and Vandenberghe 2004, sections 9.6 and 11.2). With
//! `S_k = d Sigma / d I#_k`: `d phi / d I#_k = -tr(Sigma^-1 S_k)` and
//! `d2 phi / d I#_j d I#_k = tr(Sigma^-1 S_j Sigma^-1 S_k)`.

use super::{Mat10, Vec10, cost_change, second_moment};
use crate::model::inertia_from_vector;
use nalgebra::Matrix3;

/// The barrier's self-concordance parameter: 1 for `1/m > 0`, 3 for the 3 x 3 `Sigma`.
/// A point centred for weight `t` is within `NU / t` of the least cost.
pub(super) const NU: f64 = 4.0;

/// Newton steps allowed for one centring.
const MAX_NEWTON: usize = 80;

/// Newton decrement squared below which a point counts as centred. Its suboptimality in
/// `t f + phi` is below half of it, so in the LS cost below `CENTRED / t`, a 1e-9 part of
/// the gap bound `NU / t`. (A tolerance fixed in absolute terms, 1e-12, was under the
/// rounding noise of the gradient `2 t (N theta - r)` at the large weights of a badly
/// biased fit, and left the solve stepping to its Newton limit.)
const CENTRED: f64 = 1e-8;

/// Newton decrement squared below which a point where no step decreases `t f + phi` in
/// floating point still counts as centred (its LS suboptimality is below `1e-4 / t`).
const STALLED: f64 = 1e-4;

/// `Sigma(theta)` of the inertia `theta_4..9` (kg m^2).
pub(super) fn sigma(theta: &Vec10) -> Matrix3<f64> {
    second_moment(&inertia_from_vector(&theta.fixed_rows::<6>(4).into_owned()))
}

/// `S_k = d Sigma / d I#_k` for `I# = [Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`.
pub(super) fn sigma_basis() -> [Matrix3<f64>; 6] {
    let e = |p: usize, q: usize| {
        let mut m = Matrix3::zeros();
        m[(p, q)] = 1.0;
        m[(q, p)] = 1.0;
        m
    };
    [e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)]
        .map(|ek| Matrix3::identity() * (0.5 * ek.trace()) - ek)
}

/// `phi(theta)`, or `None` outside the physical set (`1/m <= 0` or `Sigma` not positive
/// definite).
pub(super) fn value(theta: &Vec10) -> Option<f64> {
    if !(theta[0] > 0.0 && theta[0].is_finite()) {
        return None;
    }
    let l = sigma(theta).cholesky()?.l();
    let log_det = 2.0 * (0..3).map(|k| l[(k, k)].ln()).sum::<f64>();
    log_det.is_finite().then(|| -theta[0].ln() - log_det)
}

/// The gradient and Hessian of `phi` at an interior `theta`, or `None` outside.
fn derivatives(theta: &Vec10) -> Option<(Vec10, Mat10)> {
    if !(theta[0] > 0.0 && theta[0].is_finite()) {
        return None;
    }
    let inverse = sigma(theta).cholesky()?.inverse();
    let p = sigma_basis().map(|s| inverse * s);
    let mut g = Vec10::zeros();
    let mut h = Mat10::zeros();
    g[0] = -1.0 / theta[0];
    h[(0, 0)] = 1.0 / (theta[0] * theta[0]);
    for j in 0..6 {
        g[4 + j] = -p[j].trace();
        for k in j..6 {
            // tr(P_j P_k) without forming the product
            let v = p[j].component_mul(&p[k].transpose()).sum();
            h[(4 + j, 4 + k)] = v;
            h[(4 + k, 4 + j)] = v;
        }
    }
    Some((g, h))
}

/// The Newton step `-H^-1 g`; the minimum-norm one where `H` is singular (a parameter the
/// data do not reach and the barrier does not hold, such as an unexcited centroid axis).
fn newton_step(h: &Mat10, g: &Vec10) -> Vec10 {
    if let Some(c) = h.cholesky() {
        return c.solve(&-g);
    }
    let svd = h.svd(true, true);
    let tol = 1e-14 * svd.singular_values.max();
    svd.solve(&-g, tol).unwrap_or_else(|_| Vec10::zeros())
}

/// The gradient and Hessian with the first `held` parameters held: their rows and
/// columns cleared and the Hessian's diagonal there set to 1, so that a Newton step leaves
/// them unchanged.
fn hold(mut g: Vec10, mut h: Mat10, held: usize) -> (Vec10, Mat10) {
    for k in 0..held {
        g[k] = 0.0;
        h.row_mut(k).fill(0.0);
        h.column_mut(k).fill(0.0);
        h[(k, k)] = 1.0;
    }
    (g, h)
}

/// Minimises `t f(theta) + phi(theta)` over the parameters after the first `held`, `f`
/// the LS cost of `N, r`, by damped Newton steps from the interior point `theta`
/// (backtracking on Armijo's rule, staying inside). Returns the point reached and whether
/// it is centred: the Newton decrement squared below [`CENTRED`], or no decrease left that
/// the arithmetic can see with the decrement below [`STALLED`].
pub(super) fn centre(n: &Mat10, r: &Vec10, t: f64, mut theta: Vec10, held: usize) -> (Vec10, bool) {
    for _ in 0..MAX_NEWTON {
        let (Some((gb, hb)), Some(phi)) = (derivatives(&theta), value(&theta)) else {
            return (theta, false);
        };
        let (g, h) = hold((n * theta - r) * (2.0 * t) + gb, n * (2.0 * t) + hb, held);
        let step = newton_step(&h, &g);
        let decrement = -g.dot(&step);
        if !decrement.is_finite() {
            return (theta, false);
        }
        if decrement <= CENTRED {
            return (theta, true);
        }
        match backtrack(n, r, t, &theta, phi, &step, decrement) {
            Some(next) => theta = next,
            None => return (theta, decrement <= STALLED),
        }
    }
    (theta, false)
}

/// The longest step `alpha * step` (alpha = 1, 1/2, ...) that stays inside and meets
/// Armijo's rule for `t f + phi` with slope `-decrement`; `None` when no step down to
/// `alpha = 1e-20` does.
fn backtrack(
    n: &Mat10,
    r: &Vec10,
    t: f64,
    theta: &Vec10,
    phi: f64,
    step: &Vec10,
    decrement: f64,
) -> Option<Vec10> {
    let mut alpha = 1.0;
    while alpha >= 1e-20 {
        let trial = theta + step * alpha;
        let accepted = value(&trial).is_some_and(|phi_trial| {
            let change = t * cost_change(n, r, theta, &trial) + (phi_trial - phi);
            change <= -0.25 * alpha * decrement
        });
        if accepted {
            return Some(trial);
        }
        alpha *= 0.5;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interior() -> Vec10 {
        Vec10::from_column_slice(&[0.02, 0.1, -0.2, 0.3, 10.0, 0.5, -0.3, 12.0, 0.2, 15.0])
    }

    /// The analytic gradient and Hessian of `phi` against central differences.
    #[test]
    fn the_barrier_derivatives_are_right() {
        let theta = interior();
        let (g, h) = derivatives(&theta).unwrap();
        for c in 0..10 {
            let step = 1e-6 * theta[c].abs().max(1e-3);
            let (mut p, mut m) = (theta, theta);
            p[c] += step;
            m[c] -= step;
            let dg = (value(&p).unwrap() - value(&m).unwrap()) / (2.0 * step);
            assert!(
                (dg - g[c]).abs() < 1e-6 * (1.0 + g[c].abs()),
                "{c}: {dg} vs {}",
                g[c]
            );
            let dh = (derivatives(&p).unwrap().0 - derivatives(&m).unwrap().0) / (2.0 * step);
            assert!(
                (dh - h.column(c)).amax() < 1e-5 * (1.0 + dh.amax()),
                "column {c}: {dh} vs {}",
                h.column(c)
            );
        }
    }

    /// Outside the set (a negative mass, a tensor past the triangle inequality) there is
    /// no barrier value.
    #[test]
    fn the_barrier_is_infinite_outside() {
        let mut negative_mass = interior();
        negative_mass[0] = -0.02;
        assert!(value(&negative_mass).is_none());
        let mut rod = interior();
        rod[9] = 25.0; // Izz > Ixx + Iyy
        assert!(value(&rod).is_none());
        assert!(value(&interior()).is_some());
    }
}
