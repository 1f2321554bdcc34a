//! The LP of one horizon (see the parent module) without a tail-length bound, by the
//! dense simplex of [`slew_lp::maximize`].

use nalgebra::DMatrix;

use super::{Lp, LpResult};
use crate::constraints::tail_basis;

impl Lp<'_> {
    /// The LP without a tail-length bound, by the dense simplex of [`slew_lp::maximize`]:
    /// variables (u_1..u_N, c, k, s_τ) with the rows E u + D c + w k = 0 (the
    /// constraint rows per unit move) and Φ(τ)c + ū k − s_τ = 0, s_τ ∈ [u_min, u_max]
    /// (the tail at each sample inside the limits; ū the final level per unit move).
    /// The multipliers of the tail limits are the slacks' reduced costs; `warm` holds
    /// the vertex of the previous horizon (its basis is tried first) and receives this one.
    pub(super) fn vertex(
        &self,
        horizon: f64,
        warm: &mut Option<slew_lp::Vertex>,
    ) -> Option<LpResult> {
        let n = self.cells;
        let r = self.eq.tail.len();
        let m = self.eq.len();
        let ns = self.tail_samples.len();
        let kcol = n + r;
        let nv = kcol + 1 + ns;
        let (edges, final_per_k) = self.grid(horizon);
        let mut a = DMatrix::zeros(m + ns, nv);
        for i in 0..m {
            let (coeff, f_end) = self.eq.cell_row(i, &edges);
            for (j, v) in coeff.into_iter().enumerate() {
                a[(i, j)] = v;
            }
            for k in 0..r {
                a[(i, n + k)] = self.eq.d[(i, k)];
            }
            a[(i, kcol)] = f_end * final_per_k - self.sign * self.eq.rows[i].rhs / self.dy;
        }
        for (t, &tau) in self.tail_samples.iter().enumerate() {
            for (k, p) in self.eq.tail.iter().enumerate() {
                a[(m + t, n + k)] = tail_basis(p, tau).0;
            }
            a[(m + t, kcol)] = final_per_k;
            a[(m + t, kcol + 1 + t)] = -1.0;
        }
        let (l, u) = (self.limits.u_min, self.limits.u_max);
        let inf = f64::INFINITY;
        let lo: Vec<f64> = (0..nv)
            .map(|j| match j {
                j if j < n => l,
                j if j < kcol => -inf,
                j if j == kcol => 0.0,
                _ => l,
            })
            .collect();
        let hi: Vec<f64> = (0..nv)
            .map(|j| if j < n || j > kcol { u } else { inf })
            .collect();
        let mut c = vec![0.0; nv];
        c[kcol] = 1.0;
        let v = slew_lp::maximize(&a, &c, &lo, &hi, warm.as_ref()).ok()?;
        // (inequality, τ, multiplier) of each tail limit that holds
        let limits: Vec<(usize, f64, f64)> = self
            .tail_samples
            .iter()
            .enumerate()
            .map(|(t, &tau)| {
                let j = kcol + 1 + t;
                if v.x[j] >= u && v.reduced[j] > 0.0 {
                    (0, tau, v.reduced[j])
                } else if v.x[j] <= l && v.reduced[j] < 0.0 {
                    (1, tau, -v.reduced[j])
                } else {
                    (0, tau, 0.0)
                }
            })
            .collect();
        let zmax = limits.iter().map(|z| z.2).fold(0.0f64, f64::max);
        let active_tail = limits
            .into_iter()
            .filter(|z| z.2 > 1e-6_f64.max(1e-3 * zmax))
            .collect();
        let res = LpResult {
            k: v.x[kcol],
            u: v.x[..n].to_vec(),
            c: v.x[n..n + r].to_vec(),
            active_tail,
        };
        *warm = Some(v);
        Some(res)
    }
}
