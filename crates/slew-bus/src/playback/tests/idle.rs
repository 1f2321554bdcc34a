//! Between commands: the idle stream, its grid, the separation rule, start times.

use super::*;

#[test]
fn idle_stream_holds_the_setpoint_on_the_500_hz_grid() {
    let mut w = World::new(settings(IdleMode::Stream));
    for _ in 0..5 {
        assert_eq!(w.step(), Step::Idle);
    }
    let expect: Vec<(u64, f64)> = (1..=5).map(|i| (T + i * DT, INITIAL)).collect();
    assert_eq!(w.driven(0), expect);
    assert!(w.sink.statuses.is_empty());
    let r = w.m.report();
    assert_eq!(
        (r.idle_ticks, r.idle_failed, r.idle_skipped, r.ticks_sent),
        (5, 0, 0, 0)
    );
    assert!(
        r.lateness_us.is_empty(),
        "idle ticks are not command samples"
    );
}

#[test]
fn idle_refused_and_skipped_ticks_are_counted_and_the_grid_kept() {
    let mut w = World::new(settings(IdleMode::Stream));
    w.sink.refuse = vec![0];
    w.late(T + 2 * DT, 25_000_000); // 12.5 periods late
    for _ in 0..4 {
        assert_eq!(w.step(), Step::Idle);
    }
    let times: Vec<u64> = w.driven(0).iter().map(|x| x.0).collect();
    // after the late wake at T + 14.5 dt the grid moves on by 11 whole periods: T + 14 dt
    // (already passed: sent at once), then T + 15 dt
    assert_eq!(
        times,
        [
            T + DT,
            T + 2 * DT + 25_000_000,
            T + 2 * DT + 25_000_000,
            T + 15 * DT
        ]
    );
    let r = w.m.report();
    assert_eq!((r.idle_ticks, r.idle_failed, r.idle_skipped), (4, 1, 11));
}

/// Idle stream, the idle tick at T + 2 dt wakes `late` ns late and takes a Play: where is
/// the command's tick 0, and what are the stamps?
fn first_tick_after_late_idle_tick(late: u64) -> u64 {
    let mut w = World::new(settings(IdleMode::Stream));
    let j = w.bang_job("a");
    w.play_at(T + DT + 1, j);
    w.late(T + 2 * DT, late);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(w.step(), Step::Tick { k: 0 });
    let t0 = w.sink.sent[2].stamp - SYS;
    assert_eq!(
        w.sink.statuses[0].1.start_time.to_nanos(),
        t0 + SYS,
        "start_time is the stamp of tick 0"
    );
    // every stamp is the tick's slot on the grid, however late it went out
    let stamps: Vec<u64> = w.sink.sent.iter().map(|s| s.stamp).collect();
    assert_eq!(stamps, [T + DT + SYS, T + 2 * DT + SYS, t0 + SYS]);
    assert!(w.sink.sent[2].t >= t0);
    t0
}

#[test]
fn a_command_starts_on_the_next_slot_after_the_last_idle_tick_however_late_that_went_out() {
    for late in [0, 949_999, 950_000, 1_500_000, 2_500_000] {
        assert_eq!(first_tick_after_late_idle_tick(late), T + 3 * DT, "{late}");
    }
}

#[test]
fn setpoints_are_stamped_with_their_ticks_not_their_send_times() {
    let mut w = World::new(settings(IdleMode::Stream));
    let j = w.bang_job("a");
    w.play_at(T + DT + 1, j);
    w.late(T + 4 * DT, 700_000); // tick 1 of the command wakes 0.7 ms late
    w.late(T + 7 * DT, 1_900_000); // tick 4 almost a period late
    for _ in 0..3 {
        w.step();
    }
    w.play_out(20);
    for _ in 0..3 {
        assert_eq!(w.step(), Step::Idle);
    }
    let stamps: Vec<u64> = w.sink.sent.iter().map(|s| s.stamp - SYS).collect();
    let grid: Vec<u64> = (1..=stamps.len() as u64).map(|i| T + i * DT).collect();
    assert_eq!(stamps, grid, "idle, command and idle again: one exact grid");
    let sent: Vec<u64> = w.sink.sent.iter().map(|s| s.t).collect();
    assert_eq!(sent[3], T + 4 * DT + 700_000, "sent late, stamped on time");
    assert_eq!(sent[6], T + 7 * DT + 1_900_000);
    let (ev, done) = w.sink.statuses.last().unwrap();
    assert_eq!(*ev, Event::Done);
    let last_tick = T + (3 + done.ticks_sent - 1) * DT + SYS;
    assert_eq!(
        done.stamp.to_nanos(),
        last_tick,
        "done: the stamp of the last tick"
    );
}

#[test]
fn silent_start_at_a_requested_future_time() {
    let mut w = World::new(settings(IdleMode::Silent));
    let start = T + 100_000_000 + 123 + SYS; // not on any grid
    let j = w.job("a", bang(), Some(start), 0.0099);
    w.play_at(T, j);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(w.sink.statuses[0].1.start_time.to_nanos(), start);
    assert_eq!(w.play_out(20), ticks(0..9));
    let times: Vec<u64> = w.driven(0).iter().map(|x| x.0).collect();
    let expect: Vec<u64> = (0..9).map(|k| start - SYS + k * DT).collect();
    assert_eq!(times, expect);
}

#[test]
fn a_start_time_in_the_past_or_too_near_means_as_soon_as_possible() {
    for start in [SYS + T - 1_000_000_000, SYS + T + 3_999_999] {
        let mut w = World::new(settings(IdleMode::Silent));
        let j = w.job("a", bang(), Some(start), 0.0099);
        w.play_at(T, j);
        w.step();
        assert_eq!(w.step(), Step::Started);
        assert_eq!(w.sink.statuses[0].1.start_time.to_nanos(), T + 2 * DT + SYS);
    }
}

/// Idle stream; a Play asking for tick 0 at monotonic time `start` arrives at T + dt + 1:
/// the monotonic time of its tick 0, and the idle ticks sent before it.
fn streamed_start(start: u64) -> (u64, usize) {
    let mut w = World::new(settings(IdleMode::Stream));
    let j = w.job("a", bang(), Some(start + SYS), 0.0099);
    w.play_at(T + DT + 1, j);
    let mut idle = 0;
    loop {
        match w.step() {
            Step::Idle => idle += 1,
            Step::Started => break,
            s => panic!("{s:?}"),
        }
        assert!(idle < 100);
    }
    assert_eq!(w.step(), Step::Tick { k: 0 });
    let t0 = w.sink.sent.last().unwrap().t;
    assert_eq!(w.sink.statuses[0].1.start_time.to_nanos(), t0 + SYS);
    (t0, idle)
}

#[test]
fn streaming_a_start_time_snaps_to_the_nearest_idle_tick() {
    // the idle stream is at T + i dt, i = 1, 2, ...: the command takes the nearest slot
    let slot = |i: u64| T + i * DT;
    assert_eq!(streamed_start(slot(20)), (slot(20), 19));
    assert_eq!(streamed_start(slot(20) + 400_000), (slot(20), 19));
    assert_eq!(
        streamed_start(slot(20) + 1_000_000),
        (slot(20), 19),
        "a tie: the earlier"
    );
    assert_eq!(streamed_start(slot(20) + 1_000_001), (slot(21), 20));
    assert_eq!(streamed_start(slot(20) - 1_000_000 + 1), (slot(20), 19));
    // in the past, or before the next slot: the next slot after the Play is taken (T + 2 dt)
    assert_eq!(streamed_start(T - 1_000_000_000), (slot(3), 2));
    assert_eq!(streamed_start(slot(3) + 999_999), (slot(3), 2));
}

#[test]
fn a_start_time_more_than_60_s_ahead_is_rejected() {
    let mut w = World::new(settings(IdleMode::Silent));
    let far = w.job("far", bang(), Some(SYS + T + 60_000_000_001), 0.0099);
    let ok = w.job("ok", bang(), Some(SYS + T + 60_000_000_000), 0.0099);
    w.play_at(T, far);
    w.play_at(T, ok);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.step(), Step::Dropped);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(
        w.status_summary(),
        vec![
            (
                Event::Rejected,
                "far".into(),
                PlaybackStatus::STATE_ABORTED,
                0,
                "start_time is more than 60 s ahead".into()
            ),
            (
                Event::Started,
                "ok".into(),
                PlaybackStatus::STATE_PLAYING,
                0,
                "".into()
            ),
        ]
    );
    assert_eq!(
        w.sink.statuses[1].1.start_time.to_nanos(),
        SYS + T + 60_000_000_000
    );
}

#[test]
fn a_resumed_playback_streams_the_values_it_was_given_for_every_joint() {
    // a restart: the plant said it holds (0.1, 0.7); the stream resumes there, no jump
    let mut w = World::new(LoopSettings {
        initial: vec![0.1, 0.7],
        ..settings(IdleMode::Stream)
    });
    for _ in 0..3 {
        assert_eq!(w.step(), Step::Idle);
    }
    assert_eq!(w.sink.sent.len(), 3);
    assert!(w.sink.sent.iter().all(|s| s.values == [0.1, 0.7]));
}
