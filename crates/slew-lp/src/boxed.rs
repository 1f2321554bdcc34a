//! min `cᵀx` s.t. `E x = f`, `lo ≤ x ≤ hi`, in Clarabel's standard form:
//! `[E; I; −I] x + s = [f; hi; −lo]`, `s ∈ {0}^k × R₊^{2n}`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;
use nalgebra::{DMatrix, DVector};

use crate::{solve, Accuracy, LpError};

/// Solves min `cᵀx` s.t. `E x = f`, `lo ≤ x ≤ hi` (`c`, `lo`, `hi` of length `E.ncols()`,
/// `f` of length `E.nrows()`); the primal solution.
pub fn solve_boxed(
    c: &[f64],
    e: &DMatrix<f64>,
    f: &DVector<f64>,
    lo: &[f64],
    hi: &[f64],
    accuracy: Accuracy,
) -> Result<Vec<f64>, LpError> {
    let n = c.len();
    let k = e.nrows();
    if e.ncols() != n || f.len() != k || lo.len() != n || hi.len() != n {
        return Err(LpError::Refused(format!(
            "E is {k}x{}, but c, f, lo, hi have {n}, {}, {}, {} entries",
            e.ncols(),
            f.len(),
            lo.len(),
            hi.len()
        )));
    }
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..k {
            let v = e[(i, j)];
            if v != 0.0 {
                rows.push(i);
                cols.push(j);
                vals.push(v);
            }
        }
        // x_j <= hi_j  and  -x_j <= -lo_j
        rows.push(k + 2 * j);
        cols.push(j);
        vals.push(1.0);
        rows.push(k + 2 * j + 1);
        cols.push(j);
        vals.push(-1.0);
    }
    let a = CscMatrix::new_from_triplets(k + 2 * n, n, rows, cols, vals);
    let mut b: Vec<f64> = f.iter().copied().collect();
    for j in 0..n {
        b.push(hi[j]);
        b.push(-lo[j]);
    }
    let cones = [
        SupportedConeT::ZeroConeT(k),
        SupportedConeT::NonnegativeConeT(2 * n),
    ];
    Ok(solve(c, &a, &b, &cones, accuracy)?.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_bounds_and_equalities_hold() {
        // min x0 - x1 s.t. x0 + x1 + x2 = 1.5, 0 <= x <= 1: x1 = 1, x0 = 0, x2 = 0.5
        let e = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let f = DVector::from_vec(vec![1.5]);
        let x = solve_boxed(
            &[1.0, -1.0, 0.0],
            &e,
            &f,
            &[0.0; 3],
            &[1.0; 3],
            Accuracy::Fine,
        )
        .unwrap();
        assert!(x[0].abs() < 1e-8 && (x[1] - 1.0).abs() < 1e-8, "{x:?}");
        assert!((x[2] - 0.5).abs() < 1e-8, "{x:?}");
        // sum = 5 cannot be reached inside the box
        let f = DVector::from_vec(vec![5.0]);
        assert!(matches!(
            solve_boxed(&[0.0; 3], &e, &f, &[0.0; 3], &[1.0; 3], Accuracy::Fine),
            Err(LpError::NotSolved(_))
        ));
        assert!(matches!(
            solve_boxed(&[0.0; 2], &e, &f, &[0.0; 3], &[1.0; 3], Accuracy::Fine),
            Err(LpError::Refused(_))
        ));
    }
}
