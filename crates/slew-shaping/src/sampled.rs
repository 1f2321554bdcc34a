//! Sampled rest-to-rest commands for a zero-order hold at period `h`.
//!
//! With the exact discretisation `x[k+1] = Phi x[k] + Gamma u[k]` (`Phi = e^{A h}`,
//! `Gamma = int_0^h e^{A s} ds B`), `x[0] = 0`, the samples `u[0..N]` bring the plant exactly to
//! the rest state `x_f` iff `sum_{k<N} Phi^{N-1-k} Gamma u[k] = x_f`, and afterwards the hold keeps
//! `u_f` with `(I - Phi) x_f = Gamma u_f`. Within `u_min <= u[k] <= u_max` this is an LP
//! feasibility problem; the shortest `N` is found by doubling then bisection (feasibility is
//! monotone in `N` when `0` lies within the limits: a leading zero sample keeps `x = 0`). The LP
//! solution is polished on its unsaturated samples by least squares so the end conditions hold
//! to rounding.

use crate::ShapingError;
use nalgebra::{DMatrix, DVector, RowDVector};
use serde::{Deserialize, Serialize};
use slew_lp::{solve_boxed, Accuracy, LpError};
use slew_model::linalg::lstsq;

/// A zero-order-hold command: `u(t) = samples[k]` on `[k h, (k+1) h)`, then `final_input`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampledCommand {
    /// hold period in seconds
    pub period: f64,
    /// the samples
    pub samples: Vec<f64>,
    /// the input held after the last sample
    pub final_input: f64,
}

impl SampledCommand {
    /// Duration `N h`.
    pub fn duration(&self) -> f64 {
        self.samples.len() as f64 * self.period
    }
}

/// The exact discretisation plus the rest state to reach.
#[derive(Debug, Clone)]
pub struct SampledPlant {
    /// `e^{A h}`
    pub phi: DMatrix<f64>,
    /// `int_0^h e^{A s} ds B`
    pub gamma: DVector<f64>,
    /// rest state with output `dy`
    pub x_final: DVector<f64>,
    /// input that holds `x_final`
    pub u_final: f64,
}

/// The rest state with output `dy`: solves `A x + B u = 0`, `C x + D u = dy`, plus `u = 0` when
/// the system has rigid-body poles (a drifting input cannot be at rest), by SVD least squares;
/// fails when that system is inconsistent.
pub fn rest_state(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &RowDVector<f64>,
    d: f64,
    dy: f64,
    rigid_body: bool,
) -> Result<(DVector<f64>, f64), ShapingError> {
    let n = a.nrows();
    let rows = n + 1 + usize::from(rigid_body);
    let mut m = DMatrix::zeros(rows, n + 1);
    m.view_mut((0, 0), (n, n)).copy_from(a);
    m.view_mut((0, n), (n, 1)).copy_from(b);
    m.view_mut((n, 0), (1, n)).copy_from(c);
    m[(n, n)] = d;
    let mut rhs = DVector::zeros(rows);
    rhs[n] = dy;
    if rigid_body {
        m[(n + 1, n)] = 1.0;
    }
    let sol = lstsq(m.clone(), &rhs, 1e-12).ok_or(ShapingError::NoRestState)?;
    let err = (&m * &sol - &rhs).amax();
    if err.is_nan() || err > 1e-9 * dy.abs().max(1.0) {
        return Err(ShapingError::NoRestState);
    }
    let u = if rigid_body { 0.0 } else { sol[n] };
    Ok((sol.rows(0, n).into_owned(), u))
}

/// The shortest sampled command (at most `max_samples` samples) that brings the sampled system
/// to `plant.x_final` within the limits; see the module docs.
pub fn shortest_sampled(
    plant: &SampledPlant,
    period: f64,
    u_min: f64,
    u_max: f64,
    max_samples: usize,
) -> Result<SampledCommand, ShapingError> {
    if !(period.is_finite() && period > 0.0) {
        return Err(ShapingError::BadDuration {
            what: "sample period",
            value: period,
        });
    }
    if !(u_min.is_finite() && u_max.is_finite() && u_min < u_max) {
        return Err(ShapingError::BadLimits { u_min, u_max });
    }
    if plant.u_final < u_min || plant.u_final > u_max {
        return Err(ShapingError::OutOfLimits {
            required: plant.u_final,
            u_min,
            u_max,
        });
    }
    let order = plant.phi.nrows();
    let mut hi = order.max(1);
    let mut best = loop {
        if let Some(u) = attempt(plant, u_min, u_max, hi)? {
            break u;
        }
        if hi >= max_samples {
            return Err(ShapingError::SampledInfeasible { max: max_samples });
        }
        hi = (hi * 2).min(max_samples);
    };
    let mut lo = (hi / 2).max(1) - 1;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        match attempt(plant, u_min, u_max, mid)? {
            Some(u) => {
                hi = mid;
                best = u;
            }
            None => lo = mid,
        }
    }
    Ok(SampledCommand {
        period,
        samples: best,
        final_input: plant.u_final,
    })
}

/// Reachability matrix columns `Phi^{N-1-k} Gamma`, rows scaled to unit max norm.
fn attempt(
    plant: &SampledPlant,
    u_min: f64,
    u_max: f64,
    n: usize,
) -> Result<Option<Vec<f64>>, ShapingError> {
    let order = plant.phi.nrows();
    let mut m = DMatrix::zeros(order, n);
    let mut col = plant.gamma.clone();
    for k in (0..n).rev() {
        m.set_column(k, &col);
        col = &plant.phi * col;
    }
    let mut f = plant.x_final.clone();
    for i in 0..order {
        let s = m.row(i).amax().max(f[i].abs());
        if s > 0.0 {
            m.row_mut(i).scale_mut(1.0 / s);
            f[i] /= s;
        }
    }
    let lo = vec![u_min; n];
    let hi = vec![u_max; n];
    let c = vec![0.0; n];
    let x = match solve_boxed(&c, &m, &f, &lo, &hi, Accuracy::Fine) {
        Ok(x) => x,
        Err(LpError::NotSolved(_)) => return Ok(None),
        Err(e) => return Err(e.into()),
    };
    let mut u = DVector::from_vec(x);
    u.iter_mut().for_each(|v| *v = v.clamp(u_min, u_max));
    let margin = 1e-7 * (u_max - u_min);
    let free: Vec<usize> = (0..n)
        .filter(|&k| u[k] > u_min + margin && u[k] < u_max - margin)
        .collect();
    if !free.is_empty() {
        let mf = m.select_columns(&free);
        let r = &f - &m * &u;
        if let Some(d) = lstsq(mf, &r, 1e-13) {
            for (j, &k) in free.iter().enumerate() {
                u[k] += d[j];
            }
        }
    }
    let violation = u.iter().any(|v| *v < u_min - margin || *v > u_max + margin);
    let residual = (&f - &m * &u).amax();
    if violation || residual > 1e-10 {
        return Ok(None);
    }
    Ok(Some(u.iter().map(|v| v.clamp(u_min, u_max)).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact ZOH of `A, B` through the augmented exponential `exp([[A, B], [0, 0]] h)`.
    fn zoh(a: &DMatrix<f64>, b: &DVector<f64>, h: f64) -> (DMatrix<f64>, DVector<f64>) {
        let n = a.nrows();
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&(a * h));
        m.view_mut((0, n), (n, 1)).copy_from(&(b * h));
        let e = m.exp();
        (
            e.view((0, 0), (n, n)).into_owned(),
            e.view((0, n), (n, 1)).column(0).into_owned(),
        )
    }

    #[test]
    fn double_integrator_with_mode_reaches_rest_exactly() {
        // G = 1/s^2 * w^2/(s^2 + 2 zeta w s + w^2), w = 2 pi.
        let w = 2.0 * std::f64::consts::PI;
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0,
                1.0,
                0.0,
                0.0, //
                0.0,
                0.0,
                1.0,
                0.0, //
                0.0,
                0.0,
                0.0,
                1.0, //
                0.0,
                0.0,
                -w * w,
                -0.1 * w,
            ],
        );
        let b = DVector::from_vec(vec![0.0, 0.0, 0.0, w * w]);
        let c = RowDVector::from_vec(vec![1.0, 0.0, 0.0, 0.0]);
        let (x_final, u_final) = rest_state(&a, &b, &c, 0.0, 1.0, true).unwrap();
        assert_eq!(u_final, 0.0);
        let h = 0.02;
        let (phi, gamma) = zoh(&a, &b, h);
        let plant = SampledPlant {
            phi: phi.clone(),
            gamma: gamma.clone(),
            x_final: x_final.clone(),
            u_final,
        };
        let cmd = shortest_sampled(&plant, h, -4.0, 4.0, 2000).unwrap();
        let mut x = DVector::zeros(4);
        for u in &cmd.samples {
            assert!(*u >= -4.0 && *u <= 4.0);
            x = &phi * x + &gamma * *u;
        }
        assert!((x - x_final).amax() < 1e-9);
        // Rigid-body bound: bang-bang needs 2*sqrt(1/4) = 1 s, the mode makes it longer.
        assert!(cmd.duration() >= 1.0);
        // One sample fewer is infeasible.
        assert!(attempt(&plant, -4.0, 4.0, cmd.samples.len() - 1)
            .unwrap()
            .is_none());
    }
}
