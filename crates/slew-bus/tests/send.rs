//! `slew send` against `slew serve|play|plant|record` processes (issue 10): the answer is the
//! one the service computes offline, every kind played through the bus (the excitations of
//! issue 11 too) streams exactly the area-averaged samples of its command, and a bad kind is
//! refused with a clear error and nothing streamed.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`.

use std::path::Path;
use std::process::{Command, Output};

use slew_bus::{command, demo, solve};
use slew_msgs::PlaybackStatus;
use slew_recording::read::Recording;

mod common;
use common::{config_path, no_zeros_command, out_dir, repo, slew_bin, start_bus, Nodes};

const OUT: &str = "slew-send-tests";

fn send(args: &[&str]) -> Output {
    Command::new(slew_bin())
        .arg("send")
        .args(args)
        .current_dir(repo())
        .env("RUST_LOG", common::QUIET_LOG)
        .output()
        .expect("run slew send")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The kinds played, as `slew send --kind` spells them.
const KINDS: &[&str] = &[
    "time-optimal",
    "zvd",
    "ei",
    "staircase",
    "robust",
    "sampled:0.02",
    "smooth",
    "step",
    "excite:chirp:1:10:1",
    "excite:prbs:0.02:5",
];

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn send_solves_plays_and_refuses_like_the_service_offline() {
    let dir = out_dir(OUT);
    let out = dir.join("send.mcap");
    let c = slew_bus::config::BusConfig::load(&config_path()).unwrap();
    let problem = c.problem_toml(no_zeros_command(&c));
    let pfile = dir.join("problem.toml");
    std::fs::write(&pfile, &problem).unwrap();
    let pf = pfile.display().to_string();
    let mut nodes: Nodes = start_bus(&out);

    // the JSON answer is the service's offline answer
    let o = send(&[&pf, "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let offline = solve::solve_text(&problem, "", "x").unwrap();
    assert_eq!(j["switch_times"], serde_json::json!(offline.switch_times));
    assert_eq!(j["verification"]["pmp"], "optimal");
    assert!(j["command_id"].as_str().is_some_and(|s| !s.is_empty()));

    // a bad kind: exit 2, the accepted kinds named, nothing played
    let o = send(&[&pf, "--kind", "zvq", "--json", "--play", "--wait"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON error");
    assert_eq!(e["error"]["kind"], "bad_method");
    let msg = e["error"]["message"].as_str().unwrap();
    assert!(msg.contains("zvq") && msg.contains("zvd"), "{msg}");

    // every kind played and waited for: designed for the structure's first mode alone (the
    // shapers of all three MACE modes take seconds to design in a debug build)
    let one_mode = "[system]\nmodes = [{ hz = 1.55, zeta = 0.04 }]\n[limits]\nu_min = -0.05\nu_max = 0.05\n[move]\ndy = 0.0175\n";
    let pfile = dir.join("one-mode.toml");
    std::fs::write(&pfile, one_mode).unwrap();
    let pf = pfile.display().to_string();
    let mut ids = Vec::new();
    for k in KINDS {
        let o = send(&[&pf, "--kind", k, "--play", "--wait", "--json"]);
        let err = text(&o.stderr);
        assert!(o.status.success(), "{k}: {err}");
        assert!(err.contains("done:"), "{k}: {err}");
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        ids.push((*k, j["command_id"].as_str().unwrap().to_string()));
    }
    common::recorder_caught_up(&c);
    common::assert_clean_exit(&nodes.stop());
    check_recorded_setpoints(&out, &c, one_mode, &ids);
}

/// Each move's recorded setpoints are `base + setpoint(k)` of its command solved offline, to
/// 1e-12, on the ticks of its final status (base: the setpoint held before it).
fn check_recorded_setpoints(
    out: &Path,
    c: &slew_bus::config::BusConfig,
    problem: &str,
    ids: &[(&str, String)],
) {
    let rec = Recording::read(out).unwrap();
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(c).unwrap());
    let driven = c.joints.driven_index().unwrap();
    let dt_ns = (1e9 / c.playback.rate_hz).round() as u64;
    let dt = dt_ns as f64 / 1e9;
    for (kind, id) in ids {
        let done = d
            .statuses
            .iter()
            .find(|s| &s.command_id == id && s.state == PlaybackStatus::STATE_DONE)
            .unwrap_or_else(|| panic!("{kind}: no done status recorded"));
        let t0 = done.start_time.to_nanos();
        let at = |t: u64| {
            d.setpoint_arrays
                .iter()
                .find(|(s, _)| s.t_ns == t)
                .map(|(_, v)| v[driven])
        };
        let base = at(t0 - dt_ns).expect("the setpoint before the move");
        let offline = command::from_msg(&solve::solve_text(problem, kind, id).unwrap()).unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..done.ticks_sent {
            let got = at(t0 + k * dt_ns).unwrap_or_else(|| panic!("{kind}: tick {k} not recorded"));
            let want = base + offline.setpoint(k, dt, c.playback.sampling);
            worst = worst.max((got - want).abs());
        }
        eprintln!(
            "{kind}: {} setpoints recorded = offline area samples, worst difference {worst:.1e}",
            done.ticks_sent
        );
        assert!(
            worst <= 1e-12,
            "{kind}: recorded setpoints differ by {worst:e}"
        );
    }
}
