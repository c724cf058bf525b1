//! Shared plumbing: block validation, counters, small matrix helpers.

use super::{Rejection, SwitchEvent, Update};
use nalgebra::{DMatrix, DVector};

/// Whether every value of `v` is finite: a branch-free reduction (`&`, no early exit), which
/// vectorises; the hot paths check every block, normal matrix and solution with it
/// (docs/design.md section 4).
pub(crate) fn all_finite(v: &[f64]) -> bool {
    v.iter().fold(true, |ok, x| ok & (x.abs() < f64::INFINITY))
}

/// Accepted / rejected block counters, and the [`Update`] values built from them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Counters {
    pub accepted: u64,
    pub rejected: u64,
}

impl Counters {
    /// Validates a block; on failure counts it and returns the rejection [`Update`].
    pub fn check(
        &mut self,
        dim: usize,
        t: f64,
        a: &DMatrix<f64>,
        b: &DVector<f64>,
    ) -> Result<(), Update> {
        let why = if a.nrows() == 0 || a.ncols() != dim || b.len() != a.nrows() {
            Some(Rejection::Shape)
        } else if !t.is_finite() || !all_finite(a.as_slice()) || !all_finite(b.as_slice()) {
            Some(Rejection::NonFinite)
        } else {
            None
        };
        match why {
            None => Ok(()),
            Some(r) => {
                self.rejected += 1;
                Err(Update {
                    residual: DVector::zeros(0),
                    rejected: Some(r),
                    accepted_total: self.accepted,
                    rejected_total: self.rejected,
                    switch: None,
                })
            }
        }
    }

    /// Counts an accepted block and builds its [`Update`].
    pub fn accept(&mut self, residual: DVector<f64>, switch: Option<SwitchEvent>) -> Update {
        self.accepted += 1;
        Update {
            residual,
            rejected: None,
            accepted_total: self.accepted,
            rejected_total: self.rejected,
            switch,
        }
    }

    /// `(accepted, rejected)`.
    pub fn pair(&self) -> (u64, u64) {
        (self.accepted, self.rejected)
    }
}

/// Replaces `m` by `(m + m^T) / 2`.
pub(crate) fn symmetrize(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for i in 0..n {
        for j in (i + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// An initial estimate of length `dim` from an optional vector (wrong length or
/// non-finite entries fall back to zeros).
pub(crate) fn initial_theta(dim: usize, theta0: &Option<Vec<f64>>) -> DVector<f64> {
    match theta0 {
        Some(v) if v.len() == dim && all_finite(v) => DVector::from_column_slice(v),
        _ => DVector::zeros(dim),
    }
}

/// Stacks observation blocks of different units into one, multiplying block `i`'s rows
/// (of `a` and `b`) by `scale_i`, so that least squares weighs them by `scale_i^2`.
/// Returns `None` when the blocks disagree on the column count, a row count does not
/// match its `b`, or a scale is not finite.
pub fn stack_scaled(
    blocks: &[(&DMatrix<f64>, &DVector<f64>, f64)],
) -> Option<(DMatrix<f64>, DVector<f64>)> {
    let cols = blocks.first()?.0.ncols();
    let mut rows = 0;
    for (a, b, s) in blocks {
        if a.ncols() != cols || a.nrows() != b.len() || !s.is_finite() {
            return None;
        }
        rows += a.nrows();
    }
    let mut am = DMatrix::zeros(rows, cols);
    let mut bm = DVector::zeros(rows);
    let mut r0 = 0;
    for (a, b, s) in blocks {
        let r = a.nrows();
        am.rows_mut(r0, r).copy_from(&(*a * *s));
        bm.rows_mut(r0, r).copy_from(&(*b * *s));
        r0 += r;
    }
    Some((am, bm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stacking_scales_rows_and_rejects_mismatch() {
        let a1 = DMatrix::from_row_slice(1, 2, &[1.0, 2.0]);
        let b1 = DVector::from_vec(vec![3.0]);
        let a2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
        let b2 = DVector::from_vec(vec![5.0, 6.0]);
        let (a, b) = stack_scaled(&[(&a1, &b1, 2.0), (&a2, &b2, 0.5)]).unwrap();
        assert_eq!(
            a,
            DMatrix::from_row_slice(3, 2, &[2.0, 4.0, 0.5, 0.0, 0.0, 0.5])
        );
        assert_eq!(b, DVector::from_vec(vec![6.0, 2.5, 3.0]));
        let a3 = DMatrix::zeros(1, 3);
        assert!(stack_scaled(&[(&a1, &b1, 1.0), (&a3, &b1, 1.0)]).is_none());
        assert!(stack_scaled(&[]).is_none());
    }

    #[test]
    fn bad_blocks_are_rejected_and_counted() {
        let mut c = Counters::default();
        let a = DMatrix::from_element(2, 3, 1.0);
        let b = DVector::from_element(2, 1.0);
        assert!(c.check(3, 0.0, &a, &b).is_ok());
        let e = c.check(2, 0.0, &a, &b).unwrap_err();
        assert_eq!(e.rejected, Some(Rejection::Shape));
        let mut an = a.clone();
        an[(1, 1)] = f64::NAN;
        let e = c.check(3, 0.0, &an, &b).unwrap_err();
        assert_eq!(e.rejected, Some(Rejection::NonFinite));
        assert_eq!(e.rejected_total, 2);
        assert!(c.check(3, f64::INFINITY, &a, &b).is_err());
    }
}
