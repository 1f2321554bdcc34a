//! Over the real bus (feature `bus`), two tests, run one at a time (they share the topics):
//!
//! 1. Round trip: the shipped demo recording is republished at 2x by
//!    [`slew_bus::republish::republish`] and recorded again by slew-bus's recorder node in the same
//!    process; the second file holds the same messages, byte for byte, in the same order per
//!    topic, with timing within [`TIMING_TOLERANCE_MS`]; across topics, the replayer emits
//!    them in the recorded order (the second file's publish times, the replayer's DDS source
//!    timestamps, follow the first file's log times). What the second recorder receives across
//!    topics may be reordered by its own delays: DDS orders samples per writer only.
//! 2. Plant reproduction: only `/gimbal/commands` of the recording is replayed into a fresh
//!    plant node (same config, same seed); the joint states it publishes equal the recorded
//!    ones bit for bit (positions, velocities, names; header stamps are wall-clock). This holds
//!    because the plant's simulated time is the setpoint count (`[plant] clock = "setpoints"`).
//!
//! They use DDS, so they are `#[ignore]`d and run (`--ignored`) only inside a private
//! network namespace (tests/bus/run.sh does this):
//!
//! ```sh
//! cargo test -p slew-bus --test nodes --no-run
//! unshare --net sh -c 'ip link set lo up; ip link set lo multicast on; \
//!   cargo test --offline -p slew-bus --test nodes \
//!   -- --ignored --test-threads=1 replay_roundtrip::'
//! ```

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use slew_msgs::{cdr, JointState, Play};
use slew_recording::pacing::Pacing;
use slew_recording::read::Recording;

/// Relative timing (log time since the first message of the topic, scaled by the rate) of the
/// re-recorded messages vs the original: p99 of the absolute difference.
const TIMING_TOLERANCE_MS: f64 = 20.0;

/// What both tests share: the shipped recording, the scenario config, a runtime and a recorder
/// node (started, subscriptions created) writing to `out`.
struct Bench {
    rec: Recording,
    cfg: Arc<slew_bus::config::BusConfig>,
    rt: tokio::runtime::Runtime,
    stop_tx: tokio::sync::watch::Sender<bool>,
    stop_rx: tokio::sync::watch::Receiver<bool>,
    recorder: tokio::task::JoinHandle<
        Result<slew_recording::writer::RecordSummary, slew_bus::recorder::RecordError>,
    >,
}

/// The recorder node and the shipped recording, ready to replay.
fn bench(out: &Path) -> Bench {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let rec = Recording::read(&root.join("recordings/mace-demo.mcap")).unwrap();
    let cfg = Arc::new(slew_bus::config::BusConfig::load(&root.join("config/mace.toml")).unwrap());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let recorder = {
        let (cfg, out, stop) = (cfg.clone(), out.to_path_buf(), stop_rx.clone());
        let ctx = slew_bus::dds::context(&cfg).unwrap();
        rt.spawn(async move { slew_bus::recorder::run(cfg, &ctx, out, stop, Some(ready_tx)).await })
    };
    rt.block_on(ready_rx).unwrap();
    Bench {
        rec,
        cfg,
        rt,
        stop_tx,
        stop_rx,
        recorder,
    }
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn republished_demo_is_recorded_again_byte_for_byte() {
    let out = std::env::temp_dir().join(format!("slew-recording-rt-{}.mcap", std::process::id()));
    let Bench {
        rec,
        cfg,
        rt,
        stop_tx,
        recorder: task,
        ..
    } = bench(&out);
    let rate = 2.0;
    let pacing = Pacing {
        rate,
        ..Default::default()
    };
    // every topic waits for its one reader, the recorder; at 2x the recorded rate the
    // recording's keep-last 8 would leave a reliable writer 8 ms of history to repair from on
    // a loaded machine: the live config's 5000
    let r = slew_bus::republish::Republish {
        wait_s: 30.0,
        wait_subscriptions: 1,
        qos_depth: Some(5000),
        ..slew_bus::republish::Republish::new(&pacing)
    };
    let rep = slew_bus::republish::republish(&rec, &cfg, &r).unwrap();
    assert_eq!(rep.publish_failures, 0);
    std::thread::sleep(std::time::Duration::from_millis(500));
    stop_tx.send(true).unwrap();
    let summary = rt.block_on(task).unwrap().unwrap();
    drop(rt);
    // The shipped recording predates the Solution message's polynomial pieces: its solutions,
    // replayed as recorded (bytes of the old layout), are refused by the current recorder's
    // reader, like any peer of a newer interface would refuse them. It also predates Play's
    // per-joint fields: the recorder takes an old-layout Play as a Play without joints (the
    // decoding of slew_msgs::Play) and records it in the current layout, so those messages are
    // equal as Plays, not as bytes. Every other topic makes the round trip byte for byte.
    let old_layout = "/slew/solutions";
    let solutions = rec.topic_messages(old_layout).count() as u64;
    assert_eq!(summary.total(), rec.messages.len() as u64 - solutions);
    assert_eq!(summary.messages.get(old_layout), Some(&0));

    let again = Recording::read(&out).unwrap();
    let by_topic = |r: &Recording| {
        let mut m: BTreeMap<String, Vec<(u64, u64, Vec<u8>)>> = BTreeMap::new();
        let mut msgs: Vec<_> = r.messages.iter().collect();
        msgs.sort_by_key(|m| m.log_time);
        for x in msgs {
            let topic = r.channels[&x.channel_id].topic.clone();
            if topic == old_layout {
                continue;
            }
            m.entry(topic)
                .or_default()
                .push((x.log_time, x.publish_time, x.data.clone()));
        }
        m
    };
    let (a, b) = (by_topic(&rec), by_topic(&again));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    let mut diffs = Vec::new();
    // (original log time, new publish time) of every message, for the order across topics
    let mut pairs: Vec<(u64, u64)> = Vec::new();
    for (topic, xs) in &a {
        let ys = &b[topic];
        assert_eq!(xs.len(), ys.len(), "{topic}");
        for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
            if topic == "/slew/play" && x.2 != y.2 {
                let (px, py) = (
                    cdr::decode::<Play>(&x.2).unwrap(),
                    cdr::decode::<Play>(&y.2).unwrap(),
                );
                assert_eq!(px, py, "{topic} message {i} differs");
                assert!(py.joints.is_empty() && y.2.len() > x.2.len());
            } else {
                assert_eq!(x.2, y.2, "{topic} message {i} differs");
            }
            pairs.push((x.0, y.1));
            let dx = (x.0 - xs[0].0) as f64 / rate;
            let dy = (y.0 - ys[0].0) as f64;
            diffs.push((dx - dy).abs() / 1e6);
        }
    }
    slew_recording::stats::sort(&mut diffs);
    let p99 = slew_recording::stats::percentile(&diffs, 99.0).expect("messages");
    eprintln!(
        "round trip: {} messages, timing |error| p99 {p99:.3} ms, max {:.3} ms; replay lateness p99 {:?} us",
        diffs.len(),
        diffs.last().unwrap(),
        rep.lateness_us.p99
    );
    assert!(p99 < TIMING_TOLERANCE_MS, "timing p99 {p99} ms");
    // Across topics: in the original's log-time order, the replayer's source timestamps never
    // go back (messages with the same original log time may go out in either order).
    pairs.sort_unstable();
    let (mut latest_before, mut group_max, mut group_t) = (0u64, 0u64, None);
    let mut inversions = 0usize;
    for &(t_orig, t_new) in &pairs {
        if group_t != Some(t_orig) {
            latest_before = latest_before.max(group_max);
            group_t = Some(t_orig);
        }
        group_max = group_max.max(t_new);
        inversions += usize::from(t_new < latest_before);
    }
    eprintln!(
        "order across topics: {} messages, {inversions} published before a message recorded earlier",
        pairs.len()
    );
    assert_eq!(inversions, 0);
    let _ = std::fs::remove_file(&out);
}

/// The joint states of a recording in publish order (DDS sequence number).
fn joint_states(r: &Recording, topic: &str) -> Vec<JointState> {
    let mut m: Vec<_> = r.topic_messages(topic).collect();
    m.sort_by_key(|m| m.sequence);
    m.iter()
        .map(|m| cdr::decode::<JointState>(&m.data).expect("JointState"))
        .collect()
}

/// Bitwise equality of what the plant computed (not the wall-clock header stamp).
fn same_state(a: &JointState, b: &JointState) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    a.name == b.name
        && bits(&a.position) == bits(&b.position)
        && bits(&a.velocity) == bits(&b.velocity)
        && a.effort.is_empty() == b.effort.is_empty()
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn replayed_setpoints_into_a_fresh_plant_reproduce_the_joint_states() {
    let out =
        std::env::temp_dir().join(format!("slew-recording-plant-{}.mcap", std::process::id()));
    let Bench {
        rec,
        cfg,
        rt,
        stop_tx,
        stop_rx,
        recorder: rec_task,
    } = bench(&out);
    assert_eq!(
        cfg.plant.clock,
        slew_bus::config::PlantClock::Setpoints,
        "reproduction needs the setpoint-clocked plant"
    );
    let topics = &cfg.topics;
    let commands = rec.topic_messages(&topics.commands).count();
    let recorded = joint_states(&rec, &topics.joint_states);
    assert!(
        commands > 1000 && recorded.len() > 1000,
        "{commands} / {}",
        recorded.len()
    );
    let plant_task = {
        let cfg = cfg.clone();
        let ctx = slew_bus::dds::context(&cfg).unwrap();
        rt.spawn(async move { slew_bus::plant::run(cfg, &ctx, stop_rx).await })
    };
    // the replayer starts once the fresh plant and the recorder have matched its setpoints
    // (at most 30 s); at the recorded rate, the setpoint QoS (reliable, the scenario's keep-last depth) leaves a
    // lagging plant the slack it has on the live bus
    let pacing = Pacing {
        rate: 1.0,
        ..Default::default()
    };
    let r = slew_bus::republish::Republish {
        topics: std::slice::from_ref(&topics.commands),
        wait_s: 30.0,
        wait_subscriptions: 2,
        ..slew_bus::republish::Republish::new(&pacing)
    };
    let rep = slew_bus::republish::republish(&rec, &cfg, &r).unwrap();
    assert_eq!(rep.publish_failures, 0);
    assert_eq!(rep.messages, commands as u64);
    std::thread::sleep(std::time::Duration::from_millis(500));
    stop_tx.send(true).unwrap();
    let plant = rt.block_on(plant_task).unwrap().unwrap();
    rt.block_on(rec_task).unwrap().unwrap();
    drop(rt);

    // the fresh plant got every replayed setpoint and answered each with one state
    assert_eq!(
        plant.setpoints, commands as u64,
        "setpoints lost on the way to the plant"
    );
    assert_eq!(plant.rejected, 0);
    assert_eq!(plant.hold_ticks, 0);
    let fresh = joint_states(&Recording::read(&out).unwrap(), &topics.joint_states);
    assert_eq!(
        fresh.len(),
        commands,
        "joint states lost on the way to the recorder"
    );
    // the live run's recorder may have stopped before the plant's last few states
    assert!(
        recorded.len() <= fresh.len() && recorded.len() + 5 >= fresh.len(),
        "recorded {} joint states for {commands} setpoints",
        recorded.len()
    );
    let differing: Vec<usize> = (0..recorded.len())
        .filter(|&i| !same_state(&recorded[i], &fresh[i]))
        .collect();
    if let Some(&i) = differing.first() {
        panic!(
            "{} of {} joint states differ; first at {i}: recorded {:?} / {:?}, reproduced {:?} / {:?}",
            differing.len(),
            recorded.len(),
            recorded[i].position,
            recorded[i].velocity,
            fresh[i].position,
            fresh[i].velocity
        );
    }
    let moving = recorded
        .windows(2)
        .filter(|w| w[0].position != w[1].position)
        .count();
    eprintln!(
        "plant reproduction: {} of {} joint states bit-identical ({moving} changes of position), replay lateness p99 {:?} us",
        recorded.len(),
        fresh.len(),
        rep.lateness_us.p99
    );
    let _ = std::fs::remove_file(&out);
}

/// `slew replay --wait-matching-subscriptions N` with no reader on the bus fails when `--wait`
/// runs out, naming the topic and the counts, and replays nothing (exit 1, not a bad option).
#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn replay_waiting_for_subscriptions_that_never_match_fails() {
    let out = std::process::Command::new(crate::common::slew_bin())
        .args([
            "replay",
            "recordings/mace-demo.mcap",
            "--topics",
            "/gimbal/commands",
        ])
        .args(["--wait", "2", "--wait-matching-subscriptions", "1"])
        .current_dir(crate::common::repo())
        .env("RUST_LOG", crate::common::QUIET_LOG)
        .output()
        .expect("run slew replay");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/gimbal/commands has 0 matched subscription(s) after 2 s, waiting for 1"),
        "{err}"
    );
    assert!(err.contains("nothing was replayed"), "{err}");
}
