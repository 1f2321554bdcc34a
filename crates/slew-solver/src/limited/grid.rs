//! The limited problem on a grid, as a linear program: the independent reference and the
//! start of the exact solve.
//!
//! For a horizon T on N cells of width h = T/N, w_i is constant on cell i, so for a rate
//! limit u is linear between the cell edges and bounded exactly by its values there. The
//! largest move k*(T) such a command makes rest to rest is an LP (the rows of eq. 3.16/3.36
//! are linear in the cell values and the move):
//!
//! ```text
//! max k  s.t.  Σ_i C_ri w_i = k·ρ_r            (every row r; ρ_r = rhs_r·sign(dy)/dy)
//!              w_min <= w_i <= w_max
//!  rate:       u_0 = 0, u_{i+1} = u_i + h w_i,  u_min <= u_i <= u_max
//!  fuel:       w_i = p_i − q_i,  p_i, q_i >= 0,  h Σ_i (p_i + q_i) <= budget
//! ```
//!
//! k*(T) grows with T (a command can always wait at rest first), so the shortest horizon
//! with k*(T) >= |dy| is found by bisection. Every grid command is admissible for the exact
//! problem: the grid's horizon is an upper bound on the exact optimum, and on grids that
//! nest (N, 2N, …) it can only shrink as N grows.

use slew_lp::{Accuracy, CscMatrix, SupportedConeT};

use super::{Extra, Posed};
use crate::constraints::Equations;
use crate::{Problem, SolveError};

/// The best command found on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridCommand {
    /// The shortest horizon found with a feasible grid command (s): an upper bound on the
    /// exact arrival time.
    pub horizon: f64,
    /// Number of cells.
    pub cells: usize,
    /// w on each cell, in time order (u for fuel; du/dt divided by the rate for a rate
    /// limit, in the solver's unit-scaled units): the LP's optimum at `horizon`, which moves
    /// the output by |dy| or, within the bisection's tolerance, slightly more.
    pub w: Vec<f64>,
}

/// How closely the bisection brackets the grid's horizon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Tolerance {
    /// To 1e-3 of a cell: a start for Newton.
    Start,
    /// To 1e-9 of the horizon: the reference.
    Reference,
}

/// The LP's constraint matrix as triplets, and its right-hand side.
#[derive(Default)]
struct Triplets {
    ri: Vec<usize>,
    ci: Vec<usize>,
    vv: Vec<f64>,
    b: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.ri.push(r);
            self.ci.push(c);
            self.vv.push(v);
        }
    }

    /// The inequality row `coef·x_col <= rhs`.
    fn bound(&mut self, row: &mut usize, col: usize, coef: f64, rhs: f64) {
        self.push(*row, col, coef);
        self.b.push(rhs);
        *row += 1;
    }
}

/// The grid LP of a posed problem.
pub(crate) struct Grid<'a> {
    posed: &'a Posed,
    eq: Equations,
}

impl<'a> Grid<'a> {
    pub fn new(posed: &'a Posed) -> Grid<'a> {
        Grid {
            posed,
            eq: Equations::new(&posed.dm, posed.dy),
        }
    }

    /// k*(T) and the cell values of its command (None when the LP fails).
    fn max_move(&self, horizon: f64, cells: usize) -> Option<(f64, Vec<f64>)> {
        let p = self.posed;
        let n = cells;
        let h = horizon / n as f64;
        let edges: Vec<f64> = (0..n).map(|i| horizon - i as f64 * h).collect();
        let m = self.eq.len();
        let fuel = matches!(p.extra, Extra::Fuel { .. });
        let rate = matches!(p.extra, Extra::Rate { .. });
        // Columns: w (or p then q for fuel), the nodes u_1..u_n for rate, then k.
        let nw = if fuel { 2 * n } else { n };
        let nu = if rate { n } else { 0 };
        let kcol = nw + nu;
        let nv = kcol + 1;
        let mut t = Triplets::default();
        let sign = p.dy.signum();
        for r in 0..m {
            let (coeff, _) = self.eq.cell_row(r, &edges);
            for (j, v) in coeff.into_iter().enumerate() {
                t.push(r, j, v);
                if fuel {
                    t.push(r, n + j, -v);
                }
            }
            t.push(r, kcol, -sign * self.eq.rows[r].rhs / p.dy);
            t.b.push(0.0);
        }
        let mut row = m;
        if rate {
            for i in 0..n {
                // u_{i+1} − u_i − h w_i = 0 (u_0 = 0)
                t.push(row, nw + i, 1.0);
                if i > 0 {
                    t.push(row, nw + i - 1, -1.0);
                }
                t.push(row, i, -h);
                t.b.push(0.0);
                row += 1;
            }
        }
        let zero_rows = row;
        match p.extra {
            Extra::Fuel { budget } => {
                for j in 0..n {
                    t.bound(&mut row, j, 1.0, p.w_max);
                    t.bound(&mut row, j, -1.0, 0.0);
                    t.bound(&mut row, n + j, 1.0, -p.w_min);
                    t.bound(&mut row, n + j, -1.0, 0.0);
                }
                for j in 0..2 * n {
                    t.push(row, j, h);
                }
                t.b.push(budget);
                row += 1;
            }
            Extra::Rate { u_min, u_max, .. } => {
                for j in 0..n {
                    t.bound(&mut row, j, 1.0, p.w_max);
                    t.bound(&mut row, j, -1.0, -p.w_min);
                    t.bound(&mut row, nw + j, 1.0, u_max);
                    t.bound(&mut row, nw + j, -1.0, -u_min);
                }
            }
        }
        t.bound(&mut row, kcol, -1.0, 0.0);
        let a = CscMatrix::new_from_triplets(row, nv, t.ri, t.ci, t.vv);
        let b = t.b;
        let mut q = vec![0.0; nv];
        q[kcol] = -1.0;
        let cones = [
            SupportedConeT::ZeroConeT(zero_rows),
            SupportedConeT::NonnegativeConeT(row - zero_rows),
        ];
        let s = slew_lp::solve(&q, &a, &b, &cones, Accuracy::Default).ok()?;
        let w = if fuel {
            (0..n).map(|j| s.x[j] - s.x[n + j]).collect()
        } else {
            s.x[..n].to_vec()
        };
        Some((s.x[kcol], w))
    }

    /// The shortest horizon on `cells` cells whose grid command makes the move, by bisection
    /// above `lower` (a known lower bound, 0 if none).
    pub fn min_horizon(
        &self,
        cells: usize,
        lower: f64,
        tol: Tolerance,
    ) -> Result<GridCommand, SolveError> {
        let target = self.posed.dy.abs();
        let (slow, _) = self.posed.dm.time_scales();
        let mut lo = lower.max(0.0);
        let mut hi = if lower > 0.0 { 1.25 * lower } else { slow };
        let mut best = None;
        for _ in 0..40 {
            match self.max_move(hi, cells) {
                Some((k, w)) if k >= target => {
                    best = Some(w);
                    break;
                }
                _ => {
                    lo = hi;
                    hi *= 2.0;
                }
            }
        }
        let Some(mut w) = best else {
            return Err(SolveError::NoSolution(format!(
                "no horizon up to {hi:.3e} s moves the output by {} under the limits{}",
                self.posed.dy,
                match self.posed.extra {
                    Extra::Fuel { budget } => format!(" (fuel budget {budget} in the solver's unit-scaled units: too small for this move)"),
                    Extra::Rate { .. } => String::new(),
                }
            )));
        };
        let stop = match tol {
            Tolerance::Start => 1e-3 * hi / cells as f64,
            Tolerance::Reference => 1e-9 * hi,
        };
        while hi - lo > stop {
            let mid = 0.5 * (lo + hi);
            match self.max_move(mid, cells) {
                Some((k, wm)) if k >= target => {
                    hi = mid;
                    w = wm;
                }
                _ => lo = mid,
            }
        }
        Ok(GridCommand {
            horizon: hi,
            cells,
            w,
        })
    }
}

/// The best command of a problem with `limits.rate` or `limits.fuel` on a grid of `cells`
/// cells (the reference the exact solve is tested against: its horizon is an upper bound on
/// the exact arrival time, within a few cells of it). Limits are scaled as in
/// [`crate::solve`]; `w` is in those units.
pub fn grid_optimum(problem: &Problem, cells: usize) -> Result<GridCommand, SolveError> {
    problem.validate()?;
    if problem.limits.rate.is_none() && problem.limits.fuel.is_none() {
        return Err(SolveError::Design(
            "grid_optimum needs limits.rate or limits.fuel".into(),
        ));
    }
    if cells < 4 {
        return Err(SolveError::Design(format!(
            "grid_optimum needs at least 4 cells, got {cells}"
        )));
    }
    let unit = crate::unit_scaled(problem);
    let dm = crate::design::DesignModel::new(&unit)?;
    let posed = super::pose(&dm, &unit)?;
    Grid::new(&posed).min_horizon(cells, 0.0, Tolerance::Reference)
}
