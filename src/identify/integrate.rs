//! Integration of sampled signals over a window: trapezoid, or Simpson's rule generalised
//! to unequal spacing (each pair of intervals integrates the parabola through its three
//! samples; an odd last interval integrates the parabola through the last three samples
//! over that interval only, so the rule stays third-order everywhere).

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul};

/// The integration rule for force integrals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Rule {
    /// Trapezoid rule (the paper's implicit choice).
    Trapezoid,
    /// Simpson's rule for unequal spacing.
    Simpson,
}

/// Weights `w` such that `sum w_j f(x_j)` is the integral over `[a, b]` of the quadratic
/// through `(x_0, f_0), (x_1, f_1), (x_2, f_2)`.
fn quadratic_weights(x: [f64; 3], a: f64, b: f64) -> [f64; 3] {
    // Integral of the Lagrange basis polynomial l_j over [a, b], with l_j(x) =
    // (x - x_p)(x - x_q) / ((x_j - x_p)(x_j - x_q)).
    let prim = |p: f64, q: f64, t: f64| t * t * t / 3.0 - (p + q) * t * t / 2.0 + p * q * t;
    let mut w = [0.0; 3];
    for j in 0..3 {
        let (p, q) = (x[(j + 1) % 3], x[(j + 2) % 3]);
        w[j] = (prim(p, q, b) - prim(p, q, a)) / ((x[j] - p) * (x[j] - q));
    }
    w
}

/// Integrates samples `(t_j, f_j)` (strictly increasing times) from the first to the last
/// time with `rule`. Fewer than two samples integrate to zero; two fall back to the
/// trapezoid.
pub fn integrate<T>(t: &[f64], f: &[T], rule: Rule) -> T
where
    T: Copy + Add<Output = T> + Mul<f64, Output = T> + Default,
{
    let n = t.len().min(f.len());
    let mut sum = T::default();
    if n < 2 {
        return sum;
    }
    if rule == Rule::Trapezoid || n == 2 {
        for j in 1..n {
            sum = sum + (f[j - 1] + f[j]) * (0.5 * (t[j] - t[j - 1]));
        }
        return sum;
    }
    let mut j = 0;
    while j + 2 < n {
        let w = quadratic_weights([t[j], t[j + 1], t[j + 2]], t[j], t[j + 2]);
        sum = sum + f[j] * w[0] + f[j + 1] * w[1] + f[j + 2] * w[2];
        j += 2;
    }
    if j + 1 < n {
        let w = quadratic_weights([t[j - 1], t[j], t[j + 1]], t[j], t[j + 1]);
        sum = sum + f[j - 1] * w[0] + f[j] * w[1] + f[j + 1] * w[2];
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpson_is_exact_for_cubics_on_uneven_grids_with_even_interval_count() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5];
        let f: Vec<f64> = t.iter().map(|x| 1.0 + 2.0 * x - 3.0 * x * x).collect();
        let exact = 0.5 + 0.25 - 0.125;
        assert!((integrate(&t, &f, Rule::Simpson) - exact).abs() < 1e-15);
    }

    #[test]
    fn odd_interval_count_stays_exact_for_quadratics() {
        let t = [0.0, 0.1, 0.2, 0.35];
        let f: Vec<f64> = t.iter().map(|x| x * x).collect();
        assert!((integrate(&t, &f, Rule::Simpson) - 0.35f64.powi(3) / 3.0).abs() < 1e-15);
        // The trapezoid is not exact for x^2: its error is h^2/12 * (b - a) * f''.
        let e = integrate(&t, &f, Rule::Trapezoid) - 0.35f64.powi(3) / 3.0;
        assert!(e > 1e-4, "{e}");
    }

    #[test]
    fn simpson_error_shrinks_as_h_to_the_fourth() {
        let err = |n: usize| {
            let t: Vec<f64> = (0..=n).map(|k| k as f64 / n as f64).collect();
            let f: Vec<f64> = t.iter().map(|x| x.sin()).collect();
            (integrate(&t, &f, Rule::Simpson) - (1.0 - 1f64.cos())).abs()
        };
        let ratio = err(10) / err(20);
        assert!((14.0..18.0).contains(&ratio), "{ratio}");
    }
}
