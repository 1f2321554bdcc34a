//! One move of two joints: one tick grid, one start, each joint its own command and base.

use super::*;

#[test]
fn two_joints_start_on_one_tick_and_the_earlier_one_holds() {
    let mut w = World::new(settings(IdleMode::Silent));
    // joint 0: the bang (arrives at 5 ms); joint 1: the move with a tail (arrives at 101 ms)
    let job = Job::on_joints(
        "el+az".into(),
        vec![(0, bang()), (1, with_tail())],
        None,
        0.0,
        &w.s,
    );
    // the length is the later command's: its tail settles later than a hold of 0 would end
    let alone = Job::new("az".into(), with_tail(), None, 0.0, &w.s);
    assert_eq!(job.n_ticks(), alone.n_ticks());
    let n = job.n_ticks();
    w.play_at(T, job);
    assert_eq!(w.step(), Step::Waited);
    assert_eq!(w.step(), Step::Started);
    assert_eq!(w.play_out(n as usize + 5), ticks(0..n));
    let t0 = T + 2 * DT;
    let (b, t) = (bang(), with_tail());
    for (k, s) in w.sink.sent.iter().enumerate() {
        let k = k as u64;
        assert_eq!(s.t, t0 + k * DT, "tick {k}: one grid");
        // each joint from its own base, the earlier command holding its final value
        assert_eq!(s.values[0], value(&b, INITIAL, k), "joint 0, tick {k}");
        assert_eq!(s.values[1], value(&t, INITIAL, k), "joint 1, tick {k}");
    }
    assert!((w.sink.sent.last().unwrap().values[0] - INITIAL - 0.5).abs() < 1e-15);
    let done = &w.sink.statuses.last().unwrap().1;
    assert_eq!(done.command_id, "el+az");
    assert_eq!(counts(done), (n, 0, 0, 0));
}

#[test]
fn each_joint_starts_from_what_it_holds_and_a_joint_not_named_keeps_its_value() {
    let mut s = settings(IdleMode::Stream);
    s.initial = vec![0.1, -0.2];
    let mut w = World::new(s);
    let first = Job::on_joints("a".into(), vec![(0, bang())], None, 0.0, &w.s);
    let n1 = first.n_ticks();
    w.play_at(T, first);
    while w.m.report().commands == 0 || w.m.is_playing() {
        w.step();
    }
    // joint 0 now holds 0.1 + 0.5; joint 1 was never driven
    let held = w.sink.sent.last().unwrap().values.clone();
    assert_eq!(held, vec![0.1 + 0.5, -0.2]);
    let second = Job::on_joints("b".into(), vec![(1, bang()), (0, bang())], None, 0.0, &w.s);
    let at = w.now();
    w.play_at(at, second);
    let from = w.sink.sent.len();
    while w.m.report().commands == 1 || w.m.is_playing() {
        w.step();
    }
    let c = bang();
    let moved: Vec<&Sent> = w.sink.sent[from..]
        .iter()
        .skip_while(|s| s.values == held)
        .collect();
    assert!(moved.len() as u64 >= n1, "{} ticks moved", moved.len());
    for (k, s) in moved.iter().take(n1 as usize).enumerate() {
        assert_eq!(s.values[0], value(&c, 0.1 + 0.5, k as u64));
        assert_eq!(s.values[1], value(&c, -0.2, k as u64));
    }
}

#[test]
fn a_non_finite_value_of_one_joint_holds_that_joint_only() {
    let mut w = World::new(settings(IdleMode::Silent));
    // not a command a peer can send (from_msg checks every value), one built here on purpose
    let nan = Command {
        steps: vec![slew_command::Step {
            time: 0.0,
            amplitude: f64::NAN,
        }],
        ..Command::default()
    };
    let job = Job::on_joints("n".into(), vec![(0, nan), (1, bang())], None, 0.0, &w.s);
    w.play_at(T, job);
    w.step();
    w.step();
    w.play_out(100);
    let b = bang();
    for (k, s) in w.sink.sent.iter().enumerate() {
        assert_eq!(s.values[0], INITIAL, "the NaN joint keeps its setpoint");
        assert_eq!(s.values[1], value(&b, INITIAL, k as u64));
    }
    assert_eq!(w.m.report().non_finite, w.sink.sent.len() as u64);
}
