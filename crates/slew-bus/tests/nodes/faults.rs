//! Faults survived (issue 14): `slew serve|play|plant|record` as separate processes, one of
//! them killed with SIGKILL (no warning, no cleanup) or stopped with SIGTERM while the others
//! run, and what the bus and the recording show afterwards.
//!
//! - plant killed mid-move, restarted: the playback keeps its grid (no tick skipped or
//!   failed, every setpoint recorded), the restarted plant starts at rest at its first
//!   setpoint, and the analysis marks the setpoints the plant did not answer;
//! - playback killed while idle: the plant says on `/diagnostics` that it holds the last
//!   setpoint (WARN, with the value); a restarted playback resumes the stream at exactly that
//!   setpoint (no jump);
//! - solver service killed, restarted: the new one answers, and a playback started later
//!   gets the command it is asked to play from `/slew/solutions` (transient-local);
//! - recorder killed: the file, recovered by `slew recover`'s code, holds everything up to at
//!   most `recorder.chunk_interval_s` + one second before the kill;
//! - SIGTERM to every node: each exits 0 and the recording is finished (summary and footer).
//!
//! Recovery times and losses are printed (`--nocapture`). It needs a private network
//! namespace: `tests/bus/run.sh` runs it with `--ignored`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use slew_bus::config::BusConfig;
use slew_bus::{dds, demo, plant};
use slew_msgs::{
    cdr, DiagnosticArray, DiagnosticStatus, Play, PlaybackStatus, SolveCommandRequest,
};
use slew_recording::read::Recording;

use crate::common;
use common::{
    assert_clean_exit, config_path, no_zeros_command, out_dir, recorded, rt, session, start_bus,
    wait_status, Nodes, Session,
};

const OUT: &str = "slew-fault-tests";
const DT_NS: u64 = 2_000_000;

fn cfg() -> Arc<BusConfig> {
    Arc::new(BusConfig::load(&config_path()).unwrap())
}

/// The shipped scenario with `replace` applied (each pair must match), written to the test's
/// directory as `name`.
fn variant(name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(config_path()).unwrap();
    for (from, to) in replace {
        assert!(text.contains(from), "{from:?} not in mace.toml");
        text = text.replacen(from, to, 1);
    }
    let p = out_dir(OUT).join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn ms(ns: i128) -> f64 {
    ns as f64 / 1e6
}

fn now() -> u64 {
    slew_msgs::system_now_ns()
}

/// The largest interval between consecutive event times and the index after it.
fn largest_gap(t: &[u64]) -> (u64, usize) {
    (1..t.len())
        .map(|i| (t[i] - t[i - 1], i))
        .max()
        .unwrap_or((0, 0))
}

/// Solve the no-zeros command of the scenario; its command id.
async fn solve(s: &Session, c: &BusConfig) -> String {
    let r = s
        .client
        .call(SolveCommandRequest {
            problem_toml: c.problem_toml(no_zeros_command(c)),
            method: String::new(),
        })
        .await
        .expect("call");
    assert_eq!(r.error_kind, "", "{}", r.error_message);
    r.command_id
}

/// Solve the no-zeros command and publish a Play of it (holding `hold_s` after arrival, else
/// the configured hold); its command id. The status reader already exists, so the statuses
/// of the move wait in it.
async fn solve_and_play(s: &Session, c: &BusConfig, hold_s: Option<f64>) -> String {
    let id = solve(s, c).await;
    s.play
        .publish(Play {
            command_id: id.clone(),
            hold_s: hold_s.unwrap_or_default(),
            ..Default::default()
        })
        .expect("publish");
    id
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn plant_killed_mid_move_the_grid_holds_and_the_gap_is_marked() {
    let out = out_dir(OUT).join("plant-killed.mcap");
    let cp = config_path().display().to_string();
    let plant_args = ["plant", "--config", cp.as_str()];
    let mut nodes = start_bus(&out);
    let c = cfg();
    let (id, done, kill_at, restart_at) = rt().block_on(async {
        let mut s = session(&c, "fault_player", true).await;
        let id = solve_and_play(&s, &c, Some(2.0)).await;
        let mut st = std::pin::pin!(s.status.async_stream());
        wait_status(&mut st, &id, PlaybackStatus::STATE_PLAYING).await;
        tokio::time::sleep(Duration::from_millis(100)).await;
        let kill_at = now();
        assert_eq!(nodes.signal("plant", libc::SIGKILL), None);
        tokio::time::sleep(Duration::from_millis(300)).await;
        let restart_at = now();
        nodes.spawn(&plant_args);
        let done = wait_status(&mut st, &id, PlaybackStatus::STATE_DONE).await;
        recorded(&mut s.node, &c, &done).await;
        (id, done, kill_at, restart_at)
    });
    assert_clean_exit(&nodes.stop());

    // the playback kept its grid: nothing skipped, nothing refused
    assert_eq!(done.state, PlaybackStatus::STATE_DONE, "{}", done.message);
    assert_eq!((done.ticks_skipped, done.ticks_failed), (0, 0));
    let analysis = demo::analyze_recording(&out, &c).unwrap();
    let m = analysis
        .finished_move(&id)
        .expect("the move in the recording");
    assert_eq!(m.stream.setpoints_lost, Some(0));
    assert_eq!(m.stream.setpoints_recorded, done.ticks_sent);
    // the analysis marks the setpoints the plant did not answer (300 ms down = 150 ticks,
    // plus the restart's discovery)
    eprintln!(
        "plant killed: {} setpoints unanswered in {} gap(s)",
        m.stream.states_missing, m.stream.state_gaps
    );
    assert!(m.stream.state_gaps >= 1 && m.stream.states_missing >= 100);
    assert!(analysis.to_text().contains("did not answer"));

    // the restarted plant starts at rest at its first setpoint
    let rec = Recording::read(&out).unwrap();
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    let ts: Vec<u64> = d.state_arrays.iter().map(|(s, _)| s.t_ns).collect();
    let (gap, after) = largest_gap(&ts);
    let first = &d.state_arrays[after];
    assert!(first.0.t_ns > kill_at, "the gap is the kill's");
    let driven = c.joints.driven_index().unwrap();
    let sp = d
        .setpoint_arrays
        .iter()
        .find(|(s, _)| s.t_ns == first.0.t_ns)
        .expect("the setpoint the first state answers");
    let dc = c.plant.truth_model().unwrap().dc_gain();
    assert!(
        (first.1[driven] - dc * sp.1[driven]).abs() < 1e-9,
        "restarted plant at {} for setpoint {}",
        first.1[driven],
        sp.1[driven]
    );
    eprintln!(
        "plant killed: /joint_states gap {:.1} ms; restart to first state {:.0} ms (process start + discovery)",
        ms(i128::from(gap)),
        ms(i128::from(first.0.log_ns) - i128::from(restart_at))
    );
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn playback_killed_the_plant_says_it_holds_and_a_restart_resumes_without_a_jump() {
    let out = out_dir(OUT).join("playback-killed.mcap");
    let cp = config_path().display().to_string();
    let play_args = ["play", "--config", cp.as_str()];
    let mut nodes = start_bus(&out);
    let c = cfg();
    let names = c.joints.names.clone();
    let (held, kill_at, restart_at) = rt().block_on(async {
        let mut s = session(&c, "fault_player", true).await;
        let id = solve_and_play(&s, &c, None).await;
        let mut st = std::pin::pin!(s.status.async_stream());
        let done = wait_status(&mut st, &id, PlaybackStatus::STATE_DONE).await;
        assert_eq!(done.state, PlaybackStatus::STATE_DONE, "{}", done.message);
        tokio::time::sleep(Duration::from_millis(300)).await;
        let diag = dds::subscription::<DiagnosticArray>(
            &mut s.node,
            &c.topics.diagnostics,
            &c.qos.diagnostics,
        )
        .unwrap();
        let kill_at = now();
        assert_eq!(nodes.signal("play", libc::SIGKILL), None);
        // the plant says it holds, and what
        let mut ds = std::pin::pin!(diag.async_stream());
        let held = tokio::time::timeout(Duration::from_secs(10), async {
            while let Some(r) = ds.next().await {
                if let Ok((d, _)) = r {
                    let st = &d.status[0];
                    // the history of earlier holds comes first: the one after the kill
                    if st.level == DiagnosticStatus::WARN
                        && st.value("state") == Some("holding")
                        && d.header.stamp.to_nanos() > kill_at
                    {
                        return plant::held_setpoints(&d, &names).expect("held values");
                    }
                }
            }
            panic!("diagnostics ended");
        })
        .await
        .expect("the plant never said it holds");
        eprintln!(
            "playback killed: the plant said it holds {held:?} after {:.0} ms",
            ms(i128::from(now()) - i128::from(kill_at))
        );
        let restart_at = now();
        nodes.spawn(&play_args);
        tokio::time::sleep(Duration::from_secs(4)).await;
        (held, kill_at, restart_at)
    });
    assert_clean_exit(&nodes.stop());

    let rec = Recording::read(&out).unwrap();
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    let ts: Vec<u64> = d.setpoint_arrays.iter().map(|(s, _)| s.t_ns).collect();
    let (gap, after) = largest_gap(&ts);
    assert!(ts[after] > kill_at && after > 0, "the gap is the kill's");
    let (before, resumed) = (&d.setpoint_arrays[after - 1], &d.setpoint_arrays[after]);
    // the plant held the last setpoint sent, the restarted stream starts exactly there and
    // stays (idle): no jump anywhere after the gap
    assert_eq!(held, before.1, "what the plant holds vs the last setpoint");
    assert_eq!(resumed.1, before.1, "the restarted playback jumped");
    assert!(
        d.setpoint_arrays[after..]
            .iter()
            .all(|(_, v)| *v == before.1),
        "the resumed idle stream moved"
    );
    assert!(d.setpoint_arrays.len() - after > 250, "the stream resumed");
    // the recording holds what the plant said
    let said: Vec<DiagnosticArray> = rec
        .topic_messages(&c.topics.diagnostics)
        .filter_map(|m| cdr::decode::<DiagnosticArray>(&m.data).ok())
        .collect();
    assert!(said
        .iter()
        .any(|d| d.status[0].value("state") == Some("holding")));
    eprintln!(
        "playback killed: setpoint gap {:.1} ms; restart to first setpoint {:.0} ms (process start, discovery, waiting for its subscribers); jump at resume {}",
        ms(i128::from(gap)),
        ms(i128::from(resumed.0.log_ns) - i128::from(restart_at)),
        (resumed.1[0] - before.1[0]).abs()
    );
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn solver_killed_a_restarted_one_answers_and_a_late_playback_gets_its_command() {
    let p = variant(
        "solver-killed.toml",
        &[("wait_subscribers = 2", "wait_subscribers = 0")],
    );
    let cp = p.display().to_string();
    let serve_args = ["serve", "--config", cp.as_str()];
    let mut nodes = Nodes::start(&[&serve_args]);
    let c = Arc::new(BusConfig::load(&p).unwrap());
    rt().block_on(async {
        let s = session(&c, "fault_client", false).await;
        solve(&s, &c).await;
        assert_eq!(nodes.signal("serve", libc::SIGKILL), None);
        let restart_at = Instant::now();
        nodes.spawn(&serve_args);
        // a new client of the new service (the old one's match is gone with it)
        let s = session(&c, "fault_client_2", false).await;
        let id = solve(&s, &c).await;
        eprintln!(
            "solver killed: restart to first answer {:.0} ms (process start, discovery, solve)",
            restart_at.elapsed().as_secs_f64() * 1e3
        );
        // a playback that starts now gets the solution from the topic's history
        nodes.spawn(&["play", "--config", &cp]);
        assert!(
            slew_bus::client::wait_for_subscription(&s.play, &s.node, Duration::from_secs(30))
                .await,
            "playback"
        );
        tokio::time::sleep(Duration::from_secs(1)).await;
        let mut st = std::pin::pin!(s.status.async_stream());
        s.play
            .publish(Play {
                command_id: id.clone(),
                ..Default::default()
            })
            .expect("publish");
        let done = wait_status(&mut st, &id, PlaybackStatus::STATE_DONE).await;
        assert_eq!(
            done.state,
            PlaybackStatus::STATE_DONE,
            "the late playback: {}",
            done.message
        );
        assert!(done.ticks_sent > 100);
    });
    assert_clean_exit(&nodes.stop());
}

/// Recover `input` into `output` and read it.
fn recovered(input: &Path, output: &Path) -> Recording {
    let r = slew_recording::recover::recover(input, output).expect("recover");
    assert!(!r.input_integrity.finished, "the killed file was finished");
    Recording::read(output).unwrap()
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn recorder_killed_loses_at_most_a_chunk_interval() {
    let dir = out_dir(OUT);
    let out = dir.join("recorder-killed.mcap");
    let _ = std::fs::remove_file(&out);
    let (cp, os) = (
        config_path().display().to_string(),
        out.display().to_string(),
    );
    let mut nodes = Nodes::start(&[
        &["record", "--config", &cp, "--out", &os],
        &["plant", "--config", &cp],
        &["play", "--config", &cp],
    ]);
    // the idle stream flows at 500 Hz once the playback has its subscribers
    std::thread::sleep(Duration::from_secs(8));
    let kill_at = now();
    assert_eq!(nodes.signal("record", libc::SIGKILL), None);
    assert_clean_exit(&nodes.stop());
    let rec = recovered(&out, &dir.join("recorder-killed-recovered.mcap"));
    let last = rec
        .messages
        .iter()
        .map(|m| m.log_time)
        .max()
        .expect("messages");
    let n = rec.topic_messages(&cfg().topics.commands).count();
    let lost = i128::from(kill_at) - i128::from(last);
    eprintln!(
        "recorder killed: {} messages recovered ({n} setpoints); the last received {:.0} ms before the kill (chunk interval {} s)",
        rec.messages.len(),
        ms(lost),
        cfg().recorder.chunk_interval_s
    );
    assert!(n > 1000, "{n} setpoints recovered");
    let bound = (cfg().recorder.chunk_interval_s + 1.0) * 1e9;
    assert!((lost as f64) < bound, "lost the last {:.0} ms", ms(lost));
    // a setpoint stream without holes up to there
    let ts: Vec<u64> = rec
        .topic_messages(&cfg().topics.commands)
        .map(|m| m.publish_time)
        .collect();
    assert!(
        largest_gap(&ts).0 <= DT_NS,
        "a hole in the recovered stream"
    );
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn sigterm_stops_every_node_cleanly_and_finishes_the_file() {
    let out = out_dir(OUT).join("sigterm.mcap");
    let mut nodes = start_bus(&out);
    let c = cfg();
    rt().block_on(async {
        let s = session(&c, "fault_player", true).await;
        let id = solve_and_play(&s, &c, Some(5.0)).await;
        let mut st = std::pin::pin!(s.status.async_stream());
        // mid-move
        wait_status(&mut st, &id, PlaybackStatus::STATE_PLAYING).await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    });
    for n in ["play", "plant", "serve", "record"] {
        let t = Instant::now();
        assert_eq!(nodes.signal(n, libc::SIGTERM), Some(0), "{n} on SIGTERM");
        eprintln!(
            "SIGTERM: {n} exited 0 after {:.0} ms",
            t.elapsed().as_secs_f64() * 1e3
        );
    }
    let rec = Recording::read(&out).unwrap();
    assert!(
        rec.integrity.finished && rec.integrity.data_end,
        "{}",
        rec.integrity.describe()
    );
    assert_eq!(
        rec.integrity.statistics_message_count,
        Some(rec.messages.len() as u64)
    );
    // the aborted move is in it, as aborted
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    assert!(d
        .statuses
        .iter()
        .any(|s| s.state == PlaybackStatus::STATE_ABORTED));
}
