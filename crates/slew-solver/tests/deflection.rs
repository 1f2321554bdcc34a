//! Deflection limits (issue 13): the time-optimal command that keeps internal outputs
//! y_j = G_j(s) u within ±max_j at all times.
//!
//! Every answer is checked by code that shares nothing with the solver's path
//! (tests/independent: residues on the exact roots the test wrote down): the plant's output
//! at rest after t_n, every level inside the amplitude limits, each output sampled densely
//! (1/400 of its fastest period, so the samples can only under-estimate the true peak) within
//! its bound and within 1e-6 of the peak slew reports at its true extremum; against the grid
//! LP reference (`limited::grid_optimum`, its command admissible at its true extrema), which
//! slew must not lose to and which must approach slew as the grid is refined; and for
//! monotonicity (a looser bound never gives a slower command).

mod independent;

use independent::{roots_spec, Cmd, Plant};
use num_complex::Complex64 as C;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use slew_model::SystemSpec;
use slew_solver::limited::grid_optimum;
use slew_solver::{solve, Deflection, Limits, PmpStatus, Problem, Solution, SolveError};

fn mode(hz: f64, zeta: f64) -> C {
    let w = 2.0 * std::f64::consts::PI * hz;
    C::new(-zeta * w, w * (1.0f64 - zeta * zeta).sqrt())
}

fn pair(p: C) -> Vec<(C, usize)> {
    if p.im == 0.0 {
        vec![(p, 1)]
    } else {
        vec![(p, 1), (p.conj(), 1)]
    }
}

/// The output of `out` under a pulse train at time t: Σ_{t_j <= t} a_j S(t − t_j), S the step
/// response by residues.
fn output_at(out: &Plant, cmd: &Cmd, t: f64) -> f64 {
    let step = out.inverse(C::new(0.0, 0.0), 1);
    cmd.switch_times
        .iter()
        .zip(&cmd.amplitudes)
        .filter(|(&tj, _)| tj <= t)
        .map(|(&tj, &a)| (step.eval(t - tj) * a).re)
        .sum()
}

/// The largest |y| over [0, t_n + window]: sampled at 1/400 of the output's fastest period (at
/// least 4000 samples), at every switch time and at 7 more points inside every segment (so that
/// y is smooth between neighbouring samples, a kink's peak is a sample, and a command of many
/// short cells is resolved), the 32 highest local maxima of the samples refined by
/// golden-section search on |y| between their neighbours (a command that rides a bound has
/// many nearly equal peaks; no derivative, no root finding: nothing of the solver's extremum
/// search).
fn sampled_peak(out: &Plant, cmd: &Cmd, window: f64) -> f64 {
    let fast = out.poles.iter().map(|(p, _)| p.norm()).fold(1e-3, f64::max);
    let end = cmd.t_n() + window;
    let dt = (2.0 * std::f64::consts::PI / fast / 400.0).min(end / 4000.0);
    let steps = ((end / dt).ceil() as usize).min(400_000);
    let y = |t: f64| output_at(out, cmd, t).abs();
    let inside = cmd
        .switch_times
        .windows(2)
        .flat_map(|w| (1..8).map(move |k| w[0] + (w[1] - w[0]) * k as f64 / 8.0));
    let mut ts: Vec<f64> = (0..=steps)
        .map(|i| end * i as f64 / steps as f64)
        .chain(cmd.switch_times.iter().copied())
        .chain(inside)
        .collect();
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    let ys: Vec<f64> = ts.iter().map(|&t| y(t)).collect();
    let last = ts.len() - 1;
    let mut peaks: Vec<usize> = (0..=last)
        .filter(|&i| (i == 0 || ys[i] >= ys[i - 1]) && (i == last || ys[i] >= ys[i + 1]))
        .collect();
    peaks.sort_by(|&i, &j| ys[j].total_cmp(&ys[i]));
    let g = (5.0f64.sqrt() - 1.0) / 2.0;
    let refine = |i: usize| {
        let (mut a, mut b) = (ts[i.saturating_sub(1)], ts[(i + 1).min(last)]);
        for _ in 0..100 {
            let (c, d) = (b - g * (b - a), a + g * (b - a));
            if y(c) >= y(d) {
                b = d;
            } else {
                a = c;
            }
        }
        ys[i].max(y(0.5 * (a + b)))
    };
    peaks.into_iter().take(32).map(refine).fold(0.0, f64::max)
}

/// The independent checks of one answer; the reason when one fails.
fn verify(problem: &Problem, plant: &Plant, outputs: &[Plant], s: &Solution) -> Result<(), String> {
    let (u_min, u_max, dy) = (
        problem.limits.u_min,
        problem.limits.u_max,
        problem.motion.dy,
    );
    let span = u_max - u_min;
    if let Some(l) = s
        .levels()
        .into_iter()
        .find(|&l| l > u_max + 1e-12 * span || l < u_min - 1e-12 * span)
    {
        return Err(format!("level {l} outside the limits"));
    }
    let cmd = Cmd::from_solution(s);
    let residual = plant.residual(&cmd, dy);
    if residual.is_nan() || residual > 1e-6 * dy.abs() {
        return Err(format!("independent residual {residual:.3e}"));
    }
    for (j, (out, d)) in outputs.iter().zip(&problem.limits.deflection).enumerate() {
        let window = out
            .poles
            .iter()
            .filter(|(p, _)| p.re < 0.0)
            .map(|(p, _)| 10.0 / -p.re)
            .fold(1.0, f64::max)
            .min(60.0);
        let sampled = sampled_peak(out, &cmd, window);
        if sampled > d.max * (1.0 + 1e-7) {
            return Err(format!(
                "output {j} sampled at {sampled}, past its bound {}",
                d.max
            ));
        }
        let reported = s.deflection[j].value.abs();
        if (reported - sampled).abs() > 1e-9 * d.max {
            return Err(format!(
                "output {j}: reported peak {reported} against {sampled} sampled"
            ));
        }
    }
    Ok(())
}

/// Thesis 4.1's rigid body 1/s² with a velocity limit |∫u| <= v (the output 1/s): accelerate
/// at u_max until v, coast (a boundary arc: u ≡ 0 holds the velocity), brake at u_min; the
/// trapezoid, t_n = dy/v + v/(2 u_max) + v/(2|u_min|), for dy > those two ramps' distance.
#[test]
fn a_velocity_limited_rigid_body_gives_the_trapezoid() {
    for (u_min, u_max, v, dy) in [(-1.0, 1.0, 1.0, 4.0), (-0.5, 2.0, 0.8, -3.0)] {
        let rigid = vec![(C::new(0.0, 0.0), 2)];
        let problem = Problem::new(
            roots_spec(&rigid, 1.0),
            Limits {
                deflection: vec![Deflection {
                    system: roots_spec(&[(C::new(0.0, 0.0), 1)], 1.0),
                    max: v,
                }],
                ..Limits::amplitude(u_min, u_max)
            },
            dy,
        );
        let s = solve(&problem).unwrap();
        let (first, last) = if dy > 0.0 {
            (u_max, -u_min)
        } else {
            (-u_min, u_max)
        };
        let t_n = dy.abs() / v + v / (2.0 * first) + v / (2.0 * last);
        assert!(
            (s.arrival_time - t_n).abs() < 1e-9,
            "{} against {t_n}",
            s.arrival_time
        );
        let expect = [0.0, v / first, t_n - v / last, t_n];
        assert_eq!(s.switch_times.len(), 4, "{:?}", s.switch_times);
        for (a, b) in s.switch_times.iter().zip(expect) {
            assert!(
                (a - b).abs() < 1e-9,
                "{:?} against {expect:?}",
                s.switch_times
            );
        }
        assert_eq!(s.verification.pmp, PmpStatus::NotApplicable);
        let outputs = [Plant::new(vec![(C::new(0.0, 0.0), 1)], Vec::new(), 1.0)];
        verify(&problem, &Plant::new(rigid, Vec::new(), 1.0), &outputs, &s).unwrap();
    }
}

/// The MACE gimbal of `config/mace_3mode_deflection.toml`: the 1.55 Hz mode's deflection
/// bounded below the peak the time-optimal command gives it.
fn mace() -> (Problem, Plant, Vec<Plant>) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace_3mode_deflection.toml"
    ))
    .unwrap();
    let problem = Problem::from_toml_str(&text).unwrap();
    let mut poles = Vec::new();
    for (hz, zeta) in [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46)] {
        poles.extend(pair(mode(hz, zeta)));
    }
    let m1 = pair(mode(1.55, 0.04));
    (
        problem,
        Plant::new(poles, Vec::new(), 1.0),
        vec![Plant::new(m1, Vec::new(), 1.0)],
    )
}

#[test]
fn the_mace_deflection_limit_is_met_and_no_grid_command_is_faster() {
    let (problem, plant, outputs) = mace();
    let s = solve(&problem).unwrap();
    verify(&problem, &plant, &outputs, &s).unwrap();
    let mut free = problem.clone();
    free.limits.deflection.clear();
    let free = solve(&free).unwrap();
    assert!(s.arrival_time > free.arrival_time, "the bound binds");
    // the grid reference: never faster, and closer as it is refined
    let mut gaps = Vec::new();
    for cells in [64, 128, 256, 512] {
        let g = grid_optimum(&problem, cells).unwrap();
        let gap = g.horizon - s.arrival_time;
        assert!(
            gap >= -1e-6 * s.arrival_time,
            "{cells} cells: {} < {}",
            g.horizon,
            s.arrival_time
        );
        gaps.push(gap);
    }
    eprintln!(
        "MACE deflection: slew {:.9} s ({} switches, {} us); grid − slew at 64/128/256/512 cells: {:?} s",
        s.arrival_time,
        s.switch_times.len(),
        s.solve_time_us.round(),
        gaps
    );
    assert!(gaps.windows(2).all(|w| w[1] <= w[0] + 1e-9), "{gaps:?}");
    assert!(gaps[3] < 0.25 * gaps[0], "{gaps:?}");
}

#[test]
fn a_bound_the_time_optimal_command_keeps_is_not_binding() {
    let (mut problem, plant, outputs) = mace();
    problem.limits.deflection[0].max = 5.0;
    let s = solve(&problem).unwrap();
    assert_eq!(s.verification.pmp, PmpStatus::Optimal);
    assert!(
        s.notes.iter().any(|n| n.contains("not reached")),
        "{:?}",
        s.notes
    );
    verify(&problem, &plant, &outputs, &s).unwrap();
}

/// A change to a problem.
type Edit = Box<dyn Fn(&mut Problem)>;

/// Random case #116 of the sweep: a first-order pole and two modes, the 2.5 rad/s mode's
/// coordinate bounded. The exact refinement refuses it (the grid reading finds 6 segments for 7
/// conditions): a typed error by default; with `design.accept_not_optimal` the 512-cell grid
/// command, which the independent checks find rest to rest and inside the bound, arriving no
/// sooner than the command without the limit. (Should the refinement learn to solve this case,
/// the first assertion fails and another refused case must take its place.)
#[test]
fn a_refused_case_gets_an_admissible_grid_command_on_request() {
    let p1 = C::new(-0.6415008419019892, 2.4192746679883106);
    let p2 = C::new(-1.3267549776944865, 8.516991954058946);
    let mut poles = vec![(C::new(-3.9880578807056306, 0.0), 1)];
    poles.extend(pair(p1));
    poles.extend(pair(p2));
    let (gain, max) = (1.4977915354249025, 0.4528061376956253);
    let problem = Problem::new(
        roots_spec(&poles, 1.0),
        Limits {
            deflection: vec![Deflection {
                system: roots_spec(&pair(p1), gain),
                max,
            }],
            ..Limits::amplitude(-1.6730424292081338, 0.598706305978944)
        },
        0.2864241840802633,
    );
    let refused = solve(&problem).expect_err("the exact refinement refuses this case");
    assert!(matches!(refused, SolveError::NoSolution(_)), "{refused}");
    let mut accept = problem.clone();
    accept.design.accept_not_optimal = true;
    let s = solve(&accept).expect("an admissible grid command");
    assert_eq!(s.verification.pmp, PmpStatus::NotApplicable);
    let plant = Plant::new(poles.clone(), Vec::new(), 1.0);
    let output = Plant::new(pair(p1), Vec::new(), gain);
    verify(&accept, &plant, &[output], &s).unwrap();
    let mut free = problem.clone();
    free.limits.deflection.clear();
    let free = solve(&free).unwrap();
    assert!(s.arrival_time > free.arrival_time);
    let note = s.notes.last().unwrap();
    assert!(
        note.contains("not proven optimal") && note.contains(&format!("{:.6} s", s.arrival_time)),
        "{note}"
    );
}

#[test]
fn bad_deflection_limits_are_named_errors() {
    let (problem, _, _) = mace();
    let cases: [(&str, Edit); 6] = [
        (
            "max must be a finite bound > 0",
            Box::new(|p: &mut Problem| p.limits.deflection[0].max = -1.0),
        ),
        (
            "limits.deflection[0].system",
            Box::new(|p: &mut Problem| p.limits.deflection[0].system.dc_gain = Some(0.0)),
        ),
        (
            "together with limits.rate",
            Box::new(|p: &mut Problem| p.limits.rate = Some(10.0)),
        ),
        (
            "does not decay",
            Box::new(|p: &mut Problem| {
                p.limits.deflection[0].system = roots_spec(&[(C::new(0.0, 0.0), 1)], 1.0)
            }),
        ),
        (
            "the move leaves this output at 1.000000",
            Box::new(|p: &mut Problem| p.limits.deflection[0].max = 0.9),
        ),
        (
            "strictly proper",
            Box::new(|p: &mut Problem| {
                p.limits.deflection[0].system = SystemSpec {
                    poles: Some(vec![[-1.0, 0.0]]),
                    zeros: Some(vec![[-2.0, 0.0]]),
                    dc_gain: Some(1.0),
                    ..Default::default()
                }
            }),
        ),
    ];
    for (want, edit) in cases {
        let mut p = problem.clone();
        edit(&mut p);
        let e = solve(&p).unwrap_err().to_string();
        assert!(e.contains(want), "{want:?} not in {e}");
    }
}

/// A drawn case: rigid-body poles, real poles, modes (Hz, ζ), (u_max, u_min, move size,
/// negative), (output kind, output gain, bound fraction).
type Raw = (
    usize,
    Vec<f64>,
    Vec<(f64, f64)>,
    (f64, f64, f64, bool),
    (usize, f64, f64),
);

#[derive(Debug, Clone)]
struct Case {
    problem: Problem,
    plant: Plant,
    outputs: Vec<Plant>,
}

/// A random plant (0-2 rigid-body poles, 0-1 real poles, 1-2 modes, asymmetric limits, either
/// sign) with one deflection output: one of its modes' modal coordinate ω²/(s² + 2ζωs + ω²)
/// (gain g), its velocity 1/s (rigid bodies), or a first-order lag of its own; the bound a
/// fraction of the way from where the move leaves the output to the peak the time-optimal
/// command gives it.
fn case() -> impl Strategy<Value = Raw> {
    (
        0usize..=2,
        prop::collection::vec(-5.0f64..-0.3, 0..=1),
        prop::collection::vec((0.2f64..2.0, 0.0f64..0.4), 1..=2),
        (0.5f64..2.0, -2.0f64..-0.5, 0.2f64..2.0, any::<bool>()),
        (0usize..3, 0.5f64..2.0, 0.3f64..0.9),
    )
}

fn build(
    (rigid, reals, modes, (u_max, u_min, size, neg), (which, gain, frac)): Raw,
) -> Option<Case> {
    let mut poles: Vec<(C, usize)> = Vec::new();
    if rigid > 0 {
        poles.push((C::new(0.0, 0.0), rigid));
    }
    for &r in &reals {
        poles.push((C::new(r, 0.0), 1));
    }
    for &(hz, zeta) in &modes {
        poles.extend(pair(mode(hz, zeta)));
    }
    let dy = independent::drawn_move(rigid, size, neg, (u_min, u_max));
    let out_poles = match which {
        0 => pair(mode(modes[0].0, modes[0].1)),
        1 if rigid > 0 => vec![(C::new(0.0, 0.0), 1)],
        _ => vec![(C::new(-1.0 - 3.0 * frac, 0.0), 1)],
    };
    let plant = Plant::new(poles.clone(), Vec::new(), 1.0);
    let output = Plant::new(out_poles.clone(), Vec::new(), gain);
    let mut problem = Problem::new(roots_spec(&poles, 1.0), Limits::amplitude(u_min, u_max), dy);
    let free = solve(&problem).ok()?;
    let free_peak = sampled_peak(&output, &Cmd::from_solution(&free), 20.0);
    // where the move leaves the output: dy·g when it has as many rigid-body poles as the plant
    let out_rigid = out_poles.iter().filter(|(p, _)| p.norm() == 0.0).count();
    let settled = if out_rigid == rigid {
        (gain * dy).abs()
    } else {
        0.0
    };
    if free_peak <= settled * 1.02 {
        return None;
    }
    problem.limits.deflection = vec![Deflection {
        system: roots_spec(&out_poles, gain),
        max: settled + frac * (free_peak - settled),
    }];
    Some(Case {
        problem,
        plant,
        outputs: vec![output],
    })
}

/// Seeded random cases (`SLEW_DEFLECTION_CASES`, default 40): every case solved and verified,
/// or refused by the exact solve (counted and printed), when the admissible grid command that
/// `design.accept_not_optimal` gives instead must pass the same checks; a wrong answer fails.
#[test]
fn random_deflection_limited_commands_are_verified() {
    let (cases, mut runner) = independent::seeded_runner("SLEW_DEFLECTION_CASES", 40);
    let strategy = case();
    let start = std::time::Instant::now();
    let (mut done, mut wrong, mut unsolved) = (0, Vec::new(), Vec::new());
    let mut fallbacks = 0;
    while done < cases {
        let raw = strategy.new_tree(&mut runner).expect("strategy").current();
        let Some(c) = build(raw) else { continue };
        done += 1;
        let text = toml::to_string(&c.problem).unwrap_or_default();
        // Solved with design.accept_not_optimal: the exact answer, or where the exact solve
        // refuses the case (a typed error without the flag, as the refused-case test above
        // shows) the admissible grid command, which must pass the same independent checks.
        let mut accept = c.problem.clone();
        accept.design.accept_not_optimal = true;
        let s = match solve(&accept) {
            Ok(s) => s,
            Err(e) => {
                unsolved.push(format!("#{done}: no command at all: {e}\n{text}"));
                continue;
            }
        };
        if let Err(why) = verify(&c.problem, &c.plant, &c.outputs, &s) {
            wrong.push(format!("#{done}: {why}\n{text}"));
            continue;
        }
        if let Some(note) = s
            .notes
            .iter()
            .find(|n| n.starts_with("design.accept_not_optimal:"))
        {
            if s.verification.pmp == PmpStatus::NotApplicable {
                fallbacks += 1;
                unsolved.push(format!("#{done}: {note}\n{text}"));
            } else {
                wrong.push(format!(
                    "#{done}: a grid command claims {:?}",
                    s.verification.pmp
                ));
            }
            continue;
        }
        let g = match grid_optimum(&c.problem, 128) {
            Ok(g) => g,
            Err(e) => {
                wrong.push(format!("#{done}: grid reference: {e}\n{text}"));
                continue;
            }
        };
        if s.arrival_time > g.horizon * (1.0 + 1e-6) {
            wrong.push(format!(
                "#{done}: arrival {} after the grid's {}\n{text}",
                s.arrival_time, g.horizon
            ));
            continue;
        }
        let mut looser = c.problem.clone();
        looser.limits.deflection[0].max *= 1.2;
        match solve(&looser) {
            Ok(l) if l.arrival_time <= s.arrival_time * (1.0 + 1e-9) => {}
            Ok(l) => wrong.push(format!(
                "#{done}: a looser bound is slower: {} > {}\n{text}",
                l.arrival_time, s.arrival_time
            )),
            Err(e) => unsolved.push(format!("#{done}: loosened: {e}\n{text}")),
        }
    }
    eprintln!("deflection: {fallbacks} refused cases got an admissible grid command with design.accept_not_optimal, verified");
    independent::report_sweep("deflection", cases, start, &wrong, &unsolved);
}
