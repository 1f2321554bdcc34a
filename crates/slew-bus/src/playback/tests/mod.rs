//! The loop's paths on a fake clock, a scripted inbox and a recording publisher.
//!
//! Time is exact: the fake clock moves only when the machine sleeps (to the deadline, plus the
//! lateness a test injects for that deadline), so every publish happens at a known instant and
//! tick indices, values and statuses are asserted exactly.

use std::cell::Cell;
use std::collections::VecDeque;
use std::rc::Rc;
use std::sync::atomic::{AtomicBool, Ordering};

use super::job::{Job, LoopMsg};
use super::machine::{Machine, Step};
use super::ports::{Clock, Event, Inbox, Recv, Refused, Sink, Status};
use super::settings::LoopSettings;
use crate::command::{from_msg, Command};
use crate::config::{BusyPolicy, IdleMode, Sampling};
use slew_msgs::{PlaybackStatus, Solution};

mod busy;
mod command;
mod idle;
mod joints;
mod length;

/// The monotonic time the tests start at.
const T: u64 = 1_000_000_000;
/// System time = monotonic time + this.
const SYS: u64 = 1_700_000_000_000_000_000;
/// The period (ns).
const DT: u64 = 2_000_000;
/// The held value before the first command (joint 1 of 2 is driven; joint 0 stays here).
const INITIAL: f64 = 0.25;

fn settings(idle: IdleMode) -> LoopSettings {
    LoopSettings {
        queue_depth: 4,
        status_every_ticks: 1000,
        idle,
        joints: 2,
        driven: 1,
        initial: vec![INITIAL; 2],
        sample_capacity: 4096,
        ..LoopSettings::default()
    }
}

/// `u = 1` on [0, 3.1 ms), `-0.5` on [3.1, 5 ms), `0.5` after: setpoints (area sampling)
/// 1, 0.325, 0, 0.5, 0.5, ...
fn bang() -> Command {
    from_msg(&Solution {
        switch_times: vec![0.0, 0.0031, 0.005],
        amplitudes: vec![1.0, -1.5, 1.0],
        ..Default::default()
    })
    .unwrap()
}

/// A move of 0.5 arriving at 0.101 s with the tail `0.5 e^{-50 tau}` after it.
fn with_tail() -> Command {
    from_msg(&Solution {
        switch_times: vec![0.0, 0.101],
        amplitudes: vec![1.0, -0.5],
        tail_zeros_re: vec![-50.0],
        tail_zeros_im: vec![0.0],
        tail_coefficients_re: vec![0.5],
        tail_coefficients_im: vec![0.0],
        tail_powers: vec![0],
        ..Default::default()
    })
    .unwrap()
}

/// One setpoint publish as the fake publisher saw it.
#[derive(Clone, Debug, PartialEq)]
struct Sent {
    /// When it was published (monotonic).
    t: u64,
    /// Its source timestamp (system time).
    stamp: u64,
    values: Vec<f64>,
    ok: bool,
}

struct FakeClock {
    now: Rc<Cell<u64>>,
    /// (deadline, extra ns): the sleep until that deadline wakes that much late.
    late: Vec<(u64, u64)>,
}

impl Clock for FakeClock {
    fn monotonic_ns(&mut self) -> u64 {
        self.now.get()
    }
    fn system_ns(&mut self) -> u64 {
        self.now.get() + SYS
    }
    fn sleep_until(&mut self, deadline: u64) {
        if self.now.get() < deadline {
            let extra = self.late.iter().find(|(d, _)| *d == deadline);
            self.now.set(deadline + extra.map_or(0, |(_, e)| *e));
        }
    }
}

/// Messages that become visible at a monotonic time.
struct FakeInbox {
    now: Rc<Cell<u64>>,
    msgs: VecDeque<(u64, LoopMsg)>,
    closed: bool,
}

impl FakeInbox {
    fn empty_result(&self) -> Recv {
        if self.closed && self.msgs.is_empty() {
            Recv::Closed
        } else {
            Recv::Empty
        }
    }
}

impl Inbox for FakeInbox {
    fn try_recv(&mut self) -> Recv {
        match self.msgs.front() {
            Some((at, _)) if *at <= self.now.get() => Recv::Msg(self.msgs.pop_front().unwrap().1),
            _ => self.empty_result(),
        }
    }
    fn wait(&mut self, timeout: u64) -> Recv {
        let now = self.now.get();
        match self.msgs.front() {
            Some((at, _)) if *at <= now + timeout => {
                self.now.set(now.max(*at));
                Recv::Msg(self.msgs.pop_front().unwrap().1)
            }
            _ => {
                let r = self.empty_result();
                if !matches!(r, Recv::Closed) {
                    self.now.set(now + timeout);
                }
                r
            }
        }
    }
}

struct FakeSink {
    now: Rc<Cell<u64>>,
    /// Indices of the setpoint publishes to refuse.
    refuse: Vec<usize>,
    sent: Vec<Sent>,
    statuses: Vec<(Event, PlaybackStatus)>,
    /// Set this flag once that many setpoints have been published.
    stop_after: Option<(usize, Rc<AtomicBool>)>,
}

impl Sink for FakeSink {
    fn publish_setpoints(&mut self, values: &[f64], stamp: u64) -> Result<(), Refused> {
        let ok = !self.refuse.contains(&self.sent.len());
        self.sent.push(Sent {
            t: self.now.get(),
            stamp,
            values: values.to_vec(),
            ok,
        });
        if let Some((n, stop)) = &self.stop_after {
            if self.sent.len() >= *n {
                stop.store(true, Ordering::Relaxed);
            }
        }
        if ok {
            Ok(())
        } else {
            Err(Refused)
        }
    }
    fn publish_status(&mut self, s: &Status<'_>) -> Result<(), Refused> {
        if matches!(s.event, Event::Progress | Event::Done) {
            assert_eq!(
                Some(s.stamp_ns),
                self.sent.last().map(|x| x.stamp),
                "a progress or done status is stamped with the tick just sent"
            );
        } else {
            assert_eq!(
                s.stamp_ns,
                self.now.get() + SYS,
                "a status is stamped when it is sent"
            );
        }
        self.statuses.push((s.event, s.to_msg()));
        Ok(())
    }
}

/// The machine and its fakes.
struct World {
    s: LoopSettings,
    now: Rc<Cell<u64>>,
    clock: FakeClock,
    inbox: FakeInbox,
    sink: FakeSink,
    m: Machine,
}

impl World {
    fn new(s: LoopSettings) -> World {
        let now = Rc::new(Cell::new(T));
        World {
            clock: FakeClock {
                now: now.clone(),
                late: Vec::new(),
            },
            inbox: FakeInbox {
                now: now.clone(),
                msgs: VecDeque::new(),
                closed: false,
            },
            sink: FakeSink {
                now: now.clone(),
                refuse: Vec::new(),
                sent: Vec::new(),
                statuses: Vec::new(),
                stop_after: None,
            },
            m: Machine::new(s.clone()),
            now,
            s,
        }
    }

    fn job(&self, id: &str, c: Command, start_sys: Option<u64>, hold_s: f64) -> Job {
        Job::new(id.to_string(), c, start_sys, hold_s, &self.s)
    }

    /// Job `id` of [`bang`], at once, held 9.9 ms after its arrival: ticks 0 to 8.
    fn bang_job(&self, id: &str) -> Job {
        self.job(id, bang(), None, 0.0099)
    }

    /// `m` becomes visible to the loop at monotonic time `at`.
    fn send_at(&mut self, at: u64, m: LoopMsg) {
        self.inbox.msgs.push_back((at, m));
    }

    fn play_at(&mut self, at: u64, job: Job) {
        self.send_at(at, LoopMsg::Play(job));
    }

    /// The sleep until `deadline` wakes `extra` ns late.
    fn late(&mut self, deadline: u64, extra: u64) {
        self.clock.late.push((deadline, extra));
    }

    fn step(&mut self) -> Step {
        self.m
            .step(&mut self.clock, &mut self.inbox, &mut self.sink)
    }

    /// Steps until the running command is done (at most `max`), returning them.
    fn play_out(&mut self, max: usize) -> Vec<Step> {
        let mut v = Vec::new();
        while self.m.is_playing() {
            assert!(v.len() < max, "still playing after {max} steps");
            v.push(self.step());
        }
        v
    }

    /// The monotonic time now.
    fn now(&self) -> u64 {
        self.now.get()
    }

    /// (event, command id, state, queued, message) of every status so far.
    fn status_summary(&self) -> Vec<(Event, String, u8, u32, String)> {
        self.sink
            .statuses
            .iter()
            .map(|(e, s)| {
                (
                    *e,
                    s.command_id.clone(),
                    s.state,
                    s.queued,
                    s.message.clone(),
                )
            })
            .collect()
    }

    /// The setpoint publishes from index `from` on: (time, driven joint's value).
    fn driven(&self, from: usize) -> Vec<(u64, f64)> {
        self.sink.sent[from..]
            .iter()
            .map(|s| {
                assert_eq!(s.values.len(), 2);
                assert_eq!(s.values[0], INITIAL, "the joint not driven is held");
                (s.t, s.values[1])
            })
            .collect()
    }
}

/// `Tick { k }` for each k.
fn ticks(ks: impl IntoIterator<Item = u64>) -> Vec<Step> {
    ks.into_iter().map(|k| Step::Tick { k }).collect()
}

/// The tick counters of a status: `(sent, late, skipped, failed)`.
fn counts(s: &PlaybackStatus) -> (u64, u64, u64, u64) {
    (s.ticks_sent, s.ticks_late, s.ticks_skipped, s.ticks_failed)
}

/// Setpoint `k` of `c` on top of `base`, as the machine computes it.
fn value(c: &Command, base: f64, k: u64) -> f64 {
    base + c.setpoint(k, 0.002, Sampling::Area)
}
