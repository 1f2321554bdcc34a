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
//! with k*(T) >= |dy| is found by regula falsi (Illinois) on k*(T) − |dy|. Every grid command is admissible for the exact
//! problem: the grid's horizon is an upper bound on the exact optimum, and on grids that
//! nest (N, 2N, …) it can only shrink as N grows.

use nalgebra::DMatrix;
use slew_lp::{Accuracy, CscMatrix, SupportedConeT};

use super::{deflection, Extra, Posed};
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
    /// The move that `w` makes, k*(horizon) >= |dy| (w·|dy|/moved makes exactly the move).
    pub moved: f64,
}

/// The largest fuel grid solved by the dense simplex (its matrix is dense: about 10 × 1026
/// at 512 cells); finer grids go to Clarabel.
const SIMPLEX_CELLS: usize = 512;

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
    /// k*(T) and the cell values of its command: for a fuel budget on grids of up to
    /// [`SIMPLEX_CELLS`] cells by the dense simplex from the previous horizon's basis (`warm`),
    /// else (or when the simplex refuses the rows) by Clarabel. (The rate LP's N node rows
    /// make the dense simplex slower than Clarabel: 5 ms against 2 ms at 128 cells.)
    fn max_move(
        &self,
        horizon: f64,
        cells: usize,
        warm: &mut Option<slew_lp::Vertex>,
    ) -> Option<(f64, Vec<f64>)> {
        if let Extra::Fuel { budget } = self.posed.extra {
            if cells <= SIMPLEX_CELLS {
                if let Some(r) = self.vertex(horizon, cells, budget, warm) {
                    return Some(r);
                }
            }
        }
        self.interior(horizon, cells)
    }

    /// The fuel LP for the dense simplex (A x = 0, bounds on x): columns p and q (w = p − q),
    /// the fuel spent z (row h Σ (p + q) − z = 0, z in [0, budget]), then k.
    fn vertex(
        &self,
        horizon: f64,
        n: usize,
        budget: f64,
        warm: &mut Option<slew_lp::Vertex>,
    ) -> Option<(f64, Vec<f64>)> {
        let p = self.posed;
        let h = horizon / n as f64;
        let edges: Vec<f64> = (0..n).map(|i| horizon - i as f64 * h).collect();
        let m = self.eq.len();
        let sign = p.dy.signum();
        let (zcol, kcol) = (2 * n, 2 * n + 1);
        let mut a = DMatrix::zeros(m + 1, kcol + 1);
        for r in 0..m {
            let (coeff, _) = self.eq.cell_row(r, &edges);
            for (j, v) in coeff.into_iter().enumerate() {
                a[(r, j)] = v;
                a[(r, n + j)] = -v;
            }
            a[(r, kcol)] = -sign * self.eq.rows[r].rhs / p.dy;
        }
        for j in 0..2 * n {
            a[(m, j)] = h;
        }
        a[(m, zcol)] = -1.0;
        let lo = vec![0.0; kcol + 1];
        let mut hi: Vec<f64> = (0..kcol + 1)
            .map(|j| if j < n { p.w_max } else { -p.w_min })
            .collect();
        hi[zcol] = budget;
        hi[kcol] = f64::INFINITY;
        let mut c = vec![0.0; kcol + 1];
        c[kcol] = 1.0;
        // a warm basis that went singular at this horizon: start again from x = 0
        let v = slew_lp::maximize(&a, &c, &lo, &hi, warm.as_ref())
            .or_else(|_| slew_lp::maximize(&a, &c, &lo, &hi, None))
            .ok()?;
        let w = (0..n).map(|j| v.x[j] - v.x[n + j]).collect();
        let k = v.x[kcol];
        *warm = Some(v);
        Some((k, w))
    }

    /// The LP of [`Self::max_move`] by Clarabel.
    fn interior(&self, horizon: f64, cells: usize) -> Option<(f64, Vec<f64>)> {
        let p = self.posed;
        let n = cells;
        let h = horizon / n as f64;
        let edges: Vec<f64> = (0..n).map(|i| horizon - i as f64 * h).collect();
        let m = self.eq.len();
        let fuel = matches!(p.extra, Extra::Fuel { .. });
        let rate = matches!(p.extra, Extra::Rate { .. });
        // Columns: w (or p then q for fuel), the nodes u_1..u_n for rate, the states of each
        // deflection output at the edges (and after the horizon), then k.
        let nw = if fuel { 2 * n } else { n };
        let nu = if rate { n } else { 0 };
        let states = deflection::States::new(&p.outputs, horizon, n, nw + nu);
        let kcol = nw + nu + states.columns();
        let nv = kcol + 1;
        let mut t = Triplets::default();
        // k scales the whole command, its final level u_final too
        let per_k = 1.0 / p.dy.abs();
        for r in 0..m {
            let (coeff, f_end) = self.eq.cell_row(r, &edges);
            for (j, v) in coeff.into_iter().enumerate() {
                t.push(r, j, v);
                if fuel {
                    t.push(r, n + j, -v);
                }
            }
            t.push(
                r,
                kcol,
                (f_end * self.eq.u_final - self.eq.rows[r].rhs) * per_k,
            );
            t.b.push(0.0);
        }
        let mut row = m;
        states.dynamics(
            &mut |r, c, v| t.push(row + r, c, v),
            kcol,
            self.eq.u_final * per_k,
        );
        for _ in 0..states.rows() {
            t.b.push(0.0);
            row += 1;
        }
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
            Extra::Deflection { margin } => {
                for j in 0..n {
                    t.bound(&mut row, j, 1.0, p.w_max);
                    t.bound(&mut row, j, -1.0, -p.w_min);
                }
                let first = row;
                states.bounds(&mut |r, c, v| t.push(first + r, c, v));
                for b in states.bound_rhs(margin) {
                    t.b.push(b);
                    row += 1;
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
        // Clarabel's defaults (1e-8): at 1e-7 the optimum's cells are too far from the levels
        // for the level sequence to be read (tried: 20 of 300 random rate-limited cases
        // unsolved and 3 local optima, against 2 and 0)
        let s = slew_lp::solve(&q, &a, &b, &cones, Accuracy::Default).ok()?;
        let w = if fuel {
            (0..n).map(|j| s.x[j] - s.x[n + j]).collect()
        } else {
            s.x[..n].to_vec()
        };
        Some((s.x[kcol], w))
    }

    /// Whether a command on `cells` cells of a horizon `horizon` makes the move.
    pub fn makes_move(&self, horizon: f64, cells: usize) -> bool {
        let target = self.posed.dy.abs();
        self.max_move(horizon, cells, &mut None)
            .is_some_and(|(k, _)| k >= target)
    }

    /// The shortest horizon on `cells` cells whose grid command makes the move, by bisection
    /// within `(lower, upper)`: a known lower bound (0 if none) and, if known, a horizon at
    /// which a grid command was found (a coarser grid's: the finer grid's optimum is below
    /// it up to the coarser cell width, above it never by more than the finer one's).
    pub fn min_horizon(
        &self,
        cells: usize,
        (lower, upper): (f64, Option<f64>),
        tol: Tolerance,
    ) -> Result<GridCommand, SolveError> {
        let target = self.posed.dy.abs();
        let (slow, _) = self.posed.dm.time_scales();
        let mut lo = lower.max(0.0);
        let mut hi = match upper {
            Some(u) => u * (1.0 + 1e-9),
            None if lower > 0.0 => 1.25 * lower,
            None => slow,
        };
        let mut best = None;
        let mut warm = None;
        // k at the ends of the bracket, when known (k*(0) = 0)
        let mut k_lo = (lo == 0.0).then_some(0.0);
        let mut k_hi = 0.0;
        for _ in 0..40 {
            match self.max_move(hi, cells, &mut warm) {
                Some((k, w)) if k >= target => {
                    best = Some(w);
                    k_hi = k;
                    break;
                }
                r => {
                    k_lo = r.map(|r| r.0);
                    lo = hi;
                    hi *= 2.0;
                }
            }
        }
        if let Some(u) = upper.filter(|_| best.is_some()) {
            // A finer grid nested in the coarser one: its optimum is within a few coarse
            // cells below the coarser horizon; try 16 of its own cells below as the bracket.
            let guess = u * (1.0 - 16.0 / cells as f64);
            if guess > lo {
                match self.max_move(guess, cells, &mut warm) {
                    Some((k, w)) if k >= target => {
                        hi = guess;
                        k_hi = k;
                        best = Some(w);
                    }
                    r => {
                        lo = guess;
                        k_lo = r.map(|r| r.0);
                    }
                }
            }
        }
        let Some(mut w) = best else {
            return Err(SolveError::NoSolution(format!(
                "no horizon up to {hi:.3e} s moves the output by {} under the limits{}",
                self.posed.dy,
                match self.posed.extra {
                    Extra::Fuel { budget } => format!(" (fuel budget {budget} in the solver's unit-scaled units: too small for this move)"),
                    Extra::Rate { .. } | Extra::Deflection { .. } => String::new(),
                }
            )));
        };
        let stop = match tol {
            Tolerance::Start => 1e-3 * hi / cells as f64,
            Tolerance::Reference => 1e-9 * hi,
        };
        // Regula falsi (Illinois) on k*(T) − |dy| where both ends' k are known, else
        // bisection; every step shrinks the bracket by at least 5 %.
        let (mut scale_lo, mut scale_hi, mut side) = (1.0, 1.0, 0i8);
        while hi - lo > stop && k_hi - target > 1e-12 * target {
            let width = hi - lo;
            let t = match k_lo {
                Some(kl) => {
                    let (gl, gh) = ((kl - target) * scale_lo, (k_hi - target) * scale_hi);
                    (hi - gh * width / (gh - gl)).clamp(lo + 0.05 * width, hi - 0.05 * width)
                }
                None => lo + 0.5 * width,
            };
            match self.max_move(t, cells, &mut warm) {
                Some((k, wm)) if k >= target => {
                    (hi, k_hi, w) = (t, k, wm);
                    scale_hi = 1.0;
                    if side == 1 {
                        scale_lo *= 0.5;
                    }
                    side = 1;
                }
                r => {
                    (lo, k_lo) = (t, r.map(|r| r.0));
                    scale_lo = 1.0;
                    if side == -1 {
                        scale_hi *= 0.5;
                    }
                    side = -1;
                }
            }
        }
        Ok(GridCommand {
            horizon: hi,
            cells,
            w,
            moved: k_hi,
        })
    }
}

/// The best command of a problem with `limits.rate`, `limits.fuel` or `limits.deflection` on a
/// grid of `cells` cells (the reference the exact solve is tested against: its horizon is an
/// upper bound on the exact arrival time, within a few cells of it). For deflection limits the
/// LP bounds the outputs at the cell edges; the command is then checked at its true extrema
/// and the edge bounds tightened by what a cell bulged past them, until it is admissible.
/// Limits are scaled as in [`crate::solve`]; `w` is in those units.
pub fn grid_optimum(problem: &Problem, cells: usize) -> Result<GridCommand, SolveError> {
    problem.validate()?;
    let limits = &problem.limits;
    if limits.rate.is_none() && limits.fuel.is_none() && limits.deflection.is_empty() {
        return Err(SolveError::Design(
            "grid_optimum needs limits.rate, limits.fuel or limits.deflection".into(),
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
    if let Extra::Deflection { .. } = posed.extra {
        return deflection::admissible_grid(posed, cells, 0.0, Tolerance::Reference);
    }
    Grid::new(&posed).min_horizon(cells, (0.0, None), Tolerance::Reference)
}
