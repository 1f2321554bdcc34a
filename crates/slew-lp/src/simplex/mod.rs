//! A dense bounded-variable primal simplex for the small LPs of slew whose equalities
//! are homogeneous:
//!
//! max cᵀx  s.t.  A x = 0,  lo ≤ x ≤ hi  (lo_j ≤ 0 ≤ hi_j, infinite bounds allowed),
//!
//! so that x = 0 is feasible and no phase 1 is needed (inequality rows enter as slack
//! columns with their bounds). Revised simplex on the explicit basis inverse, updated by
//! Gauss–Jordan pivots and recomputed every [`REFACTOR`] pivots. A nonbasic variable sits
//! at a bound or, until it first moves, at 0 (then it may move either way); a move that
//! ends at the entering variable's own bound is a bound flip and keeps the basis and
//! the reduced costs. Dantzig pricing, Harris's two-pass ratio test, and Bland's rule
//! after a run of degenerate pivots. The answer is a vertex (every nonbasic variable
//! that could improve the objective is at a bound), with its reduced costs d = c − Aᵀy:
//! the multipliers of the bounds that hold.

use nalgebra::{DMatrix, DVector};

use crate::{LpError, SolverStatus};

/// Pivots between recomputations of the basis inverse.
const REFACTOR: usize = 100;
/// Degenerate pivots in a row before Bland's rule takes over.
const DEGENERATE_RUN: usize = 8;

/// An optimal vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Vertex {
    /// The primal solution.
    pub x: Vec<f64>,
    /// Reduced costs d = c − Aᵀy (0 on the basic columns): ∂(cᵀx)/∂x_j along the
    /// constraints, so a variable held at its upper bound has d_j ≥ 0, at its lower
    /// bound d_j ≤ 0.
    pub reduced: Vec<f64>,
    /// The optimal objective cᵀx.
    pub objective: f64,
    /// The basic columns, one per row: with `x`, a warm start for a problem of the
    /// same shape.
    pub basis: Vec<usize>,
}

struct State<'a> {
    a: &'a DMatrix<f64>,
    lo: &'a [f64],
    hi: &'a [f64],
    x: Vec<f64>,
    basis: Vec<usize>,
    /// Row of each basic column, `usize::MAX` for nonbasic ones.
    row_of: Vec<usize>,
    binv: DMatrix<f64>,
}

/// Solves max cᵀx s.t. A x = 0, lo ≤ x ≤ hi (`lo` ≤ 0 ≤ `hi` elementwise), from the
/// basis of `warm` (the answer of a neighbouring problem of the same shape: its
/// nonbasic variables at the same bounds) when that basis is feasible here, else from
/// x = 0.
pub fn maximize(
    a: &DMatrix<f64>,
    c: &[f64],
    lo: &[f64],
    hi: &[f64],
    warm: Option<&Vertex>,
) -> Result<Vertex, LpError> {
    let (m, n) = a.shape();
    if c.len() != n || lo.len() != n || hi.len() != n {
        return Err(LpError::Refused(format!(
            "A is {m}x{n}, but c, lo, hi have {}, {}, {} entries",
            c.len(),
            lo.len(),
            hi.len()
        )));
    }
    if lo.iter().zip(hi).any(|(l, h)| !(*l <= 0.0 && 0.0 <= *h)) {
        return Err(LpError::Refused("x = 0 must lie within the bounds".into()));
    }
    let mut s = match warm.and_then(|w| State::warm(a, lo, hi, w)) {
        Some(s) => s,
        None => State::crash(a, lo, hi)?,
    };
    let scale = a.amax().max(1e-300);
    let dtol = 1e-9 * c.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let mut pivots = 0;
    let mut degenerate = 0;
    let mut d = s.reduced(c);
    for _ in 0..50 * (m + n) {
        // Entering column and direction: a variable that may still move and improves.
        let bland = degenerate >= DEGENERATE_RUN;
        let mut best: Option<(usize, f64)> = None;
        for j in 0..n {
            if s.row_of[j] != usize::MAX {
                continue;
            }
            let dir = if d[j] > dtol && s.x[j] < hi[j] {
                1.0
            } else if d[j] < -dtol && s.x[j] > lo[j] {
                -1.0
            } else {
                continue;
            };
            if bland {
                best = Some((j, dir));
                break;
            }
            if best.is_none_or(|(k, _)| d[j].abs() > d[k].abs()) {
                best = Some((j, dir));
            }
        }
        let Some((j, dir)) = best else {
            let objective = c.iter().zip(&s.x).map(|(c, x)| c * x).sum();
            return Ok(Vertex {
                x: s.x,
                reduced: d,
                objective,
                basis: s.basis,
            });
        };
        // x_B changes by −t·dir·α, α = B⁻¹A_j.
        let alpha = s.column(j);
        let own = if dir > 0.0 {
            hi[j] - s.x[j]
        } else {
            s.x[j] - lo[j]
        };
        let (t, leave) = s.ratio(&alpha, dir, own, scale);
        if !t.is_finite() {
            return Err(LpError::NotSolved(SolverStatus::DualInfeasible));
        }
        s.x[j] += dir * t;
        for (r, &bj) in s.basis.iter().enumerate() {
            s.x[bj] -= dir * t * alpha[r];
        }
        degenerate = if t <= 1e-12 { degenerate + 1 } else { 0 };
        let Some(r) = leave else {
            // bound flip: basis and reduced costs unchanged
            s.x[j] = if dir > 0.0 { hi[j] } else { lo[j] };
            continue;
        };
        // the leaving variable sits exactly at the bound it reached
        let out = s.basis[r];
        s.x[out] = if dir * alpha[r] > 0.0 {
            lo[out]
        } else {
            hi[out]
        };
        s.pivot(r, j, &alpha);
        pivots += 1;
        if pivots % REFACTOR == 0 {
            s.refactor()?;
        }
        d = s.reduced(c);
    }
    Err(LpError::NotSolved(SolverStatus::MaxIterations))
}

impl<'a> State<'a> {
    /// x = 0 with a crash basis: the slack (unit) column of every row that has one, and
    /// for the other rows columns chosen by Gaussian elimination with partial pivoting
    /// on those rows alone.
    fn crash(a: &'a DMatrix<f64>, lo: &'a [f64], hi: &'a [f64]) -> Result<State<'a>, LpError> {
        let (m, n) = a.shape();
        let mut basis = vec![usize::MAX; m];
        for j in 0..n {
            let col = a.column(j);
            let mut nz = col.iter().enumerate().filter(|(_, v)| **v != 0.0);
            if let (Some((r, _)), None) = (nz.next(), nz.next()) {
                if basis[r] == usize::MAX {
                    basis[r] = j;
                }
            }
        }
        let rest: Vec<usize> = (0..m).filter(|&r| basis[r] == usize::MAX).collect();
        let taken: Vec<bool> = (0..n).map(|j| basis.contains(&j)).collect();
        // elimination on the rows without a slack
        let k = rest.len();
        let mut work = DMatrix::from_fn(k, n, |i, j| a[(rest[i], j)]);
        let mut chosen = vec![usize::MAX; k];
        for j in (0..n).filter(|&j| !taken[j]) {
            if chosen.iter().all(|&c| c != usize::MAX) {
                break;
            }
            let Some((p, v)) = (0..k)
                .filter(|&i| chosen[i] == usize::MAX)
                .map(|i| (i, work[(i, j)]))
                .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
            else {
                break;
            };
            if v.abs() <= 1e-9 * a.column(j).amax().max(1e-300) {
                continue;
            }
            chosen[p] = j;
            for i in (0..k).filter(|&i| i != p) {
                let f = work[(i, j)] / v;
                if f != 0.0 {
                    for c in 0..n {
                        work[(i, c)] -= f * work[(p, c)];
                    }
                }
            }
        }
        if chosen.contains(&usize::MAX) {
            return Err(LpError::Refused(
                "the equality rows are rank deficient".into(),
            ));
        }
        for (i, &r) in rest.iter().enumerate() {
            basis[r] = chosen[i];
        }
        let mut row_of = vec![usize::MAX; n];
        for (r, &j) in basis.iter().enumerate() {
            row_of[j] = r;
        }
        let mut s = State {
            a,
            lo,
            hi,
            x: vec![0.0; n],
            basis,
            row_of,
            binv: DMatrix::zeros(m, m),
        };
        s.refactor()?;
        Ok(s)
    }

    /// The basis of `w` with its nonbasic variables at the same bounds (0 if they were
    /// between them), if it is nonsingular and primal feasible here.
    fn warm(a: &'a DMatrix<f64>, lo: &'a [f64], hi: &'a [f64], w: &Vertex) -> Option<State<'a>> {
        let (m, n) = a.shape();
        if w.basis.len() != m || w.x.len() != n {
            return None;
        }
        let mut row_of = vec![usize::MAX; n];
        for (r, &j) in w.basis.iter().enumerate() {
            row_of[j] = r;
        }
        let x = (0..n)
            .map(|j| match w.x[j] {
                v if v == lo[j] || v == hi[j] => v,
                _ => 0.0,
            })
            .collect();
        let mut s = State {
            a,
            lo,
            hi,
            x,
            basis: w.basis.clone(),
            row_of,
            binv: DMatrix::zeros(m, m),
        };
        s.refactor().ok()?;
        let feasible = s.basis.iter().all(|&j| {
            let tol = 1e-9 * (1.0 + s.x[j].abs());
            s.x[j] >= lo[j] - tol && s.x[j] <= hi[j] + tol
        });
        if !feasible {
            return None;
        }
        for &j in &s.basis {
            s.x[j] = s.x[j].clamp(lo[j], hi[j]);
        }
        Some(s)
    }

    /// B⁻¹ from scratch and x_B = −B⁻¹ A_N x_N. Basic unit columns (slacks) take their
    /// rows: with those rows last, B = [[E, 0], [F, D]] (D their diagonal), so
    /// B⁻¹ = [[E⁻¹, 0], [−D⁻¹FE⁻¹, D⁻¹]] needs the inverse of E only.
    fn refactor(&mut self) -> Result<(), LpError> {
        let m = self.basis.len();
        // (position, row) of the basic unit columns, one per row
        let mut unit_row = vec![usize::MAX; m];
        let mut unit_of = vec![usize::MAX; m];
        for (p, &j) in self.basis.iter().enumerate() {
            let col = self.a.column(j);
            let mut nz = col.iter().enumerate().filter(|(_, v)| **v != 0.0);
            if let (Some((r, _)), None) = (nz.next(), nz.next()) {
                if unit_of[r] == usize::MAX {
                    unit_of[r] = p;
                    unit_row[p] = r;
                }
            }
        }
        let rows_e: Vec<usize> = (0..m).filter(|&r| unit_of[r] == usize::MAX).collect();
        let pos_e: Vec<usize> = (0..m).filter(|&p| unit_row[p] == usize::MAX).collect();
        let k = rows_e.len();
        let e = DMatrix::from_fn(k, k, |i, c| self.a[(rows_e[i], self.basis[pos_e[c]])]);
        let einv = invert(e).ok_or_else(|| LpError::Refused("singular basis".into()))?;
        let mut binv = DMatrix::zeros(m, m);
        for (ci, &p) in pos_e.iter().enumerate() {
            for (ri, &r) in rows_e.iter().enumerate() {
                binv[(p, r)] = einv[(ci, ri)];
            }
        }
        for (p, &s) in unit_row.iter().enumerate() {
            if s == usize::MAX {
                continue;
            }
            let dinv = 1.0 / self.a[(s, self.basis[p])];
            binv[(p, s)] = dinv;
            for ri in 0..k {
                let fe: f64 = (0..k)
                    .map(|c| self.a[(s, self.basis[pos_e[c]])] * einv[(c, ri)])
                    .sum();
                binv[(p, rows_e[ri])] = -dinv * fe;
            }
        }
        self.binv = binv;
        let mut rhs = DVector::zeros(m);
        for (j, &xj) in self.x.iter().enumerate() {
            if self.row_of[j] == usize::MAX && xj != 0.0 {
                rhs.axpy(-xj, &self.a.column(j), 1.0);
            }
        }
        let xb = &self.binv * rhs;
        for (r, &j) in self.basis.iter().enumerate() {
            self.x[j] = xb[r];
        }
        Ok(())
    }

    /// α = B⁻¹A_j, over the nonzero entries of A_j.
    fn column(&self, j: usize) -> DVector<f64> {
        let m = self.basis.len();
        let mut out = DVector::zeros(m);
        let (o, b) = (out.as_mut_slice(), self.binv.as_slice());
        for (i, &aij) in self.a.column(j).iter().enumerate() {
            if aij != 0.0 {
                for (x, v) in o.iter_mut().zip(&b[i * m..(i + 1) * m]) {
                    *x += aij * v;
                }
            }
        }
        out
    }

    /// d = c − Aᵀy with yᵀ = c_Bᵀ B⁻¹ (over the basic columns with a cost only).
    fn reduced(&self, c: &[f64]) -> Vec<f64> {
        let m = self.basis.len();
        let mut y = vec![0.0; m];
        for (r, &j) in self.basis.iter().enumerate() {
            if c[j] != 0.0 {
                for (i, yi) in y.iter_mut().enumerate() {
                    *yi += c[j] * self.binv[(r, i)];
                }
            }
        }
        self.a
            .as_slice()
            .chunks_exact(m)
            .enumerate()
            .map(|(j, col)| {
                if self.row_of[j] == usize::MAX {
                    c[j] - col.iter().zip(&y).map(|(a, y)| a * y).sum::<f64>()
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Harris's ratio test: the step t along −dir·α that keeps the basic variables
    /// within their bounds (relaxed by a tolerance in the first pass), and the row that
    /// leaves (`None` when the entering variable reaches its own bound `own` first).
    fn ratio(&self, alpha: &DVector<f64>, dir: f64, own: f64, scale: f64) -> (f64, Option<usize>) {
        let ptol = 1e-9 * alpha.amax().max(1e-300).max(1e-12 * scale);
        let slack = |r: usize, relax: f64| -> Option<f64> {
            let a = dir * alpha[r];
            if a.abs() <= ptol {
                return None;
            }
            let j = self.basis[r];
            let room = if a > 0.0 {
                self.x[j] - self.lo[j] + relax
            } else {
                self.hi[j] - self.x[j] + relax
            };
            Some(room.max(0.0) / a.abs())
        };
        let tol = |r: usize| 1e-9 * (1.0 + self.x[self.basis[r]].abs());
        let m = self.basis.len();
        let bound = (0..m)
            .filter_map(|r| slack(r, tol(r)))
            .fold(f64::INFINITY, f64::min);
        if own <= bound {
            return (own, None);
        }
        if !bound.is_finite() {
            return (f64::INFINITY, None);
        }
        // among the rows that block within the relaxed step, the largest pivot
        let leave = (0..m)
            .filter(|&r| slack(r, 0.0).is_some_and(|t| t <= bound))
            .max_by(|&p, &q| alpha[p].abs().total_cmp(&alpha[q].abs()));
        match leave {
            Some(r) => (slack(r, 0.0).unwrap_or(0.0), Some(r)),
            None => (bound, None),
        }
    }

    /// Column j enters at row r (α = B⁻¹A_j): Gauss–Jordan update of B⁻¹, column by
    /// column of its (column-major) storage.
    fn pivot(&mut self, r: usize, j: usize, alpha: &DVector<f64>) {
        let m = self.basis.len();
        let inv = 1.0 / alpha[r];
        let alpha = alpha.as_slice();
        for col in self.binv.as_mut_slice().chunks_exact_mut(m) {
            let v = col[r] * inv;
            if v != 0.0 {
                for (x, a) in col.iter_mut().zip(alpha) {
                    *x -= a * v;
                }
            }
            col[r] = v;
        }
        let out = self.basis[r];
        self.row_of[out] = usize::MAX;
        self.row_of[j] = r;
        self.basis[r] = j;
    }
}

/// The inverse by Gauss–Jordan elimination with partial pivoting, on the matrix's own
/// (column-major) storage; `None` when a pivot vanishes.
fn invert(b: DMatrix<f64>) -> Option<DMatrix<f64>> {
    let m = b.nrows();
    let mut w = b;
    let mut inv = DMatrix::<f64>::identity(m, m);
    for k in 0..m {
        let p = (k..m).max_by(|&i, &j| w[(i, k)].abs().total_cmp(&w[(j, k)].abs()))?;
        let pivot = w[(p, k)];
        if pivot.abs() <= 1e-14 * w.column(k).amax().max(1e-300) || pivot == 0.0 {
            return None;
        }
        w.swap_rows(k, p);
        inv.swap_rows(k, p);
        // row k /= pivot, then row i −= w[i, k]·(row k) for i ≠ k, column by column
        let f: Vec<f64> = (0..m)
            .map(|i| if i == k { 0.0 } else { w[(i, k)] })
            .collect();
        for mat in [&mut w, &mut inv] {
            for col in mat.as_mut_slice().chunks_exact_mut(m) {
                let v = col[k] / pivot;
                if v != 0.0 {
                    for (x, fi) in col.iter_mut().zip(&f) {
                        *x -= fi * v;
                    }
                }
                col[k] = v;
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests;
