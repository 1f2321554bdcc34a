//! Multi-process tests over the real bus: `slew serve|play|plant|record` run as separate
//! processes; this test process is one more participant (the client).
//!
//! They touch the network (loopback only), so they are `#[ignore]`d; `tests/bus/run.sh` runs them
//! with `--ignored` inside the private network namespace it creates. The `slew` binary is taken from
//! `SLEW_BIN`, else from the target directory of this test (`slew`, or the bus-only `slew-bus`).
//! `SLEW_BUS_OUT` (a directory) keeps the recordings for the Python interop checks.

use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use slew_bus::client::SolveClient;
use slew_bus::config::BusConfig;
use slew_bus::{dds, demo};
use slew_msgs::{Play, PlaybackStatus, Solution, SolveCommandRequest};

use crate::common;
use common::{config_path, no_zeros_command, out_dir, rt, start_bus, Nodes};

/// Where this file's tests write, unless `SLEW_BUS_OUT` says.
const OUT: &str = "slew-bus-tests";

fn cfg() -> Arc<BusConfig> {
    Arc::new(BusConfig::load(&config_path()).unwrap())
}

fn no_zeros_problem(c: &BusConfig) -> String {
    c.problem_toml(no_zeros_command(c))
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn service_round_trip_good_and_bad_requests() {
    let cp = config_path().display().to_string();
    let _nodes = Nodes::start(&[&["serve", "--config", &cp]]);
    let c = cfg();
    rt().block_on(async move {
        let SolveClient {
            node,
            client,
            extra: sols,
        } = SolveClient::connect(&c, "test_client", |node| {
            dds::subscription::<Solution>(node, &c.topics.solutions, &c.qos.solutions)
        })
        .await
        .expect("service did not appear");
        assert_eq!(client.attempts, 1, "issue 14: solver service matched only on attempt {}", client.attempts);
        let call = |problem: String, method: &str| {
            let req = SolveCommandRequest { problem_toml: problem, method: method.into() };
            let f = client.call(req);
            async move { tokio::time::timeout(Duration::from_secs(60), f).await.expect("timeout").expect("call") }
        };
        // good request
        let r = call(no_zeros_problem(&c), "").await;
        assert_eq!(r.error_kind, "", "{}", r.error_message);
        assert!(!r.command_id.is_empty());
        assert_eq!(r.pmp, "optimal");
        assert_eq!(r.switch_times.len(), r.amplitudes.len());
        assert!(r.arrival_time > 0.2 && r.arrival_time < 0.6, "{}", r.arrival_time);
        // the same command on /slew/solutions
        let mut s = std::pin::pin!(sols.async_stream());
        let got = tokio::time::timeout(Duration::from_secs(30), async {
            while let Some(Ok((m, _))) = s.next().await {
                if m.command_id == r.command_id {
                    return m;
                }
            }
            panic!("solutions stream ended");
        })
        .await
        .expect("solution not published");
        assert_eq!(got.switch_times, r.switch_times);
        assert_eq!(got.method, "time-optimal");
        // step
        let st = call(no_zeros_problem(&c), "step").await;
        assert_eq!(st.error_kind, "");
        assert_eq!(st.switch_times, vec![0.0]);
        // a shaper (steps) and a smooth move (polynomial pieces) are served
        let zvd = call(no_zeros_problem(&c), "zvd-conv").await;
        assert_eq!(zvd.error_kind, "", "{}", zvd.error_message);
        assert!(zvd.arrival_time > r.arrival_time);
        let smooth = call(no_zeros_problem(&c), "smooth").await;
        assert_eq!(smooth.error_kind, "", "{}", smooth.error_message);
        assert_eq!(smooth.piece_starts.len(), 1);
        // bad requests: typed error kinds, the server keeps serving
        assert_eq!(call("[system\nnot toml".into(), "").await.error_kind, "parse");
        assert_eq!(call(no_zeros_problem(&c), "warp").await.error_kind, "bad_method");
        let unstable = "[system]\npoles = [[0.5, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n";
        assert_eq!(call(unstable.into(), "").await.error_kind, "unstable");
        let bad_limits = "[system]\npoles = [[-1.0, 0.0]]\n[limits]\nu_min = 1.0\nu_max = 2.0\n[move]\ndy = 1.0\n";
        assert_eq!(call(bad_limits.into(), "").await.error_kind, "limits");
        let again = call(no_zeros_problem(&c), "").await;
        assert_eq!(again.error_kind, "");
        assert_ne!(again.command_id, r.command_id);
        drop(node);
    });
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn full_play_is_recorded_completely_and_the_plant_comes_to_rest() {
    let out = out_dir(OUT).join("play.mcap");
    let mut nodes = start_bus(&out);
    let c = cfg();
    let c2 = c.clone();
    let (id, done) = rt().block_on(async move {
        let c = c2;
        let common::Session {
            mut node,
            client,
            play,
            status,
        } = common::session(&c, "test_player", true).await;
        let r = client
            .call(SolveCommandRequest {
                problem_toml: no_zeros_problem(&c),
                method: String::new(),
            })
            .await
            .expect("call");
        assert_eq!(r.error_kind, "", "{}", r.error_message);
        let mut st = std::pin::pin!(status.async_stream());
        play.publish(Play {
            command_id: r.command_id.clone(),
            hold_s: 1.0,
            ..Default::default()
        })
        .expect("publish");
        let done = tokio::time::timeout(Duration::from_secs(30), async {
            while let Some(Ok((s, _))) = st.next().await {
                if s.command_id == r.command_id && s.state >= PlaybackStatus::STATE_DONE {
                    return s;
                }
            }
            panic!("status stream ended");
        })
        .await
        .expect("no done status");
        common::recorded(&mut node, &c, &done).await;
        drop(node);
        (r.command_id, done)
    });
    common::assert_clean_exit(&nodes.stop());
    assert_eq!(done.state, PlaybackStatus::STATE_DONE, "{}", done.message);
    assert_eq!(done.ticks_skipped, 0);
    assert_eq!(done.ticks_failed, 0);

    let analysis = demo::analyze_recording(&out, &c).unwrap();
    let truth = c.plant.truth_model().unwrap();
    let (ss, dc) = (truth.realize(), truth.dc_gain());
    let m = analysis
        .finished_move(&id)
        .expect("command in the recording");
    let (row, resp) = (&m.stream, &m.response);
    // every setpoint the playback reports sent is in the recording, in order
    assert_eq!(
        row.setpoints_recorded, done.ticks_sent,
        "recorded {} of {} sent",
        row.setpoints_recorded, done.ticks_sent
    );
    assert_eq!(row.setpoints_lost, Some(0));
    assert_eq!((row.sequence_missing, row.sequence_out_of_order), (0, 0));
    let t_n = resp.arrival_time_s.expect("solution recorded");
    assert!(done.ticks_sent as f64 >= (t_n + 1.0) / 0.002);
    // the plant at rest at the target: the residual is the sampling's own (simulated) figure
    let rec = slew_recording::read::Recording::read(&out).unwrap();
    let decoded = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    let sol = decoded.solutions.get(&id).expect("solution recorded");
    let prof = slew_bus::command::from_msg(sol).unwrap();
    let sim = slew_bus::plant::sampling_residual(
        &ss,
        dc,
        &prof,
        sol.final_value,
        0.002,
        c.playback.sampling,
        1.0,
    );
    let peak = resp.peak_residual.expect("states after t_n");
    eprintln!(
        "recorded residual {peak:.3e} rad, simulated {sim:.3e} rad, latency p50 {:?} us p99 {:?} us",
        row.end_to_end_latency_us.p50, row.end_to_end_latency_us.p99
    );
    assert!(
        peak <= sim * 1.5 + 1e-7,
        "residual {peak:.3e} vs sampling figure {sim:.3e}"
    );
    assert!(
        sim < 1e-3 * 0.017453292519943295,
        "sampling residual {sim:.3e} rad is above 1e-3 of the move"
    );
    let target = resp.target.expect("a target");
    let driven = c.joints.driven_index().unwrap();
    let last = decoded.state_arrays.last().unwrap().1[driven];
    assert!(
        (last - target).abs() < 1e-5,
        "final position {last} vs target {target}"
    );
}

/// The statuses a `slew play` process (`busy = policy`) reports for two Plays sent back to
/// back (inline problems: ids `play-<pid>-1` and `-2` in order of arrival), until both are
/// final: `(first, second)` status lists.
fn two_plays(policy: &str) -> (Vec<PlaybackStatus>, Vec<PlaybackStatus>) {
    let text = std::fs::read_to_string(config_path()).unwrap();
    let variant = text
        .replace("busy = \"queue\"", &format!("busy = \"{policy}\""))
        .replace("wait_subscribers = 2", "wait_subscribers = 0");
    assert!(variant.contains(&format!("busy = \"{policy}\"")));
    let path = out_dir(OUT).join(format!("busy-{policy}.toml"));
    std::fs::write(&path, variant).unwrap();
    let cp = path.display().to_string();
    let mut nodes = Nodes::start(&[&["play", "--config", &cp]]);
    let c = cfg();
    let statuses = rt().block_on(async move {
        let ctx = dds::context(&c).unwrap();
        let mut node = dds::node(&ctx, "test_busy").unwrap();
        let play = dds::publisher::<Play>(&mut node, &c.topics.play, &c.qos.play).unwrap();
        let status =
            dds::subscription::<PlaybackStatus>(&mut node, &c.topics.status, &c.qos.status)
                .unwrap();
        dds::spawn_spinner(&mut node).unwrap();
        assert!(
            slew_bus::client::wait_for_subscription(&play, &node, Duration::from_secs(30)).await,
            "playback"
        );
        tokio::time::sleep(Duration::from_secs(2)).await;
        let mut st = std::pin::pin!(status.async_stream());
        for _ in 0..2 {
            play.publish(Play {
                problem_toml: no_zeros_problem(&c),
                hold_s: 0.5,
                ..Default::default()
            })
            .expect("publish");
        }
        let mut all: Vec<PlaybackStatus> = Vec::new();
        let finals = |all: &[PlaybackStatus]| {
            all.iter()
                .filter(|s| s.state >= PlaybackStatus::STATE_DONE)
                .count()
        };
        tokio::time::timeout(Duration::from_secs(60), async {
            while finals(&all) < 2 {
                match st.next().await {
                    Some(Ok((s, _))) => all.push(s),
                    Some(Err(_)) => {}
                    None => panic!("status stream ended"),
                }
            }
        })
        .await
        .expect("two final statuses");
        drop(node);
        all
    });
    let codes = nodes.stop();
    assert_eq!(codes[0].1, Some(0), "play exited with {:?}", codes[0].1);
    let id = |n: u32| move |s: &&PlaybackStatus| s.command_id.ends_with(&format!("-{n}"));
    let first: Vec<_> = statuses.iter().filter(id(1)).cloned().collect();
    let second: Vec<_> = statuses.iter().filter(id(2)).cloned().collect();
    assert!(!first.is_empty() && !second.is_empty(), "{statuses:?}");
    (first, second)
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn a_play_while_playing_is_queued_or_rejected() {
    // queue: both are played completely, the second after the first, on the same 500 Hz grid
    let (a, b) = two_plays("queue");
    let (a_done, b_done) = (a.last().unwrap(), b.last().unwrap());
    assert_eq!(
        a_done.state,
        PlaybackStatus::STATE_DONE,
        "{}",
        a_done.message
    );
    assert_eq!(
        b_done.state,
        PlaybackStatus::STATE_DONE,
        "{}",
        b_done.message
    );
    assert!(
        a.iter().any(|s| s.queued >= 1),
        "the second was never queued"
    );
    assert_eq!(
        a_done.ticks_sent, b_done.ticks_sent,
        "same command, same length"
    );
    let (a0, b0) = (a_done.start_time.to_nanos(), b_done.start_time.to_nanos());
    let a_end = a0 + (a_done.ticks_sent - 1) * 2_000_000;
    assert!(
        b0 > a_end && b0 <= a_end + 4_000_000,
        "second starts {} us after the first's last tick",
        (b0 as i64 - a_end as i64) / 1000
    );
    // reject: the first plays, the second is refused at once with the reason
    let (a, b) = two_plays("reject");
    assert_eq!(a.last().unwrap().state, PlaybackStatus::STATE_DONE);
    assert_eq!(b.len(), 1, "{b:?}");
    assert_eq!(b[0].state, PlaybackStatus::STATE_ABORTED);
    assert!(b[0].message.contains("busy"), "{}", b[0].message);
    assert!(b[0].start_time.is_zero());
    eprintln!(
        "busy = queue: second started {} us after the first's last tick; busy = reject: {:?}",
        (b0 as i64 - a_end as i64) / 1000,
        b[0].message
    );
}
