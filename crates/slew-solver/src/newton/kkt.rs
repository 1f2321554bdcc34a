//! The KKT system of the exact solve (see the parent module) for a fixed active set: its
//! state (levels, switch times, tail coefficients, multipliers), residual and Jacobian, and
//! the damped Newton iterations on it.

use nalgebra::{DMatrix, DVector};
use slew_model::linalg::lstsq;

use super::Candidate;
use crate::constraints::{amplitudes, tail_basis, Equations};
use crate::tail::Tail;

/// g_a, ∂g_a/∂c, and the curvature ∂²g_a/∂c² (None when zero).
type TailRow = (f64, Vec<f64>, Curvature);

/// local extremum τ* (the actuator limits, eq. 3.38, from = 0), or — with
/// `envelope` — the tail-length bound of eq. 5.7, Σ_g w_g |c_g| <= bound at
/// τ = `from` = t_f.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Active {
    pub(super) sign: f64,
    pub(super) bound: f64,
    pub(super) from: f64,
    /// Where the extremum is (tracked from iteration to iteration).
    pub(super) tau: f64,
    pub(super) envelope: bool,
    /// A tail parameter held at zero: on the faces of the eq. 5.7 envelope
    /// (an L1-like ball) some exponentials are switched off altogether.
    pub(super) pin: Option<usize>,
}

impl Active {
    /// The limit inequality `sign·(u(τ) − bound) <= 0` at the extremum near `tau`.
    pub(super) fn extremum(sign: f64, bound: f64, from: f64, tau: f64) -> Active {
        Active {
            sign,
            bound,
            from,
            tau,
            envelope: false,
            pin: None,
        }
    }
}

type Curvature = Option<DMatrix<f64>>;

pub(super) struct State<'a> {
    pub(super) eq: &'a Equations,
    pub(super) levels: Vec<f64>,
    pub(super) tau: Vec<f64>,
    pub(super) c: Vec<f64>,
    pub(super) lambda: Vec<f64>,
    pub(super) active: Vec<Active>,
    pub(super) nu: Vec<f64>,
}

impl State<'_> {
    pub(super) fn n(&self) -> usize {
        self.levels.len()
    }

    pub(super) fn a(&self) -> Vec<f64> {
        amplitudes(&self.levels, self.eq.u_final)
    }

    pub(super) fn tail(&self) -> Tail<'_> {
        Tail {
            params: &self.eq.tail,
            coeffs: &self.c,
            u_final: self.eq.u_final,
        }
    }

    /// Moves each active extremum to where it is for the current c.
    pub(super) fn retrack(&mut self) {
        let width = self.tail().track_width();
        let tracked: Vec<f64> = self
            .active
            .iter()
            .map(|a| {
                if a.envelope || a.pin.is_some() {
                    a.tau
                } else {
                    self.tail().track(a.tau, a.sign, a.from, width).tau
                }
            })
            .collect();
        for (a, t) in self.active.iter_mut().zip(tracked) {
            a.tau = t;
        }
    }

    /// g_a = s (u(τ_a) − bound), ∂g_a/∂c and the curvature term of the envelope
    /// theorem, −s φ'φ'ᵀ/u''(τ_a), for an interior extremum.
    fn tail_rows(&self) -> Vec<TailRow> {
        let tail = self.tail();
        self.active
            .iter()
            .map(|act| {
                if act.envelope {
                    return self.envelope_row(act);
                }
                if let Some(k) = act.pin {
                    let mut grad = vec![0.0; self.c.len()];
                    grad[k] = 1.0;
                    return (self.c[k], grad, None);
                }
                let (u, _) = tail.eval(act.tau);
                let grad: Vec<f64> = self
                    .eq
                    .tail
                    .iter()
                    .map(|p| act.sign * tail_basis(p, act.tau).0)
                    .collect();
                let curv = if act.tau > act.from + 1e-12 {
                    let dphi: Vec<f64> = self
                        .eq
                        .tail
                        .iter()
                        .map(|p| tail_basis(p, act.tau).1)
                        .collect();
                    let upp = tail.second_derivative(act.tau);
                    (upp.abs() > 1e-300).then(|| {
                        let fac = -act.sign / upp;
                        DMatrix::from_fn(dphi.len(), dphi.len(), |p, q| fac * dphi[p] * dphi[q])
                    })
                } else {
                    None
                };
                (act.sign * (u - act.bound), grad, curv)
            })
            .collect()
    }

    /// Eq. 5.7: g = Σ_g w_g |c_g| − bound, its gradient and curvature.
    pub(super) fn envelope_row(&self, act: &Active) -> TailRow {
        let r = self.c.len();
        let w = self.eq.envelope_weights(act.from);
        let groups = crate::initial::envelope_groups(self.eq);
        let mut g = -act.bound;
        let mut grad = vec![0.0; r];
        let mut curv = DMatrix::zeros(r, r);
        for (grp, &wg) in groups.iter().zip(&w) {
            if grp.len() == 2 {
                let (a, b) = (self.c[grp[0]], self.c[grp[1]]);
                let m = a.hypot(b);
                if m <= 1e-12 * act.bound.abs().max(1e-300) {
                    continue; // switched off (pinned): no gradient, no curvature
                }
                g += wg * m;
                grad[grp[0]] = wg * a / m;
                grad[grp[1]] = wg * b / m;
                let m3 = m * m * m;
                curv[(grp[0], grp[0])] = wg * b * b / m3;
                curv[(grp[1], grp[1])] = wg * a * a / m3;
                curv[(grp[0], grp[1])] = -wg * a * b / m3;
                curv[(grp[1], grp[0])] = -wg * a * b / m3;
            } else {
                let c = self.c[grp[0]];
                if c == 0.0 {
                    continue;
                }
                g += wg * c.abs();
                grad[grp[0]] = wg * c.signum();
            }
        }
        (g, grad, Some(curv))
    }

    /// Jacobian of all equality rows [R − rhs; g_a] with respect to [τ; c]
    /// ((m + na) × (n + r)), with the tail rows it was built from.
    fn constraint_jacobian(&self, a: &[f64]) -> (DMatrix<f64>, Vec<TailRow>) {
        let (n, r, m) = (self.n(), self.c.len(), self.eq.len());
        let rows = self.tail_rows();
        let mut j = DMatrix::zeros(m + rows.len(), n + r);
        j.view_mut((0, 0), (m, n))
            .copy_from(&self.eq.jac_tau(&self.tau, a));
        if r > 0 {
            j.view_mut((0, n), (m, r)).copy_from(&self.eq.d);
        }
        for (ai, (_, g, _)) in rows.iter().enumerate() {
            for kk in 0..r {
                j[(m + ai, n + kk)] = g[kk];
            }
        }
        (j, rows)
    }

    /// KKT residual F and its Jacobian:
    /// F = [e_0 + Jᵀ(λ, ν); R − rhs; g],  K = [[W, Jᵀ], [J, 0]].
    pub(super) fn system(&self) -> (DVector<f64>, DMatrix<f64>) {
        let (n, r, m) = (self.n(), self.c.len(), self.eq.len());
        let na = self.active.len();
        let a = self.a();
        let (j, rows) = self.constraint_jacobian(&a);
        let size = n + r + m + na;
        let mult = DVector::from_iterator(m + na, self.lambda.iter().chain(&self.nu).copied());
        let mut f = DVector::zeros(size);
        let mut k = DMatrix::zeros(size, size);
        // Stationarity in τ and c.
        let st = j.transpose() * &mult;
        f.rows_mut(0, n + r).copy_from(&st);
        f[0] += 1.0;
        // W: the Hessian of λᵀR is diagonal in τ; the tail rows add curvature in c.
        let w = self.eq.hess_diag(&self.tau, &a, &self.lambda);
        for jj in 0..n {
            k[(jj, jj)] = w[jj];
        }
        for (ai, (_, _, curv)) in rows.iter().enumerate() {
            if let Some(cm) = curv {
                let mut block = k.view_mut((n, n), (r, r));
                block += cm * self.nu[ai];
            }
        }
        // Feasibility.
        let res = self.eq.residual(&self.tau, &a, &self.c);
        f.rows_mut(n + r, m).copy_from(&res);
        for (ai, (g, _, _)) in rows.iter().enumerate() {
            f[n + r + m + ai] = *g;
        }
        k.view_mut((0, n + r), (n + r, m + na))
            .copy_from(&j.transpose());
        k.view_mut((n + r, 0), (m + na, n + r)).copy_from(&j);
        (f, k)
    }

    /// λ, ν by least squares on the stationarity equations Jᵀ(λ, ν) = −e_0.
    pub(super) fn init_multipliers(&mut self) {
        let (n, r, m) = (self.n(), self.c.len(), self.eq.len());
        let na = self.active.len();
        let (j, _) = self.constraint_jacobian(&self.a());
        let mut rhs = DVector::zeros(n + r);
        rhs[0] = -1.0;
        let x = lstsq(j.transpose(), &rhs, 1e-12).unwrap_or_else(|| DVector::zeros(m + na));
        self.lambda = x.rows(0, m).iter().copied().collect();
        self.nu = x.rows(m, na).iter().copied().collect();
    }

    pub(super) fn candidate(&self) -> Candidate {
        let amp_scale = self
            .a()
            .iter()
            .fold(0.0f64, |m, x| m.max(x.abs()))
            .max(1e-300);
        let res = self.eq.residual(&self.tau, &self.a(), &self.c);
        let feas = res.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        Candidate {
            levels: self.levels.clone(),
            tau: self.tau.clone(),
            c: self.c.clone(),
            residual: feas / amp_scale,
        }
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

    /// Two active entries that track the same extremum (an interior peak that
    /// ran into the start of the tail, say) are one constraint: keep one, add
    /// the multipliers.
    pub(super) fn merge_coincident_extrema(&mut self) {
        let w = 0.25 * self.tail().track_width();
        let mut i = 0;
        while i < self.active.len() {
            let mut j = i + 1;
            while j < self.active.len() {
                let (a, b) = (self.active[i], self.active[j]);
                if !a.envelope
                    && !b.envelope
                    && a.pin.is_none()
                    && b.pin.is_none()
                    && a.sign == b.sign
                    && a.bound == b.bound
                    && (a.tau - b.tau).abs() < w
                {
                    self.active[i].tau = a.tau.min(b.tau);
                    self.active.remove(j);
                    // (before the multipliers exist, only the set is merged)
                    if self.nu.len() > j {
                        self.nu[i] += self.nu[j];
                        self.nu.remove(j);
                    }
                } else {
                    j += 1;
                }
            }
            i += 1;
        }
    }

    /// Pulse durations τ_j − τ_{j+1}.
    fn durations(tau: &[f64]) -> Vec<f64> {
        tau.windows(2).map(|w| w[0] - w[1]).collect()
    }
}

const STALL_WINDOW: usize = 8;
/// ... by at least this fraction, or it gives up.
const STALL_GAIN: f64 = 0.01;

/// Newton on the KKT system for a fixed active set.
pub(super) fn newton_fixed(mut s: State<'_>) -> Option<State<'_>> {
    let eq = s.eq;
    let amp_scale = s.a().iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    // KKT residual norms of the iterations: a start from which the damped steps make no
    // headway (less than STALL_GAIN in STALL_WINDOW iterations) is abandoned at once, so
    // that the caller moves on to a finer start instead of spending all iterations here.
    let mut norms: Vec<f64> = Vec::with_capacity(100);
    for iter in 0..100 {
        let (f, k) = s.system();
        let n = s.n();
        let r = s.c.len();
        let m = eq.len();
        let feas = f
            .rows(n + r, m + s.active.len())
            .iter()
            .fold(0.0f64, |a, x| a.max(x.abs()));
        let stat = f.rows(0, n + r).iter().fold(0.0f64, |a, x| a.max(x.abs()));
        tracing::trace!(
            iter,
            n,
            active = s.active.len(),
            feas,
            stat,
            t_n = s.tau[0],
            "newton"
        );
        if feas <= 1e-13 * amp_scale && stat <= 1e-8 {
            return Some(s);
        }
        let step = lstsq(k, &(-&f), 1e-14)?;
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
        let base = f.norm();
        if iter >= STALL_WINDOW && base > (1.0 - STALL_GAIN) * norms[iter - STALL_WINDOW] {
            tracing::trace!(iter, base, "Newton stalled");
            return None;
        }
        norms.push(base);
        let mut accepted = false;
        let mut t = alpha.max(1e-12);
        for _ in 0..30 {
            let mut trial = State {
                eq,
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
            trial.retrack();
            let (ft, _) = trial.system();
            if ft.norm() < (1.0 - 1e-4 * t) * base {
                s = trial;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            tracing::trace!(active = ?s.active, nu = ?s.nu, "line search failed");
            // No step reduces the residual any more: converged if that happens at the
            // round-off floor, a hundredth of the tolerance away from it.
            return (feas <= 1e-11 * amp_scale && stat <= 1e-8).then_some(s);
        }
        s.merge_coincident_extrema();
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
