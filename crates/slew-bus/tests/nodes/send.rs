//! `slew send` against `slew serve|play|plant|record` processes (issue 10): the answer is the
//! one the service computes offline, every kind played through the bus (the excitations of
//! issue 11 too, and a rate-limited command of issue 13) streams exactly the area-averaged
//! samples of its command, and a bad kind is refused with a clear error and nothing streamed.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`.

use std::path::Path;
use std::process::{Command, Output};

use slew_bus::{command, demo, solve};
use slew_msgs::PlaybackStatus;
use slew_recording::analysis::Decoded;
use slew_recording::read::Recording;

use crate::common;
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
    // a rate-limited command (issue 13: ramps at ±2 rad/s and holds at the limits) travels as
    // polynomial pieces and streams their area samples
    let rated = one_mode.replace("u_max = 0.05\n", "u_max = 0.05\nrate = 2.0\n");
    let pfile = dir.join("one-mode-rate.toml");
    std::fs::write(&pfile, &rated).unwrap();
    // ... played once both readers of /slew/play (the playback, the recorder) are matched
    let rf = pfile.display().to_string();
    let o = send(&[
        &rf,
        "--play",
        "--wait",
        "--json",
        "--wait-matching-subscriptions",
        "2",
    ]);
    let err = text(&o.stderr);
    assert!(
        o.status.success() && err.contains("done:"),
        "rate-limited: {err}"
    );
    // a third reader never comes: no Play, exit 1, the count waited for named
    let o3 = send(&[
        &rf,
        "--play",
        "--wait-matching-subscriptions",
        "3",
        "--timeout",
        "3",
    ]);
    let err3 = text(&o3.stderr);
    assert_eq!(o3.status.code(), Some(1), "{err3}");
    assert!(
        err3.contains("3 subscription(s)") && !err3.contains("published"),
        "{err3}"
    );
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let rated_ids = [(
        "time-optimal",
        j["command_id"].as_str().unwrap().to_string(),
    )];
    common::recorder_caught_up(&c);
    common::assert_clean_exit(&nodes.stop());
    check_recorded_setpoints(&out, &c, one_mode, &ids);
    check_recorded_setpoints(&out, &c, &rated, &rated_ids);
}

/// The recorded final status of move `id` (it must be done).
fn done_status<'a>(d: &'a Decoded, id: &str) -> &'a PlaybackStatus {
    d.statuses
        .iter()
        .find(|s| s.command_id == id && s.state == PlaybackStatus::STATE_DONE)
        .unwrap_or_else(|| panic!("{id}: no done status recorded"))
}

/// The recorded setpoint array stamped `t_ns`.
fn setpoints_at(d: &Decoded, t_ns: u64) -> Option<&Vec<f64>> {
    d.setpoint_arrays
        .iter()
        .find(|(s, _)| s.t_ns == t_ns)
        .map(|(_, v)| v)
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
        let done = done_status(&d, id);
        let t0 = done.start_time.to_nanos();
        let at = |t: u64| setpoints_at(&d, t).map(|v| v[driven]);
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

const EL: &str = "primary_gimbal_elevation";
const AZ: &str = "primary_gimbal_azimuth";

/// The id `slew send` printed for its Play.
fn play_id(stderr: &str) -> String {
    stderr
        .lines()
        .find_map(|l| {
            l.strip_prefix("slew send: Play ")?
                .strip_suffix(" published")
        })
        .unwrap_or_else(|| panic!("no Play id in {stderr}"))
        .to_string()
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn two_axes_start_on_one_tick_and_sync_arrival_ends_them_on_one() {
    let dir = out_dir(OUT);
    let out = dir.join("axes.mcap");
    let c = slew_bus::config::BusConfig::load(&config_path()).unwrap();
    let el = "[system]\nmodes = [{ hz = 1.55, zeta = 0.04 }]\n[limits]\nu_min = -0.05\nu_max = 0.05\n[move]\ndy = 0.0175\n";
    let az = "[system]\nmodes = [{ hz = 1.55, zeta = 0.04 }]\n[limits]\nu_min = -0.05\nu_max = 0.05\n[move]\ndy = -0.006\n";
    let (ef, af) = (dir.join("el.toml"), dir.join("az.toml"));
    std::fs::write(&ef, el).unwrap();
    std::fs::write(&af, az).unwrap();
    let (ea, aa) = (
        format!("{EL}={}", ef.display()),
        format!("{AZ}={}", af.display()),
    );
    let mut nodes: Nodes = start_bus(&out);

    // refused before the bus: a joint the config does not have, --sync without --axis
    let o = send(&["--axis", &format!("tilt={}", ef.display()), "--play"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("not a joint of"),
        "{}",
        text(&o.stderr)
    );
    let o = send(&[&ef.display().to_string(), "--sync", "arrival"]);
    assert!(!o.status.success());

    // each axis at its own limits, by id; then synchronised, solved by the playback
    let free = send(&["--axis", &ea, "--axis", &aa, "--play", "--wait"]);
    let err = text(&free.stderr);
    assert!(free.status.success(), "{err}");
    let stdout = text(&free.stdout);
    assert!(stdout.contains(&format!("== {EL}")) && stdout.contains(&format!("== {AZ}")));
    let free_id = play_id(&err);
    let synced = send(&[
        "--axis", &ea, "--axis", &aa, "--sync", "arrival", "--play", "--wait",
    ]);
    let err = text(&synced.stderr);
    assert!(synced.status.success(), "{err}");
    assert!(
        err.contains(&format!("{AZ}: sync = \"arrival\": limits scaled by")),
        "{err}"
    );
    let synced_id = play_id(&err);
    common::recorder_caught_up(&c);
    common::assert_clean_exit(&nodes.stop());

    // the offline commands of both moves
    let alone = |p: &str| command::from_msg(&solve::solve_text(p, "", "x").unwrap()).unwrap();
    let together = solve::solve_axes(&[el, az], "", "x", true).unwrap();
    assert!((together[0].arrival_time - together[1].arrival_time).abs() <= 1e-9);
    let together: Vec<_> = together
        .iter()
        .map(|s| command::from_msg(s).unwrap())
        .collect();

    let rec = Recording::read(&out).unwrap();
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    let dt_ns = (1e9 / c.playback.rate_hz).round() as u64;
    let dt = dt_ns as f64 / 1e9;
    let (jel, jaz) = (
        c.joints.names.iter().position(|n| n == EL).unwrap(),
        c.joints.names.iter().position(|n| n == AZ).unwrap(),
    );
    for (id, cmds, sync) in [
        (&free_id, [alone(el), alone(az)], false),
        (&synced_id, [together[0].clone(), together[1].clone()], true),
    ] {
        let done = done_status(&d, id);
        let t0 = done.start_time.to_nanos();
        let at = |t: u64| setpoints_at(&d, t).cloned();
        let base = at(t0 - dt_ns).expect("the setpoint before the move");
        // both joints from the same tick: tick 0 moves both, the tick before holds both
        let first = at(t0).unwrap();
        assert!(
            first[jel] != base[jel] && first[jaz] != base[jaz],
            "{id}: {first:?}"
        );
        let mut worst: f64 = 0.0;
        let mut last_change = [0u64; 2];
        let mut prev = base.clone();
        for k in 0..done.ticks_sent {
            let v = at(t0 + k * dt_ns).unwrap_or_else(|| panic!("{id}: tick {k} not recorded"));
            for (a, j) in [jel, jaz].into_iter().enumerate() {
                let want = base[j] + cmds[a].setpoint(k, dt, c.playback.sampling);
                worst = worst.max((v[j] - want).abs());
                if v[j] != prev[j] {
                    last_change[a] = k;
                }
            }
            prev = v;
        }
        eprintln!(
            "{id} (sync {sync}): {} ticks = offline area samples of both joints (worst {worst:.1e}); \
             arrival ticks el {} az {}",
            done.ticks_sent, last_change[0], last_change[1]
        );
        assert!(
            worst <= 1e-12,
            "{id}: recorded setpoints differ by {worst:e}"
        );
        if sync {
            assert_eq!(last_change[0], last_change[1], "{id}: one arrival tick");
        } else {
            assert!(
                last_change[1] < last_change[0],
                "{id}: the smaller move arrives first"
            );
        }
    }
    // the plant simulates both joints: a joint only copied would report at t_k the setpoint
    // it held since t_(k-1); the azimuth's simulated output lags it while it moves
    let setpoint_at: std::collections::HashMap<u64, f64> = d
        .setpoint_arrays
        .iter()
        .map(|(s, v)| (s.t_ns, v[jaz]))
        .collect();
    let lagging = d
        .state_arrays
        .iter()
        .filter(|(s, v)| {
            setpoint_at
                .get(&(s.t_ns - dt_ns))
                .is_some_and(|p| (p - v[jaz]).abs() > 1e-5)
        })
        .count();
    eprintln!("azimuth: {lagging} states away from the setpoint held (simulated)");
    assert!(
        lagging > 100,
        "the azimuth is not simulated ({lagging} states)"
    );
}
