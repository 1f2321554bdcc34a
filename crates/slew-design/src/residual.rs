//! The analytic residual response of Tuttle's appendix A, without time-stepping.
//!
//! A command is a sum of *atoms* `c (t - T)^p / p! e^{rho (t - T)} 1(t - T)`, whose Laplace
//! transform is `c e^{-sT} / (s - rho)^{p+1}`: steps are atoms with `rho = 0, p = 0` (eq. A.3),
//! the tail terms of eq. A.4 are atoms with `rho = z*_j` (with `p > 0` for repeated zeros), and the
//! polynomial pieces of the smooth baseline are atoms with `rho = 0, p > 0`.
//!
//! The response to one atom is `L^-1{ G(s) c / (s - rho)^{p+1} }(t - T)`. Expanding the strictly
//! proper rational function `G(s) / (s - rho)^{p+1}` in partial fractions over its roots
//! `lambda` (the poles `p_i` of G with multiplicity `q_i`, plus `rho`; eq. A.7/A.8/A.37), with
//! `r_{lambda,k}` the coefficient of `1/(s - lambda)^k`, gives (eq. A.11/A.16/A.39)
//! `y_atom(t) = c sum_lambda sum_k r_{lambda,k} (t-T)^{k-1}/(k-1)! e^{lambda (t-T)}`.
//! Summed over all atoms and regrouped per root this is eq. A.42 / A.43: the terms at the rigid
//! body poles (1a-1c), at the other poles (term 2) and at the tail roots (term 3). For
//! `t >= t_ref` (the last atom start, t_n in the thesis) every atom is active, and the whole
//! response collapses to `y(t) = sum_lambda e^{lambda tau} P_lambda(tau)`, `tau = t - t_ref`,
//! with one polynomial per distinct root: that is [`ResidualResponse`].
//!
//! The residues come from truncated Taylor series: around a root `lambda` of multiplicity `q`,
//! `phi(s) = G(s) (s - lambda)^q / (s-rho)^{p+1}` is a product of factors `(eps + d)^m` (zeros,
//! binomial) and `(eps + d)^{-m}` (other roots, `d^{-m} sum_k C(m+k-1,k) (-eps/d)^k`), and
//! `r_{lambda,k} = [eps^{q-k}] phi`.

use num_complex::Complex64;
use slew_model::Model;

/// One term `coefficient (t - start)^power / power! e^{root (t - start)} 1(t - start)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atom {
    /// start time `T`
    pub start: f64,
    /// coefficient `c` (conjugate atoms are listed separately)
    pub coefficient: Complex64,
    /// exponent `rho`
    pub root: Complex64,
    /// power `p`
    pub power: u32,
}

/// `y(t) = sum_lambda e^{lambda (t - t_ref)} sum_j coeffs[j] (t - t_ref)^j` for `t >= t_ref`.
#[derive(Debug, Clone)]
pub struct ResidualResponse {
    t_ref: f64,
    terms: Vec<(Complex64, Vec<Complex64>)>,
}

fn same_root(a: Complex64, b: Complex64) -> bool {
    (a - b).norm() <= 1e-10 * (1.0 + a.norm().max(b.norm()))
}

fn binom(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn factorial(n: usize) -> f64 {
    (1..=n).fold(1.0, |acc, i| acc * i as f64)
}

/// Truncated product of series (degree < len).
fn mul_series(a: &[Complex64], b: &[Complex64]) -> Vec<Complex64> {
    let n = a.len();
    let mut out = vec![Complex64::new(0.0, 0.0); n];
    for i in 0..n {
        if a[i] == Complex64::new(0.0, 0.0) {
            continue;
        }
        for j in 0..(n - i) {
            out[i + j] += a[i] * b[j];
        }
    }
    out
}

/// Series of `(eps + d)^m` (m >= 0) or `(eps + d)^{m}` (m < 0), degree < len.
fn factor_series(d: Complex64, m: i64, len: usize) -> Vec<Complex64> {
    let mut s = vec![Complex64::new(0.0, 0.0); len];
    if m >= 0 {
        let m = m as usize;
        for (k, sk) in s.iter_mut().enumerate().take(m.min(len - 1) + 1) {
            *sk = binom(m, k) * d.powi((m - k) as i32);
        }
    } else {
        let q = (-m) as usize;
        let inv = d.inv();
        for (k, sk) in s.iter_mut().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            *sk = sign * binom(q + k - 1, k) * inv.powi((q + k) as i32);
        }
    }
    s
}

/// Partial fractions of the strictly proper `gain prod (s-z)^m / prod (s-lambda)^q`:
/// for each distinct pole, the coefficients `r_k` of `1/(s - lambda)^k`, `k = 1..=q`.
pub(crate) fn partial_fractions(
    poles: &[(Complex64, usize)],
    zeros: &[(Complex64, usize)],
    gain: f64,
) -> Vec<(Complex64, Vec<Complex64>)> {
    poles
        .iter()
        .enumerate()
        .map(|(i, &(lambda, q))| {
            let mut phi = vec![Complex64::new(0.0, 0.0); q];
            phi[0] = Complex64::new(gain, 0.0);
            for &(z, m) in zeros {
                phi = mul_series(&phi, &factor_series(lambda - z, m as i64, q));
            }
            for (j, &(mu, qm)) in poles.iter().enumerate() {
                if j != i {
                    phi = mul_series(&phi, &factor_series(lambda - mu, -(qm as i64), q));
                }
            }
            // r_k = phi_{q-k}
            let r = (1..=q).map(|k| phi[q - k]).collect();
            (lambda, r)
        })
        .collect()
}

/// Distinct poles of `G(s) / (s - rho)^{p+1}` with multiplicities.
fn atom_poles(model: &Model, atom: &Atom) -> Vec<(Complex64, usize)> {
    let mut poles: Vec<(Complex64, usize)> = model
        .poles
        .iter()
        .map(|r| (r.value, r.multiplicity))
        .collect();
    let extra = atom.power as usize + 1;
    match poles.iter_mut().find(|(v, _)| same_root(*v, atom.root)) {
        Some(p) => p.1 += extra,
        None => poles.push((atom.root, extra)),
    }
    poles
}

/// An atom's response as `(lambda, r_k)` per root ([`atom_response`]).
type Shape = Vec<(Complex64, Vec<Complex64>)>;

/// The response of `model` to one atom, as `(lambda, r_k)` with
/// `y(t) = c sum r_k (t-T)^{k-1}/(k-1)! e^{lambda (t - T)}` (coefficient `c` included).
fn atom_response(model: &Model, atom: &Atom) -> Shape {
    let zeros: Vec<(Complex64, usize)> = model
        .zeros
        .iter()
        .map(|r| (r.value, r.multiplicity))
        .collect();
    partial_fractions(&atom_poles(model, atom), &zeros, model.gain)
        .into_iter()
        .map(|(l, r)| (l, r.into_iter().map(|x| x * atom.coefficient).collect()))
        .collect()
}

/// The unit-coefficient responses of the distinct atom shapes `(root, power)` met so far.
#[derive(Default)]
struct Shapes {
    keys: Vec<(Complex64, u32)>,
}

impl Shapes {
    /// The index of `atom`'s shape and, when it is new, its unit response to store there.
    fn index(&mut self, model: &Model, atom: &Atom) -> (usize, Option<Shape>) {
        let found = self
            .keys
            .iter()
            .position(|(r, p)| *p == atom.power && (*r == atom.root || same_root(*r, atom.root)));
        match found {
            Some(i) => (i, None),
            None => {
                self.keys.push((atom.root, atom.power));
                let unit = Atom {
                    coefficient: Complex64::new(1.0, 0.0),
                    ..*atom
                };
                (self.keys.len() - 1, Some(atom_response(model, &unit)))
            }
        }
    }
}

/// The full response `y(t)` for any `t >= 0` (atoms not yet started contribute nothing), with
/// the partial fractions computed once per distinct `(root, power)`.
#[derive(Debug, Clone)]
pub struct Response {
    /// per atom: start, coefficient, index into `shapes`
    atoms: Vec<(f64, Complex64, usize)>,
    /// unit-coefficient responses `(lambda, r_k)`
    shapes: Vec<Shape>,
}

impl Response {
    /// Precomputes the atom responses.
    pub fn new(model: &Model, atoms: &[Atom]) -> Response {
        let mut seen = Shapes::default();
        let mut shapes = Vec::new();
        let mut list = Vec::with_capacity(atoms.len());
        for a in atoms {
            let (idx, new) = seen.index(model, a);
            shapes.extend(new);
            list.push((a.start, a.coefficient, idx));
        }
        Response {
            atoms: list,
            shapes,
        }
    }

    /// `y(t)`.
    pub fn at(&self, t: f64) -> f64 {
        self.terms_at(t).map(|z| z.re).sum()
    }

    /// `sum |term|` over the terms that [`Response::at`] adds up: its rounding error is a few
    /// `f64::EPSILON` times this (see [`ResidualResponse::magnitude`]).
    pub fn magnitude(&self, t: f64) -> f64 {
        self.terms_at(t).map(|z| z.norm()).sum()
    }

    /// Every term `c r_k tau^{k-1}/(k-1)! e^{lambda tau}` of the atoms started by `t`.
    fn terms_at(&self, t: f64) -> impl Iterator<Item = Complex64> + '_ {
        self.atoms
            .iter()
            .filter(move |(start, _, _)| *start <= t)
            .flat_map(move |&(start, c, idx)| {
                let tau = t - start;
                self.shapes[idx].iter().flat_map(move |(l, r)| {
                    let e = c * (l * tau).exp();
                    r.iter()
                        .enumerate()
                        .map(move |(k, rk)| rk * tau.powi(k as i32) / factorial(k) * e)
                })
            })
    }
}

impl ResidualResponse {
    /// Builds the closed form valid for `t >= t_ref` (`t_ref` at or after the last atom start).
    pub fn new(model: &Model, atoms: &[Atom], t_ref: f64) -> ResidualResponse {
        let mut terms: Vec<(Complex64, Vec<Complex64>)> = Vec::new();
        // the partial fractions once per distinct (root, power), as in Response::new (a
        // convolved multi-mode shaper has thousands of steps of one shape), each of their
        // roots mapped once to its term
        let mut seen = Shapes::default();
        let mut shapes: Vec<(Shape, Vec<usize>)> = Vec::new();
        for atom in atoms {
            let delta = t_ref - atom.start;
            let (idx, new) = seen.index(model, atom);
            if let Some(shape) = new {
                let at = shape
                    .iter()
                    .map(|(lambda, _)| {
                        match terms.iter().position(|(l, _)| same_root(*l, *lambda)) {
                            Some(t) => t,
                            None => {
                                terms.push((*lambda, Vec::new()));
                                terms.len() - 1
                            }
                        }
                    })
                    .collect();
                shapes.push((shape, at));
            }
            let (shape, at) = &shapes[idx];
            for ((lambda, unit_r), &t) in shape.iter().zip(at) {
                let shift = (lambda * delta).exp() * atom.coefficient;
                let p = &mut terms[t].1;
                if p.len() < unit_r.len() {
                    p.resize(unit_r.len(), Complex64::new(0.0, 0.0));
                }
                for (k1, rk) in unit_r.iter().enumerate() {
                    // (tau + delta)^{k1} / k1!  =  sum_j C(k1, j) tau^j delta^{k1-j} / k1!
                    for (j, pj) in p.iter_mut().enumerate().take(k1 + 1) {
                        *pj +=
                            rk * shift * binom(k1, j) * delta.powi((k1 - j) as i32) / factorial(k1);
                    }
                }
            }
        }
        ResidualResponse { t_ref, terms }
    }

    /// Start of validity.
    pub fn t_ref(&self) -> f64 {
        self.t_ref
    }

    /// `y(t)` for `t >= t_ref`.
    pub fn eval(&self, t: f64) -> f64 {
        let tau = t - self.t_ref;
        self.terms
            .iter()
            .map(|(l, p)| {
                (l * tau).exp()
                    * p.iter()
                        .rev()
                        .fold(Complex64::new(0.0, 0.0), |a, c| a * tau + c)
            })
            .sum::<Complex64>()
            .re
    }

    /// `sum_lambda |e^{lambda tau}| sum_j |c_j| tau^j`: the size of the terms that [`eval`]
    /// adds up. Its rounding error is a few `f64::EPSILON` times this, so where it is far larger
    /// than `|y(t)|` digits are lost to cancellation: that happens when roots nearly coincide
    /// (a pole within `d` of a zero or of a tail root makes residues of size `1/d^q`) and the
    /// terms cancel to a small response.
    ///
    /// [`eval`]: ResidualResponse::eval
    pub fn magnitude(&self, t: f64) -> f64 {
        let tau = t - self.t_ref;
        self.terms
            .iter()
            .map(|(l, p)| {
                (l.re * tau).exp()
                    * p.iter()
                        .enumerate()
                        .map(|(j, c)| c.norm() * tau.powi(j as i32))
                        .sum::<f64>()
            })
            .sum()
    }

    /// The constant part (the final value when everything else decays).
    pub fn final_value(&self) -> f64 {
        self.terms
            .iter()
            .filter(|(l, _)| l.norm() < 1e-12)
            .map(|(_, p)| p[0].re)
            .sum()
    }

    /// Bound `sum |c_j| tau^j e^{Re(lambda) tau}` over the non-constant terms.
    fn envelope(&self, tau: f64) -> f64 {
        self.terms
            .iter()
            .map(|(l, p)| {
                let poly: f64 = p
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| l.norm() >= 1e-12 || *j > 0)
                    .map(|(j, c)| c.norm() * tau.powi(j as i32))
                    .sum();
                poly * (l.re * tau).exp()
            })
            .sum()
    }

    /// Peak of `|y(t) - target|` over `t >= t_ref`: sampled at 48 points per period of the
    /// fastest oscillation (and 1/24 of the fastest time constant), refined by a parabola through
    /// the largest sample and its neighbours, and stopped as soon as the envelope bound can no
    /// longer exceed the peak found or `floor` (or after 60 000 samples).
    pub fn peak_deviation(&self, target: f64, floor: f64) -> f64 {
        let offset = (self.final_value() - target).abs();
        let mut fastest: f64 = 0.0;
        let mut slowest: f64 = f64::INFINITY;
        for (l, p) in &self.terms {
            if l.norm() < 1e-12 && p.len() <= 1 {
                continue;
            }
            let rate = l.im.abs().max(l.re.abs() * std::f64::consts::PI);
            fastest = fastest.max(rate);
            if l.re < 0.0 {
                slowest = slowest.min(-l.re);
            }
        }
        if fastest == 0.0 {
            return offset.max((self.eval(self.t_ref) - target).abs());
        }
        let dt = 2.0 * std::f64::consts::PI / fastest / 48.0;
        let f = |tau: f64| (self.eval(self.t_ref + tau) - target).abs();
        let mut best = offset;
        let mut prev = [f64::NAN, f(0.0)];
        best = best.max(prev[1]);
        let min_span = if slowest.is_finite() {
            1.0 / slowest
        } else {
            0.0
        };
        for i in 1..60_000 {
            let tau = i as f64 * dt;
            let v = f(tau);
            if prev[1] >= v && prev[1] >= prev[0] {
                // local max at tau - dt: parabolic refinement
                let (a, b, c) = (prev[0], prev[1], v);
                let den = a - 2.0 * b + c;
                let peak = if den < 0.0 {
                    let x = 0.5 * (a - c) / den;
                    f(tau - dt + x * dt)
                } else {
                    b
                };
                best = best.max(peak);
            }
            best = best.max(v);
            prev = [prev[1], v];
            if i % 16 == 0
                && tau > min_span.min(200.0 * dt)
                && self.envelope(tau) + offset <= best.max(floor)
            {
                break;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_model::Root;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn partial_fractions_of_repeated_pole() {
        // 1 / (s^2 (s + 1)) = 1/s^2 - 1/s + 1/(s+1)
        let pf = partial_fractions(&[(c(0.0, 0.0), 2), (c(-1.0, 0.0), 1)], &[], 1.0);
        assert!((pf[0].1[0] - c(-1.0, 0.0)).norm() < 1e-14);
        assert!((pf[0].1[1] - c(1.0, 0.0)).norm() < 1e-14);
        assert!((pf[1].1[0] - c(1.0, 0.0)).norm() < 1e-14);
        // (s + 2) / (s + 1)^2 = 1/(s+1) + 1/(s+1)^2
        let pf = partial_fractions(&[(c(-1.0, 0.0), 2)], &[(c(-2.0, 0.0), 1)], 1.0);
        assert!((pf[0].1[0] - c(1.0, 0.0)).norm() < 1e-14);
        assert!((pf[0].1[1] - c(1.0, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn step_response_of_first_order() {
        // G = 1/(s+1), unit step: y = 1 - e^{-t}
        let m = Model::new(vec![Root::new(c(-1.0, 0.0), 1)], vec![], 1.0).unwrap();
        let atoms = [Atom {
            start: 0.0,
            coefficient: c(1.0, 0.0),
            root: c(0.0, 0.0),
            power: 0,
        }];
        let full = Response::new(&m, &atoms);
        for t in [0.0, 0.3, 2.0] {
            assert!((full.at(t) - (1.0 - (-t).exp())).abs() < 1e-14);
        }
        let r = ResidualResponse::new(&m, &atoms, 0.5);
        assert!((r.eval(2.0) - (1.0 - (-2.0f64).exp())).abs() < 1e-14);
        assert!((r.final_value() - 1.0).abs() < 1e-14);
        assert!((r.peak_deviation(1.0, 1e-12) - (-0.5f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn magnitude_accounts_for_cancellation_between_near_roots() {
        // G = k (s + z)/(s + p), p - z = 2.8e-3, dc gain 0.5; a step 1.656 at 0 and the tail
        // 0.979 t^3/3! e^{-z t}: G/(s + z)^4 = k/((s + p)(s + z)^3) has residues ~ 1/(p - z)^3.
        // Expected y(0.37) by a 40-digit convolution integral (mpmath), not by this code.
        let (p, z) = (1.1093340255839663, 1.1064860448385285);
        let m = Model::from_roots(
            vec![Root::new(c(-p, 0.0), 1)],
            vec![Root::new(c(-z, 0.0), 1)],
            0.5,
        )
        .unwrap();
        let atoms = [
            Atom {
                start: 0.0,
                coefficient: c(1.6562637256614154, 0.0),
                root: c(0.0, 0.0),
                power: 0,
            },
            Atom {
                start: 0.0,
                coefficient: c(0.9794710069803434, 0.0),
                root: c(-z, 0.0),
                power: 3,
            },
        ];
        let truth = 0.832_297_612_461_107_9;
        let r = ResidualResponse::new(&m, &atoms, 0.0);
        let full = Response::new(&m, &atoms);
        for (y, size) in [
            (r.eval(0.37), r.magnitude(0.37)),
            (full.at(0.37), full.magnitude(0.37)),
        ] {
            assert!(size > 1e6, "the terms are large: {size}");
            assert!(
                (y - truth).abs() <= 16.0 * f64::EPSILON * size,
                "{y} vs {truth}"
            );
        }
    }
}
