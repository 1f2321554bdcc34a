//! Multi-mode shapers by solving all modes' constraints together, which is shorter than
//! convolving single-mode shapers (Singhose, Pao & Seering 1997, "Time-optimal input shapers for
//! multi-mode systems"; the same dynamics-cancellation idea as Tuttle's eq. 3.16 with repeated
//! poles for robustness, sec. 5.1.1).
//!
//! On a time grid `t_k = k*dt`, `k = 0..N`, find amplitudes `A_k >= 0` with
//! `sum_k A_k = 1` and, for every mode `p` and `j < order`,
//! `sum_k A_k ((t_k - t_N)/T)^j exp(-p (t_k - t_N)) = 0` (real and imaginary parts; times
//! referenced to the end so the exponentials stay bounded, see NOTES). The shortest `N` is found
//! by bisection (feasibility is monotone: a feasible sequence delayed by `dt` stays feasible); the
//! LP's support is then polished by least squares so the constraints hold to rounding.
//! The grid makes the result at most `dt` longer than the continuous optimum.

use crate::{underdamped, Impulse, Mode, Shaper, ShaperKind, ShapingError};
use nalgebra::{DMatrix, DVector};
use slew_lp::{solve_boxed, Accuracy, LpError};
use slew_model::linalg::lstsq;

/// Number of grid points per shortest half period.
const GRID_PER_HALF_PERIOD: f64 = 200.0;

/// The largest grid the LP is given. Modes whose periods lie far apart (say 1 Hz and 1 GHz)
/// would need a grid of billions of points; past this size the joint design is not tried and
/// the convolved shaper (a valid, longer answer) is returned, as when no grid sequence is found.
const MAX_GRID_POINTS: usize = 20_000;

/// Designs one positive shaper cancelling every mode to the given order (1 = ZV, 2 = ZVD,
/// 3 = ZVDD) by the grid LP described in the module docs.
pub fn joint(modes: &[Mode], order: usize) -> Result<Shaper, ShapingError> {
    if modes.is_empty() {
        return Err(ShapingError::NoModes);
    }
    for m in modes {
        underdamped(*m)?;
    }
    let order = order.max(1);
    let kind = match order {
        1 => ShaperKind::Zv,
        2 => ShaperKind::Zvd,
        _ => ShaperKind::Zvdd,
    };
    let reference = crate::convolved(kind, modes)?;
    let half = modes
        .iter()
        .map(|m| m.damped_period() / 2.0)
        .fold(f64::INFINITY, f64::min);
    let dt = half / GRID_PER_HALF_PERIOD;
    let upper = (reference.duration() / dt).ceil();
    if !upper.is_finite() || upper > MAX_GRID_POINTS as f64 {
        return Ok(reference);
    }
    let upper = upper as usize + 2;
    let try_n = |n: usize| feasible(modes, order, dt, n);
    let mut hi = upper;
    let mut best = loop {
        if let Some(a) = try_n(hi)? {
            break a;
        }
        hi *= 2;
        if hi > 64 * upper || hi > MAX_GRID_POINTS {
            return Ok(reference);
        }
    };
    let mut lo = 1usize;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        match try_n(mid)? {
            Some(a) => {
                hi = mid;
                best = a;
            }
            None => lo = mid,
        }
    }
    let shaper = Shaper::new(best)?;
    Ok(if shaper.duration() <= reference.duration() {
        shaper
    } else {
        reference
    })
}

/// Constraint matrix rows for the grid times `t` (see module docs).
fn constraints(modes: &[Mode], order: usize, t: &[f64]) -> DMatrix<f64> {
    let tn = t.last().copied().unwrap_or(0.0);
    let scale = modes.iter().map(|m| m.damped_period()).fold(0.0, f64::max);
    let rows = 1 + 2 * order * modes.len();
    let mut e = DMatrix::zeros(rows, t.len());
    for (k, tk) in t.iter().enumerate() {
        e[(0, k)] = 1.0;
        let tau = tk - tn;
        for (mi, m) in modes.iter().enumerate() {
            let w = (-m.pole() * tau).exp();
            for j in 0..order {
                let v = w * (tau / scale).powi(j as i32);
                let r = 1 + 2 * (mi * order + j);
                e[(r, k)] = v.re;
                e[(r + 1, k)] = v.im;
            }
        }
    }
    e
}

fn feasible(
    modes: &[Mode],
    order: usize,
    dt: f64,
    n: usize,
) -> Result<Option<Vec<Impulse>>, ShapingError> {
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    let e = constraints(modes, order, &t);
    let mut f = DVector::zeros(e.nrows());
    f[0] = 1.0;
    let lo = vec![0.0; t.len()];
    let hi = vec![1.0; t.len()];
    // A generic positive cost makes the LP optimum a unique vertex, so the interior-point
    // solution is sparse (about one impulse per constraint) instead of the centre of the face.
    let c: Vec<f64> = (0..t.len())
        .map(|k| 1.0 + k as f64 / t.len() as f64 + 1e-3 * ((k as f64 * 0.618_034).fract()))
        .collect();
    let x = match solve_boxed(&c, &e, &f, &lo, &hi, Accuracy::Fine) {
        Ok(x) => x,
        Err(LpError::NotSolved(_)) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    // Polish on the support: least squares keeps the constraints to rounding.
    let support: Vec<usize> = (0..x.len()).filter(|&k| x[k] > 1e-7).collect();
    let es = e.select_columns(&support);
    let xs = DVector::from_iterator(support.len(), support.iter().map(|&k| x[k]));
    let r = &f - &es * &xs;
    let polished = lstsq(es.clone(), &r, 1e-12).map(|d| &xs + d).unwrap_or(xs);
    let residual = (&f - &es * &polished).amax();
    if residual > 1e-9 || polished.iter().any(|a| *a < -1e-9) {
        return Ok(None);
    }
    Ok(Some(
        support
            .iter()
            .zip(polished.iter())
            .map(|(&k, &a)| Impulse {
                time: t[k],
                amplitude: a,
            })
            .collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convolved;

    #[test]
    fn joint_is_no_longer_than_convolution_and_cancels() {
        let modes = [Mode::new(1.0, 0.05), Mode::new(2.7, 0.1)];
        for order in [1, 2] {
            let kind = if order == 1 {
                ShaperKind::Zv
            } else {
                ShaperKind::Zvd
            };
            let conv = convolved(kind, &modes).unwrap();
            let j = joint(&modes, order).unwrap();
            assert!(j.duration() <= conv.duration() + 1e-12);
            for m in modes {
                assert!(j.residual_vibration(m) < 1e-8, "order {order}");
            }
            assert!(j.impulses().iter().all(|i| i.amplitude >= -1e-12));
            // A vertex solution: at most one impulse per equality constraint.
            assert!(j.impulses().len() <= 1 + 2 * order * modes.len());
        }
    }

    #[test]
    fn joint_single_mode_matches_zv_length() {
        let m = Mode::new(1.0, 0.0);
        let j = joint(&[m], 1).unwrap();
        assert!((j.duration() - 0.5).abs() < 0.5 / GRID_PER_HALF_PERIOD + 1e-12);
    }

    #[test]
    fn modes_too_far_apart_for_the_grid_get_the_convolved_shaper() {
        // 1 Hz and 1 GHz: the grid would need ~1e11 points (it once tried to allocate 2.6 TB)
        let modes = [Mode::new(1.0, 0.02), Mode::new(1e9, 0.02)];
        let j = joint(&modes, 2).unwrap();
        let conv = convolved(ShaperKind::Zvd, &modes).unwrap();
        assert_eq!(j.impulses(), conv.impulses());
    }
}
