//! The returned command (eq. 3.1) and its proof.

use serde::{Deserialize, Serialize};

use crate::PmpStatus;

/// One exponential of the tail: `coefficient · τ^power/power! · e^{zero·τ}`,
/// τ = t − t_n, as complex numbers `[re, im]`; conjugate pairs are listed both.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailTerm {
    pub zero: [f64; 2],
    pub coefficient: [f64; 2],
    #[serde(default, skip_serializing_if = "is_zero")]
    pub power: u32,
}

fn is_zero(p: &u32) -> bool {
    *p == 0
}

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

/// A rest-to-rest command of the form of eq. 3.1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// t_0 = 0, t_1, …, t_n (s).
    pub switch_times: Vec<f64>,
    /// a_j: the step at `switch_times[j]`; the levels are their running sums.
    pub amplitudes: Vec<f64>,
    /// The tail after t_n (empty for systems without zeros).
    pub tail: Vec<TailTerm>,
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
    /// u(t) of eq. 3.1.
    pub fn command_at(&self, t: f64) -> f64 {
        let mut u = 0.0;
        for (&tj, &aj) in self.switch_times.iter().zip(&self.amplitudes) {
            if t >= tj {
                u += aj;
            }
        }
        if t >= self.arrival_time {
            u += self.tail_at(t - self.arrival_time);
        }
        u
    }

    /// The tail's contribution at τ = t − t_n >= 0.
    pub fn tail_at(&self, tau: f64) -> f64 {
        let mut s = 0.0;
        for term in &self.tail {
            let z = num_complex::Complex64::new(term.zero[0], term.zero[1]);
            let c = num_complex::Complex64::new(term.coefficient[0], term.coefficient[1]);
            let fact: f64 = (1..=term.power).map(|k| k as f64).product();
            s += (c * (z * tau).exp() * (tau.powi(term.power as i32) / fact)).re;
        }
        s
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
