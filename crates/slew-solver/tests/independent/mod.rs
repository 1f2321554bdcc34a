//! Checks of a solver answer that share no code with `slew_solver` or `slew_model`
//! (issue 12): the plant is held as the exact roots the test generated, never as
//! roots found by the library.
//!
//! * [`Plant::residual`]: the output after t_n by **residues** — for t >= t_n,
//!   y(t) = Σ_j a_j f_step(t − t_j) + Σ_tail f_φ(t − t_n), where each f is the inverse
//!   Laplace transform Σ_q Res[F(s) e^{st}, q] of F = G(s)/s or G(s)/(s − z)^{k+1},
//!   computed from Taylor series of (s − q)^r F(s) at each pole q of order r. No state,
//!   no matrix exponential, no integration.
//! * [`Plant::grid_lp_defect`]: the best piecewise-constant command on a uniform grid
//!   over [0, T] (plus the tail of exponentials at the minimum-phase zeros the thesis
//!   allows after T, eq. 3.1) as a Clarabel LP written here: the least scaled defect ρ
//!   of the rest-to-rest conditions. A grid command is a special command, so
//!   ρ(T) > 0 for every T below the true minimum time; ρ(T) ≈ 0 once T exceeds it by
//!   the grid's resolution. The tail's limits are kept by an exchange method: sampled
//!   first, then wherever the LP's own tail leaves them between samples (a tail that
//!   overshoots by 1e-3 of its swing there once "beat" optimal commands by 0.1 %).
#![allow(dead_code)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use num_complex::Complex64 as C;

/// G(s) = gain · Π (s − z)^m / Π (s − p)^m, every complex root listed with its conjugate.
#[derive(Debug, Clone)]
pub struct Plant {
    pub gain: f64,
    pub poles: Vec<(C, usize)>,
    pub zeros: Vec<(C, usize)>,
}

/// A command of the form of eq. 3.1, as the solver returns it.
#[derive(Debug, Clone)]
pub struct Cmd {
    pub switch_times: Vec<f64>,
    pub amplitudes: Vec<f64>,
    /// (zero, coefficient, power): c·τ^k/k!·e^{zτ}, conjugates listed both.
    pub tail: Vec<(C, C, usize)>,
}

impl Cmd {
    pub fn from_solution(s: &slew_solver::Solution) -> Cmd {
        Cmd {
            switch_times: s.switch_times.clone(),
            amplitudes: s.amplitudes.clone(),
            tail: s
                .tail
                .iter()
                .map(|t| {
                    (
                        C::new(t.zero[0], t.zero[1]),
                        C::new(t.coefficient[0], t.coefficient[1]),
                        t.power as usize,
                    )
                })
                .collect(),
        }
    }

    pub fn t_n(&self) -> f64 {
        *self.switch_times.last().unwrap_or(&0.0)
    }

    /// u(t), evaluated from the definition.
    pub fn at(&self, t: f64) -> f64 {
        let mut u: f64 = self
            .switch_times
            .iter()
            .zip(&self.amplitudes)
            .filter(|(tj, _)| t >= **tj)
            .map(|(_, a)| a)
            .sum();
        if t >= self.t_n() {
            let tau = t - self.t_n();
            for &(z, c, k) in &self.tail {
                u += (c * (z * tau).exp() * tau.powi(k as i32) / factorial(k)).re;
            }
        }
        u
    }
}

/// Real coefficients, highest power first, of lead · Π (s − r)^m.
pub fn expand(roots: &[(C, usize)], lead: f64) -> Vec<f64> {
    let mut c = vec![C::new(lead, 0.0)];
    for &(r, m) in roots {
        for _ in 0..m {
            let mut next = vec![C::new(0.0, 0.0); c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i] += ci;
                next[i + 1] -= ci * r;
            }
            c = next;
        }
    }
    c.iter().map(|z| z.re).collect()
}

fn factorial(k: usize) -> f64 {
    (1..=k).map(|i| i as f64).product()
}

fn binom(n: usize, k: usize) -> f64 {
    factorial(n) / (factorial(k) * factorial(n - k))
}

/// Truncated power series in ε (ascending), length `len`.
fn series_mul(a: &[C], b: &[C]) -> Vec<C> {
    let len = a.len();
    let mut out = vec![C::new(0.0, 0.0); len];
    for i in 0..len {
        for j in 0..len - i {
            out[i + j] += a[i] * b[j];
        }
    }
    out
}

/// Series of (q + ε − a)^e at ε = 0 (e may be negative), `len` terms.
fn factor_series(q: C, a: C, e: i32, len: usize) -> Vec<C> {
    let d = q - a;
    let mut out = vec![C::new(0.0, 0.0); len];
    if e >= 0 {
        // Binomial expansion of (d + ε)^e.
        for (k, o) in out.iter_mut().enumerate().take((e as usize + 1).min(len)) {
            *o = d.powi(e - k as i32) * binom(e as usize, k);
        }
    } else {
        // (d + ε)^{-m} = Σ_k C(m+k-1, k) (−1)^k ε^k / d^{m+k}
        let m = (-e) as usize;
        for (k, o) in out.iter_mut().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            *o = binom(m + k - 1, k) * sign / d.powi((m + k) as i32);
        }
    }
    out
}

/// Roots with multiplicity.
pub type Roots = Vec<(C, usize)>;

/// Modes of an [`ExpPoly`]: pole and polynomial coefficients (ascending).
type Modes = Vec<(C, Vec<C>)>;

/// A real tail basis function ψ(τ) and the modes of the response to it.
type TailFn = (Box<dyn Fn(f64) -> f64>, Modes);

/// Σ_q e^{qτ} P_q(τ) with P_q in ascending powers of τ.
#[derive(Debug, Clone)]
pub struct ExpPoly(pub Vec<(C, Vec<C>)>);

impl ExpPoly {
    pub fn eval(&self, tau: f64) -> C {
        self.0
            .iter()
            .map(|(q, p)| {
                let poly = p
                    .iter()
                    .rev()
                    .fold(C::new(0.0, 0.0), |acc, c| acc * tau + c);
                (q * tau).exp() * poly
            })
            .sum()
    }

    /// Coefficients of σ^l e^{qσ} of f(σ + d) (the function delayed to start d earlier).
    fn shifted(&self, d: f64) -> Vec<(C, Vec<C>)> {
        self.0
            .iter()
            .map(|(q, p)| {
                let e = (q * d).exp();
                let coeffs = (0..p.len())
                    .map(|l| {
                        (l..p.len())
                            .map(|j| p[j] * binom(j, l) * d.powi((j - l) as i32))
                            .sum::<C>()
                            * e
                    })
                    .collect();
                (*q, coeffs)
            })
            .collect()
    }
}

impl Plant {
    /// G(s) with the non-rigid gain `dc_gain = lim s^rbp G(s)`.
    pub fn new(poles: Vec<(C, usize)>, zeros: Vec<(C, usize)>, dc_gain: f64) -> Plant {
        let prod = |r: &[(C, usize)]| {
            r.iter()
                .filter(|(v, _)| v.norm() != 0.0)
                .fold(C::new(1.0, 0.0), |acc, (v, m)| acc * (-v).powi(*m as i32))
                .re
        };
        let gain = dc_gain * prod(&poles) / prod(&zeros);
        Plant { gain, poles, zeros }
    }

    pub fn eval(&self, s: C) -> C {
        let mut g = C::new(self.gain, 0.0);
        for (z, m) in &self.zeros {
            g *= (s - z).powi(*m as i32);
        }
        for (p, m) in &self.poles {
            g /= (s - p).powi(*m as i32);
        }
        g
    }

    pub fn rigid(&self) -> usize {
        self.poles
            .iter()
            .filter(|(p, _)| p.norm() == 0.0)
            .map(|(_, m)| m)
            .sum()
    }

    /// Non-rigid gain N(0)/D(0) with the origin roots removed.
    pub fn dc_gain(&self) -> f64 {
        let prod = |r: &[(C, usize)]| {
            r.iter()
                .filter(|(v, _)| v.norm() != 0.0)
                .fold(C::new(1.0, 0.0), |acc, (v, m)| acc * (-v).powi(*m as i32))
                .re
        };
        self.gain * prod(&self.zeros) / prod(&self.poles)
    }

    /// Inverse Laplace transform of G(s)/(s − e)^k by residues.
    pub fn inverse(&self, e: C, k: usize) -> ExpPoly {
        let mut poles: Vec<(C, usize)> = self.poles.clone();
        match poles.iter_mut().find(|(p, _)| *p == e) {
            Some(p) => p.1 += k,
            None => poles.push((e, k)),
        }
        let mut out = Vec::new();
        for &(q, r) in &poles {
            let mut h = vec![C::new(0.0, 0.0); r];
            h[0] = C::new(self.gain, 0.0);
            for &(z, m) in &self.zeros {
                h = series_mul(&h, &factor_series(q, z, m as i32, r));
            }
            for &(p, m) in &poles {
                if p != q {
                    h = series_mul(&h, &factor_series(q, p, -(m as i32), r));
                }
            }
            // Res = Σ_j h_j τ^{r−1−j}/(r−1−j)!: ascending coefficient of τ^l is h_{r−1−l}/l!.
            let p: Vec<C> = (0..r).map(|l| h[r - 1 - l] / factorial(l)).collect();
            out.push((q, p));
        }
        ExpPoly(out)
    }

    /// y(t) for t >= t_n, and the sum of the magnitudes of the terms summed.
    pub fn output_after(&self, cmd: &Cmd, t: f64) -> (f64, f64) {
        let step = self.inverse(C::new(0.0, 0.0), 1);
        let mut y = C::new(0.0, 0.0);
        let mut size = 0.0;
        for (&tj, &a) in cmd.switch_times.iter().zip(&cmd.amplitudes) {
            let v = step.eval(t - tj) * a;
            y += v;
            size += v.norm();
        }
        for &(z, c, k) in &cmd.tail {
            let v = self.inverse(z, k + 1).eval(t - cmd.t_n()) * c;
            y += v;
            size += v.norm();
        }
        (y.re, size)
    }

    /// Slowest time constant / period and fastest frequency of the plant.
    fn scales(&self) -> (f64, f64) {
        let (mut slow, mut fast): (f64, f64) = (0.0, 0.0);
        for (p, _) in self.poles.iter().chain(&self.zeros) {
            if p.re < 0.0 {
                slow = slow.max(1.0 / -p.re);
            }
            if p.im != 0.0 {
                slow = slow.max(2.0 * std::f64::consts::PI / p.im.abs());
            }
            fast = fast.max(p.norm());
        }
        (slow.max(1e-3), fast.max(1e-3))
    }

    /// max |y(t) − dy| over t_n <= t <= t_n + window, sampled at 1/20 of the fastest
    /// period (at least 400 samples): the residual of a rest-to-rest command.
    pub fn residual(&self, cmd: &Cmd, dy: f64) -> f64 {
        let (slow, fast) = self.scales();
        let window = (5.0 * slow).max(2.0 * cmd.t_n()).clamp(1.0, 2e3);
        let steps = ((window * fast * 20.0 / (2.0 * std::f64::consts::PI)).ceil() as usize)
            .clamp(400, 20_000);
        (0..=steps)
            .map(|i| {
                let t = cmd.t_n() + window * i as f64 / steps as f64;
                (self.output_after(cmd, t).0 - dy).abs()
            })
            .fold(0.0, f64::max)
    }

    /// The largest |u(t)| relative to the limits: > 1 means a limit is exceeded.
    pub fn peak_ratio(&self, cmd: &Cmd, u_min: f64, u_max: f64) -> f64 {
        let ratio = |u: f64| if u >= 0.0 { u / u_max } else { u / u_min };
        let mut worst: f64 = 0.0;
        for &tj in &cmd.switch_times {
            worst = worst.max(ratio(cmd.at(tj)));
        }
        if !cmd.tail.is_empty() {
            let (slow, fast) = self.scales();
            let window = 10.0 * slow;
            let steps = ((window * fast * 20.0).ceil() as usize).clamp(400, 20_000);
            for i in 0..=steps {
                worst = worst.max(ratio(cmd.at(cmd.t_n() + window * i as f64 / steps as f64)));
            }
        }
        worst
    }

    /// The least defect ρ of the rest-to-rest conditions at horizon `horizon` over
    /// commands piecewise constant on `cells` equal cells inside the limits, plus a
    /// tail at the minimum-phase zeros (within the limits at sampled times) after
    /// the horizon. The conditions (for t >= T the output is dy: the coefficient of
    /// every σ^l e^{qσ}, σ = t − T, vanishes for each pole q of G, and the constant
    /// at q = 0 is dy) are each scaled by the largest effect one cell at the limit
    /// can have on them, so ρ is a fraction of a cell's authority.
    pub fn grid_lp_defect(
        &self,
        u_min: f64,
        u_max: f64,
        dy: f64,
        horizon: f64,
        cells: usize,
    ) -> Option<f64> {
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
        let solve_lp = |samples: &[f64]| -> Option<Vec<f64>> {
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
            match solver.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {
                    Some(solver.solution.x.clone())
                }
                _ => None,
            }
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
            let x = solve_lp(&samples)?;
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
            if added.is_empty() || x[cells + nt] > 1e-7 {
                return Some(x[cells + nt].max(0.0));
            }
            samples.extend(added);
        }
        None
    }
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
