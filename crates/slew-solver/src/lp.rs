//! The one way this crate solves a linear program: min qᵀx s.t. A x + s = b,
//! s ∈ cones (Clarabel's standard form, P = 0).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// Accuracy asked of an LP.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Accuracy {
    /// Clarabel's defaults (1e-8).
    Default,
    /// Gap and feasibility to 1e-7: enough for a start located to a fraction of a cell.
    Start,
    /// As `Start`, without iterative refinement of the KKT solves (for the horizon bracket
    /// of problems without a tail).
    Bracket,
}

/// Solves the LP; `Some((x, z))` (primal, dual) when solved or almost solved.
pub(crate) fn solve(
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    accuracy: Accuracy,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let nv = q.len();
    let p = CscMatrix::zeros((nv, nv));
    let mut settings = DefaultSettings {
        verbose: false,
        max_iter: 100,
        ..Default::default()
    };
    if let Accuracy::Start | Accuracy::Bracket = accuracy {
        settings.tol_gap_abs = 1e-7;
        settings.tol_gap_rel = 1e-7;
        settings.tol_feas = 1e-7;
    }
    if let Accuracy::Bracket = accuracy {
        settings.iterative_refinement_enable = false;
    }
    let mut solver = DefaultSolver::new(&p, q, a, b, cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Some((solver.solution.x.clone(), solver.solution.z.clone()))
        }
        _ => None,
    }
}
