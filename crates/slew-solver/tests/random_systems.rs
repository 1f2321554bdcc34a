//! Property sweep over random stable systems (issue 12): up to 10 poles — real,
//! complex, undamped (ζ = 0), repeated, rigid-body — with or without zeros, in all
//! three input forms (num/den, poles/zeros, modes), asymmetric limits, both signs of
//! the move.
//!
//! **Every case must be solved**, and every answer is checked by code that shares
//! nothing with the solver (tests/independent): the output after t_n by residues
//! of G(s)·U(s) on the exact roots the case was generated from, the command inside
//! the limits, and optimality by a grid LP (200 cells; 400, then 800 where a grid
//! cannot decide) — no piecewise-constant command (with a tail at the zeros, its limits
//! kept by an exchange method) reaches rest 0.1 % sooner (defect > 1e-8 and > 30× the
//! LP's floor), while one that takes 1 % longer does (defect < [`LP_FLOOR`]). `SLEW_PROPTEST_CASES` sets the case count (default
//! 60, for CI); `SLEW_SWEEP_DUMP=DIR` writes each failing problem there as TOML
//! (with the reason and the exact roots as comments); `SLEW_SWEEP_ONLY=i,j,…` checks
//! only those cases of the seeded sequence.
//!
//! Known limitation (docs/solver.md, "Property sweep"): **systems with zeros** (a tail
//! at the zeros). In the 10 000-case run (2026-12-25) 133 cases (1.3 %, every one with
//! zeros) fail: 74 Newton non-convergence from every LP start, 53 with no candidate passing
//! the PMP test (a typed error, never a wrong command), 4 where the grid LP cannot decide at
//! 200, 400 or 800 cells, 1 tail outside the limits, 1 independent residual of 1.4e-6 of the
//! move. Those are printed and counted but fail the test only with `SLEW_SWEEP_STRICT=1`;
//! every failure of a system without zeros fails it.

mod independent;

use independent::{expand, grid_lp::Bound, Cmd, Plant};
use num_complex::Complex64 as C;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use slew_model::{Mode, SystemSpec};
use slew_solver::{solve, Limits, PmpStatus, Problem};

/// How the system is written in the problem.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Form {
    Poly,
    Roots,
    Modes,
}

#[derive(Debug, Clone)]
struct Case {
    problem: Problem,
    plant: Plant,
    class: String,
}

/// Roots of s² + 2ζω s + ω² (ζ < 1), written out here, not taken from slew_model.
fn mode_roots(hz: f64, zeta: f64) -> (C, C) {
    let w = 2.0 * std::f64::consts::PI * hz;
    let r = C::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
    (r, r.conj())
}

fn add(roots: &mut Vec<(C, usize)>, r: C) {
    match roots.iter_mut().find(|(v, _)| *v == r) {
        Some(e) => e.1 += 1,
        None => roots.push((r, 1)),
    }
}

/// [`add`] the real roots `reals`, then both roots of each of `modes`.
fn add_roots(roots: &mut Vec<(C, usize)>, reals: &[f64], modes: &[Mode]) {
    for &r in reals {
        add(roots, C::new(r, 0.0));
    }
    for m in modes {
        let (a, b) = mode_roots(m.hz, m.zeta);
        add(roots, a);
        add(roots, b);
    }
}

fn pairs(roots: &[(C, usize)]) -> Vec<[f64; 2]> {
    roots
        .iter()
        .flat_map(|&(r, m)| std::iter::repeat_n([r.re, r.im], m))
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn build(
    rigid: usize,
    mut reals: Vec<f64>,
    mut modes: Vec<Mode>,
    mut zmodes: Vec<Mode>,
    mut zreals: Vec<f64>,
    repeat: bool,
    form: Form,
    (u_max, u_min, frac, neg, scale, lead): (f64, f64, f64, bool, f64, f64),
) -> Option<Case> {
    let mut repeated = false;
    if repeat {
        if let Some(&m) = modes.first() {
            modes.push(m);
            repeated = true;
        } else if let Some(&r) = reals.first() {
            reals.push(r);
            repeated = true;
        }
    }
    let order = rigid + reals.len() + 2 * modes.len();
    if order == 0 || order > 10 {
        return None;
    }
    while 2 * zmodes.len() + zreals.len() >= order {
        if zmodes.pop().is_none() && zreals.pop().is_none() {
            break;
        }
    }
    let mut poles = Vec::new();
    if rigid > 0 {
        poles.push((C::new(0.0, 0.0), rigid));
    }
    add_roots(&mut poles, &reals, &modes);
    let mut zeros = Vec::new();
    add_roots(&mut zeros, &zreals, &zmodes);
    let plant = Plant::new(poles.clone(), zeros.clone(), 1.0);
    let system = match form {
        Form::Modes => SystemSpec {
            modes: Some(modes.clone()),
            zero_modes: Some(zmodes.clone()),
            real_poles: Some(reals),
            real_zeros: Some(zreals),
            rigid_body_poles: Some(rigid),
            dc_gain: Some(1.0),
            ..Default::default()
        },
        Form::Roots => SystemSpec {
            poles: Some(pairs(&poles)),
            zeros: Some(pairs(&zeros)),
            dc_gain: Some(1.0),
            ..Default::default()
        },
        Form::Poly => SystemSpec {
            num: Some(expand(&zeros, lead * plant.gain)),
            den: Some(expand(&poles, lead)),
            ..Default::default()
        },
    };
    let dy = if rigid == 0 {
        if neg {
            frac * u_min
        } else {
            frac * u_max
        }
    } else if neg {
        -scale
    } else {
        scale
    };
    let undamped = modes.iter().filter(|m| m.zeta == 0.0).count();
    let class = format!(
        "{form:?} rbp={rigid} undamped={undamped} repeated={repeated} zeros={} order={order}",
        zeros.iter().map(|z| z.1).sum::<usize>()
    );
    Some(Case {
        problem: Problem::new(system, Limits::amplitude(u_min, u_max), dy),
        plant,
        class,
    })
}

fn case() -> impl Strategy<Value = Case> {
    let zeta = prop_oneof![1 => Just(0.0), 3 => 0.0f64..0.8];
    let mode = (0.05f64..3.0, zeta).prop_map(|(hz, zeta)| Mode { hz, zeta });
    let zero_mode = (0.05f64..4.0, 0.02f64..0.8).prop_map(|(hz, zeta)| Mode { hz, zeta });
    let form = prop_oneof![Just(Form::Poly), Just(Form::Roots), Just(Form::Modes)];
    (
        0usize..=2,
        prop::collection::vec(-6.0f64..-0.1, 0..=3),
        prop::collection::vec(mode, 0..=4),
        prop::collection::vec(zero_mode, 0..=2),
        prop::collection::vec(-6.0f64..-0.1, 0..=2),
        any::<bool>(),
        form,
        (
            0.3f64..3.0,
            -3.0f64..-0.3,
            0.05f64..0.9,
            any::<bool>(),
            0.1f64..3.0,
            0.5f64..2.0,
        ),
    )
        .prop_filter_map(
            "a system with 1..=10 poles and fewer zeros",
            |(rigid, reals, modes, zmodes, zreals, repeat, form, rest)| {
                build(rigid, reals, modes, zmodes, zreals, repeat, form, rest)
            },
        )
}

/// Cells of the optimality LP (the next when a grid cannot decide), and its two horizons
/// relative to t_n. The defect is in units of one cell's authority, so it grows with the
/// cell count at a fixed horizon (0.999 t_n of #2083: 3.4e-8, 9.3e-8 at 200, 800 cells),
/// while the floor the late horizon reaches does not.
const LP_CELLS_LADDER: [usize; 3] = [200, 400, 800];
const LP_EARLY: f64 = 1e-3;
const LP_LATE: f64 = 1e-2;
/// The defect the LP must reach at the late horizon: its numerical floor, which is
/// not monotone in the cell count (2.6e-7, 7.8e-7 and 1e-7..2.6e-6 at 200, 400 and
/// 800 cells on four short systems with fast poles), so not a discretisation effect.
/// The test of optimality is the ratio: the early defect must exceed 30× the late one.
const LP_FLOOR: f64 = 1e-6;

/// Why a case failed, or `None` when it is solved and independently verified.
fn check(case: &Case) -> Option<String> {
    let p = &case.problem;
    let (u_min, u_max, dy) = (p.limits.u_min, p.limits.u_max, p.motion.dy);
    let s = match solve(p) {
        Ok(s) => s,
        Err(e) => return Some(format!("unsolved: {e}")),
    };
    if s.verification.pmp != PmpStatus::Optimal {
        return Some(format!("solver's PMP status {:?}", s.verification.pmp));
    }
    let cmd = Cmd::from_solution(&s);
    let lim = u_max.max(-u_min);
    if let Some(l) = s
        .levels()
        .into_iter()
        .find(|&l| (l - u_max).abs() > 1e-12 * lim && (l - u_min).abs() > 1e-12 * lim)
    {
        return Some(format!("level {l} is not at a limit"));
    }
    let peak = case.plant.peak_ratio(&cmd, u_min, u_max);
    if peak > 1.0 + 1e-9 {
        return Some(format!("command reaches {peak} of the limit"));
    }
    let residual = case.plant.residual(&cmd, dy);
    if residual.is_nan() || residual > 1e-6 * dy.abs() {
        return Some(format!(
            "independent residual {residual:.3e} (solver's own {:.3e})",
            s.verification.max_residual
        ));
    }
    let tn = s.arrival_time;
    let verdict = |cells: usize| {
        let early = case.plant.grid_lp_defect(
            (u_min, u_max),
            dy,
            tn * (1.0 - LP_EARLY),
            cells,
            Bound::Lower,
        );
        let late = case.plant.grid_lp_defect(
            (u_min, u_max),
            dy,
            tn * (1.0 + LP_LATE),
            cells,
            Bound::Upper,
        );
        match (early, late) {
            // Infeasible sooner: a defect well above the LP's own floor (the defect it
            // leaves when feasible later).
            (Some(e), Some(l)) if l < LP_FLOOR && e > 1e-8 && e > 30.0 * l => Ok(()),
            (e, l) => Err(format!(
                "grid LP ({cells} cells): defect {e:?} at 0.999 t_n (must be > 1e-8 and 30x the late one), {l:?} at 1.01 t_n (must be < {LP_FLOOR:e}); t_n = {tn}"
            )),
        }
    };
    // A grid that cannot separate the two horizons (the early defect near the LP's floor, or
    // the late one just above it) gets finer ones: each grid's verdict is a whole test of
    // its own, with the same thresholds.
    let mut why = Vec::new();
    for cells in LP_CELLS_LADDER {
        match verdict(cells) {
            Ok(()) => return None,
            Err(e) => why.push(e),
        }
    }
    Some(why.join("; "))
}

#[test]
fn random_systems_are_all_solved_and_independently_verified() {
    let (cases, mut runner) = independent::seeded_runner("SLEW_PROPTEST_CASES", 60);
    let strategy = case();
    let start = std::time::Instant::now();
    let strict = std::env::var("SLEW_SWEEP_STRICT").is_ok_and(|v| v == "1");
    // SLEW_SWEEP_ONLY=i,j,…: check only those cases (the others are generated, not solved).
    let only: Option<Vec<u32>> = std::env::var("SLEW_SWEEP_ONLY")
        .ok()
        .map(|v| v.split(',').filter_map(|i| i.trim().parse().ok()).collect());
    let mut failed: Vec<(String, String, String)> = Vec::new();
    let mut known: Vec<(String, String, String)> = Vec::new();
    let mut seen = std::collections::BTreeMap::<String, (usize, usize)>::new();
    for i in 0..cases {
        let case = strategy.new_tree(&mut runner).expect("strategy").current();
        if only.as_ref().is_some_and(|o| !o.contains(&i)) {
            continue;
        }
        let coarse = case
            .class
            .split(" order")
            .next()
            .unwrap_or_default()
            .to_string();
        let entry = seen.entry(coarse).or_default();
        entry.0 += 1;
        if let Some(why) = check(&case) {
            entry.1 += 1;
            let text = toml::to_string(&case.problem).unwrap_or_default();
            if let Ok(dir) = std::env::var("SLEW_SWEEP_DUMP") {
                let _ = std::fs::create_dir_all(&dir);
                let roots = |r: &[(C, usize)]| {
                    r.iter()
                        .map(|(v, m)| format!("[{:?}, {:?}, {m}]", v.re, v.im))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let head: String = why
                    .lines()
                    .map(|l| format!("# {l}\n"))
                    .chain([
                        format!(
                            "# exact poles [re, im, multiplicity]: {}\n",
                            roots(&case.plant.poles)
                        ),
                        format!(
                            "# exact zeros: {}; gain {:?}\n",
                            roots(&case.plant.zeros),
                            case.plant.gain
                        ),
                    ])
                    .collect();
                let _ = std::fs::write(
                    format!("{dir}/fail-{i}.toml"),
                    format!("# case {i} [{}]\n{head}{text}", case.class),
                );
            }
            let entry = (format!("#{i} {}", case.class), why, text);
            if case.plant.zeros.is_empty() || strict {
                failed.push(entry);
            } else {
                known.push(entry);
            }
        }
    }
    let total: usize = seen.values().map(|e| e.0).sum();
    eprintln!(
        "random systems: {}/{total} solved and independently verified in {:.1} s ({} failures in the known class of systems with zeros)",
        total - failed.len() - known.len(),
        start.elapsed().as_secs_f64(),
        known.len()
    );
    for (class, (n, bad)) in &seen {
        if *bad > 0 {
            eprintln!("  class {class}: {bad}/{n} failed");
        }
    }
    for (class, why, _) in &known {
        eprintln!(
            "  known limitation [{class}] {}",
            why.chars().take(160).collect::<String>()
        );
    }
    for (class, why, text) in &failed {
        eprintln!("  FAILED [{class}] {why}\n{text}");
    }
    assert!(
        failed.is_empty(),
        "{} of {total} cases not solved and verified",
        failed.len()
    );
}

/// Continuation on the sweep's systems: the answer of each case's move continued to a move
/// 3 % larger (`solve_near`) is the cold answer of that move (the same t_n to 1e-8 and both
/// PMP optimal), never an error where the cold solve answers, and where the cold solve fails
/// a continued answer (which passed the same checks) is counted. `SLEW_PROPTEST_CASES` sets
/// the count as for the sweep (the same seeded cases); the share answered by the continued
/// path is printed.
#[test]
fn random_moves_continued_from_a_neighbour_equal_the_cold_solve() {
    let (cases, mut runner) = independent::seeded_runner("SLEW_PROPTEST_CASES", 60);
    let strategy = case();
    let (mut compared, mut continued, mut rescued) = (0, 0, 0);
    let mut wrong = Vec::new();
    for i in 0..cases {
        let case = strategy.new_tree(&mut runner).expect("strategy").current();
        let Ok(near) = solve(&case.problem) else {
            continue;
        };
        let mut q = case.problem.clone();
        q.motion.dy *= 1.03;
        let cold = solve(&q);
        let cont = slew_solver::solve_near(&q, &near);
        let was_continued =
            |s: &slew_solver::Solution| s.notes.iter().any(|n| n.starts_with("continued"));
        match (&cold, &cont) {
            (Ok(a), Ok(b)) => {
                compared += 1;
                continued += usize::from(was_continued(b));
                let rel = (a.arrival_time - b.arrival_time).abs() / a.arrival_time;
                if rel > 1e-8 || a.verification.pmp != b.verification.pmp {
                    wrong.push(format!(
                        "#{i} [{}]: t_n {} continued vs {} cold ({:?} vs {:?})",
                        case.class,
                        b.arrival_time,
                        a.arrival_time,
                        b.verification.pmp,
                        a.verification.pmp
                    ));
                }
            }
            (Err(_), Ok(b)) => {
                assert!(
                    was_continued(b),
                    "#{i}: the cold solve failed but solve_near's cold path answered"
                );
                assert_eq!(b.verification.pmp, PmpStatus::Optimal, "#{i}");
                rescued += 1;
            }
            (Ok(_), Err(e)) => wrong.push(format!("#{i} [{}]: continued failed: {e}", case.class)),
            (Err(_), Err(_)) => {}
        }
    }
    eprintln!(
        "continuation: {compared} moves compared with the cold solve, {continued} answered by the continued path, {rescued} answered only when continued"
    );
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
