//! Live shaping through the bus (issue 10): `slew shape`, `slew plant` and `slew record` as
//! separate processes; this test publishes raw targets on `/gimbal/targets`: a step, a burst of
//! 20 within a millisecond, a "joystick" at irregular 1-40 ms intervals, a NaN target and one
//! of the wrong length, then a final hold.
//!
//! Asserted, from the recording: every setpoint is stamped on the 500 Hz grid with no tick
//! missing; no value is non-finite; every recorded setpoint array is **bit for bit** the
//! offline filter bank ([`slew_bus::shape::FilterBank`], the shapers of the config) applied to
//! a zero-order hold of the valid targets in the order they were published (at each tick the
//! held input is the previous one or a later target: matched exactly, so the bursty, irregular
//! stream changed nothing but which tick a target landed on); the pass-through joint carries
//! the targets unchanged; the output ends settled exactly on the last target; the two bad
//! targets were rejected (the node's summary) and never streamed. The node's lateness and the
//! targets' transport are printed, not asserted.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`.

use std::time::Duration;

use slew_bus::config::BusConfig;
use slew_bus::shape::{held_targets, FilterBank};
use slew_bus::{dds, demo};
use slew_msgs::Float64MultiArray;
use slew_recording::read::Recording;

use crate::common;
use common::{config_path, out_dir, rt, Nodes};

/// The targets, in publishing order, with the pause after each (ms; fractions: a burst).
fn targets() -> Vec<(Vec<f64>, f64)> {
    let mut t = vec![(vec![0.0175, 0.005], 1500.0)];
    // a burst: 20 targets back to back
    for i in 0..20 {
        t.push((vec![0.0175 - 0.0005 * f64::from(i), 0.005], 0.0));
    }
    t.push((vec![0.008, 0.006], 300.0));
    // a joystick: irregular intervals 1..40 ms (a fixed pseudo-random sequence)
    let mut s: u64 = 12345;
    for i in 0..60 {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let pause = 1.0 + (s >> 33) as f64 / (1u64 << 31) as f64 * 39.0;
        let x = 0.01 * (f64::from(i) * 0.2).sin();
        t.push((vec![x, -x / 2.0], pause));
    }
    t.push((vec![0.02, -0.01], 2500.0));
    t
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn shaped_stream_is_the_offline_filter_of_the_targets() {
    let dir = out_dir("slew-shape-tests");
    let out = dir.join("shape.mcap");
    let _ = std::fs::remove_file(&out);
    let shape_log = dir.join("shape.log");
    let c = BusConfig::load(&config_path()).unwrap();
    let (cp, os) = (
        config_path().display().to_string(),
        out.display().to_string(),
    );
    let mut nodes = Nodes::start_logged(&[
        (
            &["record", "--config", &cp, "--out", &os],
            common::QUIET_LOG,
            None,
        ),
        (&["plant", "--config", &cp], common::QUIET_LOG, None),
        (
            &["shape", "--config", &cp],
            "info,rustdds=off,ros2_client=error",
            Some(&shape_log),
        ),
    ]);
    let valid: Vec<Vec<f64>> = targets().into_iter().map(|t| t.0).collect();
    rt().block_on(async {
        let ctx = dds::context(&c).unwrap();
        let mut node = dds::node(&ctx, "targets").unwrap();
        let mut publ = dds::stamped_publisher::<Float64MultiArray>(
            &ctx,
            &mut node,
            &c.topics.targets,
            &c.qos.targets,
        )
        .unwrap();
        dds::spawn_spinner(&mut node).unwrap();
        let t = std::time::Instant::now();
        while publ.subscription_count() < 2 {
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "shape and recorder never matched"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // the stream has started (the shape node waits for its own subscribers first)
        tokio::time::sleep(Duration::from_secs(2)).await;
        let send = |v: Vec<f64>| {
            publ.publish_at(
                Float64MultiArray {
                    data: v,
                    ..Default::default()
                },
                slew_msgs::system_now_ns(),
            )
            .expect("target published")
        };
        for (i, (v, pause)) in targets().into_iter().enumerate() {
            send(v);
            if i == 40 {
                // two bad targets in the middle of the joystick: rejected, never streamed
                send(vec![f64::NAN, 0.0]);
                send(vec![0.01]);
            }
            if pause > 0.0 {
                tokio::time::sleep(Duration::from_secs_f64(pause / 1e3)).await;
            }
        }
        // the last targets acknowledged by both readers before the writer is dropped
        assert!(
            tokio::task::block_in_place(|| publ.flush(Duration::from_secs(10))),
            "targets not acknowledged"
        );
    });
    common::recorder_caught_up(&c);
    common::assert_clean_exit(&nodes.stop());
    let log = std::fs::read_to_string(&shape_log).unwrap();
    let summary = log
        .lines()
        .find(|l| l.starts_with("shape:"))
        .expect("shape summary");
    eprintln!("{summary}");
    assert!(summary.contains("2 rejected"), "{summary}");
    assert!(log.contains("target rejected: value 0 is NaN"), "{log}");
    assert!(
        log.contains("target rejected: 1 values, expected 2"),
        "{log}"
    );

    let rec = Recording::read(&out).unwrap();
    let d = slew_recording::analysis::decode(&rec, &demo::analyze_options(&c).unwrap());
    let sp = &d.setpoint_arrays;
    let ticks: usize = summary
        .strip_prefix("shape: ")
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("the tick count of the summary");
    assert!(ticks > 2000, "{summary}");
    assert_eq!(sp.len(), ticks, "every tick the node sent is recorded");
    let dt_ns = (1e9 / c.shape.rate_hz).round() as u64;
    for w in sp.windows(2) {
        assert_eq!(
            w[1].0.t_ns - w[0].0.t_ns,
            dt_ns,
            "stamps on the grid, none missing"
        );
    }
    assert!(sp.iter().all(|(_, v)| v.iter().all(|x| x.is_finite())));

    // replay the held input offline: at each tick the previous input or a later target
    let shapers = c
        .shape
        .shapers(&c.joints, &c.design_model().unwrap())
        .unwrap();
    let initial = sp[0].1.clone();
    let bank =
        FilterBank::new(&shapers, dt_ns as f64 / 1e9, c.shape.delay.mode(), &initial).unwrap();
    let arrays: Vec<Vec<f64>> = sp.iter().map(|(_, y)| y.clone()).collect();
    let per_tick = held_targets(&bank, &initial, &valid, &arrays).unwrap_or_else(|k| {
        panic!(
            "tick {k}: {:?} is no offline output of the held targets",
            arrays[k]
        )
    });
    let held = *per_tick.last().unwrap();
    let landed: Vec<_> = per_tick
        .windows(2)
        .filter(|w| w[0] != w[1])
        .map(|w| w[1])
        .collect();
    let last = valid.len() - 1;
    assert_eq!(held, Some(last), "the last target reached the stream");
    assert_eq!(
        sp.last().unwrap().1,
        valid[last],
        "settled exactly on the last target"
    );
    let skipped = valid.len() - landed.len();
    eprintln!(
        "{} setpoints = offline filter bit for bit; {} of {} targets landed on a tick ({skipped} superseded within a tick: the burst); shaper delay {:.3} s",
        sp.len(),
        landed.len(),
        valid.len(),
        bank.delay()
    );
    let lat: Vec<f64> = d
        .setpoint_arrays
        .iter()
        .map(|(s, _)| (s.log_ns as f64 - s.t_ns as f64) / 1e3)
        .collect();
    let q = slew_recording::stats::Quantiles::of(lat);
    eprintln!(
        "tick to recorder: p50 {:?} us, p99 {:?} us, max {:?} us",
        q.p50, q.p99, q.max
    );
}
