//! The parts a [`crate::Command`] is a sum of: steps, polynomial pieces and tail terms, and the
//! impulses a command can be shaped by.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// A step `amplitude · 1(t − time)` (a switch of the pulse train, eq. 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// switch time in seconds
    pub time: f64,
    /// step height (change of the command)
    pub amplitude: f64,
}

/// An impulse `amplitude · δ(t − time)` of an impulse sequence (an input shaper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Impulse {
    /// time in seconds (>= 0)
    pub time: f64,
    /// amplitude (a shaper's amplitudes sum to 1)
    pub amplitude: f64,
}

/// A polynomial piece `Σ_k coefficients[k] (t − start)^k` on `start <= t < end`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolyPiece {
    /// start time in seconds
    pub start: f64,
    /// end time in seconds (exclusive)
    pub end: f64,
    /// coefficients in powers of `t − start`
    pub coefficients: Vec<f64>,
}

/// `c` becomes the coefficients of `p(x + d)` (Taylor shift by repeated synthetic division).
pub(crate) fn taylor_shift(c: &mut [f64], d: f64) {
    let n = c.len();
    for i in 0..n {
        for j in (i..n.saturating_sub(1)).rev() {
            c[j] += d * c[j + 1];
        }
    }
}

/// The coefficients of `p'` for the polynomial `p(x) = Σ_k c[k] x^k`.
pub fn derivative(c: &[f64]) -> Vec<f64> {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(k, v)| v * k as f64)
        .collect()
}

/// `Σ_k c[k] x^k` by Horner's rule.
pub(crate) fn horner(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, c| acc * x + c)
}

impl PolyPiece {
    /// Value at `t` (zero outside `[start, end)`).
    pub fn value_at(&self, t: f64) -> f64 {
        if t < self.start || t >= self.end {
            return 0.0;
        }
        horner(&self.coefficients, t - self.start)
    }

    /// The exact integral over `[a, b) ∩ [t₀, t₀ + h)` of the piece: with `q_j` the Taylor
    /// coefficients of `P` at `x₀ = t₀ − start`, `Σ_j q_j h^{j+1}/(j+1)` (no difference of two
    /// large antiderivative values). No allocation for up to 16 coefficients.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let (t0, t1) = (a.max(self.start), b.min(self.end));
        if t1 <= t0 {
            return 0.0;
        }
        let (x0, h) = (t0 - self.start, t1 - t0);
        let mut q = [0.0; 16];
        let Some(q) = q.get_mut(..self.coefficients.len()) else {
            // a long polynomial: the antiderivative F(x) = Σ_k c_k x^{k+1}/(k+1) at both ends
            let f = |x: f64| {
                self.coefficients
                    .iter()
                    .enumerate()
                    .rev()
                    .fold(0.0, |acc, (k, c)| acc * x + c / (k + 1) as f64)
                    * x
            };
            return f(x0 + h) - f(x0);
        };
        q.copy_from_slice(&self.coefficients);
        taylor_shift(q, x0);
        q.iter()
            .enumerate()
            .rev()
            .fold(0.0, |acc, (j, c)| acc * h + c / (j + 1) as f64)
            * h
    }
}

/// One term of the tail at the zeros, `coefficient · τ^power/power! · e^{zero·τ}`, τ = t − t_n,
/// as complex numbers `[re, im]` (complex terms come in conjugate pairs, both listed, so the
/// tail is real). Serialised as the solver's JSON has it: `power` omitted when 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TailTerm {
    /// the zero `z` (`[re, im]`)
    pub zero: [f64; 2],
    /// the coefficient `c` (`[re, im]`)
    pub coefficient: [f64; 2],
    /// the power `k` of τ (a repeated zero)
    #[serde(default, skip_serializing_if = "is_zero")]
    pub power: u32,
}

fn is_zero(p: &u32) -> bool {
    *p == 0
}

/// `x^k / k!` as the product `Π_{j=1..k} x/j` (no overflow of `x^k` or `k!` on their own).
pub(crate) fn power_over_factorial(x: f64, k: u32) -> f64 {
    let mut f = 1.0;
    for j in 1..=k {
        f *= x / f64::from(j);
    }
    f
}

impl TailTerm {
    /// The zero as a complex number.
    pub fn z(&self) -> Complex64 {
        Complex64::new(self.zero[0], self.zero[1])
    }

    /// The coefficient as a complex number.
    pub fn c(&self) -> Complex64 {
        Complex64::new(self.coefficient[0], self.coefficient[1])
    }

    /// The (complex) term at `τ`: `c τ^k/k! e^{zτ}`.
    pub fn at(&self, tau: f64) -> Complex64 {
        self.c() * power_over_factorial(tau, self.power) * (self.z() * tau).exp()
    }

    /// Its envelope `|c| τ^k/k! e^{Re(z) τ}` (bounds `|term(τ)|`).
    pub fn envelope(&self, tau: f64) -> f64 {
        self.c().norm() * power_over_factorial(tau, self.power) * (self.zero[0] * tau).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piece_integrals_short_long_and_of_long_polynomials() {
        // P(x) = 1 + x + x^2 on [10, 20): over [13, 13.002) the mean is P at the midpoint plus
        // h^2/12 P''/2 ... exactly: ∫ = [x + x²/2 + x³/3] between 3 and 3.002
        let p = PolyPiece {
            start: 10.0,
            end: 20.0,
            coefficients: vec![1.0, 1.0, 1.0],
        };
        let f = |x: f64| x + x * x / 2.0 + x * x * x / 3.0;
        let h: f64 = 13.002 - 13.0;
        let want = f(3.0 + h) - f(3.0);
        assert!((p.integral(13.0, 13.002) - want).abs() < 1e-15 * want.abs() * 1e3);
        assert_eq!(p.integral(0.0, 10.0), 0.0);
        assert!((p.integral(19.0, 25.0) - (f(10.0) - f(9.0))).abs() < 1e-12);
        // 20 coefficients (beyond the fixed buffer): x^19 on [0, 2)
        let mut c = vec![0.0; 20];
        c[19] = 1.0;
        let long = PolyPiece {
            start: 0.0,
            end: 2.0,
            coefficients: c,
        };
        let want = (1.5f64.powi(20) - 1.0) / 20.0;
        assert!((long.integral(1.0, 1.5) - want).abs() < 1e-12 * want);
        assert_eq!(long.value_at(2.0), 0.0);
        assert_eq!(long.value_at(1.0), 1.0);
    }
}
