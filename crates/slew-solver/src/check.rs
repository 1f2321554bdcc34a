//! Independent check by exact simulation of the user's plant (not the design
//! model): the pulse train by the matrix exponential segment by segment, the tail
//! as an exosystem (a linear system whose output is the tail), so nothing here
//! uses the constraint equations.

use nalgebra::{DMatrix, DVector};
use slew_model::Model;

use crate::solution::TailTerm;

/// Residual and peak command found by simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimReport {
    /// max |y(t) − dy| over t in [t_n, t_n + horizon].
    pub max_residual: f64,
    /// max |u(t)| over the whole command (pulse train and tail).
    pub peak_command: f64,
    /// Length of the checked window after t_n (s).
    pub horizon: f64,
}

/// One zero of the tail: (re, im, highest power, [(power, c re, c im)]).
type ExoBlock = (f64, f64, usize, Vec<(usize, f64, f64)>);

/// Exosystem for the tail: w' = Z w, u_tail = hᵀ w, w(0) given.
struct Exo {
    z: DMatrix<f64>,
    h: DVector<f64>,
    w0: DVector<f64>,
}

fn exosystem(tail: &[TailTerm], u_final: f64) -> Exo {
    // One state for the constant level, then a chain per (zero, power ≤ max power).
    let mut blocks: Vec<ExoBlock> = Vec::new();
    for term in tail.iter().filter(|t| t.zero[1] >= 0.0) {
        let (re, im) = (term.zero[0], term.zero[1]);
        match blocks.iter_mut().find(|b| b.0 == re && b.1 == im) {
            Some(b) => {
                b.2 = b.2.max(term.power as usize);
                b.3.push((
                    term.power as usize,
                    term.coefficient[0],
                    term.coefficient[1],
                ));
            }
            None => blocks.push((
                re,
                im,
                term.power as usize,
                vec![(
                    term.power as usize,
                    term.coefficient[0],
                    term.coefficient[1],
                )],
            )),
        }
    }
    let dim = 1 + blocks
        .iter()
        .map(|b| (b.2 + 1) * if b.1 > 0.0 { 2 } else { 1 })
        .sum::<usize>();
    let mut z = DMatrix::zeros(dim, dim);
    let mut h = DVector::zeros(dim);
    let mut w0 = DVector::zeros(dim);
    h[0] = u_final;
    w0[0] = 1.0;
    let mut o = 1;
    for (re, im, maxp, coeffs) in blocks {
        if im > 0.0 {
            // φ_l = τ^l/l! e^{zτ}: (Re φ_l, Im φ_l)' = [[re, −im],[im, re]] (Re, Im) + φ_{l−1}
            for l in 0..=maxp {
                let i = o + 2 * l;
                z[(i, i)] = re;
                z[(i, i + 1)] = -im;
                z[(i + 1, i)] = im;
                z[(i + 1, i + 1)] = re;
                if l > 0 {
                    z[(i, i - 2)] = 1.0;
                    z[(i + 1, i - 1)] = 1.0;
                }
            }
            w0[o] = 1.0;
            for (l, cre, cim) in coeffs {
                // 2 Re(c φ) = 2 cre Re φ − 2 cim Im φ
                h[o + 2 * l] += 2.0 * cre;
                h[o + 2 * l + 1] += -2.0 * cim;
            }
            o += 2 * (maxp + 1);
        } else {
            for l in 0..=maxp {
                let i = o + l;
                z[(i, i)] = re;
                if l > 0 {
                    z[(i, i - 1)] = 1.0;
                }
            }
            w0[o] = 1.0;
            for (l, cre, _) in coeffs {
                h[o + l] += cre;
            }
            o += maxp + 1;
        }
    }
    Exo { z, h, w0 }
}

/// Simulates the command on `plant` and measures the residual after t_n.
pub fn simulate(
    plant: &Model,
    switch_times: &[f64],
    amplitudes: &[f64],
    tail: &[TailTerm],
    u_final: f64,
    dy: f64,
) -> SimReport {
    let ss = plant.realize();
    let nx = ss.order();
    let n = switch_times.len() - 1;
    let mut x = DVector::zeros(nx);
    let mut level = 0.0;
    let mut peak: f64 = 0.0;
    for j in 0..n {
        level += amplitudes[j];
        peak = peak.max(level.abs());
        let d = switch_times[j + 1] - switch_times[j];
        if d > 0.0 {
            ss.zoh(d).step(&mut x, level);
        }
    }
    // Window: several of the slowest time constants of plant poles and tail zeros.
    let mut slow: f64 = 0.0;
    let mut fast: f64 = 0.0;
    for r in plant.poles.iter().map(|r| r.value).chain(
        tail.iter()
            .map(|t| num_complex::Complex64::new(t.zero[0], t.zero[1])),
    ) {
        if r.re < 0.0 {
            slow = slow.max(1.0 / -r.re);
        }
        if r.im != 0.0 {
            slow = slow.max(2.0 * std::f64::consts::PI / r.im.abs());
        }
        fast = fast.max(r.norm());
    }
    let t_n = switch_times[n];
    let horizon = (5.0 * slow).max(2.0 * t_n).clamp(1.0, 1e4);
    let period = if fast > 0.0 {
        2.0 * std::f64::consts::PI / fast
    } else {
        horizon
    };
    let steps = ((horizon / (period / 16.0)).ceil() as usize).clamp(128, 100_000);
    let dt = horizon / steps as f64;
    let exo = exosystem(tail, u_final);
    let nw = exo.h.len();
    // Augmented X = [x; w]: x' = A x + B hᵀ w, w' = Z w.
    let mut m = DMatrix::zeros(nx + nw, nx + nw);
    m.view_mut((0, 0), (nx, nx)).copy_from(&ss.a);
    m.view_mut((0, nx), (nx, nw))
        .copy_from(&(&ss.b * exo.h.transpose()));
    m.view_mut((nx, nx), (nw, nw)).copy_from(&exo.z);
    let e = (m * dt).exp();
    let mut xa = DVector::zeros(nx + nw);
    xa.rows_mut(0, nx).copy_from(&x);
    xa.rows_mut(nx, nw).copy_from(&exo.w0);
    let mut worst: f64 = 0.0;
    let dim = nx + nw;
    let c: Vec<f64> = ss.c.iter().copied().collect();
    let (mut xs, mut next) = (xa.as_slice().to_vec(), vec![0.0; dim]);
    // e row by row, each row from its first to its last nonzero entry (the cascade and
    // the exosystem are block triangular: the rest of the products are skipped).
    let rows: Vec<(usize, Vec<f64>)> = (0..dim)
        .map(|i| {
            let lo = (0..dim).find(|&j| e[(i, j)] != 0.0).unwrap_or(dim);
            let hi = (0..dim).rfind(|&j| e[(i, j)] != 0.0).map_or(lo, |j| j + 1);
            (lo, (lo..hi).map(|j| e[(i, j)]).collect())
        })
        .collect();
    for _ in 0..=steps {
        let u: f64 = (0..nw).map(|k| exo.h[k] * xs[nx + k]).sum();
        peak = peak.max(u.abs());
        let y = c.iter().zip(&xs).map(|(a, b)| a * b).sum::<f64>() + ss.d * u;
        worst = worst.max((y - dy).abs());
        for (y, (lo, row)) in next.iter_mut().zip(&rows) {
            *y = row.iter().zip(&xs[*lo..]).map(|(a, b)| a * b).sum();
        }
        std::mem::swap(&mut xs, &mut next);
    }
    SimReport {
        max_residual: worst,
        peak_command: peak,
        horizon,
    }
}
