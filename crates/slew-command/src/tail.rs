//! The tail at the zeros, `Σ_i c_i τ^{k_i}/k_i! e^{z_i τ}` (τ = t − t_n): its value, envelope,
//! settle time and exact integral.

use num_complex::Complex64;

use crate::parts::power_over_factorial;
use crate::Command;

impl Command {
    /// The tail at `τ = t − t_n >= 0`.
    pub fn tail_at(&self, tau: f64) -> f64 {
        let mut s = Complex64::new(0.0, 0.0);
        for term in &self.tail {
            s += term.at(tau);
        }
        s.re
    }

    /// The tail's envelope `Σ_i |c_i| τ^{k_i}/k_i! e^{Re(z_i) τ}` (an upper bound of
    /// `|tail(τ)|`).
    pub fn tail_envelope(&self, tau: f64) -> f64 {
        self.tail.iter().map(|term| term.envelope(tau)).sum()
    }

    /// The first `τ` (on a 10 ms grid, at most `cap_s`) after which the tail envelope stays
    /// below `tol`: how long the tail must be played so that stopping the stream (the plant then
    /// holds the last setpoint) truncates less than `tol`. 0 without a tail.
    pub fn tail_settle_time(&self, tol: f64, cap_s: f64) -> f64 {
        if self.tail.is_empty() {
            return 0.0;
        }
        let step = 0.01;
        let n = (cap_s / step).ceil() as usize;
        let mut last_above = None;
        for i in 0..=n {
            let tau = i as f64 * step;
            if self.tail_envelope(tau) > tol {
                last_above = Some(tau);
            }
        }
        match last_above {
            None => 0.0,
            Some(t) => (t + step).min(cap_s),
        }
    }

    /// `∫_α^{α+h} tail(τ) dτ` for `α, h >= 0`, in closed form term by term (see
    /// [`term_integral`]). The length `h` is passed on its own: as a difference of two offsets
    /// from t_n it would carry their rounding, a relative error of ulp(τ)/h.
    pub(crate) fn tail_integral(&self, alpha: f64, h: f64) -> f64 {
        let mut s = Complex64::new(0.0, 0.0);
        for term in &self.tail {
            s += term.c() * term_integral(term.z(), term.power, alpha, h);
        }
        s.re
    }
}

/// `∫_α^{α+h} τ^k/k! e^{zτ} dτ`. With `τ = α + s`, `τ^k/k! = Σ_{i<=k} α^{k−i}/(k−i)! s^i/i!`, so
/// the integral is `e^{zα} Σ_i α^{k−i}/(k−i)! h^{i+1} J_i(zh)` with
/// `J_i(w) = ∫_0^1 u^i/i! e^{wu} du`. `J_i` is summed as a power series for `|w| <= 2`
/// (`Σ_j w^j / (j! i! (i+j+1))`), by the recurrence `J_0 = (e^w − 1)/w`,
/// `J_i = (e^w/i! − J_{i−1})/w` for `|w| >= k + 2` (where it loses no digits), and in between
/// the interval is split into pieces with `|w| <= 1.5`. No allocation: this runs on the playback's tick.
pub(crate) fn term_integral(z: Complex64, k: u32, alpha: f64, h: f64) -> Complex64 {
    let w = z * h;
    let r = w.norm();
    if r > 2.0 && r < f64::from(k) + 2.0 {
        let m = (r / 1.5).ceil(); // pieces with |w| <= 1.5: the series
        let hm = h / m;
        let mut s = Complex64::new(0.0, 0.0);
        let mut i = 0.0;
        while i < m {
            s += term_integral(z, k, alpha + i * hm, hm);
            i += 1.0;
        }
        return s;
    }
    let ew = w.exp();
    let mut sum = Complex64::new(0.0, 0.0);
    let mut j_prev = Complex64::new(0.0, 0.0);
    let mut hp = h; // h^{i+1}
    let mut inv_fact = 1.0; // 1/i!
    for i in 0..=k {
        if i > 0 {
            inv_fact /= f64::from(i);
            hp *= h;
        }
        let j_i = if r <= 2.0 {
            series(w, i, inv_fact)
        } else if i == 0 {
            (ew - 1.0) / w
        } else {
            (ew * inv_fact - j_prev) / w
        };
        j_prev = j_i;
        sum += j_i * (hp * power_over_factorial(alpha, k - i));
    }
    sum * (z * alpha).exp()
}

/// `J_i(w) = Σ_j w^j / (j! i! (i+j+1))` for `|w| <= 2` (terms below 1e-18 of the sum stop it).
fn series(w: Complex64, i: u32, inv_fact: f64) -> Complex64 {
    let mut term = Complex64::new(inv_fact, 0.0); // w^j/(j! i!)
    let mut acc = Complex64::new(0.0, 0.0);
    for j in 0..60u32 {
        let add = term / f64::from(i + j + 1);
        acc += add;
        if add.norm() <= 1e-18 * acc.norm() {
            break;
        }
        term = term * w / f64::from(j + 1);
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TailTerm;

    /// Composite 8-point Gauss-Legendre, many panels: the reference integral.
    fn reference(z: Complex64, k: u32, a: f64, h: f64) -> Complex64 {
        const GL8: [(f64, f64); 8] = [
            (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
            (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
            (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
            (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
            (0.183_434_642_495_649_8, 0.362_683_783_378_362),
            (0.525_532_409_916_329, 0.313_706_645_877_887_3),
            (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
            (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
        ];
        let panels = 400;
        let d = h / panels as f64;
        let mut s = Complex64::new(0.0, 0.0);
        for p in 0..panels {
            let m = a + (p as f64 + 0.5) * d;
            for (x, wt) in GL8 {
                let t = m + 0.5 * d * x;
                s += wt * 0.5 * d * power_over_factorial(t, k) * (z * t).exp();
            }
        }
        s
    }

    #[test]
    fn closed_form_matches_quadrature_in_every_regime() {
        for (z, k, a, h) in [
            (Complex64::new(-0.5, 10.0), 0, 0.0, 0.002),
            (Complex64::new(-0.5, 10.0), 0, 0.3, 0.002),
            (Complex64::new(-3.0, 0.0), 2, 0.1, 0.05),
            (Complex64::new(-1.0, 40.0), 1, 0.0, 0.1), // |w| = 4 > k + 2: recurrence
            (Complex64::new(-2.0, 30.0), 6, 0.2, 0.1), // |w| = 3: split
            (Complex64::new(-50.0, 0.0), 16, 0.0, 0.1), // |w| = 5 < 18: split
            (Complex64::new(-5.0, 900.0), 3, 1.0, 0.02), // |w| = 18: recurrence
            (Complex64::new(-0.01, 0.0), 0, 0.0, 1e-4), // tiny |w|: series
        ] {
            let got = term_integral(z, k, a, h);
            let want = reference(z, k, a, h);
            let scale = reference(Complex64::new(z.re, 0.0), k, a, h).norm();
            assert!(
                (got - want).norm() <= 1e-13 * scale,
                "z = {z} k = {k} a = {a} h = {h}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn tail_integral_is_the_real_part_of_the_pair() {
        let z = Complex64::new(-0.5, 10.0);
        let cf = Complex64::new(0.3, -0.1);
        let c = Command {
            tail: vec![
                TailTerm {
                    zero: [z.re, z.im],
                    coefficient: [cf.re, cf.im],
                    power: 0,
                },
                TailTerm {
                    zero: [z.re, -z.im],
                    coefficient: [cf.re, -cf.im],
                    power: 0,
                },
            ],
            ..Command::default()
        };
        let (a, b) = (0.01, 0.03);
        let exact = 2.0 * (cf * ((z * b).exp() - (z * a).exp()) / z).re;
        assert!((c.tail_integral(a, b - a) - exact).abs() < 1e-16);
    }

    #[test]
    fn settle_time_bounds_the_tail() {
        let c = Command {
            tail: vec![TailTerm {
                zero: [-1.0, 0.0],
                coefficient: [0.5, 0.0],
                power: 0,
            }],
            tail_start: 0.1,
            ..Command::default()
        };
        // 0.5 e^{-tau} < 1e-3  <=>  tau > ln 500 = 6.21
        let t = c.tail_settle_time(1e-3, 30.0);
        assert!((t - 6.22).abs() < 0.02, "{t}");
        assert_eq!(c.tail_settle_time(1e-3, 2.0), 2.0);
        assert_eq!(Command::default().tail_settle_time(1e-3, 30.0), 0.0);
        assert!(c.tail_envelope(t) < 1e-3 && c.tail_at(t).abs() <= c.tail_envelope(t));
    }
}
