//! Commands under the limits real machines have beside the amplitude (thesis 2.3.3, 5.3 and
//! ch. 8 name them as the next step): a rate limit `|du/dt| <= rate`, a fuel budget
//! `∫|u| dt <= fuel`, and deflection limits `|G_j(s) u| <= max_j` (a state constraint, in
//! [`deflection`], which shares the grid LP below and has its own exact refinement).
//!
//! Both are one problem: a three-level input `w(t) ∈ {w_min, 0, w_max}` on a design model,
//! switching at unknown times, with conditions linear in the segment durations `d_k`:
//!
//! - **fuel** (bang-off-bang): `w = u` on the design model of G; pulses at the limits
//!   separated by coasts, and `Σ_k |L_k| d_k = fuel` while the budget binds. A budget needs a
//!   command that ends at zero (rigid-body poles); a stable plant holds `dy/G(0)` for ever.
//! - **rate**: `w = du/dt` on G(s)/s, whose integrator state is u (its rows are those of
//!   eq. 3.16 for the poles of G plus one more rigid-body pole, and its boundary condition
//!   3.36 makes u end at `dy/G(0)`); `w = ±rate` on ramps and `w = 0` on holds, which sit at
//!   an amplitude limit: `u(start of hold) = Σ_{i<k} L_i d_i = u_max` (or `u_min`).
//!
//! 1. When the time-optimal command without the extra limit already meets it (the bang-bang
//!    command spends no more than the budget; the time-optimal command of G/s at ±rate stays
//!    inside the amplitude limits: the pure-rate case), that command is the answer, with its
//!    PMP proof.
//! 2. Else the problem on a grid is a linear program ([`grid`]): piecewise-constant w on N
//!    cells (so a piecewise-linear u for a rate limit, whose extrema are at the cell edges:
//!    the amplitude is bounded exactly), the shortest horizon by bisection. Every grid
//!    command is an admissible command, so the grid's horizon is an upper bound on the true
//!    optimum that shrinks as the grid is refined: the independent reference of the tests.
//! 3. The grid optimum gives the level sequence and approximate switch times
//!    ([`structure`]); Newton on the KKT conditions of `min t_n` subject to the rows and the
//!    side conditions ([`kkt`]) finds the switch times exactly.
//! 4. The answer is checked by exact simulation of the user's plant (G, or G/s driven by
//!    du/dt), the limits at their true extrema (every level; u at every ramp's end), the fuel
//!    by its exact integral, the multiplier of each binding side condition (the sign of an
//!    active inequality), and for bang-off-bang commands by the PMP test with the fuel
//!    budget's dead zone ([`deadzone`]); with amplitude holds (a state constraint on u) the
//!    PMP test reports `not_applicable` with the reason.
//! 5. When no exact command passes, a typed error names what failed at each rung; with
//!    `design.accept_not_optimal` the shortest admissible command of a fine grid instead
//!    ([`fallback`]), checked the same way and marked as not proven optimal.
//!
//! With zeros that shape a tail, a rate limit gives the pure-rate command (step 1: the tail
//! of du/dt at the zeros within ±rate by eq. 3.38, u's tail its integral, u inside the
//! amplitude limits at its true extremes). The fuel-optimal command for a given move time and
//! the time-fuel curve are in [`pareto`]. Not yet: a fuel budget with a tail, a rate limit
//! with a tail where the amplitude limit binds, a rate limit and a fuel budget together.

mod deadzone;
mod deflection;
mod fallback;
pub(crate) use deflection::check_settled;
pub(crate) use train::{pulse_train_solution, rest_and_levels};
pub mod grid;
mod kkt;
mod pareto;
mod structure;
#[cfg(test)]
mod tests;
mod train;

use std::time::Instant;

use num_complex::Complex64;
use slew_model::{Model, Root};

use crate::constraints::Equations;
use crate::design::{DesignModel, Rep};
use crate::{elapsed_us, solve_model, switch_times};
use crate::{Limits, PmpStatus, Problem, Solution, SolveError, TailTerm};

pub use grid::{grid_optimum, GridCommand};
pub use pareto::{fuel_optimal, fuel_sweep, FuelPoint};

/// A grid's horizon is an upper bound on the exact optimum (its command is admissible), up
/// to the LP's feasibility tolerance (Clarabel's 1e-8 on rows of order 1..100): relative.
const GRID_LP_TOLERANCE: f64 = 1e-6;

/// Grids tried in turn: a finer one resolves pulses, holds and coasts a coarser one merged.
const GRID_LADDER: [usize; 3] = [128, 512, 2048];

/// The extra limit of a problem, in the unit-scaled units of the solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Extra {
    /// `∫|u| <= budget`.
    Fuel { budget: f64 },
    /// `|du/dt| <= rate`, with the amplitude limits `[u_min, u_max]` of u.
    Rate { rate: f64, u_min: f64, u_max: f64 },
    /// `|y_j(t)| <= max_j` for the outputs of [`Posed::outputs`] (w = u); the grid LP bounds
    /// the edges by `max_j (1 − margin)`.
    Deflection { margin: f64 },
}

/// The problem in the input w: its design model, the limits of w and the extra limit.
#[derive(Clone)]
pub(crate) struct Posed {
    pub dm: DesignModel,
    pub w_min: f64,
    pub w_max: f64,
    /// The move in the units of w's problem (dy, or dy/rate for a rate limit solved with
    /// w = (du/dt)/rate in [−1, 1]).
    pub dy: f64,
    /// For a rate limit, the amplitude limits of u in those units; for fuel, the budget.
    pub extra: Extra,
    /// The deflection outputs (empty unless `extra` is [`Extra::Deflection`]).
    pub outputs: Vec<deflection::Output>,
}

/// Checks what the limited solver does not do (yet), then poses the problem in w.
pub(crate) fn pose(dm: &DesignModel, problem: &Problem) -> Result<Posed, SolveError> {
    let Limits {
        u_min,
        u_max,
        rate,
        fuel,
        ref deflection,
    } = problem.limits;
    if !deflection.is_empty() {
        return deflection::pose(dm, problem);
    }
    let unsupported = |what: &str| -> Result<Posed, SolveError> {
        Err(SolveError::Design(format!(
            "limits.rate / limits.fuel: {what}"
        )))
    };
    if !dm.zeros.is_empty() && rate.is_none() {
        return unsupported(
            "a fuel budget for a system whose zeros shape a tail is not supported yet; give design.zeros = \"ignore\" (a pulse train for the same poles and DC gain)",
        );
    }
    if problem.design.tail_settle.is_some() || problem.design.staircase {
        return unsupported("design.tail_settle and design.staircase do not apply");
    }
    match (rate, fuel) {
        (Some(_), Some(_)) => {
            unsupported("a rate limit and a fuel budget together are not supported yet; give one")
        }
        (None, Some(budget)) => {
            if dm.rigid == 0 {
                return Err(SolveError::Design(format!(
                    "limits.fuel: a fuel budget needs a command that ends at zero (a system with a rigid-body pole); this system holds u = dy/G(0) = {:.6} for ever",
                    dm.final_level(problem.motion.dy)
                )));
            }
            let least = least_fuel(dm, problem.motion.dy);
            if least > 0.0 && budget <= least * (1.0 + 1e-12) {
                return Err(SolveError::Move(format!(
                    "limits.fuel = {budget} is not more than the least any command spends on this move: with one rigid-body pole K∫u dt = dy, so ∫|u| dt >= |dy|/K = {least}"
                )));
            }
            Ok(Posed {
                dm: dm.clone(),
                w_min: u_min,
                w_max: u_max,
                dy: problem.motion.dy,
                extra: Extra::Fuel { budget },
                outputs: Vec::new(),
            })
        }
        (Some(rate), None) => Ok(Posed {
            dm: integrated(dm)?,
            w_min: -1.0,
            w_max: 1.0,
            dy: problem.motion.dy / rate,
            extra: Extra::Rate {
                rate,
                u_min: u_min / rate,
                u_max: u_max / rate,
            },
            outputs: Vec::new(),
        }),
        (None, None) => unreachable!("limited::pose is called with a rate or a fuel limit"),
    }
}

/// The design model of G(s)/s: one more rigid-body pole, the user's plant times 1/s (the
/// DC gain of the non-rigid part is unchanged).
fn integrated(dm: &DesignModel) -> Result<DesignModel, SolveError> {
    let origin = Complex64::new(0.0, 0.0);
    let mut aug = dm.clone();
    match aug.poles.iter_mut().find(|p| p.value == origin) {
        Some(p) => p.mult += 1,
        None => aug.poles.push(Rep {
            value: origin,
            mult: 1,
        }),
    }
    aug.rigid += 1;
    let mut all = Vec::new();
    for r in &aug.poles {
        all.push(Root::new(r.value, r.mult));
        if r.is_complex() {
            all.push(Root::new(r.value.conj(), r.mult));
        }
    }
    aug.poles_only = Model::from_roots(all, Vec::new(), 1.0)?;
    let mut plant_poles = dm.plant.poles.clone();
    match plant_poles.iter_mut().find(|r| r.is_origin()) {
        Some(r) => r.multiplicity += 1,
        None => plant_poles.push(Root::new(origin, 1)),
    }
    aug.plant = Model::new(plant_poles, dm.plant.zeros.clone(), dm.plant.gain)?;
    Ok(aug)
}

/// Solves a unit-scaled problem with a rate limit or a fuel budget.
pub(crate) fn solve(
    dm: &DesignModel,
    problem: &Problem,
    start: Instant,
) -> Result<Solution, SolveError> {
    let posed = pose(dm, problem)?;
    let mut w_problem = problem.clone();
    w_problem.limits = Limits::amplitude(posed.w_min, posed.w_max);
    w_problem.motion.dy = posed.dy;
    // the command without the extra limit must be the optimum (its arrival is the lower bound)
    w_problem.design.accept_not_optimal = false;
    // 1. Without the extra limit.
    let free = solve_model(&posed.dm, &w_problem, start, None);
    let mut lower = 0.0;
    if let Ok(sol) = &free {
        let out = finish(&posed, sol.clone(), start);
        if posed.within(&out) {
            let mut out = out;
            out.notes.push(posed.inactive_note());
            return Ok(out);
        }
        lower = sol.arrival_time;
    }
    let exact = match posed.extra {
        Extra::Deflection { .. } => deflection::solve(&posed, free, start),
        Extra::Rate { .. } | Extra::Fuel { .. } => ladder(&posed, free, lower, start),
    };
    match exact {
        Err(SolveError::NoSolution(why)) if problem.design.accept_not_optimal => {
            fallback::grid_command(&posed, lower, &why, start)
        }
        other => other,
    }
}

/// Steps 2-4 of the module docs for a rate limit or a fuel budget: the grid ladder, each rung's
/// structure refined exactly and checked; `lower` is the arrival without the extra limit.
fn ladder(
    posed: &Posed,
    free: Result<Solution, SolveError>,
    lower: f64,
    start: Instant,
) -> Result<Solution, SolveError> {
    if !posed.dm.zeros.is_empty() {
        return Err(SolveError::Design(
            "limits.rate: with zeros that shape a tail only the pure-rate command is supported yet (the time-optimal command of G(s)/s at ±rate, here outside the amplitude limits); give design.zeros = \"ignore\" for a pulse train with amplitude holds".into(),
        ));
    }
    // 2. The grid LP: structure and start.
    let mut failures = Vec::new();
    if let Err(e) = &free {
        failures.push(format!("time-optimal command without the extra limit: {e}"));
    }
    // Each rung brackets the next: the exact optimum is at most the coarser grid's horizon,
    // and a finer grid's is at least the exact one.
    let mut bracket = (lower, None);
    for (rung, cells) in GRID_LADDER.into_iter().enumerate() {
        let g = grid::Grid::new(posed);
        let cmd = g.min_horizon(cells, bracket, grid::Tolerance::Start)?;
        bracket = (lower, Some(cmd.horizon));
        let Some(segs) = structure::segments(&cmd, posed) else {
            failures.push(format!(
                "{cells}-cell grid: no level sequence read from its optimum"
            ));
            continue;
        };
        let cand = match kkt::refine(posed, segs) {
            Ok(cand) => cand,
            Err(why) => {
                failures.push(format!("{cells}-cell start: {why}"));
                continue;
            }
        };
        let mut sol = pulse_train_solution(posed, switch_times(&cand.tau), &cand.levels, start);
        let (pmp, note) = match verify(posed, &cand, &sol, cmd.horizon) {
            Ok(v) => v,
            Err(why) => {
                failures.push(format!("{cells}-cell start: {why}"));
                continue;
            }
        };
        // Without a PMP proof (amplitude holds), a command of the next finer grid that
        // makes the move a little sooner shows a local optimum (one LP at that horizon).
        if let Some(&finer) = GRID_LADDER
            .get(rung + 1)
            .filter(|_| pmp != PmpStatus::Optimal)
        {
            let sooner = sol.arrival_time * (1.0 - GRID_LP_TOLERANCE);
            if g.makes_move(sooner, finer) {
                failures.push(format!(
                    "{cells}-cell start: a local optimum, a {finer}-cell grid command arrives before {:.9} s",
                    sol.arrival_time
                ));
                continue;
            }
        }
        sol.verification.pmp = pmp;
        if !note.is_empty() {
            sol.notes.push(note);
        }
        return Ok(finish(posed, sol, start));
    }
    Err(SolveError::NoSolution(failures.join("; ")))
}

/// The tail of u = ∫ du/dt after t_n, from the tail of w = (du/dt)/rate: each term
/// c·τ^k/k!·e^{zτ} of w integrates to
///
/// `∫_0^τ s^k/k! e^{zs} ds = Σ_{j<=k} (−1)^{k−j} τ^j/j! e^{zτ}/z^{k−j+1} + (−1)^{k+1}/z^{k+1}`
///
/// (by parts, I_k = τ^k/k! e^{zτ}/z − I_{k−1}/z, I_0 = (e^{zτ} − 1)/z): the terms of u's tail
/// (merged by zero and power, times the rate) and the constant they add to u as τ → ∞ (the
/// zeros are stable, so the exponentials decay).
fn integrated_tail(tail: &[TailTerm], rate: f64) -> (Vec<TailTerm>, f64) {
    let mut out: Vec<TailTerm> = Vec::new();
    let mut settle = Complex64::new(0.0, 0.0);
    for t in tail {
        let (z, c, k) = (t.z(), t.c() * rate, t.power as i32);
        for j in 0..=k {
            let coef = c * (-1.0f64).powi(k - j) / z.powi(k - j + 1);
            match out
                .iter_mut()
                .find(|o| o.zero == t.zero && o.power == j as u32)
            {
                Some(o) => {
                    o.coefficient[0] += coef.re;
                    o.coefficient[1] += coef.im;
                }
                None => out.push(TailTerm {
                    zero: t.zero,
                    coefficient: [coef.re, coef.im],
                    power: j as u32,
                }),
            }
        }
        settle += c * (-1.0f64).powi(k + 1) / z.powi(k + 1);
    }
    (out, settle.re)
}

impl Posed {
    /// Whether a finished command meets the extra limit: its fuel within the budget, or u
    /// within the amplitude limits at its true extremes ([`slew_command::Command::range`]:
    /// exact on the ramps, refined on the tail).
    fn within(&self, sol: &Solution) -> bool {
        match self.extra {
            Extra::Fuel { budget } => sol.fuel.is_some_and(|f| f <= budget * (1.0 + 1e-12)),
            Extra::Rate { rate, u_min, u_max } => {
                let (lo, hi) = sol.command().range();
                let tol = 1e-9 * (u_max - u_min) * rate;
                hi <= u_max * rate + tol && lo >= u_min * rate - tol
            }
            Extra::Deflection { .. } => deflection::within(&self.outputs, sol),
        }
    }

    fn inactive_note(&self) -> String {
        match self.extra {
            Extra::Fuel { .. } => "fuel budget not binding: the time-optimal bang-bang command spends less".into(),
            Extra::Rate { .. } => "amplitude limits not reached: the pure-rate command (time-optimal for G(s)/s at ±rate)".into(),
            Extra::Deflection { .. } => "deflection limits not reached: the time-optimal command keeps every output inside its bound".into(),
        }
    }
}

/// The least fuel any command spends on the move, as the horizon grows: with one rigid-body
/// pole K ∫u dt = dy (eq. 3.36), so ∫|u| dt >= |dy|/K; with more, 0 (a slower move needs less).
pub(crate) fn least_fuel(dm: &DesignModel, dy: f64) -> f64 {
    if dm.rigid == 1 {
        dy.abs() / dm.dc_gain.abs()
    } else {
        0.0
    }
}

/// `Σ_k |L_k| d_k`: the fuel of a pulse train ending at zero.
pub(crate) fn fuel(levels: &[f64], durations: &[f64]) -> f64 {
    levels.iter().zip(durations).map(|(l, d)| l.abs() * d).sum()
}

/// u at the end of each segment for du/dt = L_k on segment k, u(0) = 0: the extrema of a
/// piecewise-linear u.
pub(crate) fn ramp_ends(levels: &[f64], durations: &[f64]) -> Vec<f64> {
    let mut u = 0.0;
    levels
        .iter()
        .zip(durations)
        .map(|(l, d)| {
            u += l * d;
            u
        })
        .collect()
}

/// The checks of step 4 on an exact candidate; the PMP status and a note on success.
fn verify(
    posed: &Posed,
    cand: &kkt::Exact,
    sol: &Solution,
    grid_horizon: f64,
) -> Result<(PmpStatus, String), String> {
    rest_and_levels(posed, sol)?;
    let finished = finish(posed, sol.clone(), Instant::now());
    if !posed.within(&finished) {
        return Err(match (posed.extra, finished.fuel) {
            (Extra::Fuel { budget }, Some(spent)) => {
                format!("spends {spent:.9} of a budget of {budget}")
            }
            _ => "u leaves the amplitude limits".into(),
        });
    }
    if let Some((k, nu)) = cand
        .side_multipliers
        .iter()
        .enumerate()
        .find(|(_, nu)| **nu < -1e-9)
    {
        return Err(format!(
            "side condition {k} binds with a multiplier of the wrong sign ({nu:.3e}): relaxing it would not shorten the move"
        ));
    }
    if cand.tau[0] > grid_horizon * (1.0 + GRID_LP_TOLERANCE) {
        return Err(format!(
            "a grid command arrives sooner ({grid_horizon:.9} s < {:.9} s): a local optimum",
            cand.tau[0]
        ));
    }
    let pinned = !cand.side_multipliers.is_empty() && matches!(posed.extra, Extra::Rate { .. });
    match posed.extra {
        Extra::Rate { .. } if pinned => Ok((
            PmpStatus::NotApplicable,
            "PMP: not applicable (u at an amplitude limit is a state constraint); the KKT conditions of the switch times hold with active-inequality multipliers, and no command of the grid LP it started from (nor, below 2048 cells, of the next finer grid) arrives sooner".into(),
        )),
        _ => {
            let nu = match posed.extra {
                Extra::Fuel { .. } => cand.side_multipliers.first().copied().unwrap_or(0.0),
                Extra::Rate { .. } | Extra::Deflection { .. } => 0.0,
            };
            match deadzone::verify(&Equations::new(&posed.dm, posed.dy), cand, nu) {
                Ok(()) => Ok((PmpStatus::Optimal, String::new())),
                Err(why) => Err(format!("PMP (dead zone): {why}")),
            }
        }
    }
}

/// From a solution in w to the caller's command: a fuel-limited pulse train with its fuel,
/// or a rate-limited command (ramps of slope `rate·w`, u at the limits on holds).
fn finish(posed: &Posed, mut sol: Solution, start: Instant) -> Solution {
    let durations: Vec<f64> = sol.switch_times.windows(2).map(|t| t[1] - t[0]).collect();
    let levels = sol.levels();
    match posed.extra {
        Extra::Fuel { .. } => {
            sol.fuel = Some(fuel(&levels, &durations));
        }
        Extra::Deflection { .. } => {
            sol.deflection = deflection::peaks(&posed.outputs, &sol);
        }
        Extra::Rate { rate, .. } => {
            let ends = ramp_ends(&levels, &durations);
            let (tail, settle) = integrated_tail(&sol.tail, rate);
            sol.slopes = levels.iter().map(|l| l * rate).collect();
            sol.amplitudes = vec![0.0; sol.switch_times.len()];
            sol.tail = tail;
            // u as t → ∞: dy/G(0), or 0 with rigid-body poles (the boundary rows of G(s)/s)
            sol.final_value = ends.last().copied().unwrap_or(0.0) * rate + settle;
            let (lo, hi) = sol.command().range();
            sol.verification.peak_command = hi.max(-lo);
            sol.verification.max_residual *= rate;
        }
    }
    sol.solve_time_us = elapsed_us(start);
    sol
}
