//! Identify a linear plant from a recording: `slew identify`.
//!
//! The samples ([`data`]): one joint's setpoints and measured positions on the joint states'
//! grid. The model ([`model`]): modes `(ω_i, ζ_i)` with a modal sum of residues, feedthrough
//! and offset (poles and zeros), or an all-pole cascade. The fit ([`fit`]): output error,
//! poles by Levenberg-Marquardt with the linear parameters projected out, modes added one at a
//! time from a frequency grid, the order by BIC, standard errors from the Jacobian. The report
//! ([`report`]): modes with standard errors, DC gain, zeros, residual against a noise
//! estimate, and a problem file `slew solve` accepts.
//!
//! Limits: stable plants only (no rigid-body poles: a rigid body has no DC gain to fit), one
//! input and one output, the plant at rest at the start of the window.

pub mod cli;
pub mod data;
pub mod fit;
pub mod model;
pub mod report;

pub use data::{from_recording, DataOptions, Samples};
pub use fit::{fit, Fit, FitOptions};
pub use report::{Identified, IdentifiedMode, ProblemBase};

/// Why an identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// The data cannot be fitted (what is wrong, what would be accepted).
    #[error("{0}")]
    Data(String),
    /// The fit itself failed.
    #[error("the fit failed: {0}")]
    Fit(String),
}

/// Identify from samples: fit and report.
pub fn identify(
    s: &Samples,
    o: &FitOptions,
    base: &ProblemBase,
) -> Result<Identified, IdentifyError> {
    let (f, trials) = fit(s, o)?;
    Ok(Identified::new(s, &f, &trials, o.modes.is_some(), base))
}
