//! How well the data excite the parameters: the information matrix `sum A^T A` and its
//! condition number. See docs/design.md section 13.

use super::util::symmetrize;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Settings of [`InformationTracker`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InformationConfig {
    /// Forgetting factor in (0, 1]: below 1 the tracker describes the recent stretch of
    /// data (memory about `1 / (1 - lambda)` blocks). Default 1 (all data).
    pub lambda: f64,
    /// Jacobi-scale the information matrix (`D F D`, `D = diag(1/sqrt(F_jj))`) before
    /// taking the condition number, so that parameters of different units do not look
    /// ill-conditioned. Default true.
    pub jacobi_scaled: bool,
    /// Condition-number threshold above which the data count as ill-conditioned.
    /// Default 1e8 (eigenvalue ratio, i.e. 1e4 in singular values of the stacked `A`).
    pub threshold: f64,
}

impl Default for InformationConfig {
    fn default() -> Self {
        Self {
            lambda: 1.0,
            jacobi_scaled: true,
            threshold: 1e8,
        }
    }
}

/// A snapshot of the tracker's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Conditioning {
    /// Largest eigenvalue of the (scaled) information matrix.
    pub max_eigenvalue: f64,
    /// Smallest eigenvalue (0 when below rounding level, `1e-15 * dim * max`).
    pub min_eigenvalue: f64,
    /// `max_eigenvalue / min_eigenvalue`, the square of the 2-norm condition number of the
    /// stacked (scaled) regressor; `f64::INFINITY` when singular or before any data.
    pub condition: f64,
    /// `condition > threshold`.
    pub ill_conditioned: bool,
}

/// Accumulates `F = sum A^T A` (optionally with forgetting) and reports its condition
/// number, the eigenvalue ratio of `F` (see [`Conditioning::condition`]).
#[derive(Debug, Clone)]
pub struct InformationTracker {
    cfg: InformationConfig,
    f: DMatrix<f64>,
    blocks: u64,
}

impl InformationTracker {
    /// An empty tracker for `dim` parameters.
    pub fn new(dim: usize, cfg: InformationConfig) -> Self {
        Self {
            cfg,
            f: DMatrix::zeros(dim, dim),
            blocks: 0,
        }
    }

    /// Adds one regressor block (`r x dim`); returns false (and ignores it) when its
    /// shape is wrong or it is not finite.
    pub fn push(&mut self, a: &DMatrix<f64>) -> bool {
        if a.ncols() != self.f.ncols() || !a.iter().all(|x| x.is_finite()) {
            return false;
        }
        let lambda = if self.cfg.lambda > 0.0 && self.cfg.lambda <= 1.0 {
            self.cfg.lambda
        } else {
            1.0
        };
        let f = &self.f * lambda + a.transpose() * a;
        if !f.iter().all(|x| x.is_finite()) {
            return false;
        }
        self.f = f;
        self.blocks += 1;
        true
    }

    /// The accumulated information matrix.
    pub fn information(&self) -> &DMatrix<f64> {
        &self.f
    }

    /// Blocks accepted so far.
    pub fn blocks(&self) -> u64 {
        self.blocks
    }

    /// The current conditioning (an eigen-decomposition of a `dim x dim` matrix).
    pub fn conditioning(&self) -> Conditioning {
        let p = self.f.nrows();
        let mut m = if self.cfg.jacobi_scaled {
            let d: Vec<f64> = (0..p)
                .map(|j| {
                    let v = self.f[(j, j)];
                    if v > f64::MIN_POSITIVE {
                        1.0 / v.sqrt()
                    } else {
                        0.0
                    }
                })
                .collect();
            DMatrix::from_fn(p, p, |i, j| d[i] * self.f[(i, j)] * d[j])
        } else {
            self.f.clone()
        };
        symmetrize(&mut m);
        let (hi, lo) = if p == 0 {
            (0.0, 0.0)
        } else {
            let e = m.symmetric_eigenvalues();
            (e.max().max(0.0), e.min().max(0.0))
        };
        // Eigenvalues below rounding level of the largest count as zero.
        let lo = if lo > 1e-15 * hi * p as f64 { lo } else { 0.0 };
        let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
        Conditioning {
            max_eigenvalue: hi,
            min_eigenvalue: lo,
            condition,
            ill_conditioned: condition.is_nan()
                || self.cfg.threshold.is_nan()
                || condition > self.cfg.threshold,
        }
    }

    /// `conditioning().ill_conditioned`.
    pub fn is_ill_conditioned(&self) -> bool {
        self.conditioning().ill_conditioned
    }
}

#[cfg(test)]
mod tests {
    use super::super::testutil::*;
    use super::*;

    #[test]
    fn well_posed_mixed_units_are_not_flagged_unless_unscaled() {
        let data = blocks(
            &mut rng(12),
            100,
            3,
            &theta4(),
            Some(&[1e-3, 1.0, 1e3, 1.0]),
            0.0,
        );
        let mut scaled = InformationTracker::new(4, InformationConfig::default());
        let raw_cfg = InformationConfig {
            jacobi_scaled: false,
            ..InformationConfig::default()
        };
        let mut raw = InformationTracker::new(4, raw_cfg);
        assert!(scaled.conditioning().condition.is_infinite());
        for (a, _) in &data {
            assert!(scaled.push(a) && raw.push(a));
        }
        let c = scaled.conditioning();
        assert!(c.condition < 10.0 && !c.ill_conditioned, "{c:?}");
        assert!(raw.conditioning().condition > 1e11 && raw.is_ill_conditioned());
        assert!(!scaled.push(&DMatrix::zeros(1, 3)));
        assert_eq!(scaled.blocks(), 100);
    }

    #[test]
    fn forgetting_tracks_a_badly_excited_stretch() {
        let cfg = InformationConfig {
            lambda: 0.9,
            ..InformationConfig::default()
        };
        let mut t = InformationTracker::new(4, cfg);
        for (a, _) in blocks(&mut rng(13), 100, 3, &theta4(), None, 0.0) {
            t.push(&a);
        }
        assert!(!t.is_ill_conditioned());
        // Now columns 1 and 2 become identical: the recent stretch is singular.
        for (mut a, _) in blocks(&mut rng(14), 400, 3, &theta4(), None, 0.0) {
            let c1 = a.column(1).into_owned();
            a.set_column(2, &c1);
            t.push(&a);
        }
        let c = t.conditioning();
        assert!(c.ill_conditioned && c.condition > 1e8, "{c:?}");
    }
}
