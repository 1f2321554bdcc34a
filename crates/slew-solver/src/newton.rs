//! The exact solve: Newton's method on the first-order optimality (KKT)
//! conditions of  min t_n  subject to the constraint rows R(τ, c) = rhs
//! (eqs. 3.16, 3.36) and the active tail limits (eq. 3.38).
//!
//! With ℒ = τ_0 + λᵀ(R − rhs) + Σ ν_a g_a (τ_0 = t_n), stationarity in the interior
//! τ_j says Σ_i λ_i ∂R_i/∂τ_j = 0: the switching function vanishes at every
//! interior switch (the PMP condition 6.18 in the coordinates of the constraints),
//! stationarity in τ_0 fixes the costate's scale (the Hamiltonian, 6.15) and
//! stationarity in c is the transversality condition on the final state the tail
//! needs. The system is square for any number of switches, so switches beyond the
//! n−1 of a square problem are placed where optimality wants them. Pulses whose
//! length shrinks to nothing are merged away.

use nalgebra::{DMatrix, DVector};

use crate::constraints::{amplitudes, tail_basis, Equations};
use crate::initial::Guess;
use crate::tail::Tail;
use crate::Limits;

/// A converged candidate.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub levels: Vec<f64>,
    pub tau: Vec<f64>,
    pub c: Vec<f64>,
    /// Largest constraint residual, relative to the largest amplitude.
    pub residual: f64,
}

/// An active tail inequality  sign·(u(τ*) − bound) <= 0  on τ >= `from`: the
/// actuator limits (eq. 3.38, from = 0) or the tail-length bound (eq. 5.7).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Active {
    sign: f64,
    bound: f64,
    from: f64,
}

/// The inequalities the tail must satisfy.
pub(crate) fn tail_inequalities(eq: &Equations, limits: Limits, settle: Option<crate::TailSettle>) -> Vec<(f64, f64, f64)> {
    let mut v = vec![(1.0, limits.u_max, 0.0), (-1.0, limits.u_min, 0.0)];
    if let Some(s) = settle {
        let band = s.fraction * limits.u_max.min(-limits.u_min);
        v.push((1.0, eq.u_final + band, s.time));
        v.push((-1.0, eq.u_final - band, s.time));
    }
    v
}

struct State<'a> {
    eq: &'a Equations,
    limits: Limits,
    levels: Vec<f64>,
    tau: Vec<f64>,
    c: Vec<f64>,
    lambda: Vec<f64>,
    active: Vec<Active>,
    nu: Vec<f64>,
}

impl State<'_> {
    fn n(&self) -> usize {
        self.levels.len()
    }

    fn a(&self) -> Vec<f64> {
        amplitudes(&self.levels, self.eq.u_final)
    }

    fn tail(&self) -> Tail<'_> {
        Tail { params: &self.eq.tail, coeffs: &self.c, u_final: self.eq.u_final }
    }

    /// g_a = s (u(τ*) − bound) and ∂g_a/∂c at the current extremum.
    fn tail_rows(&self) -> Vec<(f64, Vec<f64>)> {
        if self.active.is_empty() {
            return Vec::new();
        }
        self.active
            .iter()
            .map(|act| {
                let (hi, lo) = self.tail().extrema_from(act.from);
                let e = if act.sign > 0.0 { hi } else { lo };
                let tau = if e.tau.is_finite() { e.tau } else { act.from };
                let grad: Vec<f64> = self.eq.tail.iter().map(|p| act.sign * tail_basis(p, tau).0).collect();
                (act.sign * (e.value - act.bound), grad)
            })
            .collect()
    }

    /// KKT residual F and its Jacobian.
    fn system(&self) -> (DVector<f64>, DMatrix<f64>) {
        let n = self.n();
        let r = self.c.len();
        let m = self.eq.len();
        let na = self.active.len();
        let a = self.a();
        let jt = self.eq.jac_tau(&self.tau, &a);
        let rows = self.tail_rows();
        let size = n + r + m + na;
        let lam = DVector::from_column_slice(&self.lambda);
        let nu = DVector::from_column_slice(&self.nu);
        let mut f = DVector::zeros(size);
        let mut k = DMatrix::zeros(size, size);
        // Stationarity in τ.
        let st = jt.transpose() * &lam;
        let w = self.eq.hess_diag(&self.tau, &a, &self.lambda);
        for j in 0..n {
            f[j] = st[j] + if j == 0 { 1.0 } else { 0.0 };
            k[(j, j)] = w[j];
        }
        // Stationarity in c.
        let mut sc = self.eq.d.transpose() * &lam;
        for (ai, (_, g)) in rows.iter().enumerate() {
            for kk in 0..r {
                sc[kk] += nu[ai] * g[kk];
            }
        }
        for kk in 0..r {
            f[n + kk] = sc[kk];
        }
        // Feasibility.
        let res = self.eq.residual(&self.tau, &a, &self.c);
        for i in 0..m {
            f[n + r + i] = res[i];
        }
        for (ai, (g, _)) in rows.iter().enumerate() {
            f[n + r + m + ai] = *g;
        }
        // Jacobian blocks.
        k.view_mut((0, n + r), (n, m)).copy_from(&jt.transpose());
        k.view_mut((n + r, 0), (m, n)).copy_from(&jt);
        if r > 0 {
            k.view_mut((n, n + r), (r, m)).copy_from(&self.eq.d.transpose());
            k.view_mut((n + r, n), (m, r)).copy_from(&self.eq.d);
        }
        for (ai, (_, g)) in rows.iter().enumerate() {
            for kk in 0..r {
                k[(n + kk, n + r + m + ai)] = g[kk];
                k[(n + r + m + ai, n + kk)] = g[kk];
            }
        }
        (f, k)
    }

    /// λ, ν by least squares on the stationarity equations.
    fn init_multipliers(&mut self) {
        let n = self.n();
        let r = self.c.len();
        let m = self.eq.len();
        let na = self.active.len();
        let a = self.a();
        let jt = self.eq.jac_tau(&self.tau, &a);
        let rows = self.tail_rows();
        let mut g = DMatrix::zeros(n + r, m + na);
        g.view_mut((0, 0), (n, m)).copy_from(&jt.transpose());
        if r > 0 {
            g.view_mut((n, 0), (r, m)).copy_from(&self.eq.d.transpose());
        }
        for (ai, (_, gr)) in rows.iter().enumerate() {
            for kk in 0..r {
                g[(n + kk, m + ai)] = gr[kk];
            }
        }
        let mut rhs = DVector::zeros(n + r);
        rhs[0] = -1.0;
        let svd = g.svd(true, true);
        let x = svd.solve(&rhs, 1e-12).unwrap_or_else(|_| DVector::zeros(m + na));
        self.lambda = x.rows(0, m).iter().copied().collect();
        self.nu = x.rows(m, na).iter().copied().collect();
    }

    fn norm(f: &DVector<f64>) -> f64 {
        f.iter().fold(0.0, |acc, x| acc.max(x.abs()))
    }

    /// Removes the pulse `j` (its duration went to zero).
    fn merge(&mut self, j: usize) {
        let n = self.n();
        if n == 1 {
            return;
        }
        if j == 0 {
            self.levels.remove(0);
            self.tau.remove(1);
        } else if j == n - 1 {
            self.levels.remove(n - 1);
            self.tau.remove(n - 1);
        } else {
            // L_{j−1} == L_{j+1}: drop pulse j and fuse its neighbours.
            self.levels.drain(j..j + 2);
            self.tau.drain(j..j + 2);
        }
        self.init_multipliers();
    }

    /// Pulse durations τ_j − τ_{j+1}.
    fn durations(tau: &[f64]) -> Vec<f64> {
        tau.windows(2).map(|w| w[0] - w[1]).collect()
    }
}

/// Newton iterations from a guess; returns `None` if it does not converge.
pub(crate) fn refine(eq: &Equations, limits: Limits, settle: Option<crate::TailSettle>, guess: &Guess) -> Option<Candidate> {
    let ineqs = tail_inequalities(eq, limits, settle);
    let mut s = State {
        eq,
        limits,
        levels: guess.levels.clone(),
        tau: guess.tau.clone(),
        c: guess.c.clone(),
        lambda: Vec::new(),
        active: Vec::new(),
        nu: Vec::new(),
    };
    let span = limits.u_max - limits.u_min;
    if !eq.tail.is_empty() {
        for &(sign, bound, from) in &ineqs {
            let (hi, lo) = s.tail().extrema_from(from);
            let v = if sign > 0.0 { hi.value } else { lo.value };
            if sign * (v - bound) >= -1e-2 * span {
                s.active.push(Active { sign, bound, from });
            }
        }
    }
    s.init_multipliers();
    let amp_scale = s.a().iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    let mut converged_rounds = 0;
    for _iter in 0..200 {
        let (f, k) = s.system();
        let fnorm = State::norm(&f);
        let n = s.n();
        let r = s.c.len();
        let m = eq.len();
        let feas = f.rows(n + r, m + s.active.len()).iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let stat = f.rows(0, n + r).iter().fold(0.0f64, |a, x| a.max(x.abs()));
        if feas <= 1e-13 * amp_scale && stat <= 1e-8 {
            // Converged for this active set: check the tail limits and multipliers.
            let mut changed = false;
            if !eq.tail.is_empty() {
                for &(sign, bound, from) in &ineqs {
                    let act = Active { sign, bound, from };
                    if s.active.contains(&act) {
                        continue;
                    }
                    let (hi, lo) = s.tail().extrema_from(from);
                    let v = if sign > 0.0 { hi.value } else { lo.value };
                    if sign * (v - bound) > 1e-10 * span {
                        s.active.push(act);
                        s.nu.push(0.0);
                        changed = true;
                    }
                }
                if !changed {
                    if let Some(i) = s.nu.iter().position(|&v| v < -1e-9) {
                        s.active.remove(i);
                        changed = true;
                    }
                }
            }
            if !changed {
                return Some(Candidate { residual: feas / amp_scale, levels: s.levels, tau: s.tau, c: s.c });
            }
            converged_rounds += 1;
            if converged_rounds > 6 {
                return None;
            }
            s.init_multipliers();
            continue;
        }
        let svd = k.svd(true, true);
        let step = match svd.solve(&(-&f), 1e-14) {
            Ok(x) => x,
            Err(_) => return None,
        };
        // Fraction to the boundary: no pulse may reach negative length.
        let dur = State::durations(&s.tau);
        let mut alpha: f64 = 1.0;
        for (j, &d) in dur.iter().enumerate() {
            let dn = if j < n { step[j] } else { 0.0 } - if j + 1 < n { step[j + 1] } else { 0.0 };
            if dn < 0.0 {
                alpha = alpha.min(0.9 * d / -dn);
            }
        }
        // Backtracking on the KKT residual norm.
        let base = fnorm;
        let mut accepted = false;
        let mut t = alpha.max(1e-12);
        for _ in 0..30 {
            let mut trial = State {
                eq,
                limits,
                levels: s.levels.clone(),
                tau: s.tau.clone(),
                c: s.c.clone(),
                lambda: s.lambda.clone(),
                active: s.active.clone(),
                nu: s.nu.clone(),
            };
            for j in 0..n {
                trial.tau[j] += t * step[j];
            }
            for kk in 0..r {
                trial.c[kk] += t * step[n + kk];
            }
            for i in 0..m {
                trial.lambda[i] += t * step[n + r + i];
            }
            for ai in 0..s.active.len() {
                trial.nu[ai] += t * step[n + r + m + ai];
            }
            let (ft, _) = trial.system();
            if State::norm(&ft) < (1.0 - 1e-4 * t) * base || t < 1e-6 {
                s = trial;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            return None;
        }
        // Merge pulses that collapsed.
        let horizon = s.tau[0];
        loop {
            let dur = State::durations(&s.tau);
            match dur.iter().position(|&d| d <= 1e-9 * horizon) {
                Some(j) if s.n() > 1 => s.merge(j),
                _ => break,
            }
        }
        if s.tau.iter().any(|t| !t.is_finite()) || s.tau[0] <= 0.0 {
            return None;
        }
    }
    None
}
