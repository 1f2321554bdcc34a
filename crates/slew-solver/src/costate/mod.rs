//! A start without the N-cell LP: a costate search in the spirit of Neustadt's
//! method, with as many unknowns as the constraint rows (the poles).
//!
//! In the t_n-referenced rows of [`crate::constraints`], a pulse train with levels
//! L_j on (τ_{j+1}, τ_j) (τ_0 = T, τ_n = 0) gives
//!
//! Σ_j a_j f_i(τ_j) = x_i + u_final f_i(0),  x = Σ_j L_j [f(τ_j) − f(τ_{j+1})] = ∫₀ᵀ u(τ) g(τ) dτ,
//!
//! with g = f', so the rows R = rhs (eqs. 3.16, 3.36) with a free tail say
//! x + D c = b, b = rhs − u_final f(0). A free tail is eliminated by costates in
//! the null space of Dᵀ (the transversality condition without contacts, end of
//! 6.2.2): λ = N μ. For a horizon T the largest move the limits allow is, by LP
//! duality on the reachable set,
//!
//! k*(T) = min { h_T(λ) = ∫₀ᵀ φ(λᵀg(τ)) dτ : λ = Nμ, λᵀb̂ = 1 },  φ(s) = max(u_max s, u_min s),
//!
//! with b̂ = b/|dy|. h_T is convex and, where the switching function q = λᵀg has
//! simple zeros, twice differentiable: its gradient is the reached point x of the
//! bang-bang command u = u_max where q > 0 (6.18: switches at the zeros of q) and
//! its Hessian Σ_j −a_j g(τ_j)g(τ_j)ᵀ/q'(τ_j) over the interior switches. The inner
//! problem is solved by iteratively reweighted least squares (majorising |s| by
//! s²/2|s₀| + |s₀|/2 on a grid) until the switch pattern settles, then by Newton's
//! method with a line search on the exact h_T. The horizon is found by Newton on
//! k*(T) = |dy| with dk*/dT = φ(q(T)) (envelope theorem). The switches and levels of
//! the result, and the tail c = D⁺(b − x), start the exact solve; a start that
//! misses (a tail outside the limits, a pair of zeros inside one grid cell) is
//! repaired there or rejected by the PMP test, and the LP start takes over.

mod inner;
mod support;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use slew_model::linalg::{self, lstsq};

use crate::constraints::{Equations, Row};
use crate::initial::Guess;
use crate::Limits;
use support::{Basis, Grid, Point};

/// The costate search on one set of constraint rows: the data of the dual problem of
/// the module docs.
struct Search<'a> {
    eq: &'a Equations,
    limits: Limits,
    /// m × d basis of null(Dᵀ) (`None` without a tail: the identity).
    n: Option<DMatrix<f64>>,
    /// b of the module docs and β = Nᵀb̂.
    b: DVector<f64>,
    beta: DVector<f64>,
    target: f64,
    /// Fastest pole modulus (rad/s), for the grid.
    fastest: f64,
    basis: Basis,
}

/// A start for [`crate::newton::refine`] from the costate search, or `None` when the
/// search does not converge (the LP start is the fallback).
///
/// Far below its answer the inner problem is ill-conditioned (k* is tiny: q nearly
/// vanishes on all of [0, T] with λᵀb̂ = 1) and far above it degenerate (q only grazes
/// zero), so the poles are added one at a time, slowest first: each stage starts from
/// the horizon and costate of the one before (the new rows' costates zero), where its
/// k* is a fair fraction of the move; the tail joins at the last stage.
pub(crate) fn guess(eq: &Equations, limits: &Limits, dy: f64) -> Option<Guess> {
    // checked before the stages, which would otherwise be spent for nothing
    if tail_meets_rows(eq) {
        return None;
    }
    let mut poles: Vec<Complex64> = Vec::new();
    for r in &eq.rows {
        if !poles.contains(&r.pole) {
            poles.push(r.pole);
        }
    }
    poles.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    let scale = |p: Complex64| {
        if p.im > 0.0 {
            0.2 * 2.0 * std::f64::consts::PI / p.im
        } else {
            1.0 / p.norm()
        }
    };
    let mut t = poles
        .iter()
        .find(|p| p.norm() > 0.0)
        .map_or(1.0, |&p| scale(p));
    let mut prev: Option<(Vec<Row>, DVector<f64>)> = None;
    // stages of 1, 2, 4, … poles: the later (faster) poles move the horizon less
    let mut s = 0;
    while s < poles.len() {
        s = (2 * s).clamp(1, poles.len());
        let last = s == poles.len();
        let rows: Vec<Row> = if last {
            eq.rows.clone()
        } else {
            eq.rows
                .iter()
                .copied()
                .filter(|r| poles[..s].contains(&r.pole))
                .collect()
        };
        let sub;
        let stage = if last {
            eq
        } else {
            sub = Equations {
                d: DMatrix::zeros(rows.len(), 0),
                rows: rows.clone(),
                tail: Vec::new(),
                u_final: eq.u_final,
            };
            &sub
        };
        // the previous costate on this stage's rows (zero on the new ones)
        let lambda0 = prev.as_ref().map(|(r0, l0)| {
            DVector::from_fn(rows.len(), |i, _| {
                r0.iter()
                    .position(|r| same_row(r, &rows[i]))
                    .map_or(0.0, |k| l0[k])
            })
        });
        // a stage only starts the next: k* to 1e-3 of the move is enough
        let tol = if last { 1e-11 } else { 1e-3 };
        let (horizon, lambda, guess) = search(stage, limits, dy, t, lambda0, tol)?;
        tracing::trace!(stage = s, horizon, "costate stage");
        if last {
            return Some(guess);
        }
        t = horizon;
        prev = Some((rows, lambda));
    }
    None
}

/// A tail with as many coefficients as there are rows meets them alone: null(Dᵀ) is {0},
/// the free-tail dual has no costate and the answer is set by the tail's limits (3.38),
/// which this search does not see.
fn tail_meets_rows(eq: &Equations) -> bool {
    eq.tail.len() >= eq.len()
}

fn same_row(a: &Row, b: &Row) -> bool {
    a.pole == b.pole && a.m == b.m && a.part == b.part
}

/// The costate search from horizon `t0` (and costate `lambda0` if given) until k* is
/// within `tol` of the move (relative): the horizon, the costate λ and the start.
fn search(
    eq: &Equations,
    limits: &Limits,
    dy: f64,
    t0: f64,
    lambda0: Option<DVector<f64>>,
    tol: f64,
) -> Option<(f64, DVector<f64>, Guess)> {
    let s = Search::new(eq, limits, dy)?;
    let mut t = t0;
    // the last horizon whose inner problem converged, and its costate
    let mut last: Option<(f64, DVector<f64>)> = None;
    let warm = lambda0
        .map(|l| s.to_mu(l))
        .filter(|m| m.dot(&s.beta).abs() > 0.0);
    let (mut lo, mut hi): (f64, f64) = (0.0, f64::INFINITY);
    // whether the last horizon's k* was more than 30 % from the move (unknown at first)
    let mut far = true;
    for _ in 0..60 {
        let grid = s.grid(t);
        // a new stage (or a cold start) begins with steps of reweighted least squares
        let (start, reg) = match (&last, &warm) {
            (Some((_, m)), _) => (m.clone(), 1e-3),
            (None, Some(m)) => (m.clone(), 1.0),
            (None, None) => (s.least_squares(&grid)?, 1.0),
        };
        // k* is stationary in μ: a costate to 10⁻⁶ gives k* to about 10⁻¹², one to 10⁻³
        // (enough for a horizon step while k* is far from the move) to about 10⁻⁶
        let inner = if far { 1e-3 } else { 1e-6 };
        let Some((m, p)) = s.newton(&grid, start, reg, inner) else {
            // Back halfway (in ln T) towards the last horizon that converged.
            let (good, _) = last.as_ref()?;
            t = (t * good).sqrt();
            if (t - good).abs() <= 1e-6 * good {
                return None;
            }
            continue;
        };
        let k = p.h;
        tracing::trace!(horizon = t, k, switches = p.tau.len(), "costate horizon");
        if (k - s.target).abs() <= tol * s.target {
            let lambda = s.lambda(&m);
            return Some((t, lambda, s.extract(p)));
        }
        // Near the answer, horizon and costate converge together.
        if (k / s.target - 1.0).abs() < 0.3 {
            if let Some((tj, mj, pj)) = s.joint(t, m.clone(), p.clone(), tol) {
                let lambda = s.lambda(&mj);
                return Some((tj, lambda, s.extract(pj)));
            }
        }
        far = (k / s.target - 1.0).abs() >= 0.3;
        if k < s.target {
            lo = lo.max(t);
        } else {
            hi = hi.min(t);
        }
        // Newton on ln k*(ln T): d ln k/d ln T = T φ(q(T))/k.
        let dk = p.q_start.max(0.0) * s.limits.u_max + p.q_start.min(0.0) * s.limits.u_min;
        let slope = t * dk / k.max(1e-300);
        let mut next = if slope > 1e-6 && k > 0.0 {
            t * ((s.target.ln() - k.ln()) / slope).clamp(-3.0, 3.0).exp()
        } else if k < s.target {
            4.0 * t
        } else {
            0.25 * t
        };
        if !(next > lo && next < hi) {
            next = if hi.is_finite() && lo > 0.0 {
                (lo * hi).sqrt()
            } else if hi.is_finite() {
                0.25 * hi
            } else {
                4.0 * lo
            };
        }
        if !next.is_finite() || next <= 0.0 || (next - t).abs() <= 1e-15 * t {
            return None;
        }
        last = Some((t, m));
        t = next;
    }
    None
}

impl<'a> Search<'a> {
    fn new(eq: &'a Equations, limits: &Limits, dy: f64) -> Option<Search<'a>> {
        let m = eq.len();
        let r = eq.tail.len();
        if m == 0 || tail_meets_rows(eq) || dy == 0.0 {
            return None;
        }
        let b = DVector::from_fn(m, |i, _| {
            eq.rows[i].rhs - eq.u_final * eq.row_derivatives(i, 0.0)[0]
        });
        // nalgebra's SVD panics on a NaN ("Singular value was NaN"): a model whose rows overflow
        // (found by fuzz_peer on a mutated problem) gets no costate start, not a panic
        if !(eq.d.iter().all(|x| x.is_finite()) && b.iter().all(|x| x.is_finite())) {
            return None;
        }
        let n = if r == 0 {
            None
        } else {
            // null(Dᵀ): the left singular vectors of D beyond its r columns.
            let mut d = DMatrix::zeros(m, m);
            d.view_mut((0, 0), (m, r)).copy_from(&eq.d);
            let u = linalg::svd(d, true, false)?.u?;
            Some(u.columns(r, m - r).into_owned())
        };
        let bhat = &b / dy.abs();
        let beta = match &n {
            Some(n) => n.transpose() * bhat,
            None => bhat,
        };
        if beta.norm() == 0.0 {
            return None;
        }
        let fastest = eq
            .rows
            .iter()
            .map(|row| row.pole.norm())
            .fold(0.0, f64::max);
        Some(Search {
            eq,
            limits: limits.clone(),
            n,
            b,
            beta,
            target: dy.abs(),
            fastest,
            basis: Basis::new(eq),
        })
    }

    fn d(&self) -> usize {
        self.n.as_ref().map_or(self.eq.len(), |n| n.ncols())
    }

    /// λ = Nμ.
    fn lambda(&self, mu: &DVector<f64>) -> DVector<f64> {
        match &self.n {
            Some(n) => n * mu,
            None => mu.clone(),
        }
    }

    /// Nᵀv: a vector on the rows in μ coordinates.
    fn to_mu(&self, v: DVector<f64>) -> DVector<f64> {
        match &self.n {
            Some(n) => n.transpose() * v,
            None => v,
        }
    }

    /// The start of the inner problem: the costate of least L² norm of q on the grid,
    /// min ½ μᵀGμ s.t. μᵀβ = 1 (G the Gram matrix of g̃), μ = G⁻¹β/(βᵀG⁻¹β).
    fn least_squares(&self, grid: &Grid) -> Option<DVector<f64>> {
        let gram = grid.g.transpose() * &grid.g;
        let y = gram.lu().solve(&self.beta)?;
        let s = self.beta.dot(&y);
        (s.abs() > 0.0).then(|| y / s)
    }

    /// The start: the command of `p` and the tail that completes its rows.
    fn extract(&self, p: Point) -> Guess {
        let r = self.eq.tail.len();
        let c = if r == 0 {
            Vec::new()
        } else {
            let rhs = &self.b - &p.x;
            lstsq(self.eq.d.clone(), &rhs, 1e-14)
                .map(|c| c.iter().copied().collect())
                .unwrap_or_else(|| vec![0.0; r])
        };
        Guess {
            levels: p.levels,
            tau: p.tau,
            c,
            active_tail: Vec::new(),
        }
    }
}
