//! A pulse train of w as a [`Solution`], and the first checks every limited answer gets (the
//! exact ones of the rate, fuel and deflection solves, and the grid command of [`super::fallback`]).

use std::time::Instant;

use super::Posed;
use crate::candidate::simulated;
use crate::constraints::amplitudes;
use crate::{check, elapsed_us, Solution};

/// A pulse train of w (switch times t_0..t_n, levels L_0..L_{n−1}, then the final level of w's
/// design model: 0 with rigid-body poles, as for every rate or fuel problem) as a
/// [`Solution`], simulated on the plant of w's design model (G, or G/s).
pub(crate) fn pulse_train_solution(
    posed: &Posed,
    switch_times: Vec<f64>,
    levels: &[f64],
    start: Instant,
) -> Solution {
    let u_final = posed.dm.final_level(posed.dy);
    let amps = amplitudes(levels, u_final);
    let sim = check::simulate(
        &posed.dm.plant,
        &switch_times,
        &amps,
        &[],
        u_final,
        posed.dy,
    );
    let peak = levels.iter().fold(u_final.abs(), |m, l| m.max(l.abs()));
    Solution {
        arrival_time: *switch_times.last().unwrap_or(&0.0),
        switch_times,
        amplitudes: amps,
        tail: Vec::new(),
        slopes: Vec::new(),
        fuel: None,
        deflection: Vec::new(),
        final_value: u_final,
        verification: simulated(sim.max_residual, peak),
        notes: posed.dm.notes.clone(),
        solve_time_us: elapsed_us(start),
    }
}

/// A solution in w (before [`super::finish`]) comes to rest at the move in simulation (residual
/// at most 1e-6 of |dy|, in w's units) and keeps every level inside `[w_min, w_max]` (to 1e-12
/// of the span); the reason when not.
pub(crate) fn rest_and_levels(posed: &Posed, sol: &Solution) -> Result<(), String> {
    if sol.verification.max_residual > 1e-6 * posed.dy.abs() {
        return Err(format!(
            "residual {:.3e} in simulation (> 1e-6 of |dy|)",
            sol.verification.max_residual
        ));
    }
    let span = posed.w_max - posed.w_min;
    match sol
        .levels()
        .into_iter()
        .find(|&l| l > posed.w_max + 1e-12 * span || l < posed.w_min - 1e-12 * span)
    {
        Some(l) => Err(format!("a level {l} outside the amplitude limits")),
        None => Ok(()),
    }
}
