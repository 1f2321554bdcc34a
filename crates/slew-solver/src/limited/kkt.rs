//! The exact switch times: Newton's method on the KKT conditions of
//!
//! ```text
//! min τ_0  s.t.  R(τ) = rhs      (eqs. 3.16, 3.36 for the levels L_k of w)
//!                S τ = b         (the binding side conditions: fuel, holds)
//! ```
//!
//! with τ_k = t_n − t_k (τ_0 = t_n, τ_n = 0 fixed) and ℒ = τ_0 + λᵀ(R − rhs) + νᵀ(Sτ − b).
//! The side conditions are linear in τ (module docs of [`super`]):
//!
//! - fuel `Σ_k |L_k| (τ_k − τ_{k+1}) = F`: coefficient `|L_k| − |L_{k−1}|` on τ_k;
//! - u pinned at the limit ℓ where segment k starts (a hold, or a touch point where a ramp
//!   turns back at the limit), `u(t_k) = Σ_{i<k} L_i (τ_i − τ_{i+1}) = ℓ`:
//!   coefficient `L_i − L_{i−1}` on τ_i for i < k and `−L_{k−1}` on τ_k (L_{−1} = 0).
//!
//! Stationarity `e_0 + Jᵀλ + Sᵀν = 0` with J = ∂R/∂τ, feasibility, and the Hessian of ℒ,
//! which is diagonal in τ (each τ_k enters R through one term a_k f(τ_k)). A segment that
//! shrinks to nothing is removed and the solve goes on with one switch fewer.

use nalgebra::{DMatrix, DVector};

use super::structure::Segment;
use super::{Extra, Posed};
use crate::constraints::{amplitudes, Equations};

/// An exact candidate.
#[derive(Debug, Clone)]
pub(crate) struct Exact {
    /// Levels L_0..L_{n−1} of w.
    pub levels: Vec<f64>,
    /// τ_0..τ_n (τ_n = 0).
    pub tau: Vec<f64>,
    /// Multipliers of the constraint rows.
    pub lambda: Vec<f64>,
    /// Multipliers of the side conditions, signed so that a binding inequality has >= 0:
    /// the fuel budget first (if any), then the pins in time order.
    pub side_multipliers: Vec<f64>,
}

/// Newton iterations per structure.
const MAX_ITER: usize = 60;

/// Solves from the segments of a grid optimum; the reason when it cannot.
///
/// Structure changes on the way: a segment that shrinks away is removed (a hold that
/// shrinks away leaves a touch point: the next ramp starts pinned at its limit); where u
/// passes an amplitude limit at a turn, a short hold pinned at the limit is inserted (one
/// more duration and one more condition: the hold shrinks away if the optimum only touches).
pub(crate) fn refine(posed: &Posed, mut segs: Vec<Segment>) -> Result<Exact, String> {
    let eq = Equations::new(&posed.dm, posed.dy);
    for _ in 0..16 {
        match newton(posed, &eq, &segs) {
            Outcome::Converged(x) => {
                let Some((k, limit)) = overshoot(posed, &x) else {
                    return Ok(x);
                };
                for (s, t) in segs.iter_mut().zip(x.tau.windows(2)) {
                    s.duration = t[0] - t[1];
                }
                if segs[k].pin.is_some() {
                    return Err(format!("u passes the limit {limit} where it is pinned"));
                }
                let d = 1e-3 * x.tau[0];
                let take = |s: &mut Segment| {
                    let part = (0.5 * d).min(0.25 * s.duration);
                    s.duration -= part;
                    part
                };
                let hold = take(&mut segs[k - 1]) + take(&mut segs[k]);
                segs.insert(
                    k,
                    Segment {
                        level: 0.0,
                        duration: hold,
                        pin: Some(limit),
                    },
                );
            }
            Outcome::Shrunk(k) => segs = without(segs, k)?,
            Outcome::Failed(why) => return Err(why),
        }
    }
    Err("too many structure changes".into())
}

/// `segs` without segment k: equal neighbours merged, coasts at either end dropped, and a
/// removed hold's pin kept as a touch point on the segment after it.
fn without(mut segs: Vec<Segment>, k: usize) -> Result<Vec<Segment>, String> {
    let gone = segs.remove(k);
    if let (Some(pin), Some(next)) = (gone.pin, segs.get_mut(k)) {
        if gone.level == 0.0 && next.level != 0.0 {
            next.pin = Some(pin);
        }
    }
    let mut out: Vec<Segment> = Vec::new();
    for s in segs {
        match out.last_mut() {
            Some(p) if p.level == s.level => p.duration += s.duration,
            _ => out.push(s),
        }
    }
    while out.first().is_some_and(|s| s.level == 0.0) {
        out.remove(0);
    }
    while out.last().is_some_and(|s| s.level == 0.0) {
        out.pop();
    }
    if out.is_empty() {
        return Err("every segment shrank away".into());
    }
    if let Some(first) = out.first_mut() {
        // u(0) = 0 is inside the limits: nothing to pin at the start
        first.pin = None;
    }
    Ok(out)
}

/// The first segment k at whose start u lies beyond an amplitude limit, and that limit.
fn overshoot(posed: &Posed, x: &Exact) -> Option<(usize, f64)> {
    let Extra::Rate { u_min, u_max, .. } = posed.extra else {
        return None;
    };
    let tol = 1e-9 * (u_max - u_min);
    let mut u = 0.0;
    for k in 1..x.levels.len() {
        u += x.levels[k - 1] * (x.tau[k - 1] - x.tau[k]);
        if u > u_max + tol {
            return Some((k, u_max));
        }
        if u < u_min - tol {
            return Some((k, u_min));
        }
    }
    None
}

enum Outcome {
    Converged(Exact),
    /// Segment k shrinks to nothing.
    Shrunk(usize),
    Failed(String),
}

/// The side conditions of a structure: S (rows over τ_0..τ_{n−1}), b, and the sign that
/// makes each multiplier >= 0 when its inequality binds.
fn side_rows(posed: &Posed, segs: &[Segment]) -> (DMatrix<f64>, Vec<f64>, Vec<f64>) {
    let n = segs.len();
    let mut rows: Vec<(Vec<f64>, f64, f64)> = Vec::new();
    let prev = |k: usize| if k == 0 { 0.0 } else { segs[k - 1].level };
    if let Extra::Fuel { budget } = posed.extra {
        let r = (0..n)
            .map(|k| segs[k].level.abs() - prev(k).abs())
            .collect();
        rows.push((r, budget, 1.0));
    }
    for (k, s) in segs.iter().enumerate() {
        if let Some(limit) = s.pin {
            let mut r = vec![0.0; n];
            for (i, ri) in r.iter_mut().enumerate().take(k) {
                *ri = segs[i].level - prev(i);
            }
            r[k] = -prev(k);
            rows.push((r, limit, limit.signum()));
        }
    }
    let s = DMatrix::from_fn(rows.len(), n, |i, j| rows[i].0[j]);
    let b = rows.iter().map(|r| r.1).collect();
    let sign = rows.iter().map(|r| r.2).collect();
    (s, b, sign)
}

/// The KKT residual [stationarity; R − rhs; Sτ − b] at (τ, λ, ν).
fn residual(
    eq: &Equations,
    tau: &[f64],
    a: &[f64],
    s: &DMatrix<f64>,
    b: &[f64],
    lam: &DVector<f64>,
    nu: &DVector<f64>,
) -> DVector<f64> {
    let n = tau.len() - 1;
    let j = eq.jac_tau(tau, a);
    let mut stat = j.transpose() * lam + s.transpose() * nu;
    stat[0] += 1.0;
    let feas = eq.residual(tau, a, &[]);
    let x = DVector::from_column_slice(&tau[..n]);
    let side = s * x - DVector::from_column_slice(b);
    let mut out = DVector::zeros(n + feas.len() + side.len());
    out.rows_mut(0, n).copy_from(&stat);
    out.rows_mut(n, feas.len()).copy_from(&feas);
    out.rows_mut(n + feas.len(), side.len()).copy_from(&side);
    out
}

fn newton(posed: &Posed, eq: &Equations, segs: &[Segment]) -> Outcome {
    let n = segs.len();
    let levels: Vec<f64> = segs.iter().map(|s| s.level).collect();
    let a = amplitudes(&levels, 0.0);
    let mut tau = vec![0.0; n + 1];
    for k in (0..n).rev() {
        tau[k] = tau[k + 1] + segs[k].duration;
    }
    let (s, b, sign) = side_rows(posed, segs);
    let (m, ns) = (eq.len(), s.nrows());
    if n < m + ns {
        return Outcome::Failed(format!(
            "{n} segments cannot meet {m} rows and {ns} side conditions"
        ));
    }
    // Multipliers: least squares of Jᵀλ + Sᵀν = −e_0 at the start.
    let j = eq.jac_tau(&tau, &a);
    let mut g = DMatrix::zeros(n, m + ns);
    g.view_mut((0, 0), (n, m)).copy_from(&j.transpose());
    g.view_mut((0, m), (n, ns)).copy_from(&s.transpose());
    let mut e0 = DVector::zeros(n);
    e0[0] = -1.0;
    let Ok(mult) = g.clone().svd(true, true).solve(&e0, 1e-14) else {
        return Outcome::Failed("no multipliers at the start".into());
    };
    let mut lam = mult.rows(0, m).into_owned();
    let mut nu = mult.rows(m, ns).into_owned();
    let dim = n + m + ns;
    let mut f = residual(eq, &tau, &a, &s, &b, &lam, &nu);
    let feas_scale = posed.dy.abs();
    for _ in 0..MAX_ITER {
        let t_n = tau[0];
        let row_scale: f64 = 1.0 + eq.rows.iter().map(|r| r.rhs.abs()).fold(0.0, f64::max);
        let feas = f.rows(n, m + ns).amax();
        let stat = f.rows(0, n).amax();
        let lam_scale = 1.0 + lam.amax() + nu.amax();
        if feas <= 1e-12 * row_scale && stat <= 1e-9 * lam_scale {
            return Outcome::Converged(Exact {
                levels,
                tau,
                lambda: lam.iter().copied().collect(),
                side_multipliers: nu.iter().zip(&sign).map(|(v, s)| v * s).collect(),
            });
        }
        let j = eq.jac_tau(&tau, &a);
        let hd = eq.hess_diag(&tau, &a, lam.as_slice());
        let mut k = DMatrix::zeros(dim, dim);
        for (i, h) in hd.iter().enumerate() {
            k[(i, i)] = *h;
        }
        k.view_mut((0, n), (n, m)).copy_from(&j.transpose());
        k.view_mut((0, n + m), (n, ns)).copy_from(&s.transpose());
        k.view_mut((n, 0), (m, n)).copy_from(&j);
        k.view_mut((n + m, 0), (ns, n)).copy_from(&s);
        let step = match k.clone().lu().solve(&(-&f)) {
            Some(d) if d.iter().all(|v| v.is_finite()) => d,
            _ => match k.svd(true, true).solve(&(-&f), 1e-14) {
                Ok(d) => d,
                Err(_) => return Outcome::Failed("singular KKT matrix".into()),
            },
        };
        // Largest step that keeps every duration positive (fraction to the boundary).
        let dur = |t: &[f64], k: usize| t[k] - t[k + 1];
        let dstep = |k: usize| step[k] - if k + 1 < n { step[k + 1] } else { 0.0 };
        let mut amax: f64 = 1.0;
        let mut blocking = None;
        for seg in 0..n {
            let (d, dd) = (dur(&tau, seg), dstep(seg));
            if dd < 0.0 {
                let lim = 0.9 * d / -dd;
                if lim < amax {
                    amax = lim;
                    blocking = Some(seg);
                }
            }
        }
        if let Some(seg) = blocking {
            if amax < 1e-2 && dur(&tau, seg) < 1e-3 * t_n {
                return Outcome::Shrunk(seg);
            }
        }
        // Merit: stationarity relative to the multipliers' size, feasibility to the move's.
        let merit = |f: &DVector<f64>, lam_scale: f64| {
            (f.rows(0, n).norm() / lam_scale).powi(2)
                + (f.rows(n, m + ns).norm() / feas_scale).powi(2)
        };
        let norm0 = f.norm();
        let m0 = merit(&f, lam_scale);
        let mut alpha = amax;
        let mut accepted = false;
        for _ in 0..30 {
            let mut t2 = tau.clone();
            for i in 0..n {
                t2[i] += alpha * step[i];
            }
            let l2 = &lam + alpha * step.rows(n, m);
            let n2 = &nu + alpha * step.rows(n + m, ns);
            let f2 = residual(eq, &t2, &a, &s, &b, &l2, &n2);
            let ls2 = 1.0 + l2.amax() + n2.amax();
            if merit(&f2, ls2) < (1.0 - 1e-4 * alpha) * m0 || f2.norm() <= 1e-15 {
                tau = t2;
                lam = l2;
                nu = n2;
                f = f2;
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            if let Some(seg) = (0..n).min_by(|&x, &y| dur(&tau, x).total_cmp(&dur(&tau, y))) {
                if dur(&tau, seg) < 1e-3 * t_n {
                    return Outcome::Shrunk(seg);
                }
            }
            return Outcome::Failed(format!("Newton stalled at a KKT residual of {norm0:.3e}"));
        }
    }
    Outcome::Failed(format!(
        "Newton did not converge in {MAX_ITER} iterations (KKT residual {:.3e})",
        f.norm()
    ))
}
