//! The problem: a system, actuator limits, a move and design options.

use serde::{Deserialize, Serialize};
use slew_model::SystemSpec;

use crate::SolveError;

/// Actuator limits `u_min < 0 < u_max` (asymmetric allowed), and optionally a rate limit,
/// a fuel budget and deflection limits (see [`crate::limited`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    pub u_min: f64,
    pub u_max: f64,
    /// |du/dt| <= rate (units/s): the command becomes continuous, piecewise linear.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// ∫|u| dt <= fuel over the whole command (units·s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fuel: Option<f64>,
    /// Internal outputs `y_j = G_j(s) u` that must stay within `±max` at all times, during
    /// the move and after it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub deflection: Vec<Deflection>,
}

/// A deflection limit: the output of `system` (any `[system]` form; driven by the same
/// command u, in its units) stays within `±max` for all t >= 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deflection {
    pub system: SystemSpec,
    pub max: f64,
}

impl Limits {
    /// Amplitude limits only (no rate limit, no fuel budget).
    pub const fn amplitude(u_min: f64, u_max: f64) -> Limits {
        Limits {
            u_min,
            u_max,
            rate: None,
            fuel: None,
            deflection: Vec::new(),
        }
    }
}

/// The signed output change `dy` from rest to rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Move {
    pub dy: f64,
}

/// Whether the zeros of G(s) shape the command (a tail at the zeros, 3.1) or are
/// ignored (a tail-free pulse train for the same poles and DC gain, 4.5 / 5.2).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Zeros {
    #[default]
    Use,
    Ignore,
}

/// Extra copies of a model pole (and its conjugate) in the design model: the
/// robust time-optimal commands of 5.1.1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robust {
    /// `[re, im]` of a model pole, matched within a relative tolerance of 1e-6.
    pub pole: [f64; 2],
    /// How many more copies (>= 1).
    pub extra: usize,
}

/// Bound on the tail's envelope (5.2, eq. 5.7): `time` seconds after t_n the tail
/// stays within `fraction` of the actuator limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TailSettle {
    pub time: f64,
    pub fraction: f64,
}

/// Optional design settings (`[design]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    #[serde(default)]
    pub zeros: Zeros,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robust: Vec<Robust>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tail_settle: Option<TailSettle>,
    /// Design for a zero-order hold at this period (s): the shortest sample
    /// sequence that brings the sampled system exactly to rest. Designed by
    /// `slew_design::design` (the `slew solve` CLI dispatches there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_period: Option<f64>,
    /// The positive-staircase command of 5.3: step amplitudes of the sign of
    /// the move instead of bang-bang (systems without rigid-body poles).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub staircase: bool,
    /// The least-fuel command that arrives by this time (s): a bang-off-bang command for a
    /// system with a rigid-body pole (see [`crate::limited::fuel_optimal`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub move_time: Option<f64>,
    /// Return the best command found even if it fails the PMP test; with a rate limit, a fuel
    /// budget or deflection limits whose exact solve fails, the shortest admissible command of
    /// a 512-cell grid (not proven optimal, a note says so).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub accept_not_optimal: bool,
}

/// A complete problem file (TOML) or service request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    pub system: SystemSpec,
    pub limits: Limits,
    #[serde(rename = "move")]
    pub motion: Move,
    #[serde(default)]
    pub design: Design,
}

impl Problem {
    /// The problem of moving `system`'s output by `dy` under `limits`, with the default
    /// `[design]`.
    pub fn new(system: SystemSpec, limits: Limits, dy: f64) -> Problem {
        Problem {
            system,
            limits,
            motion: Move { dy },
            design: Design::default(),
        }
    }

    /// Parses a TOML problem file.
    pub fn from_toml_str(s: &str) -> Result<Problem, SolveError> {
        toml::from_str(s).map_err(|e| {
            SolveError::Parse(e.message().replace('\n', " ").to_string() + &span_note(s, e.span()))
        })
    }

    /// Parses a JSON problem (the same schema).
    pub fn from_json_str(s: &str) -> Result<Problem, SolveError> {
        serde_json::from_str(s).map_err(|e| SolveError::Parse(e.to_string()))
    }

    /// Checks limits and move; the model is checked when it is built.
    pub fn validate(&self) -> Result<(), SolveError> {
        let Limits {
            u_min,
            u_max,
            rate,
            fuel,
            ref deflection,
        } = self.limits;
        if !(u_min.is_finite() && u_max.is_finite() && u_min < 0.0 && u_max > 0.0) {
            return Err(SolveError::Limits { u_min, u_max });
        }
        for (key, v, unit) in [("rate", rate, "units/s"), ("fuel", fuel, "units·s")] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(SolveError::Design(format!(
                    "limits.{key} must be a finite value > 0 {unit} (or absent: no limit), got {v}"
                )));
            }
        }
        for (j, d) in deflection.iter().enumerate() {
            if !(d.max.is_finite() && d.max > 0.0) {
                return Err(SolveError::Design(format!(
                    "limits.deflection[{j}].max must be a finite bound > 0 (in the output's units), got {}",
                    d.max
                )));
            }
        }
        let dy = self.motion.dy;
        if !dy.is_finite() || dy == 0.0 {
            return Err(SolveError::Move(format!(
                "dy must be finite and non-zero, got {dy}"
            )));
        }
        for r in &self.design.robust {
            if r.extra == 0 || r.extra > 8 {
                return Err(SolveError::Design(format!(
                    "robust extra must be 1..=8, got {}",
                    r.extra
                )));
            }
        }
        if let Some(h) = self.design.sample_period {
            if !(h.is_finite() && h > 0.0) {
                return Err(SolveError::Design(format!(
                    "sample_period must be a finite period > 0 s, got {h}"
                )));
            }
        }
        if let Some(t) = self.design.tail_settle {
            if !(t.time.is_finite()
                && t.time >= 0.0
                && t.fraction.is_finite()
                && t.fraction > 0.0
                && t.fraction < 1.0)
            {
                return Err(SolveError::Design(format!(
                    "tail_settle needs time >= 0 s and 0 < fraction < 1, got time = {}, fraction = {}",
                    t.time, t.fraction
                )));
            }
        }
        Ok(())
    }
}

fn span_note(s: &str, span: Option<std::ops::Range<usize>>) -> String {
    match span {
        Some(r) => {
            let line = s[..r.start.min(s.len())].matches('\n').count() + 1;
            format!(" (line {line})")
        }
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn problem_file_of_the_issue_parses() {
        let p = Problem::from_toml_str(
            r#"
[system]
num = [2.0, 0.8, 2.0]
den = [2.0, 4.4, 6.8, 2.0, 0.0]
[limits]
u_min = -1.0
u_max = 1.0
[move]
dy = 0.5
[design]
zeros = "ignore"
robust = [{ pole = [-0.92, 1.37], extra = 1 }]
"#,
        )
        .unwrap();
        assert_eq!(p.design.zeros, Zeros::Ignore);
        assert_eq!(p.design.robust.len(), 1);
    }

    #[test]
    fn misspelt_keys_are_errors() {
        let e = Problem::from_toml_str("[system]\nnum=[1.0]\nden=[1.0,1.0]\n[limits]\nu_min=-1.0\nu_max=1.0\n[move]\ndy=1.0\nd=2\n").unwrap_err();
        assert_eq!(e.kind(), "parse");
        assert!(e.to_string().contains("unknown field"), "{e}");
    }
}
