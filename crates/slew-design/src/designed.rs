//! [`Designed`]: a command of any kind, as slew's one [`Command`], with what the comparison
//! reads off it (switches, peak, tail length).

use crate::residual::Atom;
use crate::CommandKind;
use serde::Serialize;
use slew_command::Command;

/// A designed command of any kind: the command (eq. 3.1 plus polynomial pieces; serialised
/// flat, as its `steps`, `pieces`, `tail` and `tail_start`) and what was designed.
#[derive(Debug, Clone, Serialize)]
pub struct Designed {
    /// what was designed
    pub kind: CommandKind,
    /// the command
    #[serde(flatten)]
    pub command: Command,
    /// end of the pulse train / shaped command: t_n, or the shaper-extended length
    pub move_time: f64,
    /// hold period for sampled commands
    pub sample_period: Option<f64>,
    /// notes from the designer
    pub notes: Vec<String>,
}

impl Designed {
    /// A command that ends at its [`Command::end_time`] and is not sampled.
    pub(crate) fn from_command(kind: CommandKind, c: Command, notes: Vec<String>) -> Designed {
        Designed {
            kind,
            move_time: c.end_time(),
            command: c,
            sample_period: None,
            notes,
        }
    }

    /// The command as a table, headed `{kind} command: ...` (what `slew solve --kind` and
    /// `slew send --kind` print).
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} command: {} steps, move time {:.6} s, peak |u| {:.6}",
            self.kind,
            self.command.steps.len(),
            self.move_time,
            self.peak_command()
        );
        let _ = writeln!(out, "{:>4}  {:>12}  {:>12}", "j", "t_j [s]", "a_j");
        for (j, s) in self.command.steps.iter().enumerate() {
            let _ = writeln!(out, "{:>4}  {:>12.6}  {:>12.6}", j, s.time, s.amplitude);
        }
        for n in &self.notes {
            let _ = writeln!(out, "note: {n}");
        }
        out
    }

    /// The command as atoms for the analytic residual (see [`crate::atoms`]).
    pub fn atoms(&self) -> Vec<Atom> {
        crate::atoms::of(&self.command)
    }

    /// Number of switches (steps).
    pub fn switches(&self) -> usize {
        self.command.switches()
    }

    /// Largest `|u(t)|` (steps exact; pieces and tail sampled at 4000 points up to the end of
    /// the move plus the tail length at 0.1 %).
    pub fn peak_command(&self) -> f64 {
        let mut times: Vec<f64> = self.command.steps.iter().map(|s| s.time).collect();
        let horizon = self.move_time + self.tail_length(0.001, 1.0).unwrap_or(0.0);
        let n = 4000;
        times.extend((0..=n).map(|i| horizon * i as f64 / n as f64));
        times
            .iter()
            .map(|t| self.command.value_at(*t).abs())
            .fold(0.0, f64::max)
    }

    /// Tail length (5.2): the time after t_n from which the tail
    /// `u(t) - u_final = sum_j c_j tau^p/p! e^{z_j tau}` stays within `fraction * u_lim` (the
    /// band the solver's `design.tail_settle` enforces; eq. 5.7 bounds the sum of envelopes
    /// instead, which is stricter). Scanned at 20 000 points up to the time the envelope
    /// ([`Command::tail_envelope`]) falls below the band. `None` without tail.
    pub fn tail_length(&self, fraction: f64, u_lim: f64) -> Option<f64> {
        let c = &self.command;
        if c.tail.is_empty() {
            return None;
        }
        if c.tail.iter().any(|t| t.zero[0] >= 0.0) {
            return Some(f64::INFINITY);
        }
        let band = fraction * u_lim;
        let mut horizon = 1e-3;
        while c.tail_envelope(horizon) > band && horizon < 1e6 {
            horizon *= 1.5;
        }
        let n = 20_000;
        let h = horizon / n as f64;
        let last = (0..=n)
            .rev()
            .find(|&i| c.tail_at(i as f64 * h).abs() > band);
        Some(last.map_or(0.0, |i| (i + 1) as f64 * h))
    }
}
