//! [`Plant::grid_lp_defect`]: the independent optimality test (see the parent module): the
//! least defect of the rest-to-rest conditions over grid commands, as a Clarabel LP written
//! here.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use num_complex::Complex64 as C;

use super::{factorial, Plant, TailFn};

/// Which bound on the least defect ρ of [`Plant::grid_lp_defect`] the caller needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The LP's optimum, `None` unless Clarabel solves it: it bounds the defect of every
    /// grid command from below (the test that no grid command arrives sooner).
    Lower,
    /// The defect of one grid command, which bounds ρ from above (the test that a grid
    /// command does arrive by then): the LP's optimum when Clarabel solves it, else the
    /// command of its last iterate, its levels clipped to the limits and its free levels
    /// and tail corrected by least squares, with the defect of the rest-to-rest rows
    /// evaluated here and its tail checked inside the limits on the exchange method's fine
    /// grid. On short horizons with large gains the LP is badly conditioned (200 nearly
    /// equal cell columns beside tail columns orders larger) and Clarabel stops with
    /// `InsufficientProgress` or `NumericalError` next to the optimum.
    Upper,
}

impl Plant {
    /// The least defect ρ of the rest-to-rest conditions at horizon `horizon` over
    /// commands piecewise constant on `cells` equal cells inside the limits, plus a
    /// tail at the minimum-phase zeros (within the limits at sampled times) after
    /// the horizon, or a bound on it ([`Bound`]). The conditions (for t >= T the output is
    /// dy: the coefficient of every σ^l e^{qσ}, σ = t − T, vanishes for each pole q of G,
    /// and the constant at q = 0 is dy) are each scaled by the largest effect one cell at
    /// the limit can have on them, so ρ is a fraction of a cell's authority.
    pub fn grid_lp_defect(
        &self,
        (u_min, u_max): (f64, f64),
        dy: f64,
        horizon: f64,
        cells: usize,
        bound: Bound,
    ) -> Option<f64> {
        let upper = bound == Bound::Upper;
        let step = self.inverse(C::new(0.0, 0.0), 1);
        let rigid = self.rigid();
        let u_final = if rigid == 0 { dy / self.dc_gain() } else { 0.0 };
        // Tail basis: real functions ψ(τ) and their responses, for every minimum-phase zero.
        let mut tail_basis: Vec<TailFn> = Vec::new();
        for &(z, m) in self.zeros.iter().filter(|(z, _)| z.re < 0.0 && z.im >= 0.0) {
            for k in 0..m {
                let r = self.inverse(z, k + 1).shifted(0.0);
                if z.im == 0.0 {
                    tail_basis.push((
                        Box::new(move |t: f64| (z * t).exp().re * t.powi(k as i32) / factorial(k)),
                        r,
                    ));
                } else {
                    let rc = self.inverse(z.conj(), k + 1).shifted(0.0);
                    let plus = combine(&r, &rc, C::new(1.0, 0.0), C::new(1.0, 0.0));
                    let minus = combine(&r, &rc, C::new(0.0, 1.0), C::new(0.0, -1.0));
                    tail_basis.push((
                        Box::new(move |t: f64| {
                            2.0 * (z * t).exp().re * t.powi(k as i32) / factorial(k)
                        }),
                        plus,
                    ));
                    tail_basis.push((
                        Box::new(move |t: f64| {
                            -2.0 * (z * t).exp().im * t.powi(k as i32) / factorial(k)
                        }),
                        minus,
                    ));
                }
            }
        }
        let h = horizon / cells as f64;
        let cell_vec: Vec<Vec<(C, Vec<C>)>> = (0..cells)
            .map(|k| {
                let a = step.shifted(horizon - k as f64 * h);
                let b = step.shifted(horizon - (k + 1) as f64 * h);
                combine(&a, &b, C::new(1.0, 0.0), C::new(-1.0, 0.0))
            })
            .collect();
        let final_vec = step.shifted(0.0);
        // Equality rows: (coefficients over cells, over tail, rhs).
        let mut rows: Vec<(Vec<f64>, Vec<f64>, f64)> = Vec::new();
        for (q, p) in final_vec.iter() {
            let q = *q;
            if q.im < 0.0 {
                continue;
            }
            for (l, &pl) in p.iter().enumerate() {
                let target = if q.norm() == 0.0 && l == 0 { dy } else { 0.0 };
                let parts: &[fn(C) -> f64] = if q.im > 0.0 {
                    &[|c: C| c.re, |c: C| c.im]
                } else {
                    &[|c: C| c.re]
                };
                for part in parts {
                    let cv: Vec<f64> = cell_vec.iter().map(|v| part(coef(v, q, l))).collect();
                    let tv: Vec<f64> = tail_basis
                        .iter()
                        .map(|(_, r)| part(coef(r, q, l)))
                        .collect();
                    let rhs = target - u_final * part(pl);
                    let scale = cv.iter().fold(0.0f64, |m, x| m.max(x.abs())) * u_max.max(-u_min);
                    if scale == 0.0 {
                        continue;
                    }
                    rows.push((
                        cv.iter().map(|x| x / scale).collect(),
                        tv.iter().map(|x| x / scale).collect(),
                        rhs / scale,
                    ));
                }
            }
        }
        // Tail samples for its limits.
        // Tail samples for its limits: 1/50 of the fastest zero's period, over ten of
        // the slowest zero's time constants.
        let used = self.zeros.iter().filter(|(z, _)| z.re < 0.0);
        let slow = used.clone().map(|(z, _)| -1.0 / z.re).fold(0.0, f64::max);
        let fast = used.map(|(z, _)| z.norm()).fold(0.0, f64::max);
        let count = ((10.0 * slow * fast * 50.0 / (2.0 * std::f64::consts::PI)).ceil() as usize)
            .clamp(400, 20_000);
        let samples: Vec<f64> = if tail_basis.is_empty() {
            Vec::new()
        } else {
            (0..=count)
                .map(|i| 10.0 * slow * i as f64 / count as f64)
                .collect()
        };
        let nt = tail_basis.len();
        let nv = cells + nt + 1; // v, tail, ρ

        // (whether Clarabel solved it, its last iterate). `scaled`: the tail coefficients'
        // columns scaled to a largest entry of 1 (c = c'/s_k): with a short horizon and a
        // large gain their entries in the rows (scaled by one cell's effect) are orders
        // above the cells'. Only a `Solved` answer of the scaled LP counts (an
        // `AlmostSolved` one was far off its optimum).
        let solve_lp = |samples: &[f64], scaled: bool| -> Option<(bool, Vec<f64>)> {
            let (mut ri, mut ci, mut vv, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let mut row = 0;
            for (cv, tv, rhs) in &rows {
                for sign in [1.0, -1.0] {
                    for (k, x) in cv.iter().enumerate() {
                        ri.push(row);
                        ci.push(k);
                        vv.push(sign * x);
                    }
                    for (k, x) in tv.iter().enumerate() {
                        ri.push(row);
                        ci.push(cells + k);
                        vv.push(sign * x);
                    }
                    ri.push(row);
                    ci.push(cells + nt);
                    vv.push(-1.0);
                    b.push(sign * rhs);
                    row += 1;
                }
            }
            for k in 0..cells {
                for (sign, bound) in [(1.0, u_max), (-1.0, -u_min)] {
                    ri.push(row);
                    ci.push(k);
                    vv.push(sign);
                    b.push(bound);
                    row += 1;
                }
            }
            for &tau in samples {
                let vals: Vec<f64> = tail_basis.iter().map(|(f, _)| f(tau)).collect();
                for (sign, bound) in [(1.0, u_max - u_final), (-1.0, u_final - u_min)] {
                    for (k, x) in vals.iter().enumerate() {
                        ri.push(row);
                        ci.push(cells + k);
                        vv.push(sign * x);
                    }
                    b.push(bound);
                    row += 1;
                }
            }
            let mut scale = vec![1.0f64; nv];
            if scaled {
                let mut colmax = vec![0.0f64; nv];
                for (&c, &v) in ci.iter().zip(&vv) {
                    colmax[c] = colmax[c].max(v.abs());
                }
                for c in cells..cells + nt {
                    if colmax[c] > 0.0 {
                        scale[c] = colmax[c];
                    }
                }
                for (&c, v) in ci.iter().zip(vv.iter_mut()) {
                    *v /= scale[c];
                }
            }
            let a = CscMatrix::new_from_triplets(row, nv, ri, ci, vv);
            let mut q = vec![0.0; nv];
            q[cells + nt] = 1.0;
            let p = CscMatrix::zeros((nv, nv));
            let cones = [SupportedConeT::NonnegativeConeT(row)];
            let settings = DefaultSettings {
                verbose: false,
                tol_gap_abs: 1e-11,
                tol_gap_rel: 1e-11,
                tol_feas: 1e-11,
                max_iter: 400,
                ..DefaultSettings::default()
            };
            let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
            solver.solve();
            let solved = match solver.solution.status {
                SolverStatus::Solved => true,
                SolverStatus::AlmostSolved => !scaled,
                _ => false,
            };
            let x = solver.solution.x.iter().zip(&scale).map(|(x, s)| x / s);
            Some((solved, x.collect()))
        };
        // Exchange method: the tail limits hold at the samples only, so between them the
        // LP's tail may overshoot (by ~1e-3 of its swing at 50 samples a period, enough to
        // win 0.1 % of t_n). Add the samples where its tail leaves the limits (found on a
        // grid 16 times finer, refined by golden section) and solve again.
        let fine: Vec<f64> = match samples.last() {
            Some(&end) if samples.len() > 1 => {
                let n = 16 * samples.len();
                (0..=n).map(|i| end * i as f64 / n as f64).collect()
            }
            _ => Vec::new(),
        };
        let mut samples = samples;
        let tol = 1e-9 * (u_max - u_min);
        for _ in 0..12 {
            let (mut solved, mut x) = solve_lp(&samples, false)?;
            if !solved {
                if let Some((true, xs)) = solve_lp(&samples, true) {
                    (solved, x) = (true, xs);
                }
            }
            if !solved && !upper {
                return None;
            }
            if !solved {
                x[cells + nt] = polished_defect(&rows, &mut x[..cells + nt], cells, u_min, u_max);
            }
            let c = &x[cells..cells + nt];
            let value = |tau: f64| -> f64 {
                tail_basis
                    .iter()
                    .zip(c)
                    .map(|((f, _), ck)| ck * f(tau))
                    .sum()
            };
            let mut added = Vec::new();
            for (sign, bound) in [(1.0, u_max - u_final), (-1.0, u_min - u_final)] {
                let over = |tau: f64| sign * (value(tau) - bound);
                for w in fine.windows(3) {
                    let (a, m, b) = (over(w[0]), over(w[1]), over(w[2]));
                    if m >= a && m >= b && m > -0.01 * (u_max - u_min) {
                        let t = golden_max(&over, w[0], w[2]);
                        if over(t) > tol {
                            added.push(t);
                        }
                    }
                }
            }
            // More samples only raise ρ: once it is above every threshold of the test, it is
            // a valid lower bound already.
            if added.is_empty() || (solved && x[cells + nt] > 1e-7) {
                return Some(x[cells + nt].max(0.0));
            }
            if !solved {
                // the iterate's tail leaves the limits: no command to vouch for
                return None;
            }
            samples.extend(added);
        }
        None
    }
}

/// The defect ρ = max |row·(v, c) − rhs| over the scaled `rows` of a grid command made
/// from an interior-point iterate `x` = (v, c) (changed in place): its levels clipped to the
/// limits, then, twice, the least-norm correction of the levels strictly inside the limits
/// and of the tail coefficients that zeroes the rows' residual (the LP's optimum is a vertex:
/// at most one free level per row, the rest at a limit), clipped again. What it returns is
/// the defect of the command left in `x`.
fn polished_defect(
    rows: &[(Vec<f64>, Vec<f64>, f64)],
    x: &mut [f64],
    cells: usize,
    u_min: f64,
    u_max: f64,
) -> f64 {
    let residual = |x: &[f64]| -> Vec<f64> {
        rows.iter()
            .map(|(cv, tv, rhs)| cv.iter().chain(tv).zip(x).map(|(a, v)| a * v).sum::<f64>() - rhs)
            .collect()
    };
    let clip = |x: &mut [f64]| {
        for v in &mut x[..cells] {
            *v = v.clamp(u_min, u_max);
        }
    };
    clip(x);
    let span = u_max - u_min;
    for _ in 0..2 {
        let free: Vec<usize> = (0..x.len())
            .filter(|&k| k >= cells || (x[k] - u_min > 1e-9 * span && u_max - x[k] > 1e-9 * span))
            .collect();
        let a = nalgebra::DMatrix::from_fn(rows.len(), free.len(), |i, j| {
            let (cv, tv, _) = &rows[i];
            let k = free[j];
            if k < cells {
                cv[k]
            } else {
                tv[k - cells]
            }
        });
        let r = nalgebra::DVector::from_vec(residual(x));
        let Ok(d) = a.svd(true, true).solve(&(-r), 1e-13) else {
            break;
        };
        for (j, &k) in free.iter().enumerate() {
            x[k] += d[j];
        }
        clip(x);
    }
    residual(x).iter().fold(0.0, |m, r| m.max(r.abs()))
}

/// The maximiser of `f` on [a, b] by golden-section search.
fn golden_max(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..80 {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if f(x1) > f(x2) {
            b = x2;
        } else {
            a = x1;
        }
    }
    0.5 * (a + b)
}

/// α·a + β·b, modes matched by their pole.
fn combine(a: &[(C, Vec<C>)], b: &[(C, Vec<C>)], alpha: C, beta: C) -> Vec<(C, Vec<C>)> {
    let mut out: Vec<(C, Vec<C>)> = a
        .iter()
        .map(|(q, p)| (*q, p.iter().map(|c| alpha * c).collect()))
        .collect();
    for (q, p) in b {
        match out.iter_mut().find(|(o, _)| o == q) {
            Some((_, o)) => {
                if o.len() < p.len() {
                    o.resize(p.len(), C::new(0.0, 0.0));
                }
                for (x, c) in o.iter_mut().zip(p) {
                    *x += beta * c;
                }
            }
            None => out.push((*q, p.iter().map(|c| beta * c).collect())),
        }
    }
    out
}

/// Coefficient of σ^l e^{qσ} in a mode list (0 if the mode is absent).
fn coef(modes: &[(C, Vec<C>)], q: C, l: usize) -> C {
    modes
        .iter()
        .find(|(o, _)| *o == q)
        .and_then(|(_, p)| p.get(l).copied())
        .unwrap_or(C::new(0.0, 0.0))
}
