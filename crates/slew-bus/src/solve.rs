//! The bridge to the designers: a problem file's text and a command kind in, a
//! `slew_interfaces/msg/Solution` out.
//!
//! Peer input: the text and the method come from the bus, so every failure is a typed
//! [`SolveFailure`] whose [`SolveFailure::kind`] is the stable `error_kind` of the response,
//! never a panic.

use std::time::Instant;

use slew_design::{AnalysisError, CommandKind, Designed};
use slew_solver::{Problem, SolveError};

use slew_msgs as msgs;

/// Largest problem text accepted from the bus (bytes).
pub const MAX_PROBLEM_BYTES: usize = 256 * 1024;

/// Why a request produced no command. [`SolveFailure::kind`] is the response's `error_kind`.
#[derive(Debug, thiserror::Error)]
pub enum SolveFailure {
    /// The problem text is longer than [`MAX_PROBLEM_BYTES`] (`too_large`).
    #[error("problem text is {bytes} bytes (at most {MAX_PROBLEM_BYTES})")]
    TooLarge { bytes: usize },
    /// The method names no command kind (`bad_method`).
    #[error("method {method:?}: {reason}; an empty method is time-optimal")]
    BadMethod {
        method: String,
        reason: AnalysisError,
    },
    /// The solver refused the problem or found no command (the solver's kind: `parse`,
    /// `model`, `limits`, `unstable`, `no_solution`, ...).
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A kind designed outside the solver (a shaper, a pulse) does not apply or failed (the
    /// design's kind: `not_applicable`, `shaping`, `model`, ...).
    #[error(transparent)]
    Design(AnalysisError),
    /// A plain step needs a finite, nonzero DC gain (`step`).
    #[error("a step needs a finite, nonzero DC gain (got {dc_gain})")]
    StepGain { dc_gain: f64 },
    /// The step level is outside the limits (`step`).
    #[error("the step level dy / dc_gain = {level} is outside the limits [{u_min}, {u_max}]")]
    StepLimits { level: f64, u_min: f64, u_max: f64 },
    /// An axis of a `sync = "arrival"` move cannot be made to arrive with the slowest (`sync`).
    #[error("sync = \"arrival\": {0}")]
    Sync(String),
    /// The command designed is one the playback would refuse (`unplayable`): answered as an
    /// error rather than sent, so a caller learns why before it asks for a Play.
    #[error("the {kind} command cannot be played: {reason}")]
    Unplayable {
        kind: String,
        reason: slew_command::CommandError,
    },
}

impl SolveFailure {
    /// The stable machine name sent as `error_kind`.
    pub fn kind(&self) -> &'static str {
        match self {
            SolveFailure::TooLarge { .. } => "too_large",
            SolveFailure::BadMethod { .. } => "bad_method",
            SolveFailure::Solve(e) => e.kind(),
            SolveFailure::Design(e) => e.kind(),
            SolveFailure::StepGain { .. } | SolveFailure::StepLimits { .. } => "step",
            SolveFailure::Sync(_) => "sync",
            SolveFailure::Unplayable { .. } => "unplayable",
        }
    }
}

impl From<AnalysisError> for SolveFailure {
    fn from(e: AnalysisError) -> Self {
        match e {
            AnalysisError::Solve(e) => SolveFailure::Solve(e),
            other => SolveFailure::Design(other),
        }
    }
}

/// The request's `method` as a command kind: empty means time-optimal, anything else is parsed
/// by [`CommandKind`]'s `FromStr` (the `slew solve --kind` names; it also takes the legacy
/// `time_optimal`).
pub fn parse_method(method: &str) -> Result<CommandKind, SolveFailure> {
    if method.trim().is_empty() {
        return Ok(CommandKind::TimeOptimal);
    }
    method.parse().map_err(|reason| SolveFailure::BadMethod {
        method: method.to_string(),
        reason,
    })
}

/// Parse `problem_toml` and design its command of kind `method`; `command_id` is stored in the
/// result.
pub fn solve_text(
    problem_toml: &str,
    method: &str,
    command_id: &str,
) -> Result<msgs::Solution, SolveFailure> {
    let (problem, kind) = parse_request(problem_toml, method)?;
    solve(&problem, &kind, command_id)
}

/// The checks of [`solve_text`] before solving, in its order: the text's size, the method, the
/// problem text.
pub fn parse_request(
    problem_toml: &str,
    method: &str,
) -> Result<(Problem, CommandKind), SolveFailure> {
    if problem_toml.len() > MAX_PROBLEM_BYTES {
        return Err(SolveFailure::TooLarge {
            bytes: problem_toml.len(),
        });
    }
    let kind = parse_method(method)?;
    Ok((Problem::from_toml_str(problem_toml)?, kind))
}

/// The command of `kind` for `problem` as a Solution message. The time-optimal family is
/// solved by `slew_solver` (with its verification), a step is `dy / dc_gain` at t = 0, the
/// other kinds come from [`slew_design::design`].
pub fn solve(
    problem: &Problem,
    kind: &CommandKind,
    command_id: &str,
) -> Result<msgs::Solution, SolveFailure> {
    solve_near(problem, kind, command_id, None).map(|(s, _)| s)
}

/// [`solve`], the time-optimal family continued from `near` (the solver's answer of a
/// neighbouring problem of the same kind: [`slew_solver::solve_near`]); also returns the
/// solver's own answer (`None` for kinds it does not solve), a `near` for the next one.
pub fn solve_near(
    problem: &Problem,
    kind: &CommandKind,
    command_id: &str,
    near: Option<&slew_solver::Solution>,
) -> Result<(msgs::Solution, Option<slew_solver::Solution>), SolveFailure> {
    let by_solver = |p: &Problem| -> Result<_, SolveFailure> {
        let s = match near {
            Some(n) => slew_solver::solve_near(p, n)?,
            None => slew_solver::solve(p)?,
        };
        Ok((to_msg(command_id, kind, &s), Some(s)))
    };
    let (sol, own) = match kind {
        CommandKind::Step => (step(problem, command_id)?, None),
        CommandKind::TimeOptimal => by_solver(problem)?,
        _ => match slew_design::solver_problem(problem, kind)? {
            Some(p) => by_solver(&p)?,
            None => {
                let start = Instant::now();
                let d = slew_design::design(problem, kind)?;
                (designed_to_msg(command_id, &d, start), None)
            }
        },
    };
    // the playback's own check of a received command
    crate::command::from_msg(&sol).map_err(|reason| SolveFailure::Unplayable {
        kind: kind.to_string(),
        reason,
    })?;
    Ok((sol, own))
}

/// The commands of one move of several axes: `problems[i]` (problem-file text) designed as
/// `method`, command ids `<command_id>/<i>` (`command_id` for one problem). With `sync_arrival` the slowest axis (latest
/// `arrival_time`) keeps its command and every other axis is solved again at the limit scale
/// that makes it arrive at the same time ([`sync::scale_for_arrival`]; the scale is in its
/// notes). An error names the axis (its index) it is about.
pub fn solve_axes(
    problems: &[&str],
    method: &str,
    command_id: &str,
    sync_arrival: bool,
) -> Result<Vec<msgs::Solution>, (usize, SolveFailure)> {
    let parsed = problems
        .iter()
        .enumerate()
        .map(|(i, text)| parse_request(text, method).map_err(|e| (i, e)))
        .collect::<Result<Vec<_>, _>>()?;
    let id = |i: usize| {
        if problems.len() == 1 {
            command_id.to_string()
        } else {
            format!("{command_id}/{i}")
        }
    };
    let axes = solve_parsed_axes(&parsed, id, sync_arrival)?;
    Ok(axes.into_iter().map(|(_, s)| s).collect())
}

/// [`solve_axes`] of parsed problems, with each axis's limit scale (1 unless `sync_arrival`
/// slowed it): the problem with its limits times the scale is the one its command solves.
pub fn solve_parsed_axes(
    parsed: &[(Problem, CommandKind)],
    id: impl Fn(usize) -> String,
    sync_arrival: bool,
) -> Result<Vec<(f64, msgs::Solution)>, (usize, SolveFailure)> {
    // each axis's message, and the solver's own answer (a start for its re-solves)
    let (mut sols, owns): (Vec<_>, Vec<_>) = parsed
        .iter()
        .enumerate()
        .map(|(i, (p, kind))| {
            solve_near(p, kind, &id(i), None)
                .map(|(s, own)| ((1.0, s), own))
                .map_err(|e| (i, e))
        })
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    if !sync_arrival || sols.len() < 2 {
        return Ok(sols);
    }
    let target = sols
        .iter()
        .map(|s| s.1.arrival_time)
        .fold(f64::MIN, f64::max);
    for (i, (p, kind)) in parsed.iter().enumerate() {
        if sols[i].1.arrival_time == target {
            continue;
        }
        // each scale's solve continues from the one before (the limits move a little)
        let mut near = owns[i].clone();
        let at_scale = |scale: f64| {
            let (s, own) = solve_near(&scaled(p, scale), kind, &id(i), near.as_ref())?;
            near = own.or(near.take());
            Ok((s.arrival_time, s))
        };
        let (scale, mut s) = sync::scale_for_arrival(at_scale, target).map_err(|e| match e {
            sync::SyncError::Design(e) => (i, e),
            other => (i, SolveFailure::Sync(other.to_string())),
        })?;
        s.notes.push(format!(
            "sync = \"arrival\": limits scaled by {scale:.9} to arrive at {target:.9} s with the slowest axis"
        ));
        sols[i] = (scale, s);
    }
    Ok(sols)
}

/// `p` with both limits times `scale`.
pub fn scaled(p: &Problem, scale: f64) -> Problem {
    let mut q = p.clone();
    q.limits.u_min *= scale;
    q.limits.u_max *= scale;
    q
}

fn step(problem: &Problem, command_id: &str) -> Result<msgs::Solution, SolveFailure> {
    problem.validate()?;
    let model = problem.system.to_model().map_err(SolveError::from)?;
    let g = model.dc_gain();
    if !(g.is_finite() && g.abs() > 1e-12) {
        return Err(SolveFailure::StepGain { dc_gain: g });
    }
    let u = problem.motion.dy / g;
    let (u_min, u_max) = (problem.limits.u_min, problem.limits.u_max);
    if u < u_min || u > u_max {
        return Err(SolveFailure::StepLimits {
            level: u,
            u_min,
            u_max,
        });
    }
    Ok(msgs::Solution {
        command_id: command_id.to_string(),
        method: CommandKind::Step.to_string(),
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

/// The bus form of a solver solution (a rate-limited one as its ramps: polynomial pieces and
/// the step to the final level at t_n, see [`slew_solver::Solution::command`]).
pub fn to_msg(command_id: &str, kind: &CommandKind, s: &slew_solver::Solution) -> msgs::Solution {
    let pmp = serde_json::to_value(s.verification.pmp)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{:?}", s.verification.pmp));
    if !s.slopes.is_empty() {
        let mut m = command_to_msg(command_id, &kind.to_string(), &s.command());
        m.final_value = s.final_value;
        m.arrival_time = s.arrival_time;
        m.pmp = pmp;
        m.max_residual = s.verification.max_residual;
        m.peak_command = s.verification.peak_command;
        m.solve_time_us = s.solve_time_us;
        m.notes = s.notes.clone();
        return m;
    }
    with_tail(
        msgs::Solution {
            command_id: command_id.to_string(),
            method: kind.to_string(),
            switch_times: s.switch_times.clone(),
            amplitudes: s.amplitudes.clone(),
            final_value: s.final_value,
            arrival_time: s.arrival_time,
            pmp,
            max_residual: s.verification.max_residual,
            peak_command: s.verification.peak_command,
            solve_time_us: s.solve_time_us,
            notes: s.notes.clone(),
            ..Default::default()
        },
        &s.tail,
    )
}

/// `m` with the five tail arrays of `tail` (the message's tail convention: from t_n, the last
/// switch time).
fn with_tail(mut m: msgs::Solution, tail: &[slew_command::TailTerm]) -> msgs::Solution {
    m.tail_zeros_re = tail.iter().map(|t| t.zero[0]).collect();
    m.tail_zeros_im = tail.iter().map(|t| t.zero[1]).collect();
    m.tail_coefficients_re = tail.iter().map(|t| t.coefficient[0]).collect();
    m.tail_coefficients_im = tail.iter().map(|t| t.coefficient[1]).collect();
    m.tail_powers = tail.iter().map(|t| t.power).collect();
    m
}

/// The bus form of a command designed outside the solver: its steps (a zero step at t = 0
/// first when it has none there, as the message's switch times start at 0; a sampled
/// command's steps fall on multiples of its period), its polynomial pieces (a smooth move) and
/// its tail, if any (from the last switch time, the message's t_n: a zero step at the tail's
/// start is added when the steps end before it). Not verified by the PMP test (`pmp =
/// "not_applicable"`, no residual).
fn designed_to_msg(command_id: &str, d: &Designed, start: Instant) -> msgs::Solution {
    let c = &d.command;
    msgs::Solution {
        final_value: c.final_value(),
        arrival_time: d.move_time,
        pmp: "not_applicable".into(),
        max_residual: f64::NAN,
        peak_command: d.peak_command(),
        solve_time_us: start.elapsed().as_secs_f64() * 1e6,
        notes: d.notes.clone(),
        ..command_to_msg(command_id, &d.kind.to_string(), c)
    }
}

/// The steps, pieces and tail of a command in the message's layout (the other fields
/// default).
fn command_to_msg(command_id: &str, method: &str, c: &slew_command::Command) -> msgs::Solution {
    let mut steps: Vec<(f64, f64)> = c.steps.iter().map(|s| (s.time, s.amplitude)).collect();
    if steps.first().is_none_or(|s| s.0 != 0.0) {
        steps.insert(0, (0.0, 0.0));
    }
    if !c.tail.is_empty() && steps.last().is_some_and(|s| s.0 < c.tail_start) {
        steps.push((c.tail_start, 0.0));
    }
    let m = msgs::Solution {
        command_id: command_id.to_string(),
        method: method.to_string(),
        switch_times: steps.iter().map(|s| s.0).collect(),
        amplitudes: steps.iter().map(|s| s.1).collect(),
        piece_starts: c.pieces.iter().map(|p| p.start).collect(),
        piece_ends: c.pieces.iter().map(|p| p.end).collect(),
        piece_sizes: c
            .pieces
            .iter()
            .map(|p| p.coefficients.len() as u32)
            .collect(),
        piece_coefficients: c
            .pieces
            .iter()
            .flat_map(|p| p.coefficients.iter().copied())
            .collect(),
        ..Default::default()
    };
    with_tail(m, &c.tail)
}

pub mod sync;

#[cfg(test)]
mod tests;
