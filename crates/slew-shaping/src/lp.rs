//! Feasibility linear programs through `clarabel` (shared by the joint multi-mode shaper and the
//! sampled commands).
//!
//! Problem: minimise `c^T x` subject to `E x = f` and `lo <= x <= hi`, written in clarabel's
//! conic form `A x + s = b`, `s in {0}^k x R_+^{2n}`.

use crate::ShapingError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

/// Solves the LP; `Ok(None)` when it is (almost) primal infeasible or the solver gives up.
pub(crate) fn solve(
    c: &[f64],
    e: &DMatrix<f64>,
    f: &DVector<f64>,
    lo: &[f64],
    hi: &[f64],
) -> Result<Option<Vec<f64>>, ShapingError> {
    let n = c.len();
    let k = e.nrows();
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
    let p = CscMatrix::<f64>::zeros((n, n));
    let cones = [
        SupportedConeT::ZeroConeT(k),
        SupportedConeT::NonnegativeConeT(2 * n),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(300)
        .tol_feas(1e-10)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .build()
        .map_err(|e| ShapingError::Lp(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, c, &a, &b, &cones, settings)
        .map_err(|e| ShapingError::Lp(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Some(solver.solution.x.clone())),
        _ => Ok(None),
    }
}
