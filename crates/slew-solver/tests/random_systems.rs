//! Property sweep over random stable systems (issue: up to 10 poles: real,
//! complex, repeated, rigid-body; random moves and limits).
//!
//! Every command returned must pass the independent simulation check (residual
//! below 1e-6 of |dy|) and stay inside the limits, and every poles-only command
//! must be PMP-optimal. Failing to solve is allowed (the caller sees an error)
//! but counted: the success rate is printed and must stay above 95 %.

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestRng, TestRunner};
use slew_model::{Mode, SystemSpec};
use slew_solver::{solve, Limits, Move, PmpStatus, Problem};

#[derive(Debug, Clone)]
struct Case {
    problem: Problem,
    has_zeros: bool,
}

fn case() -> impl Strategy<Value = Case> {
    let mode = (0.05f64..3.0, 0.0f64..0.8).prop_map(|(hz, zeta)| Mode { hz, zeta });
    let zero_mode = (0.05f64..4.0, 0.02f64..0.8).prop_map(|(hz, zeta)| Mode { hz, zeta });
    (
        0usize..=2,
        prop::collection::vec(-6.0f64..-0.1, 0..=3),
        prop::collection::vec(mode, 0..=4),
        prop::collection::vec(zero_mode, 0..=2),
        prop::collection::vec(-6.0f64..-0.1, 0..=2),
        any::<bool>(),
        (
            0.3f64..3.0,
            -3.0f64..-0.3,
            0.05f64..0.9,
            any::<bool>(),
            0.1f64..3.0,
        ),
    )
        .prop_filter_map(
            "a system with 1..=10 poles and fewer zeros",
            |(
                rigid,
                mut reals,
                mut modes,
                zmodes,
                zreals,
                repeat,
                (u_max, u_min, frac, neg, scale),
            )| {
                if repeat {
                    // A repeated root: a double real pole or a double mode.
                    if let Some(&m) = modes.first() {
                        modes.push(m);
                    } else if let Some(&r) = reals.first() {
                        reals.push(r);
                    }
                }
                let poles = rigid + reals.len() + 2 * modes.len();
                if poles == 0 || poles > 10 {
                    return None;
                }
                let mut zmodes = zmodes;
                let mut zreals = zreals;
                while 2 * zmodes.len() + zreals.len() >= poles {
                    if zmodes.pop().is_none() && zreals.pop().is_none() {
                        break;
                    }
                }
                let has_zeros = !zmodes.is_empty() || !zreals.is_empty();
                let system = SystemSpec {
                    modes: Some(modes),
                    zero_modes: Some(zmodes),
                    real_poles: Some(reals),
                    real_zeros: Some(zreals),
                    rigid_body_poles: Some(rigid),
                    dc_gain: Some(1.0),
                    ..Default::default()
                };
                // Without rigid-body poles the move must keep dy/G(0) inside the limits.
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
                Some(Case {
                    problem: Problem {
                        system,
                        limits: Limits { u_min, u_max },
                        motion: Move { dy },
                        design: Default::default(),
                    },
                    has_zeros,
                })
            },
        )
}

#[test]
fn random_stable_systems_get_verified_commands() {
    let cases = std::env::var("SLEW_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(120u32);
    let mut runner = TestRunner::new_with_rng(
        Config {
            cases,
            ..Config::default()
        },
        TestRng::deterministic_rng(proptest::test_runner::RngAlgorithm::ChaCha),
    );
    let strategy = case();
    let (mut solved, mut failed, mut total) = (0usize, Vec::new(), 0usize);
    for _ in 0..cases {
        let case = strategy.new_tree(&mut runner).expect("strategy").current();
        total += 1;
        let p = &case.problem;
        match solve(p) {
            Ok(s) => {
                let dy = p.motion.dy.abs();
                assert!(
                    s.verification.max_residual <= 1e-6 * dy,
                    "residual {:.3e} for {:?}\n{:?}",
                    s.verification.max_residual,
                    p,
                    s
                );
                let lim = p.limits.u_max.max(-p.limits.u_min);
                assert!(
                    s.verification.peak_command <= lim * (1.0 + 1e-9),
                    "peak {} beyond limits for {:?}",
                    s.verification.peak_command,
                    p
                );
                let levels = s.levels();
                assert!(
                    levels
                        .iter()
                        .all(|&l| (l - p.limits.u_max).abs() < 1e-12 * lim
                            || (l - p.limits.u_min).abs() < 1e-12 * lim),
                    "not bang-bang: {levels:?}"
                );
                if !case.has_zeros {
                    assert_eq!(s.verification.pmp, PmpStatus::Optimal, "{p:?}");
                }
                solved += 1;
            }
            Err(e) => {
                let text = toml::to_string(p).unwrap_or_default();
                if let Ok(dir) = std::env::var("SLEW_SWEEP_DUMP") {
                    let _ = std::fs::create_dir_all(&dir);
                    let _ = std::fs::write(format!("{dir}/fail-{total}.toml"), &text);
                }
                failed.push(format!("{e}\n{text}"));
            }
        }
    }
    let rate = solved as f64 / total as f64;
    eprintln!(
        "random systems: {solved}/{total} solved and verified ({:.1} %)",
        100.0 * rate
    );
    for f in &failed {
        eprintln!("  unsolved: {f}");
    }
    assert!(
        rate >= 0.95,
        "success rate {:.1} % below 95 %",
        100.0 * rate
    );
}
