//! min `qᵀx` s.t. `A x + s = b`, `s ∈ K`: Clarabel's standard form with `P = 0`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::LpError;

/// Accuracy asked of an LP (the solver settings it selects).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accuracy {
    /// Clarabel's defaults (gap and feasibility 1e-8), at most 100 iterations.
    Default,
    /// Gap and feasibility to 1e-7: enough for a start located to a fraction of a cell.
    Start,
    /// As `Start`, without iterative refinement of the KKT solves (for the horizon bracket
    /// of problems without a tail).
    Bracket,
    /// Gap and feasibility to 1e-10, at most 300 iterations: the feasibility programs of the
    /// shapers and sampled commands, whose solutions are polished on their support.
    Fine,
}

impl Accuracy {
    fn settings(self) -> DefaultSettings<f64> {
        let mut settings = DefaultSettings {
            verbose: false,
            max_iter: 100,
            ..Default::default()
        };
        match self {
            Accuracy::Default => {}
            Accuracy::Start | Accuracy::Bracket => {
                settings.tol_gap_abs = 1e-7;
                settings.tol_gap_rel = 1e-7;
                settings.tol_feas = 1e-7;
                settings.iterative_refinement_enable = self == Accuracy::Start;
            }
            Accuracy::Fine => {
                settings.max_iter = 300;
                settings.tol_feas = 1e-10;
                settings.tol_gap_abs = 1e-10;
                settings.tol_gap_rel = 1e-10;
            }
        }
        settings
    }
}

/// A solved LP: the primal `x` and the dual `z` (one entry per row of `A`).
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// primal solution
    pub x: Vec<f64>,
    /// dual solution (the multipliers of the rows of `A x + s = b`)
    pub z: Vec<f64>,
}

/// Solves min `qᵀx` s.t. `A x + s = b`, `s ∈ cones`; the solution when Clarabel reports it
/// solved or almost solved.
pub fn solve(
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    accuracy: Accuracy,
) -> Result<Solved, LpError> {
    let nv = q.len();
    let p = CscMatrix::zeros((nv, nv));
    let mut solver = DefaultSolver::new(&p, q, a, b, cones, accuracy.settings())
        .map_err(|e| LpError::Refused(e.to_string()))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(Solved {
            x: solver.solution.x.clone(),
            z: solver.solution.z.clone(),
        }),
        status => Err(LpError::NotSolved(status)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// max x s.t. x <= 2 (as min -x, -(-x) + s = 2 ... i.e. x + s = 2, s >= 0).
    #[test]
    fn a_bounded_lp_is_solved_and_an_infeasible_one_is_not() {
        let a = CscMatrix::new_from_triplets(1, 1, vec![0], vec![0], vec![1.0]);
        let cones = [SupportedConeT::NonnegativeConeT(1)];
        for acc in [
            Accuracy::Default,
            Accuracy::Start,
            Accuracy::Bracket,
            Accuracy::Fine,
        ] {
            let s = solve(&[-1.0], &a, &[2.0], &cones, acc).unwrap();
            assert!((s.x[0] - 2.0).abs() < 1e-6, "{acc:?}: {:?}", s.x);
            assert!((s.z[0] - 1.0).abs() < 1e-6, "{acc:?}: {:?}", s.z);
        }
        // x = 1 and x = 2 at once
        let a = CscMatrix::new_from_triplets(2, 1, vec![0, 1], vec![0, 0], vec![1.0, 1.0]);
        let cones = [SupportedConeT::ZeroConeT(2)];
        assert!(matches!(
            solve(&[0.0], &a, &[1.0, 2.0], &cones, Accuracy::Default),
            Err(LpError::NotSolved(_))
        ));
        // cones that do not cover the rows
        let cones = [SupportedConeT::ZeroConeT(1)];
        assert!(matches!(
            solve(&[0.0], &a, &[1.0, 2.0], &cones, Accuracy::Default),
            Err(LpError::Refused(_))
        ));
    }

    /// The settings of each accuracy, as the solver and the shapers had them.
    #[test]
    fn settings_per_accuracy() {
        let d = Accuracy::Default.settings();
        assert_eq!((d.max_iter, d.tol_feas), (100, 1e-8));
        assert!(d.iterative_refinement_enable && !d.verbose);
        let s = Accuracy::Start.settings();
        assert_eq!(
            (s.tol_gap_abs, s.tol_gap_rel, s.tol_feas),
            (1e-7, 1e-7, 1e-7)
        );
        assert!(s.iterative_refinement_enable);
        let b = Accuracy::Bracket.settings();
        assert_eq!(
            (b.tol_gap_abs, b.tol_gap_rel, b.tol_feas),
            (1e-7, 1e-7, 1e-7)
        );
        assert!(!b.iterative_refinement_enable);
        let f = Accuracy::Fine.settings();
        assert_eq!(f.max_iter, 300);
        assert_eq!(
            (f.tol_gap_abs, f.tol_gap_rel, f.tol_feas),
            (1e-10, 1e-10, 1e-10)
        );
    }
}
