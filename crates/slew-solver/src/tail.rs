//! The tail of eq. 3.37 and its true extrema on [t_n, ∞) (eq. 3.38).
//!
//! The tail u(τ) = u_final + Σ_k c_k φ_k(τ) is a sum of (polynomial-)damped
//! exponentials. Its local extrema are found on a grid finer than 1/32 of the
//! fastest period and 1/8 of the fastest time constant (evaluated by recurrence,
//! e^{z(τ+h)} = e^{zτ}e^{zh}), each bracketed extremum is refined by
//! golden-section search, and the scan stops at the horizon where the envelope
//! Σ |c_k| τ^l/l! e^{Re z_k τ} (which bounds |u − u_final| from there on) is
//! below the requested margin, so nothing past it can reach a bound.

use num_complex::Complex64;

use crate::constraints::{tail_basis, Part, TailParam};

/// An extremum of the tail: value and τ = t − t_n where it occurs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Extremum {
    pub value: f64,
    pub tau: f64,
    /// +1 for a local maximum, −1 for a local minimum.
    pub sign: f64,
}

/// The tail of a command: parameters and coefficients.
pub(crate) struct Tail<'a> {
    pub params: &'a [TailParam],
    pub coeffs: &'a [f64],
    pub u_final: f64,
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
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

    /// u''(τ) by a central difference of u'.
    pub fn second_derivative(&self, tau: f64) -> f64 {
        let h = 1e-5 * (1.0 + tau) * self.step();
        (self.eval(tau + h).1 - self.eval((tau - h).max(0.0)).1) / (tau + h - (tau - h).max(0.0))
    }

    /// Upper bound of |u(τ') − u_final| for τ' >= τ once τ is past the humps
    /// of the polynomial factors.
    pub fn envelope(&self, tau: f64) -> f64 {
        let mut e = 0.0;
        let mut i = 0;
        while i < self.params.len() {
            let p = self.params[i];
            let mag = if p.zero.im > 0.0
                && i + 1 < self.params.len()
                && self.params[i + 1].part == Part::Im
            {
                let m = 2.0 * self.coeffs[i].hypot(self.coeffs[i + 1]);
                i += 2;
                m
            } else {
                i += 1;
                self.coeffs[i - 1].abs() * if p.zero.im > 0.0 { 2.0 } else { 1.0 }
            };
            e += mag * tau.powi(p.power as i32) / factorial(p.power) * (p.zero.re * tau).exp();
        }
        e
    }

    /// Grid step of the scan.
    fn step(&self) -> f64 {
        let mut step = f64::INFINITY;
        for p in self.params {
            if p.zero.im > 0.0 {
                step = step.min(2.0 * std::f64::consts::PI / p.zero.im / 32.0);
            }
            step = step.min(1.0 / (8.0 * p.zero.re.abs().max(1e-12)));
        }
        step
    }

    /// All local extrema on τ >= `from` (the endpoint included when it is one),
    /// scanning until the envelope is below `margin`, refining only the sampled
    /// extrema that `keep` accepts (refinement moves a value by far less than a grid cell's swing).
    pub fn local_extrema_where(
        &self,
        from: f64,
        margin: f64,
        keep: &dyn Fn(&Extremum) -> bool,
    ) -> Vec<Extremum> {
        self.scan(from, &|| margin, keep)
    }

    /// [`Tail::local_extrema_where`] with a margin that may grow during the scan
    /// (read at every envelope test).
    fn scan(
        &self,
        from: f64,
        margin: &dyn Fn() -> f64,
        keep: &dyn Fn(&Extremum) -> bool,
    ) -> Vec<Extremum> {
        let mut out = Vec::new();
        let (u0, du0) = self.eval(from);
        if self.params.is_empty() {
            return out;
        }
        out.push(Extremum {
            value: u0,
            tau: from,
            sign: if du0 <= 0.0 { 1.0 } else { -1.0 },
        });
        let step = self.step();
        let hump: f64 = self
            .params
            .iter()
            .map(|p| p.power as f64 / p.zero.re.abs().max(1e-12))
            .fold(0.0, f64::max);
        let floor = 1e-14 * self.envelope(from).max(1e-300);
        // Scan by recurrence on each exponential.
        let grow: Vec<Complex64> = self.params.iter().map(|p| (p.zero * step).exp()).collect();
        let mut e: Vec<Complex64> = self.params.iter().map(|p| (p.zero * from).exp()).collect();
        let value = |e: &[Complex64], tau: f64| -> f64 {
            let mut u = self.u_final;
            for ((p, &c), ek) in self.params.iter().zip(self.coeffs).zip(e) {
                let pw = if p.power == 0 {
                    1.0
                } else {
                    tau.powi(p.power as i32) / factorial(p.power)
                };
                let phi = *ek * pw;
                u += c * match (p.zero.im > 0.0, p.part) {
                    (true, Part::Re) => 2.0 * phi.re,
                    (true, Part::Im) => -2.0 * phi.im,
                    _ => phi.re,
                };
            }
            u
        };
        let mut prev = (from, u0);
        for ek in e.iter_mut().zip(&grow) {
            *ek.0 *= ek.1;
        }
        let mut cur = (from + step, value(&e, from + step));
        let mut k = 2usize;
        loop {
            let t = from + k as f64 * step;
            for ek in e.iter_mut().zip(&grow) {
                *ek.0 *= ek.1;
            }
            let next = (t, value(&e, t));
            let sign = if cur.1 >= prev.1 && cur.1 > next.1 {
                1.0
            } else if cur.1 <= prev.1 && cur.1 < next.1 {
                -1.0
            } else {
                0.0
            };
            if sign != 0.0
                && keep(&Extremum {
                    value: cur.1,
                    tau: cur.0,
                    sign,
                })
            {
                out.push(self.refine(prev.0, next.0, sign));
            }
            prev = cur;
            cur = next;
            k += 1;
            if k.is_multiple_of(16)
                && ((t - from > hump && self.envelope(t) < margin().max(floor)) || k > 2_000_000)
            {
                break;
            }
        }
        out
    }

    /// The extremum of the given sign nearest `tau0`, within `width` of it.
    pub fn track(&self, tau0: f64, sign: f64, from: f64, width: f64) -> Extremum {
        let (_, d0) = self.eval(from);
        if tau0 <= from + 1e-12 && sign * d0 <= 0.0 {
            let (u, _) = self.eval(from);
            return Extremum {
                value: u,
                tau: from,
                sign,
            };
        }
        let a = (tau0 - width).max(from);
        let b = tau0 + width;
        self.refine(a, b, sign)
    }

    /// Golden-section search for the maximum of sign·u on [a, b].
    fn refine(&self, a: f64, b: f64, sign: f64) -> Extremum {
        let t = golden_max(|x| sign * self.eval(x).0, a, b, 1e-11, 100);
        Extremum {
            value: self.eval(t).0,
            tau: t,
            sign,
        }
    }

    /// Global maximum and minimum on τ >= 0 (u_final counts: the tail tends to it).
    ///
    /// The scan stops once the envelope bound on |u − u_final| is below both
    /// hi − u_final and u_final − lo of the samples seen so far: nothing later can
    /// beat them.
    pub fn extrema(&self) -> (f64, f64) {
        // Refine only sampled extrema that could beat the best seen so far.
        let best = std::cell::Cell::new((self.u_final, self.u_final));
        let window = 1e-2 * self.envelope(0.0);
        let keep = |e: &Extremum| {
            let (hi, lo) = best.get();
            best.set((hi.max(e.value), lo.min(e.value)));
            (e.sign > 0.0 && e.value >= hi - window) || (e.sign < 0.0 && e.value <= lo + window)
        };
        let margin = || {
            let (hi, lo) = best.get();
            (hi - self.u_final).min(self.u_final - lo)
        };
        let all = self.scan(0.0, &margin, &keep);
        let hi = all.iter().map(|e| e.value).fold(self.u_final, f64::max);
        let lo = all.iter().map(|e| e.value).fold(self.u_final, f64::min);
        (hi, lo)
    }

    /// Half of the grid step: how far an extremum may move and still be tracked.
    pub fn track_width(&self) -> f64 {
        self.step() * 4.0
    }
}

/// Where on [a, b] the function `f` (unimodal there) is largest, by golden-section search:
/// the middle of the bracket once it is at most `rel_tol · (1 + b)` wide, or after
/// `max_steps` steps.
pub(crate) fn golden_max(
    f: impl Fn(f64) -> f64,
    mut a: f64,
    mut b: f64,
    rel_tol: f64,
    max_steps: usize,
) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..max_steps {
        if b - a <= rel_tol * (1.0 + b) {
            break;
        }
        if f1 > f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = f(x2);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_true_peak_of_a_damped_sinusoid() {
        let z = Complex64::new(-0.2, 3.0);
        let params = [
            TailParam {
                zero: z,
                power: 0,
                part: Part::Re,
            },
            TailParam {
                zero: z,
                power: 0,
                part: Part::Im,
            },
        ];
        let coeffs = [0.0, 0.5]; // u = -2·0.5·Im(e^{zτ}) = -e^{-0.2τ} sin 3τ
        let tail = Tail {
            params: &params,
            coeffs: &coeffs,
            u_final: 0.0,
        };
        let (hi, lo) = tail.extrema();
        // minimum where tan 3τ = 15
        let tau = 15f64.atan() / 3.0;
        let want = -(-0.2 * tau).exp() * (3.0 * tau).sin();
        assert!((lo - want).abs() < 1e-12, "{lo} vs {want}");
        assert!(hi > 0.0 && hi < -want);
        let mins: Vec<_> = tail
            .local_extrema_where(0.0, 0.0, &|_| true)
            .into_iter()
            .filter(|e| e.sign < 0.0 && e.tau > 0.0)
            .collect();
        assert!((mins[0].tau - tau).abs() < 1e-7, "{mins:?}");
    }
}
