//! One entry point for every command kind: [`design`] turns a problem and a [`CommandKind`] into
//! a [`Designed`] command, slew's one [`Command`] (eq. 3.1: steps, polynomial pieces, tail).

use crate::{AnalysisError, CommandKind, Designed, MultiMode};
use slew_command::Command;
use slew_model::{Mode, Model};
use slew_shaping::{
    convolved, joint, rest_state, rigid_body_profile, shaped_move, shortest_sampled, smooth_move,
    MoveSpec, SampledPlant, Shaper, ShaperKind,
};
use slew_solver::{Design, Problem, Robust, TailSettle, Zeros};

/// Largest sampled sequence searched.
const MAX_SAMPLES: usize = 20_000;

/// The flexible modes (upper half-plane poles) of a model.
pub fn flexible_modes(model: &Model) -> Vec<Mode> {
    model
        .poles
        .iter()
        .filter(|r| r.value.im > 0.0)
        .map(|r| Mode::from_pole(r.value))
        .collect()
}

/// The shaper of kind `shaper` for every flexible mode of `model`: the modes' constraints solved
/// together ([`MultiMode::Joint`], ZV/ZVD/ZVDD) or the single-mode shapers convolved (the EI and
/// UM families always). An error for a model without flexible modes.
pub fn shaper_for(
    model: &Model,
    shaper: ShaperKind,
    multi: MultiMode,
) -> Result<Shaper, AnalysisError> {
    let modes = flexible_modes(model);
    if modes.is_empty() {
        return Err(AnalysisError::NotApplicable {
            kind: CommandKind::Shaper { shaper, multi }.to_string(),
            reason: "the model has no flexible (complex) modes".into(),
        });
    }
    Ok(match (multi, shaper.cancellation_order()) {
        (MultiMode::Joint, Some(order))
            if !matches!(shaper, ShaperKind::UmZv | ShaperKind::UmZvd) =>
        {
            joint(&modes, order)?
        }
        _ => convolved(shaper, &modes)?,
    })
}

fn move_spec(problem: &Problem, model: &Model) -> MoveSpec {
    MoveSpec {
        rigid_body_poles: model.rigid_body_poles(),
        dc_gain: model.dc_gain(),
        u_min: problem.limits.u_min,
        u_max: problem.limits.u_max,
        dy: problem.motion.dy,
    }
}

/// The problem `slew_solver::solve` is given for a kind of the time-optimal family
/// (`time-optimal`, `robust`, `tail:T`, `no-tail`, `staircase`: the problem's `[design]`
/// adjusted as [`design`] does), or `None` for a kind that `slew_shaping` designs.
pub fn solver_problem(
    problem: &Problem,
    kind: &CommandKind,
) -> Result<Option<Problem>, AnalysisError> {
    let model = problem.system.to_model()?;
    Ok(solver_design(problem, &model, kind)?.map(|design| Problem {
        design,
        ..problem.clone()
    }))
}

/// The `[design]` of [`solver_problem`].
fn solver_design(
    problem: &Problem,
    model: &Model,
    kind: &CommandKind,
) -> Result<Option<Design>, AnalysisError> {
    let not_applicable = |reason: &str| AnalysisError::NotApplicable {
        kind: kind.to_string(),
        reason: reason.to_string(),
    };
    let mut d = problem.design.clone();
    match *kind {
        CommandKind::TimeOptimal => {}
        CommandKind::Robust { modes } => {
            if modes != 0 || d.robust.is_empty() {
                let mut poles: Vec<_> = model
                    .poles
                    .iter()
                    .filter(|r| !r.is_origin() && r.value.im >= 0.0)
                    .collect();
                poles.sort_by(|a, b| a.value.norm().total_cmp(&b.value.norm()));
                if modes >> poles.len().min(31) != 0 && poles.len() < 32 {
                    return Err(not_applicable(&format!(
                        "the model has only {} non-rigid poles",
                        poles.len()
                    )));
                }
                d.robust = poles
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| modes == 0 || modes & (1 << i) != 0)
                    .map(|(_, r)| Robust {
                        pole: [r.value.re, r.value.im],
                        extra: 1,
                    })
                    .collect();
            }
        }
        CommandKind::TailLimited { time } => {
            if model.zeros.iter().all(|z| z.is_origin()) {
                return Err(not_applicable("the system has no zeros, so no tail"));
            }
            d.tail_settle = Some(TailSettle {
                time,
                fraction: 0.05,
            });
        }
        CommandKind::NoTail => {
            d.zeros = Zeros::Ignore;
            d.tail_settle = None;
        }
        CommandKind::Staircase => {
            d.staircase = true;
            d.tail_settle = None;
        }
        _ => return Ok(None),
    }
    Ok(Some(d))
}

/// Designs a command of `kind` for `problem`. The time-optimal family comes from
/// `slew_solver::solve` (with `[design]` adjusted for `robust`, `tail:T`, `no-tail`: see
/// [`solver_problem`]), the others from `slew_shaping`.
pub fn design(problem: &Problem, kind: &CommandKind) -> Result<Designed, AnalysisError> {
    let model = problem.system.to_model()?;
    if let Some(d) = solver_design(problem, &model, kind)? {
        return solve_with(problem, &d, *kind);
    }
    let spec = move_spec(problem, &model);
    let rbp = model.rigid_body_poles();
    let not_applicable = |reason: &str| AnalysisError::NotApplicable {
        kind: kind.to_string(),
        reason: reason.to_string(),
    };
    match *kind {
        CommandKind::Shaper { shaper, multi } => {
            let modes = flexible_modes(&model);
            let s = shaper_for(&model, shaper, multi)?;
            let mut notes = vec![format!(
                "{} shaper for {} mode(s): {} impulses, {:.6} s",
                shaper.name(),
                modes.len(),
                s.impulses().len(),
                s.duration()
            )];
            if model
                .poles
                .iter()
                .any(|p| p.value.im == 0.0 && !p.is_origin())
            {
                notes.push("real poles are not cancelled by a shaper".into());
            }
            if model.zeros.iter().any(|z| !z.is_origin()) {
                notes.push("zeros are ignored by a shaper".into());
            }
            Ok(Designed::from_command(
                *kind,
                shaped_move(&spec, &s)?,
                notes,
            ))
        }
        CommandKind::Step => {
            if rbp > 0 {
                return Err(not_applicable(
                    "a step never comes to rest on rigid-body poles; use pulse",
                ));
            }
            Ok(Designed::from_command(
                *kind,
                rigid_body_profile(&spec, 1.0)?,
                Vec::new(),
            ))
        }
        CommandKind::Pulse => {
            if rbp == 0 {
                return Err(not_applicable("no rigid-body poles; use step"));
            }
            Ok(Designed::from_command(
                *kind,
                rigid_body_profile(&spec, 1.0)?,
                Vec::new(),
            ))
        }
        CommandKind::Smooth { duration } => {
            let d = if duration > 0.0 {
                duration
            } else {
                let slowest = flexible_modes(&model)
                    .iter()
                    .map(|m| 2.0 / m.hz)
                    .fold(0.0, f64::max);
                if slowest > 0.0 {
                    slowest
                } else {
                    1.0
                }
            };
            Ok(Designed::from_command(
                *kind,
                smooth_move(&spec, d)?,
                vec![format!("minimum-jerk s-curve, duration >= {d:.4} s")],
            ))
        }
        CommandKind::Sampled { period } => sampled(problem, &model, period, *kind),
        CommandKind::Excite { signal } => {
            let hz: Vec<f64> = flexible_modes(&model).iter().map(|m| m.hz).collect();
            let (c, duration, note) =
                signal.command(&hz, problem.limits.u_min, problem.limits.u_max)?;
            let mut notes = vec![note];
            if rbp > 0 {
                notes.push(
                    "rigid-body poles: the output ends displaced by the integral of the excitation"
                        .into(),
                );
            }
            let mut d = Designed::from_command(*kind, c, notes);
            d.move_time = duration;
            Ok(d)
        }
        CommandKind::TimeOptimal
        | CommandKind::Robust { .. }
        | CommandKind::TailLimited { .. }
        | CommandKind::NoTail
        | CommandKind::Staircase => Err(not_applicable("designed by the solver")),
    }
}

fn sampled(
    problem: &Problem,
    model: &Model,
    period: f64,
    kind: CommandKind,
) -> Result<Designed, AnalysisError> {
    let ss = model.realize();
    let (x_final, u_final) = rest_state(
        &ss.a,
        &ss.b,
        &ss.c,
        ss.d,
        problem.motion.dy,
        model.rigid_body_poles() > 0,
    )?;
    let zoh = ss.zoh(period);
    let plant = SampledPlant {
        phi: zoh.phi.clone(),
        gamma: zoh.gamma.clone(),
        x_final: x_final.clone(),
        u_final,
    };
    let cmd = shortest_sampled(
        &plant,
        period,
        problem.limits.u_min,
        problem.limits.u_max,
        MAX_SAMPLES,
    )?;
    // Check on the continuous plant under the hold: the exact ZOH transition over each sample
    // (slew_model), then the state must be the rest state, so y stays at dy afterwards.
    let mut x = nalgebra::DVector::zeros(ss.order());
    for u in &cmd.samples {
        zoh.step(&mut x, *u);
    }
    let dy = problem.motion.dy;
    let miss = (&x - &x_final).amax() / dy.abs();
    if !(miss.is_finite() && miss < 1e-8) {
        return Err(AnalysisError::Verification(format!(
            "{kind}: the sampled command misses the rest state by {miss:.2e} of the move"
        )));
    }
    let c = Command::held(&cmd.samples, period, cmd.final_input);
    let mut d = Designed::from_command(
        kind,
        c,
        vec![format!(
            "{} samples at {} s reach rest on the continuous plant under the hold (state error {:.1e} of the move)",
            cmd.samples.len(),
            period,
            miss
        )],
    );
    d.move_time = cmd.duration();
    d.sample_period = Some(period);
    Ok(d)
}

/// The only place that calls the solver: `solve` with a replaced `[design]`.
fn solve_with(
    problem: &Problem,
    design: &Design,
    kind: CommandKind,
) -> Result<Designed, AnalysisError> {
    let mut p = problem.clone();
    p.design = design.clone();
    let sol = slew_solver::solve(&p)?;
    let exact = sol.command();
    let command = Command {
        pieces: exact.pieces,
        tail: exact.tail,
        tail_start: exact.tail_start,
        ..Command::from_steps(exact.steps)
    };
    Ok(Designed {
        kind,
        command,
        move_time: sol.arrival_time,
        sample_period: None,
        notes: sol.notes,
    })
}
