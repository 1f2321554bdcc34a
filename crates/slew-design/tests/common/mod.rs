//! Exact simulation helpers shared by the integration tests: slew_model's zero-order hold over
//! each constant segment of a step command.

use nalgebra::DVector;
use slew_model::StateSpace;

/// State at time `t_end` (after all steps) for a piecewise-constant command given by
/// steps `(t_j, a_j)`, starting at rest at 0; returns `(x, u)`.
pub fn simulate_steps(ss: &StateSpace, steps: &[(f64, f64)], t_end: f64) -> (DVector<f64>, f64) {
    let mut x = DVector::zeros(ss.order());
    let (mut u, mut t) = (0.0, 0.0);
    for &(tj, aj) in steps {
        if tj > t {
            ss.zoh(tj - t).step(&mut x, u);
            t = tj;
        }
        u += aj;
    }
    if t_end > t {
        ss.zoh(t_end - t).step(&mut x, u);
    }
    (x, u)
}

/// Largest `|y - dy|` over `n` exact samples of `[t0, t0 + span]` continuing from state `x`
/// with constant input `u`.
pub fn max_deviation(
    ss: &StateSpace,
    x: &DVector<f64>,
    u: f64,
    dy: f64,
    span: f64,
    n: usize,
) -> f64 {
    let z = ss.zoh(span / n as f64);
    let mut x = x.clone();
    let mut worst = (ss.output(&x, u) - dy).abs();
    for _ in 0..n {
        z.step(&mut x, u);
        worst = worst.max((ss.output(&x, u) - dy).abs());
    }
    worst
}
