//! Optimality test by Pontryagin's Minimum Principle (thesis 6.2.2), on a
//! state-space realization, independent of the constraint equations.
//!
//! 1. (A, B) is the all-pole modal realization of the design poles ([`crate::modal`],
//!    exponentials in closed form block by block): a SISO pair with
//!    those poles is controllable, hence normal; poles are stable or on the
//!    imaginary axis (unstable ones are rejected before).
//! 2. The state transfer is checked by simulation ([`crate::check`]).
//! 3. The costate runs backwards from t_n so that its exponentials decay:
//!    p(t) = e^{Aᵀ(t_n − t)} p_n, q(t) = Bᵀ p(t) = p_nᵀ e^{A(t_n − t)} B. Every p_n
//!    with q(t_j) = 0 at the interior switches (eq. 6.18) is in the null space of
//!    the matrix of rows (e^{A(t_n − t_j)} B)ᵀ.
//! 4. The Hamiltonian pᵀ(Ax + Bu) must be the same negative constant at t = 0,
//!    at every switch and at t_n (eqs. 6.15, 6.19), with x from exact propagation.
//! 5. q must be negative where u = u_max, positive where u = u_min, and change
//!    sign exactly at the switch times and nowhere else (checked on a grid finer
//!    than 1/50 of the fastest period; with a null space of dimension > 1 the
//!    costate is chosen by a small LP that maximises the sign margin).
//!
//! For commands with a tail the test applies to the pulse train and the final
//! state the tail needs (end of 6.2.2), with that state's transversality
//! condition ([`crate::transversality`]): the costate must also make the tail the
//! best one inside the limits, p_nᵀm_k = Σ_a ν_a s_a φ_k(τ_a) with ν_a >= 0 at the
//! contacts τ_a of the tail with a limit. The unknowns of step 3 are then (p_n, ν).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use slew_model::{linalg, Model};

use crate::modal::Modal;
use crate::transversality::Transversality;
use crate::{Limits, TailTerm};

/// Outcome of the PMP test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PmpStatus {
    /// All five steps of 6.2.2 hold: the unique time-optimal command.
    Optimal,
    /// A step failed; the command is not time-optimal.
    NotOptimal,
    /// The test does not apply to this command.
    NotApplicable,
}

/// What the test found.
#[derive(Debug, Clone, PartialEq)]
pub struct PmpReport {
    pub status: PmpStatus,
    /// Why it failed (empty when optimal).
    pub reason: String,
    /// Time intervals where the switching function has the wrong sign: where
    /// the optimal command needs a pulse of the other level.
    pub wrong_sign: Vec<(f64, f64)>,
}

impl PmpReport {
    fn fail(reason: impl Into<String>) -> Self {
        PmpReport {
            status: PmpStatus::NotOptimal,
            reason: reason.into(),
            wrong_sign: Vec::new(),
        }
    }
}

/// Runs the test on levels L_0..L_{n−1} switching at `t` (t_0 = 0 .. t_n), followed
/// by `tail` (empty without zeros) that settles at `u_final`.
pub fn verify(
    poles_only: &Model,
    levels: &[f64],
    t: &[f64],
    tail: &[TailTerm],
    u_final: f64,
    limits: &Limits,
) -> PmpReport {
    let modal = Modal::new(poles_only);
    let (a, b) = (&modal.ss.a, &modal.ss.b);
    let nx = modal.order();
    let tn = *t.last().unwrap_or(&0.0);
    let n = levels.len();
    if n == 0 || tn <= 0.0 {
        return PmpReport::fail("empty command");
    }
    for &l in levels {
        if l != limits.u_max && l != limits.u_min {
            return PmpReport {
                status: PmpStatus::NotApplicable,
                reason: "pulse train is not bang-bang".into(),
                wrong_sign: Vec::new(),
            };
        }
    }
    // Step 3: null space of the switching conditions and the tail's transversality,
    // in the unknowns (p_n, ν).
    let Some(tv) = Transversality::new(a, b, tail, u_final, limits) else {
        return PmpReport::fail("the tail's zeros coincide with poles");
    };
    let na = tv.contacts.len();
    let interior = &t[1..n];
    let mut rows: Vec<DVector<f64>> = interior
        .iter()
        .map(|&tj| modal.exp_b(tn - tj).resize_vertically(nx + na, 0.0))
        .collect();
    rows.extend(tv.rows(nx));
    let basis = match null_space(&rows, nx + na) {
        Ok(b) => b,
        Err(e) => return PmpReport::fail(e),
    };
    // ν of each basis vector (must combine to ν >= 0), and its costate part p_n.
    let nus: Vec<Vec<f64>> = (0..na)
        .map(|i| basis.iter().map(|bv| bv[nx + i]).collect())
        .collect();
    let basis: Vec<DVector<f64>> = basis.iter().map(|bv| bv.rows(0, nx).into_owned()).collect();
    // Switching-function samples for each basis vector.
    let fastest = poles_only
        .poles
        .iter()
        .map(|p| p.value.norm())
        .fold(0.0, f64::max)
        .max(1e-12);
    let k =
        ((tn * fastest * 50.0 / (2.0 * std::f64::consts::PI)).ceil() as usize).clamp(256, 200_000);
    let dt = tn / k as f64;
    let samples = Samples::new(&modal, &basis, levels, t, limits.u_max, dt, k);
    let d = basis.len();
    // With a multi-dimensional null space the LP sees about 64 evenly spaced samples (its
    // cost grows with the square of its rows), then every sample is checked and the worst
    // offenders join the LP (cutting planes).
    let count = samples.time.len();
    let stride = count.div_ceil(64).max(1);
    let mut coarse: Vec<usize> = (0..count).step_by(stride).collect();
    if count > 0 {
        coarse.push(count - 1);
    }
    let mut weights = Vec::new();
    for _round in 0..6 {
        weights = match choose_costate(&samples, &coarse, &nus) {
            Some(w) => w,
            None => return PmpReport::fail("the switching function does not have the sign the pulse train needs between switches (extra zeros)"),
        };
        if d == 1 && nus.is_empty() {
            break;
        }
        let margin = |i: usize| samples.want[i] * samples.combine(i, &weights);
        let mut bad: Vec<usize> = (0..count).filter(|&i| margin(i) <= 0.0).collect();
        if bad.is_empty() {
            break;
        }
        bad.sort_by(|&a, &b| {
            margin(a)
                .partial_cmp(&margin(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        coarse.extend(bad.into_iter().take(50));
    }
    let p_n: DVector<f64> = basis
        .iter()
        .zip(&weights)
        .fold(DVector::zeros(nx), |acc, (bv, &w)| acc + bv * w);
    let qs: Vec<(f64, f64, f64)> = (0..count)
        .map(|i| {
            (
                samples.time[i],
                samples.want[i],
                samples.combine(i, &weights),
            )
        })
        .collect();
    let qmax = qs.iter().fold(0.0f64, |m, s| m.max(s.2.abs())).max(1e-300);
    // The fit's own accuracy: |q(t_j)| at the switches should be zero; a wrong
    // sign smaller than ten times that is within the resolution of the test.
    let at_switches = interior
        .iter()
        .map(|&tj| p_n.dot(&modal.exp_b(tn - tj)).abs());
    let fit = at_switches.fold(0.0f64, f64::max);
    let tol = (1e-7 * qmax).max(10.0 * fit);
    if qs.iter().any(|s| s.1 * s.2 < -tol) {
        // Runs of wrong-sign samples (samples are in decreasing time).
        let mut runs: Vec<(f64, f64)> = Vec::new();
        let mut open: Option<(f64, f64)> = None;
        for s in &qs {
            if s.1 * s.2 < -tol {
                open = Some(match open {
                    Some((_, hi)) => (s.0, hi),
                    None => (s.0, s.0),
                });
            } else if let Some(run) = open.take() {
                runs.push(run);
            }
        }
        runs.extend(open);
        let first = runs[0];
        let worst = qs.iter().map(|s| s.1 * s.2).fold(f64::INFINITY, f64::min) / qmax;
        // Pad each run by a sample: a pulse needs room to grow.
        for r in runs.iter_mut() {
            *r = ((r.0 - dt).max(0.0), (r.1 + dt).min(tn));
        }
        let mut report = PmpReport::fail(format!(
            "switching function has the wrong sign on t = {:.6}..{:.6} s (by {:.1e} of its peak; a pulse of the other level is needed there)",
            first.0, first.1, -worst
        ));
        report.wrong_sign = runs;
        return report;
    }
    // Step 4: Hamiltonian constant and negative along the command.
    let mut x = DVector::zeros(nx);
    let mut hs = Vec::with_capacity(n + 1);
    for j in 0..n {
        let pj = modal.exp(tn - t[j]).tr_mul(&p_n);
        hs.push(pj.dot(&(a * &x + b * levels[j])));
        modal.step(&mut x, t[j + 1] - t[j], levels[j]);
    }
    hs.push(p_n.dot(&(a * &x + b * levels[n - 1])));
    let h0 = hs[0];
    let hscale = hs.iter().fold(0.0f64, |m, h| m.max(h.abs())).max(1e-300);
    if h0 >= 0.0 || hs.iter().any(|h| (h - h0).abs() > 1e-6 * hscale) {
        return PmpReport::fail(format!("Hamiltonian is not a negative constant along the command (values from {:.3e} to {:.3e})", hs.iter().cloned().fold(f64::INFINITY, f64::min), hs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)));
    }
    PmpReport {
        status: PmpStatus::Optimal,
        reason: String::new(),
        wrong_sign: Vec::new(),
    }
}

/// Orthonormal basis of {p : rᵢᵀ p = 0 ∀i}; error if only p = 0.
fn null_space(rows: &[DVector<f64>], nx: usize) -> Result<Vec<DVector<f64>>, String> {
    if rows.is_empty() {
        return Ok((0..nx)
            .map(|i| DVector::from_fn(nx, |k, _| if k == i { 1.0 } else { 0.0 }))
            .collect());
    }
    let m = rows.len().max(nx);
    let mut q = DMatrix::zeros(m, nx);
    for (i, r) in rows.iter().enumerate() {
        let norm = r.norm().max(1e-300);
        q.row_mut(i).copy_from(&(r / norm).transpose());
    }
    let svd = linalg::svd(q, false, true)
        .ok_or("the switch rows have no SVD (a non-finite entry: the model overflows)")?;
    let vt = svd.v_t.ok_or("SVD failed")?;
    let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
    let mut basis = Vec::new();
    for (i, &s) in svd.singular_values.iter().enumerate() {
        if s <= 1e-7 * smax {
            basis.push(vt.row(i).transpose());
        }
    }
    if basis.is_empty() {
        let smin = svd
            .singular_values
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        return Err(format!("no costate makes the switching function vanish at every switch (smallest singular value {:.1e} of {:.1e})", smin, smax));
    }
    Ok(basis)
}

/// Switching-function samples q_i(t) = p_iᵀ e^{A(t_n − t)} B for each null-space basis
/// vector p_i on a grid of step `dt` backwards from t_n (samples within 2.5 steps of an
/// interior switch left out), with the sign the pulse train needs there (−1 where
/// u = u_max, +1 where u = u_min).
struct Samples {
    time: Vec<f64>,
    want: Vec<f64>,
    /// q_i of sample k at k·d + i (d basis vectors).
    q: Vec<f64>,
    d: usize,
}

impl Samples {
    fn new(
        modal: &Modal,
        basis: &[DVector<f64>],
        levels: &[f64],
        t: &[f64],
        u_max: f64,
        dt: f64,
        k: usize,
    ) -> Samples {
        let (n, d) = (levels.len(), basis.len());
        let tn = t[n];
        let step = modal.exp(dt);
        let mut v = modal.ss.b.clone();
        let mut next = v.clone();
        let mut out = Samples {
            time: Vec::with_capacity(k + 1),
            want: Vec::with_capacity(k + 1),
            q: Vec::with_capacity((k + 1) * d),
            d,
        };
        // t is increasing and time decreasing: `p` counts the t_i <= time, so the
        // switches nearest to time are t[p − 1] and t[p], and the interior ones <= time
        // number p − 1 (t_0 = 0 is one of them) less t_n when it is passed.
        let mut p = n + 1;
        for i in 0..=k {
            let time = tn - i as f64 * dt;
            while p > 0 && t[p - 1] > time {
                p -= 1;
            }
            let close = |q: usize| t.get(q).is_some_and(|&tj| (tj - time).abs() < 2.5 * dt);
            let near = time > 0.0 && time < tn && ((p > 0 && close(p - 1)) || close(p));
            if !near {
                let j = p.saturating_sub(1) - usize::from(p == n + 1);
                out.time.push(time);
                out.want.push(if levels[j.min(n - 1)] == u_max {
                    -1.0
                } else {
                    1.0
                });
                let vs = v.as_slice();
                out.q.extend(basis.iter().map(|bv| {
                    bv.as_slice()
                        .iter()
                        .zip(vs)
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                }));
            }
            step.mul_to(&v, &mut next);
            std::mem::swap(&mut v, &mut next);
        }
        out
    }

    fn q(&self, i: usize) -> &[f64] {
        &self.q[i * self.d..(i + 1) * self.d]
    }

    /// Σ_k w_k q_k at sample i.
    fn combine(&self, i: usize, w: &[f64]) -> f64 {
        self.q(i).iter().zip(w).map(|(a, b)| a * b).sum()
    }
}

/// Picks weights w of the null-space basis so that want·q > 0 on the samples `rows`
/// and every contact multiplier ν_a = Σ_i w_i nus[a][i] is >= 0.
fn choose_costate(samples: &Samples, rows: &[usize], nus: &[Vec<f64>]) -> Option<Vec<f64>> {
    let d = samples.d;
    if d == 1 && nus.is_empty() {
        let score: f64 = rows
            .iter()
            .map(|&i| samples.want[i] * samples.q(i)[0])
            .sum();
        return Some(vec![if score >= 0.0 { 1.0 } else { -1.0 }]);
    }
    // maximise ε s.t. want_k q_k·w >= ε, ν_a·w >= 0, −1 <= w <= 1, 0 <= ε <= d: as the
    // dense simplex wants it, A x = 0 with a slack s >= 0 per inequality (x = 0 is a vertex;
    // the slacks are the first basis), variables (w, ε, s).
    let scale = rows
        .iter()
        .flat_map(|&i| samples.q(i).iter())
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-300);
    let contacts: Vec<(&Vec<f64>, f64)> = nus
        .iter()
        .map(|nu| (nu, nu.iter().fold(0.0f64, |m, x| m.max(x.abs()))))
        .filter(|(_, norm)| *norm > 0.0)
        .collect();
    let m = rows.len() + contacts.len();
    let nv = d + 1 + m;
    let mut a = DMatrix::zeros(m, nv);
    for (row, &i) in rows.iter().enumerate() {
        let want = samples.want[i];
        for (k, &qk) in samples.q(i).iter().enumerate() {
            a[(row, k)] = want * qk / scale;
        }
        a[(row, d)] = -1.0;
    }
    for (row, (nu, norm)) in contacts.iter().enumerate() {
        for (k, &v) in nu.iter().enumerate() {
            a[(rows.len() + row, k)] = v / norm;
        }
    }
    for row in 0..m {
        a[(row, d + 1 + row)] = -1.0;
    }
    let mut c = vec![0.0; nv];
    c[d] = 1.0;
    let mut lo = vec![-1.0; nv];
    let mut hi = vec![1.0; nv];
    lo[d] = 0.0;
    hi[d] = d as f64;
    for j in d + 1..nv {
        lo[j] = 0.0;
        hi[j] = f64::INFINITY;
    }
    let v = slew_lp::maximize(&a, &c, &lo, &hi, None).ok()?;
    if v.x[d] > 1e-9 {
        Some(v.x[..d].to_vec())
    } else {
        None
    }
}
