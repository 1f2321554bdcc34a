use std::net::IpAddr;

use super::*;
use slew_design::CommandKind;

const MIN: &str = r#"
[joints]
names = ["a", "b"]
driven = "b"
[plant.truth]
modes = [{ hz = 1.0, zeta = 0.1 }, { hz = 2.0, zeta = 0.2 }]
[design.system]
poles = [[-1.0, 0.0]]
[design.limits]
u_min = -1.0
u_max = 1.0
[design.move]
dy = 0.5
[[demo.commands]]
name = "first"
[[demo.commands]]
name = "second"
method = "step"
"#;

/// `MIN` with `from` replaced by `to` (which must occur).
fn edit(from: &str, to: &str) -> String {
    assert!(MIN.contains(from), "{from}");
    MIN.replacen(from, to, 1)
}

/// The key a bad configuration is refused at, and the error's text.
fn refused(text: &str) -> (String, String) {
    match BusConfig::from_toml_str(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => (e.key().unwrap_or("").to_string(), e.to_string()),
    }
}

#[test]
fn minimal_config_gets_defaults() {
    let c = BusConfig::from_toml_str(MIN).unwrap();
    assert_eq!(c.joints.driven_index().unwrap(), 1);
    assert_eq!(c.dds.interfaces, vec![IpAddr::from([127, 0, 0, 1])]);
    assert_eq!(c.qos.solutions.durability, Durability::TransientLocal);
    assert_eq!(c.playback.rate_hz, 500.0);
    assert_eq!(c.plant.clock, PlantClock::Setpoints);
    assert_eq!(c.playback.idle, IdleMode::Stream);
    assert_eq!(c.playback.wait_subscribers, 0);
    assert_eq!(c.demo.commands[0].kind(), CommandKind::TimeOptimal);
    assert_eq!(c.demo.commands[1].kind(), CommandKind::Step);
}

#[test]
fn clock_and_idle_modes() {
    let s = edit("[plant.truth]", "[plant]\nclock = \"own\"\n[plant.truth]")
        + "[playback]\nidle = \"silent\"\nwait_subscribers = 2\n";
    let c = BusConfig::from_toml_str(&s).unwrap();
    assert_eq!(c.plant.clock, PlantClock::Own);
    assert_eq!(c.playback.idle, IdleMode::Silent);
    assert_eq!(c.playback.wait_subscribers, 2);
    // a misspelt mode names the key and the accepted ones
    let (key, msg) = refused(&edit(
        "[plant.truth]",
        "[plant]\nclock = \"wall\"\n[plant.truth]",
    ));
    assert_eq!(key, "plant.clock");
    assert!(msg.contains("setpoints") && msg.contains("own"), "{msg}");
}

/// A misspelt key in every table is refused at that key, naming the accepted ones.
#[test]
fn a_misspelt_key_in_any_table_is_named() {
    let cases = [
        (format!("{MIN}[dds]\ndomian_id = 1\n"), "dds.domian_id", "domain_id"),
        (format!("{MIN}[topics]\ncomands = \"/x\"\n"), "topics.comands", "commands"),
        (
            format!("{MIN}[qos.status]\nreliability = \"reliable\"\ndurability = \"volatile\"\ndepth = 4\ndept = 4\n"),
            "qos.status.dept",
            "depth",
        ),
        (format!("{MIN}[qos.stat]\n"), "qos.stat", "status"),
        (edit("driven = \"b\"", "driven = \"b\"\ninital = 0.0"), "joints.inital", "initial"),
        (format!("{MIN}[serve]\nkep = 3\n"), "serve.kep", "keep"),
        (format!("{MIN}[playback]\nrate = 3\n"), "playback.rate", "rate_hz"),
        (edit("[plant.truth]", "[plant]\nrate = 3\n[plant.truth]"), "plant.rate", "rate_hz"),
        (
            edit("{ hz = 2.0, zeta = 0.2 }", "{ hz = 2.0, zetta = 0.2 }"),
            "plant.truth.modes[1].zetta",
            "zeta",
        ),
        (edit("modes = [", "mode = ["), "plant.truth.mode", "modes"),
        (format!("{MIN}[recorder]\nzstd = 3\n"), "recorder.zstd", "zstd_level"),
        (edit("poles = [[-1.0", "pols = [[-1.0"), "design.system.pols", "poles"),
        (edit("u_min = -1.0", "umin = -1.0"), "design.limits.umin", "u_min"),
        (edit("dy = 0.5", "dy = 0.5\ndx = 1.0"), "design.move.dx", "dy"),
        (format!("{MIN}[design.design]\nzero = \"ignore\"\n"), "design.design.zero", "zeros"),
        (format!("{MIN}[demo]\nsettle = 2.0\n"), "demo.settle", "settle_s"),
        (edit("name = \"second\"", "nam = \"second\""), "demo.commands[1].nam", "name"),
        (
            edit("name = \"first\"", "name = \"first\"\ndesign = { zeross = \"ignore\" }"),
            "demo.commands[0].design.zeross",
            "zeros",
        ),
        (format!("{MIN}[extra]\n"), "extra", "joints"),
    ];
    for (text, key, accepted) in cases {
        let (k, msg) = refused(&text);
        assert_eq!(k, key, "{msg}");
        assert!(
            msg.contains("unknown field") && msg.contains(accepted),
            "{msg}"
        );
        assert!(msg.contains("(line "), "{msg}");
    }
}

/// A wrong value in every table is refused at its key, saying what is accepted.
#[test]
fn a_wrong_value_in_any_table_is_named() {
    let cases = [
        (format!("{MIN}[dds]\ndomain_id = 300\n"), "dds.domain_id"),
        (format!("{MIN}[dds]\ninterfaces = []\n"), "dds.interfaces"),
        (format!("{MIN}[dds]\ninterfaces = [\"localhost\"]\n"), "dds.interfaces[0]"),
        (format!("{MIN}[dds]\nservice_mapping = \"basic\"\n"), "dds.service_mapping"),
        (
            format!("{MIN}[dds.security]\nenclave = \"/nonexistent/enclave\"\n"),
            "dds.security.enclave",
        ),
        (format!("{MIN}[topics]\nplay = \"/slew//play\"\n"), "topics.play"),
        (format!("{MIN}[topics]\nstatus = \"/slew/play\"\n"), "topics.status"),
        (
            format!("{MIN}[qos.status]\nreliability = \"reliable\"\ndurability = \"volatile\"\ndepth = 0\n"),
            "qos.status.depth",
        ),
        (
            format!("{MIN}[qos.play]\nreliability = \"best_effort\"\ndurability = \"volatile\"\ndepth = 4\nwhen_full = \"wait_100ms\"\n"),
            "qos.play.when_full",
        ),
        (edit("driven = \"b\"", "driven = \"c\""), "joints.driven"),
        (edit("[\"a\", \"b\"]", "[\"b\", \"b\"]"), "joints.names[1]"),
        (format!("{MIN}[serve]\nkeep = 0\n"), "serve.keep"),
        (format!("{MIN}[serve]\nworkers = 65\n"), "serve.workers"),
        (format!("{MIN}[serve]\nqueue_depth = 0\n"), "serve.queue_depth"),
        (format!("{MIN}[serve]\nbudget_s = 0.0\n"), "serve.budget_s"),
        (format!("{MIN}[serve]\nbudget_s = nan\n"), "serve.budget_s"),
        (format!("{MIN}[serve]\nmax_abandoned = 100\n"), "serve.max_abandoned"),
        (format!("{MIN}[serve]\ncache = 5000\n"), "serve.cache"),
        (format!("{MIN}[serve]\nworker_nice = 20\n"), "serve.worker_nice"),
        (format!("{MIN}[serve]\nworkers = -1\n"), "serve.workers"),
        (format!("{MIN}[playback]\nrate_hz = 0.0\n"), "playback.rate_hz"),
        (format!("{MIN}[playback]\nrate_hz = \"fast\"\n"), "playback.rate_hz"),
        (format!("{MIN}[playback]\nstatus_every_ticks = 0\n"), "playback.status_every_ticks"),
        (format!("{MIN}[playback]\nwait_subscribers_s = -1.0\n"), "playback.wait_subscribers_s"),
        (format!("{MIN}[playback]\nsched_fifo_priority = 120\n"), "playback.sched_fifo_priority"),
        (edit("[plant.truth]", "[plant]\nnoise_std = -1.0\n[plant.truth]"), "plant.noise_std"),
        (
            edit("[plant.truth]", "[plant]\nhold_timeout_periods = 0.5\n[plant.truth]"),
            "plant.hold_timeout_periods",
        ),
        (edit("zeta = 0.2", "zeta = -0.2"), "plant.truth.modes[1].zeta"),
        (edit("hz = 1.0", "hz = 0.0"), "plant.truth.modes[0].hz"),
        (edit("modes = [", "poles = [[-1.0, 0.0]]\nmodes = ["), "plant.truth"),
        (edit("{ hz = 2.0, zeta = 0.2 }", "{ zeta = 0.2 }"), "plant.truth.modes[1]"),
        (format!("{MIN}[recorder]\nzstd_level = 30\n"), "recorder.zstd_level"),
        (format!("{MIN}[shape]\nshapers = {{ c = \"zvd\" }}\n"), "shape.shapers.c"),
        (format!("{MIN}[shape]\nshapers = {{ a = \"warp\" }}\n"), "shape.shapers.a"),
        (format!("{MIN}[shape]\nshapers = {{ a = \"time-optimal\" }}\n"), "shape.shapers.a"),
        // the design model (one real pole) has no flexible mode to shape for
        (format!("{MIN}[shape]\nshapers = {{ a = \"zvd\" }}\n"), "shape.shapers.a"),
        (format!("{MIN}[shape]\nrate_hz = 0.0\n"), "shape.rate_hz"),
        (format!("{MIN}[shape]\ndelay = \"cubic\"\n"), "shape.delay"),
        (format!("{MIN}[shape]\nsched_fifo_priority = 100\n"), "shape.sched_fifo_priority"),
        (edit("poles = [[-1.0, 0.0]]", "poles = [[-1.0, 2.0]]"), "design.system"),
        (edit("u_min = -1.0", "u_min = 1.0"), "design.limits.u_min"),
        (edit("dy = 0.5", "dy = 0.0"), "design.move.dy"),
        (
            format!("{MIN}[design.design]\nrobust = [{{ pole = [-1.0, 0.0], extra = 0 }}]\n"),
            "design.design",
        ),
        (format!("{MIN}[demo]\nsettle_s = 0.5\n"), "demo.settle_s"),
        (edit("name = \"second\"", "name = \"first\""), "demo.commands[1].name"),
        (edit("method = \"step\"", "method = \"warp\""), "demo.commands[1].method"),
        (
            edit("name = \"first\"", "name = \"first\"\ndesign = { sample_period = -1.0 }"),
            "demo.commands[0].design",
        ),
    ];
    for (text, key) in cases {
        let (k, msg) = refused(&text);
        assert_eq!(k, key, "{msg}");
        assert!(msg.contains(&format!("<text>: {key}")), "{msg}");
    }
    // range errors say what is accepted
    let (_, msg) = refused(&edit("zeta = 0.2", "zeta = -0.2"));
    assert!(
        msg.contains("-0.2 is not accepted: expected a damping ratio >= 0"),
        "{msg}"
    );
    let (_, msg) = refused(&edit("method = \"step\"", "method = \"warp\""));
    assert!(msg.contains("time-optimal") && msg.contains("zvd"), "{msg}");
}

#[test]
fn a_missing_table_is_named() {
    let (key, msg) =
        refused(&MIN.replace("[joints]\nnames = [\"a\", \"b\"]\ndriven = \"b\"\n", ""));
    assert!(msg.contains("missing field `joints`"), "{key}: {msg}");
    let (key, msg) = refused(&edit("dy = 0.5", ""));
    assert_eq!(key, "design.move", "{msg}");
    assert!(msg.contains("missing field `dy`"), "{msg}");
}

#[test]
fn not_toml_is_a_syntax_error_with_its_line() {
    let e = BusConfig::from_toml_str(&format!("{MIN}[playback\n")).unwrap_err();
    let last = MIN.matches('\n').count() + 1;
    assert!(
        matches!(e, ConfigError::Syntax { line, .. } if line == last),
        "{e}"
    );
}

#[test]
fn demo_problems_are_typed_and_round_trip_as_text() {
    let s = edit(
        "name = \"first\"",
        "name = \"first\"\ndesign = { zeros = \"ignore\" }",
    ) + "[design.design]\naccept_not_optimal = true\n";
    let c = BusConfig::from_toml_str(&s).unwrap();
    let (first, second) = (&c.demo.commands[0], &c.demo.commands[1]);
    // a command's design options replace the base's; without, the base's hold
    assert_eq!(c.problem(first).design.zeros, slew_solver::Zeros::Ignore);
    assert!(!c.problem(first).design.accept_not_optimal);
    assert!(c.problem(second).design.accept_not_optimal);
    for cmd in [first, second] {
        let back = slew_solver::Problem::from_toml_str(&c.problem_toml(cmd)).unwrap();
        assert_eq!(back, c.problem(cmd));
    }
}

#[test]
fn truth_model_realizes() {
    let c = BusConfig::from_toml_str(MIN).unwrap();
    let m = c.plant.truth_model().unwrap();
    assert_eq!(m.realize().order(), 4);
    assert!((m.dc_gain() - 1.0).abs() < 1e-9);
}

/// Every shipped configuration loads as what it is: a bus scenario (it has `[joints]`) or a
/// problem file; every demo problem of a scenario survives the trip through text.
#[test]
fn shipped_configs_load() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../config"));
    let mut scenarios = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        if text.lines().any(|l| l.trim() == "[joints]") {
            let c = BusConfig::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            for cmd in &c.demo.commands {
                let back = slew_solver::Problem::from_toml_str(&c.problem_toml(cmd)).unwrap();
                assert_eq!(back, c.problem(cmd), "{}: {}", p.display(), cmd.name);
            }
            scenarios += 1;
        } else {
            slew_solver::Problem::from_toml_str(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
    assert!(
        scenarios >= 3,
        "mace.toml, mace-perturbed.toml, mace-unmodelled.toml"
    );
}

#[test]
fn serve_bounds_default_and_load() {
    let c = BusConfig::from_toml_str(MIN).unwrap();
    let s = &c.serve;
    assert_eq!((s.keep, s.workers, s.queue_depth), (64, 0, 32));
    assert_eq!((s.max_abandoned, s.cache, s.worker_nice), (1, 128, 10));
    assert_eq!(s.budget(), std::time::Duration::from_secs(5));
    // 0 workers: the cores but one, at least one
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    assert_eq!(s.worker_count(), cores.saturating_sub(1).max(1));
    assert_eq!(
        c.qos.service.depth, 256,
        "a burst of requests fits the request reader"
    );
    let t = format!(
        "{MIN}[serve]\nworkers = 3\nqueue_depth = 4\nbudget_s = 0.25\nmax_abandoned = 0\ncache = 0\nworker_nice = 0\n"
    );
    let s = BusConfig::from_toml_str(&t).unwrap().serve;
    assert_eq!(
        (s.worker_count(), s.queue_depth, s.max_abandoned, s.cache),
        (3, 4, 0, 0)
    );
    assert_eq!(s.budget(), std::time::Duration::from_millis(250));
    let (_, msg) = refused(&format!("{MIN}[serve]\nqueue_depth = 0\n"));
    assert!(msg.contains("1..=4096 waiting requests"), "{msg}");
    let (key, msg) = refused(&format!("{MIN}[serve]\nbudget = 2.0\n"));
    assert_eq!(key, "serve.budget", "{msg}");
    assert!(msg.contains("budget_s"), "{msg}");
}

#[test]
fn each_axis_may_have_its_own_truth_and_design() {
    let c = BusConfig::from_toml_str(MIN).unwrap();
    // nothing said: the scenario's models for every joint
    assert_eq!(c.problem_for(0), &c.problem);
    assert_eq!(
        c.truth_model_for(0).unwrap().dc_gain(),
        c.plant.truth_model().unwrap().dc_gain()
    );
    let text = format!(
        "{MIN}[axes.a.truth]\nmodes = [{{ hz = 3.0, zeta = 0.05 }}]\ndc_gain = 2.0\n\
         [axes.a.design.system]\npoles = [[-2.0, 0.0]]\n[axes.a.design.limits]\n\
         u_min = -2.0\nu_max = 2.0\n[axes.a.design.move]\ndy = 0.25\n"
    );
    let c = BusConfig::from_toml_str(&text).unwrap();
    assert_eq!(c.truth_model_for(0).unwrap().dc_gain(), 2.0);
    assert_eq!(c.problem_for(0).motion.dy, 0.25);
    assert_eq!(c.problem_for(0).limits.u_max, 2.0);
    // joint b says nothing
    assert_eq!(c.problem_for(1), &c.problem);
    assert_ne!(c.truth_model_for(1).unwrap().dc_gain(), 2.0);
}

#[test]
fn a_bad_axis_is_refused_at_its_key() {
    let (key, text) = refused(&format!("{MIN}[axes.tilt.truth]\nreal_poles = [-1.0]\n"));
    assert_eq!(key, "axes.tilt");
    assert!(text.contains("a joint of joints.names"), "{text}");
    let (key, _) = refused(&format!(
        "{MIN}[axes.a.truth]\nmodes = [{{ hz = -3.0, zeta = 0.05 }}]\n"
    ));
    assert_eq!(key, "axes.a.truth.modes[0].hz");
    let (key, _) = refused(&format!(
        "{MIN}[axes.a.design.system]\npoles = [[-2.0, 0.0]]\n[axes.a.design.limits]\n\
         u_min = 1.0\nu_max = 2.0\n[axes.a.design.move]\ndy = 0.25\n"
    ));
    assert_eq!(key, "axes.a.design.limits.u_min");
    let (key, _) = refused(&format!("{MIN}[axes.a]\ntrueth = 1\n"));
    assert!(key.starts_with("axes"), "{key}");
}

#[test]
fn a_demo_move_of_several_axes_is_checked() {
    let ok = format!(
        "{MIN}[[demo.commands]]\nname = \"both\"\naxes = [\"a\", \"b\"]\nsync = \"arrival\"\n"
    );
    let c = BusConfig::from_toml_str(&ok).unwrap();
    let both = c.demo.commands.last().unwrap();
    assert_eq!(both.axes.as_deref().unwrap().len(), 2);
    for (text, key) in [
        ("axes = [\"a\", \"tilt\"]", "demo.commands[2].axes[1]"),
        ("axes = [\"a\", \"a\"]", "demo.commands[2].axes[1]"),
        ("axes = []", "demo.commands[2].axes"),
        ("sync = \"arrival\"", "demo.commands[2].sync"),
        (
            "axes = [\"a\"]\nsync = \"together\"",
            "demo.commands[2].sync",
        ),
    ] {
        let t = format!("{MIN}[[demo.commands]]\nname = \"both\"\n{text}\n");
        assert_eq!(refused(&t).0, key, "{text}");
    }
}

#[test]
fn a_live_shaped_demo_segment_is_checked() {
    let ok = format!("{MIN}[[demo.commands]]\nname = \"stick\"\nlive_shaping_s = 3.0\n");
    let c = BusConfig::from_toml_str(&ok).unwrap();
    assert_eq!(c.demo.commands.last().unwrap().live_shaping_s, Some(3.0));
    for (text, key) in [
        ("live_shaping_s = 0.1", "demo.commands[2].live_shaping_s"),
        ("live_shaping_s = nan", "demo.commands[2].live_shaping_s"),
        (
            "live_shaping_s = 3.0\nmethod = \"zvd\"",
            "demo.commands[2].live_shaping_s",
        ),
        (
            "live_shaping_s = 3.0\naxes = [\"a\"]",
            "demo.commands[2].live_shaping_s",
        ),
    ] {
        let t = format!("{MIN}[[demo.commands]]\nname = \"stick\"\n{text}\n");
        assert_eq!(refused(&t).0, key, "{text}");
    }
    let t = format!("{MIN}[shape]\nrate_hz = 250.0\n[[demo.commands]]\nname = \"stick\"\nlive_shaping_s = 3.0\n");
    assert_eq!(refused(&t).0, "shape.rate_hz");
}

/// `[dds.security]`: an enclave with every file is taken, relative to the configuration
/// file's directory; one with a file missing is refused, naming the files it lacks.
#[test]
fn security_enclave_is_resolved_and_checked() {
    let dir = std::env::temp_dir().join(format!("slew-enclave-test-{}", std::process::id()));
    let enclave = dir.join("keys/drive");
    std::fs::create_dir_all(&enclave).unwrap();
    for f in &super::dds::ENCLAVE_FILES[..5] {
        std::fs::write(enclave.join(f), "x").unwrap();
    }
    let path = dir.join("drive.toml");
    std::fs::write(
        &path,
        format!("{MIN}[dds.security]\nenclave = \"keys/drive\"\n"),
    )
    .unwrap();
    let e = BusConfig::load(&path).unwrap_err();
    assert_eq!(e.key(), Some("dds.security.enclave"), "{e}");
    assert!(e.to_string().contains("missing: permissions.p7s"), "{e}");
    std::fs::write(enclave.join("permissions.p7s"), "x").unwrap();
    let c = BusConfig::load(&path).unwrap();
    assert_eq!(c.dds.security.unwrap().enclave, enclave);
    std::fs::remove_dir_all(&dir).unwrap();
}
