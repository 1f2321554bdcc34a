//! The tail's side of the PMP test (end of thesis 6.2.2): the transversality
//! condition on the final state the tail needs.
//!
//! A tail u(τ) = u_final + Σ_k c_k φ_k(τ) (τ = t − t_n; for a complex zero the real
//! parameters are Re c and Im c of the pair, φ = 2 Re w and −2 Im w with
//! w = τ^l/l!·e^{zτ}) brings the system to rest only if the state at t_n is
//!
//! x_f(c) = x_rest + Σ_k c_k m_k,  m_k = (−1)^l (zI − A)^{−(l+1)} B  (real/imag parts),
//!
//! the value at σ = 0 of the particular solution of x' = Ax + B σ^l/l!·e^{zσ} (the
//! homogeneous part, the modes of A, must vanish). The pulse train ends at the
//! point of the reachable set R(t_n) that minimises p_nᵀx; no admissible tail may
//! ask for a state beyond that supporting plane, so c maximises p_nᵀ x_f(c) over the
//! convex set of tails inside the limits. By its KKT conditions
//!
//! Σ_i p_n,i m_k,i = Σ_a ν_a s_a φ_k(τ_a),  ν_a >= 0,
//!
//! over the contacts τ_a where the tail touches a limit (s_a = +1 at u_max, −1 at
//! u_min; τ = 0 included). Without this condition a costate that only fits the
//! switches accepts a command that a different tail would beat.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::tail::golden_max;
use crate::{Limits, TailTerm};

/// A point where the tail touches a limit: s·φ(τ) per real tail parameter.
#[derive(Debug, Clone)]
pub(crate) struct Contact {
    pub gradient: Vec<f64>,
}

/// The transversality rows of a tail: m_k per real parameter and the contacts.
#[derive(Debug, Clone, Default)]
pub(crate) struct Transversality {
    /// m_k (the state at t_n the k-th real tail parameter asks for), one per parameter.
    pub m: Vec<DVector<f64>>,
    pub contacts: Vec<Contact>,
}

/// A real tail parameter: the exponential `zero`, `power` l, and whether it is the
/// imaginary part (φ = −2 Im w) of a complex pair; `scale` is 2 for a pair, 1 else.
#[derive(Debug, Clone, Copy)]
struct Param {
    zero: Complex64,
    power: u32,
    imaginary: bool,
    scale: f64,
}

fn params(tail: &[TailTerm]) -> Vec<Param> {
    let mut out = Vec::new();
    for t in tail {
        let zero = Complex64::new(t.zero[0], t.zero[1]);
        if zero.im > 0.0 {
            for imaginary in [false, true] {
                out.push(Param {
                    zero,
                    power: t.power,
                    imaginary,
                    scale: 2.0,
                });
            }
        } else if zero.im == 0.0 {
            out.push(Param {
                zero,
                power: t.power,
                imaginary: false,
                scale: 1.0,
            });
        }
    }
    out
}

impl Param {
    /// The real function of the parameter from a complex one: scale·Re w or −scale·Im w.
    fn part(&self, w: Complex64) -> f64 {
        if self.imaginary {
            -self.scale * w.im
        } else {
            self.scale * w.re
        }
    }
}

/// τ^l/l!·e^{zτ}.
fn basis(zero: Complex64, power: u32, tau: f64) -> Complex64 {
    let mut f = 1.0;
    for j in 1..=power {
        f *= tau / f64::from(j);
    }
    (zero * tau).exp() * f
}

/// u(τ) of the tail as the solution lists it (conjugate terms included).
fn value(tail: &[TailTerm], u_final: f64, tau: f64) -> f64 {
    u_final
        + tail
            .iter()
            .map(|t| {
                let c = Complex64::new(t.coefficient[0], t.coefficient[1]);
                (c * basis(Complex64::new(t.zero[0], t.zero[1]), t.power, tau)).re
            })
            .sum::<f64>()
}

/// A bound on |u(τ') − u_final| for τ' >= τ past the humps of the powers.
fn envelope(tail: &[TailTerm], tau: f64) -> f64 {
    tail.iter()
        .map(|t| {
            let c = t.coefficient[0].hypot(t.coefficient[1]);
            c * basis(Complex64::new(t.zero[0], 0.0), t.power, tau).re
        })
        .sum()
}

/// The maximum of `f` (sign·(u − bound)) on [a, b] by golden section: where and its value.
fn refine(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let t = golden_max(f, a, b, 1e-12, 200);
    (t, f(t))
}

/// Where the tail touches a limit (within `tol`): local maxima at u_max, minima at
/// u_min, and τ = 0, scanned on a grid of 1/64 of the fastest period and 1/16 of the
/// fastest time constant until the envelope cannot reach a limit any more.
fn contacts(tail: &[TailTerm], u_final: f64, limits: &Limits, tol: f64) -> Vec<(f64, f64)> {
    let mut step = f64::INFINITY;
    let mut hump: f64 = 0.0;
    for t in tail {
        let (re, im) = (t.zero[0], t.zero[1]);
        if im != 0.0 {
            step = step.min(2.0 * std::f64::consts::PI / im.abs() / 64.0);
        }
        step = step.min(1.0 / (16.0 * re.abs().max(1e-12)));
        hump = hump.max(f64::from(t.power) / re.abs().max(1e-12));
    }
    let reach = 0.5 * (limits.u_max - u_final).min(u_final - limits.u_min);
    let mut out = Vec::new();
    for (sign, bound) in [(1.0, limits.u_max), (-1.0, limits.u_min)] {
        let f = |tau: f64| sign * (value(tail, u_final, tau) - bound);
        if f(0.0) >= -tol {
            out.push((0.0, sign));
        }
        // A peak inside the first cell is no sampled maximum: search [0, 2·step] itself.
        let (t, v) = refine(&f, 0.0, 2.0 * step);
        if v >= -tol && t > 1e-9 * step && t < step {
            out.push((t, sign));
        }
        let (mut prev, mut cur) = (f(0.0), f(step));
        let mut k = 2usize;
        loop {
            let tau = k as f64 * step;
            let next = f(tau);
            // a sampled maximum within reach of the bound (the grid misses the true
            // peak by far less than 1 % of the swing)
            if cur >= prev && cur > next && cur >= -tol - 0.01 * envelope(tail, tau - step) {
                let (t, v) = refine(&f, tau - 2.0 * step, tau);
                if v >= -tol {
                    out.push((t, sign));
                }
            }
            prev = cur;
            cur = next;
            k += 1;
            if (tau > hump && envelope(tail, tau) < reach) || k > 4_000_000 {
                break;
            }
        }
    }
    out
}

impl Transversality {
    /// The rows of a tail on the modal realization (A, B); empty without a tail.
    pub fn new(
        a: &DMatrix<f64>,
        b: &DVector<f64>,
        tail: &[TailTerm],
        u_final: f64,
        limits: &Limits,
    ) -> Option<Transversality> {
        let ps = params(tail);
        if ps.is_empty() {
            return Some(Transversality::default());
        }
        let nx = a.nrows();
        let ac = a.map(|x| Complex64::new(x, 0.0));
        let bc = b.map(|x| Complex64::new(x, 0.0));
        let mut m = Vec::with_capacity(ps.len());
        for p in &ps {
            // (−1)^l (zI − A)^{−(l+1)} B
            let lu = (DMatrix::<Complex64>::identity(nx, nx) * p.zero - &ac).lu();
            let mut v = bc.clone();
            for _ in 0..=p.power {
                v = lu.solve(&v)?;
            }
            if p.power % 2 == 1 {
                v = -v;
            }
            m.push(v.map(|w| p.part(w)));
        }
        let tol = 1e-7 * (limits.u_max - limits.u_min);
        let contacts = contacts(tail, u_final, limits, tol)
            .into_iter()
            .map(|(tau, sign)| Contact {
                gradient: ps
                    .iter()
                    .map(|p| sign * p.part(basis(p.zero, p.power, tau)))
                    .collect(),
            })
            .collect();
        Some(Transversality { m, contacts })
    }

    /// The rows of the joint system in (p_n, ν): m_kᵀ p_n − Σ_a ν_a s_a φ_k(τ_a) = 0.
    pub fn rows(&self, nx: usize) -> Vec<DVector<f64>> {
        let na = self.contacts.len();
        self.m
            .iter()
            .enumerate()
            .map(|(k, mk)| {
                DVector::from_fn(nx + na, |i, _| {
                    if i < nx {
                        mk[i]
                    } else {
                        -self.contacts[i - nx].gradient[k]
                    }
                })
            })
            .collect()
    }
}
