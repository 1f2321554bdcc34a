//! The one way slew solves a linear program, through [`clarabel`]'s interior-point solver.
//!
//! * [`solve`]: min `qᵀx` s.t. `A x + s = b`, `s ∈ K` (Clarabel's standard form with `P = 0`;
//!   `K` a product of [`SupportedConeT`] cones), used by the time-optimal solver;
//! * [`solve_boxed`]: min `cᵀx` s.t. `E x = f`, `lo ≤ x ≤ hi`, the feasibility programs of the
//!   shapers and the sampled commands, written in the standard form above;
//! * [`maximize`]: max `cᵀx` s.t. `A x = 0`, `lo ≤ x ≤ hi` with `lo ≤ 0 ≤ hi` (x = 0 feasible),
//!   by a dense bounded-variable simplex: the small LPs of the solver's start, an exact
//!   vertex with its reduced costs and no interior-point setup.
//!
//! The [`Accuracy`] of a solve selects the solver settings; a result is returned when Clarabel
//! reports the problem solved or almost solved, else an [`LpError`] says why not.
//!
//! ```
//! use slew_lp::{solve_boxed, Accuracy};
//! // min x0 + x1 s.t. x0 + x1 = 1, 0 <= x <= 1
//! let e = nalgebra::DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
//! let f = nalgebra::DVector::from_vec(vec![1.0]);
//! let x = solve_boxed(&[1.0, 1.0], &e, &f, &[0.0, 0.0], &[1.0, 1.0], Accuracy::Fine)?;
//! assert!((x[0] + x[1] - 1.0).abs() < 1e-9);
//! # Ok::<(), slew_lp::LpError>(())
//! ```

mod boxed;
mod conic;
mod simplex;

pub use boxed::solve_boxed;
pub use clarabel::algebra::CscMatrix;
pub use clarabel::solver::{SolverStatus, SupportedConeT};
pub use conic::{solve, Accuracy, Solved};
pub use simplex::{maximize, Vertex};

/// Why an LP gave no usable answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LpError {
    /// Clarabel refused the problem data (inconsistent dimensions, bad cones or settings).
    #[error("the LP solver refused the problem: {0}")]
    Refused(String),
    /// The solver stopped without (almost) solving: infeasible, unbounded, iteration limit …
    #[error("the LP was not solved: {0:?}")]
    NotSolved(SolverStatus),
}
