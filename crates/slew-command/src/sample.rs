//! The one area-preserving sampler: the setpoints a zero-order hold plays.
//!
//! The plant holds each setpoint for one period `dt`, so the setpoint of tick `k` is chosen from
//! `u` on `[k dt, (k+1) dt)` by a [`Sampling`] rule. The default, [`Sampling::Area`], holds the
//! mean of `u` over the period: the held signal has the command's integral over every period,
//! so a switch that falls between samples is spread over the period that contains it instead
//! of being moved to a sample instant.

use serde::{Deserialize, Serialize};

use crate::Command;

/// How the continuous command is turned into setpoints held for one period each.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Setpoint k is the mean of u(t) over [k dt, (k+1) dt): the held sample has the same
    /// impulse as the command, so the net move and its first moment error stay O(dt^2).
    #[default]
    Area,
    /// Setpoint k is u(k dt + dt/2).
    Midpoint,
    /// Setpoint k is u(k dt) (plain sample and hold).
    Start,
}

impl Command {
    /// The mean of `u` over `[a, b)` (`u(a)` when `b <= a`), exact: a step contributes its
    /// height times the time it is on, a piece its polynomial's integral, the tail its closed-form
    /// integral (`∫ c τ^k/k! e^{zτ} dτ`, summed without loss of digits). So
    /// `(b − a)·mean_over(a, b) = ∫_a^b u(t) dt` on every interval. Allocates nothing.
    pub fn mean_over(&self, a: f64, b: f64) -> f64 {
        let len = b - a;
        if len.is_nan() || len <= 0.0 {
            return self.value_at(a);
        }
        let mut area = 0.0;
        // each step a_j contributes a_j * (time it is on within [a, b))
        for s in &self.steps {
            area += s.amplitude * (b - s.time.max(a)).clamp(0.0, len);
        }
        for p in &self.pieces {
            area += p.integral(a, b);
        }
        // tail on [max(a, t_n), b)
        let lo = a.max(self.tail_start);
        if !self.tail.is_empty() && b > lo {
            area += self.tail_integral(lo - self.tail_start, b - lo);
        }
        area / len
    }

    /// The setpoint of tick `k`, held on `[k dt, (k+1) dt)`, by the rule `sampling`.
    pub fn setpoint(&self, k: u64, dt: f64, sampling: Sampling) -> f64 {
        let t0 = k as f64 * dt;
        match sampling {
            Sampling::Area => self.mean_over(t0, t0 + dt),
            Sampling::Midpoint => self.value_at(t0 + dt / 2.0),
            Sampling::Start => self.value_at(t0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PolyPiece, Step, TailArrays, TailTerm};
    use num_complex::Complex64;

    fn bang_bang(t1: f64, t2: f64) -> Command {
        Command::from_arrays(&[0.0, t1, t2], &[1.0, -2.0, 1.0], TailArrays::default()).unwrap()
    }

    #[test]
    fn area_sampling_preserves_the_integral() {
        let c = bang_bang(0.0031, 0.005);
        let dt = 0.002;
        let total: f64 = (0..5).map(|k| c.setpoint(k, dt, Sampling::Area) * dt).sum();
        // integral of u = 0.0031 - (0.005 - 0.0031) = 0.0012
        assert!((total - 0.0012).abs() < 1e-15, "{total}");
        assert!((c.setpoint(1, dt, Sampling::Area) - (1.0 * 0.0011 - 0.0009) / dt).abs() < 1e-12);
        assert_eq!(c.setpoint(1, dt, Sampling::Start), 1.0);
        assert_eq!(c.setpoint(1, dt, Sampling::Midpoint), 1.0);
        assert_eq!(c.mean_over(0.004, 0.004), c.value_at(0.004));
    }

    #[test]
    fn tail_mean_matches_closed_form() {
        // tail c e^{z tau} + conj, on [t_n, t_n + dt)
        let z = Complex64::new(-0.5, 10.0);
        let cf = Complex64::new(0.3, -0.1);
        let c = Command::from_arrays(
            &[0.0, 0.1],
            &[1.0, -1.0],
            TailArrays {
                zeros_re: &[z.re, z.re],
                zeros_im: &[z.im, -z.im],
                coefficients_re: &[cf.re, cf.re],
                coefficients_im: &[cf.im, -cf.im],
                powers: &[0, 0],
            },
        )
        .unwrap();
        let (a, b) = (0.1, 0.102);
        let exact = 2.0 * (cf * ((z * (b - 0.1)).exp() - 1.0) / z).re / (b - a);
        assert!((c.mean_over(a, b) - exact).abs() < 1e-14);
        assert!((c.value_at(0.1) - 2.0 * cf.re).abs() < 1e-15);
    }

    #[test]
    fn piece_mean_is_its_integral() {
        // u = 3 t^2 on [1, 2): integral over [0.5, 1.5) is 1.5^3 - 1 = 2.375
        let c = Command {
            pieces: vec![PolyPiece {
                start: 1.0,
                end: 2.0,
                coefficients: vec![3.0, 6.0, 3.0],
            }],
            ..Command::default()
        };
        assert!((c.mean_over(0.5, 1.5) - 2.375).abs() < 1e-14);
        assert!((c.mean_over(1.5, 2.5) - (8.0 - 1.5f64.powi(3))).abs() < 1e-14);
        assert_eq!(c.mean_over(2.0, 3.0), 0.0);
    }

    #[test]
    fn sampling_is_spelled_in_snake_case() {
        for (s, name) in [
            (Sampling::Area, "\"area\""),
            (Sampling::Midpoint, "\"midpoint\""),
            (Sampling::Start, "\"start\""),
        ] {
            assert_eq!(serde_json::to_string(&s).unwrap(), name);
            assert_eq!(serde_json::from_str::<Sampling>(name).unwrap(), s);
        }
        assert!(serde_json::from_str::<Sampling>("\"Area\"").is_err());
        assert_eq!(Sampling::default(), Sampling::Area);
    }

    proptest::proptest! {
        #[test]
        fn area_sum_equals_integral(t1 in 0.0f64..0.05, t2 in 0.0f64..0.05) {
            let (t1, t2) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
            let c = bang_bang(t1, t2);
            let dt = 0.002;
            let total: f64 = (0..30).map(|k| c.setpoint(k, dt, Sampling::Area) * dt).sum();
            let exact = t1 - (t2 - t1);
            proptest::prop_assert!((total - exact).abs() < 1e-13);
        }

        /// A command of every part: the held setpoints integrate to the command's integral.
        #[test]
        fn area_sum_equals_integral_with_pieces_and_tail(
            t1 in 0.01f64..0.05, c2 in -5.0f64..5.0, re in -30.0f64..-0.5, im in 0.0f64..200.0,
        ) {
            let cf = Complex64::new(0.2, -0.1);
            let mut c = Command::from_steps(vec![
                Step { time: 0.0, amplitude: 1.0 },
                Step { time: t1, amplitude: -1.0 },
            ]);
            c.pieces.push(PolyPiece { start: 0.003, end: t1, coefficients: vec![0.0, 1.0, c2] });
            c.tail_start = t1;
            for s in [1.0, -1.0] {
                c.tail.push(TailTerm { zero: [re, s * im], coefficient: [cf.re, s * cf.im], power: 0 });
            }
            let dt = 0.002;
            let n = 4000u64;
            let total: f64 = (0..n).map(|k| c.setpoint(k, dt, Sampling::Area) * dt).sum();
            let z = Complex64::new(re, im);
            let horizon = n as f64 * dt - t1;
            let tail = 2.0 * (cf * ((z * horizon).exp() - 1.0) / z).re;
            let piece = (t1 - 0.003).powi(2) / 2.0 + c2 * (t1 - 0.003).powi(3) / 3.0;
            let exact = t1 + piece + tail;
            proptest::prop_assert!((total - exact).abs() < 1e-12, "{} vs {}", total, exact);
        }
    }
}
