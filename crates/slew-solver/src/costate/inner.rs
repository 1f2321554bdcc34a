//! The inner problem min h_T(μ) over μᵀβ = 1 (damped Newton) and the joint Newton on
//! horizon and costate (see the parent module).

use nalgebra::{DMatrix, DVector};

use super::support::{Grid, Point};
use super::Search;

impl Search<'_> {
    /// The curvature of a majoriser of h_T at μ: with |s| <= s²/2|s₀| + |s₀|/2 (the
    /// reweighted least squares of L¹ problems), h(μ+δ) <= h + ∇hᵀδ + ½δᵀWδ on the
    /// grid with W = ½(u_max − u_min) Σ_k ω_k g̃_k g̃_kᵀ/|q_k| (|q_k| floored at 10⁻³ of
    /// its largest value). Positive definite where the Hessian of h_T lacks the
    /// switches that are still to appear.
    pub(super) fn majoriser(&self, grid: &Grid, mu: &DVector<f64>) -> DMatrix<f64> {
        let qs = &grid.g * mu;
        let cells = qs.len() - 1;
        let dt = grid.horizon / cells as f64;
        let floor = 1e-3 * qs.amax().max(1e-300);
        let alpha = 0.5 * (self.limits.u_max - self.limits.u_min);
        let mut scaled = grid.g.clone();
        for (k, mut row) in scaled.row_iter_mut().enumerate() {
            let w = if k == 0 || k == cells { 0.5 * dt } else { dt };
            row *= (alpha * w / qs[k].abs().max(floor)).sqrt();
        }
        scaled.tr_mul(&scaled)
    }

    /// Newton's method on h_T over μᵀβ = 1, damped Levenberg–Marquardt style:
    /// (H + ρW)δ = −∇h with W of [`Search::majoriser`], so that ρ = 1 without H is
    /// a step of reweighted least squares (a descent step even where switches are
    /// missing) and ρ → 0 is Newton's step; a step is kept when it achieves a tenth
    /// of the decrease its model predicts. `reg` is the first ρ; converged when
    /// ‖∇h − hβ‖ <= `tol`·‖∇h‖.
    pub(super) fn newton(
        &self,
        grid: &Grid,
        mut mu: DVector<f64>,
        mut reg: f64,
        tol: f64,
    ) -> Option<(DVector<f64>, Point)> {
        let d = self.d();
        mu /= mu.dot(&self.beta);
        let mut p = self.point(grid, &mu);
        let mut stalled = 0;
        let mut w: Option<DMatrix<f64>> = None;
        for _ in 0..80 {
            // Optimal when ∇h ∥ β, i.e. ∇h = h β (h is homogeneous of degree one).
            let res = &p.grad - &self.beta * p.h;
            tracing::trace!(
                h = p.h,
                res = res.amax() / p.grad.amax(),
                reg,
                switches = p.tau.len(),
                "costate newton"
            );
            if res.amax() <= tol * p.grad.amax().max(1e-300) {
                return Some((mu, p));
            }
            let mut kkt = DMatrix::zeros(d + 1, d + 1);
            let mut model = p.hess.clone();
            if reg > 1e-10 {
                let wm = w.get_or_insert_with(|| self.majoriser(grid, &mu));
                model += &*wm * reg;
            }
            kkt.view_mut((0, 0), (d, d)).copy_from(&model);
            for i in 0..d {
                kkt[(i, d)] = self.beta[i];
                kkt[(d, i)] = self.beta[i];
            }
            let mut rhs = DVector::zeros(d + 1);
            rhs.rows_mut(0, d).copy_from(&(-&p.grad));
            let step = kkt.lu().solve(&rhs)?.rows(0, d).into_owned();
            let pred = -(p.grad.dot(&step) + 0.5 * step.dot(&(&model * &step)));
            let trial = &mu + &step;
            let pt = self.point(grid, &trial);
            let actual = p.h - pt.h;
            let tiny = 1e-14 * p.h.abs();
            if (pred > 0.0 && actual >= 0.1 * pred) || (pred.abs() <= tiny && actual >= -tiny) {
                if actual >= 0.75 * pred {
                    reg *= 0.01;
                }
                // at the round-off floor: as converged as it gets
                stalled = if pred <= tiny { stalled + 1 } else { 0 };
                mu = trial;
                p = pt;
                w = None;
                if stalled >= 3 && res.amax() <= 1e-8 * p.grad.amax() {
                    return Some((mu, p));
                }
            } else {
                reg = (reg * 10.0).max(1e-6);
                if reg > 1e8 {
                    // no step decreases h further: at its accuracy floor if close
                    return (res.amax() <= 1e-3 * p.grad.amax()).then_some((mu, p));
                }
            }
        }
        None
    }

    /// Newton's method on horizon and costate at once (a shooting method): the
    /// stationarity of the inner problem with k* = |dy|,
    ///
    /// F(μ, T) = Nᵀx(μ, T) − |dy|·β = 0,  βᵀμ = 1,
    ///
    /// with ∂(Nᵀx)/∂μ the Hessian H and ∂(Nᵀx)/∂T = L_0 g̃(T) (the first pulse grows);
    /// the T column makes the system regular along μ, where Hμ = 0. Damped by
    /// halving on ‖F‖; `None` when it stalls (the nested search goes on).
    pub(super) fn joint(
        &self,
        mut t: f64,
        mut mu: DVector<f64>,
        mut p: Point,
        tol: f64,
    ) -> Option<(f64, DVector<f64>, Point)> {
        let d = self.d();
        let m = self.eq.len();
        let residual = |p: &Point| (&p.grad - &self.beta * self.target).amax();
        let mut norm = residual(&p);
        let mut vals = Vec::with_capacity(m);
        for _ in 0..30 {
            let done = if tol >= 1e-6 {
                (p.h - self.target).abs() <= tol * self.target
            } else {
                norm <= 1e-12 * p.grad.amax().max(1e-300)
            };
            tracing::trace!(horizon = t, k = p.h, norm, "costate joint");
            if done {
                return Some((t, mu, p));
            }
            self.basis.eval(t, &mut vals);
            let gt = self.to_mu(DVector::from_fn(m, |i, _| vals[i][1]));
            let mut jac = DMatrix::zeros(d + 1, d + 1);
            jac.view_mut((0, 0), (d, d)).copy_from(&p.hess);
            for i in 0..d {
                jac[(i, d)] = p.levels[0] * gt[i];
                jac[(d, i)] = self.beta[i];
            }
            let mut rhs = DVector::zeros(d + 1);
            rhs.rows_mut(0, d)
                .copy_from(&(&self.beta * self.target - &p.grad));
            let step = jac.lu().solve(&rhs)?;
            let mut alpha = 1.0;
            let mut accepted = None;
            for _ in 0..6 {
                let tn = t + alpha * step[d];
                if tn > 0.5 * t && tn < 2.0 * t {
                    let mn = &mu + step.rows(0, d) * alpha;
                    let grid = self.grid(tn);
                    let pn = self.point(&grid, &mn);
                    let nn = residual(&pn);
                    if nn < (1.0 - 1e-4 * alpha) * norm {
                        accepted = Some((tn, mn, pn, nn));
                        break;
                    }
                }
                alpha *= 0.5;
            }
            (t, mu, p, norm) = accepted?;
        }
        None
    }
}
