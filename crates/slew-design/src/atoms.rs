//! A command as the atoms of the analytic residual ([`crate::residual`]): a step is one atom
//! (`ρ = 0, p = 0`, eq. A.3), a tail term one atom at its zero (eq. A.4), and a polynomial
//! piece `P(t − s)` on `[s, e)` the atoms `Σ_k c_k k! (t−s)^k/k! 1(t−s)` minus the Taylor
//! expansion at its end, `Σ_j P^{(j)}(e−s) (t−e)^j/j! 1(t−e)`.

use crate::residual::Atom;
use num_complex::Complex64;
use slew_command::{derivative, Command};

/// The atoms of `command`, whose sum is `u(t)`.
pub fn of(command: &Command) -> Vec<Atom> {
    let real = |v: f64| Complex64::new(v, 0.0);
    let mut atoms: Vec<Atom> = command
        .steps
        .iter()
        .map(|s| Atom {
            start: s.time,
            coefficient: real(s.amplitude),
            root: real(0.0),
            power: 0,
        })
        .collect();
    for p in &command.pieces {
        let mut fact = 1.0;
        let mut deriv = p.coefficients.clone();
        for k in 0..p.coefficients.len() {
            if k > 0 {
                fact *= k as f64;
            }
            atoms.push(Atom {
                start: p.start,
                coefficient: real(p.coefficients[k] * fact),
                root: real(0.0),
                power: k as u32,
            });
            let x = p.end - p.start;
            let value = deriv.iter().rev().fold(0.0, |a, c| a * x + c);
            atoms.push(Atom {
                start: p.end,
                coefficient: real(-value),
                root: real(0.0),
                power: k as u32,
            });
            deriv = derivative(&deriv);
        }
    }
    atoms.extend(command.tail.iter().map(|t| Atom {
        start: command.tail_start,
        coefficient: t.c(),
        root: t.z(),
        power: t.power,
    }));
    atoms
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_command::TailTerm;
    use slew_shaping::{smooth_move, MoveSpec};

    /// The atoms of a command reproduce the command itself: `sum c (t-T)^p/p! e^{rho (t-T)}`.
    #[test]
    fn atoms_reproduce_the_command() {
        let spec = MoveSpec {
            rigid_body_poles: 0,
            dc_gain: 2.0,
            u_min: -1.0,
            u_max: 1.0,
            dy: 1.5,
        };
        let mut c = smooth_move(&spec, 1.3).unwrap();
        c.tail_start = 1.3;
        for s in [1.0, -1.0] {
            c.tail.push(TailTerm {
                zero: [-0.5, 2.0 * s],
                coefficient: [0.1, -0.2 * s],
                power: 1,
            });
        }
        let atoms = of(&c);
        for i in 0..=60 {
            let t = i as f64 * 0.05;
            let v: f64 = atoms
                .iter()
                .filter(|a| a.start <= t)
                .map(|a| {
                    let tau = t - a.start;
                    let fact = (1..=a.power).fold(1.0, |f, k| f * k as f64);
                    (a.coefficient * tau.powi(a.power as i32) / fact * (a.root * tau).exp()).re
                })
                .sum();
            assert!(
                (v - c.value_at(t)).abs() < 1e-9,
                "t = {t}: {v} vs {}",
                c.value_at(t)
            );
        }
        assert!(
            (c.value_at(60.0) - 0.75).abs() < 1e-9,
            "{}",
            c.value_at(60.0)
        );
    }
}
