//! Damped Newton iteration with a central-difference Jacobian, for the small square systems
//! that define the unity-magnitude shapers.

use nalgebra::{DMatrix, DVector};

/// Solves `f(x) = 0` from `x0`; `None` if it does not converge to `tol` in 60 iterations.
pub(crate) fn solve(
    f: &dyn Fn(&DVector<f64>) -> DVector<f64>,
    x0: DVector<f64>,
    tol: f64,
) -> Option<DVector<f64>> {
    let mut x = x0;
    let mut fx = f(&x);
    for _ in 0..60 {
        let norm = fx.norm();
        if norm < tol {
            return Some(x);
        }
        let n = x.len();
        let mut jac = DMatrix::zeros(fx.len(), n);
        for j in 0..n {
            let h = 1e-7 * x[j].abs().max(1e-3);
            let mut xp = x.clone();
            xp[j] += h;
            let mut xm = x.clone();
            xm[j] -= h;
            let col = (f(&xp) - f(&xm)) / (2.0 * h);
            jac.set_column(j, &col);
        }
        let step = jac.lu().solve(&(-&fx))?;
        let mut lambda = 1.0;
        loop {
            let xn = &x + &step * lambda;
            let fn_ = f(&xn);
            if fn_.norm() < norm || lambda < 1e-4 {
                x = xn;
                fx = fn_;
                break;
            }
            lambda *= 0.5;
        }
    }
    (fx.norm() < tol).then_some(x)
}
