//! The tail of eq. 3.37 and its true extrema on [t_n, ∞) (eq. 3.38).
//!
//! The tail u(τ) = u_final + Σ_k c_k φ_k(τ) is a sum of (polynomial-)damped
//! exponentials. Its extrema are found on a grid finer than 1/32 of the fastest
//! period and 1/8 of the fastest time constant, each bracketed extremum is refined
//! by golden-section search, and beyond the horizon H the envelope
//! Σ |c_k| τ^l/l! e^{Re z_k τ} bounds what is left, so nothing past H can matter.

use crate::constraints::{tail_basis, TailParam};

/// An extremum of the tail: value and τ = t − t_n where it occurs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremum {
    pub value: f64,
    pub tau: f64,
}

/// The tail of a command: parameters and coefficients.
pub(crate) struct Tail<'a> {
    pub params: &'a [TailParam],
    pub coeffs: &'a [f64],
    pub u_final: f64,
}

impl Tail<'_> {
    /// u(τ) and u'(τ).
    pub fn eval(&self, tau: f64) -> (f64, f64) {
        let mut u = self.u_final;
        let mut du = 0.0;
        for (p, &c) in self.params.iter().zip(self.coeffs) {
            let (f, df) = tail_basis(p, tau);
            u += c * f;
            du += c * df;
        }
        (u, du)
    }

    /// Upper bound of |u(τ) − u_final| for all τ' >= τ (a decreasing envelope
    /// once τ is past the polynomial hump).
    fn envelope(&self, tau: f64) -> f64 {
        let mut e = 0.0;
        let mut i = 0;
        while i < self.params.len() {
            let p = self.params[i];
            let mag = if p.zero.im > 0.0 {
                let m = 2.0 * (self.coeffs[i].powi(2) + self.coeffs[i + 1].powi(2)).sqrt();
                i += 2;
                m
            } else {
                i += 1;
                self.coeffs[i - 1].abs()
            };
            let l = p.power as i32;
            let fact: f64 = (1..=p.power).map(|k| k as f64).product();
            e += mag * tau.powi(l) / fact * (p.zero.re * tau).exp();
        }
        e
    }

    /// Grid step and horizon for the extremum search.
    fn grid(&self) -> (f64, f64) {
        let mut step = f64::INFINITY;
        let mut slow: f64 = 0.0;
        for p in self.params {
            let z = p.zero;
            if z.im > 0.0 {
                step = step.min(2.0 * std::f64::consts::PI / z.im / 32.0);
            }
            step = step.min(1.0 / (8.0 * z.re.abs().max(1e-12)));
            slow = slow.max((1.0 + p.power as f64) / z.re.abs().max(1e-12));
        }
        (step, slow)
    }

    /// The largest and smallest values of the tail on τ >= 0.
    pub fn extrema(&self) -> (Extremum, Extremum) {
        self.extrema_from(0.0)
    }

    /// The largest and smallest values of the tail on τ >= `from`.
    pub fn extrema_from(&self, from: f64) -> (Extremum, Extremum) {
        let (u0, _) = self.eval(from);
        let mut hi = Extremum { value: u0.max(self.u_final), tau: if u0 >= self.u_final { from } else { f64::INFINITY } };
        let mut lo = Extremum { value: u0.min(self.u_final), tau: if u0 <= self.u_final { from } else { f64::INFINITY } };
        if self.params.is_empty() {
            return (hi, lo);
        }
        let (step, slow) = self.grid();
        let scale = self.envelope(from).max(self.envelope(0.0)).max(1e-300);
        // Horizon: envelope below 1e-13 of its start, and past the polynomial humps.
        let mut horizon = 4.0 * slow;
        while self.envelope(horizon) > 1e-13 * scale && horizon < 1e6 * slow {
            horizon *= 1.5;
        }
        let n = ((horizon / step).ceil() as usize).clamp(16, 200_000);
        let h = horizon / n as f64;
        let mut prev = (from, u0);
        let mut cur = (from + h, self.eval(from + h).0);
        for k in 2..=n + 1 {
            let t = from + k as f64 * h;
            let next = (t, self.eval(t).0);
            if cur.1 >= prev.1 && cur.1 >= next.1 {
                let e = self.refine(prev.0, next.0, 1.0);
                if e.value > hi.value {
                    hi = e;
                }
            }
            if cur.1 <= prev.1 && cur.1 <= next.1 {
                let e = self.refine(prev.0, next.0, -1.0);
                if e.value < lo.value {
                    lo = e;
                }
            }
            prev = cur;
            cur = next;
        }
        (hi, lo)
    }

    /// Golden-section search for the maximum of sign·u on [a, b].
    fn refine(&self, mut a: f64, mut b: f64, sign: f64) -> Extremum {
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let mut x1 = b - g * (b - a);
        let mut x2 = a + g * (b - a);
        let mut f1 = sign * self.eval(x1).0;
        let mut f2 = sign * self.eval(x2).0;
        for _ in 0..80 {
            if (b - a) <= 1e-13 * b.max(1e-300) {
                break;
            }
            if f1 > f2 {
                b = x2;
                x2 = x1;
                f2 = f1;
                x1 = b - g * (b - a);
                f1 = sign * self.eval(x1).0;
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + g * (b - a);
                f2 = sign * self.eval(x2).0;
            }
        }
        let t = 0.5 * (a + b);
        Extremum { value: self.eval(t).0, tau: t }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::constraints::Part;
    use num_complex::Complex64;

    #[test]
    fn finds_the_true_peak_of_a_damped_sinusoid() {
        // u = 2 Re(c e^{zτ}) with c = 0.5 (pure cosine start), z = -0.2 + 3i
        let z = Complex64::new(-0.2, 3.0);
        let params = [TailParam { zero: z, power: 0, part: Part::Re }, TailParam { zero: z, power: 0, part: Part::Im }];
        let coeffs = [0.0, 0.5]; // u = -2·0.5·Im(e^{zτ}) = -e^{-0.2τ} sin 3τ
        let tail = Tail { params: &params, coeffs: &coeffs, u_final: 0.0 };
        let (hi, lo) = tail.extrema();
        // min of -e^{-0.2τ} sin 3τ: derivative zero at tan 3τ = 15 → τ = atan(15)/3
        let tau = 15f64.atan() / 3.0;
        let want = -(-0.2 * tau).exp() * (3.0 * tau).sin();
        assert!((lo.value - want).abs() < 1e-12, "{lo:?} vs {want}");
        assert!((lo.tau - tau).abs() < 1e-6);
        assert!(hi.value > 0.0 && hi.value < -want);
    }
}
