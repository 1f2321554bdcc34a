//! The readable form of a solution (what `slew solve` and `slew send` print) and the label of
//! the command a problem's `[design]` asks for.

use std::fmt::Write;

use crate::{Problem, Solution};

impl Problem {
    /// What the time-optimal solve of this problem designs: `fuel-optimal`,
    /// `rate-limited time-optimal`,
    /// `fuel-limited time-optimal`, `deflection-limited time-optimal`, `positive-staircase`,
    /// `tail-limited time-efficient`,
    /// `robust time-optimal` or `time-optimal`.
    pub fn command_label(&self) -> &'static str {
        if self.design.move_time.is_some() {
            "fuel-optimal"
        } else if self.limits.rate.is_some() {
            "rate-limited time-optimal"
        } else if self.limits.fuel.is_some() {
            "fuel-limited time-optimal"
        } else if !self.limits.deflection.is_empty() {
            "deflection-limited time-optimal"
        } else if self.design.staircase {
            "positive-staircase"
        } else if self.design.tail_settle.is_some() {
            "tail-limited time-efficient"
        } else if !self.design.robust.is_empty() {
            "robust time-optimal"
        } else {
            "time-optimal"
        }
    }
}

impl Solution {
    /// The command as a table (switch times, steps, levels), its tail, final level,
    /// verification and notes, headed `{label} command: ...`.
    pub fn table(&self, label: &str) -> String {
        let s = self;
        let mut out = String::new();
        let levels = s.levels();
        let _ = writeln!(
            out,
            "{label} command: {} switches, arrival t_n = {:.6} s",
            s.switch_times.len(),
            s.arrival_time
        );
        if s.slopes.is_empty() {
            let _ = writeln!(
                out,
                "{:>4}  {:>12}  {:>12}  {:>12}",
                "j", "t_j [s]", "a_j", "level after"
            );
            let mut acc = 0.0;
            for (j, (&t, &a)) in s.switch_times.iter().zip(&s.amplitudes).enumerate() {
                acc += a;
                let _ = writeln!(out, "{:>4}  {:>12.6}  {:>12.6}  {:>12.6}", j, t, a, acc);
            }
        } else {
            let _ = writeln!(
                out,
                "{:>4}  {:>12}  {:>12}  {:>12}",
                "j", "t_j [s]", "u(t_j)", "du/dt after"
            );
            let mut u = 0.0;
            for (j, &t) in s.switch_times.iter().enumerate() {
                let slope = s.slopes.get(j).copied().unwrap_or(0.0);
                let _ = writeln!(out, "{:>4}  {:>12.6}  {:>12.6}  {:>12.6}", j, t, u, slope);
                if let Some(next) = s.switch_times.get(j + 1) {
                    u += slope * (next - t);
                }
            }
        }
        debug_assert_eq!(levels.len() + 1, s.amplitudes.len());
        if !s.tail.is_empty() {
            let _ = writeln!(out, "tail after t_n (τ = t − t_n): Σ c·τ^k/k!·e^(zτ)");
            for term in &s.tail {
                let _ = writeln!(
                    out,
                    "  z = {:>10.6} {:+.6}i   c = {:>10.6} {:+.6}i{}",
                    term.zero[0],
                    term.zero[1],
                    term.coefficient[0],
                    term.coefficient[1],
                    if term.power > 0 {
                        format!("   k = {}", term.power)
                    } else {
                        String::new()
                    }
                );
            }
        }
        let _ = writeln!(out, "final command level: {:.6}", s.final_value);
        if let Some(f) = s.fuel {
            let _ = writeln!(out, "fuel ∫|u| dt: {f:.6}");
        }
        for (j, d) in s.deflection.iter().enumerate() {
            let _ = writeln!(
                out,
                "deflection {j}: peak {:.6} at t = {:.6} s (bound ±{})",
                d.value, d.time, d.max
            );
        }
        let v = &s.verification;
        let _ = writeln!(
            out,
            "verification: PMP {:?}, max residual after t_n {:.2e}, peak |u| {:.6}",
            v.pmp, v.max_residual, v.peak_command
        );
        for n in &s.notes {
            let _ = writeln!(out, "note: {n}");
        }
        let _ = writeln!(out, "solved in {:.0} µs", s.solve_time_us);
        out
    }
}
