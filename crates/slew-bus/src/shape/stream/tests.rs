//! The live-shaping loop on a fake clock: targets sent between ticks, every output asserted
//! against the offline filter of the held input.

use std::sync::mpsc;

use super::*;
use crate::playback::ports::{Refused, Status};
use slew_shaping::{Mode, ShaperKind};

const DT: u64 = 2_000_000;
const SYS: u64 = 1_700_000_000_000_000_000;

/// Time moves only when the loop sleeps: to the deadline plus the lateness given for it.
struct Fake {
    now: u64,
    late: Vec<(u64, u64)>,
}

impl Clock for Fake {
    fn monotonic_ns(&mut self) -> u64 {
        self.now
    }
    fn system_ns(&mut self) -> u64 {
        self.now + SYS
    }
    fn sleep_until(&mut self, deadline: u64) {
        if self.now < deadline {
            let extra = self
                .late
                .iter()
                .find(|(d, _)| *d == deadline)
                .map_or(0, |e| e.1);
            self.now = deadline + extra;
        }
    }
}

#[derive(Default)]
struct Out {
    sent: Vec<(u64, Vec<f64>)>,
    refuse: Vec<usize>,
}

impl Sink for Out {
    fn publish_setpoints(&mut self, values: &[f64], stamp_ns: u64) -> Result<(), Refused> {
        let refused = self.refuse.contains(&self.sent.len());
        self.sent.push((stamp_ns, values.to_vec()));
        if refused {
            Err(Refused)
        } else {
            Ok(())
        }
    }
    fn publish_status(&mut self, _: &Status<'_>) -> Result<(), Refused> {
        unreachable!("the shaping loop sends no status")
    }
}

fn zvd() -> Shaper {
    ShaperKind::Zvd.design(Mode::new(1.55, 0.04)).unwrap()
}

fn settings() -> StreamSettings {
    StreamSettings {
        dt_ns: DT,
        late_ns: 500_000,
    }
}

/// Two joints, joint 0 passed through and joint 1 shaped; targets `(tick, [a, b])` are sent
/// just before that tick. Returns the outputs and the report.
fn run(targets: &[(u64, [f64; 2])], ticks: u64, clock: &mut Fake) -> (Out, StreamReport) {
    let bank = FilterBank::new(
        &[None, Some(zvd())],
        2e-3,
        DelayMode::Interpolated,
        &[0.1, 0.2],
    )
    .unwrap();
    let mut s = ShapeStream::new(settings(), bank, &[0.1, 0.2]);
    let (tx, rx) = mpsc::channel();
    let mut out = Out::default();
    for k in 0..ticks {
        for (_, v) in targets.iter().filter(|(at, _)| *at == k) {
            tx.send(Values::of(v)).unwrap();
        }
        assert!(s.step(clock, &rx, &mut out));
    }
    drop(tx);
    assert!(
        !s.step(clock, &rx, &mut out),
        "a closed inbox ends the loop"
    );
    (out, *s.report())
}

#[test]
fn output_is_the_offline_filter_of_the_held_targets() {
    let targets = [(10, [0.5, 1.0]), (10, [0.6, 1.5]), (400, [0.7, -0.25])];
    let mut clock = Fake {
        now: 1_000_000_000,
        late: vec![],
    };
    let (out, rep) = run(&targets, 1500, &mut clock);
    // offline: the input held per tick, the newest target of a tick winning
    let mut f = ShaperFilter::new(&zvd(), 2e-3, DelayMode::Interpolated).unwrap();
    f.reset(0.2);
    let t0 = out.sent[0].0;
    for (k, (stamp, v)) in out.sent.iter().enumerate().take(1500) {
        let (a, b) = match k {
            0..=9 => (0.1, 0.2),
            10..=399 => (0.6, 1.5),
            _ => (0.7, -0.25),
        };
        assert_eq!(*stamp, t0 + k as u64 * DT, "tick {k} stamped on the grid");
        assert_eq!(v[0], a, "joint 0 passes through");
        assert_eq!(v[1], f.push(b), "joint 1 is the offline filter at tick {k}");
    }
    // the shaped joint has settled, bit for bit, on the last target
    assert_eq!(out.sent[1499].1[1], -0.25);
    assert_eq!(rep.targets, 3);
    assert_eq!((rep.ticks, rep.late, rep.refused), (1501, 0, 0));
}

#[test]
fn late_wakeups_send_the_missed_ticks_on_their_own_stamps() {
    // tick 5 wakes 7 ms late: ticks 5..=8 are due by then and go out at once, in order
    let t0 = 1_000_000_000 + 2 * DT;
    let mut clock = Fake {
        now: 1_000_000_000,
        late: vec![(t0 + 5 * DT, 7_000_000)],
    };
    let (out, rep) = run(&[(3, [1.0, 1.0])], 20, &mut clock);
    let stamps: Vec<u64> = out.sent.iter().map(|s| s.0).collect();
    let want: Vec<u64> = (0..21).map(|k| t0 + SYS + k * DT).collect();
    assert_eq!(stamps, want, "no tick skipped, each on its own stamp");
    assert_eq!(rep.late, 4, "ticks 5, 6, 7, 8 sent more than 0.5 ms late");
    assert!((rep.max_lateness_us - 7000.0).abs() < 1e-9);
}

#[test]
fn refused_ticks_are_counted_and_the_filter_goes_on() {
    let bank = FilterBank::new(&[Some(zvd())], 2e-3, DelayMode::Rounded, &[0.0]).unwrap();
    let mut s = ShapeStream::new(settings(), bank, &[0.0]);
    let (tx, rx) = mpsc::channel();
    let mut out = Out {
        refuse: vec![2, 3],
        ..Out::default()
    };
    let mut clock = Fake {
        now: 0,
        late: vec![],
    };
    tx.send(Values::of(&[1.0])).unwrap();
    for _ in 0..6 {
        s.step(&mut clock, &rx, &mut out);
    }
    assert_eq!(s.report().refused, 2);
    assert_eq!(out.sent.len(), 6, "the refused ticks were still computed");
}
