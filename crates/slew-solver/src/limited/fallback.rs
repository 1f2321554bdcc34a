//! `design.accept_not_optimal` for a rate limit, a fuel budget or deflection limits: when no
//! exact command passes its checks, the shortest admissible command of a fine grid.
//!
//! The grid LP's optimum at its horizon T_N moves the output by k*(T_N) >= |dy|; the command
//! scaled by |dy|/k* <= 1 makes exactly the move and stays admissible, since every limit is
//! linear in w and holds 0: the levels stay inside `[w_min, w_max]`, u = ∫w inside its
//! amplitude limits (rate), `∫|u|` below the budget (fuel), every output `G_j u` inside its
//! bound (deflection, where [`super::deflection::admissible_grid`] has already checked the
//! unscaled command at its true extrema). It is then checked as an exact answer is: simulated
//! on the plant (rest to rest) and every limit at its true extrema. Its arrival T_N is an upper
//! bound on the optimum, the command without the extra limit a lower one; both are in a note,
//! and the PMP status is `not_applicable` (the command is not bang-bang).

use std::time::Instant;

use super::{
    deflection, finish, grid, pulse_train_solution, rest_and_levels, Extra, GridCommand, Posed,
};
use crate::{PmpStatus, Solution, SolveError};

/// Cells of the fallback grid: the finest rung of the deflection ladder, and fine enough that
/// the grid's arrival is within a fraction of a percent of the optimum on the shipped cases.
const CELLS: usize = 512;

/// The fallback command; `lower` is the arrival without the extra limit (0 if unknown), `why`
/// what the exact solve reported. Its residual is checked in w before the command is finished
/// (a rate limit's residual is reported times the rate, in u's units, afterwards).
pub(super) fn grid_command(
    posed: &Posed,
    lower: f64,
    why: &str,
    start: Instant,
) -> Result<Solution, SolveError> {
    let refused = |what: String| {
        SolveError::NoSolution(format!(
            "{why}; design.accept_not_optimal: the {CELLS}-cell grid command {what}"
        ))
    };
    // the horizon to 1e-3 of a cell (2e-6 of it): the bisection's last digits buy nothing here
    let tol = grid::Tolerance::Start;
    let cmd = match posed.extra {
        Extra::Deflection { .. } => deflection::admissible_grid(posed.clone(), CELLS, lower, tol),
        Extra::Rate { .. } | Extra::Fuel { .. } => {
            grid::Grid::new(posed).min_horizon(CELLS, (lower, None), tol)
        }
    }
    .map_err(|e| refused(format!("was not found: {e}")))?;
    let (times, levels) = train(&cmd, posed.dy.abs() / cmd.moved, (posed.w_min, posed.w_max));
    let in_w = pulse_train_solution(posed, times, &levels, start);
    rest_and_levels(posed, &in_w).map_err(refused)?;
    let sol = finish(posed, in_w, start);
    if !posed.within(&sol) {
        return Err(refused(match posed.extra {
            Extra::Fuel { budget } => format!(
                "spends {:.9} of a budget of {budget}",
                sol.fuel.unwrap_or(f64::NAN)
            ),
            Extra::Rate { .. } => "leaves the amplitude limits".into(),
            Extra::Deflection { .. } => "leaves a deflection bound".into(),
        }));
    }
    let mut sol = sol;
    sol.verification.pmp = PmpStatus::NotApplicable;
    let bracket = if lower > 0.0 {
        format!(
            "between {lower:.6} s (the command without the extra limit) and {:.6} s",
            sol.arrival_time
        )
    } else {
        format!("no later than {:.6} s", sol.arrival_time)
    };
    sol.notes.push(format!(
        "design.accept_not_optimal: no exact command passed its checks ({why}); this is the shortest command of the {CELLS}-cell grid LP, rest to rest and inside every limit at its true extrema, not proven optimal: the optimum arrives {bracket}"
    ));
    Ok(sol)
}

/// The switch times and levels of a grid command with every cell's w put inside `[lo, hi]`
/// (an interior-point LP meets its bounds to ~1e-9) and scaled by `scale`; neighbouring cells
/// of the same level are one segment.
fn train(cmd: &GridCommand, scale: f64, (lo, hi): (f64, f64)) -> (Vec<f64>, Vec<f64>) {
    let h = cmd.horizon / cmd.cells as f64;
    let mut times = vec![0.0];
    let mut levels: Vec<f64> = Vec::new();
    for (i, &w) in cmd.w.iter().enumerate() {
        let l = w.clamp(lo, hi) * scale;
        if levels.last() != Some(&l) {
            if i > 0 {
                times.push(i as f64 * h);
            }
            levels.push(l);
        }
    }
    times.push(cmd.horizon);
    (times, levels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::DesignModel;
    use crate::Problem;

    /// The fallback of the rigid body y'' = u (|u| <= 1, move `dy`) under `extra`, with its
    /// posed problem.
    fn rigid_fallback(dy: f64, rate: Option<f64>, fuel: Option<f64>) -> Solution {
        let mut p = Problem::from_toml_str(&format!(
            "[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = {dy}\n"
        ))
        .unwrap();
        p.limits.rate = rate;
        p.limits.fuel = fuel;
        let dm = DesignModel::new(&p).unwrap();
        let posed = super::super::pose(&dm, &p).unwrap();
        grid_command(&posed, 0.0, "forced", Instant::now()).unwrap()
    }

    /// Against the closed forms: the grid command arrives no sooner than the optimum and within
    /// 1e-4 of it (measured: 9.7e-6 for the trapezoid, 4.6e-6 for bang-coast-bang), rest to
    /// rest and inside every limit.
    #[test]
    fn the_grid_command_of_a_rigid_body_is_admissible_and_near_the_closed_form() {
        // rate 4, dy 1: the trapezoid of ramps 1/4 s and holds h = (−3/4 + √(1/16 + 4))/2
        let h = 0.5 * (-0.75 + (0.0625f64 + 4.0).sqrt());
        let fuel_a = 0.5; // fuel 1: pulses of 0.5 s, coast (1 − 0.25)/0.5 s
        for (s, optimum) in [
            (rigid_fallback(1.0, Some(4.0), None), 1.0 + 2.0 * h),
            (rigid_fallback(1.0, None, Some(1.0)), 2.0 * fuel_a + 1.5),
        ] {
            let t = s.arrival_time;
            assert!(
                t >= optimum * (1.0 - 1e-9) && t <= optimum * (1.0 + 1e-4),
                "{t} against {optimum}"
            );
            assert!(
                s.verification.max_residual < 1e-9,
                "{}",
                s.verification.max_residual
            );
            assert!(s.verification.peak_command <= 1.0 + 1e-12);
            assert!(s.slopes.iter().all(|r| r.abs() <= 4.0 * (1.0 + 1e-12)));
            assert!(s.fuel.is_none_or(|f| f <= 1.0 + 1e-12));
            assert_eq!(s.verification.pmp, PmpStatus::NotApplicable);
            assert!(s.notes.last().unwrap().contains("forced"));
        }
    }

    #[test]
    fn cells_of_one_level_are_one_segment_inside_the_limits_and_scaled() {
        let cmd = GridCommand {
            horizon: 4.0,
            cells: 4,
            w: vec![1.0, 1.0 + 1e-10, -1.0, 0.5],
            moved: 2.0,
        };
        let (t, l) = train(&cmd, 0.5, (-1.0, 1.0));
        assert_eq!(t, vec![0.0, 2.0, 3.0, 4.0]);
        assert_eq!(l, vec![0.5, -0.5, 0.25]);
    }
}
