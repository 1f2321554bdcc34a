//! Commands received on the bus: a `slew_interfaces/msg/Solution` checked into slew's one
//! [`Command`] (eq. 3.1), which the playback samples with [`Command::setpoint`].

pub use slew_command::{Command, CommandError};
use slew_command::{PieceArrays, TailArrays};
use slew_msgs::Solution;

/// Validate a `slew_interfaces/msg/Solution` (peer input: nothing here may panic) with
/// [`Command::from_arrays`] and [`Command::with_pieces`]: its pulse train, its tail from t_n
/// (the last switch time) on, and its polynomial pieces.
pub fn from_msg(s: &Solution) -> Result<Command, CommandError> {
    let pieces = PieceArrays {
        starts: &s.piece_starts,
        ends: &s.piece_ends,
        sizes: &s.piece_sizes,
        coefficients: &s.piece_coefficients,
    };
    Command::from_arrays(
        &s.switch_times,
        &s.amplitudes,
        TailArrays {
            zeros_re: &s.tail_zeros_re,
            zeros_im: &s.tail_zeros_im,
            coefficients_re: &s.tail_coefficients_re,
            coefficients_im: &s.tail_coefficients_im,
            powers: &s.tail_powers,
        },
    )?
    .with_pieces(pieces)
}
