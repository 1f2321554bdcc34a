//! Dense linear algebra that answers `None` where nalgebra would panic.
//!
//! nalgebra's SVD asserts that its matrix is not empty, and panics ("Singular value was NaN")
//! while sorting when a singular value is NaN, which any non-finite entry, or a finite one whose
//! square overflows, produces. The solver and the shapers build their matrices from user models
//! and peers' problems, so every SVD in slew goes through [`svd`] or [`lstsq`]: a matrix they
//! cannot decompose is a failed step the caller already handles, never a dead node.

use nalgebra::{DMatrix, DVector, SVD};

/// Convergence tolerance of nalgebra's own `SVD::new` (5 machine epsilons).
const EPS: f64 = 5.0 * f64::EPSILON;

/// The SVD of `m` with singular values in descending order, or `None` when `m` is empty, has a
/// non-finite entry, does not converge within 100·(rows + cols) implicit-shift iterations, or
/// yields a non-finite singular value.
pub fn svd(
    m: DMatrix<f64>,
    compute_u: bool,
    compute_v: bool,
) -> Option<SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> {
    if m.is_empty() || !m.iter().all(|x| x.is_finite()) {
        return None;
    }
    let max_iter = 100 * (m.nrows() + m.ncols());
    let mut s = SVD::try_new_unordered(m, compute_u, compute_v, EPS, max_iter)?;
    if !s.singular_values.iter().all(|x| x.is_finite()) {
        return None;
    }
    s.sort_by_singular_values();
    Some(s)
}

/// The minimum-norm least-squares solution x of `m x ≈ rhs` (singular values at or below `eps`
/// are treated as zero), or `None` when [`svd`] refuses `m`, `rhs` is not finite or has the wrong
/// length, or the solution overflows.
pub fn lstsq(m: DMatrix<f64>, rhs: &DVector<f64>, eps: f64) -> Option<DVector<f64>> {
    if rhs.len() != m.nrows() || !rhs.iter().all(|x| x.is_finite()) {
        return None;
    }
    let x = svd(m, true, true)?.solve(rhs, eps).ok()?;
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_full_rank_system() {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        let x = lstsq(m, &DVector::from_column_slice(&[3.0, 5.0]), 1e-12).unwrap();
        assert!(
            (x[0] - 0.8).abs() < 1e-14 && (x[1] - 1.4).abs() < 1e-14,
            "{x}"
        );
    }

    #[test]
    fn minimum_norm_on_a_rank_deficient_system() {
        // x + y = 2 has the minimum-norm solution (1, 1).
        let m = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let x = lstsq(m, &DVector::from_column_slice(&[2.0]), 1e-12).unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-14 && (x[1] - 1.0).abs() < 1e-14,
            "{x}"
        );
    }

    #[test]
    fn singular_values_descend() {
        let m = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0, 3.0]);
        let s = svd(m, false, false).unwrap().singular_values;
        assert_eq!(s.as_slice(), &[5.0, 3.0, 1.0]);
    }

    #[test]
    fn refuses_what_nalgebra_panics_on() {
        let nan = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
        assert!(svd(nan.clone(), true, true).is_none());
        let inf = DMatrix::from_row_slice(2, 2, &[f64::INFINITY, 0.0, 0.0, 1.0]);
        assert!(svd(inf, true, true).is_none());
        // finite, but the squares of these entries overflow inside the decomposition
        let huge = DMatrix::from_element(3, 3, 1e300);
        assert!(svd(huge.clone(), true, true)
            .is_none_or(|s| s.singular_values.iter().all(|x| x.is_finite())));
        assert!(svd(DMatrix::zeros(0, 3), true, true).is_none());
        let ok = DMatrix::identity(2, 2);
        assert!(lstsq(
            ok.clone(),
            &DVector::from_column_slice(&[f64::NAN, 0.0]),
            1e-12
        )
        .is_none());
        assert!(lstsq(ok, &DVector::from_column_slice(&[1.0]), 1e-12).is_none());
        assert!(lstsq(nan, &DVector::from_column_slice(&[1.0, 1.0]), 1e-12).is_none());
    }
}
