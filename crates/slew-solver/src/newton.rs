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
use crate::tail::{Extremum, Tail};
use crate::Limits;

/// g_a, ∂g_a/∂c, and the curvature ∂²g_a/∂c² (None when zero).
type TailRow = (f64, Vec<f64>, Curvature);

/// A converged candidate.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub levels: Vec<f64>,
    pub tau: Vec<f64>,
    pub c: Vec<f64>,
    /// Largest constraint residual, relative to the largest amplitude.
    pub residual: f64,
}

/// An active tail inequality: either  sign·(u(τ*) − bound) <= 0  at a tracked
/// local extremum τ* (the actuator limits, eq. 3.38, from = 0), or — with
/// `envelope` — the tail-length bound of eq. 5.7, Σ_g w_g |c_g| <= bound at
/// τ = `from` = t_f.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Active {
    sign: f64,
    bound: f64,
    from: f64,
    /// Where the extremum is (tracked from iteration to iteration).
    tau: f64,
    envelope: bool,
    /// A tail parameter held at zero: on the faces of the eq. 5.7 envelope
    /// (an L1-like ball) some exponentials are switched off altogether.
    pin: Option<usize>,
}

impl Active {
    /// The limit inequality `sign·(u(τ) − bound) <= 0` at the extremum near `tau`.
    fn extremum(sign: f64, bound: f64, from: f64, tau: f64) -> Active {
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

/// The actuator-limit inequalities on the tail: (sign, bound, from).
fn tail_inequalities(limits: Limits) -> Vec<(f64, f64, f64)> {
    vec![(1.0, limits.u_max, 0.0), (-1.0, limits.u_min, 0.0)]
}

/// The eq. 5.7 constraint of a tail-length bound, if any.
fn envelope_constraint(limits: Limits, settle: Option<crate::TailSettle>) -> Option<Active> {
    settle.map(|s| Active {
        sign: 1.0,
        bound: s.fraction * limits.u_max.min(-limits.u_min),
        from: s.time,
        tau: s.time,
        envelope: true,
        pin: None,
    })
}

/// Type of a curvature block added to the c–c part of the KKT matrix.
type Curvature = Option<DMatrix<f64>>;

struct State<'a> {
    eq: &'a Equations,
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
        Tail {
            params: &self.eq.tail,
            coeffs: &self.c,
            u_final: self.eq.u_final,
        }
    }

    /// Moves each active extremum to where it is for the current c.
    fn retrack(&mut self) {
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
    fn envelope_row(&self, act: &Active) -> TailRow {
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
    fn system(&self) -> (DVector<f64>, DMatrix<f64>) {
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
    fn init_multipliers(&mut self) {
        let (n, r, m) = (self.n(), self.c.len(), self.eq.len());
        let na = self.active.len();
        let (j, _) = self.constraint_jacobian(&self.a());
        let mut rhs = DVector::zeros(n + r);
        rhs[0] = -1.0;
        let x = j
            .transpose()
            .svd(true, true)
            .solve(&rhs, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(m + na));
        self.lambda = x.rows(0, m).iter().copied().collect();
        self.nu = x.rows(m, na).iter().copied().collect();
    }

    fn candidate(&self) -> Candidate {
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
    fn merge_coincident_extrema(&mut self) {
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

/// Newton iterations from a guess, with an active-set search over the tail
/// inequalities; returns `None` if no active set converges to a feasible point.
pub(crate) fn refine(
    eq: &Equations,
    limits: Limits,
    settle: Option<crate::TailSettle>,
    guess: &Guess,
) -> Option<Candidate> {
    let ineqs = tail_inequalities(limits);
    let envelope = envelope_constraint(limits, settle);
    let span = limits.u_max - limits.u_min;
    let mut start = State {
        eq,
        levels: guess.levels.clone(),
        tau: guess.tau.clone(),
        c: guess.c.clone(),
        lambda: Vec::new(),
        active: Vec::new(),
        nu: Vec::new(),
    };
    if !eq.tail.is_empty() {
        start.active = from_lp(&start, &ineqs, &guess.active_tail);
        let limit_rows = guess.active_tail.iter().filter(|a| a.0 < 2).count();
        if start.active.is_empty() && limit_rows > 0 {
            // The LP pressed on the limits where the exact tail has no extremum
            // near its samples: start from the extrema closest to the limits.
            let dof = (start.n() + start.c.len()).saturating_sub(eq.len());
            let mut near = violations(&start, &ineqs, -0.05 * span);
            near.truncate(dof);
            start.active = near;
        }
        if let Some(e) = envelope.filter(|_| guess.active_tail.iter().any(|a| a.0 == 2)) {
            start.active.push(e);
            // Exponentials the LP switched off stay off (pinned at zero).
            let w = eq.envelope_weights(e.from);
            for (grp, &wg) in crate::initial::envelope_groups(eq).iter().zip(&w) {
                let mag = grp
                    .iter()
                    .map(|&k| start.c[k] * start.c[k])
                    .sum::<f64>()
                    .sqrt();
                if wg * mag <= 1e-4 * e.bound {
                    for &k in grp {
                        start.c[k] = 0.0;
                        start.active.push(Active {
                            sign: 1.0,
                            bound: 0.0,
                            from: -1.0,
                            tau: -1.0,
                            envelope: false,
                            pin: Some(k),
                        });
                    }
                }
            }
        }
    }
    tracing::trace!(active = ?start.active, lp = ?guess.active_tail, "initial tail active set");
    // Each entry: an active set and the point to start from (its parent's solution).
    type Point = (Vec<f64>, Vec<f64>, Vec<f64>);
    let mut queue: Vec<(Vec<Active>, Point)> = vec![(
        start.active.clone(),
        (start.levels.clone(), start.tau.clone(), start.c.clone()),
    )];
    let mut tried: Vec<Vec<Active>> = Vec::new();
    let mut best: Option<Candidate> = None;
    while let Some((set, (levels, tau, c))) = queue.pop() {
        if tried.len() >= 40 {
            break;
        }
        if tried.iter().any(|t| same_set(t, &set, span)) {
            continue;
        }
        tried.push(set.clone());
        let mut s = State {
            eq,
            levels,
            tau,
            c,
            lambda: Vec::new(),
            active: set,
            nu: Vec::new(),
        };
        s.retrack();
        // two entries of the set may have tracked onto one extremum (a duplicate row)
        s.merge_coincident_extrema();
        s.init_multipliers();
        let Some(s) = newton_fixed(s) else { continue };
        if eq.tail.is_empty() {
            return Some(s.candidate());
        }
        let width = s.tail().track_width();
        let mut new: Vec<Active> = violations(&s, &ineqs, 1e-10 * span)
            .into_iter()
            .filter(|v| {
                !s.active.iter().any(|a| {
                    !a.envelope
                        && a.sign == v.sign
                        && a.bound == v.bound
                        && (a.tau - v.tau).abs() < width
                })
            })
            .collect();
        if let Some(e) = envelope {
            let over = s.envelope_row(&e).0 > 1e-10 * span;
            if over && !s.active.iter().any(|a| a.envelope) {
                new.push(e);
            }
        }
        // Inequality multipliers must be >= 0; a pinned (switched-off) group is
        // optimal while its multipliers lie in the envelope's subdifferential,
        // ‖μ_g‖ <= ν_env·w_g, else it is released (added to `negative`).
        let mut negative: Vec<usize> = (0..s.nu.len())
            .filter(|&i| s.active[i].pin.is_none() && s.nu[i] < -1e-9)
            .collect();
        if let Some(ie) = s.active.iter().position(|a| a.envelope) {
            let w = eq.envelope_weights(s.active[ie].from);
            for (grp, &wg) in crate::initial::envelope_groups(eq).iter().zip(&w) {
                let idx: Vec<usize> = grp
                    .iter()
                    .filter_map(|&k| s.active.iter().position(|a| a.pin == Some(k)))
                    .collect();
                if idx.len() == grp.len() {
                    let mu = idx.iter().map(|&i| s.nu[i] * s.nu[i]).sum::<f64>().sqrt();
                    if mu > s.nu[ie].max(0.0) * wg * (1.0 + 1e-6) + 1e-9 {
                        negative.push(idx[0]);
                    }
                }
            }
        }
        tracing::trace!(
            t_n = s.tau[0],
            active = s.active.len(),
            violations = new.len(),
            negative = negative.len(),
            "active set converged"
        );
        if new.is_empty() && negative.is_empty() {
            let cand = s.candidate();
            if best.as_ref().is_none_or(|b| cand.tau[0] < b.tau[0]) {
                best = Some(cand);
            }
            break;
        }
        // Drop constraints with negative multipliers.
        let here: Point = (s.levels.clone(), s.tau.clone(), s.c.clone());
        for &i in &negative {
            let mut next = s.active.clone();
            match s.active[i].pin {
                // Release the whole group of a pinned parameter.
                Some(k) => {
                    let grp = crate::initial::envelope_groups(eq)
                        .into_iter()
                        .find(|g| g.contains(&k))
                        .unwrap_or_default();
                    next.retain(|a| a.pin.is_none_or(|p| !grp.contains(&p)));
                }
                None => {
                    next.remove(i);
                }
            }
            queue.push((next, here.clone()));
        }
        // Add violated extrema; with too many for the degrees of freedom, try
        // every subset of the right size that contains a new one.
        if !new.is_empty() {
            let mut union = s.active.clone();
            union.extend(new.iter().copied());
            let dof = (s.n() + s.c.len()).saturating_sub(eq.len());
            if union.len() <= dof {
                queue.push((union, here.clone()));
            } else {
                for subset in subsets(union.len(), dof) {
                    let pick: Vec<Active> = subset.iter().map(|&i| union[i]).collect();
                    if pick.iter().any(|p| new.contains(p)) {
                        queue.insert(0, (pick, here.clone()));
                    }
                }
            }
        }
    }
    best
}

/// Index subsets of {0..n} of size k (n is small).
fn subsets(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    if k == 0 || k > n || n > 12 {
        return out;
    }
    let mut idx: Vec<usize> = (0..k).collect();
    loop {
        out.push(idx.clone());
        let mut i = k;
        while i > 0 && idx[i - 1] == n - k + i - 1 {
            i -= 1;
        }
        if i == 0 {
            break;
        }
        idx[i - 1] += 1;
        for j in i..k {
            idx[j] = idx[j - 1] + 1;
        }
    }
    out
}

fn same_set(a: &[Active], b: &[Active], span: f64) -> bool {
    a.len() == b.len()
        && a.iter().all(|x| {
            (x.envelope && b.iter().any(|y| y.envelope))
                || b.iter().any(|y| {
                    !y.envelope
                        && x.pin == y.pin
                        && x.sign == y.sign
                        && (x.bound - y.bound).abs() <= 1e-12 * span
                        && (x.tau - y.tau).abs() <= 1e-6 * (1.0 + x.tau)
                })
        })
}

/// Iterations over which [`newton_fixed`] must reduce the KKT residual norm ...
const STALL_WINDOW: usize = 8;
/// ... by at least this fraction, or it gives up.
const STALL_GAIN: f64 = 0.01;

/// Newton on the KKT system for a fixed active set.
fn newton_fixed(mut s: State<'_>) -> Option<State<'_>> {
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
        let svd = k.svd(true, true);
        let step = svd.solve(&(-&f), 1e-14).ok()?;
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
            return None;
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

/// Active entries for every local extremum of the tail that is within `slack`
/// of (or beyond) one of the inequalities.
fn violations(s: &State<'_>, ineqs: &[(f64, f64, f64)], slack: f64) -> Vec<Active> {
    let mut out = Vec::new();
    let tail = s.tail();
    for &(sign, bound, from) in ineqs {
        let margin = (bound - s.eq.u_final).abs() * 0.5;
        let window = 0.05 * (bound - s.eq.u_final).abs();
        let keep = |e: &Extremum| e.sign == sign && sign * (e.value - bound) >= slack - window;
        for e in tail.local_extrema_where(from, margin, &keep) {
            if e.sign == sign && sign * (e.value - bound) >= slack {
                out.push(Active::extremum(sign, bound, from, e.tau));
            }
        }
    }
    out
}

/// The local extrema nearest the tail samples the LP found active (its duals),
/// at most as many as the degrees of freedom left by the equality rows.
fn from_lp(
    s: &State<'_>,
    ineqs: &[(f64, f64, f64)],
    lp_active: &[(usize, f64, f64)],
) -> Vec<Active> {
    let tail = s.tail();
    let dof = (s.n() + s.c.len()).saturating_sub(s.eq.len());
    let mut cands: Vec<(f64, Active)> = Vec::new();
    for (idx, &(sign, bound, from)) in ineqs.iter().enumerate() {
        let margin = (bound - s.eq.u_final).abs() * 0.5;
        let near_lp = |e: &Extremum| {
            e.sign == sign
                && lp_active
                    .iter()
                    // The LP samples the tail geometrically (12 % apart), so the
                    // extremum it pressed on may lie up to a sample gap away.
                    .any(|a| {
                        a.0 == idx && (a.1 - e.tau).abs() <= 2.0 * tail.track_width() + 0.15 * a.1
                    })
        };
        let extrema: Vec<_> = tail.local_extrema_where(from, margin, &near_lp);
        for &(i, tau, dual) in lp_active.iter().filter(|a| a.0 == idx) {
            if let Some(e) = extrema.iter().min_by(|a, b| {
                (a.tau - tau)
                    .abs()
                    .partial_cmp(&(b.tau - tau).abs())
                    .unwrap_or(std::cmp::Ordering::Equal)
            }) {
                let _ = i;
                match cands
                    .iter_mut()
                    .find(|c| c.1.sign == sign && c.1.bound == bound && c.1.tau == e.tau)
                {
                    Some(c) => c.0 += dual,
                    None => cands.push((dual, Active::extremum(sign, bound, from, e.tau))),
                }
            }
        }
    }
    cands.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap_or(std::cmp::Ordering::Equal));
    cands.into_iter().take(dof).map(|c| c.1).collect()
}
