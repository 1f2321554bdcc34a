//! The support function h_T of the reachable set (see the parent module) and what its
//! Newton iterations need: the switching function on a grid, its zeros, the bang-bang
//! command they make, the reached point x = ∇h and the Hessian of h_T.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::Search;
use crate::constraints::{Equations, Part};

/// Grid points per period of the fastest pole (and at least [`MIN_CELLS`] cells).
const PER_PERIOD: f64 = 16.0;
const MIN_CELLS: usize = 32;
const MAX_CELLS: usize = 20_000;

/// The switching function on a grid of one horizon: g̃ = Nᵀg at τ_k = k·T/K.
pub(super) struct Grid {
    pub(super) horizon: f64,
    /// (K+1) × d.
    pub(super) g: DMatrix<f64>,
}

/// The bang-bang command of a costate and what the inner problem needs of it.
#[derive(Clone)]
pub(super) struct Point {
    /// Levels of the segments from τ = T down to 0.
    pub(super) levels: Vec<f64>,
    /// τ_0 = T > τ_1 > … > τ_n = 0.
    pub(super) tau: Vec<f64>,
    /// The reached point x (m rows).
    pub(super) x: DVector<f64>,
    /// h_T(λ) = λᵀx.
    pub(super) h: f64,
    /// ∇h = Nᵀx and the Hessian in μ.
    pub(super) grad: DVector<f64>,
    pub(super) hess: DMatrix<f64>,
    /// q(T): the switching function at t = 0.
    pub(super) q_start: f64,
}

/// The rows' functions f_i = part of τ^m e^{pτ} and their τ-derivatives, with one
/// exponential per distinct pole.
pub(super) struct Basis {
    pub(super) poles: Vec<Complex64>,
    /// (index into `poles`, m, imaginary part)
    pub(super) rows: Vec<(usize, usize, bool)>,
}

impl Basis {
    pub(super) fn new(eq: &Equations) -> Basis {
        let mut poles: Vec<Complex64> = Vec::new();
        let rows = eq
            .rows
            .iter()
            .map(|r| {
                let k = poles.iter().position(|&p| p == r.pole).unwrap_or_else(|| {
                    poles.push(r.pole);
                    poles.len() - 1
                });
                (k, r.m, r.part == Part::Im)
            })
            .collect();
        Basis { poles, rows }
    }

    /// The part of e·(τ^m, (τ^m)' + pτ^m, …): [f, f', f''] of a row from e = e^{pτ}.
    pub(super) fn row(&self, i: usize, e: Complex64, tau: f64) -> [f64; 3] {
        let (k, m, im) = self.rows[i];
        let p = self.poles[k];
        let z = if m == 0 {
            [e, e * p, e * p * p]
        } else {
            let mf = m as f64;
            let pw = |j: usize| if j > m { 0.0 } else { tau.powi((m - j) as i32) };
            let (p0, p1, p2) = (pw(0), mf * pw(1), mf * (mf - 1.0) * pw(2));
            [
                e * p0,
                e * (p * p0 + p1),
                e * (p * p * p0 + 2.0 * p * p1 + p2),
            ]
        };
        z.map(|z| if im { z.im } else { z.re })
    }

    /// [f, f', f''] of every row at τ. One exponential per run of rows of the same pole
    /// (the rows of a pole are consecutive), no allocation once `out` has its capacity.
    pub(super) fn eval(&self, tau: f64, out: &mut Vec<[f64; 3]>) {
        out.clear();
        let mut last: Option<(usize, Complex64)> = None;
        for i in 0..self.rows.len() {
            let k = self.rows[i].0;
            let e = match last {
                Some((lk, e)) if lk == k => e,
                _ => (self.poles[k] * tau).exp(),
            };
            last = Some((k, e));
            out.push(self.row(i, e, tau));
        }
    }
}

impl Search<'_> {
    pub(super) fn grid(&self, horizon: f64) -> Grid {
        let per = self.fastest * horizon / (2.0 * std::f64::consts::PI) * PER_PERIOD;
        let cells = (per.ceil() as usize).clamp(MIN_CELLS, MAX_CELLS);
        let dt = horizon / cells as f64;
        let m = self.eq.len();
        let mut gm = DMatrix::zeros(cells + 1, m);
        // e^{pτ_k} by recurrence (the grid only brackets the zeros of q)
        let step: Vec<Complex64> = self.basis.poles.iter().map(|&p| (p * dt).exp()).collect();
        let mut e = vec![Complex64::new(1.0, 0.0); step.len()];
        for k in 0..=cells {
            let tau = k as f64 * dt;
            for i in 0..m {
                gm[(k, i)] = self.basis.row(i, e[self.basis.rows[i].0], tau)[1];
            }
            for (ek, sk) in e.iter_mut().zip(&step) {
                *ek *= sk;
            }
        }
        Grid {
            horizon,
            g: match &self.n {
                Some(n) => gm * n,
                None => gm,
            },
        }
    }

    /// q(τ) and q'(τ) exactly (`scratch` holds the rows' values at τ afterwards).
    pub(super) fn q(
        &self,
        lambda: &DVector<f64>,
        tau: f64,
        scratch: &mut Vec<[f64; 3]>,
    ) -> (f64, f64) {
        self.basis.eval(tau, scratch);
        scratch
            .iter()
            .zip(lambda.iter())
            .fold((0.0, 0.0), |(q, dq), (f, l)| (q + l * f[1], dq + l * f[2]))
    }

    pub(super) fn level(&self, q: f64) -> f64 {
        if q > 0.0 {
            self.limits.u_max
        } else {
            self.limits.u_min
        }
    }

    /// The bang-bang command of μ on `grid`'s horizon, with h, ∇h and the Hessian.
    pub(super) fn point(&self, grid: &Grid, mu: &DVector<f64>) -> Point {
        let lambda = self.lambda(mu);
        let qs = &grid.g * mu;
        let cells = qs.len() - 1;
        let dt = grid.horizon / cells as f64;
        // Zeros of q between grid points, from τ = T down, refined by safeguarded Newton;
        // with each its q' and the rows' values there.
        let mut scratch = Vec::with_capacity(self.eq.len());
        let mut roots: Vec<(f64, f64)> = Vec::new();
        // the rows' values at each root, root after root (m per root)
        let mut at_roots: Vec<[f64; 3]> = Vec::new();
        for k in (0..cells).rev() {
            let (qa, qb) = (qs[k], qs[k + 1]);
            if (qa > 0.0) == (qb > 0.0) {
                continue;
            }
            let (mut a, mut b) = (k as f64 * dt, (k + 1) as f64 * dt);
            // Newton converges quadratically (error ~ ω·step²): after a step below 10⁻⁶
            // of the grid cell x is exact to ~10⁻¹² of it (h_T, stationary in the switch
            // times, to ~10⁻²⁴), and the rows' values of the last evaluation,
            // carried over that step to first order (f + f'·δ, f' + f''·δ: error δ²),
            // serve for x, ∇h and the Hessian.
            let mut x = a + (b - a) * qa / (qa - qb);
            let mut dq = 0.0;
            let mut moved = 0.0;
            for _ in 0..30 {
                let (v, d) = self.q(&lambda, x, &mut scratch);
                dq = d;
                if (v > 0.0) == (qa > 0.0) {
                    a = x;
                } else {
                    b = x;
                }
                let step = if d != 0.0 { v / d } else { f64::INFINITY };
                let nx = x - step;
                let newton = nx > a && nx < b;
                let next = if newton { nx } else { 0.5 * (a + b) };
                moved = next - x;
                x = next;
                if newton && step.abs() <= 1e-6 * dt {
                    break;
                }
            }
            for f in scratch.iter_mut() {
                *f = [f[0] + f[1] * moved, f[1] + f[2] * moved, f[2]];
            }
            roots.push((x, dq));
            at_roots.extend_from_slice(&scratch);
        }
        let mut tau = vec![grid.horizon];
        tau.extend(roots.iter().map(|r| r.0));
        tau.push(0.0);
        let first = self.level(if qs[cells] != 0.0 {
            qs[cells]
        } else {
            qs[cells - 1]
        });
        let other = |l: f64| {
            if l == self.limits.u_max {
                self.limits.u_min
            } else {
                self.limits.u_max
            }
        };
        let mut levels = vec![first];
        for _ in &roots {
            let l = other(*levels.last().unwrap_or(&first));
            levels.push(l);
        }
        // x = Σ_j a'_j f(τ_j), a'_j the steps of the levels (the last one back to 0).
        let mut steps = vec![0.0; tau.len()];
        let mut prev = 0.0;
        for (j, &l) in levels.iter().enumerate() {
            steps[j] = l - prev;
            prev = l;
        }
        steps[tau.len() - 1] = -prev;
        let m = self.eq.len();
        let mut x = DVector::zeros(m);
        let mut ends = Vec::with_capacity(m);
        for j in [0, tau.len() - 1] {
            let tj = tau[j];
            self.basis.eval(tj, &mut ends);
            for i in 0..m {
                x[i] += steps[j] * ends[i][0];
            }
        }
        // the Hessian on the rows, Σ_j −a_j g(τ_j)g(τ_j)ᵀ/q'(τ_j), then Nᵀ(·)N
        let mut hess = DMatrix::zeros(m, m);
        for (j, (&(_, dq), vals)) in roots.iter().zip(at_roots.chunks_exact(m)).enumerate() {
            for i in 0..m {
                x[i] += steps[j + 1] * vals[i][0];
            }
            let w = -steps[j + 1] / dq;
            if !w.is_finite() {
                continue;
            }
            let gj = DVector::from_fn(m, |i, _| vals[i][1]);
            hess.ger(w, &gj, &gj, 1.0);
        }
        let hess = match &self.n {
            Some(n) => n.transpose() * hess * n,
            None => hess,
        };
        let grad = self.to_mu(x.clone());
        Point {
            levels,
            tau,
            h: lambda.dot(&x),
            x,
            grad,
            hess,
            q_start: qs[cells],
        }
    }
}
