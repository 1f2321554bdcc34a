//! Round trip over the real bus (feature `bus`): the shipped demo recording is republished at
//! 2x by [`slew_replay::bus::republish`] and recorded again by slew-bus's recorder node in the
//! same process; the second file holds the same messages, byte for byte, in the same order per
//! topic, with timing within [`TIMING_TOLERANCE_MS`].
//!
//! It uses DDS, so it runs only when `SLEW_REPLAY_BUS_TEST=1`, and only inside a private
//! network namespace:
//!
//! ```sh
//! cargo test -p slew-replay --features bus --test bus_roundtrip --no-run
//! unshare --net sh -c 'ip link set lo up; ip link set lo multicast on; \
//!   SLEW_REPLAY_BUS_TEST=1 cargo test --offline -p slew-replay --features bus --test bus_roundtrip'
//! ```
#![cfg(feature = "bus")]

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use slew_replay::pacing::Pacing;
use slew_replay::read::Recording;

/// Relative timing (log time since the first message of the topic, scaled by the rate) of the
/// re-recorded messages vs the original: p99 of the absolute difference.
const TIMING_TOLERANCE_MS: f64 = 20.0;

#[test]
fn republished_demo_is_recorded_again_byte_for_byte() {
    if std::env::var("SLEW_REPLAY_BUS_TEST").as_deref() != Ok("1") {
        eprintln!("skipped: set SLEW_REPLAY_BUS_TEST=1 inside `unshare --net` to run");
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let src = root.join("recordings/mace-demo.mcap");
    let cfg = Arc::new(slew_bus::config::BusConfig::load(&root.join("config/mace.toml")).unwrap());
    let rec = Recording::read(&src).unwrap();
    let out = std::env::temp_dir().join(format!("slew-replay-rt-{}.mcap", std::process::id()));

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let task = {
        let (cfg, out) = (cfg.clone(), out.clone());
        let ctx = slew_bus::dds::context(&cfg).unwrap();
        rt.spawn(
            async move { slew_bus::record::run(cfg, &ctx, out, stop_rx, Some(ready_tx)).await },
        )
    };
    rt.block_on(ready_rx).unwrap();
    let rate = 2.0;
    let pacing = Pacing {
        rate,
        ..Default::default()
    };
    let rep = slew_replay::bus::republish(&rec, &[], &pacing, &cfg, false, 2.0).unwrap();
    assert_eq!(rep.publish_failures, 0);
    std::thread::sleep(std::time::Duration::from_millis(500));
    stop_tx.send(true).unwrap();
    let summary = rt.block_on(task).unwrap().unwrap();
    drop(rt);
    assert_eq!(summary.total(), rec.messages.len() as u64);

    let again = Recording::read(&out).unwrap();
    let by_topic = |r: &Recording| {
        let mut m: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
        let mut msgs: Vec<_> = r.messages.iter().collect();
        msgs.sort_by_key(|m| m.log_time);
        for x in msgs {
            let topic = r.channels[&x.channel_id].topic.clone();
            m.entry(topic)
                .or_default()
                .push((x.log_time, x.data.clone()));
        }
        m
    };
    let (a, b) = (by_topic(&rec), by_topic(&again));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    let mut diffs = Vec::new();
    for (topic, xs) in &a {
        let ys = &b[topic];
        assert_eq!(xs.len(), ys.len(), "{topic}");
        for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
            assert_eq!(x.1, y.1, "{topic} message {i} differs");
            let dx = (x.0 - xs[0].0) as f64 / rate;
            let dy = (y.0 - ys[0].0) as f64;
            diffs.push((dx - dy).abs() / 1e6);
        }
    }
    diffs.sort_by(f64::total_cmp);
    let p99 = diffs[(diffs.len() * 99 / 100).min(diffs.len() - 1)];
    eprintln!(
        "round trip: {} messages, timing |error| p99 {p99:.3} ms, max {:.3} ms; replay lateness p99 {:?} us",
        diffs.len(),
        diffs.last().unwrap(),
        rep.lateness_us.p99
    );
    assert!(p99 < TIMING_TOLERANCE_MS, "timing p99 {p99} ms");
    let _ = std::fs::remove_file(&out);
}
