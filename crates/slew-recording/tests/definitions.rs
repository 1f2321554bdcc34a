//! Each figure of the analysis against its documented definition (`slew_recording::analysis`
//! and its modules), on small synthetic recordings whose every message is chosen by hand.

mod common;

use common::{tmp, Layout, Synth, DT_NS, T0};
use slew_msgs::{PlaybackStatus, Solution, Time};
use slew_recording::analysis::{analyze, Analysis, AnalyzeOptions};
use slew_recording::read::Recording;
use slew_recording::stats::percentile;

const US: u64 = 1_000;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn status(id: &str, state: u8, start_ns: u64, stamp_ns: u64, sent: u64) -> PlaybackStatus {
    PlaybackStatus {
        stamp: Time::from_nanos(stamp_ns),
        command_id: id.into(),
        state,
        ticks_sent: sent,
        start_time: Time::from_nanos(start_ns),
        ..Default::default()
    }
}

/// A recorded solution: its id, method, final value and t_n (s); no command arrays.
fn solution(id: &str, method: &str, final_value: f64, arrival_time: f64) -> Solution {
    Solution {
        command_id: id.into(),
        method: method.into(),
        final_value,
        arrival_time,
        ..Default::default()
    }
}

fn read(path: &std::path::Path, o: &AnalyzeOptions) -> Analysis {
    let rec = Recording::read(path).unwrap();
    assert!(rec.integrity.is_intact(), "{}", rec.integrity.describe());
    analyze(&rec, "synthetic", o)
}

/// The analysis (default options) of the synthetic recording `name` (in the test directory)
/// that `write` fills, laid out as `layout`.
fn synthesised(name: &str, layout: &Layout, write: impl FnOnce(&mut Synth)) -> Analysis {
    let path = tmp(name);
    let mut w = Synth::create(&path, layout);
    write(&mut w);
    w.finish();
    read(&path, &AnalyzeOptions::default())
}

/// The hand-made move of [`every_figure_of_a_status_move`]: tick k at T0 + k DT, t = 0 at
/// tick 50 (`K0`), played until tick 150.
const K0: u64 = 50;
const K_END: u64 = 150;
const TICKS: u64 = 161;
/// Ticks whose setpoint (120) or joint state (130) never reached the recorder.
const LOST_SETPOINT: u64 = 120;
const LOST_STATE: u64 = 130;
/// The tick published 600 us after its deadline.
const LATE_TICK: u64 = 140;

/// The measured position at tick k: 0.2 until tick 48, 0 at tick 49 (the last before t = 0),
/// a ramp of 1/32 per tick from tick 50 reaching the target 1.0 at tick 82, where it
/// overshoots to 1.03; 1.015 at tick 90 and 1.025 at tick 100, else 1.0.
fn position(k: u64) -> f64 {
    match k {
        0..=48 => 0.2,
        49 => 0.0,
        82 => 1.03,
        90 => 1.015,
        100 => 1.025,
        _ => ((k - K0) as f64 / 32.0).min(1.0),
    }
}

/// The setpoint at tick k: 0 before t = 0, 0.1 (k - 49) up to tick 54 (0.5), then 0.5.
fn setpoint(k: u64) -> f64 {
    if k < K0 {
        0.0
    } else {
        (0.1 * (k - 49) as f64).min(0.5)
    }
}

fn write_status_move(path: &std::path::Path) {
    let t0 = T0 + K0 * DT_NS;
    let stamp = T0 + K_END * DT_NS;
    let mut w = Synth::create(path, &Layout::default());
    w.solution(
        T0,
        T0 + 100 * US,
        &solution("m-1", "time_optimal", 0.5, 0.064),
    );
    for k in 0..TICKS {
        let tk = T0 + k * DT_NS;
        if k != LOST_STATE {
            w.state(tk + 100 * US, tk + 400 * US, &[position(k), 0.25]);
        }
        let late = if k == LATE_TICK { 600 * US } else { 0 };
        if k != LOST_SETPOINT {
            let p = tk + 20 * US + late;
            w.setpoint_seq(Some(k as u32 + 1), p, p + 150 * US, &[setpoint(k), 0.25]);
        }
        if k == K0 {
            let s = status("m-1", PlaybackStatus::STATE_PLAYING, t0, tk, 0);
            w.status(tk + 50 * US, tk + 200 * US, &s);
        }
        if k == K_END {
            let mut s = status("m-1", PlaybackStatus::STATE_DONE, t0, stamp, 100);
            (s.ticks_late, s.ticks_skipped, s.ticks_failed) = (2, 1, 0);
            s.max_lateness_us = 612.5;
            w.status(stamp, stamp + 200 * US, &s);
        }
    }
    w.finish();
}

#[test]
fn every_figure_of_a_status_move() {
    let path = tmp("def-status-move.mcap");
    write_status_move(&path);
    let o = AnalyzeOptions {
        dc_gain: 2.0,
        ..Default::default()
    };
    let a = read(&path, &o);
    assert_eq!(a.moves.len(), 1, "{}", a.to_text());
    let m = &a.moves[0];
    let t0 = T0 + K0 * DT_NS;
    assert_eq!(m.source, "status");
    assert_eq!(m.start_ns, t0);
    assert_eq!(
        (
            m.command_id.as_deref(),
            m.kind.as_deref(),
            m.state.as_deref()
        ),
        (Some("m-1"), Some("time_optimal"), Some("done"))
    );
    // the window runs to the last message: the last joint state is tick 160
    assert!(close(m.window_s, (TICKS - 1 - K0) as f64 * 0.002 + 100e-6));

    // response (metrics.rs): times of the states are tick + 0.1 ms after t = 0
    let r = &m.response;
    let at = |ticks: f64| ticks * 0.002 + 100e-6;
    assert_eq!(r.initial_position, Some(0.0), "the last state before t = 0");
    assert_eq!(
        r.target,
        Some(1.0),
        "y0 + dc_gain final_value = 0 + 2 x 0.5"
    );
    assert_eq!(r.move_size, Some(1.0));
    // 0.1 between ramp samples 3 (0.09375) and 4 (0.125): 3.2 ticks; 0.9 at 28.8 ticks
    assert!(close(r.t10_s.unwrap(), at(3.2)), "{:?}", r.t10_s);
    assert!(close(r.t90_s.unwrap(), at(28.8)), "{:?}", r.t90_s);
    assert!(close(r.rise_time_s.unwrap(), 25.6 * 0.002));
    // 2 %: the last sample outside is tick 100 (1.025), so settled from tick 101
    assert!(close(r.settling_time_2pct_s.unwrap(), at(51.0)));
    // 5 %: the ramp is inside from tick 81 (0.96875); the 1.03 overshoot stays inside
    assert!(close(r.settling_time_5pct_s.unwrap(), at(31.0)));
    // the last setpoint change is tick 54's (to 0.5), published 20 us after its tick
    assert!(close(r.command_end_s.unwrap(), 4.0 * 0.002 + 20e-6));
    assert_eq!(r.arrival_time_s, Some(0.064));
    // peak residual from t_n + one period = 66 ms: tick 83 on, so the 1.03 of tick 82 is
    // not counted and the peak is tick 100's 0.025
    assert!(close(r.peak_residual.unwrap(), 0.025));
    assert!(close(r.peak_residual_pct.unwrap(), 2.5));
    // overshoot over the whole window: tick 82
    assert!(close(r.overshoot_pct.unwrap(), 3.0));

    // the move's own setpoints (timing.rs): ticks 50..=149 without the lost 120
    let s = &m.stream;
    assert_eq!(s.setpoints_recorded, 99);
    assert_eq!(s.ticks_sent, Some(100));
    assert_eq!(s.setpoints_lost, Some(1));
    assert_eq!(
        (s.ticks_late_reported, s.ticks_skipped_reported),
        (Some(2), Some(1))
    );
    assert_eq!(s.max_lateness_us_reported, Some(612.5));
    assert_eq!((s.sequence_missing, s.sequence_out_of_order), (1, 0));
    assert_eq!(s.states_recorded, TICKS - K0 - 1, "states in the window");
    // 98 intervals: 95 on time, 2 x 600 us around the late tick, one of 4 ms (2000 us)
    let p = &s.period_error_us;
    assert_eq!(p.n, 98);
    assert!(close(p.p50.unwrap(), 0.0));
    assert!(
        close(p.p99.unwrap(), 2000.0),
        "rank ceil(0.99 x 98) = 98: the max"
    );
    // end-to-end: 380 us (state 80 us after the setpoint, logged 300 us after that); the late
    // tick is answered by the next state: 2000 + 400 - 620 us; tick 130 has no state within a
    // period (its state was lost) and is not counted
    let l = &s.end_to_end_latency_us;
    assert_eq!(l.n, 98);
    assert!(close(l.p50.unwrap(), 380.0));
    assert!(close(l.p99.unwrap(), 1780.0));
    assert_eq!(l.max, l.p99);

    // the setpoint stream: two runs (split at the move's start), one gap of one period, one
    // late tick (received 600 + 150 us after its slot > 500 us; the others 150 us after)
    let t = a.setpoints.as_ref().unwrap();
    assert_eq!(t.runs, 2);
    assert_eq!(t.intervals, 158);
    assert_eq!((t.gaps, t.gap_periods, t.late_ticks), (1, 1, 1));
    assert!(close(t.period_error_us.max.unwrap(), 2000.0));
    assert!(close(t.lateness_us.max.unwrap(), 750.0));
    assert!(close(t.lateness_us.p50.unwrap(), 150.0));
    // per topic: one hop log - publish = 150 us; sequence 121 missing
    let cmd = a
        .topics
        .iter()
        .find(|t| t.topic == "/gimbal/commands")
        .unwrap();
    assert_eq!(cmd.messages, TICKS - 1);
    assert_eq!(cmd.sequence_missing, 1);
    assert!(close(cmd.latency_us.p99.unwrap(), 150.0));

    // the JSON keeps the keys other tools read, flat in each move
    let j = serde_json::to_value(&a).unwrap();
    let jm = &j["moves"][0];
    for key in [
        "index",
        "kind",
        "state",
        "setpoints_lost",
        "command_end_s",
        "arrival_time_s",
        "peak_residual_pct",
        "settling_time_2pct_s",
        "ticks_sent",
        "ticks_late_reported",
        "states_recorded",
        "end_to_end_latency_us",
    ] {
        assert!(!jm[key].is_null(), "moves[0].{key} missing in {jm}");
    }
    assert_eq!(jm["end_to_end_latency_us"]["p99"], 1780.0);
}

#[test]
fn percentiles_are_nearest_rank_everywhere() {
    let path = tmp("def-percentiles.mcap");
    write_status_move(&path);
    let a = read(&path, &AnalyzeOptions::default());
    let m = &a.moves[0];
    // recompute the own-setpoint latencies by hand and take the one percentile of them
    let mut lat: Vec<f64> = (K0..K_END)
        .filter(|&k| k != LOST_SETPOINT && k != LOST_STATE)
        .map(|k| if k == LATE_TICK { 1780.0 } else { 380.0 })
        .collect();
    slew_recording::stats::sort(&mut lat);
    let q = &m.stream.end_to_end_latency_us;
    assert_eq!(q.p50, percentile(&lat, 50.0));
    assert_eq!(q.p99, percentile(&lat, 99.0));
    assert_eq!(q.n, lat.len());
}

#[test]
fn tick_zero_published_early_counts_and_log_times_stand_in_for_publish_times() {
    // no publish times at all (publish_time = 0, as rosbag2 writes): the event time is the
    // log time. Tick 0 of the play is logged 0.9 ms before t = 0: one of its own setpoints
    // (from t = 0 - period/2); the tick before (2.9 ms before) is not.
    let t0 = T0 + 10 * DT_NS;
    let a = synthesised("def-early-tick.mcap", &Layout::default(), |w| {
        for k in 0..40u64 {
            let tk = T0 + k * DT_NS - 900 * US; // every setpoint 0.9 ms before its tick
            let u = if k >= 10 { 1.0 } else { 0.0 };
            w.setpoint(0, tk, &[u]);
            w.state(0, tk + 150 * US, &[if k >= 11 { 1.0 } else { 0.0 }]);
        }
        w.status(
            0,
            t0 + 30 * DT_NS,
            &status("e-1", PlaybackStatus::STATE_DONE, t0, t0 + 20 * DT_NS, 21),
        );
    });
    let m = &a.moves[0];
    // ticks 10..=30: the last one at t0 + 20 DT - 0.9 ms <= the status stamp t0 + 20 DT
    assert_eq!(m.stream.setpoints_recorded, 21);
    assert_eq!(m.stream.setpoints_lost, Some(0));
    // the step is seen at tick 10 (0.9 ms before t = 0), so the command ends at -0.9 ms
    assert!(close(m.response.command_end_s.unwrap(), -0.0009));
    // latency from log time to log time: 150 us
    let l = &m.stream.end_to_end_latency_us;
    assert_eq!(l.n, 21);
    assert!(close(l.p50.unwrap(), 150.0));
    // one-hop latency needs a publish time: none here
    assert!(a.topics.iter().all(|t| t.latency_us.n == 0));
}

#[test]
fn setpoint_moves_without_status() {
    // two steps on the setpoints, 1 s apart, no status and no solution: moves from the
    // setpoints (quiet_s = 0.5 s), target = y0 + dc_gain (u_f - u_prev), t_n = command end
    let u = |k: u64| match k {
        0..=99 => 0.0,
        100..=101 => 0.5,
        102..=599 => 1.0,
        _ => -1.0,
    };
    let a = synthesised(
        "def-setpoint-moves.mcap",
        &Layout {
            with_status: false,
            ..Default::default()
        },
        |w| {
            for k in 0..900u64 {
                let tk = T0 + k * DT_NS;
                w.setpoint(tk, tk + 100 * US, &[u(k)]);
                // a plant that follows one tick later, ringing 0.1 at tick 110 (after the move)
                let y = if k == 110 {
                    1.1
                } else {
                    u(k.saturating_sub(1))
                };
                w.state(tk + 50 * US, tk + 200 * US, &[y]);
            }
        },
    );
    assert_eq!(a.moves.len(), 2, "{}", a.to_text());
    let (m0, m1) = (&a.moves[0], &a.moves[1]);
    assert_eq!(m0.source, "setpoints");
    assert_eq!(
        m0.start_ns,
        T0 + 100 * DT_NS,
        "t = 0 at the first changed setpoint"
    );
    assert_eq!(m1.start_ns, T0 + 600 * DT_NS);
    assert_eq!(
        m0.stream.setpoints_recorded, 500,
        "own setpoints: up to the next t = 0"
    );
    assert_eq!(m0.stream.setpoints_lost, None);
    let r = &m0.response;
    assert_eq!((r.target, r.move_size), (Some(1.0), Some(1.0)));
    assert!(close(r.command_end_s.unwrap(), 0.004), "tick 102");
    // t_n = command end: residual from 6 ms on, i.e. tick 103 on: the 0.1 of tick 110
    assert!(close(r.peak_residual.unwrap(), 0.1));
    assert!(close(r.overshoot_pct.unwrap(), 10.0));
    let r1 = &m1.response;
    assert_eq!((r1.target, r1.move_size), (Some(-1.0), Some(-2.0)));
    // the last move's last state is at the target: settled; a band nobody reaches: null
    assert!(r1.settling_time_2pct_s.is_some());
    assert!(close(r1.overshoot_pct.unwrap(), 0.0));
}

#[test]
fn settling_is_null_when_the_window_ends_outside_the_band() {
    let t0 = T0 + 5 * DT_NS;
    let a = synthesised("def-unsettled.mcap", &Layout::default(), |w| {
        for k in 0..50u64 {
            let tk = T0 + k * DT_NS;
            w.setpoint(tk, tk, &[if k >= 5 { 1.0 } else { 0.0 }]);
            // still 10 % short at the end of the recording
            let y = if k > 5 { 0.9 } else { 0.0 };
            w.state(tk + 10 * US, tk + 10 * US, &[y]);
        }
        w.status(
            T0 + 49 * DT_NS,
            T0 + 49 * DT_NS,
            &status(
                "u-1",
                PlaybackStatus::STATE_ABORTED,
                t0,
                T0 + 49 * DT_NS,
                45,
            ),
        );
    });
    let r = &a.moves[0].response;
    assert_eq!(a.moves[0].state.as_deref(), Some("aborted"));
    assert_eq!(r.settling_time_2pct_s, None);
    assert_eq!(r.settling_time_5pct_s, None);
    // no solution recorded: t_n is the command end (tick 5, at t = 0)
    assert_eq!(r.arrival_time_s, None);
    assert!(close(r.command_end_s.unwrap(), 0.0));
    assert!(close(r.peak_residual.unwrap(), 0.1));
}

#[test]
fn states_and_setpoints_are_aligned_by_their_stamps_not_by_when_they_travelled() {
    // tick-stamped setpoints (publish_time = the tick) and states stamped with their tick
    // (header.stamp), a step at tick 10 answered one tick later. Once everything on time;
    // once with the states published and received late by up to 2.5 ms and the setpoints
    // received late by up to 1.9 ms: every plant and command figure is the same, only the
    // transport timing differs.
    let t0 = T0 + 10 * DT_NS;
    let y = |k: u64| match k {
        0..=10 => 0.0,
        11 => 0.5,
        12 => 1.2, // overshoot before t_n + one period: not residual
        13 => 0.95,
        14 => 1.01,
        _ => 1.0,
    };
    let run = |name: &str, late: &dyn Fn(u64) -> u64| {
        synthesised(name, &Layout::default(), |w| {
            for k in 0..60u64 {
                let tk = T0 + k * DT_NS;
                let u = if k >= 10 { 1.0 } else { 0.0 };
                w.setpoint(tk, tk + 100 * US + late(k) * 3 / 4, &[u]);
                let sent = tk + 150 * US + late(k);
                w.state_stamped(tk, sent, sent + 100 * US, &[y(k)]);
            }
            w.solution(T0, T0, &solution("s-1", "step", 1.0, 0.004));
            w.status(
                t0 + 40 * DT_NS,
                t0 + 40 * DT_NS,
                &status("s-1", PlaybackStatus::STATE_DONE, t0, t0 + 40 * DT_NS, 41),
            );
        })
    };
    let quiet = run("def-stamps-quiet.mcap", &|_| 0);
    let loaded = run("def-stamps-loaded.mcap", &|k| (k * 7919 % 13) * 200 * US);
    let (q, l) = (&quiet.moves[0], &loaded.moves[0]);
    assert_eq!(q.response, l.response, "plant and command figures");
    assert_eq!(q.stream.setpoints_recorded, 41);
    assert_eq!(l.stream.setpoints_recorded, 41);
    assert_eq!(l.stream.setpoints_lost, Some(0));
    let r = &q.response;
    // residual from t_n + one period = 6 ms: tick 12's 1.2 is out, tick 13's 0.95 counts
    assert!(close(r.peak_residual.unwrap(), 0.05), "{r:?}");
    assert!(close(r.command_end_s.unwrap(), 0.0));
    assert!(close(r.settling_time_2pct_s.unwrap(), 0.008), "tick 14 on");
    assert!(close(r.overshoot_pct.unwrap(), 20.0));
    // transport: the end-to-end latency is the state's log time - its stamp
    assert!(close(q.stream.end_to_end_latency_us.max.unwrap(), 250.0));
    assert!(l.stream.end_to_end_latency_us.max.unwrap() > 2000.0);
    assert!(loaded.setpoints.as_ref().unwrap().late_ticks > 0);
    assert_eq!(quiet.setpoints.as_ref().unwrap().late_ticks, 0);
}

/// Two joints driven (the second at -0.5 of the first, with its own positions): one analysis
/// per joint, each the figures of that joint; a joint that never moves gets none.
#[test]
fn every_driven_joint_is_analysed() {
    let path = tmp("def-two-joints.mcap");
    let mut w = Synth::create(&path, &Layout::default());
    for k in 0..TICKS {
        let tk = T0 + k * DT_NS;
        let (sp, y) = (setpoint(k), position(k));
        w.state(tk + 100 * US, tk + 400 * US, &[y, -0.5 * y, 0.25]);
        w.setpoint(tk + 20 * US, tk + 170 * US, &[sp, -0.5 * sp, 0.25]);
    }
    w.finish();
    let rec = Recording::read(&path).unwrap();
    let o = AnalyzeOptions {
        dc_gain: 2.0,
        ..Default::default()
    };
    let all = slew_recording::analysis::analyze_joints(&rec, "two", &o);
    assert_eq!(
        all.iter().map(|a| a.driven_joint).collect::<Vec<_>>(),
        vec![Some(0), Some(1)],
        "joint 2 holds 0.25 throughout"
    );
    for a in &all {
        let alone = analyze(
            &rec,
            "two",
            &AnalyzeOptions {
                joint: a.driven_joint,
                ..o.clone()
            },
        );
        assert_eq!(
            a.to_text(),
            alone.to_text(),
            "each is the analysis of its joint"
        );
        assert_eq!(a.moves.len(), 1, "{}", a.to_text());
    }
    let (m0, m1) = (&all[0].moves[0], &all[1].moves[0]);
    assert_eq!(m0.start_ns, m1.start_ns, "one move on both joints");
    // the second joint moves -0.5 times the first: relative to its own move, the same overshoot
    let (r0, r1) = (&m0.response, &m1.response);
    assert!(r0.overshoot_pct.is_some_and(|o| o > 0.0));
    assert_eq!(r0.overshoot_pct, r1.overshoot_pct);
    // the plot draws both moving joints (setpoint and measured line each), not the one held
    let svg = tmp("def-two-joints.svg");
    slew_recording::plot::plot_recording(&path, &svg, &[]).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    for j in ["elevation", "azimuth"] {
        assert!(
            text.contains(&format!("setpoint /gimbal/commands [{j}]"))
                && text.contains(&format!("measured /joint_states [{j}]")),
            "{j} not drawn"
        );
    }
    assert!(!text.contains("[roll]"), "the held joint is not drawn");
}
