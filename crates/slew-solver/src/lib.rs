//! Time-optimal rest-to-rest commands for SISO linear systems, after T. Tuttle,
//! *Creating Time-Optimal Commands for Linear Systems* (MIT, 1997).
//!
//! Given G(s), actuator limits `u_min < 0 < u_max` and a move `dy`, [`solve`]
//! returns the command of eq. 3.1 — a pulse train at the limits followed, for
//! systems with zeros, by a tail of exponentials at the zeros — that moves the
//! output from rest to rest in the least time, with its proof:
//!
//! 1. **Design model** ([`design`]): poles to cancel (with multiplicity, robust
//!    extras of 5.1.1), minimum-phase zeros for the tail (3.5), DC gain.
//! 2. **Constraints** ([`constraints`]): dynamics cancellation (3.16/3.17) and the
//!    boundary condition (3.36), referenced at t_n for conditioning.
//! 3. **Start**: a costate search on the dual of the minimum-time problem
//!    ([`costate`], as many unknowns as constraint rows, no LP) for problems without a
//!    tail-length bound; when its command fails a check, the discretised problem as an
//!    LP ([`initial`]: a dense simplex, then Clarabel on finer grids) finds the switch
//!    count and approximate times: no user guess either way. [`solve_near`] starts instead
//!    from a neighbouring problem's answer ([`continuation`]) where it leads to a checked one.
//! 4. **Solve** ([`newton`]): Newton on the optimality conditions, tail limits
//!    (3.38) and tail length (5.7) as active constraints, merged switches.
//! 5. **Verify**: PMP (6.2.2, [`pmp`]) and exact simulation ([`check`]).
//!
//! ```
//! let p = slew_solver::Problem::from_toml_str(r#"
//! [system]
//! num = [1.0]
//! den = [1.0, 0.0]
//! [limits]
//! u_min = -1.0
//! u_max = 1.0
//! [move]
//! dy = 0.5
//! "#).unwrap();
//! let s = slew_solver::solve(&p).unwrap();
//! assert!((s.arrival_time - 0.5).abs() < 1e-12); // thesis 4.1
//! ```

mod candidate;
pub mod check;
pub mod constraints;
mod continuation;
mod costate;
mod design;
mod error;
mod initial;
pub mod limited;
mod modal;
mod newton;
pub mod pmp;
mod problem;
mod solution;
mod staircase;
mod table;
mod tail;
mod transversality;

use std::time::Instant;

pub use error::SolveError;
pub use pmp::{PmpReport, PmpStatus};
pub use problem::{Deflection, Design, Limits, Move, Problem, Robust, TailSettle, Zeros};
pub use solution::{DeflectionPeak, Solution, TailTerm, Verification};

use candidate::{check_candidate, simulated, LIMIT_TOLERANCE};
use constraints::Equations;
use design::DesignModel;

/// LP grid sizes tried in turn; a finer grid resolves switches a coarse one merged.
/// The ladder starts at two to four cells per pole (a complex mode usually adds
/// two switches), so large systems skip grids too coarse to hold their switches.
const CELL_LADDER: [usize; 6] = [32, 64, 128, 256, 512, 1024];

/// Solves a problem: the time-optimal (or, with `tail_settle`, the tail-limited
/// time-efficient) command with its PMP and simulation checks.
///
/// The problem is solved with the limits scaled to a largest magnitude of 1 (the
/// command and the output of a linear system scale together), so tolerances
/// mean the same whether the command is in degrees or radians.
pub fn solve(problem: &Problem) -> Result<Solution, SolveError> {
    solve_from(problem, None)
}

/// [`solve`], started from `near`: the answer of a neighbouring problem (the same system and
/// limits with another move, or limits or a model a little different), whose switch structure
/// usually persists. Its command starts the exact solve in place of the costate or LP start
/// ([`continuation`]); the answer is checked as [`solve`]'s is (PMP, simulation, the limits at
/// the tail's true extrema) and noted as continued, and where the start does not lead to a
/// checked answer (another structure, or a problem of the rate, fuel, deflection, staircase
/// or tail-length paths, which this does not shorten) [`solve`] runs cold: the result is
/// [`solve`]'s either way, to the Newton tolerance.
///
/// ```
/// let toml = |dy: f64| format!("[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n\
///     [limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = {dy}\n");
/// let p = |dy| slew_solver::Problem::from_toml_str(&toml(dy)).unwrap();
/// let near = slew_solver::solve(&p(1.0)).unwrap();
/// let s = slew_solver::solve_near(&p(1.21), &near).unwrap();
/// assert!((s.arrival_time - 2.2).abs() < 1e-9); // bang-bang double integrator: 2·sqrt(dy)
/// ```
pub fn solve_near(problem: &Problem, near: &Solution) -> Result<Solution, SolveError> {
    solve_from(problem, Some(near))
}

/// [`solve`] or [`solve_near`].
fn solve_from(problem: &Problem, near: Option<&Solution>) -> Result<Solution, SolveError> {
    let start = Instant::now();
    problem.validate()?;
    if let Some(t) = problem.design.move_time {
        if problem.limits.fuel.is_some() {
            return Err(SolveError::Design(
                "design.move_time asks for the least fuel that arrives by then; limits.fuel would be a second budget: give one".into(),
            ));
        }
        let mut sol = limited::fuel_optimal(problem, t)?;
        sol.solve_time_us = elapsed_us(start);
        return Ok(sol);
    }
    if !problem.limits.deflection.is_empty() {
        limited::check_settled(problem)?;
    }
    let scale = problem.limits.u_max.max(-problem.limits.u_min);
    let near = near
        .filter(|n| continuation::applies(problem, n))
        .map(|n| (n, scale));
    if scale == 1.0 {
        return solve_unit(problem, start, near);
    }
    let unit = unit_scaled(problem);
    let mut sol = solve_unit(&unit, start, near).map_err(|e| match e {
        // Messages that quote the move or the limits quote the caller's units.
        SolveError::Move(_) => DesignModel::new(problem)
            .and_then(|dm| check_reachable(&dm, problem))
            .err()
            .unwrap_or(e),
        other => other,
    })?;
    // Back to the caller's units; levels at the limits become the limits exactly.
    let mut acc = 0.0;
    let mut prev = 0.0;
    for a in sol.amplitudes.iter_mut() {
        acc += *a;
        let level = if acc == unit.limits.u_max {
            problem.limits.u_max
        } else if acc == unit.limits.u_min {
            problem.limits.u_min
        } else {
            acc * scale
        };
        *a = level - prev;
        prev = level;
    }
    for t in sol.tail.iter_mut() {
        t.coefficient = [t.coefficient[0] * scale, t.coefficient[1] * scale];
    }
    for s in sol.slopes.iter_mut() {
        *s *= scale;
    }
    sol.fuel = sol.fuel.map(|f| f * scale);
    for d in sol.deflection.iter_mut() {
        d.value *= scale;
        d.max *= scale;
    }
    sol.final_value *= scale;
    sol.verification.max_residual *= scale;
    sol.verification.peak_command *= scale;
    sol.solve_time_us = elapsed_us(start);
    Ok(sol)
}

/// The problem with its limits scaled to a largest magnitude of 1, the move, the rate limit
/// and the fuel budget with them (all are linear in u).
pub(crate) fn unit_scaled(problem: &Problem) -> Problem {
    let scale = problem.limits.u_max.max(-problem.limits.u_min);
    let mut unit = problem.clone();
    unit.limits = Limits {
        u_min: problem.limits.u_min / scale,
        u_max: problem.limits.u_max / scale,
        rate: problem.limits.rate.map(|r| r / scale),
        fuel: problem.limits.fuel.map(|f| f / scale),
        deflection: problem
            .limits
            .deflection
            .iter()
            .map(|d| Deflection {
                system: d.system.clone(),
                max: d.max / scale,
            })
            .collect(),
    };
    unit.motion.dy = problem.motion.dy / scale;
    unit
}

/// dy/G(0) must lie strictly inside the limits for a system without rigid-body poles.
fn check_reachable(dm: &DesignModel, problem: &Problem) -> Result<(), SolveError> {
    let (limits, dy) = (problem.limits.clone(), problem.motion.dy);
    let u_final = dm.final_level(dy);
    if !(u_final > limits.u_min && u_final < limits.u_max) {
        return Err(SolveError::Move(format!(
            "dy = {dy} needs a steady command dy/G(0) = {u_final:.6}, outside the open range ({}, {}); accepted moves have |dy/G(0)| inside the limits",
            limits.u_min, limits.u_max
        )));
    }
    Ok(())
}

/// [`solve`] for limits already scaled, from `near` (a neighbour's answer in the caller's
/// units, and the scale of the limits) if given.
fn solve_unit(
    problem: &Problem,
    start: Instant,
    near: Option<(&Solution, f64)>,
) -> Result<Solution, SolveError> {
    if problem.design.sample_period.is_some() {
        return Err(SolveError::Design(
            "design.sample_period asks for a sampled command: it is designed by slew_design::design (`slew solve` does this), not by the continuous-time solver".into(),
        ));
    }
    let dm = DesignModel::new(problem)?;
    check_reachable(&dm, problem)?;
    if problem.limits.rate.is_some()
        || problem.limits.fuel.is_some()
        || !problem.limits.deflection.is_empty()
    {
        return limited::solve(&dm, problem, start);
    }
    if problem.design.staircase {
        return solve_staircase(&dm, problem, start);
    }
    solve_model(&dm, problem, start, near)
}

/// The time-optimal command of a design model under the amplitude limits of `problem` (unit
/// scaled), from a neighbour's answer `near` ([`continuation`], in the caller's units with
/// the limits' scale), else the costate start, else the LP ladder, checked by PMP and
/// simulation.
fn solve_model(
    dm: &DesignModel,
    problem: &Problem,
    start: Instant,
    near: Option<(&Solution, f64)>,
) -> Result<Solution, SolveError> {
    let limits = &problem.limits;
    let dy = problem.motion.dy;
    let eq = Equations::new(dm, dy);
    let settle = problem.design.tail_settle;
    let mut best: Option<(Solution, PmpReport)> = None;
    let mut hint = None;
    let mut failures = Vec::new();
    let continued =
        near.and_then(|(n, scale)| continuation::solve(dm, &eq, problem, n, scale, start));
    if let Some(sol) = continued.or_else(|| costate_start(dm, &eq, problem, start)) {
        return Ok(sol);
    }
    let first = 4 * dm.poles_only.order();
    let ladder: Vec<usize> = CELL_LADDER
        .iter()
        .copied()
        .filter(|&c| 2 * c > first)
        .take(5)
        .collect();
    // The first rung's LPs by the simplex (cheap); should its start fail, the ladder
    // runs again from the first rung with Clarabel's (central) LP solutions.
    let rungs = std::iter::once((ladder[0], true)).chain(ladder.iter().map(|&c| (c, false)));
    'ladder: for (cells, simplex) in rungs {
        let bracket = initial::Bracket { hint, simplex };
        let mut guess = match initial::guess(&eq, dm, limits, dy, cells, settle, bracket) {
            Ok(g) => g,
            Err(_) if simplex => continue,
            Err(e) => return Err(e),
        };
        hint = (!simplex).then_some(guess.tau[0]);
        let label = if simplex {
            format!("{cells}-cell simplex")
        } else {
            format!("{cells}-cell")
        };
        tracing::debug!(
            cells,
            elapsed_us = elapsed_us(start),
            switches = guess.levels.len() + 1,
            t_n = guess.tau[0],
            "LP start"
        );
        // A failed PMP test names where pulses are missing: insert them and solve on.
        for round in 0..=MAX_INSERTIONS {
            let cand = newton::refine(&eq, limits, settle, &guess);
            tracing::debug!(
                cells,
                round,
                elapsed_us = elapsed_us(start),
                converged = cand.is_some(),
                "Newton"
            );
            let Some(cand) = cand else {
                failures.push(format!(
                    "Newton did not converge from the {label} start (round {round})"
                ));
                continue 'ladder;
            };
            let (sol, report, over) = check_candidate(dm, &eq, &cand, problem, start);
            tracing::debug!(cells, round, switches = sol.switch_times.len(), t_n = sol.arrival_time, status = ?report.status, reason = %report.reason, "candidate");
            let ok = report.status == PmpStatus::Optimal
                && sol.verification.max_residual <= 1e-6 * dy.abs();
            if over > LIMIT_TOLERANCE {
                // never a candidate: a command outside the limits is not a solution
                failures.push(format!(
                    "{label} start, round {round}: the tail leaves the limits by {over:.3e}"
                ));
                continue 'ladder;
            }
            if ok {
                best = Some((sol, report));
                break 'ladder;
            }
            failures.push(format!(
                "{label} start, round {round}: t_n = {:.6}: {}",
                sol.arrival_time, report.reason
            ));
            let wrong = report.wrong_sign.clone();
            if best
                .as_ref()
                .is_none_or(|(b, _)| sol.arrival_time < b.arrival_time)
            {
                best = Some((sol, report));
            }
            if wrong.is_empty() {
                continue 'ladder;
            }
            guess = insert_pulses(&cand, &wrong, limits);
        }
    }
    let Some((mut sol, report)) = best else {
        return Err(SolveError::NoSolution(failures.join("; ")));
    };
    sol.verification.pmp = report.status;
    if sol.verification.max_residual > 1e-6 * dy.abs() {
        return Err(SolveError::NoSolution(format!(
            "best command leaves a residual of {:.3e} (> 1e-6 of |dy|) in simulation",
            sol.verification.max_residual
        )));
    }
    if report.status != PmpStatus::Optimal {
        if !problem.design.accept_not_optimal {
            return Err(SolveError::NotOptimal(failures.join("; ")));
        }
        sol.notes.push(format!("PMP: {}", report.reason));
    }
    sol.solve_time_us = elapsed_us(start);
    Ok(sol)
}

/// The solve from the costate start ([`costate`]) instead of the LP ladder: its answer is
/// returned only when it is inside the limits and passes the PMP test and the simulation
/// check, as an answer of the ladder must; else the ladder runs as if it had not been tried.
fn costate_start(
    dm: &DesignModel,
    eq: &Equations,
    problem: &Problem,
    start: Instant,
) -> Option<Solution> {
    if problem.design.tail_settle.is_some() {
        return None;
    }
    let (limits, dy) = (problem.limits.clone(), problem.motion.dy);
    let guess = costate::guess(eq, &limits, dy)?;
    tracing::debug!(
        elapsed_us = elapsed_us(start),
        switches = guess.levels.len() + 1,
        t_n = guess.tau[0],
        "costate start"
    );
    candidate::accepted_from(dm, eq, &guess, problem, start, "costate")
}

/// The positive staircase of 5.3 (see [`staircase`]), checked by simulation.
fn solve_staircase(
    dm: &DesignModel,
    problem: &Problem,
    start: Instant,
) -> Result<Solution, SolveError> {
    let dy = problem.motion.dy;
    let st = staircase::staircase(dm, dy)?;
    let tn = st.tau[0];
    let switch_times = switch_times(&st.tau);
    let sim = check::simulate(&dm.plant, &switch_times, &st.a, &[], dm.final_level(dy), dy);
    let mut acc = 0.0f64;
    let peak = st.a.iter().fold(0.0f64, |m, a| {
        acc += a;
        m.max(acc.abs())
    });
    if sim.max_residual > 1e-6 * dy.abs() {
        return Err(SolveError::NoSolution(format!(
            "staircase leaves a residual of {:.3e} in simulation",
            sim.max_residual
        )));
    }
    let mut notes = dm.notes.clone();
    notes.push(
        "positive staircase (5.3): steps of one sign, zeros not used; the PMP test does not apply"
            .into(),
    );
    Ok(Solution {
        arrival_time: tn,
        switch_times,
        amplitudes: st.a,
        tail: Vec::new(),
        slopes: Vec::new(),
        fuel: None,
        deflection: Vec::new(),
        final_value: dm.final_level(dy),
        verification: simulated(sim.max_residual, peak),
        notes,
        solve_time_us: elapsed_us(start),
    })
}

/// Rounds of PMP-guided pulse insertion per start.
const MAX_INSERTIONS: usize = 3;

/// A new start from a candidate with a pulse of the other level inserted on each
/// interval where the switching function had the wrong sign.
fn insert_pulses(
    cand: &newton::Candidate,
    wrong: &[(f64, f64)],
    limits: &Limits,
) -> initial::Guess {
    let tn = cand.tau[0];
    // Segments (level, start, end) in time.
    let mut segs: Vec<(f64, f64, f64)> = Vec::new();
    for (j, &l) in cand.levels.iter().enumerate() {
        segs.push((l, tn - cand.tau[j], tn - cand.tau[j + 1]));
    }
    for &(a, b) in wrong {
        let Some(k) = segs.iter().position(|s| a >= s.1 && b <= s.2) else {
            continue;
        };
        let (l, s0, s1) = segs[k];
        let other = if l == limits.u_max {
            limits.u_min
        } else {
            limits.u_max
        };
        let (a, b) = (a.max(s0 + 1e-9 * tn), b.min(s1 - 1e-9 * tn));
        if b <= a {
            continue;
        }
        segs.splice(k..=k, [(l, s0, a), (other, a, b), (l, b, s1)]);
    }
    let levels: Vec<f64> = segs.iter().map(|s| s.0).collect();
    let mut tau: Vec<f64> = segs.iter().map(|s| tn - s.1).collect();
    tau.push(0.0);
    initial::Guess {
        levels,
        tau,
        c: cand.c.clone(),
        active_tail: Vec::new(),
    }
}

/// Wall time since `start` (µs): `solve_time_us` and the debug log's `elapsed_us`.
fn elapsed_us(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e6
}

/// The switch times t_j = t_n − τ_j of the times τ_j before arrival (τ_0 = t_n, the last
/// τ = 0), with t_0 exactly 0.
fn switch_times(tau: &[f64]) -> Vec<f64> {
    let tn = tau[0];
    let mut t: Vec<f64> = tau.iter().map(|tau| tn - tau).collect();
    t[0] = 0.0;
    t
}
