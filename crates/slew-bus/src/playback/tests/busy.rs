//! A Play while playing: queued (on the same grid right after) or rejected; unresolved Plays.

use super::*;
use crate::playback::job::Reason;

/// Idle stream from T: idle ticks at T + dt and T + 2 dt; a Play arriving in between is taken
/// at the second and starts one period after it, at T + 3 dt.
fn stream_then(w: &mut World, job: Job) -> u64 {
    w.play_at(T + DT + 1, job);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Started);
    T + 3 * DT
}

#[test]
fn busy_queue_plays_the_second_on_the_same_grid_right_after_the_first() {
    let mut s = settings(IdleMode::Stream);
    s.status_every_ticks = 2;
    let mut w = World::new(s);
    let a = w.bang_job("a");
    let b = w.bang_job("b");
    let t0 = stream_then(&mut w, a);
    w.play_at(t0 + 3 * DT + 1, b); // taken after tick 4 of a
    assert_eq!(w.play_out(20), ticks(0..9));
    assert_eq!(
        w.step(),
        Step::Started,
        "b starts at once, no idle tick between"
    );
    assert_eq!(w.play_out(20), ticks(0..9));
    assert_eq!(w.step(), Step::Idle);

    let c = bang();
    let a_end = INITIAL + 0.5;
    let mut expect: Vec<(u64, f64)> = vec![(T + DT, INITIAL), (T + 2 * DT, INITIAL)];
    expect.extend((0..9).map(|k| (t0 + k * DT, value(&c, INITIAL, k))));
    expect.extend((0..9).map(|k| (t0 + (9 + k) * DT, value(&c, a_end, k))));
    // the idle stream goes on on the command grid, holding b's final value
    expect.push((t0 + 18 * DT, a_end + 0.5));
    let got = w.driven(0);
    assert_eq!(got.len(), expect.len());
    for (i, (g, e)) in got.iter().zip(&expect).enumerate() {
        assert_eq!(g.0, e.0, "publish {i} time");
        assert!((g.1 - e.1).abs() < 1e-12, "publish {i}: {} vs {}", g.1, e.1);
    }
    // exactly: a from the initial value, b from a's last setpoint
    let a_last = got[10].1;
    for k in 0..9u64 {
        assert_eq!(got[2 + k as usize].1, value(&c, INITIAL, k));
        assert_eq!(got[11 + k as usize].1, value(&c, a_last, k));
    }
    assert_eq!(
        got[20].1, got[19].1,
        "the idle stream holds the last setpoint"
    );

    use Event::*;
    let (p, d) = (PlaybackStatus::STATE_PLAYING, PlaybackStatus::STATE_DONE);
    let st: Vec<(Event, &str, u8, u32)> = w
        .status_summary()
        .iter()
        .map(|(e, id, s, q, _)| (*e, if id == "a" { "a" } else { "b" }, *s, *q))
        .collect();
    assert_eq!(
        st,
        vec![
            (Started, "a", p, 0),
            (Progress, "a", p, 0),
            (Progress, "a", p, 0),
            (Progress, "a", p, 1),
            (Progress, "a", p, 1),
            (Done, "a", d, 1),
            (Started, "b", p, 0),
            (Progress, "b", p, 0),
            (Progress, "b", p, 0),
            (Progress, "b", p, 0),
            (Progress, "b", p, 0),
            (Done, "b", d, 0),
        ]
    );
    let starts: Vec<u64> = w
        .sink
        .statuses
        .iter()
        .filter(|(e, _)| *e == Started)
        .map(|(_, s)| s.start_time.to_nanos())
        .collect();
    assert_eq!(starts, [t0 + SYS, t0 + 9 * DT + SYS]);
    let r = w.m.report();
    assert_eq!((r.commands, r.ticks_sent, r.idle_ticks), (2, 18, 3));
}

#[test]
fn busy_queue_rejects_when_the_queue_is_full() {
    let mut s = settings(IdleMode::Stream);
    s.queue_depth = 1;
    let mut w = World::new(s);
    let a = w.bang_job("a");
    let b = w.bang_job("b");
    let c = w.bang_job("c");
    let t0 = stream_then(&mut w, a);
    w.play_at(t0 + DT, b);
    w.play_at(t0 + DT, c);
    w.play_out(20);
    let st = w.status_summary();
    assert_eq!(
        st[1],
        (
            Event::Rejected,
            "c".to_string(),
            PlaybackStatus::STATE_ABORTED,
            1,
            "queue full".to_string()
        )
    );
    assert_eq!(st[2].0, Event::Done);
    assert_eq!(st[2].3, 1, "b waits");
}

/// A streaming playback under `busy = "reject"` and two bang-bang jobs "a" and "b" for it.
fn reject_world() -> (World, Job, Job) {
    let mut s = settings(IdleMode::Stream);
    s.busy = BusyPolicy::Reject;
    let w = World::new(s);
    let (a, b) = (w.bang_job("a"), w.bang_job("b"));
    (w, a, b)
}

#[test]
fn busy_reject_refuses_a_second_play_that_arrives_in_the_same_idle_tick() {
    let (mut w, a, b) = reject_world();
    // both taken in one idle tick, before a has started: b waits for nothing, it is refused
    w.play_at(T + DT + 1, a);
    w.play_at(T + DT + 2, b);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(w.play_out(20), ticks(0..9), "a is not disturbed");
    let summary = w.status_summary();
    let busy = Reason::Busy.text();
    assert!(
        summary.iter().any(|e| e.0 == Event::Rejected
            && e.1 == "b"
            && e.2 == PlaybackStatus::STATE_ABORTED
            && e.4 == busy),
        "{summary:?}"
    );
    assert!(
        !summary.iter().any(|e| e.0 == Event::Started && e.1 == "b"),
        "b must not play: {summary:?}"
    );
}

#[test]
fn busy_reject_aborts_the_new_play_with_the_reason_and_plays_on() {
    let (mut w, a, b) = reject_world();
    let late = w.bang_job("late");
    let t0 = stream_then(&mut w, a);
    w.play_at(t0 + 2 * DT, b);
    // taken in the drain of a's last tick: still playing, so rejected too
    w.play_at(t0 + 8 * DT, late);
    assert_eq!(w.play_out(20), ticks(0..9), "a is not disturbed");
    let busy = Reason::Busy.text().to_string();
    assert_eq!(busy, "busy: a command is playing (busy = \"reject\")");
    let ab = PlaybackStatus::STATE_ABORTED;
    assert_eq!(
        w.status_summary(),
        vec![
            (
                Event::Started,
                "a".into(),
                PlaybackStatus::STATE_PLAYING,
                0,
                "".into()
            ),
            (Event::Rejected, "b".into(), ab, 0, busy.clone()),
            (Event::Rejected, "late".into(), ab, 0, busy),
            (
                Event::Done,
                "a".into(),
                PlaybackStatus::STATE_DONE,
                0,
                "".into()
            ),
        ]
    );
    let rejected = &w.sink.statuses[1].1;
    assert!(rejected.start_time.is_zero());
    assert_eq!(rejected.stamp.to_nanos(), t0 + 2 * DT + SYS);
    assert_eq!(
        (
            rejected.progress,
            rejected.ticks_sent,
            rejected.max_lateness_us
        ),
        (0.0, 0, 0.0)
    );
    // idle again: a new Play is taken
    let c = w.bang_job("c");
    w.play_at(w.now(), c);
    assert_eq!(w.step(), Step::Idle);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(w.play_out(20).len(), 9);
}

#[test]
fn an_unresolved_play_is_reported_aborted_with_the_node_s_reason() {
    let mut w = World::new(settings(IdleMode::Silent));
    w.send_at(
        T,
        LoopMsg::Reject {
            command_id: "x".into(),
            reason: "unknown command id \"x\"".into(),
        },
    );
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(
        w.status_summary(),
        vec![(
            Event::Rejected,
            "x".into(),
            PlaybackStatus::STATE_ABORTED,
            0,
            "unknown command id \"x\"".into()
        )]
    );
    assert!(w.sink.sent.is_empty());
}
