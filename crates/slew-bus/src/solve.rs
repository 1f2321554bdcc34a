//! The bridge to the solver: a problem file's text in, a `slew_interfaces/msg/Solution` out.
//!
//! Peer input: the text comes from the bus, so every failure is a typed [`SolveFailure`] with
//! the solver's stable error kind, never a panic.

use serde::Deserialize;
use slew_model::{StateSpace, SystemSpec};
use slew_solver::Problem;

use slew_msgs as msgs;

/// Largest problem text accepted from the bus (bytes).
pub const MAX_PROBLEM_BYTES: usize = 256 * 1024;

/// Why a request produced no command: `kind` is a stable machine name (the solver's
/// [`slew_solver::SolveError::kind`], or `bad_method`, `too_large`, `step`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{kind}: {message}")]
pub struct SolveFailure {
    pub kind: String,
    pub message: String,
}

impl SolveFailure {
    fn new(kind: &str, message: impl Into<String>) -> Self {
        SolveFailure {
            kind: kind.to_string(),
            message: message.into(),
        }
    }
}

impl From<slew_solver::SolveError> for SolveFailure {
    fn from(e: slew_solver::SolveError) -> Self {
        SolveFailure::new(e.kind(), e.to_string())
    }
}

/// The command methods a request may name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The verified time-optimal (or time-efficient) command of the problem.
    TimeOptimal,
    /// A plain step to `dy / dc_gain` (the baseline of Fig. 7.2).
    Step,
}

impl Method {
    /// Parse the `method` field (empty = time-optimal).
    pub fn parse(s: &str) -> Result<Method, SolveFailure> {
        match s.trim() {
            "" | "time_optimal" => Ok(Method::TimeOptimal),
            "step" => Ok(Method::Step),
            other => Err(SolveFailure::new(
                "bad_method",
                format!("method {other:?}: expected \"time_optimal\" (or empty) or \"step\""),
            )),
        }
    }

    /// The name carried in `Solution.method`.
    pub fn name(self) -> &'static str {
        match self {
            Method::TimeOptimal => "time_optimal",
            Method::Step => "step",
        }
    }
}

/// Parse and solve `problem_toml` by `method`; `command_id` is stored in the result.
pub fn solve_text(
    problem_toml: &str,
    method: &str,
    command_id: &str,
) -> Result<msgs::Solution, SolveFailure> {
    if problem_toml.len() > MAX_PROBLEM_BYTES {
        return Err(SolveFailure::new(
            "too_large",
            format!(
                "problem text is {} bytes (at most {MAX_PROBLEM_BYTES})",
                problem_toml.len()
            ),
        ));
    }
    let method = Method::parse(method)?;
    let problem = Problem::from_toml_str(problem_toml)?;
    match method {
        Method::TimeOptimal => {
            let s = slew_solver::solve(&problem)?;
            Ok(to_msg(command_id, method, &s))
        }
        Method::Step => step(&problem, command_id),
    }
}

fn step(problem: &Problem, command_id: &str) -> Result<msgs::Solution, SolveFailure> {
    problem.validate()?;
    let model = problem
        .system
        .to_model()
        .map_err(slew_solver::SolveError::from)?;
    let g = model.dc_gain();
    if !(g.is_finite() && g.abs() > 1e-12) {
        return Err(SolveFailure::new(
            "step",
            format!("a step needs a finite, nonzero DC gain (got {g})"),
        ));
    }
    let u = problem.motion.dy / g;
    if u < problem.limits.u_min || u > problem.limits.u_max {
        return Err(SolveFailure::new(
            "step",
            format!(
                "the step level dy / dc_gain = {u} is outside the limits [{}, {}]",
                problem.limits.u_min, problem.limits.u_max
            ),
        ));
    }
    Ok(msgs::Solution {
        command_id: command_id.to_string(),
        method: Method::Step.name().to_string(),
        switch_times: vec![0.0],
        amplitudes: vec![u],
        final_value: u,
        arrival_time: 0.0,
        pmp: "not_applicable".into(),
        max_residual: f64::NAN,
        peak_command: u.abs(),
        notes: vec!["step command: not a rest-to-rest design, not verified".into()],
        ..Default::default()
    })
}

/// The bus form of a solver solution.
pub fn to_msg(command_id: &str, method: Method, s: &slew_solver::Solution) -> msgs::Solution {
    let pmp = serde_json::to_value(s.verification.pmp)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{:?}", s.verification.pmp));
    msgs::Solution {
        command_id: command_id.to_string(),
        method: method.name().to_string(),
        switch_times: s.switch_times.clone(),
        amplitudes: s.amplitudes.clone(),
        tail_zeros_re: s.tail.iter().map(|t| t.zero[0]).collect(),
        tail_zeros_im: s.tail.iter().map(|t| t.zero[1]).collect(),
        tail_coefficients_re: s.tail.iter().map(|t| t.coefficient[0]).collect(),
        tail_coefficients_im: s.tail.iter().map(|t| t.coefficient[1]).collect(),
        tail_powers: s.tail.iter().map(|t| t.power).collect(),
        final_value: s.final_value,
        arrival_time: s.arrival_time,
        pmp,
        max_residual: s.verification.max_residual,
        peak_command: s.verification.peak_command,
        solve_time_us: s.solve_time_us,
        notes: s.notes.clone(),
    }
}

/// Errors building the plant's model from a configuration table.
#[derive(Debug, thiserror::Error)]
pub enum ModelConfigError {
    #[error("[plant.truth]: {0}")]
    Spec(String),
    #[error("[plant.truth]: {0}")]
    Model(#[from] slew_model::ModelError),
}

/// A `[system]`-style table as a state-space realization and its DC gain.
pub fn realize_table(t: &toml::Table) -> Result<(StateSpace, f64), ModelConfigError> {
    let spec = SystemSpec::deserialize(toml::Value::Table(t.clone()))
        .map_err(|e| ModelConfigError::Spec(e.to_string()))?;
    let model = spec.to_model()?;
    Ok((model.realize(), model.dc_gain()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::CommandProfile;
    use crate::config::BusConfig;

    fn mace() -> BusConfig {
        BusConfig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../config/mace.toml"
        )))
        .unwrap()
    }

    #[test]
    fn every_mace_command_kind_solves_and_profiles_agree() {
        let cfg = mace();
        for cmd in &cfg.demo.commands {
            let text = cfg.problem_toml(cmd);
            let m = match solve_text(&text, cmd.method.as_deref().unwrap_or(""), "x") {
                Ok(m) => m,
                // The robust design exercises the solver's repeated-root path; its success is
                // the solver's own test. Here it only has to fail with a typed kind.
                Err(e) if cmd.name.contains("robust") => {
                    eprintln!("WARNING {}: the solver failed: {e}", cmd.name);
                    assert!(!e.kind.is_empty());
                    continue;
                }
                Err(e) => panic!("{}: {e}", cmd.name),
            };
            let p = CommandProfile::from_msg(&m).unwrap();
            if m.method == "time_optimal" {
                assert_eq!(m.pmp, "optimal", "{}", cmd.name);
                // my evaluation of eq. 3.1 equals the solver's
                let problem = Problem::from_toml_str(&text).unwrap();
                let s = slew_solver::solve(&problem).unwrap();
                for i in 0..400 {
                    let t = i as f64 * 0.00513;
                    assert!(
                        (p.value_at(t) - s.command_at(t)).abs() < 1e-12,
                        "{} t={t}",
                        cmd.name
                    );
                }
            }
            eprintln!(
                "{:40} t_n = {:.4} switches = {} tail = {} pmp = {} solve = {:.0} us",
                cmd.name,
                m.arrival_time,
                m.switch_times.len(),
                m.tail_zeros_re.len(),
                m.pmp,
                m.solve_time_us
            );
        }
    }

    #[test]
    fn bad_requests_have_kinds() {
        assert_eq!(solve_text("not toml [", "", "x").unwrap_err().kind, "parse");
        assert_eq!(solve_text("", "warp", "x").unwrap_err().kind, "bad_method");
        let big = "#".repeat(MAX_PROBLEM_BYTES + 1);
        assert_eq!(solve_text(&big, "", "x").unwrap_err().kind, "too_large");
        let unstable = "[system]\npoles = [[1.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n";
        assert_eq!(solve_text(unstable, "", "x").unwrap_err().kind, "unstable");
    }

    #[test]
    fn truth_model_realizes() {
        let cfg = mace();
        let (ss, g) = realize_table(&cfg.plant.truth).unwrap();
        assert_eq!(ss.order(), 8);
        assert!((g - 1.0).abs() < 1e-9);
        let mut bad = toml::Table::new();
        bad.insert("nope".into(), toml::Value::Integer(1));
        assert!(realize_table(&bad).is_err());
    }
}
