//! Typed errors for model construction.

use thiserror::Error;

/// Why a system description could not be turned into a [`crate::Model`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ModelError {
    /// The `[system]` table names no form, or mixes keys of several forms.
    #[error("system: {0}")]
    Form(String),
    /// A polynomial is empty, all zero, or holds a non-finite coefficient.
    #[error("system: {what} polynomial {problem}; give finite coefficients, highest power first, not all zero")]
    Polynomial { what: &'static str, problem: String },
    /// More zeros than poles: G(s) is improper.
    #[error("system: improper transfer function ({zeros} zeros > {poles} poles); a realizable plant needs at most as many zeros as poles")]
    Improper { zeros: usize, poles: usize },
    /// A root or mode parameter is not finite or out of range.
    #[error("system: {0}")]
    Parameter(String),
    /// Complex roots were not listed with their conjugates.
    #[error(
        "system: {kind} {value} has no conjugate partner; list complex roots in conjugate pairs"
    )]
    Unpaired { kind: &'static str, value: String },
    /// The gain is zero or non-finite.
    #[error("system: gain must be finite and non-zero, got {0}")]
    Gain(f64),
}
