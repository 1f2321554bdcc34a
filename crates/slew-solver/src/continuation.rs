//! Continuation: the exact solve started from the answer of a neighbouring problem.
//!
//! Between two problems with the same model and limits and another move size (or slightly
//! other limits or model), the time-optimal command usually keeps its switch structure: the
//! same levels, switches a little earlier or later, a tail of the same shape. So the
//! neighbour's command, taken in the new problem's unit-scaled units, is a start for the
//! Newton solve on the KKT conditions ([`crate::newton::refine`]) that skips the start of a
//! cold solve (the costate search or the LP ladder: half to four fifths of its cost). The
//! tail limits the neighbour's tail touches (its extrema within [`TOUCHING`] of a limit)
//! seed the active set, as the LP's duals do on a cold start.
//!
//! A continued answer is accepted only as a cold one is: inside the limits at the tail's
//! true extrema, PMP optimal, simulation residual within 1e-6 of the move. Else the cold
//! solve runs, so [`crate::solve_near`] returns what [`crate::solve`] returns (the same
//! command to the Newton tolerance) and is never worse than it, only sometimes faster.

use num_complex::Complex64;

use crate::candidate::accepted_from;
use crate::constraints::{Equations, Part};
use crate::design::DesignModel;
use crate::initial::Guess;
use crate::{tail, Limits, Problem, Solution};

/// How close (relative to u_max − u_min) an extremum of the neighbour's tail must come to a
/// limit to count as touching it.
const TOUCHING: f64 = 1e-3;

/// Whether `problem` is solved by the path continuation applies to: the amplitude limits
/// alone (no rate, fuel or deflection limit, no staircase, no tail-length bound), and `near`
/// is a pulse train (no ramps) of finite numbers, its switch times rising from 0 (any other
/// `near`, such as a hand-edited one, is ignored: the cold solve answers).
pub(crate) fn applies(problem: &Problem, near: &Solution) -> bool {
    let l = &problem.limits;
    let t = &near.switch_times;
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    l.rate.is_none()
        && l.fuel.is_none()
        && l.deflection.is_empty()
        && !problem.design.staircase
        && problem.design.tail_settle.is_none()
        && near.slopes.is_empty()
        && t.len() >= 2
        && near.amplitudes.len() == t.len()
        && t[0] == 0.0
        && t.windows(2).all(|w| w[1] >= w[0])
        && t[t.len() - 1] > 0.0
        && finite(t)
        && finite(&near.amplitudes)
        && near.final_value.is_finite()
        && near
            .tail
            .iter()
            .all(|term| finite(&term.zero) && finite(&term.coefficient))
}

/// The start of the exact solve from `near` (in the caller's units, `scale` = the largest
/// limit magnitude of the problem): levels snapped to the unit limits (mirrored when the
/// move changes sign), the times before arrival, the tail coefficients of the zeros the
/// new model has (0 for others), and the tail limits the neighbour touches.
pub(crate) fn guess(
    near: &Solution,
    eq: &Equations,
    limits: &Limits,
    scale: f64,
    flip: bool,
) -> Guess {
    let sign = if flip { -1.0 } else { 1.0 };
    let snap = |l: f64| {
        if (l - limits.u_max).abs() <= (l - limits.u_min).abs() {
            limits.u_max
        } else {
            limits.u_min
        }
    };
    let n = near.switch_times.len() - 1;
    let mut acc = 0.0;
    let levels: Vec<f64> = near.amplitudes[..n]
        .iter()
        .map(|a| {
            acc += a;
            snap(sign * acc / scale)
        })
        .collect();
    let tn = near.switch_times[n];
    let tau: Vec<f64> = near.switch_times.iter().map(|t| tn - t).collect();
    let c: Vec<f64> = eq
        .tail
        .iter()
        .map(|p| {
            let term = near.tail.iter().find(|t| {
                let z = Complex64::new(t.zero[0], t.zero[1]);
                t.power as usize == p.power && (z - p.zero).norm() <= 1e-9 * p.zero.norm()
            });
            term.map_or(0.0, |t| {
                let v = match p.part {
                    Part::Re => t.coefficient[0],
                    Part::Im => t.coefficient[1],
                };
                sign * v / scale
            })
        })
        .collect();
    let u_final = sign * near.final_value / scale;
    let span = limits.u_max - limits.u_min;
    let t = tail::Tail {
        params: &eq.tail,
        coeffs: &c,
        u_final,
    };
    let mut active_tail = Vec::new();
    if !eq.tail.is_empty() {
        for (idx, (s, bound)) in [(1.0, limits.u_max), (-1.0, limits.u_min)]
            .into_iter()
            .enumerate()
        {
            let touching =
                |e: &tail::Extremum| e.sign == s && (e.value - bound).abs() <= TOUCHING * span;
            let margin = (bound - u_final).abs() * 0.5;
            for e in t.local_extrema_where(0.0, margin, &touching) {
                if touching(&e) {
                    active_tail.push((idx, e.tau, 1.0));
                }
            }
        }
    }
    Guess {
        levels,
        tau,
        c,
        active_tail,
    }
}

/// The continued solve of `problem` (unit scaled) from `near`; `None` when Newton does not
/// converge from it or its answer fails a check (the cold solve then runs).
pub(crate) fn solve(
    dm: &DesignModel,
    eq: &Equations,
    problem: &Problem,
    near: &Solution,
    scale: f64,
    start: std::time::Instant,
) -> Option<Solution> {
    let dy = problem.motion.dy;
    let flip = near.final_value * eq.u_final < 0.0
        || (near.final_value == 0.0 && near.amplitudes.first().is_some_and(|a| a * dy < 0.0));
    let g = guess(near, eq, &problem.limits, scale, flip);
    let mut sol = accepted_from(dm, eq, &g, problem, start, "continued")?;
    sol.notes
        .push("continued from a neighbouring problem's command".into());
    Some(sol)
}
