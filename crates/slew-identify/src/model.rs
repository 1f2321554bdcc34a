//! The model structures fitted, and their regressors: for given poles the model is linear in
//! its remaining parameters, so a fit needs only the responses of fixed systems to the input.
//!
//! Poles come as modes `(ω, ζ)` (rad/s, damping ratio), each the roots of
//! `D_i(s) = s² + 2ζ_iω_i s + ω_i²` (two real poles when `ζ_i >= 1`). With `v_k = u_k - u_0`
//! the input's deviation from the window's first setpoint (the plant at rest there):
//!
//! - **modal sum** (poles and zeros): `G(s) = Σ_i (a_i + b_i s) / D_i(s) + d`, i.e.
//!   `y_k = Σ_i (a_i p_ik + b_i q_ik) + d v_(k-f) + c`, where `p_i`, `q_i` are the responses
//!   of `1/D_i` and `s/D_i` to `v` held over each period (zero-order hold, exact), sampled at
//!   `t_k` (so they depend on `v_0 .. v_(k-1)`), `f` the feedthrough's delay in samples (slew's
//!   plant reports at `t_k` the position before setpoint `k` acts: `f = 1`) and `c` the
//!   offset. Every proper rational `G` with these poles is one of them (partial fractions);
//!   its zeros are the roots of `d Π_j D_j + Σ_i (a_i + b_i s) Π_(j≠i) D_j`.
//! - **all-pole** (no zeros): `G(s) = g Π_i ω_i² / D_i(s)`, one regressor (the response of
//!   the unit-DC-gain cascade, realised by `slew-model` and discretised exactly) and `c`.

use nalgebra::{DMatrix, DVector};
use slew_model::{Mode, Model, StateSpace};

/// Which transfer function family is fitted (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Structure {
    ModalSum,
    AllPole,
}

impl Structure {
    /// Linear parameters for `n` modes.
    pub fn linear_params(self, n: usize) -> usize {
        match self {
            Structure::ModalSum => 2 * n + 2,
            Structure::AllPole => 2,
        }
    }
}

/// The mode of `(ω, ζ)` in slew's problem-file units.
pub fn mode_of(omega: f64, zeta: f64) -> Mode {
    Mode::new(omega / (2.0 * std::f64::consts::PI), zeta)
}

/// The regressor matrix (one column per linear parameter, in the order of the module doc:
/// `a_1, b_1, .., a_n, b_n, d, c` or `g, c`) for input `u` at period `dt`; `None` when a mode
/// is not finite and positive, or so large that its `A` (entries `ω²`, `2ζω`) overflows (a
/// Levenberg-Marquardt trial step can go there; `e^{A dt}` has no finite value).
pub fn regressors(
    structure: Structure,
    modes: &[(f64, f64)],
    u: &[f64],
    dt: f64,
    f: usize,
) -> Option<DMatrix<f64>> {
    let usable = |w: f64, z: f64| {
        w.is_finite()
            && w > 0.0
            && z.is_finite()
            && z > 0.0
            && (w * w).is_finite()
            && (2.0 * z * w).is_finite()
    };
    if !modes.iter().all(|&(w, z)| usable(w, z)) {
        return None;
    }
    let m = u.len();
    let u0 = u.first().copied().unwrap_or(0.0);
    let cols = structure.linear_params(modes.len());
    let mut x = DMatrix::<f64>::zeros(m, cols);
    match structure {
        Structure::ModalSum => {
            for (i, &(w, z)) in modes.iter().enumerate() {
                let (p, q) = mode_responses(w, z, u, dt);
                x.set_column(2 * i, &p);
                x.set_column(2 * i + 1, &q);
            }
            for k in 0..m {
                x[(k, cols - 2)] = if k >= f { u[k - f] - u0 } else { 0.0 };
            }
        }
        Structure::AllPole => {
            let roots = modes
                .iter()
                .map(|&(w, z)| mode_of(w, z).roots())
                .collect::<Result<Vec<_>, _>>()
                .ok()?
                .concat();
            let ss = Model::from_roots(roots, Vec::new(), 1.0).ok()?.realize();
            x.set_column(0, &response(&ss, u, dt));
        }
    }
    x.column_mut(cols - 1).fill(1.0);
    Some(x)
}

/// The responses `p` of `1/(s² + 2ζω s + ω²)` and `q` of `s/(..)` to `u - u_0` held over
/// each period, at the sample times (state before sample k's input acts).
fn mode_responses(w: f64, z: f64, u: &[f64], dt: f64) -> (DVector<f64>, DVector<f64>) {
    let ss = StateSpace {
        a: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * z * w]),
        b: DVector::from_vec(vec![0.0, 1.0]),
        c: nalgebra::RowDVector::from_vec(vec![1.0, 0.0]),
        d: 0.0,
    };
    let zoh = ss.zoh(dt);
    let (f00, f01, f10, f11) = (
        zoh.phi[(0, 0)],
        zoh.phi[(0, 1)],
        zoh.phi[(1, 0)],
        zoh.phi[(1, 1)],
    );
    let (g0, g1) = (zoh.gamma[0], zoh.gamma[1]);
    let u0 = u.first().copied().unwrap_or(0.0);
    let (mut x0, mut x1) = (0.0, 0.0);
    let mut p = DVector::zeros(u.len());
    let mut q = DVector::zeros(u.len());
    for (k, &uk) in u.iter().enumerate() {
        p[k] = x0;
        q[k] = x1;
        let v = uk - u0;
        (x0, x1) = (f00 * x0 + f01 * x1 + g0 * v, f10 * x0 + f11 * x1 + g1 * v);
    }
    (p, q)
}

/// The output of `ss` (zero state, its feedthrough included) for `u - u_0` held over each
/// period, at the sample times.
fn response(ss: &StateSpace, u: &[f64], dt: f64) -> DVector<f64> {
    let zoh = ss.zoh(dt);
    let n = ss.order();
    let u0 = u.first().copied().unwrap_or(0.0);
    let mut x = vec![0.0; n];
    let mut next = vec![0.0; n];
    let mut y = DVector::zeros(u.len());
    for (yk, &uk) in y.iter_mut().zip(u) {
        *yk = ss.c.iter().zip(&x).map(|(c, x)| c * x).sum::<f64>();
        zoh.advance(&x, uk - u0, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    y
}

/// Coefficients (highest power first) of the product of two polynomials.
pub fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// The numerator of the modal sum (module doc) for modes `(ω, ζ)` and linear parameters
/// `a_1, b_1, .., d` (highest power first).
pub fn modal_numerator(modes: &[(f64, f64)], beta: &[f64]) -> Vec<f64> {
    let den = |&(w, z): &(f64, f64)| vec![1.0, 2.0 * z * w, w * w];
    let n = modes.len();
    let mut num = vec![beta[2 * n]];
    for m in modes {
        num = poly_mul(&num, &den(m));
    }
    for i in 0..n {
        let mut term = vec![beta[2 * i + 1], beta[2 * i]];
        for (j, m) in modes.iter().enumerate() {
            if j != i {
                term = poly_mul(&term, &den(m));
            }
        }
        let off = num.len() - term.len();
        for (k, c) in term.iter().enumerate() {
            num[off + k] += c;
        }
    }
    num
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The step response of ω²/(s² + 2ζωs + ω²), underdamped, in closed form.
    fn step(w: f64, z: f64, t: f64) -> f64 {
        let wd = w * (1.0 - z * z).sqrt();
        1.0 - (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin())
    }

    #[test]
    fn a_mode_whose_discretisation_overflows_has_no_regressors() {
        let u: Vec<f64> = (0..100).map(|k| if k < 10 { 0.0 } else { 1.0 }).collect();
        let ok = regressors(Structure::ModalSum, &[(20.0, 0.05)], &u, 0.002, 0);
        assert!(ok.is_some_and(|x| x.iter().all(|v| v.is_finite())));
        for bad in [
            (1e200, 0.05),
            (20.0, 1e307),
            (f64::INFINITY, 0.05),
            (20.0, 0.0),
        ] {
            assert!(
                regressors(Structure::ModalSum, &[bad], &u, 0.002, 0).is_none(),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn mode_responses_are_the_exact_sampled_step_response() {
        let (w, z, dt) = (2.0 * std::f64::consts::PI * 3.0, 0.05, 0.002);
        let u: Vec<f64> = (0..1000).map(|k| if k < 10 { 0.4 } else { 1.4 }).collect();
        let (p, q) = mode_responses(w, z, &u, dt);
        for k in 0..1000 {
            // the step acts from sample 10 on: at t_k its response is that of (k - 10) dt
            let t = (k as f64 - 10.0) * dt;
            let want = if k <= 10 {
                0.0
            } else {
                step(w, z, t) / (w * w)
            };
            assert!((p[k] - want).abs() < 1e-12, "p[{k}] {} vs {want}", p[k]);
        }
        // q is the derivative of p: compare with a central difference
        for k in 100..900 {
            let d = (p[k + 1] - p[k - 1]) / (2.0 * dt);
            assert!((q[k] - d).abs() < 1e-3 * q.amax(), "q[{k}]");
        }
    }

    #[test]
    fn the_all_pole_regressor_has_unit_dc_gain_and_the_modal_sum_numerator_is_right() {
        let modes = [(5.0, 0.1), (20.0, 0.3)];
        let u: Vec<f64> = (0..5000).map(|k| if k < 5 { 0.0 } else { 2.0 }).collect();
        let damped = [(5.0, 0.5), (20.0, 0.3)];
        let x = regressors(Structure::AllPole, &damped, &u, 0.002, 1).unwrap();
        assert!((x[(4999, 0)] - 2.0).abs() < 1e-9, "{}", x[(4999, 0)]);
        assert_eq!(x[(4999, 1)], 1.0);
        // (1 + 0 s)/D1 + (0 + 2 s)/D2 + 3: 3 D1 D2 + D2 + 2 s D1
        let num = modal_numerator(&modes, &[1.0, 0.0, 0.0, 2.0, 3.0]);
        let d1 = [1.0, 1.0, 25.0];
        let d2 = [1.0, 12.0, 400.0];
        let mut want = poly_mul(&[3.0], &poly_mul(&d1, &d2));
        for (k, c) in d2.iter().enumerate() {
            want[2 + k] += c;
        }
        for (k, c) in poly_mul(&[2.0, 0.0], &d1).iter().enumerate() {
            want[1 + k] += c;
        }
        assert_eq!(num, want);
        assert!(regressors(Structure::ModalSum, &[(0.0, 0.1)], &u, 0.002, 1).is_none());
    }
}
