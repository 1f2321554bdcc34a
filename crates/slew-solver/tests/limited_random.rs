//! Seeded random systems under a rate limit and under a fuel budget (issue 13): rigid-body
//! poles (0..=2; at least one for fuel), flexible modes (undamped ones included), real
//! poles, asymmetric amplitude limits, both signs of the move; the extra limit is drawn
//! relative to the amplitude-only time-optimal command so that it binds (a rate whose ramp
//! to the limit takes 2..40 % of that command's length; a budget of 30..95 % of its fuel).
//!
//! **Every case must be solved**, and each answer is checked:
//! - by an independent simulation (tests/independent: residues of G(s)·U(s) on the exact
//!   roots the case was generated from; a rate-limited command as its slope steps driving
//!   G(s)/s);
//! - against the limits at their true extrema: every slope within ±rate and u at every
//!   ramp's end within the amplitude limits; every level of a fuel-limited command at a
//!   limit or zero and its exact fuel within the budget;
//! - against the grid LP reference (`limited::grid_optimum`, 256 cells): the grid's command
//!   is admissible, so slew must arrive no later than it (up to the LP's feasibility
//!   tolerance, 1e-6 relative), and no earlier than the grid's resolution allows (within
//!   (switches + 2) cells of it);
//! - for monotonicity: the limit loosened by half never gives a slower command.
//!
//! A returned command that fails any check fails the test. A case the solver refuses with a
//! typed error is counted as unsolved (known limitation, docs/solver.md "Rate and fuel
//! limits": level sequences of rate-limited commands with many amplitude holds that the grid
//! does not resolve); more than [`UNSOLVED_BUDGET`] of them fail the test, any of them with
//! `SLEW_LIMITED_STRICT=1`. `SLEW_LIMITED_CASES` sets the count per constraint (default 60).

mod independent;

use independent::{Cmd, Plant};
use num_complex::Complex64 as C;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use slew_model::SystemSpec;
use slew_solver::limited::grid_optimum;
use slew_solver::{solve, Limits, Move, Problem, Solution};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Rate,
    Fuel,
}

#[derive(Debug, Clone)]
struct Case {
    problem: Problem,
    plant: Plant,
    /// drawn fraction that sets the extra limit
    frac: f64,
}

/// A case's system and amplitude-only problem.
fn build(
    kind: Kind,
    rigid: usize,
    reals: Vec<f64>,
    modes: Vec<(f64, f64)>,
    (u_max, u_min, size, neg, frac): (f64, f64, f64, bool, f64),
) -> Option<Case> {
    let rigid = if kind == Kind::Fuel {
        rigid.max(1)
    } else {
        rigid
    };
    let mut poles: Vec<(C, usize)> = Vec::new();
    if rigid > 0 {
        poles.push((C::new(0.0, 0.0), rigid));
    }
    for r in reals {
        poles.push((C::new(r, 0.0), 1));
    }
    for (hz, zeta) in modes {
        let w = 2.0 * std::f64::consts::PI * hz;
        let p = C::new(-zeta * w, w * (1.0f64 - zeta * zeta).sqrt());
        poles.push((p, 1));
        poles.push((p.conj(), 1));
    }
    let order: usize = poles.iter().map(|p| p.1).sum();
    if order == 0 || order > 8 {
        return None;
    }
    let plant = Plant::new(poles.clone(), Vec::new(), 1.0);
    let dy = independent::drawn_move(rigid, size, neg, (u_min, u_max));
    let system = independent::roots_spec(&poles, 1.0);
    Some(Case {
        problem: Problem::new(system, Limits::amplitude(u_min, u_max), dy),
        plant,
        frac,
    })
}

fn case(kind: Kind) -> impl Strategy<Value = Case> {
    let zeta = prop_oneof![1 => Just(0.0), 3 => 0.0f64..0.5];
    (
        0usize..=2,
        prop::collection::vec(-5.0f64..-0.2, 0..=2),
        prop::collection::vec((0.1f64..2.0, zeta), 0..=2),
        (
            0.5f64..2.0,
            -2.0f64..-0.5,
            0.1f64..2.0,
            any::<bool>(),
            0.0f64..1.0,
        ),
    )
        .prop_filter_map("1..=8 poles", move |(rigid, reals, modes, rest)| {
            build(kind, rigid, reals, modes, rest)
        })
}

/// du/dt of a rate-limited command as steps: the change of slope at each switch time, back
/// to 0 at t_n.
fn slope_steps(slopes: &[f64]) -> Vec<f64> {
    let mut prev = 0.0;
    let mut steps: Vec<f64> = slopes
        .iter()
        .map(|v| {
            let a = v - prev;
            prev = *v;
            a
        })
        .collect();
    steps.push(-prev);
    steps
}

/// Durations of the solution's segments.
fn durations(s: &Solution) -> Vec<f64> {
    s.switch_times.windows(2).map(|t| t[1] - t[0]).collect()
}

/// The amplitude-only command's fuel (it ends at zero for a rigid-body system).
fn fuel_of(s: &Solution) -> f64 {
    s.levels()
        .iter()
        .zip(durations(s))
        .map(|(l, d)| l.abs() * d)
        .sum()
}

/// Poses the extra limit from the amplitude-only answer `free`.
fn limited(case: &Case, kind: Kind, free: &Solution, loosen: f64) -> Problem {
    let mut p = case.problem.clone();
    match kind {
        Kind::Rate => {
            let ramp = (0.02 + 0.38 * case.frac) * free.arrival_time;
            p.limits.rate = Some(loosen * p.limits.u_max.max(-p.limits.u_min) / ramp);
        }
        Kind::Fuel => {
            // One rigid-body pole: ∫|u| >= |dy|/K for any horizon (K = 1 here).
            let least = if case.plant.rigid() == 1 {
                p.motion.dy.abs()
            } else {
                0.0
            };
            let bang_bang = fuel_of(free);
            // A bang-bang command that already spends the least cannot be beaten: its
            // budget is drawn above it (not binding), else between the least and it.
            let drawn = if bang_bang <= least * (1.0 + 1e-6) {
                bang_bang * (1.01 + case.frac)
            } else {
                least + (0.3 + 0.65 * case.frac) * (bang_bang - least)
            };
            p.limits.fuel = Some(loosen * drawn);
        }
    }
    p
}

/// Share of cases the solver may refuse with a typed error (measured: docs/solver.md).
const UNSOLVED_BUDGET: f64 = 0.1;

/// Why a case failed, or None.
fn check(case: &Case, kind: Kind) -> Option<String> {
    let free = match solve(&case.problem) {
        Ok(s) => s,
        Err(e) => return Some(format!("amplitude-only problem unsolved: {e}")),
    };
    let p = limited(case, kind, &free, 1.0);
    let s = match solve(&p) {
        Ok(s) => s,
        Err(e) => return Some(format!("unsolved: {e}")),
    };
    let (u_min, u_max, dy) = (p.limits.u_min, p.limits.u_max, p.motion.dy);
    let span = u_max - u_min;
    let d = durations(&s);
    let residual = match kind {
        Kind::Rate => {
            let rate = p.limits.rate.unwrap();
            if let Some(k) = s.slopes.iter().position(|v| v.abs() > rate * (1.0 + 1e-9)) {
                return Some(format!("slope {} beyond the rate {rate}", s.slopes[k]));
            }
            let mut u = 0.0;
            for (v, dk) in s.slopes.iter().zip(&d) {
                u += v * dk;
                if u > u_max + 1e-9 * span || u < u_min - 1e-9 * span {
                    return Some(format!("u = {u} at a ramp's end, outside the limits"));
                }
            }
            let mut poles = case.plant.poles.clone();
            match poles.iter_mut().find(|p| p.0.norm() == 0.0) {
                Some(p) => p.1 += 1,
                None => poles.push((C::new(0.0, 0.0), 1)),
            }
            let integrated = Plant {
                poles,
                ..case.plant.clone()
            };
            let cmd = Cmd {
                switch_times: s.switch_times.clone(),
                amplitudes: slope_steps(&s.slopes),
                tail: Vec::new(),
            };
            integrated.residual(&cmd, dy)
        }
        Kind::Fuel => {
            let budget = p.limits.fuel.unwrap();
            let levels = s.levels();
            if let Some(l) = levels.iter().find(|&&l| {
                (l - u_max).abs() > 1e-12 * span && (l - u_min).abs() > 1e-12 * span && l != 0.0
            }) {
                return Some(format!("level {l} is neither a limit nor a coast"));
            }
            let spent: f64 = levels.iter().zip(&d).map(|(l, dk)| l.abs() * dk).sum();
            if spent > budget * (1.0 + 1e-9) {
                return Some(format!("spends {spent} of a budget of {budget}"));
            }
            case.plant.residual(&Cmd::from_solution(&s), dy)
        }
    };
    if residual.is_nan() || residual > 1e-6 * dy.abs() {
        return Some(format!("independent residual {residual:.3e}"));
    }
    let cells = 256;
    let g = match grid_optimum(&p, cells) {
        Ok(g) => g,
        Err(e) => return Some(format!("grid reference: {e}")),
    };
    let t = s.arrival_time;
    let h = g.horizon / cells as f64;
    let allowed = (s.switch_times.len() + 1) as f64 * h;
    if t > g.horizon * (1.0 + 1e-6) || g.horizon - t > allowed {
        return Some(format!(
            "arrival {t} against the grid's {} ({cells} cells: must be within {allowed:.3e} below it)",
            g.horizon
        ));
    }
    match solve(&limited(case, kind, &free, 1.5)) {
        Ok(l) if l.arrival_time <= t * (1.0 + 1e-9) => None,
        Ok(l) => Some(format!(
            "a looser limit is slower: {} > {t}",
            l.arrival_time
        )),
        Err(e) => Some(format!("unsolved with the limit loosened by half: {e}")),
    }
}

fn sweep(kind: Kind) {
    let (cases, mut runner) = independent::seeded_runner("SLEW_LIMITED_CASES", 60);
    let strategy = case(kind);
    let start = std::time::Instant::now();
    let strict = std::env::var("SLEW_LIMITED_STRICT").is_ok_and(|v| v == "1");
    let (mut wrong, mut unsolved) = (Vec::new(), Vec::new());
    for i in 0..cases {
        let c = strategy.new_tree(&mut runner).expect("strategy").current();
        if let Some(why) = check(&c, kind) {
            let text = solve(&c.problem)
                .map(|free| toml::to_string(&limited(&c, kind, &free, 1.0)).unwrap_or_default())
                .unwrap_or_default();
            let entry = format!("#{i}: {why}\n{text}");
            if why.contains("unsolved") {
                unsolved.push(entry);
            } else {
                wrong.push(entry);
            }
        }
    }
    independent::report_sweep(&format!("{kind:?}"), cases, start, &wrong, &unsolved);
    let allowed = if strict {
        0
    } else {
        (UNSOLVED_BUDGET * cases as f64).floor() as usize
    };
    assert!(
        unsolved.len() <= allowed,
        "{} of {cases} unsolved (at most {allowed} allowed)",
        unsolved.len()
    );
}

#[test]
fn random_rate_limited_commands_are_solved_and_verified() {
    sweep(Kind::Rate);
}

#[test]
fn random_fuel_limited_commands_are_solved_and_verified() {
    sweep(Kind::Fuel);
}

/// A rigid body with a flexible mode and a pair of zeros (the spring-mass of thesis 4.5 in
/// shape), rate-limited so that the amplitude limit is not reached: the pure-rate command
/// with a tail at the zeros. Checked by residues on the exact roots (the slopes' steps and
/// du/dt's tail into G(s)/s), u inside the limits and du/dt within the rate on the tail too.
#[test]
fn a_rate_limit_with_zeros_gives_the_pure_rate_command_and_its_tail() {
    let mode = C::new(-0.2, 1.96);
    let zero = C::new(-0.2, 0.98);
    let zeros = vec![(zero, 1), (zero.conj(), 1)];
    let rate = 0.5;
    let problem = Problem {
        system: SystemSpec {
            poles: Some(vec![
                [0.0, 0.0],
                [0.0, 0.0],
                [mode.re, mode.im],
                [mode.re, -mode.im],
            ]),
            zeros: Some(vec![[zero.re, zero.im], [zero.re, -zero.im]]),
            dc_gain: Some(1.0),
            ..Default::default()
        },
        limits: Limits {
            rate: Some(rate),
            ..Limits::amplitude(-1.0, 1.0)
        },
        motion: Move { dy: 0.5 },
        design: Default::default(),
    };
    let s = solve(&problem).unwrap();
    assert!(!s.tail.is_empty() && !s.slopes.is_empty());
    assert!(
        s.notes.iter().any(|n| n.contains("pure-rate")),
        "{:?}",
        s.notes
    );
    let (lo, hi) = s.command().range();
    assert!(hi <= 1.0 && lo >= -1.0);
    // du/dt: the slopes' steps, then the derivative of u's tail, d/dτ (c τ^j/j! e^{zτ})
    let amplitudes = slope_steps(&s.slopes);
    let mut tail = Vec::new();
    for t in &s.tail {
        let (z, c, j) = (
            C::new(t.zero[0], t.zero[1]),
            C::new(t.coefficient[0], t.coefficient[1]),
            t.power as usize,
        );
        tail.push((z, c * z, j));
        if j > 0 {
            tail.push((z, c, j - 1));
        }
    }
    let cmd = Cmd {
        switch_times: s.switch_times.clone(),
        amplitudes,
        tail,
    };
    let integrated = Plant::new(
        vec![(C::new(0.0, 0.0), 3), (mode, 1), (mode.conj(), 1)],
        zeros,
        1.0,
    );
    let residual = integrated.residual(&cmd, 0.5);
    assert!(residual < 1e-9, "independent residual {residual:e}");
    let peak_rate = (0..4000)
        .map(|i| cmd.at(s.arrival_time + 0.005 * i as f64).abs())
        .fold(0.0, f64::max);
    assert!(
        peak_rate <= rate * (1.0 + 1e-9),
        "du/dt on the tail reaches {peak_rate}"
    );
}
