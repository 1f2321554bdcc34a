//! How long a command is streamed: hold after arrival, the tail end and its cap, all fixed
//! when the Play is accepted ([`Job::new`]), before its tick 0 is.

use super::*;

#[test]
fn a_plain_step_is_held_for_hold_s() {
    let mut w = World::new(settings(IdleMode::Silent));
    // arrival 0, hold 99.9 ms: n = ceil(49.95) + 1 = 51
    let j = w.job("step", Command::step(0.5), None, 0.0999);
    assert_eq!(j.n_ticks(), 51);
    w.play_at(T, j);
    w.step();
    w.step();
    assert_eq!(w.play_out(60), ticks(0..51));
    assert!(w.driven(0).iter().all(|x| x.1 == INITIAL + 0.5));
    assert_eq!(w.sink.statuses[1].1.progress, 1.0);
}

#[test]
fn the_tail_is_streamed_until_its_envelope_is_below_the_tolerance() {
    let mut s = settings(IdleMode::Silent);
    s.tail_tolerance = 1e-3;
    let mut w = World::new(s.clone());
    // 0.5 e^{-50 tau} < 1e-3 from tau = ln(500) / 50 = 0.1243 s: settled at 0.13 s on the
    // 10 ms grid, so n = ceil((0.101 + 0.13) / 0.002) + 1 = 117 (the hold of 10 ms is shorter)
    let c = with_tail();
    assert!((c.tail_settle_time(1e-3, 30.0) - 0.13).abs() < 1e-12);
    assert_eq!(w.job("t", c.clone(), None, 0.01).n_ticks(), 117);
    // a longer hold wins: n = ceil(0.301 / 0.002) + 1 = 152
    assert_eq!(w.job("t", c.clone(), None, 0.2).n_ticks(), 152);
    // the cap: at most 50 ms after arrival, n = ceil(0.151 / 0.002) + 1 = 77
    s.tail_cap_s = 0.05;
    assert_eq!(
        Job::new("t".into(), c.clone(), None, 0.01, &s).n_ticks(),
        77
    );

    let j = w.job("t", c.clone(), None, 0.01);
    w.play_at(T, j);
    w.step();
    w.step();
    assert_eq!(w.play_out(200), ticks(0..117));
    let d = w.driven(0);
    for k in [0u64, 50, 51, 116] {
        assert_eq!(d[k as usize].1, value(&c, INITIAL, k));
    }
    // where the stream stops, the tail left out is below the tolerance
    let tau_end = 117.0 * 0.002 - 0.101;
    assert!(
        c.tail_envelope(tau_end) < 1e-3,
        "{}",
        c.tail_envelope(tau_end)
    );
    assert!(c.tail_envelope(tau_end - 0.02) > 1e-3);
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!(
        (done.state, done.ticks_sent),
        (PlaybackStatus::STATE_DONE, 117)
    );
}

#[test]
fn the_loop_takes_the_length_the_job_was_built_with() {
    // built with tail_cap_s = 0 (the tail is cut at arrival): n = ceil(0.101 / 0.002) + 1 = 52;
    // the machine's own settings (cap 30 s, tolerance 1e-5) would need far more
    let mut s = settings(IdleMode::Silent);
    s.tail_cap_s = 0.0;
    let j = Job::new("t".into(), with_tail(), None, 0.0, &s);
    assert_eq!(j.n_ticks(), 52);
    let mut w = World::new(settings(IdleMode::Silent));
    w.play_at(T, j);
    w.step();
    w.step();
    assert_eq!(w.play_out(100), ticks(0..52));
}
