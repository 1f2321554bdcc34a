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

mod kkt;

use crate::constraints::Equations;
use crate::initial::Guess;
use crate::tail::Extremum;
use crate::Limits;
use kkt::{newton_fixed, Active, State};

/// A converged candidate.
#[derive(Debug, Clone)]
pub(crate) struct Candidate {
    pub levels: Vec<f64>,
    pub tau: Vec<f64>,
    pub c: Vec<f64>,
    /// Largest constraint residual, relative to the largest amplitude.
    pub residual: f64,
}

/// The actuator-limit inequalities on the tail: (sign, bound, from).
fn tail_inequalities(limits: &Limits) -> Vec<(f64, f64, f64)> {
    vec![(1.0, limits.u_max, 0.0), (-1.0, limits.u_min, 0.0)]
}

/// The eq. 5.7 constraint of a tail-length bound, if any.
fn envelope_constraint(limits: &Limits, settle: Option<crate::TailSettle>) -> Option<Active> {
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
/// Newton iterations from a guess, with an active-set search over the tail
/// inequalities; returns `None` if no active set converges to a feasible point.
pub(crate) fn refine(
    eq: &Equations,
    limits: &Limits,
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
