//! The constraint equations of chapter 3, referenced at t_n.
//!
//! With τ_j = t_n − t_j, multiplying sU(s) (eq. 3.2) by e^{s t_n} gives
//!
//! F(s) = Σ_j a_j e^{s τ_j} + Σ_k c_k s/(s − z_k)^{l_k+1},
//!
//! whose zeros are those of sU(s) with the same multiplicity (e^{s t_n} never
//! vanishes). The dynamics cancellation constraints (eqs. 3.13–3.16) are
//! F^{(m)}(p) = 0 for m < q at each pole p of multiplicity q:
//!
//! R_{p,m} = Σ_j a_j τ_j^m e^{p τ_j} + Σ_k c_k D_m(p; z_k, l_k) = 0,
//!
//! D_m(p; z, l) = d^m/ds^m [(s − z)^{−l} + z (s − z)^{−l−1}] at s = p.
//!
//! For stable poles every e^{p τ_j} has modulus <= 1, which keeps the Jacobian
//! well conditioned where the t_0-referenced form of eq. 3.16 is not (fast poles
//! give e^{−p t_j} of order e^{20·2}). The tail terms of eq. 3.16 reduce to the
//! k = q term of its β sum: β_q(q) = (q−1)! (eq. 3.17), see [`beta`].
//!
//! Boundary condition (eqs. 3.26, 3.36): without rigid-body poles dy = K Σ a_j
//! (fixed by the final amplitude). With rbp rigid-body poles, the rbp-fold
//! integral of u is F^{(rbp)}(0)/rbp! (the lower derivatives vanish by the
//! constraints), so dy = K/rbp! · R_{0,rbp} — the analytic integral of appendix B
//! without quadrature.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::design::DesignModel;

/// β_q(k) of eq. 3.17: β_1(k) = [k = 1], β_q(k) = β_{q−1}(k) + (k−1) β_{q−1}(k−1).
/// Closed form (q−1)!/(q−k)! for k <= q.
pub fn beta(q: usize, k: usize) -> f64 {
    if q == 0 || k == 0 || k > q {
        return 0.0;
    }
    if q == 1 {
        return if k == 1 { 1.0 } else { 0.0 };
    }
    beta(q - 1, k) + (k as f64 - 1.0) * beta(q - 1, k - 1)
}

/// Real or imaginary part of a complex equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Part {
    Re,
    Im,
}

impl Part {
    fn take(self, z: Complex64) -> f64 {
        match self {
            Part::Re => z.re,
            Part::Im => z.im,
        }
    }
}

/// One real constraint row: part of F^{(m)}(p) − rhs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    pub pole: Complex64,
    pub m: usize,
    pub part: Part,
    pub rhs: f64,
}

/// One real tail parameter: the coefficient (or its real/imaginary part) of
/// τ^l/l! e^{zτ} (and its conjugate).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TailParam {
    pub zero: Complex64,
    pub power: usize,
    pub part: Part,
}

/// The constraint system of a design model and a move.
#[derive(Debug, Clone)]
pub(crate) struct Equations {
    pub rows: Vec<Row>,
    pub tail: Vec<TailParam>,
    /// D matrix: rows × tail params (constant).
    pub d: DMatrix<f64>,
    /// Command level after the pulse train.
    pub u_final: f64,
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// d^m/ds^m (s − z)^{−k} at s = p.
fn dpow(p: Complex64, z: Complex64, k: usize, m: usize) -> Complex64 {
    if k == 0 {
        return if m == 0 {
            Complex64::new(1.0, 0.0)
        } else {
            Complex64::new(0.0, 0.0)
        };
    }
    let rising: f64 = (0..m).map(|i| (k + i) as f64).product();
    let sign = if m.is_multiple_of(2) { 1.0 } else { -1.0 };
    (p - z).powi(-((k + m) as i32)) * (sign * rising)
}

/// D_m(p; z, l) of the module docs.
fn d_term(p: Complex64, z: Complex64, l: usize, m: usize) -> Complex64 {
    dpow(p, z, l, m) + z * dpow(p, z, l + 1, m)
}

impl Equations {
    /// Rows and tail parameters for a design model and move `dy`.
    pub fn new(dm: &DesignModel, dy: f64) -> Equations {
        let mut rows = Vec::new();
        for p in &dm.poles {
            let origin = p.value == Complex64::new(0.0, 0.0);
            for m in 0..p.mult {
                if origin && m == 0 {
                    continue; // Σ a_j = 0 holds by the choice of amplitudes (eq. 3.28)
                }
                rows.push(Row {
                    pole: p.value,
                    m,
                    part: Part::Re,
                    rhs: 0.0,
                });
                if p.is_complex() {
                    rows.push(Row {
                        pole: p.value,
                        m,
                        part: Part::Im,
                        rhs: 0.0,
                    });
                }
            }
            if origin {
                // Boundary condition, eq. 3.36: dy = K/rbp! · F^{(rbp)}(0).
                rows.push(Row {
                    pole: p.value,
                    m: p.mult,
                    part: Part::Re,
                    rhs: dy * factorial(p.mult) / dm.dc_gain,
                });
            }
        }
        let mut tail = Vec::new();
        for z in &dm.zeros {
            for l in 0..z.mult {
                tail.push(TailParam {
                    zero: z.value,
                    power: l,
                    part: Part::Re,
                });
                if z.is_complex() {
                    tail.push(TailParam {
                        zero: z.value,
                        power: l,
                        part: Part::Im,
                    });
                }
            }
        }
        let d = DMatrix::from_fn(rows.len(), tail.len(), |i, k| {
            let r = rows[i];
            let t = tail[k];
            let dz = d_term(r.pole, t.zero, t.power, r.m);
            let val = if t.zero.im > 0.0 {
                let dc = d_term(r.pole, t.zero.conj(), t.power, r.m);
                match t.part {
                    Part::Re => dz + dc,
                    Part::Im => Complex64::new(0.0, 1.0) * (dz - dc),
                }
            } else {
                dz
            };
            r.part.take(val)
        });
        Equations {
            rows,
            tail,
            d,
            u_final: dm.final_level(dy),
        }
    }

    /// Weights w_g of eq. 5.7 at τ = t_f for each exponential of the tail
    /// (grouped as in `initial::envelope_groups`): the envelope of the group is
    /// w_g·|c_g| with |c_g| the modulus of its (complex) coefficient, so
    /// w = 2 t_f^l/l! e^{Re z t_f} for a conjugate pair, t_f^l/l! e^{z t_f} for a
    /// real zero. (Eq. 5.7 as printed omits the modulus and the pair's factor 2.)
    pub fn envelope_weights(&self, tf: f64) -> Vec<f64> {
        let mut w = Vec::new();
        let mut i = 0;
        while i < self.tail.len() {
            let p = self.tail[i];
            let base = tf.powi(p.power as i32) / factorial(p.power) * (p.zero.re * tf).exp();
            if p.zero.im > 0.0 {
                w.push(2.0 * base);
                i += 2;
            } else {
                w.push(base);
                i += 1;
            }
        }
        w
    }

    /// Number of real equations M.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// τ^m e^{pτ} and its first two τ-derivatives.
    fn f(p: Complex64, m: usize, tau: f64) -> [Complex64; 3] {
        let e = (p * tau).exp();
        let mf = m as f64;
        let pw = |k: i32| pow0(tau, k);
        let mi = m as i32;
        let f0 = e * pw(mi);
        let f1 = e * (p * pw(mi) + mf * pw(mi - 1));
        let f2 = e * (p * p * pw(mi) + 2.0 * mf * p * pw(mi - 1) + mf * (mf - 1.0) * pw(mi - 2));
        [f0, f1, f2]
    }

    /// Residuals R(τ, c) − rhs for amplitudes `a` (n+1) at `tau` (n+1, τ_n = 0).
    pub fn residual(&self, tau: &[f64], a: &[f64], c: &[f64]) -> DVector<f64> {
        let mut r = DVector::from_fn(self.rows.len(), |i, _| {
            let row = self.rows[i];
            let mut s = Complex64::new(0.0, 0.0);
            for (&t, &aj) in tau.iter().zip(a) {
                s += Self::f(row.pole, row.m, t)[0] * aj;
            }
            row.part.take(s) - row.rhs
        });
        if !c.is_empty() {
            r += &self.d * DVector::from_column_slice(c);
        }
        r
    }

    /// f_i(τ), f_i'(τ) and f_i''(τ) of row i (f_i = part of τ^m e^{pτ}).
    pub fn row_derivatives(&self, i: usize, tau: f64) -> [f64; 3] {
        let row = self.rows[i];
        Self::f(row.pole, row.m, tau).map(|z| row.part.take(z))
    }

    /// f_i(τ_j) = part of τ_j^m e^{p τ_j} for every row i and every τ_j given:
    /// ∂R/∂a_j, the row coefficients of the step amplitudes.
    pub fn values(&self, tau: &[f64]) -> DMatrix<f64> {
        DMatrix::from_fn(self.rows.len(), tau.len(), |i, j| {
            let row = self.rows[i];
            row.part.take(Self::f(row.pole, row.m, tau[j])[0])
        })
    }

    /// ∂R/∂τ_j for the n free τ's (τ_0..τ_{n−1}).
    pub fn jac_tau(&self, tau: &[f64], a: &[f64]) -> DMatrix<f64> {
        let n = tau.len() - 1;
        DMatrix::from_fn(self.rows.len(), n, |i, j| {
            let row = self.rows[i];
            row.part.take(Self::f(row.pole, row.m, tau[j])[1] * a[j])
        })
    }

    /// Σ_i λ_i ∂²R_i/∂τ_j² (the Hessian of λᵀR is diagonal in τ and zero in c).
    pub fn hess_diag(&self, tau: &[f64], a: &[f64], lambda: &[f64]) -> Vec<f64> {
        let n = tau.len() - 1;
        (0..n)
            .map(|j| {
                self.rows
                    .iter()
                    .zip(lambda)
                    .map(|(row, &l)| l * row.part.take(Self::f(row.pole, row.m, tau[j])[2] * a[j]))
                    .sum()
            })
            .collect()
    }

    /// Coefficient of u_i for a piecewise-constant command on cells with
    /// left edges at τ = `edges[i]` (descending, the last edge ends at τ = 0):
    /// the step a_i = u_i − u_{i−1} at edge i, plus the final step to `u_final`.
    pub fn cell_row(&self, row: usize, edges: &[f64]) -> (Vec<f64>, f64) {
        let r = self.rows[row];
        let vals: Vec<Complex64> = edges.iter().map(|&t| Self::f(r.pole, r.m, t)[0]).collect();
        let f_end = Self::f(r.pole, r.m, 0.0)[0];
        let n = edges.len();
        let coeff = (0..n)
            .map(|i| {
                let next = if i + 1 < n { vals[i + 1] } else { f_end };
                r.part.take(vals[i] - next)
            })
            .collect();
        (coeff, r.part.take(f_end))
    }
}

/// τ^k for k >= 0 (with 0^0 = 1), and 0 for k < 0: the powers in the derivatives
/// of τ^m e^{pτ}.
fn pow0(tau: f64, k: i32) -> f64 {
    match k {
        k if k < 0 => 0.0,
        0 => 1.0,
        k => tau.powi(k),
    }
}

/// Value of the tail basis for parameter `t` at τ >= 0, and its τ-derivative.
pub(crate) fn tail_basis(t: &TailParam, tau: f64) -> (f64, f64) {
    let l = t.power;
    let lf = factorial(l);
    let e = (t.zero * tau).exp();
    let pw = |k: i32| pow0(tau, k);
    let phi = e * (pw(l as i32) / lf);
    let dphi = e * (t.zero * pw(l as i32) / lf)
        + e * (if l > 0 {
            pw(l as i32 - 1) / factorial(l - 1)
        } else {
            0.0
        });
    if t.zero.im > 0.0 {
        match t.part {
            Part::Re => (2.0 * phi.re, 2.0 * dphi.re),
            Part::Im => (-2.0 * phi.im, -2.0 * dphi.im),
        }
    } else {
        (phi.re, dphi.re)
    }
}

/// Step amplitudes a_0..a_n of a pulse train with levels L_0..L_{n−1} ending at `u_final`.
pub(crate) fn amplitudes(levels: &[f64], u_final: f64) -> Vec<f64> {
    let mut a = Vec::with_capacity(levels.len() + 1);
    let mut prev = 0.0;
    for &l in levels {
        a.push(l - prev);
        prev = l;
    }
    a.push(u_final - prev);
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_matches_table_3_2() {
        let table = [
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, 2.0, 2.0, 0.0, 0.0, 0.0],
            [1.0, 3.0, 6.0, 6.0, 0.0, 0.0],
            [1.0, 4.0, 12.0, 24.0, 24.0, 0.0],
            [1.0, 5.0, 20.0, 60.0, 120.0, 120.0],
        ];
        for (q, row) in table.iter().enumerate() {
            for (k, &v) in row.iter().enumerate() {
                assert_eq!(beta(q + 1, k + 1), v, "beta_{}({})", q + 1, k + 1);
            }
        }
    }

    /// Eq. 3.16 (t_0-referenced, with the β recursion of 3.17) for a pole p and q_i.
    fn eq_3_16(
        p: Complex64,
        q: usize,
        t: &[f64],
        a: &[f64],
        c: &[Complex64],
        z: &[Complex64],
    ) -> Complex64 {
        let tn = *t.last().unwrap();
        let mut s = Complex64::new(0.0, 0.0);
        for (&tj, &aj) in t.iter().zip(a) {
            s += aj * tj.powi(q as i32 - 1) * (-p * tj).exp();
        }
        let mut tail = Complex64::new(0.0, 0.0);
        for (&ck, &zk) in c.iter().zip(z) {
            tail += ck * tn.powi(q as i32 - 1);
            for k in 1..=q {
                tail += beta(q, k) * ck * zk / (p - zk).powi(k as i32) * tn.powi((q - k) as i32);
            }
        }
        s + (-p * tn).exp() * tail
    }

    /// Our t_n-referenced rows are F^{(m)}(p) with F = e^{s t_n} sU(s); eq. 3.16 is
    /// (−1)^{q−1} (sU)^{(q−1)}(p). Leibniz links the two exactly.
    #[test]
    fn rows_agree_with_eq_3_16_and_beta_recursion() {
        use crate::design::Rep;
        let p = Complex64::new(-0.4, 1.3);
        let z = Complex64::new(-0.2, 0.98);
        let cz = Complex64::new(0.3, -0.7);
        let model = slew_model::Model::from_roots(
            vec![
                slew_model::Root::new(p, 1),
                slew_model::Root::new(p.conj(), 1),
            ],
            vec![],
            1.0,
        )
        .unwrap();
        let dm = crate::design::DesignModel {
            poles: vec![Rep { value: p, mult: 4 }],
            zeros: vec![Rep { value: z, mult: 1 }],
            dc_gain: 1.0,
            rigid: 0,
            plant: model.clone(),
            poles_only: model,
            notes: vec![],
        };
        let eq = Equations::new(&dm, 0.0);
        let t = [0.0, 0.45, 1.1, 1.7];
        let a = [1.0, -2.0, 2.0, -0.6];
        let tn = 1.7;
        let tau: Vec<f64> = t.iter().map(|tj| tn - tj).collect();
        let c = [cz.re, cz.im];
        let ours = eq.residual(&tau, &a, &c);
        for m in 0..4usize {
            let mut want = Complex64::new(0.0, 0.0);
            for i in 0..=m {
                let binom = factorial(m) / (factorial(i) * factorial(m - i));
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                want += binom
                    * tn.powi((m - i) as i32)
                    * (p * tn).exp()
                    * sign
                    * eq_3_16(p, i + 1, &t, &a, &[cz, cz.conj()], &[z, z.conj()]);
            }
            let got = Complex64::new(ours[2 * m], ours[2 * m + 1]);
            assert!(
                (got - want).norm() < 1e-11 * want.norm().max(1.0),
                "m={m}: {got} vs {want}"
            );
        }
    }
}
