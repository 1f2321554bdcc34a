//! The extremes of a command: exact on the pulse train and the pieces, refined samples on the
//! tail.

use crate::parts::{derivative, horner, taylor_shift};
use crate::{Command, PolyPiece};

impl Command {
    /// Smallest and largest value of `u(t)` over all `t`, the 0 before the first step
    /// included. Exact on steps and polynomial pieces: between consecutive breakpoints (step
    /// times, piece starts and ends) the command is one polynomial, whose extremes are at the
    /// ends (the right one as a limit) or at the real roots of its derivative. The tail is
    /// sampled at 1/32 of its fastest period and 1/8 of its fastest time constant, each sampled
    /// extremum refined by golden-section search, until its envelope is below 1e-12 of the
    /// command's scale.
    pub fn range(&self) -> (f64, f64) {
        let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
        let mut see = |v: f64| {
            lo = lo.min(v);
            hi = hi.max(v);
        };
        let mut times: Vec<f64> = self.steps.iter().map(|s| s.time).collect();
        for p in &self.pieces {
            times.extend([p.start, p.end]);
        }
        times.push(0.0);
        times.sort_by(f64::total_cmp);
        times.dedup();
        for (i, &t0) in times.iter().enumerate() {
            see(self.value_at(t0));
            let Some(&t1) = times.get(i + 1) else { break };
            let active: Vec<&PolyPiece> = self
                .pieces
                .iter()
                .filter(|p| p.start <= t0 && t0 < p.end)
                .collect();
            if active.is_empty() {
                continue;
            }
            // u(t0 + x) = base + q(x) on [t0, t1)
            let base: f64 = self
                .steps
                .iter()
                .filter(|s| s.time <= t0)
                .map(|s| s.amplitude)
                .sum();
            let degree = active
                .iter()
                .map(|p| p.coefficients.len())
                .max()
                .unwrap_or(0);
            let mut q = vec![0.0; degree];
            for p in active {
                let mut shifted = p.coefficients.clone();
                taylor_shift(&mut shifted, t0 - p.start);
                for (k, c) in shifted.iter().enumerate() {
                    q[k] += c;
                }
            }
            let len = t1 - t0;
            see(base + horner(&q, len));
            for x in roots_in(&derivative(&q), 0.0, len) {
                see(self.value_at(t0 + x));
            }
        }
        if !self.tail.is_empty() {
            self.tail_extremes(&mut see);
        }
        (lo, hi)
    }

    /// Samples of the tail (see [`Command::range`]) passed to `see`.
    fn tail_extremes(&self, see: &mut impl FnMut(f64)) {
        let mut step = f64::INFINITY;
        let mut hump: f64 = 0.0;
        for t in &self.tail {
            let (re, im) = (t.zero[0].abs(), t.zero[1].abs());
            if im > 0.0 {
                step = step.min(2.0 * std::f64::consts::PI / im / 32.0);
            }
            if re > 0.0 {
                step = step.min(1.0 / (8.0 * re));
                hump = hump.max((f64::from(t.power) + 1.0) / re);
            }
        }
        let scale = 1e-12 * (self.final_value().abs() + self.tail_envelope(0.0)).max(1e-300);
        // past every term's hump the envelope decreases, so below `scale` there it stays below
        let mut horizon = hump.max(1e-3);
        while self.tail_envelope(horizon) > scale && horizon < 3600.0 {
            horizon *= 1.5;
        }
        let n = (horizon / step).ceil().clamp(2.0, 100_000.0) as usize;
        let h = horizon / n as f64;
        let u = |i: f64| self.value_at(self.tail_start + i * h);
        let (mut prev, mut cur) = (u(0.0), u(1.0));
        see(prev);
        for i in 2..=n {
            let next = u(i as f64);
            see(cur);
            if (cur - prev) * (next - cur) < 0.0 {
                // a sampled extremum at i - 1: refine in [i - 2, i] by golden section
                let sign = if cur > prev { 1.0 } else { -1.0 };
                let f = |x: f64| sign * u(x);
                let (mut a, mut b) = ((i - 2) as f64, i as f64);
                let g = 0.5 * (5f64.sqrt() - 1.0);
                let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
                let (mut f1, mut f2) = (f(x1), f(x2));
                for _ in 0..60 {
                    if f1 < f2 {
                        a = x1;
                        (x1, f1) = (x2, f2);
                        x2 = a + g * (b - a);
                        f2 = f(x2);
                    } else {
                        b = x2;
                        (x2, f2) = (x1, f1);
                        x1 = b - g * (b - a);
                        f1 = f(x1);
                    }
                }
                see(sign * f1.max(f2));
            }
            (prev, cur) = (cur, next);
        }
        see(cur);
    }
}

/// The real roots of the polynomial `c` in the open interval `(lo, hi)`, ascending: the
/// polynomial is monotone between consecutive roots of its derivative (found the same way),
/// so each such stretch holds at most one root, found by bisection.
fn roots_in(c: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let Some(degree) = c.iter().rposition(|&v| v != 0.0) else {
        return Vec::new();
    };
    let c = &c[..=degree];
    if degree == 0 {
        return Vec::new();
    }
    let mut points = vec![lo];
    points.extend(roots_in(&derivative(c), lo, hi));
    points.push(hi);
    let mut roots = Vec::new();
    for w in points.windows(2) {
        let (mut a, mut b) = (w[0], w[1]);
        let (fa, fb) = (horner(c, a), horner(c, b));
        if fa == 0.0 && a > lo {
            roots.push(a);
        } else if fa * fb < 0.0 {
            for _ in 0..200 {
                let m = 0.5 * (a + b);
                if m <= a || m >= b {
                    break;
                }
                if (horner(c, m) < 0.0) == (fa < 0.0) {
                    a = m;
                } else {
                    b = m;
                }
            }
            roots.push(0.5 * (a + b));
        }
    }
    roots
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Step, TailTerm};

    #[test]
    fn steps_range_includes_zero() {
        let c = Command::from_steps(vec![
            Step {
                time: 0.1,
                amplitude: 2.0,
            },
            Step {
                time: 0.3,
                amplitude: -3.0,
            },
        ]);
        assert_eq!(c.range(), (-1.0, 2.0));
    }

    #[test]
    fn piece_extremes_are_exact() {
        // 1 - (t-1)^2 on [0, 3) has its maximum 1 at t = 1 and tends to -3 at t = 3
        let c = Command {
            pieces: vec![PolyPiece {
                start: 0.0,
                end: 3.0,
                coefficients: vec![0.0, 2.0, -1.0],
            }],
            ..Command::default()
        };
        let (lo, hi) = c.range();
        assert!(
            (hi - 1.0).abs() < 1e-15 && (lo + 3.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        // two overlapping pieces: t + (-2 t^3) for t in [0.5, 1): the sum's maximum
        let c = Command {
            pieces: vec![
                PolyPiece {
                    start: 0.0,
                    end: 1.0,
                    coefficients: vec![0.0, 1.0],
                },
                PolyPiece {
                    start: 0.5,
                    end: 2.0,
                    coefficients: vec![-0.25, -1.5, -3.0, -2.0],
                },
            ],
            ..Command::default()
        };
        // the second piece is -2 t^3 for t >= 0.5: u = t up to 0.5 (sup 0.5, a limit), then
        // t - 2 t^3 (decreasing: its maximum 1/sqrt(6) lies before 0.5), then -2 t^3 -> -16
        let (lo, hi) = c.range();
        assert!((hi - 0.5).abs() < 1e-12, "{hi}");
        assert!((lo + 16.0).abs() < 1e-9, "{lo}");
    }

    #[test]
    fn polynomial_roots() {
        // (x - 0.2)(x - 0.5)(x - 0.9)
        let c = [-0.09, 0.73, -1.6, 1.0];
        let r = roots_in(&c, 0.0, 1.0);
        assert_eq!(r.len(), 3);
        for (got, want) in r.iter().zip([0.2, 0.5, 0.9]) {
            assert!((got - want).abs() < 1e-14, "{r:?}");
        }
        let mut c = [0.0, 0.0, 1.0];
        taylor_shift(&mut c, 1.0);
        assert_eq!(c, [1.0, 2.0, 1.0]);
    }

    #[test]
    fn tail_extremes_are_found() {
        // u = 1 - e^{-t} cos(10 t) after t_n = 0 has its first maximum near t = pi/10
        let c = Command {
            steps: vec![Step {
                time: 0.0,
                amplitude: 1.0,
            }],
            tail: vec![
                TailTerm {
                    zero: [-1.0, 10.0],
                    coefficient: [-0.5, 0.0],
                    power: 0,
                },
                TailTerm {
                    zero: [-1.0, -10.0],
                    coefficient: [-0.5, 0.0],
                    power: 0,
                },
            ],
            ..Command::default()
        };
        let (lo, hi) = c.range();
        // the true maximum, by brute force
        let mut best: f64 = 0.0;
        for i in 0..200_000 {
            best = best.max(c.value_at(i as f64 * 1e-5));
        }
        assert!(hi >= best && hi - best < 1e-8, "{hi} vs {best}");
        assert_eq!(lo, 0.0);
    }
}
