//! Commands received on the bus: a `slew_interfaces/msg/Solution` checked into slew's one
//! [`Command`] (eq. 3.1), which the playback samples with [`Command::setpoint`].

use slew_command::TailArrays;
pub use slew_command::{Command, CommandError};
use slew_msgs::Solution;

/// Validate a `slew_interfaces/msg/Solution` (peer input: nothing here may panic) with
/// [`Command::from_arrays`]: its pulse train, and its tail from t_n (the last switch time) on.
pub fn from_msg(s: &Solution) -> Result<Command, CommandError> {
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
    )
}
