//! Typed errors of the solver: each names the step that failed.

use slew_model::ModelError;
use thiserror::Error;

/// Why no command was returned. [`SolveError::kind`] is the stable machine name.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    /// The problem file is not valid TOML/JSON of the problem schema.
    #[error("problem file: {0}")]
    Parse(String),
    /// The `[system]` table does not describe a usable model.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The actuator limits are not finite or do not bracket zero.
    #[error("limits: need finite u_min < 0 < u_max, got u_min = {u_min}, u_max = {u_max}")]
    Limits { u_min: f64, u_max: f64 },
    /// The move is zero, non-finite or unreachable within the limits.
    #[error("move: {0}")]
    Move(String),
    /// More zeros than poles at the origin (thesis 3.2.2 case 1).
    #[error("system: {zeros} rigid-body zeros but only {poles} rigid-body poles; the output cannot move rest to rest with a bounded input (thesis 3.2.2, case 1); give at most as many zeros at s = 0 as poles")]
    RigidBodyZeros { zeros: usize, poles: usize },
    /// A pole in the right half-plane.
    #[error("system: unstable pole {0}; slew designs for poles with Re(p) <= 0 only")]
    Unstable(String),
    /// A `[design]` option is invalid.
    #[error("design: {0}")]
    Design(String),
    /// The solver found no command that meets the constraints.
    #[error("solve: {0}")]
    NoSolution(String),
    /// Only commands that fail the PMP test were found, and the caller did not accept them.
    #[error("solve: no command passed the Pontryagin test ({0}); set design.accept_not_optimal = true to get the best non-optimal command")]
    NotOptimal(String),
}

impl SolveError {
    /// Every value [`SolveError::kind`] returns (one per variant, in variant order): what a
    /// client of the JSON output or of the ROS responses may see from the solver.
    pub const KINDS: [&'static str; 9] = [
        "parse",
        "model",
        "limits",
        "move",
        "rigid_body_zeros",
        "unstable",
        "design",
        "no_solution",
        "not_optimal",
    ];

    /// Stable machine-readable kind, used in JSON error output and ROS responses.
    pub fn kind(&self) -> &'static str {
        match self {
            SolveError::Parse(_) => "parse",
            SolveError::Model(_) => "model",
            SolveError::Limits { .. } => "limits",
            SolveError::Move(_) => "move",
            SolveError::RigidBodyZeros { .. } => "rigid_body_zeros",
            SolveError::Unstable(_) => "unstable",
            SolveError::Design(_) => "design",
            SolveError::NoSolution(_) => "no_solution",
            SolveError::NotOptimal(_) => "not_optimal",
        }
    }
}
