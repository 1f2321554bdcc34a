//! Typed errors of the shaping crate: each names the step and the offending value.

use thiserror::Error;

/// Everything that can go wrong while designing a shaper, a shaped move, a filter or a sampled
/// command. No variant is produced by a panic: every user value is checked first.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ShapingError {
    /// A mode's natural frequency must be finite and > 0.
    #[error("mode frequency must be finite and > 0 Hz, got {0}")]
    BadFrequency(f64),
    /// A mode's damping ratio must lie in [0, 1).
    #[error("damping ratio must lie in [0, 1) for a shaper, got {0}")]
    BadDamping(f64),
    /// A vibration tolerance must lie in (0, 1).
    #[error("vibration tolerance Vtol must lie in (0, 1), got {0}")]
    BadTolerance(f64),
    /// Actuator limits must satisfy u_min < u_max (both finite).
    #[error("actuator limits must satisfy u_min < u_max, got [{u_min}, {u_max}]")]
    BadLimits {
        /// lower limit
        u_min: f64,
        /// upper limit
        u_max: f64,
    },
    /// The requested output change is not finite or is zero.
    #[error("move size dy must be finite and nonzero, got {0}")]
    BadMove(f64),
    /// The static gain of the non-rigid part is zero or not finite.
    #[error("static gain of the non-rigid part must be finite and nonzero, got {0}")]
    BadGain(f64),
    /// A step move's final command, or its shaped peak, lies outside the actuator limits.
    #[error("the move needs a command of {required}, outside the limits [{u_min}, {u_max}]")]
    OutOfLimits {
        /// command value needed
        required: f64,
        /// lower limit
        u_min: f64,
        /// upper limit
        u_max: f64,
    },
    /// The actuator limits do not allow motion in the requested direction.
    #[error("the limits [{u_min}, {u_max}] allow no motion in the direction of dy")]
    NoAuthority {
        /// lower limit
        u_min: f64,
        /// upper limit
        u_max: f64,
    },
    /// More rigid-body poles than the closed-form base profiles cover.
    #[error("{0} rigid-body poles: base profiles exist for at most 2")]
    TooManyRigidBodyPoles(usize),
    /// A sampling period or a duration is not finite and > 0.
    #[error("{what} must be finite and > 0, got {value}")]
    BadDuration {
        /// which quantity
        what: &'static str,
        /// its value
        value: f64,
    },
    /// A shaper was built from no impulses or from impulses whose amplitudes sum to zero.
    #[error("a shaper needs impulses whose amplitudes sum to a nonzero value")]
    DegenerateShaper,
    /// An impulse time or amplitude is not finite, or a time is negative.
    #[error("impulse {index}: time and amplitude must be finite and the time >= 0")]
    BadImpulse {
        /// index of the impulse
        index: usize,
    },
    /// The constraint equations of a numerically defined shaper had no solution from the
    /// published undamped start (Newton with continuation in the damping ratio failed).
    #[error("{kind}: the constraint equations have no solution at zeta = {zeta}")]
    NoShaperSolution {
        /// shaper kind
        kind: &'static str,
        /// damping ratio where continuation stopped
        zeta: f64,
    },
    /// No sequence of at most `max` samples satisfies the limits and the rest conditions.
    #[error("no sampled command of at most {max} samples reaches rest within the limits")]
    SampledInfeasible {
        /// largest sequence length searched
        max: usize,
    },
    /// The rest state for the requested move does not exist (singular system matrices).
    #[error("no rest state with output dy exists for this realisation")]
    NoRestState,
    /// The linear-programming solver refused the problem data.
    #[error("LP solver failed: {0}")]
    Lp(#[from] slew_lp::LpError),
    /// A command could not be built (a tail cannot be shaped).
    #[error(transparent)]
    Command(#[from] slew_command::CommandError),
    /// No modes were given where at least one is needed.
    #[error("at least one flexible mode is needed")]
    NoModes,
}
