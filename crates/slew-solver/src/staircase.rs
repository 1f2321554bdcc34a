//! The positive-staircase command of thesis 5.3: the framework of chapter 3 with
//! the step amplitudes kept >= 0 (for a negative move, <= 0) instead of at the
//! actuator limits — the time-optimal *positive* input shaper of the design
//! poles, applied to the move.
//!
//! A monotone staircase never overshoots its final level, so the actuator limits
//! hold whenever dy/G(0) is inside them; it cannot come back to zero, so systems
//! with rigid-body poles are rejected. Zeros are not used (no tail).
//!
//! Dynamics cancellation (eqs. 3.16/3.41 at every pole, t_n-referenced as in
//! [`crate::constraints`]) is homogeneous in the amplitudes, so the shortest
//! length does not depend on the move: an LP feasibility test on N cells
//! (non-negative steps at the cell edges) is bisected on the horizon, and its
//! steps start Newton's method on the KKT conditions of
//! min t_n  s.t.  Σ_j a_j τ_j^m e^{p τ_j} = 0,  Σ_j a_j = dy/G(0),
//! with unknown times *and* amplitudes; steps that shrink to zero are removed.

use nalgebra::{DMatrix, DVector};
use slew_lp::{Accuracy, CscMatrix, Solved, SupportedConeT};
use slew_model::linalg::lstsq;

use crate::constraints::Equations;
use crate::design::DesignModel;
use crate::SolveError;

/// Steps of a staircase: times τ_j = t_n − t_j (τ_n = 0) and amplitudes a_j.
#[derive(Debug, Clone)]
pub(crate) struct Staircase {
    pub tau: Vec<f64>,
    pub a: Vec<f64>,
}

/// Is there a staircase of non-negative steps on `cells` cells of `horizon`?
/// Returns its steps (normalised to sum 1) if so.
fn feasible(eq: &Equations, horizon: f64, cells: usize) -> Option<Vec<(f64, f64)>> {
    let n = cells + 1; // steps at every cell edge and at τ = 0
    let h = horizon / cells as f64;
    let taus: Vec<f64> = (0..n).map(|i| horizon - i as f64 * h).collect();
    let m = eq.len();
    let (mut ri, mut ci, mut vv, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..m {
        let vals = eq.values(&taus);
        for (j, &v) in vals.row(i).iter().enumerate() {
            if v != 0.0 {
                ri.push(i);
                ci.push(j);
                vv.push(v);
            }
        }
        b.push(0.0);
    }
    for j in 0..n {
        ri.push(m);
        ci.push(j);
        vv.push(1.0);
    }
    b.push(1.0);
    for j in 0..n {
        ri.push(m + 1 + j);
        ci.push(j);
        vv.push(-1.0);
        b.push(0.0);
    }
    let a = CscMatrix::new_from_triplets(m + 1 + n, n, ri, ci, vv);
    // A small pull towards early steps picks a vertex that uses few cells.
    let q: Vec<f64> = (0..n).map(|j| 1e-3 * j as f64 / n as f64).collect();
    let cones = [
        SupportedConeT::ZeroConeT(m + 1),
        SupportedConeT::NonnegativeConeT(n),
    ];
    let Solved { x, .. } = slew_lp::solve(&q, &a, &b, &cones, Accuracy::Default).ok()?;
    Some(
        taus.iter()
            .zip(&x)
            .filter(|(_, &v)| v > 1e-7)
            .map(|(&t, &v)| (t, v))
            .collect(),
    )
}

/// Shortest horizon with a feasible staircase (bisection), as a start.
fn start(eq: &Equations, dm: &DesignModel, cells: usize) -> Result<Staircase, SolveError> {
    let (slow, _) = dm.time_scales();
    let mut hi = slow;
    let mut tries = 0;
    let mut steps = loop {
        if let Some(s) = feasible(eq, hi, cells) {
            break s;
        }
        hi *= 2.0;
        tries += 1;
        if tries > 30 {
            return Err(SolveError::NoSolution(
                "no positive staircase cancels the design poles".into(),
            ));
        }
    };
    let mut lo = 0.0;
    while hi - lo > hi / (2.0 * cells as f64) {
        let mid = 0.5 * (lo + hi);
        match feasible(eq, mid, cells) {
            Some(s) => {
                hi = mid;
                steps = s;
            }
            None => lo = mid,
        }
    }
    // Merge steps on neighbouring cell edges (a step between two edges).
    let h = hi / cells as f64;
    let mut merged: Vec<(f64, f64)> = Vec::new();
    for (t, v) in steps {
        match merged.last_mut() {
            Some(last) if (last.0 - t).abs() <= 1.5 * h => {
                let w = last.1 + v;
                last.0 = (last.0 * last.1 + t * v) / w;
                last.1 = w;
            }
            _ => merged.push((t, v)),
        }
    }
    // Re-anchor: the first step is at t = 0, the last at t_n.
    let t0 = merged.first().map_or(hi, |s| s.0);
    let tn = merged.last().map_or(0.0, |s| s.0);
    let tau: Vec<f64> = merged.iter().map(|s| s.0 - tn).collect();
    let mut st = Staircase {
        tau,
        a: merged.iter().map(|s| s.1).collect(),
    };
    if st.tau.len() == 1 {
        st.tau[0] = 0.0;
    }
    let _ = t0;
    Ok(st)
}

/// Newton on the KKT conditions; `u_final` is the sum of the steps.
fn refine(eq: &Equations, mut s: Staircase, u_final: f64) -> Option<Staircase> {
    let scale = u_final.abs();
    let m = eq.len();
    let mut lambda = vec![0.0; m + 1];
    let mut first = true;
    for _ in 0..100 {
        let n = s.tau.len() - 1; // free τ_0..τ_{n−1}
        let na = n + 1;
        let vals = eq.values(&s.tau); // m × (n+1): f_i(τ_j)
        let ones = vec![1.0; na];
        let d1 = eq.jac_tau(&s.tau, &ones); // m × n: f_i'(τ_j)
        if first {
            // λ from stationarity in a: Σ_i λ_i f_i(τ_j) + λ_s = 0, and in τ_0.
            let mut g = DMatrix::zeros(n + na, m + 1);
            for j in 0..n {
                for i in 0..m {
                    g[(j, i)] = s.a[j] * d1[(i, j)];
                }
            }
            for j in 0..na {
                for i in 0..m {
                    g[(n + j, i)] = vals[(i, j)];
                }
                g[(n + j, m)] = 1.0;
            }
            let mut rhs = DVector::zeros(n + na);
            rhs[0] = -1.0;
            let x = lstsq(g, &rhs, 1e-12)?;
            lambda = x.iter().copied().collect();
            first = false;
        }
        let lam = DVector::from_column_slice(&lambda[..m]);
        let size = n + na + m + 1;
        let mut f = DVector::zeros(size);
        let mut k = DMatrix::zeros(size, size);
        let w = eq.hess_diag(&s.tau, &s.a, &lambda[..m]);
        let lf1 = d1.transpose() * &lam; // Σ λ f'(τ_j)
        for j in 0..n {
            f[j] = s.a[j] * lf1[j] + if j == 0 { 1.0 } else { 0.0 };
            k[(j, j)] = w[j];
            k[(j, n + j)] = lf1[j];
            k[(n + j, j)] = lf1[j];
            for i in 0..m {
                k[(j, n + na + i)] = s.a[j] * d1[(i, j)];
                k[(n + na + i, j)] = s.a[j] * d1[(i, j)];
            }
        }
        let lf0 = vals.transpose() * &lam;
        for j in 0..na {
            f[n + j] = lf0[j] + lambda[m];
            for i in 0..m {
                k[(n + j, n + na + i)] = vals[(i, j)];
                k[(n + na + i, n + j)] = vals[(i, j)];
            }
            k[(n + j, n + na + m)] = 1.0;
            k[(n + na + m, n + j)] = 1.0;
        }
        let res = &vals * DVector::from_column_slice(&s.a);
        for i in 0..m {
            f[n + na + i] = res[i];
        }
        f[n + na + m] = s.a.iter().sum::<f64>() - u_final;
        let feas = f.rows(n + na, m + 1).amax();
        let stat = f.rows(0, n + na).amax();
        if feas <= 1e-13 * scale && stat <= 1e-9 {
            let cleaned = clean(s.clone(), scale);
            if cleaned.a.len() == s.a.len() {
                return Some(s);
            }
            // Polish once more without the vanished steps.
            s = cleaned;
            first = true;
            continue;
        }
        let step = lstsq(k, &(-&f), 1e-14)?;
        // Fraction to the boundary: steps stay of one sign, times ordered.
        let mut alpha: f64 = 1.0;
        for j in 0..na {
            let da = step[n + j];
            if s.a[j] * da < 0.0 {
                alpha = alpha.min(0.9 * s.a[j].abs() / da.abs());
            }
        }
        for j in 0..n {
            let next = if j + 1 < n { step[j + 1] } else { 0.0 };
            let dd = step[j] - next;
            let d = s.tau[j] - s.tau[j + 1];
            if dd < 0.0 {
                alpha = alpha.min(0.9 * d / -dd);
            }
        }
        let base = f.norm();
        let mut t = alpha;
        let mut accepted = None;
        for _ in 0..30 {
            let mut trial = s.clone();
            for j in 0..n {
                trial.tau[j] += t * step[j];
            }
            for j in 0..na {
                trial.a[j] += t * step[n + j];
            }
            let tl: Vec<f64> = lambda
                .iter()
                .enumerate()
                .map(|(i, l)| l + t * step[n + na + i])
                .collect();
            if residual_norm(eq, &trial, &tl, u_final) < (1.0 - 1e-4 * t) * base {
                accepted = Some((trial, tl));
                break;
            }
            t *= 0.5;
        }
        let (next, tl) = accepted?;
        s = next;
        lambda = tl;
        // Remove steps that vanished (and pulses of zero length).
        let mut j = 0;
        let mut removed = false;
        while j < s.a.len() {
            let gone = s.a[j].abs() <= 1e-12 * scale
                || (j + 1 < s.tau.len() && s.tau[j] - s.tau[j + 1] <= 1e-12 * s.tau[0].max(1e-300));
            if gone && s.a.len() > 1 {
                if j + 1 < s.a.len() && s.a[j].abs() > 1e-12 * scale {
                    // Coincident times: fold the step into its neighbour.
                    let aj = s.a[j];
                    s.a[j + 1] += aj;
                }
                s.a.remove(j);
                if j == s.tau.len() - 1 {
                    s.tau.remove(j - 1);
                    let last = *s.tau.last().unwrap_or(&0.0);
                    s.tau.iter_mut().for_each(|t| *t -= last);
                } else {
                    s.tau.remove(j);
                }
                removed = true;
            } else {
                j += 1;
            }
        }
        if removed {
            first = true;
        }
    }
    None
}

/// Drops vanished steps and folds steps that share a time.
fn clean(s: Staircase, scale: f64) -> Staircase {
    let tn_scale = s.tau[0].max(1e-300);
    let mut out = Staircase {
        tau: Vec::new(),
        a: Vec::new(),
    };
    for (&t, &a) in s.tau.iter().zip(&s.a) {
        match out.tau.last() {
            Some(&last) if (last - t).abs() <= 1e-7 * tn_scale => {
                if let Some(x) = out.a.last_mut() {
                    *x += a;
                }
            }
            _ => {
                out.tau.push(t);
                out.a.push(a);
            }
        }
    }
    // A step that vanished keeps its place only if it is the last one (t_n).
    let mut i = 0;
    while i + 1 < out.a.len() {
        if out.a[i].abs() <= 1e-8 * scale && i > 0 {
            out.a.remove(i);
            out.tau.remove(i);
        } else {
            i += 1;
        }
    }
    out
}

fn residual_norm(eq: &Equations, s: &Staircase, lambda: &[f64], u_final: f64) -> f64 {
    let m = eq.len();
    let n = s.tau.len() - 1;
    let vals = eq.values(&s.tau);
    let ones = vec![1.0; n + 1];
    let d1 = eq.jac_tau(&s.tau, &ones);
    let lam = DVector::from_column_slice(&lambda[..m]);
    let lf1 = d1.transpose() * &lam;
    let lf0 = vals.transpose() * &lam;
    let mut sq = 0.0;
    for j in 0..n {
        let v = s.a[j] * lf1[j] + if j == 0 { 1.0 } else { 0.0 };
        sq += v * v;
    }
    for j in 0..=n {
        let v = lf0[j] + lambda[m];
        sq += v * v;
    }
    let res = &vals * DVector::from_column_slice(&s.a);
    sq += res.norm_squared();
    let sum = s.a.iter().sum::<f64>() - u_final;
    (sq + sum * sum).sqrt()
}

/// The time-optimal positive staircase for a design model without rigid-body poles.
pub(crate) fn staircase(dm: &DesignModel, dy: f64) -> Result<Staircase, SolveError> {
    if dm.rigid > 0 {
        return Err(SolveError::Design(
            "design.staircase needs a system without rigid-body poles: a staircase of steps of one sign cannot bring the command back to zero".into(),
        ));
    }
    let mut poles_only = dm.clone();
    poles_only.zeros.clear();
    let eq = Equations::new(&poles_only, dy);
    let u_final = dm.final_level(dy);
    let mut last = None;
    for cells in [64usize, 128, 256, 512] {
        let s = start(&eq, dm, cells)?;
        let s = Staircase {
            tau: s.tau,
            a: s.a.iter().map(|a| a * u_final).collect(),
        };
        if let Some(s) = refine(&eq, s, u_final) {
            return Ok(s);
        }
        last = Some(cells);
    }
    Err(SolveError::NoSolution(format!(
        "the staircase did not converge (last grid {} cells)",
        last.unwrap_or(0)
    )))
}
