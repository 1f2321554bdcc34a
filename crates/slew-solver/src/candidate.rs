//! A Newton candidate made a [`Solution`] and checked: the command assembled in the
//! caller's form (eq. 3.1: switch times, amplitudes, tail terms), simulated on the user's
//! plant ([`check::simulate`]), tested by PMP ([`pmp::verify`]) and measured against the
//! limits at the tail's true extrema (3.38).

use std::time::Instant;

use num_complex::Complex64;

use crate::constraints::{amplitudes, Equations, Part};
use crate::design::DesignModel;
use crate::{check, elapsed_us, newton, pmp, switch_times, tail};
use crate::{Limits, PmpReport, PmpStatus, Problem, Solution, TailTerm, Verification};

/// A candidate's [`Solution`] (simulated), its PMP report and how far it leaves the limits.
pub(crate) fn check_candidate(
    dm: &DesignModel,
    eq: &Equations,
    cand: &newton::Candidate,
    problem: &Problem,
    start: Instant,
) -> (Solution, PmpReport, f64) {
    let (sol, tail_extrema) = assemble(dm, eq, cand, problem, start);
    let over = limit_violation(&cand.levels, tail_extrema, &problem.limits);
    // With a tail-length bound (5.7) the tail is not free inside the limits: its
    // transversality condition would need the bound's subgradient, so the test
    // applies to the pulse train and the final state the tail needs only.
    let tail = if problem.design.tail_settle.is_some() {
        &[][..]
    } else {
        &sol.tail[..]
    };
    let report = pmp::verify(
        &dm.poles_only,
        &cand.levels,
        &sol.switch_times,
        tail,
        eq.u_final,
        &problem.limits,
    );
    (sol, report, over)
}

/// The exact solve from `guess` ([`newton::refine`], no tail-length bound) if its candidate
/// is inside the limits (to [`LIMIT_TOLERANCE`]), PMP optimal and within 1e-6 of the move in
/// simulation: an answer as the LP ladder's must be; `None` otherwise. `start_name` names
/// the start in the debug log.
pub(crate) fn accepted_from(
    dm: &DesignModel,
    eq: &Equations,
    guess: &crate::initial::Guess,
    problem: &Problem,
    start: Instant,
    start_name: &str,
) -> Option<Solution> {
    let cand = newton::refine(eq, &problem.limits, None, guess)?;
    let (mut sol, report, over) = check_candidate(dm, eq, &cand, problem, start);
    tracing::debug!(start = start_name, t_n = sol.arrival_time, over, status = ?report.status, reason = %report.reason, "candidate");
    if over > LIMIT_TOLERANCE
        || report.status != PmpStatus::Optimal
        || sol.verification.max_residual > 1e-6 * problem.motion.dy.abs()
    {
        return None;
    }
    sol.verification.pmp = report.status;
    sol.solve_time_us = elapsed_us(start);
    Some(sol)
}

/// How far (in unit-scaled command units) a returned command may overshoot a limit: the
/// accuracy of the tail's extremum search, far below anything a servo resolves.
pub(crate) const LIMIT_TOLERANCE: f64 = 1e-6;

/// How far a command leaves `[u_min, u_max]`: the largest excess of a pulse-train
/// level or of the tail's true extrema `(hi, lo)` (3.38, found by [`tail::Tail::extrema`])
/// over the limits; 0 when inside.
fn limit_violation(levels: &[f64], (hi, lo): (f64, f64), limits: &Limits) -> f64 {
    levels
        .iter()
        .chain([hi, lo].iter())
        .map(|&u| (u - limits.u_max).max(limits.u_min - u))
        .fold(0.0, f64::max)
}

/// The verification of a command checked by simulation only (residual `max_residual`, peak
/// `peak_command`): `pmp` is `NotApplicable` until a PMP test sets it.
pub(crate) fn simulated(max_residual: f64, peak_command: f64) -> Verification {
    Verification {
        pmp: PmpStatus::NotApplicable,
        max_residual,
        peak_command,
    }
}

/// Builds the [`Solution`] of a candidate and runs the simulation check; also returns
/// the tail's true maximum and minimum.
fn assemble(
    dm: &DesignModel,
    eq: &Equations,
    cand: &newton::Candidate,
    problem: &Problem,
    start: Instant,
) -> (Solution, (f64, f64)) {
    let tn = cand.tau[0];
    let switch_times = switch_times(&cand.tau);
    let amps = amplitudes(&cand.levels, eq.u_final);
    let mut tail = Vec::new();
    let mut i = 0;
    while i < eq.tail.len() {
        let p = eq.tail[i];
        if p.zero.im > 0.0 {
            debug_assert_eq!(eq.tail[i + 1].part, Part::Im);
            let c = Complex64::new(cand.c[i], cand.c[i + 1]);
            tail.push(TailTerm {
                zero: [p.zero.re, p.zero.im],
                coefficient: [c.re, c.im],
                power: p.power as u32,
            });
            tail.push(TailTerm {
                zero: [p.zero.re, -p.zero.im],
                coefficient: [c.re, -c.im],
                power: p.power as u32,
            });
            i += 2;
        } else {
            tail.push(TailTerm {
                zero: [p.zero.re, 0.0],
                coefficient: [cand.c[i], 0.0],
                power: p.power as u32,
            });
            i += 1;
        }
    }
    let sim = check::simulate(
        &dm.plant,
        &switch_times,
        &amps,
        &tail,
        eq.u_final,
        problem.motion.dy,
    );
    // The true extremes of the tail, not the simulation's samples of it.
    let (hi, lo) = tail::Tail {
        params: &eq.tail,
        coeffs: &cand.c,
        u_final: eq.u_final,
    }
    .extrema();
    let levels_peak = cand.levels.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let peak = sim
        .peak_command
        .max(hi.abs())
        .max(lo.abs())
        .max(levels_peak);
    let mut notes = dm.notes.clone();
    if cand.residual > 1e-9 {
        notes.push(format!("constraint residual {:.1e}", cand.residual));
    }
    let sol = Solution {
        arrival_time: tn,
        switch_times,
        amplitudes: amps,
        tail,
        slopes: Vec::new(),
        fuel: None,
        deflection: Vec::new(),
        final_value: eq.u_final,
        verification: simulated(sim.max_residual, peak),
        notes,
        solve_time_us: elapsed_us(start),
    };
    (sol, (hi, lo))
}
