//! The real modal (Jordan) realization of the design poles that the PMP test
//! (thesis 6.2.2, [`crate::pmp`]) runs on, and its exponentials in closed form,
//! block by block.
//!
//! One block per pole and multiplicity q: for a real pole σ the chain
//! A_b = σI + N (N the ones above the diagonal), for a complex pair σ ± iω
//! A_b = I_q ⊗ R + N ⊗ I_2 with R = [[σ, ω], [−ω, σ]]; the input enters on the
//! last element of each chain. Since N and R commute,
//!
//! e^{A_b τ} = e^{Nτ} ⊗ e^{Rτ},  e^{Rτ} = e^{στ} [[cos ωτ, sin ωτ], [−sin ωτ, cos ωτ]],
//!
//! so block (i, i+k) of the chain is τ^k/k!·e^{Rτ}, and e^{Aτ}B has the entries
//! τ^k/k!·e^{στ}(sin ωτ, cos ωτ): all of order one, which keeps the
//! switching-time rows well conditioned. Every exponential costs O(size²) per
//! block instead of a dense matrix exponential of the whole realization.

use nalgebra::{DMatrix, DVector, RowDVector};
use num_complex::Complex64;
use slew_model::{Model, StateSpace};

/// One Jordan chain of the realization.
#[derive(Debug, Clone, Copy)]
struct Block {
    /// First state of the chain.
    offset: usize,
    sigma: f64,
    /// ω > 0 for a complex pair (2×2 sub-blocks), 0 for a real pole.
    omega: f64,
    /// Multiplicity (chain length).
    q: usize,
}

impl Block {
    /// Sub-block width: 2 for a complex pair, 1 for a real pole.
    fn width(&self) -> usize {
        if self.omega > 0.0 {
            2
        } else {
            1
        }
    }

    fn size(&self) -> usize {
        self.q * self.width()
    }

    /// e^{A_b τ} as a dense size × size matrix.
    fn exp(&self, tau: f64) -> DMatrix<f64> {
        let (w, s) = (self.width(), self.size());
        let e = (self.sigma * tau).exp();
        let r = if w == 2 {
            let (sn, cs) = (self.omega * tau).sin_cos();
            [e * cs, e * sn, -e * sn, e * cs]
        } else {
            [e, 0.0, 0.0, 0.0]
        };
        let mut m = DMatrix::zeros(s, s);
        let mut pw = 1.0; // τ^k/k!
        for k in 0..self.q {
            for i in 0..self.q - k {
                let (r0, c0) = (i * w, (i + k) * w);
                for a in 0..w {
                    for b in 0..w {
                        m[(r0 + a, c0 + b)] = pw * r[a * 2 + b];
                    }
                }
            }
            pw *= tau / (k + 1) as f64;
        }
        m
    }

    /// e^{A_b τ} B_b into `out` (the block's slice).
    fn exp_b(&self, tau: f64, out: &mut [f64]) {
        let e = (self.sigma * tau).exp();
        let (sn, cs) = (self.omega * tau).sin_cos();
        let mut pw = 1.0; // τ^k/k! for chain position q−1−k
        for k in 0..self.q {
            let i = self.q - 1 - k;
            if self.omega > 0.0 {
                out[2 * i] = pw * e * sn;
                out[2 * i + 1] = pw * e * cs;
            } else {
                out[i] = pw * e;
            }
            pw *= tau / (k + 1) as f64;
        }
    }

    /// Φ_b = e^{A_b h} and Γ_b = ∫₀ʰ e^{A_b s} ds B_b.
    fn zoh(&self, a: &DMatrix<f64>, h: f64) -> (DMatrix<f64>, Vec<f64>) {
        let phi = self.exp(h);
        let gamma = if self.q == 1 {
            // ∫₀ʰ e^{zs} ds with z = σ + iω: (sin, cos) parts for a pair.
            let i = integral_exp(Complex64::new(self.sigma, self.omega), h);
            if self.omega > 0.0 {
                vec![i.im, i.re]
            } else {
                vec![i.re]
            }
        } else {
            // Chains (repeated poles): the augmented exponential of Van Loan.
            let s = self.size();
            let mut m = DMatrix::zeros(s + 1, s + 1);
            m.view_mut((0, 0), (s, s))
                .copy_from(&a.view((self.offset, self.offset), (s, s)));
            m[(s - 1, s)] = 1.0;
            let e = (m * h).exp();
            (0..s).map(|i| e[(i, s)]).collect()
        };
        (phi, gamma)
    }
}

/// ∫₀ʰ e^{zs} ds = (e^{zh} − 1)/z, by its series where |zh| is small (no cancellation).
fn integral_exp(z: Complex64, h: f64) -> Complex64 {
    let zh = z * h;
    if zh.norm() < 0.5 {
        // h Σ_k (zh)^k/(k+1)!
        let mut term = Complex64::new(1.0, 0.0);
        let mut sum = term;
        for k in 1..30 {
            term *= zh / (k + 1) as f64;
            sum += term;
            if term.norm() < 1e-17 * sum.norm() {
                break;
            }
        }
        sum * h
    } else {
        (zh.exp() - 1.0) / z
    }
}

/// A block-diagonal matrix stored block by block.
pub(crate) struct BlockDiag {
    blocks: Vec<(usize, DMatrix<f64>)>,
}

impl BlockDiag {
    /// out = M v (plain loops: the blocks are 1×1 to a few 2×2 wide).
    #[inline]
    pub fn mul_to(&self, v: &DVector<f64>, out: &mut DVector<f64>) {
        let (v, out) = (v.as_slice(), out.as_mut_slice());
        for (o, m) in &self.blocks {
            let (o, s) = (*o, m.nrows());
            let ms = m.as_slice(); // column-major: m[(i, j)] = ms[j·s + i]
            let (x, y) = (&v[o..o + s], &mut out[o..o + s]);
            if let ([a, b, c, d], [x0, x1], [y0, y1]) = (ms, x, &mut *y) {
                *y0 = a * x0 + c * x1;
                *y1 = b * x0 + d * x1;
            } else {
                for (i, yi) in y.iter_mut().enumerate() {
                    *yi = x.iter().enumerate().map(|(j, xj)| ms[j * s + i] * xj).sum();
                }
            }
        }
    }

    /// Mᵀ v.
    pub fn tr_mul(&self, v: &DVector<f64>) -> DVector<f64> {
        let mut out = DVector::zeros(v.len());
        for (o, m) in &self.blocks {
            let s = m.nrows();
            out.rows_mut(*o, s).gemv_tr(1.0, m, &v.rows(*o, s), 0.0);
        }
        out
    }
}

/// The modal realization (A, B) of a set of poles.
pub(crate) struct Modal {
    /// (A, B) as dense matrices (C = 0, D = 0: only the state matters).
    pub ss: StateSpace,
    blocks: Vec<Block>,
}

impl Modal {
    /// The realization of the poles of `poles_only` (one block per pole with Im >= 0).
    pub fn new(poles_only: &Model) -> Modal {
        let mut blocks = Vec::new();
        let mut o = 0;
        for p in poles_only.poles.iter().filter(|p| p.value.im >= 0.0) {
            let b = Block {
                offset: o,
                sigma: p.value.re,
                omega: p.value.im,
                q: p.multiplicity,
            };
            o += b.size();
            blocks.push(b);
        }
        let mut a = DMatrix::zeros(o, o);
        let mut b = DVector::zeros(o);
        for blk in &blocks {
            let (w, base) = (blk.width(), blk.offset);
            for k in 0..blk.q {
                let i = base + w * k;
                a[(i, i)] = blk.sigma;
                if w == 2 {
                    a[(i, i + 1)] = blk.omega;
                    a[(i + 1, i)] = -blk.omega;
                    a[(i + 1, i + 1)] = blk.sigma;
                }
                if k + 1 < blk.q {
                    for d in 0..w {
                        a[(i + d, i + d + w)] = 1.0;
                    }
                }
            }
            b[base + blk.size() - 1] = 1.0;
        }
        Modal {
            ss: StateSpace {
                a,
                b,
                c: RowDVector::zeros(o),
                d: 0.0,
            },
            blocks,
        }
    }

    pub fn order(&self) -> usize {
        self.ss.b.len()
    }

    /// e^{Aτ}B.
    pub fn exp_b(&self, tau: f64) -> DVector<f64> {
        let mut out = DVector::zeros(self.order());
        for blk in &self.blocks {
            blk.exp_b(
                tau,
                &mut out.as_mut_slice()[blk.offset..blk.offset + blk.size()],
            );
        }
        out
    }

    /// e^{Aτ}.
    pub fn exp(&self, tau: f64) -> BlockDiag {
        BlockDiag {
            blocks: self.blocks.iter().map(|b| (b.offset, b.exp(tau))).collect(),
        }
    }

    /// Advances x by h with the input held at u: x ← e^{Ah} x + ∫₀ʰ e^{As} ds B u.
    pub fn step(&self, x: &mut DVector<f64>, h: f64, u: f64) {
        for blk in &self.blocks {
            let (phi, gamma) = blk.zoh(&self.ss.a, h);
            let s = blk.size();
            let next = &phi * x.rows(blk.offset, s);
            for (i, g) in gamma.iter().enumerate() {
                x[blk.offset + i] = next[i] + g * u;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_model::Root;

    /// The closed forms agree with dense matrix exponentials of the realization,
    /// with a repeated complex pair, a repeated real pole and a double rigid-body pole.
    #[test]
    fn closed_forms_match_dense_exponentials() {
        let model = Model::from_roots(
            vec![
                Root::new(Complex64::new(-0.3, 2.0), 2),
                Root::new(Complex64::new(-0.3, -2.0), 2),
                Root::new(Complex64::new(-1.5, 0.0), 2),
                Root::new(Complex64::new(0.0, 0.0), 2),
                Root::new(Complex64::new(-0.1, 7.0), 1),
                Root::new(Complex64::new(-0.1, -7.0), 1),
            ],
            vec![],
            1.0,
        )
        .unwrap();
        let m = Modal::new(&model);
        let (a, b) = (&m.ss.a, &m.ss.b);
        let n = m.order();
        assert_eq!(n, 10);
        for tau in [0.0, 1e-3, 0.37, 2.9] {
            let dense = (a * tau).exp();
            assert!((m.exp_b(tau) - &dense * b).amax() < 1e-13, "exp_b at {tau}");
            let v = DVector::from_fn(n, |i, _| (i as f64 * 0.7).sin());
            let mut out = DVector::zeros(n);
            m.exp(tau).mul_to(&v, &mut out);
            assert!((out - &dense * &v).amax() < 1e-13, "exp at {tau}");
            assert!((m.exp(tau).tr_mul(&v) - dense.transpose() * &v).amax() < 1e-13);
            // one held step against Van Loan on the whole realization
            let mut x = v.clone();
            m.step(&mut x, tau, 0.8);
            let mut aug = DMatrix::zeros(n + 1, n + 1);
            aug.view_mut((0, 0), (n, n)).copy_from(a);
            aug.view_mut((0, n), (n, 1)).copy_from(b);
            let e = (aug * tau).exp();
            let want = e.view((0, 0), (n, n)) * &v + e.view((0, n), (n, 1)).column(0) * 0.8;
            assert!((x - want).amax() < 1e-12, "step of {tau}");
        }
    }
}
