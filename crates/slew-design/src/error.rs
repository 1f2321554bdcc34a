//! Typed errors of the analysis crate, each with a stable machine name ([`AnalysisError::kind`]).

use slew_model::ModelError;
use slew_shaping::ShapingError;
use slew_solver::SolveError;
use thiserror::Error;

/// Why an analysis, a design or a plot failed.
#[derive(Debug, Error)]
pub enum AnalysisError {
    /// The solver failed (parse, model, limits, no solution ...).
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The model could not be built or perturbed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A shaper, shaped move or sampled command could not be designed.
    #[error("shaping: {0}")]
    Shaping(#[from] ShapingError),
    /// A command-kind string did not parse.
    #[error("unknown command kind `{0}` (expected time-optimal, robust, tail:SECONDS, no-tail, staircase, zv, zvd, zvdd, zv-conv, zvd-conv, zvdd-conv, ei[:VTOL], ei2[:VTOL], ei3[:VTOL], um-zv, um-zvd, step, pulse, smooth[:SECONDS], sampled[:PERIOD], excite:chirp[:F0:F1:SECONDS:AMPLITUDE], excite:prbs[:BIT_SECONDS:ORDER:AMPLITUDE])")]
    BadKind(String),
    /// The kind does not apply to this system.
    #[error("{kind} does not apply here: {reason}")]
    NotApplicable {
        /// command kind
        kind: String,
        /// why
        reason: String,
    },
    /// Reading a problem file or writing an output failed.
    #[error("{path}: {message}")]
    Io {
        /// file
        path: String,
        /// OS message
        message: String,
    },
    /// A designed command failed its check by simulation.
    #[error("verification: {0}")]
    Verification(String),
    /// The plotting backend failed.
    #[error("plot: {0}")]
    Plot(String),
    /// A frequency range is not `0 < lo < 1 < hi` or has too few points.
    #[error("frequency range must satisfy 0 < lo < 1 < hi with >= 3 points, got {lo}..{hi} ({points} points)")]
    BadRange {
        /// lower ratio
        lo: f64,
        /// upper ratio
        hi: f64,
        /// points
        points: usize,
    },
}

impl AnalysisError {
    /// Stable machine-readable kind for JSON error output.
    pub fn kind(&self) -> &'static str {
        match self {
            AnalysisError::Solve(e) => e.kind(),
            AnalysisError::Model(_) => "model",
            AnalysisError::Shaping(_) => "shaping",
            AnalysisError::BadKind(_) => "bad_kind",
            AnalysisError::NotApplicable { .. } => "not_applicable",
            AnalysisError::Io { .. } => "io",
            AnalysisError::Verification(_) => "verification",
            AnalysisError::Plot(_) => "plot",
            AnalysisError::BadRange { .. } => "bad_range",
        }
    }
}
