//! Commands received on the bus: a `slew_interfaces/msg/Solution` checked into slew's one
//! [`Command`] (eq. 3.1), which the playback samples with [`Command::setpoint`].

pub use slew_command::{Command, CommandError};
use slew_command::TailArrays;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_becomes_its_command() {
        let s = Solution {
            switch_times: vec![0.0, 0.1],
            amplitudes: vec![1.0, -1.0],
            tail_zeros_re: vec![-1.0],
            tail_zeros_im: vec![0.0],
            tail_coefficients_re: vec![0.5],
            tail_coefficients_im: vec![0.0],
            tail_powers: vec![0],
            ..Default::default()
        };
        let c = from_msg(&s).unwrap();
        assert_eq!((c.steps.len(), c.tail.len(), c.tail_start), (2, 1, 0.1));
        assert!((c.value_at(0.1) - 0.5).abs() < 1e-15);
        let mut bad = s.clone();
        bad.tail_powers.clear();
        assert_eq!(from_msg(&bad), Err(CommandError::TailLengthMismatch));
        assert_eq!(from_msg(&Solution::default()), Err(CommandError::Empty));
    }
}
