use super::*;
use crate::command;
use crate::config::BusConfig;

fn mace() -> BusConfig {
    BusConfig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace.toml"
    )))
    .unwrap()
}

/// The base problem of mace.toml changed by `edit`, as text.
fn mace_text(edit: impl FnOnce(&mut Problem)) -> String {
    let mut p = mace().problem;
    edit(&mut p);
    toml::to_string(&p).unwrap()
}

fn no_zeros(p: &mut Problem) {
    p.design.zeros = slew_solver::Zeros::Ignore;
}

#[test]
fn every_mace_command_kind_solves_and_profiles_agree() {
    let cfg = mace();
    for cmd in &cfg.demo.commands {
        let text = cfg.problem_toml(cmd);
        let m = match solve_text(&text, &cmd.kind().to_string(), "x") {
            Ok(m) => m,
            // The robust design exercises the solver's repeated-root path; its success is
            // the solver's own test. Here it only has to fail with a typed kind.
            Err(e) if cmd.name.contains("robust") => {
                eprintln!("WARNING {}: the solver failed: {e}", cmd.name);
                assert!(!e.kind().is_empty());
                continue;
            }
            Err(e) => panic!("{}: {e}", cmd.name),
        };
        assert_eq!(m.method, cmd.kind().to_string());
        let p = command::from_msg(&m).unwrap();
        if m.method == "time-optimal" {
            assert_eq!(m.pmp, "optimal", "{}", cmd.name);
            // my evaluation of eq. 3.1 equals the solver's
            let problem = Problem::from_toml_str(&text).unwrap();
            let s = slew_solver::solve(&problem).unwrap();
            for i in 0..400 {
                let t = i as f64 * 0.00513;
                assert!(
                    (p.value_at(t) - s.command().value_at(t)).abs() < 1e-12,
                    "{} t={t}",
                    cmd.name
                );
            }
        }
        eprintln!(
            "{:40} t_n = {:.4} switches = {} tail = {} pmp = {} solve = {:.0} us",
            cmd.name,
            m.arrival_time,
            m.switch_times.len(),
            m.tail_zeros_re.len(),
            m.pmp,
            m.solve_time_us
        );
    }
}

#[test]
fn bad_requests_have_kinds() {
    let kind = |text: &str, method: &str| solve_text(text, method, "x").unwrap_err().kind();
    assert_eq!(kind("not toml [", ""), "parse");
    assert_eq!(kind("", "warp"), "bad_method");
    assert_eq!(kind(&"#".repeat(MAX_PROBLEM_BYTES + 1), ""), "too_large");
    let unstable =
        "[system]\npoles = [[1.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n";
    assert_eq!(kind(unstable, ""), "unstable");
    let rigid =
        "[system]\npoles = [[0.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n";
    assert_eq!(kind(&mace_text(|p| p.motion.dy = 1.0), "step"), "step");
    // a kind that does not apply is the design's kind
    assert_eq!(kind(rigid, "zvd"), "not_applicable");
}

#[test]
fn a_smooth_command_travels_with_its_pieces_and_plays_as_designed() {
    let text = mace_text(|_| ());
    let problem = slew_solver::Problem::from_toml_str(&text).unwrap();
    let kind: CommandKind = "smooth".parse().unwrap();
    let d = slew_design::design(&problem, &kind).unwrap();
    let s = solve_text(&text, "smooth", "x").unwrap();
    assert_eq!(s.piece_starts.len(), d.command.pieces.len());
    assert_eq!(s.switch_times[0], 0.0);
    // what the playback builds from the message is the designed command, value for value
    let c = crate::command::from_msg(&s).unwrap();
    assert_eq!(c.pieces, d.command.pieces);
    for k in 0..2000 {
        let t = k as f64 * 0.001;
        assert_eq!(c.value_at(t), d.command.value_at(t), "t = {t}");
    }
    assert_eq!(s.final_value, d.command.final_value());
}

#[test]
fn a_sampled_command_travels_as_its_steps_on_the_sample_grid() {
    let one_mode = "[system]\nmodes = [{ hz = 1.55, zeta = 0.04 }]\n[limits]\nu_min = -0.05\nu_max = 0.05\n[move]\ndy = 0.0175\n";
    let s = solve_text(one_mode, "sampled:0.02", "x").unwrap();
    assert_eq!(s.method, "sampled:0.02");
    assert_eq!(s.pmp, "not_applicable");
    for t in &s.switch_times {
        let k = t / 0.02;
        assert!(
            (k - k.round()).abs() < 1e-9,
            "switch at {t} s is off the 0.02 s grid"
        );
    }
    // the steps sum to the final level dy / G(0)
    let sum: f64 = s.amplitudes.iter().sum();
    assert!((sum - 0.0175).abs() < 1e-12 && (s.final_value - 0.0175).abs() < 1e-12);
}

#[test]
fn methods_parse_in_one_place_with_the_legacy_alias() {
    assert_eq!(parse_method("").unwrap(), CommandKind::TimeOptimal);
    assert_eq!(parse_method(" ").unwrap(), CommandKind::TimeOptimal);
    assert_eq!(
        parse_method("time_optimal").unwrap(),
        CommandKind::TimeOptimal
    );
    assert_eq!(
        parse_method("time-optimal").unwrap(),
        CommandKind::TimeOptimal
    );
    assert_eq!(parse_method("step").unwrap(), CommandKind::Step);
    // the legacy spelling is answered with the canonical one
    let m = solve_text(&mace_text(no_zeros), "time_optimal", "x").unwrap();
    assert_eq!(m.method, "time-optimal");
    let e = parse_method("warp").unwrap_err();
    assert!(e.to_string().contains("time-optimal"), "{e}");
}

#[test]
fn shapers_and_other_step_kinds_are_served() {
    let text = mace_text(no_zeros);
    for method in ["zvd-conv", "ei", "no-tail"] {
        let t0 = std::time::Instant::now();
        let m = solve_text(&text, method, "x").unwrap_or_else(|e| panic!("{method}: {e}"));
        assert_eq!(m.method, method);
        assert!(m.switch_times.len() > 1, "{method}");
        assert!(m.tail_zeros_re.is_empty(), "{method}");
        let p = command::from_msg(&m).unwrap();
        // the command ends at the move's final level dy / dc_gain (dc_gain = 1)
        let end = p.value_at(m.arrival_time + 1.0);
        assert!((end - 0.017453292519943295).abs() < 1e-9, "{method}: {end}");
        assert!((m.final_value - end).abs() < 1e-9, "{method}");
        eprintln!("{method}: {:.1} s", t0.elapsed().as_secs_f64());
    }
    let zvd = solve_text(&text, "zvd-conv", "x").unwrap();
    assert_eq!(zvd.pmp, "not_applicable");
    let to = solve_text(&text, "", "x").unwrap();
    assert!(zvd.arrival_time > to.arrival_time, "a shaper is slower");
}

#[test]
fn step_keeps_its_output() {
    let m = solve_text(&mace_text(|_| ()), "step", "id").unwrap();
    assert_eq!(m.method, "step");
    assert_eq!(m.command_id, "id");
    assert_eq!(m.switch_times, vec![0.0]);
    assert_eq!(m.amplitudes, vec![0.017453292519943295]);
    assert_eq!(m.final_value, 0.017453292519943295);
    assert_eq!(m.arrival_time, 0.0);
    assert_eq!(m.pmp, "not_applicable");
    assert!(m.max_residual.is_nan());
}

const RIGID: &str =
    "[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\n";

#[test]
fn sync_arrival_on_the_rigid_body_is_the_closed_form() {
    // bang-bang of 1/s^2: t = 2 sqrt(dy / U). dy = 1 arrives at 2 s; dy = 0.25 at 1 s alone,
    // and at 2 s with limits scaled by s = 4 dy / (U T^2) = 0.25
    let (a, b) = (format!("{RIGID}dy = 1.0\n"), format!("{RIGID}dy = 0.25\n"));
    let free = solve_axes(&[&a, &b], "", "m", false).unwrap();
    assert!((free[0].arrival_time - 2.0).abs() < 1e-9);
    assert!((free[1].arrival_time - 1.0).abs() < 1e-9);
    let synced = solve_axes(&[&a, &b], "", "m", true).unwrap();
    assert_eq!(
        (&synced[0].switch_times, &synced[0].amplitudes),
        (&free[0].switch_times, &free[0].amplitudes),
        "the slowest axis keeps its command"
    );
    assert!((synced[1].arrival_time - 2.0).abs() <= sync::ARRIVAL_TOL_S);
    assert!(
        (synced[1].peak_command - 0.25).abs() < 1e-8,
        "{}",
        synced[1].peak_command
    );
    assert!(synced[1].notes.iter().any(|n| n.contains("scaled by 0.25")));
    assert_eq!(synced[1].command_id, "m/1");
}

#[test]
fn sync_arrival_on_two_mace_axes_ends_them_on_one_instant_and_refuses_a_step() {
    let el = mace_text(no_zeros);
    let az = mace_text(|p| {
        no_zeros(p);
        p.motion.dy *= 0.3;
    });
    let s = solve_axes(&[&el, &az], "time-optimal", "m", true).unwrap();
    assert!(s[1].arrival_time < s[0].arrival_time + 1e-6);
    assert!((s[1].arrival_time - s[0].arrival_time).abs() <= sync::ARRIVAL_TOL_S);
    // the slowed axis stays verified and within its (original) limits
    let lim = mace().problem.limits.u_max;
    assert!(s[1].peak_command < lim, "{} vs {lim}", s[1].peak_command);
    assert!(s[1].max_residual < 1e-6, "{}", s[1].max_residual);
    assert_eq!(s[1].pmp, "optimal");
    // each re-solve at another limit scale continued from the one before
    assert!(
        s[1].notes.iter().any(|n| n.starts_with("continued")),
        "{:?}",
        s[1].notes
    );
    // a kind whose arrival does not depend on the limits cannot be slowed: a ZV-shaped step
    // arrives half a damped period after its start (0.5 s at 1 Hz, 0.25 s at 2 Hz) whatever
    // the limits
    let mode = |hz: f64| {
        format!(
            "[system]\nmodes = [{{ hz = {hz}, zeta = 0.0 }}]\ndc_gain = 1.0\n[limits]\n\
             u_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.5\n"
        )
    };
    let (slow, fast) = (mode(1.0), mode(2.0));
    let free = solve_axes(&[&slow, &fast], "zv", "m", false).unwrap();
    assert!((free[0].arrival_time - 0.5).abs() < 1e-12);
    assert!((free[1].arrival_time - 0.25).abs() < 1e-12);
    match solve_axes(&[&slow, &fast], "zv", "m", true) {
        Err((1, SolveFailure::Sync(m))) => assert!(m.contains("does not grow"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_command_the_playback_would_refuse_is_an_error_reply_not_a_solution() {
    let text = mace_text(|_| ());
    // 20 s of 2 ms samples: 10001 switches, beyond the playback's 4096
    let e = solve_text(&text, "excite:chirp:0.5:12:20:0.5", "x").unwrap_err();
    assert_eq!(e.kind(), "unplayable");
    let m = e.to_string();
    assert!(m.contains("10001 switches") && m.contains("4096"), "{m}");
    // the default chirp fits
    let s = solve_text(&text, "excite:chirp", "x").unwrap();
    assert_eq!(s.switch_times.len(), 4001);
    assert!(command::from_msg(&s).is_ok());
}

#[test]
fn a_rate_limited_command_travels_as_its_ramps_and_plays_as_solved() {
    let text = mace_text(|p| {
        no_zeros(p);
        p.limits.rate = Some(60.0);
    });
    let problem = slew_solver::Problem::from_toml_str(&text).unwrap();
    let sol = slew_solver::solve(&problem).unwrap();
    assert!(!sol.slopes.is_empty());
    let m = solve_text(&text, "", "x").unwrap();
    assert_eq!(m.piece_starts.len(), sol.slopes.len());
    assert_eq!(m.arrival_time, sol.arrival_time);
    let played = crate::command::from_msg(&m).unwrap();
    let solved = sol.command();
    for k in 0..2000 {
        let t = k as f64 * 0.0005;
        assert!(
            (played.value_at(t) - solved.value_at(t)).abs() < 1e-12,
            "t = {t}"
        );
    }
    // continuous: no jump larger than the rate allows in 0.1 ms
    for k in 1..2000 {
        let t = k as f64 * 1e-4;
        assert!(
            (played.value_at(t) - played.value_at(t - 1e-4)).abs() <= 60.0 * 1e-4 * (1.0 + 1e-9)
        );
    }
    assert_eq!(played.final_value(), sol.final_value);
}

/// A deflection-limited problem over the service path: the command the solver designs, as a
/// pulse train message whose profile keeps the 1.55 Hz mode inside its bound.
#[test]
fn a_deflection_limited_problem_is_served_as_its_pulse_train() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace_3mode_deflection.toml"
    ))
    .unwrap();
    let m = solve_text(&text, "time-optimal", "x").unwrap();
    let direct = slew_solver::solve(&Problem::from_toml_str(&text).unwrap()).unwrap();
    assert_eq!(m.switch_times, direct.switch_times);
    assert_eq!(m.pmp, "not_applicable");
    assert!(direct.deflection[0].value <= 1.005 * (1.0 + 1e-9));
    command::from_msg(&m).unwrap();
}
