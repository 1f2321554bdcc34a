//! The verifiers are shown to reject (issue 12): correct commands for thesis 4.3
//! (complex poles), the spring-mass of 4.5 (zeros, a tail) and MACE (three modes)
//! are perturbed, and each perturbation is caught by the check that can see it:
//!
//! | perturbation                         | `check::simulate`        | `pmp::verify`        |
//! |--------------------------------------|--------------------------|----------------------|
//! | a switch moved by 1e-4 s             | residual ≥ 1e3 × correct | passes: optimal for the state it reaches (H stays constant, q(t_j) = 0 solvable) |
//! | a level off by 1e-3 of the limit     | residual ≥ 1e3 × correct | `NotApplicable`: not bang-bang |
//! | a pulse dropped                      | residual ≥ 1e3 × correct | (not asserted)       |
//! | a tail coefficient changed by 1e-3   | residual ≥ 1e3 × correct | passes: the tail's transversality rows do not depend on c while it touches no limit |
//! | a longer rest-to-rest bang-bang      | passes (rest to rest)    | `NotOptimal`         |
//!
//! The longer bang-bang commands are the robust commands of 5.1.1 (extra copies of
//! the poles: still rest to rest on the nominal plant, more switches, later t_n)
//! and, for 4.1, a hand-made three-pulse command.

use slew_model::{Model, SystemSpec};
use slew_solver::check::simulate;
use slew_solver::pmp::verify;
use slew_solver::{solve, PmpStatus, Problem, Solution, TailTerm};

fn config(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("config file");
    Problem::from_toml_str(&text).expect("problem")
}

/// The design poles as an all-pole model, as the PMP test takes them.
fn poles_only(system: &SystemSpec) -> Model {
    let m = system.to_model().expect("model");
    Model::from_roots(m.poles, Vec::new(), 1.0).expect("poles")
}

/// A command under test: switch times, amplitudes, tail.
#[derive(Clone, Debug)]
struct Command {
    t: Vec<f64>,
    a: Vec<f64>,
    tail: Vec<TailTerm>,
}

impl Command {
    fn of(s: &Solution) -> Command {
        Command {
            t: s.switch_times.clone(),
            a: s.amplitudes.clone(),
            tail: s.tail.clone(),
        }
    }

    fn levels(&self) -> Vec<f64> {
        let mut acc = 0.0;
        self.a[..self.a.len() - 1]
            .iter()
            .map(|a| {
                acc += a;
                acc
            })
            .collect()
    }

    fn residual(&self, p: &Problem, u_final: f64) -> f64 {
        let plant = p.system.to_model().expect("model");
        simulate(&plant, &self.t, &self.a, &self.tail, u_final, p.motion.dy).max_residual
    }

    fn pmp(&self, p: &Problem, u_final: f64) -> PmpStatus {
        let levels = self.levels();
        verify(
            &poles_only(&p.system),
            &levels,
            &self.t,
            &self.tail,
            u_final,
            &p.limits,
        )
        .status
    }
}

/// The cases: a problem and its correct solution.
fn cases() -> Vec<(&'static str, Problem, Solution)> {
    [
        "ex4_3_complex_poles.toml",
        "spring_mass.toml",
        "mace_3mode.toml",
    ]
    .into_iter()
    .map(|name| {
        let p = config(name);
        let s = solve(&p).expect("solves");
        (name, p, s)
    })
    .collect()
}

/// The correct command passes both checks (else the rejections mean nothing).
fn baseline(name: &str, p: &Problem, s: &Solution) -> f64 {
    let c = Command::of(s);
    let r = c.residual(p, s.final_value);
    assert!(
        r <= 1e-12 * p.motion.dy.abs(),
        "{name}: correct residual {r}"
    );
    assert_eq!(c.pmp(p, s.final_value), PmpStatus::Optimal, "{name}");
    r.max(1e-15)
}

fn assert_caught_by_simulation(name: &str, what: &str, r: f64, correct: f64) {
    assert!(
        r >= 1e3 * correct && r > 1e-7,
        "{name}: {what}: residual {r:.3e} vs correct {correct:.3e}"
    );
}

/// A case's command after a perturbation, with what the checks need to judge it.
struct Perturbed {
    name: &'static str,
    p: Problem,
    u_final: f64,
    /// The residual of the correct command ([`baseline`]).
    correct: f64,
    c: Command,
}

impl Perturbed {
    /// Asserts that the simulation check catches the perturbation `what`.
    fn caught_by_simulation(&self, what: &str) {
        let r = self.c.residual(&self.p, self.u_final);
        assert_caught_by_simulation(self.name, what, r, self.correct);
    }

    /// What the PMP test says of the perturbed command.
    fn pmp(&self) -> PmpStatus {
        self.c.pmp(&self.p, self.u_final)
    }
}

/// Every case, its correct command checked by [`baseline`], then `perturb`ed.
fn perturbed(perturb: impl Fn(&mut Command, &Problem)) -> Vec<Perturbed> {
    cases()
        .into_iter()
        .map(|(name, p, s)| {
            let correct = baseline(name, &p, &s);
            let mut c = Command::of(&s);
            perturb(&mut c, &p);
            Perturbed {
                name,
                p,
                u_final: s.final_value,
                correct,
                c,
            }
        })
        .collect()
}

#[test]
fn a_switch_moved_by_1e_4_is_caught_by_simulation_only() {
    for c in perturbed(|c, _| c.t[1] += 1e-4) {
        c.caught_by_simulation("switch moved");
        // Bang-bang with q(t_j) = 0 solvable at the moved switch and H constant along
        // any such command: the PMP test alone cannot see where the state ends up.
        assert_eq!(c.pmp(), PmpStatus::Optimal, "{}", c.name);
    }
}

#[test]
fn a_level_off_by_1e_3_is_caught_by_both() {
    let level_off = |c: &mut Command, p: &Problem| {
        let lim = p.limits.u_max.max(-p.limits.u_min);
        // The level on [t_1, t_2) only: the steps into and out of it change.
        c.a[1] += 1e-3 * lim;
        c.a[2] -= 1e-3 * lim;
    };
    for c in perturbed(level_off) {
        c.caught_by_simulation("level off");
        assert_eq!(c.pmp(), PmpStatus::NotApplicable, "{}", c.name);
    }
}

#[test]
fn a_dropped_pulse_is_caught_by_simulation() {
    let drop_pulse = |c: &mut Command, _: &Problem| {
        // Remove the pulse on [t_1, t_2): its two steps cancel out of the train.
        let merged = c.a[1] + c.a[2];
        c.t.drain(1..3);
        c.a.drain(1..3);
        c.a.insert(1, merged);
        if merged == 0.0 {
            c.t.remove(1);
            c.a.remove(1);
        }
    };
    for c in perturbed(drop_pulse) {
        c.caught_by_simulation("pulse dropped");
    }
}

#[test]
fn a_changed_tail_coefficient_is_caught_by_simulation_not_by_pmp() {
    let p = config("spring_mass.toml");
    let s = solve(&p).expect("solves");
    let correct = baseline("spring_mass", &p, &s);
    assert!(!s.tail.is_empty(), "the spring-mass command has a tail");
    for k in 0..s.tail.len() {
        let mut c = Command::of(&s);
        let z = c.tail[k].zero;
        // Change the coefficient of one exponential (and its conjugate partner).
        for term in c.tail.iter_mut().filter(|t| t.zero[0] == z[0]) {
            term.coefficient[0] *= 1.0 + 1e-3;
        }
        assert_caught_by_simulation(
            "spring_mass",
            "tail coefficient",
            c.residual(&p, s.final_value),
            correct,
        );
        // The PMP test sees the tail only through its transversality condition, p_nᵀm_k = 0
        // here (no contact with a limit), which does not depend on the coefficients.
        assert_eq!(c.pmp(&p, s.final_value), PmpStatus::Optimal);
    }
}

#[test]
fn a_longer_rest_to_rest_bang_bang_passes_simulation_and_fails_pmp() {
    // Robust commands (5.1.1) of 4.3 and MACE: rest to rest on the nominal plant,
    // more switches, later — not time-optimal for it.
    for name in ["ex4_3_complex_poles.toml", "mace_3mode.toml"] {
        let p = config(name);
        let optimal = solve(&p).expect("solves");
        let mut rp = p.clone();
        // An extra copy of the lowest mode.
        let m = p.system.to_model().expect("model");
        let z = m
            .poles
            .iter()
            .filter(|r| r.value.im > 0.0)
            .min_by(|a, b| a.value.im.total_cmp(&b.value.im))
            .expect("a mode")
            .value;
        let pole = [z.re, z.im];
        rp.design.robust = vec![slew_solver::Robust { pole, extra: 1 }];
        let longer = solve(&rp).expect("robust solves");
        assert!(longer.arrival_time > optimal.arrival_time * 1.05, "{name}");
        assert!(
            longer.switch_times.len() > optimal.switch_times.len(),
            "{name}"
        );
        let c = Command::of(&longer);
        let r = c.residual(&p, longer.final_value);
        assert!(r <= 1e-9 * p.motion.dy.abs(), "{name}: robust residual {r}");
        assert_eq!(
            c.pmp(&p, longer.final_value),
            PmpStatus::NotOptimal,
            "{name}"
        );
    }
    // 4.1 (1/s, ±1, dy = 0.5): +1 for 0.3 s, −1 for 0.1 s, +1 for 0.3 s also moves
    // 0.5 rest to rest, in 0.7 s instead of 0.5 s.
    let p = config("ex4_1_rigid_body.toml");
    let c = Command {
        t: vec![0.0, 0.3, 0.4, 0.7],
        a: vec![1.0, -2.0, 2.0, -1.0],
        tail: Vec::new(),
    };
    assert!(c.residual(&p, 0.0) <= 1e-12, "{}", c.residual(&p, 0.0));
    assert_eq!(c.pmp(&p, 0.0), PmpStatus::NotOptimal);
}
