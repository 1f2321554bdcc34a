//! What the bus nodes take from peers, a user or a file, fuzzed: never a panic, always a
//! typed error (or a value the node can use).
//!
//! - every subscribed message and the service request/response decoded by RustDDS's own CDR
//!   adapter (the decoder on the wire) from arbitrary bytes and mutated valid encodings;
//! - a `Solution` from a peer checked into a command ([`command::from_msg`]), then given its
//!   length as a playback job ([`Job::new`], with the Play's arbitrary `hold_s`) and sampled:
//!   every setpoint of an accepted command is finite;
//! - the service's [`solve::solve_text`] on arbitrary text and methods, and on mutated problem
//!   files (those are solved: fewer cases);
//! - live-shaping targets from peers ([`targets_from_peers`]): what the shaping node takes
//!   gives finite setpoints through every shaper family;
//! - [`BusConfig::from_toml_str`] on mutated scenario files; what loads gives loop settings and
//!   a truth model without a panic.
//!
//! Inputs (`SLEW_FUZZ_CASES`, default 2000, sets `N`): [`wire_decoding`] N per message type
//! and byte order (7 types × 2 = 28 000 by default) plus N mutated encodings per type;
//! [`solutions_from_peers`] N; [`solve_text_on_arbitrary_text`] N; [`solve_text_on_mutated_problems`]
//! N / 20 (each may solve); [`targets_from_peers`] N sequences of up to 39 targets;
//! [`mutated_scenario_configs`] N.
//!
//! (The Play's own handling, `make_job` in `playback::run`, is a closure of the node; its parts
//! are tested here: the command and `Job::new` with any `hold_s`.)

use std::path::Path;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;
use rustdds::no_key::DeserializerAdapter;
use rustdds::{CDRDeserializerAdapter, RepresentationIdentifier};
use slew_bus::command;
use slew_bus::config::BusConfig;
use slew_bus::dds::{SolveRequest, SolveResponse};
use slew_bus::playback::{Job, LoopSettings};
use slew_bus::solve;
use slew_fuzz::{cases, delete_line, replace_number, runner};
use slew_msgs::*;
use slew_solver::SolveError;

fn config_text(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../config")
            .join(name),
    )
    .unwrap()
}

// ---------------------------------------------------------------- the wire

fn decode_any<T>(bytes: &[u8], le: bool) -> Result<(), TestCaseError>
where
    T: serde::de::DeserializeOwned + serde::Serialize + 'static,
{
    let rep = if le {
        RepresentationIdentifier::CDR_LE
    } else {
        RepresentationIdentifier::CDR_BE
    };
    if let Ok(m) = CDRDeserializerAdapter::<T>::from_bytes(bytes, rep) {
        // a decoded message can be sent on (and recorded)
        prop_assert!(cdr::encode(&m).is_ok());
    }
    Ok(())
}

fn wire<T>(valid: T)
where
    T: serde::de::DeserializeOwned + serde::Serialize + 'static,
{
    let s = (prop::collection::vec(any::<u8>(), 0..256), any::<bool>());
    runner(cases())
        .run(&s, |(b, le)| decode_any::<T>(&b, le))
        .unwrap();
    // valid little-endian body (no encapsulation header: RustDDS reads that), mutated
    let body = cdr::encode(&valid).unwrap()[4..].to_vec();
    let s = (
        prop::collection::vec((any::<Index>(), any::<u8>()), 0..6),
        any::<Index>(),
        prop::collection::vec(any::<u8>(), 0..8),
    );
    runner(cases())
        .run(&s, |(sets, cut, tail)| {
            let mut b = body.clone();
            for (i, v) in sets {
                if !b.is_empty() {
                    let i = i.index(b.len());
                    b[i] = v;
                }
            }
            b.truncate(cut.index(b.len() + 1));
            b.extend_from_slice(&tail);
            decode_any::<T>(&b, true)
        })
        .unwrap();
}

fn a_solution() -> Solution {
    Solution {
        command_id: "id-1".into(),
        method: "time-optimal".into(),
        switch_times: vec![0.0, 0.1, 0.2],
        amplitudes: vec![1.0, -2.0, 1.0],
        tail_zeros_re: vec![-1.0],
        tail_zeros_im: vec![2.0],
        tail_coefficients_re: vec![0.1],
        tail_coefficients_im: vec![0.0],
        tail_powers: vec![0],
        notes: vec!["n".into()],
        ..Default::default()
    }
}

#[test]
fn wire_decoding() {
    wire(Play {
        command_id: "c".into(),
        problem_toml: "[system]\n".into(),
        hold_s: 0.5,
        ..Default::default()
    });
    wire(a_solution());
    wire(Float64MultiArray {
        data: vec![0.5, 0.0],
        ..Default::default()
    });
    wire(JointState {
        name: vec!["elevation".into(), "azimuth".into()],
        position: vec![0.1, 0.2],
        velocity: vec![0.0, 0.0],
        ..Default::default()
    });
    wire(PlaybackStatus {
        command_id: "c".into(),
        message: "m".into(),
        ..Default::default()
    });
    wire(SolveRequest(SolveCommandRequest {
        problem_toml: config_text("mace_4mode.toml"),
        method: "zvd".into(),
    }));
    wire(SolveResponse(SolveCommandResponse::from_solution(
        &a_solution(),
    )));
}

// ---------------------------------------------------------------- commands from peers

/// Floats as a peer may send them: edge values often, any bit pattern sometimes.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -2.0f64..2.0,
        2 => prop::sample::select(vec![
            0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, f64::MAX, f64::MIN, f64::NAN,
            f64::INFINITY, f64::NEG_INFINITY, 3600.0, 3600.0001, 1e-12, 2e-12,
        ]),
        1 => any::<f64>(),
    ]
}

fn floats(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(float(), n)
}

/// A Solution with consistent lengths most of the time, sorted times half of the time.
fn solution() -> impl Strategy<Value = Solution> {
    (1usize..6, 0usize..3, any::<bool>(), any::<u8>()).prop_flat_map(|(n, m, sort, skew)| {
        let odd = |k: usize| if skew % 7 == 0 { k + 1 } else { k };
        (
            floats(n),
            floats(odd(n)),
            (floats(m), floats(m), floats(m), floats(odd(m))),
            prop::collection::vec(prop_oneof![0u32..4, Just(16), Just(17), any::<u32>()], m),
        )
            .prop_map(move |(mut t, a, (zr, zi, cr, ci), p)| {
                if sort {
                    t.sort_by(f64::total_cmp);
                    if let Some(t0) = t.first_mut() {
                        *t0 = 0.0;
                    }
                }
                Solution {
                    switch_times: t,
                    amplitudes: a,
                    tail_zeros_re: zr.iter().map(|z| -z.abs()).collect(),
                    tail_zeros_im: zi,
                    tail_coefficients_re: cr,
                    tail_coefficients_im: ci,
                    tail_powers: p,
                    ..Default::default()
                }
            })
    })
}

/// Targets from peers (live shaping): what [`shape::check_target`] takes, through the shapers
/// of every kind `[shape]` accepts (UM shapers have negative impulses), stays finite.
#[test]
fn targets_from_peers() {
    use slew_bus::shape::{check_target, FilterBank};
    use slew_shaping::{DelayMode, Mode, ShaperKind};
    let mode = Mode::new(1.55, 0.04);
    let shapers = [
        ShaperKind::Zvd,
        ShaperKind::UmZvd,
        ShaperKind::Ei { vtol: 0.05 },
    ]
    .map(|k| Some(k.design(mode).unwrap()));
    runner(cases())
        .run(
            &prop::collection::vec((0usize..5).prop_flat_map(floats), 1..40),
            |targets| {
                let mut bank =
                    FilterBank::new(&shapers, 0.002, DelayMode::Interpolated, &[0.0; 3]).unwrap();
                let mut out = [0.0; 3];
                for t in &targets {
                    match check_target(t, 3) {
                        None => {
                            prop_assert!(t.iter().all(|x| x.is_finite()));
                            for _ in 0..200 {
                                bank.push(t, &mut out);
                                prop_assert!(out.iter().all(|y| y.is_finite()), "{t:?} -> {out:?}");
                            }
                        }
                        Some(why) => prop_assert!(!why.is_empty()),
                    }
                }
                Ok(())
            },
        )
        .unwrap();
}

fn settings() -> LoopSettings {
    let cfg = BusConfig::from_toml_str(&config_text("mace.toml")).unwrap();
    LoopSettings::from_config(&cfg).unwrap()
}

#[test]
fn solutions_from_peers() {
    let s = settings();
    runner(cases())
        .run(&(solution(), float()), |(sol, hold_s)| {
            let c = match command::from_msg(&sol) {
                Ok(c) => c,
                Err(e) => {
                    prop_assert!(!e.to_string().is_empty());
                    return Ok(());
                }
            };
            // the hold as the node passes it (`make_job` in `playback::run`)
            let hold_s = if hold_s > 0.0 && hold_s.is_finite() {
                hold_s.min(3600.0)
            } else {
                0.2
            };
            let job = Job::new("id".into(), c.clone(), None, hold_s, &s);
            let n = job.n_ticks();
            prop_assert!(n >= 1);
            for k in [0, 1, n / 2, n - 1, n] {
                let v = c.setpoint(k, s.dt, s.sampling);
                prop_assert!(v.is_finite(), "setpoint {} of tick {} of {:?}", v, k, sol);
            }
            Ok(())
        })
        .unwrap();
}

// ---------------------------------------------------------------- the service

/// The `error_kind`s of the service besides the solver's own ([`SolveError::KINDS`]).
const SERVICE_KINDS: [&str; 14] = [
    "too_large",
    "unplayable",
    "sync",
    "bad_method",
    "step",
    "shaping",
    "bad_kind",
    "not_applicable",
    "io",
    "verification",
    "plot",
    "bad_range",
    "internal",
    "busy",
];

fn solved_or_refused(text: &str, method: &str) -> Result<(), TestCaseError> {
    match solve::solve_text(text, method, "fuzz") {
        Ok(sol) => {
            prop_assert_eq!(sol.command_id.as_str(), "fuzz");
            // what the service answers, the playback can check
            let _ = command::from_msg(&sol);
        }
        Err(e) => {
            prop_assert!(
                SolveError::KINDS.contains(&e.kind()) || SERVICE_KINDS.contains(&e.kind()),
                "kind {:?}: {}",
                e.kind(),
                e
            );
            prop_assert!(!e.to_string().is_empty());
        }
    }
    Ok(())
}

fn method() -> impl Strategy<Value = String> {
    prop_oneof![
        Just(String::new()),
        Just("time-optimal".to_string()),
        Just("zvd".to_string()),
        Just("step".to_string()),
        "(ei|tail|sampled|smooth|robust|zv|zvd|zvdd):[-0-9.enaif]{0,8}",
        "\\PC{0,16}",
    ]
}

#[test]
fn solve_text_on_arbitrary_text() {
    let text = prop_oneof![
        "\\PC{0,200}",
        prop::collection::vec("[a-z_\\[\\]=. 0-9{},-]{0,30}", 0..10).prop_map(|l| l.join("\n")),
    ];
    runner(cases())
        .run(&(text, method()), |(t, m)| solved_or_refused(&t, &m))
        .unwrap();
    // too large
    let big = "#".repeat(solve::MAX_PROBLEM_BYTES + 1);
    assert_eq!(
        solve::solve_text(&big, "", "x").unwrap_err().kind(),
        "too_large"
    );
}

/// `t` with its `which`-th number replaced by an edge value, or its `line`-th line dropped.
fn mutate(t: &str, which: Index, value: Index, drop_line: Option<Index>) -> String {
    match drop_line {
        Some(l) => delete_line(t, l),
        None => replace_number(t, which, value),
    }
}

fn mutation() -> impl Strategy<Value = (Index, Index, Option<Index>)> {
    (
        any::<Index>(),
        any::<Index>(),
        prop::option::weighted(0.15, any::<Index>()),
    )
}

#[test]
fn solve_text_on_mutated_problems() {
    let files: Vec<String> = [
        "ex4_1_rigid_body.toml",
        "ex4_2_real_pole.toml",
        "ex4_3_complex_poles.toml",
        "ex4_4_zero_two_rigid.toml",
        "mace_3mode.toml",
        "spring_mass.toml",
        "spring_mass_tail6.toml",
    ]
    .iter()
    .map(|f| config_text(f))
    .collect();
    let s = (any::<Index>(), mutation(), method());
    runner(cases() / 20)
        .run(&s, |(f, (w, v, d), m)| {
            let t = mutate(&files[f.index(files.len())], w, v, d);
            solved_or_refused(&t, &m)
        })
        .unwrap();
}

// ---------------------------------------------------------------- the scenario file

#[test]
fn mutated_scenario_configs() {
    let files = [config_text("mace.toml"), config_text("mace-perturbed.toml")];
    let s = (any::<Index>(), prop::collection::vec(mutation(), 1..=2));
    runner(cases())
        .run(&s, |(f, ms)| {
            let mut t = files[f.index(files.len())].clone();
            for (w, v, d) in ms {
                t = mutate(&t, w, v, d);
            }
            match BusConfig::from_toml_str(&t) {
                Err(e) => prop_assert!(!e.to_string().is_empty()),
                Ok(cfg) => {
                    let s = LoopSettings::from_config(&cfg);
                    if let Ok(s) = s {
                        let r = cfg.playback.rate_hz;
                        prop_assert!(s.dt.is_finite() && s.dt > 0.0, "dt {} of rate {}", s.dt, r);
                    }
                    let _ = cfg.plant.truth_model();
                    for cmd in &cfg.demo.commands {
                        let _ = cfg.problem_toml(cmd);
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}

// ---------------------------------------------------------------- seconds that become Durations

/// Every time the bus makes a `Duration` of is refused, named, when it is NaN, negative or
/// huge: the configuration's at load with its key, the flags when parsed, a peer's with a
/// reason.
#[test]
fn seconds_are_checked_before_they_become_durations() {
    let base = config_text("mace.toml");
    for (line, key) in [
        ("wait_subscribers_s = 10.0", "playback.wait_subscribers_s"),
        ("settle_s = 1.5", "demo.settle_s"),
        ("rate_hz = 500.0", "playback.rate_hz"),
    ] {
        for v in ["nan", "-nan", "-1.0", "inf", "1e300", "5e-324"] {
            if key == "playback.wait_subscribers_s" && v == "5e-324" {
                continue; // a (very short) wait
            }
            let (k, value) = line.split_once(" = ").unwrap();
            assert!(base.contains(line));
            let t = base.replacen(line, &format!("{k} = {v}"), 1);
            let e = BusConfig::from_toml_str(&t).unwrap_err();
            assert_eq!(e.key(), Some(key), "{k} = {v} (was {value}): {e}");
        }
    }
    // the flags
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(subcommand)]
        cmd: slew_bus::cli::BusCommand,
    }
    for args in [
        &["serve", "--duration", "nan"][..],
        &["play", "--duration=-1"],
        &["plant", "--duration", "1e300"],
        &["record", "--duration", "inf"],
        &["bench-bus", "--duration", "nan"],
        &["bench-bus", "--duration=-5"],
        &["bench-bus", "--duration", "7200"],
    ] {
        let e = Cli::try_parse_from(std::iter::once("slew").chain(args.iter().copied()))
            .err()
            .unwrap_or_else(|| panic!("{args:?} accepted"));
        assert!(e.to_string().contains("--duration"), "{args:?}: {e}");
    }
    assert!(Cli::try_parse_from(["slew", "serve", "--duration", "2.5"]).is_ok());
    // replay onto the bus: --wait
    let cfg = BusConfig::from_toml_str(&base).unwrap();
    let pacing = slew_recording::pacing::Pacing {
        rate: 1.0,
        start_s: 0.0,
        looping: false,
        passes: None,
    };
    let rec = slew_recording::read::Recording::default();
    for w in [f64::NAN, -1.0, f64::INFINITY, 1e300] {
        let r = slew_bus::republish::Republish {
            wait_s: w,
            ..slew_bus::republish::Republish::new(&pacing)
        };
        let e = slew_bus::republish::republish(&rec, &cfg, &r).unwrap_err();
        assert!(e.to_string().contains("--wait"), "{w}: {e}");
    }
    // and --qos-depth
    for d in [0, 100_001, usize::MAX] {
        let r = slew_bus::republish::Republish {
            qos_depth: Some(d),
            ..slew_bus::republish::Republish::new(&pacing)
        };
        let e = slew_bus::republish::republish(&rec, &cfg, &r).unwrap_err();
        assert!(e.to_string().contains("--qos-depth"), "{d}: {e}");
        assert!(e.to_string().contains("from 1 to 100000"), "{d}: {e}");
    }
    // a peer's arrival time (the demo waits for the command this long)
    for v in [f64::NAN, -0.5, 1e300, f64::INFINITY] {
        let e = slew_bus::seconds::duration("the response's arrival_time", v, 3600.0).unwrap_err();
        assert!(e.to_string().contains("arrival_time"), "{e}");
    }
}
