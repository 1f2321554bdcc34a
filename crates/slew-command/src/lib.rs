//! The one command type of slew, for every kind of command: a pulse train, a time-optimal
//! command with its tail at the zeros, a shaped or sampled command, a smooth move.
//!
//! Tuttle's eq. 3.1 writes the time-optimal command as a pulse train followed by a tail,
//!
//! $$u(t) = \sum_{j=0}^{n} a_j\,1(t - t_j) + 1(t - t_n) \sum_i c_i \frac{\tau^{k_i}}{k_i!}
//! e^{z_i \tau}, \qquad \tau = t - t_n,$$
//!
//! (complex tail terms in conjugate pairs, so the sum is real). A [`Command`] is that sum plus
//! polynomial pieces `P(t − s)` on `[s, e)` (the smooth baselines): [`Step`]s, [`PolyPiece`]s and
//! [`TailTerm`]s from `tail_start` (t_n) on. It has one evaluator, [`Command::value_at`], and
//! one area-preserving sampler, [`Command::mean_over`] / [`Command::setpoint`]: with
//! [`Sampling::Area`] the signal a zero-order hold plays has the command's integral over every
//! period. A command received from a peer is checked by [`Command::from_arrays`].
//!
//! ```
//! use slew_command::{Command, Sampling, TailArrays};
//! // bang-bang: +1 on [0, 3.1 ms), -1 on [3.1 ms, 5 ms)
//! let c = Command::from_arrays(&[0.0, 0.0031, 0.005], &[1.0, -2.0, 1.0], TailArrays::default())?;
//! assert_eq!(c.value_at(0.004), -1.0);
//! let held: f64 = (0..5).map(|k| c.setpoint(k, 0.002, Sampling::Area) * 0.002).sum();
//! assert!((held - 0.0012).abs() < 1e-15); // the integral of u
//! # Ok::<(), slew_command::CommandError>(())
//! ```

mod command;
mod parts;
mod range;
mod sample;
mod tail;
mod validate;

pub use command::Command;
pub use parts::{derivative, Impulse, PolyPiece, Step, TailTerm};
pub use sample::Sampling;
pub use validate::{
    CommandError, PieceArrays, TailArrays, MAX_DURATION_S, MAX_MAGNITUDE, MAX_PIECES,
    MAX_PIECE_SIZE, MAX_SWITCHES, MAX_TAIL_POWER, MAX_TAIL_RATE, MAX_TAIL_TERMS,
};
