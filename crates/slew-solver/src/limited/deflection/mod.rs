//! Deflection limits: the time-optimal command that keeps internal outputs `y_j = G_j(s) u`
//! within `±max_j` at all times, during the move and after it (a state-constrained problem).
//!
//! Formulation: a fine-grid LP start refined exactly.
//!
//! 1. If the time-optimal command without the limits keeps every output inside its bound (at
//!    its true extrema, [`output`]), it is the answer, with its PMP proof.
//! 2. Else the grid LP of [`super::grid`] with each output's state at every cell edge
//!    ([`grid`]) gives the shortest horizon on N cells; its command shows the structure: bang
//!    arcs at the limits, touch points (isolated instants where |y_j| = max_j) and boundary
//!    arcs (|y_j| ≡ max_j, which for a zero-free G_j need the constant command
//!    `u = ±max_j/G_j(0)`, entered with y_j^{(i)} = 0 for i < its relative degree).
//! 3. Newton on the conditions of that structure ([`refine`]): the rest-to-rest rows
//!    (eqs. 3.16/3.36), `±y_j(s) = max_j` at each touch point s (a local maximum: by the
//!    envelope theorem its derivative in the durations is that of y_j at fixed s), and the
//!    entry conditions of each boundary arc, as many as there are durations.
//! 4. Checked: exact simulation of the plant (rest to rest), the levels inside the limits,
//!    every output at its true extrema over [0, ∞) (the switch times and the roots of y_j',
//!    [`output`]) inside its bound, the sensitivity of the arrival time to each active bound
//!    (loosening a bound must not slow the move: the sign of its multiplier), and the arrival
//!    no later than the grid command it started from. The PMP test of 6.2.2 does not apply to
//!    a state constraint: it reports `not_applicable` with that reason.
//!
//! Not supported (typed errors): with a rate limit or a fuel budget, with zeros that shape a
//! tail (give `design.zeros = "ignore"`), boundary arcs of an output with zeros.

mod grid;
mod output;
mod refine;

use std::time::Instant;

pub(crate) use grid::States;
pub(crate) use output::Output;
use output::Train;

use super::GridCommand;
use super::{finish, Extra, Posed};
use crate::design::DesignModel;
use crate::{DeflectionPeak, PmpStatus, Problem, Solution, SolveError};

/// Grids tried in turn.
const LADDER: [usize; 2] = [128, 512];

/// A bound is met when |y| <= max (1 + this).
pub(crate) const BOUND_TOLERANCE: f64 = 1e-9;

/// The outputs of `problem.limits.deflection` (unit scaled), checked, and the posed problem.
pub(crate) fn pose(dm: &DesignModel, problem: &Problem) -> Result<Posed, SolveError> {
    let limits = &problem.limits;
    if limits.rate.is_some() || limits.fuel.is_some() {
        return Err(SolveError::Design(
            "limits.deflection together with limits.rate or limits.fuel is not supported yet; give one of them".into(),
        ));
    }
    if !dm.zeros.is_empty() {
        return Err(SolveError::Design(
            "limits.deflection for a system whose zeros shape a tail is not supported yet; give design.zeros = \"ignore\" (a pulse train for the same poles and DC gain)".into(),
        ));
    }
    if problem.design.tail_settle.is_some() || problem.design.staircase {
        return Err(SolveError::Design(
            "limits.deflection: design.tail_settle and design.staircase do not apply".into(),
        ));
    }
    let cancelled: Vec<_> = dm.poles.iter().map(|p| (p.value, p.mult)).collect();
    let outputs = limits
        .deflection
        .iter()
        .enumerate()
        .map(|(j, d)| {
            let key = format!("limits.deflection[{j}].system");
            let model = d
                .system
                .to_model()
                .map_err(|e| SolveError::Design(format!("{key}: {e}")))?;
            Output::new(j, &model, d.max, &cancelled, (limits.u_min, limits.u_max))
                .map_err(|why| SolveError::Design(format!("{key} {why}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Posed {
        dm: dm.clone(),
        w_min: limits.u_min,
        w_max: limits.u_max,
        dy: problem.motion.dy,
        extra: Extra::Deflection { margin: 0.0 },
        outputs,
    })
}

/// The cell edges 0, h, …, T of a grid command.
pub(crate) fn edges(cmd: &GridCommand) -> Vec<f64> {
    let h = cmd.horizon / cmd.cells as f64;
    (0..=cmd.cells).map(|i| i as f64 * h).collect()
}

/// Every output must be left inside its bound by the move (checked in the caller's units,
/// before the solve scales them): y_j(∞) = lim s→0 s G_j(s) U(s) with U(s) ~ s^{r−1} near 0
/// (r the plant's rigid-body poles), so dy·K_j/K when G_j has as many rigid-body poles, else 0.
pub(crate) fn check_settled(problem: &Problem) -> Result<(), SolveError> {
    let dm = DesignModel::new(problem)?;
    for (j, d) in problem.limits.deflection.iter().enumerate() {
        let Ok(model) = d.system.to_model() else {
            continue; // named by `pose`
        };
        let settled = if model.rigid_body_poles() == dm.rigid {
            problem.motion.dy * model.dc_gain() / dm.dc_gain
        } else {
            0.0
        };
        if settled.abs() >= d.max {
            return Err(SolveError::Move(format!(
                "limits.deflection[{j}]: the move leaves this output at {settled:.6} (dy times its gain over the plant's), not inside ±{}; accepted bounds are larger than {:.6}",
                d.max,
                settled.abs()
            )));
        }
    }
    Ok(())
}

fn train(sol: &Solution) -> (Vec<f64>, f64) {
    (sol.levels(), sol.final_value)
}

/// The peak of every output under a pulse train solution.
pub(crate) fn peaks(outputs: &[Output], sol: &Solution) -> Vec<DeflectionPeak> {
    let (levels, u_final) = train(sol);
    let t = Train {
        times: &sol.switch_times,
        levels: &levels,
        u_final,
    };
    outputs
        .iter()
        .map(|o| {
            let p = o.peak(&t);
            DeflectionPeak {
                time: p.time,
                value: p.value,
                max: o.max,
            }
        })
        .collect()
}

/// Whether every output of a pulse train solution stays inside its bound.
pub(crate) fn within(outputs: &[Output], sol: &Solution) -> bool {
    peaks(outputs, sol)
        .iter()
        .all(|p| p.value.abs() <= p.max * (1.0 + BOUND_TOLERANCE))
}

/// Steps 2-4 of the module docs; `free` is the answer without the deflection limits.
pub(crate) fn solve(
    posed: &Posed,
    free: Result<Solution, SolveError>,
    start: Instant,
) -> Result<Solution, SolveError> {
    let lower = free.as_ref().map_or(0.0, |s| s.arrival_time);
    let mut failures = Vec::new();
    if let Err(e) = &free {
        failures.push(format!(
            "time-optimal command without the deflection limits: {e}"
        ));
    }
    let g = super::grid::Grid::new(posed);
    let mut bracket = (lower, None);
    for cells in LADDER {
        let cmd = g.min_horizon(cells, bracket, super::grid::Tolerance::Start)?;
        bracket = (lower, Some(cmd.horizon));
        let exact = match refine::solve(posed, &cmd) {
            Ok(x) => x,
            Err(why) => {
                failures.push(format!("{cells}-cell start: {why}"));
                continue;
            }
        };
        let mut sol = super::pulse_train_solution(posed, exact.times, &exact.levels, start);
        if let Err(why) = verify(posed, &sol, cmd.horizon) {
            failures.push(format!("{cells}-cell start: {why}"));
            continue;
        }
        sol.verification.pmp = PmpStatus::NotApplicable;
        sol.notes.push(format!(
            "PMP: not applicable (a deflection limit is a state constraint); {} active bound(s), each with a multiplier of the right sign (loosening it does not slow the move), arrival no later than the {cells}-cell grid LP command it started from",
            exact.active
        ));
        return Ok(finish(posed, sol, start));
    }
    Err(SolveError::NoSolution(failures.join("; ")))
}

/// The shortest grid command on `cells` cells that keeps every output inside its bound at its
/// true extrema: the edge bounds are tightened by 1.5× the largest relative bulge past a bound
/// and the LP solved again (at most 8 times). `lower` is a horizon known to be too short (0 if
/// none; each tightening's horizon is one for the next), `tol` the bisection's.
pub(crate) fn admissible_grid(
    mut posed: Posed,
    cells: usize,
    mut lower: f64,
    tol: super::grid::Tolerance,
) -> Result<GridCommand, SolveError> {
    let mut margin = 0.0;
    for _ in 0..8 {
        posed.extra = Extra::Deflection { margin };
        let cmd = super::grid::Grid::new(&posed).min_horizon(cells, (lower, None), tol)?;
        lower = cmd.horizon * (1.0 - 1e-9);
        let edges = edges(&cmd);
        let train = Train {
            times: &edges,
            levels: &cmd.w,
            u_final: posed.dm.final_level(posed.dy),
        };
        let bulge = posed
            .outputs
            .iter()
            .map(|o| o.peak(&train).value.abs() / o.max - 1.0)
            .fold(f64::NEG_INFINITY, f64::max);
        if bulge <= BOUND_TOLERANCE {
            return Ok(cmd);
        }
        margin += 1.5 * bulge;
    }
    Err(SolveError::NoSolution(format!(
        "no admissible {cells}-cell grid command: its outputs bulge past their bounds between the edges after 8 tightenings"
    )))
}

/// The checks of step 4 that do not need the structure: rest to rest, inside the amplitude
/// limits and every bound, no later than the grid start.
fn verify(posed: &Posed, sol: &Solution, grid_horizon: f64) -> Result<(), String> {
    super::rest_and_levels(posed, sol)?;
    for (o, p) in posed.outputs.iter().zip(peaks(&posed.outputs, sol)) {
        if p.value.abs() > o.max * (1.0 + BOUND_TOLERANCE) {
            return Err(format!(
                "output {} reaches {:.9} at t = {:.6} s, past its bound {}",
                o.index, p.value, p.time, o.max
            ));
        }
    }
    if sol.arrival_time > grid_horizon * (1.0 + 1e-6) {
        return Err(format!(
            "the grid command arrives sooner ({grid_horizon:.9} s < {:.9} s): a local optimum",
            sol.arrival_time
        ));
    }
    Ok(())
}
