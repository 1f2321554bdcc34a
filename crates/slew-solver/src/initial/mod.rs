//! A guess-free starting point: the time-optimal problem discretised on N cells
//! is a linear program, solved with Clarabel.
//!
//! For a fixed horizon T, the largest move k*(T) that a piecewise-constant command
//! on N cells can make rest to rest (the rows of [`Equations`] are linear in the
//! cell levels, the tail coefficients and the move) is an LP; k*(T) grows
//! monotonically with T because the reachable set grows, so the shortest T with
//! k*(T) = |dy| is found by regula falsi. The LP optimum is bang-bang except in
//! the cells that hold a switch, which gives the number of switches, their
//! approximate times and the tail: no initial guess from the user, and no
//! assumption on the switch count.

mod vertex;

use slew_lp::{Accuracy, CscMatrix, Solved, SupportedConeT};

use crate::constraints::{tail_basis, Equations};
use crate::design::DesignModel;
use crate::{Limits, SolveError, TailSettle};

/// A starting point for the exact solve.
#[derive(Debug, Clone)]
pub(crate) struct Guess {
    /// Levels L_0..L_{n−1} of the pulse train.
    pub levels: Vec<f64>,
    /// τ_j = T − t_j for j = 0..n (τ_n = 0).
    pub tau: Vec<f64>,
    /// Tail coefficients.
    pub c: Vec<f64>,
    /// Tail inequalities the LP found active (index into
    /// [`crate::newton::tail_inequalities`], τ of the sample, dual value).
    pub active_tail: Vec<(usize, f64, f64)>,
}

struct LpResult {
    k: f64,
    u: Vec<f64>,
    c: Vec<f64>,
    active_tail: Vec<(usize, f64, f64)>,
}

/// The LP of one horizon.
struct Lp<'a> {
    eq: &'a Equations,
    dm: &'a DesignModel,
    limits: Limits,
    sign: f64,
    dy: f64,
    cells: usize,
    tail_samples: Vec<f64>,
    settle: Option<TailSettle>,
}

impl Lp<'_> {
    /// The cell edges τ_i = T − i·T/n (i = 0..n−1) of horizon T, and the final value of the
    /// command per unit of the LP's scale variable k (sign/dc_gain without rigid-body poles,
    /// else 0: the command ends at zero).
    fn grid(&self, horizon: f64) -> (Vec<f64>, f64) {
        let n = self.cells;
        let h = horizon / n as f64;
        let edges = (0..n).map(|i| horizon - i as f64 * h).collect();
        let final_per_k = if self.dm.rigid == 0 {
            self.sign / self.dm.dc_gain
        } else {
            0.0
        };
        (edges, final_per_k)
    }

    fn solve(&self, horizon: f64, accuracy: Accuracy) -> Option<LpResult> {
        let n = self.cells;
        let r = self.eq.tail.len();
        let groups = envelope_groups(self.eq);
        let env = self.settle.map(|s| (s, self.eq.envelope_weights(s.time)));
        let ns = if env.is_some() { groups.len() } else { 0 };
        let nv = n + r + 1 + ns;
        let kcol = n + r;
        let (edges, final_per_k) = self.grid(horizon);
        let (mut ri, mut ci, mut vv) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::new();
        let push = |row: usize,
                    col: usize,
                    v: f64,
                    ri: &mut Vec<usize>,
                    ci: &mut Vec<usize>,
                    vv: &mut Vec<f64>| {
            if v != 0.0 {
                ri.push(row);
                ci.push(col);
                vv.push(v);
            }
        };
        let m = self.eq.len();
        for i in 0..m {
            let (coeff, f_end) = self.eq.cell_row(i, &edges);
            for (j, v) in coeff.into_iter().enumerate() {
                push(i, j, v, &mut ri, &mut ci, &mut vv);
            }
            for k in 0..r {
                push(i, n + k, self.eq.d[(i, k)], &mut ri, &mut ci, &mut vv);
            }
            let rhs_per_k = self.sign * self.eq.rows[i].rhs / self.dy;
            push(
                i,
                kcol,
                f_end * final_per_k - rhs_per_k,
                &mut ri,
                &mut ci,
                &mut vv,
            );
            b.push(0.0);
        }
        let mut row = m;
        let mut tail_rows: Vec<(usize, usize, f64)> = Vec::new(); // (row, inequality, τ)
        for j in 0..n {
            push(row, j, 1.0, &mut ri, &mut ci, &mut vv);
            b.push(self.limits.u_max);
            push(row + 1, j, -1.0, &mut ri, &mut ci, &mut vv);
            b.push(-self.limits.u_min);
            row += 2;
        }
        for &tau in &self.tail_samples {
            let phis: Vec<f64> = self.eq.tail.iter().map(|p| tail_basis(p, tau).0).collect();
            for (ineq, (sgn, bound)) in [(1.0, self.limits.u_max), (-1.0, -self.limits.u_min)]
                .into_iter()
                .enumerate()
            {
                for (k, &f) in phis.iter().enumerate() {
                    push(row, n + k, sgn * f, &mut ri, &mut ci, &mut vv);
                }
                push(row, kcol, sgn * final_per_k, &mut ri, &mut ci, &mut vv);
                b.push(bound);
                tail_rows.push((row, ineq, tau));
                row += 1;
            }
        }
        push(row, kcol, -1.0, &mut ri, &mut ci, &mut vv);
        b.push(0.0);
        row += 1;
        // Eq. 5.7: Σ_k w_k |c_k| <= fraction·u_lim, with s_k >= |c_k| (real
        // zeros: two rows; complex pairs: a second-order cone after the rows).
        let mut soc = Vec::new();
        if let Some((settle, w)) = &env {
            let scol = n + r + 1;
            for (g, grp) in groups.iter().enumerate() {
                if grp.len() == 1 {
                    for sgn in [1.0, -1.0] {
                        push(row, n + grp[0], sgn, &mut ri, &mut ci, &mut vv);
                        push(row, scol + g, -1.0, &mut ri, &mut ci, &mut vv);
                        b.push(0.0);
                        row += 1;
                    }
                }
            }
            for (g, &wg) in w.iter().enumerate() {
                push(row, scol + g, wg, &mut ri, &mut ci, &mut vv);
            }
            b.push(settle.fraction * self.limits.u_max.min(-self.limits.u_min));
            tail_rows.push((row, 2, settle.time));
            row += 1;
            for (g, grp) in groups.iter().enumerate() {
                if grp.len() == 2 {
                    push(row, scol + g, -1.0, &mut ri, &mut ci, &mut vv);
                    push(row + 1, n + grp[0], -1.0, &mut ri, &mut ci, &mut vv);
                    push(row + 2, n + grp[1], -1.0, &mut ri, &mut ci, &mut vv);
                    b.extend([0.0, 0.0, 0.0]);
                    row += 3;
                    soc.push(SupportedConeT::SecondOrderConeT(3));
                }
            }
        }
        let soc_rows = 3 * soc.len();
        let a = CscMatrix::new_from_triplets(row, nv, ri, ci, vv);
        let mut q = vec![0.0; nv];
        q[kcol] = -1.0;
        let mut cones = vec![
            SupportedConeT::ZeroConeT(m),
            SupportedConeT::NonnegativeConeT(row - m - soc_rows),
        ];
        cones.extend(soc);
        // A start needs switch positions to a fraction of a cell, not 1e-8.
        let Solved { x, z } = slew_lp::solve(&q, &a, &b, &cones, accuracy).ok()?;
        let zmax = tail_rows
            .iter()
            .map(|&(row, _, _)| z[row])
            .fold(0.0f64, f64::max);
        let active_tail = tail_rows
            .iter()
            .filter(|&&(row, _, _)| z[row] > 1e-6_f64.max(1e-3 * zmax))
            .map(|&(row, ineq, tau)| (ineq, tau, z[row]))
            .collect();
        Some(LpResult {
            k: x[kcol],
            u: x[..n].to_vec(),
            c: x[n..n + r].to_vec(),
            active_tail,
        })
    }
}

/// Where the horizon bracket starts and which solver its LPs use.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Bracket {
    /// The first horizon tried (else one from the time scales).
    pub hint: Option<f64>,
    /// The dense simplex (an exact vertex, a fraction of the interior-point cost; not
    /// with a tail-length bound) instead of Clarabel, whose solution is central where
    /// the LP's optimum is not unique: a different start.
    pub simplex: bool,
}

/// Finds the discretised time-optimal command and turns it into a guess.
pub(crate) fn guess(
    eq: &Equations,
    dm: &DesignModel,
    limits: &Limits,
    dy: f64,
    cells: usize,
    settle: Option<TailSettle>,
    bracket: Bracket,
) -> Result<Guess, SolveError> {
    let hint = bracket.hint;
    let (slow, fast) = dm.time_scales();
    let tail_samples = tail_samples(dm, settle);
    let lp = Lp {
        eq,
        dm,
        limits: limits.clone(),
        sign: dy.signum(),
        dy,
        cells,
        tail_samples,
        settle,
    };
    let target = dy.abs();
    let mut solves = 0usize;
    // Bracket T* (k*(lo) < |dy| <= k*(hi)) and close it by a secant on
    // log k*(T) against log T, aiming alternately just above and just below
    // |dy| so that both ends close in; bisection (geometric) when a step would
    // leave the bracket.
    let mut lo: Option<(f64, f64)> = None;
    let mut hi: Option<(f64, LpResult)> = None;
    let mut last: Option<(f64, f64)> = None;
    let mut t = hint.unwrap_or((slow * 0.5).max(fast));
    let rel_tol = 1.0 / cells as f64;
    // Without tail rows the bracket's LPs skip iterative refinement (20-35 % fewer
    // instructions, same start). With them, refinement stays: the tail multipliers seed the
    // Newton solve's active set, and cruder ones cost more there and more IPM iterations here.
    let accuracy = if lp.tail_samples.is_empty() {
        Accuracy::Bracket
    } else {
        Accuracy::Start
    };
    // the last vertex: its basis starts the next horizon's simplex
    let mut warm = None;
    let vertex = bracket.simplex && settle.is_none();
    for round in 0..60 {
        solves += 1;
        // The simplex refuses numerically rank-deficient rows (fast poles over a long
        // horizon); the interior-point solver takes those.
        let res = if vertex {
            lp.vertex(t, &mut warm).or_else(|| lp.solve(t, accuracy))
        } else {
            lp.solve(t, accuracy)
        };
        let k = res.as_ref().map_or(0.0, |r| r.k.max(0.0));
        tracing::trace!(round, horizon = t, k, target, "LP horizon");
        if k >= target {
            if let Some(r) = res {
                hi = Some((t, r));
            }
        } else {
            lo = Some((t, k));
        }
        if let (Some((l, _)), Some((h, _))) = (lo, hi.as_ref()) {
            if *h - l <= rel_tol * *h {
                break;
            }
        }
        // Propose the next horizon.
        let aim = target
            * if round % 2 == 0 {
                1.0 + 0.3 * rel_tol
            } else {
                1.0 - 0.3 * rel_tol
            };
        let mut next = match last {
            Some((t0, k0))
                if k0 > 0.0 && k > 0.0 && (t - t0).abs() > 0.0 && (k - k0).abs() > 0.0 =>
            {
                let alpha = ((k / k0).ln() / (t / t0).ln()).clamp(0.2, 20.0);
                t * (aim / k).powf(1.0 / alpha)
            }
            _ if k >= target => t * 0.25,
            _ => t * 4.0,
        };
        next = next.clamp(t / 8.0, t * 8.0);
        match (lo, hi.as_ref()) {
            (Some((l, _)), Some((h, _))) if !(next > l && next < *h) => next = (l * *h).sqrt(),
            (Some((l, _)), None) if next <= l => next = l * 4.0,
            (None, Some((h, _))) if next >= *h => next = *h * 0.25,
            _ => {}
        }
        last = Some((t, k));
        t = next;
        if t > 1e7 * slow {
            return Err(SolveError::NoSolution(format!(
                "no horizon up to {t:.3e} s moves the output by {dy} within the limits"
            )));
        }
        if t < 1e-12 {
            return Err(SolveError::NoSolution(
                "the move needs no time at all; check dy and the gain".into(),
            ));
        }
    }
    let (t_hi, sol) = hi.ok_or_else(|| {
        SolveError::NoSolution("the discretised problem has no feasible horizon".into())
    })?;
    tracing::debug!(
        cells,
        lp_solves = solves,
        samples = lp.tail_samples.len(),
        "LP bracket"
    );
    Ok(extract(&sol, t_hi, limits, cells))
}

/// Tail parameters grouped by exponential: a complex pair (α, β) or a real one.
pub(crate) fn envelope_groups(eq: &Equations) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < eq.tail.len() {
        if eq.tail[i].zero.im > 0.0 {
            out.push(vec![i, i + 1]);
            i += 2;
        } else {
            out.push(vec![i]);
            i += 1;
        }
    }
    out
}

/// τ samples for the tail constraint of the LP (the exact solve then enforces
/// the true extremum): dense near t_n, where the tail is largest, then growing
/// geometrically by 12 % per sample out to six of the slowest zero time constants.
fn tail_samples(dm: &DesignModel, settle: Option<TailSettle>) -> Vec<f64> {
    if dm.zeros.is_empty() {
        return Vec::new();
    }
    let mut slowest: f64 = 0.0;
    let mut step = f64::INFINITY;
    for z in &dm.zeros {
        slowest = slowest.max(z.mult as f64 / -z.value.re);
        if z.value.im > 0.0 {
            step = step.min(2.0 * std::f64::consts::PI / z.value.im / 12.0);
        }
        step = step.min(0.25 / -z.value.re);
    }
    let _ = settle;
    let horizon = 6.0 * slowest;
    let mut out = vec![0.0];
    let mut t = 0.0;
    let mut h = step;
    while t < horizon && out.len() < 2000 {
        t += h;
        h *= 1.12;
        out.push(t);
    }
    out.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    out
}

/// Bang-bang projection of the LP's cell levels: runs at a limit are pulses;
/// a run of fractional cells becomes the switch (or short pulse) that keeps its area.
fn extract(sol: &LpResult, horizon: f64, limits: &Limits, cells: usize) -> Guess {
    let h = horizon / cells as f64;
    let span = limits.u_max - limits.u_min;
    let tol = 1e-4 * span;
    let at = |v: f64| {
        if (v - limits.u_max).abs() <= tol {
            Some(limits.u_max)
        } else if (v - limits.u_min).abs() <= tol {
            Some(limits.u_min)
        } else {
            None
        }
    };
    let other = |l: f64| {
        if l == limits.u_max {
            limits.u_min
        } else {
            limits.u_max
        }
    };
    // Segments of (level, duration) of a bang-bang command with equal area.
    let mut segs: Vec<(f64, f64)> = Vec::new();
    let mut i = 0;
    while i < cells {
        if let Some(l) = at(sol.u[i]) {
            segs.push((l, h));
            i += 1;
            continue;
        }
        let start = i;
        while i < cells && at(sol.u[i]).is_none() {
            i += 1;
        }
        let width = (i - start) as f64 * h;
        let area: f64 = sol.u[start..i].iter().sum::<f64>() * h;
        let prev = segs.last().map(|s| s.0);
        let next = if i < cells { at(sol.u[i]) } else { None };
        // Split [start, i) into a part at `first` and a part at `second`.
        let (first, second) = match (prev, next) {
            (Some(p), Some(n)) if p != n => (p, n),
            (Some(p), _) => (p, other(p)),
            (None, Some(n)) => (other(n), n),
            (None, None) => {
                let l = if area >= 0.0 {
                    limits.u_max
                } else {
                    limits.u_min
                };
                (l, other(l))
            }
        };
        // first·w1 + second·(width − w1) = area
        let w1 = ((area - second * width) / (first - second)).clamp(0.0, width);
        if prev.is_some() && next.is_some() && prev == next {
            // A short pulse of the other level inside a run: centre it.
            let w_other = width - w1;
            segs.push((first, w1 * 0.5));
            segs.push((second, w_other));
            segs.push((first, w1 * 0.5));
        } else {
            segs.push((first, w1));
            segs.push((second, width - w1));
        }
    }
    // Merge equal neighbours and drop empty segments.
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for (l, d) in segs {
        if d <= 1e-9 * h {
            continue;
        }
        match merged.last_mut() {
            Some(last) if last.0 == l => last.1 += d,
            _ => merged.push((l, d)),
        }
    }
    let levels: Vec<f64> = merged.iter().map(|s| s.0).collect();
    let mut tau = Vec::with_capacity(levels.len() + 1);
    let mut t = 0.0;
    for s in &merged {
        tau.push(horizon - t);
        t += s.1;
    }
    tau.push(0.0);
    Guess {
        levels,
        tau,
        c: sol.c.clone(),
        active_tail: sol.active_tail.clone(),
    }
}
