//! The returned command (eq. 3.1) and its proof.

use serde::{Deserialize, Serialize};
/// One exponential of the tail: `coefficient · τ^power/power! · e^{zero·τ}`, τ = t − t_n
/// (slew's one tail-term type).
pub use slew_command::TailTerm;
use slew_command::{Command, PolyPiece, Step};

use crate::PmpStatus;

/// How the command was verified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Verification {
    /// Result of the PMP test of 6.2.2.
    pub pmp: PmpStatus,
    /// max |y(t) − dy| for t >= t_n by exact simulation of the user's model.
    pub max_residual: f64,
    /// max |u(t)| over the command, pulse train and tail.
    pub peak_command: f64,
}

/// The extreme of one deflection output `y = G_d(s) u` under the command: y(`time`) = `value`
/// is the largest |y(t)| over t >= 0 (found at the roots of y', not on a grid), `max` its bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeflectionPeak {
    pub time: f64,
    pub value: f64,
    pub max: f64,
}

/// A rest-to-rest command of the form of eq. 3.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// t_0 = 0, t_1, …, t_n (s).
    pub switch_times: Vec<f64>,
    /// a_j: the step at `switch_times[j]`; the levels are their running sums.
    pub amplitudes: Vec<f64>,
    /// The tail after t_n (empty for systems without zeros).
    pub tail: Vec<TailTerm>,
    /// du/dt on [t_j, t_{j+1}) of a rate-limited command (`limits.rate`): the command is then
    /// continuous and piecewise linear, u(t) = u(t_j) + slopes[j]·(t − t_j), u(0) = 0, every
    /// amplitude is 0, and after t_n u = final_value + the tail. Empty for a pulse train.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slopes: Vec<f64>,
    /// ∫|u| dt over the whole command, reported when the problem has a fuel budget.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fuel: Option<f64>,
    /// The extreme of each `limits.deflection` output over t >= 0, in its order (empty without
    /// deflection limits).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub deflection: Vec<DeflectionPeak>,
    /// The command level as t → ∞ (the sum of the amplitudes).
    pub final_value: f64,
    /// t_n: when the pulse train ends and the output is at rest at dy.
    pub arrival_time: f64,
    pub verification: Verification,
    /// What the solver changed or noticed (dropped zeros, merges, …).
    pub notes: Vec<String>,
    /// In-process wall time of the solve including verification (µs).
    pub solve_time_us: f64,
}

impl Solution {
    /// The command of eq. 3.1 as slew's one [`Command`] (pulse train as solved, tail from
    /// t_n = `arrival_time`): evaluate, sample or range it there.
    /// A rate-limited command is its ramps as polynomial pieces, then a step to the final
    /// level at t_n and its tail from there (u's tail: the integral of du/dt's at the zeros).
    pub fn command(&self) -> Command {
        if !self.slopes.is_empty() {
            let mut level = 0.0;
            let pieces = self
                .switch_times
                .windows(2)
                .zip(&self.slopes)
                .map(|(t, &slope)| {
                    let piece = PolyPiece {
                        start: t[0],
                        end: t[1],
                        coefficients: vec![level, slope],
                    };
                    level += slope * (t[1] - t[0]);
                    piece
                })
                .collect();
            return Command {
                steps: vec![Step {
                    time: self.arrival_time,
                    amplitude: self.final_value,
                }],
                pieces,
                tail: self.tail.clone(),
                tail_start: if self.tail.is_empty() {
                    0.0
                } else {
                    self.arrival_time
                },
            };
        }
        Command {
            steps: self
                .switch_times
                .iter()
                .zip(&self.amplitudes)
                .map(|(&time, &amplitude)| Step { time, amplitude })
                .collect(),
            pieces: Vec::new(),
            tail: self.tail.clone(),
            tail_start: self.arrival_time,
        }
    }

    /// The levels of the pulse train, L_j on [t_j, t_{j+1}).
    pub fn levels(&self) -> Vec<f64> {
        let mut acc = 0.0;
        self.amplitudes[..self.amplitudes.len().saturating_sub(1)]
            .iter()
            .map(|a| {
                acc += a;
                acc
            })
            .collect()
    }
}
