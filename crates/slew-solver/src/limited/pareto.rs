//! The trade between move time and fuel: the fuel-optimal command for a given move time, and
//! the curve of the shortest move time against the budget.
//!
//! The shortest arrival T*(F) under a budget F is continuous and strictly decreasing while the
//! budget binds, from T*(F_bb) = T₀ (the bang-bang command's fuel F_bb and arrival) towards
//! ∞ as F falls to the least fuel any command spends (|dy|/K with one rigid-body pole, where
//! K∫u dt = dy; 0 with more). So the least fuel that arrives by T_m is the budget F with
//! T*(F) = T_m, and the time-optimal command at that budget is the fuel-optimal command:
//! found by regula falsi (Illinois) on F, each step a [`crate::solve`] with that budget.

use serde::Serialize;

use crate::design::DesignModel;
use crate::{solve, Problem, Solution, SolveError};

/// One point of the curve: the budget, and the command's fuel and arrival (or why it failed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FuelPoint {
    pub budget: f64,
    pub fuel: Option<f64>,
    pub arrival_time: Option<f64>,
    pub switches: Option<usize>,
    pub error: Option<String>,
}

/// The problem without its budget, solved: the bang-bang time-optimal command, its fuel, and
/// the least fuel any command spends.
fn unbudgeted(problem: &Problem) -> Result<(Solution, f64, f64), SolveError> {
    let mut free = problem.clone();
    free.limits.fuel = None;
    free.design.move_time = None;
    if free.limits.rate.is_some() {
        return Err(SolveError::Design(
            "a fuel trade-off with a rate limit is not supported yet; remove limits.rate".into(),
        ));
    }
    let sol = solve(&free)?;
    let dm = DesignModel::new(&free)?;
    if dm.rigid == 0 {
        return Err(SolveError::Design(format!(
            "a fuel trade-off needs a command that ends at zero (a system with a rigid-body pole); this system holds u = dy/G(0) = {:.6} for ever",
            dm.final_level(free.motion.dy)
        )));
    }
    let durations: Vec<f64> = sol.switch_times.windows(2).map(|t| t[1] - t[0]).collect();
    let spent = super::fuel(&sol.levels(), &durations);
    Ok((sol, spent, super::least_fuel(&dm, free.motion.dy)))
}

fn with_budget(problem: &Problem, budget: f64) -> Problem {
    let mut p = problem.clone();
    p.limits.fuel = Some(budget);
    p.design.move_time = None;
    p
}

/// The command that arrives by `move_time` with the least fuel ∫|u| dt (a bang-off-bang
/// command; the time-optimal one when `move_time` is its arrival time). An error when no
/// command arrives that soon.
pub fn fuel_optimal(problem: &Problem, move_time: f64) -> Result<Solution, SolveError> {
    if !(move_time.is_finite() && move_time > 0.0) {
        return Err(SolveError::Design(format!(
            "design.move_time must be a finite time > 0 s, got {move_time}"
        )));
    }
    let (free, spent, least) = unbudgeted(problem)?;
    let t0 = free.arrival_time;
    if move_time < t0 * (1.0 - 1e-9) {
        return Err(SolveError::Move(format!(
            "design.move_time = {move_time} s is shorter than the time-optimal arrival {t0:.9} s: no command under these limits arrives sooner"
        )));
    }
    if move_time <= t0 * (1.0 + 1e-9) {
        let mut sol = free;
        sol.fuel = Some(spent);
        sol.notes
            .push("fuel-optimal at the time-optimal arrival: the bang-bang command".into());
        return Ok(sol);
    }
    let arrival = |budget: f64| -> Result<Solution, SolveError> {
        solve(&with_budget(problem, budget)).map_err(|e| {
            SolveError::NoSolution(format!("fuel-optimal search at a budget of {budget}: {e}"))
        })
    };
    // Bracket: T*(hi) <= move_time < T*(lo).
    let (mut hi, mut t_hi) = (spent, t0);
    let mut hi_sol = None;
    let mut lo = least + 0.5 * (spent - least);
    let mut lo_sol = arrival(lo)?;
    for _ in 0..40 {
        if lo_sol.arrival_time > move_time {
            break;
        }
        (hi, t_hi, hi_sol) = (lo, lo_sol.arrival_time, Some(lo_sol));
        lo = least + 0.5 * (lo - least);
        lo_sol = arrival(lo)?;
    }
    if lo_sol.arrival_time <= move_time {
        return Err(SolveError::NoSolution(format!(
            "no budget down to {lo} makes the move take {move_time} s"
        )));
    }
    // Illinois regula falsi on g(F) = T*(F) − move_time, in log T (closer to linear in F).
    let g = |t: f64| t.ln() - move_time.ln();
    let (mut g_lo, mut g_hi) = (g(lo_sol.arrival_time), g(t_hi));
    let mut side = 0i8;
    for _ in 0..60 {
        let f = hi - g_hi * (hi - lo) / (g_hi - g_lo);
        let s = arrival(f)?;
        let gf = g(s.arrival_time);
        if gf <= 0.0 {
            (hi, g_hi) = (f, gf);
            hi_sol = Some(s);
            if side == -1 {
                g_lo *= 0.5;
            }
            side = -1;
        } else {
            (lo, g_lo) = (f, gf);
            if side == 1 {
                g_hi *= 0.5;
            }
            side = 1;
        }
        if g_hi.abs() <= 1e-9 || (hi - lo) <= 1e-12 * hi {
            break;
        }
    }
    let mut sol = match hi_sol {
        Some(s) => s,
        None => arrival(hi)?,
    };
    sol.notes.push(format!(
        "fuel-optimal for a move time of {move_time} s: the time-optimal command of a budget of {hi:.9} (bang-bang: {spent:.9})"
    ));
    Ok(sol)
}

/// The shortest arrival at `points` budgets from the bang-bang command's fuel down to a tenth
/// of the way from the least fuel to it (geometrically spaced), in that order.
pub fn fuel_sweep(problem: &Problem, points: usize) -> Result<Vec<FuelPoint>, SolveError> {
    if !(2..=200).contains(&points) {
        return Err(SolveError::Design(format!(
            "a fuel sweep needs 2..=200 points, got {points}"
        )));
    }
    let (free, spent, least) = unbudgeted(problem)?;
    let mut out = vec![FuelPoint {
        budget: spent,
        fuel: Some(spent),
        arrival_time: Some(free.arrival_time),
        switches: Some(free.switch_times.len()),
        error: None,
    }];
    for k in 1..points {
        let q = 0.1f64.powf(k as f64 / (points - 1) as f64);
        let budget = least + q * (spent - least);
        out.push(match solve(&with_budget(problem, budget)) {
            Ok(s) => FuelPoint {
                budget,
                fuel: s.fuel,
                arrival_time: Some(s.arrival_time),
                switches: Some(s.switch_times.len()),
                error: None,
            },
            Err(e) => FuelPoint {
                budget,
                fuel: None,
                arrival_time: None,
                switches: None,
                error: Some(e.to_string()),
            },
        });
    }
    Ok(out)
}
