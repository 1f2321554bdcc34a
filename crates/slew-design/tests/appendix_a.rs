//! Appendix A (eq. A.42/A.43) against exact simulation: random systems (rigid-body, real and
//! complex poles, real and complex zeros) driven by random pulse trains with exponential tails.
//! The simulation is exact: slew_model's zero-order hold over each constant segment, and for the
//! tail (and a polynomial piece) the augmented matrix exponential of the plant driven by the tail's own generator
//! (a Jordan block per tail term, complex arithmetic).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use proptest::prelude::*;
use slew_design::residual::{Atom, ResidualResponse, Response};
use slew_model::{Model, Root};

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// Exact output at the times `ts` (all >= t_n) for steps `(t_j, a_j)` and tail atoms at `t_n`.
fn simulate(model: &Model, steps: &[(f64, f64)], tail: &[Atom], ts: &[f64]) -> Vec<f64> {
    let ss = model.realize();
    let n = ss.order();
    let mut x = DVector::<f64>::zeros(n);
    let mut u = 0.0;
    let mut t = 0.0;
    for &(tj, aj) in steps {
        if tj > t {
            ss.zoh(tj - t).step(&mut x, u);
            t = tj;
        }
        u += aj;
    }
    // Augmented complex system: plant state, then one Jordan chain per tail atom.
    let m: usize = tail.iter().map(|a| a.power as usize + 1).sum();
    let dim = n + m + 1; // last state: constant 1 carrying the held input u
    let mut big = DMatrix::<Complex64>::zeros(dim, dim);
    for i in 0..n {
        for j in 0..n {
            big[(i, j)] = c(ss.a[(i, j)], 0.0);
        }
        big[(i, dim - 1)] = c(ss.b[i] * u, 0.0);
    }
    let mut off = n;
    let mut outputs = Vec::new(); // (state index of g_0, coefficient)
    for a in tail {
        let q = a.power as usize + 1;
        for k in 0..q {
            big[(off + k, off + k)] = a.root;
            if k + 1 < q {
                big[(off + k, off + k + 1)] = c(1.0, 0.0);
            }
        }
        for i in 0..n {
            big[(i, off)] += c(ss.b[i], 0.0) * a.coefficient;
        }
        outputs.push((off, a.coefficient));
        off += q;
    }
    let mut z0 = DVector::<Complex64>::zeros(dim);
    for i in 0..n {
        z0[i] = c(x[i], 0.0);
    }
    let mut off = n;
    for a in tail {
        z0[off + a.power as usize] = c(1.0, 0.0);
        off += a.power as usize + 1;
    }
    z0[dim - 1] = c(1.0, 0.0);
    ts.iter()
        .map(|&tt| {
            let z = (&big * c(tt - t, 0.0)).exp() * &z0;
            let mut y = c(ss.d * u, 0.0);
            for i in 0..n {
                y += c(ss.c[i], 0.0) * z[i];
            }
            for (idx, coef) in &outputs {
                y += c(ss.d, 0.0) * coef * z[*idx];
            }
            y.re
        })
        .collect()
}

#[derive(Debug, Clone)]
struct Case {
    rigid: usize,
    modes: Vec<(f64, f64)>,
    real_pole: Option<f64>,
    zero_mode: Option<(f64, f64)>,
    real_zero: Option<f64>,
    dc: f64,
    steps: Vec<(f64, f64)>,
    tail: Vec<(f64, f64, u32)>,
    ramp: Option<(f64, u32)>,
}

fn case() -> impl Strategy<Value = Case> {
    (
        0usize..=2,
        prop::collection::vec((0.2f64..2.0, 0.0f64..0.5), 0..=2),
        prop::option::of(0.2f64..3.0),
        prop::option::of((0.3f64..2.5, 0.02f64..0.6)),
        prop::option::of(0.3f64..3.0),
        0.5f64..2.0,
        prop::collection::vec((0.0f64..1.5, -2.0f64..2.0), 1..=6),
        prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, 0u32..=3), 0..=2),
        prop::option::of((-1.0f64..1.0, 1u32..=3)),
    )
        .prop_map(
            |(rigid, modes, real_pole, zero_mode, real_zero, dc, steps, tail, ramp)| Case {
                rigid,
                modes,
                real_pole,
                zero_mode,
                real_zero,
                dc,
                steps,
                tail,
                ramp,
            },
        )
        .prop_filter("needs a pole", |k| {
            k.rigid + 2 * k.modes.len() + usize::from(k.real_pole.is_some()) > 0
        })
}

/// A generated system with its steps `(t_j, a_j)` and tail atoms.
type Built = (Model, Vec<(f64, f64)>, Vec<Atom>);

fn build(k: &Case) -> Option<Built> {
    let mut poles = Vec::new();
    if k.rigid > 0 {
        poles.push(Root::new(c(0.0, 0.0), k.rigid));
    }
    for &(hz, zeta) in &k.modes {
        let w = 2.0 * std::f64::consts::PI * hz;
        let p = c(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        poles.push(Root::new(p, 1));
        poles.push(Root::new(p.conj(), 1));
    }
    if let Some(p) = k.real_pole {
        poles.push(Root::new(c(-p, 0.0), 1));
    }
    let np: usize = poles.iter().map(|r| r.multiplicity).sum();
    let mut zeros = Vec::new();
    let mut tail_roots = Vec::new();
    if let Some((hz, zeta)) = k.zero_mode {
        if np >= 2 {
            let w = 2.0 * std::f64::consts::PI * hz;
            let z = c(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
            zeros.push(Root::new(z, 1));
            zeros.push(Root::new(z.conj(), 1));
            tail_roots.push(z);
        }
    }
    if let Some(z) = k.real_zero {
        if np > zeros.len() {
            zeros.push(Root::new(c(-z, 0.0), 1));
            tail_roots.push(c(-z, 0.0));
        }
    }
    let model = Model::from_roots(poles, zeros, k.dc).ok()?;
    let mut steps = k.steps.clone();
    steps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tn = steps.last().map_or(0.0, |s| s.0);
    let mut atoms = Vec::new();
    for (root, &(re, im, power)) in tail_roots.iter().zip(&k.tail) {
        if root.im != 0.0 {
            for (r, cf) in [(*root, c(re, im)), (root.conj(), c(re, -im))] {
                atoms.push(Atom {
                    start: tn,
                    coefficient: cf,
                    root: r,
                    power,
                });
            }
        } else {
            atoms.push(Atom {
                start: tn,
                coefficient: c(re, 0.0),
                root: *root,
                power,
            });
        }
    }
    // A polynomial piece (t - t_n)^p/p! starting at t_n: its root 0 merges with rigid-body poles.
    if let Some((cf, power)) = k.ramp {
        atoms.push(Atom {
            start: tn,
            coefficient: c(cf, 0.0),
            root: c(0.0, 0.0),
            power,
        });
    }
    Some((model, steps, atoms))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, .. ProptestConfig::default() })]

    #[test]
    fn analytic_residual_equals_exact_simulation(k in case()) {
        let Some((model, steps, tail)) = build(&k) else { return Ok(()); };
        let tn = steps.last().map_or(0.0, |s| s.0);
        let mut atoms: Vec<Atom> = steps
            .iter()
            .map(|&(t, a)| Atom { start: t, coefficient: c(a, 0.0), root: c(0.0, 0.0), power: 0 })
            .collect();
        atoms.extend(tail.iter().copied());
        let residual = ResidualResponse::new(&model, &atoms, tn);
        let full = Response::new(&model, &atoms);
        let ts: Vec<f64> = [0.0, 0.37, 1.1, 2.9].iter().map(|d| tn + d).collect();
        let sim = simulate(&model, &steps, &tail, &ts);
        for (t, ys) in ts.iter().zip(&sim) {
            // The partial-fraction sums round to a few eps times the size of their terms, which
            // near-coincident roots make large (residues ~ 1/d^q): that rounding, and 1e-9 of
            // the response for the simulation's matrix exponential, is the tolerance.
            let scale = 1.0 + ys.abs();
            let ya = residual.eval(*t);
            let tol = 1e-9 * scale + 16.0 * f64::EPSILON * residual.magnitude(*t);
            prop_assert!((ya - ys).abs() <= tol, "t={t}: analytic {ya} vs simulated {ys} (tol {tol})");
            let yf = full.at(*t);
            let tol = 1e-9 * scale + 16.0 * f64::EPSILON * full.magnitude(*t);
            prop_assert!((yf - ys).abs() <= tol, "full response at {t}: {yf} vs {ys} (tol {tol})");
        }
    }
}
