//! One command's ticks: on time, late, skipped, refused, progress statuses, stop.

use super::*;
use crate::playback::run_loop;

/// Silent idle: the Play arrives at T, is taken in the wait, tick 0 is due `2 dt` later.
fn one_command(w: &mut World, hold_s: f64) -> u64 {
    let j = w.job("a", bang(), None, hold_s);
    w.play_at(T, j);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.now(), T, "the wait returns when the Play arrives");
    assert_eq!(w.step(), Step::Started);
    T + 2 * DT
}

#[test]
fn on_time_every_tick_is_sent_on_the_grid() {
    let mut w = World::new(settings(IdleMode::Silent));
    let t0 = one_command(&mut w, 0.0099);
    // n = ceil((5 ms + 9.9 ms) / 2 ms) + 1 = 9
    assert_eq!(w.play_out(20), ticks(0..9));
    let c = bang();
    let expect: Vec<(u64, f64)> = (0..9)
        .map(|k| (t0 + k * DT, value(&c, INITIAL, k)))
        .collect();
    assert_eq!(w.driven(0), expect);
    let hand = [1.0, 0.325, 0.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5];
    for (k, (_, v)) in w.driven(0).iter().enumerate() {
        assert!((v - INITIAL - hand[k]).abs() < 1e-12, "tick {k}: {v}");
    }
    assert!(w.sink.sent.iter().all(|s| s.ok));
    let st = &w.sink.statuses;
    assert_eq!(st.len(), 2);
    let (e, first) = &st[0];
    assert_eq!(*e, Event::Started);
    assert_eq!(first.state, PlaybackStatus::STATE_PLAYING);
    assert_eq!(first.command_id, "a");
    assert_eq!(first.start_time.to_nanos(), t0 + SYS);
    assert_eq!(
        (first.progress, first.ticks_sent, first.queued),
        (0.0, 0, 0)
    );
    let (e, done) = &st[1];
    assert_eq!(*e, Event::Done);
    assert_eq!(done.state, PlaybackStatus::STATE_DONE);
    assert_eq!(done.start_time, first.start_time);
    assert_eq!(done.progress, 1.0);
    assert_eq!(counts(done), (9, 0, 0, 0));
    assert_eq!(done.max_lateness_us, 0.0);
    let r = w.m.report();
    assert_eq!((r.commands, r.ticks_sent, r.idle_ticks), (1, 9, 0));
    assert_eq!(r.lateness_us, vec![0.0; 9]);
    assert_eq!(r.period_error_us, vec![0.0; 8]);
    assert_eq!(r.publish_us, vec![0.0; 9]);
    // silent: nothing more is sent
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.sink.sent.len(), 9);
}

#[test]
fn progress_status_every_n_ticks() {
    let mut s = settings(IdleMode::Silent);
    s.status_every_ticks = 2;
    let mut w = World::new(s);
    one_command(&mut w, 0.0099);
    w.play_out(20);
    let got: Vec<(Event, f64, u64)> = w
        .sink
        .statuses
        .iter()
        .map(|(e, s)| (*e, s.progress, s.ticks_sent))
        .collect();
    // progress = min(k dt / t_n, 1) with t_n = 5 ms, after k ticks
    assert_eq!(
        got,
        vec![
            (Event::Started, 0.0, 0),
            (Event::Progress, (2.0 * 0.002f64) / 0.005, 2),
            (Event::Progress, 1.0, 4),
            (Event::Progress, 1.0, 6),
            (Event::Progress, 1.0, 8),
            (Event::Done, 1.0, 9),
        ]
    );
}

#[test]
fn a_late_tick_is_sent_late_and_counted() {
    let mut w = World::new(settings(IdleMode::Silent));
    let t0 = T + 2 * DT;
    w.late(t0 + 2 * DT, 600_000); // beyond the 500 us threshold
    w.late(t0 + 3 * DT, 400_000);
    w.late(t0 + 4 * DT, 500_000); // at the threshold: not late
    one_command(&mut w, 0.0099);
    assert_eq!(
        w.play_out(20),
        ticks(0..9),
        "late ticks are still sent, in order"
    );
    let times: Vec<u64> = w.driven(0).iter().map(|x| x.0).collect();
    let mut expect: Vec<u64> = (0..9).map(|k| t0 + k * DT).collect();
    expect[2] += 600_000;
    expect[3] += 400_000;
    expect[4] += 500_000;
    assert_eq!(times, expect);
    let c = bang();
    assert_eq!(
        w.driven(0)[2].1,
        value(&c, INITIAL, 2),
        "the late tick keeps its value"
    );
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!(counts(done), (9, 1, 0, 0));
    assert_eq!(done.max_lateness_us, 600.0);
    let r = w.m.report();
    assert_eq!(r.ticks_late, 1);
    assert_eq!(&r.lateness_us[..6], &[0.0, 0.0, 600.0, 400.0, 500.0, 0.0]);
    assert_eq!(
        &r.period_error_us[..5],
        &[0.0, 600.0, -200.0, 100.0, -500.0]
    );
}

#[test]
fn a_tick_beyond_skip_after_is_skipped_and_the_loop_jumps_to_the_current_tick() {
    let mut w = World::new(settings(IdleMode::Silent));
    let t0 = T + 2 * DT;
    w.late(t0 + 2 * DT, 21_500_000); // 10.75 periods late (skip_after = 10 periods)
    one_command(&mut w, 0.05); // n = ceil(55 ms / 2 ms) + 1 = 29
    let steps = w.play_out(40);
    assert_eq!(steps, ticks([0, 1].into_iter().chain(12..29)));
    let c = bang();
    let d = w.driven(0);
    assert_eq!(d[2], (t0 + 2 * DT + 21_500_000, value(&c, INITIAL, 12)));
    assert_eq!(
        d[3],
        (t0 + 13 * DT, value(&c, INITIAL, 13)),
        "back on the grid"
    );
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!(counts(done), (19, 1, 10, 0));
    assert_eq!(done.max_lateness_us, 21_500.0);
    assert_eq!(w.m.report().ticks_skipped, 10);
}

#[test]
fn a_skip_never_passes_the_last_tick() {
    let mut w = World::new(settings(IdleMode::Silent));
    let t0 = T + 2 * DT;
    w.late(t0 + 7 * DT, 30_000_000); // 15 periods late at tick 7 of 9
    one_command(&mut w, 0.0099);
    assert_eq!(w.play_out(20), ticks([0, 1, 2, 3, 4, 5, 6, 8]));
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!((done.ticks_sent, done.ticks_skipped), (8, 1));
    assert_eq!(done.state, PlaybackStatus::STATE_DONE);
}

#[test]
fn a_refused_publish_is_counted_failed_and_the_command_goes_on() {
    let mut w = World::new(settings(IdleMode::Silent));
    w.sink.refuse = vec![1];
    one_command(&mut w, 0.0099);
    assert_eq!(w.play_out(20), ticks(0..9));
    let ok: Vec<bool> = w.sink.sent.iter().map(|s| s.ok).collect();
    assert_eq!(ok, [true, false, true, true, true, true, true, true, true]);
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!((done.ticks_sent, done.ticks_failed), (8, 1));
    let r = w.m.report();
    assert_eq!((r.ticks_sent, r.ticks_failed), (8, 1));
}

#[test]
fn stop_reports_the_playing_command_aborted() {
    let mut w = World::new(settings(IdleMode::Silent));
    one_command(&mut w, 0.05);
    for k in 0..3 {
        assert_eq!(w.step(), Step::Tick { k });
    }
    let World {
        mut clock,
        mut sink,
        m,
        ..
    } = w;
    let r = m.finish(&mut clock, &mut sink);
    assert_eq!(sink.sent.len(), 3, "nothing is sent after the stop");
    let (e, last) = sink.statuses.last().unwrap();
    assert_eq!(*e, Event::Stopped);
    assert_eq!(last.state, PlaybackStatus::STATE_ABORTED);
    assert_eq!(last.message, "playback stopped");
    assert_eq!((last.ticks_sent, last.progress), (3, 1.0));
    assert_eq!((r.commands, r.ticks_sent), (1, 3));
}

#[test]
fn stop_while_idle_sends_no_status() {
    let mut w = World::new(settings(IdleMode::Stream));
    assert_eq!(w.step(), Step::Idle);
    let r = w.m.finish(&mut w.clock, &mut w.sink);
    assert!(w.sink.statuses.is_empty());
    assert_eq!(r.idle_ticks, 1);
}

#[test]
fn run_loop_ends_on_the_stop_flag_and_on_a_closed_inbox() {
    // the stop flag, set after the 5th setpoint: the command is aborted with 5 sent
    let mut w = World::new(settings(IdleMode::Silent));
    let stop = Rc::new(AtomicBool::new(false));
    w.sink.stop_after = Some((5, stop.clone()));
    let j = w.job("a", bang(), None, 0.05);
    w.play_at(T, j);
    let r = run_loop(w.s.clone(), &stop, &mut w.clock, &mut w.inbox, &mut w.sink);
    assert_eq!((r.ticks_sent, w.sink.sent.len()), (5, 5));
    let (e, last) = w.sink.statuses.last().unwrap();
    assert_eq!((*e, last.ticks_sent), (Event::Stopped, 5));
    // silent and the sender gone: the loop ends once the queue is played
    let mut w = World::new(settings(IdleMode::Silent));
    let j = w.bang_job("b");
    w.play_at(T, j);
    w.inbox.closed = true;
    let never = AtomicBool::new(false);
    let r = run_loop(w.s.clone(), &never, &mut w.clock, &mut w.inbox, &mut w.sink);
    assert_eq!(r.ticks_sent, 9);
    let events: Vec<Event> = w.sink.statuses.iter().map(|x| x.0).collect();
    assert_eq!(events, [Event::Started, Event::Done]);
}

#[test]
fn a_setpoint_that_comes_out_non_finite_is_never_sent() {
    // not a command a peer can send (from_msg checks every value), one built here on purpose
    let mut w = World::new(settings(IdleMode::Silent));
    let c = Command {
        steps: vec![
            slew_command::Step {
                time: 0.0,
                amplitude: 0.5,
            },
            slew_command::Step {
                time: 0.004,
                amplitude: f64::NAN,
            },
        ],
        ..Command::default()
    };
    let job = w.job("nan", c, None, 0.0);
    w.play_at(T, job);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.step(), Step::Started);
    w.play_out(100);
    let sent: Vec<f64> = w.sink.sent.iter().map(|s| s.values[1]).collect();
    assert!(sent.iter().all(|v| v.is_finite()), "{sent:?}");
    assert!(sent.len() >= 3);
    // the NaN step spoils every tick's mean (NaN x 0 s is NaN): each tick holds the setpoint
    // before the move
    assert!(sent.iter().all(|&v| v == INITIAL), "{sent:?}");
    assert_eq!(w.m.report().non_finite, sent.len() as u64);
}
