//! Synthetic linear systems with known answers, for the estimator tests.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` random blocks of `r` rows with standard-normal regressors (column `j` scaled by
/// `col_scale[j]` if given) and `b = a theta + noise * N(0, 1)`.
pub fn blocks(
    rng: &mut ChaCha8Rng,
    n: usize,
    r: usize,
    theta: &DVector<f64>,
    col_scale: Option<&[f64]>,
    noise: f64,
) -> Vec<(DMatrix<f64>, DVector<f64>)> {
    let p = theta.len();
    let g = Normal::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|_| {
            let a = DMatrix::from_fn(r, p, |_, j| g.sample(rng) * col_scale.map_or(1.0, |s| s[j]));
            let b = &a * theta + DVector::from_fn(r, |_, _| noise * g.sample(rng));
            (a, b)
        })
        .collect()
}

/// `||x - y|| / ||y||`.
pub fn rel_err(x: &DVector<f64>, y: &DVector<f64>) -> f64 {
    (x - y).norm() / y.norm()
}

/// The parameter vector used by most tests.
pub fn theta4() -> DVector<f64> {
    DVector::from_vec(vec![0.5, -1.25, 2.0, 0.75])
}
