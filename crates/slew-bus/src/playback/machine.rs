//! The 500 Hz setpoint loop as a state machine: idle (streaming the held setpoint, or silent)
//! or playing one command, one [`Machine::step`] at a time.
//!
//! **Deadlines.** A command's tick `k` is due at `t0 + k dt` on the monotonic clock, absolute,
//! so lateness never accumulates. Tick `k` holds `base + setpoint(k)` (`base` = the held value
//! before the move, per driven joint) on `[k dt, (k+1) dt)` and is exactly one of:
//! - *sent* (the publisher took it), or *failed* (the publisher refused it), and *late* besides
//!   if it woke more than `late_threshold` after its deadline;
//! - *skipped*: woken `L >= skip_after` late, the ticks `k .. k + floor(L / dt) - 1` are not sent
//!   (never beyond the last) and the tick the wake-up falls in is sent instead, on the same grid.
//!
//! After each tick the inbox is drained: a Play is queued (`busy = "queue"`, up to
//! `queue_depth`) or rejected with an aborted status (`busy = "reject"`, or the queue is full);
//! a command is never interleaved with another. A status goes out when tick 0 is fixed, every
//! `status_every_ticks` ticks, when the last tick went out, and for every rejected Play.
//!
//! **Idle.** With `idle = "stream"` the held setpoint is streamed on the grid of the last
//! command (`t0 + n dt`, `+ dt`, ...; before the first command, from the first idle tick), and
//! a queued command starts on the next slot of that grid, or on the slot nearest to its
//! requested start time, however late the idle tick before it went out. With `idle =
//! "silent"` nothing is sent; a command starts `2 dt` after it is taken from the queue, or at
//! its start time.
//!
//! **Stamps.** Every setpoint carries the time of its tick as its source timestamp
//! ([`Sink::publish_setpoints`]): its deadline on the monotonic clock plus one offset (system
//! time minus monotonic time), taken at the machine's first step and kept, so the stamps of a
//! grid are exact multiples of `dt` apart and do not depend on when the setpoint was actually
//! sent. A command's `start_time` is the stamp of its tick 0, and its `Progress` and `Done`
//! statuses are stamped with the tick just sent, so the analysis finds a command's own
//! setpoints (from half a period before `start_time` to the stamp of its last status) apart
//! from the idle stream on either side by the stamps alone. (A step of the system clock after
//! the start shifts the stamps against the system clock by the step; they stay on their grid.)
//!
//! **Allocation.** None in [`Machine::step`] and [`Machine::finish`]: the setpoint array, the
//! queue (`queue_depth` jobs) and the timing samples (`sample_capacity` values each, filled
//! while they have room) are allocated in [`Machine::new`]; statuses are borrowed
//! ([`Status`]). A job's id and command are freed (deallocation only) when it is done, or when
//! it is rejected on arrival. `tests/playback_alloc.rs` counts this with a counting global
//! allocator, and checks that the machine makes no `tracing` call. What the real publisher
//! allocates is said at [`super::ports::DdsSink`].

use super::job::{Job, Queue, Reason, Rejection, MAX_START_AHEAD_NS};
use super::ports::{Clock, Event, Inbox, Recv, Sink, Status};
use super::report::{record, Counters, LoopReport};
use super::settings::LoopSettings;
use crate::config::IdleMode;
use slew_msgs::Time;

/// How long a silent idle loop waits for a message before it looks at its queue again.
const SILENT_WAIT_NS: u64 = 50_000_000;

/// What one [`Machine::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// A command tick: tick `k` was published (sent or refused).
    Tick { k: u64 },
    /// The held setpoint was published on the idle grid.
    Idle,
    /// The next queued command got its tick 0 fixed.
    Started,
    /// The next queued command was rejected (start time too far ahead).
    Dropped,
    /// Idle and silent: waited for a message.
    Waited,
    /// Idle and silent, and the inbox is closed: the loop should end.
    Closed,
}

/// The command being played.
struct Playing {
    job: Job,
    t0_mono: u64,
    start_time: Time,
    /// The next tick to send.
    k: u64,
    last_wake: Option<u64>,
    c: Counters,
}

/// The loop's state; see the module documentation for the rules.
pub struct Machine {
    s: LoopSettings,
    dt_ns: u64,
    queue: Queue,
    /// The setpoint array (every joint, in `joints.names` order): what the last tick sent, and
    /// what is held between commands; a command writes the joints it drives.
    values: Vec<f64>,
    playing: Option<Playing>,
    /// The deadline of the next idle tick (the grid the idle stream is on).
    idle_next: Option<u64>,
    /// System - monotonic time (ns), taken at the first step: tick stamps = deadline + this.
    sys_offset: Option<i128>,
    report: LoopReport,
}

impl Machine {
    /// A machine at rest at `s.initial` (allocates everything it will use; a missing joint's
    /// value is 0).
    pub fn new(s: LoopSettings) -> Machine {
        Machine {
            dt_ns: s.dt_ns(),
            queue: Queue::new(&s),
            values: (0..s.joints.max(1))
                .map(|j| s.initial.get(j).copied().unwrap_or(0.0))
                .collect(),
            playing: None,
            idle_next: None,
            sys_offset: None,
            report: LoopReport::with_capacity(s.sample_capacity),
            s,
        }
    }

    /// The totals so far.
    pub fn report(&self) -> &LoopReport {
        &self.report
    }

    /// `true` while a command plays.
    pub fn is_playing(&self) -> bool {
        self.playing.is_some()
    }

    /// Do the next thing that is due: one command tick, or (idle) start or drop the next
    /// queued command, one idle tick, or a wait for a message. Sleeps on `clock` until the
    /// thing is due; never blocks on `out` or `inbox` (except the silent idle wait).
    pub fn step<C: Clock, I: Inbox, O: Sink>(
        &mut self,
        clock: &mut C,
        inbox: &mut I,
        out: &mut O,
    ) -> Step {
        if self.sys_offset.is_none() {
            let mono = clock.monotonic_ns();
            self.sys_offset = Some(i128::from(clock.system_ns()) - i128::from(mono));
        }
        if let Some(p) = self.playing.take() {
            return self.tick(p, clock, inbox, out);
        }
        if let Some(step) = self.start_next(clock, out) {
            return step;
        }
        if self.s.idle == IdleMode::Stream {
            return self.idle_tick(clock, inbox, out);
        }
        match inbox.wait(SILENT_WAIT_NS) {
            Recv::Msg(m) => {
                if let Some(r) = self.queue.offer(m, false) {
                    self.reject(clock, out, &r);
                }
                Step::Waited
            }
            Recv::Empty => Step::Waited,
            Recv::Closed => Step::Closed,
        }
    }

    /// Stop: a command still playing is reported aborted ("playback stopped").
    pub fn finish<C: Clock, O: Sink>(mut self, clock: &mut C, out: &mut O) -> LoopReport {
        if let Some(p) = self.playing.take() {
            let queued = self.queue.len();
            let now = clock.system_ns();
            self.status(out, &p, Event::Stopped, now, queued, "playback stopped");
        }
        self.report
    }

    /// The stamp of the tick due at monotonic time `deadline_ns` (module doc: Stamps).
    fn stamp(&self, deadline_ns: u64) -> u64 {
        let t = i128::from(deadline_ns) + self.sys_offset.unwrap_or(0);
        u64::try_from(t.max(0)).unwrap_or(u64::MAX)
    }

    /// Idle: fix tick 0 of the next queued command if it is due (`Started`), or drop it if its
    /// start is too far ahead (`Dropped`); `None` when there is nothing to start yet.
    fn start_next<C: Clock, O: Sink>(&mut self, clock: &mut C, out: &mut O) -> Option<Step> {
        let start = self.queue.front()?.start_system_ns();
        let (dt_ns, stream) = (self.dt_ns, self.s.idle == IdleMode::Stream);
        let now_mono = clock.monotonic_ns();
        let now_sys = clock.system_ns();
        if start.is_some_and(|st| st > now_sys + MAX_START_AHEAD_NS) {
            let job = self.queue.pop()?;
            let r = Rejection {
                command_id: job.into_command_id(),
                reason: Reason::TooFarAhead,
            };
            self.reject(clock, out, &r);
            return Some(Step::Dropped);
        }
        let lead = 2 * dt_ns; // time to get the first tick out on schedule
        let earliest = match self.idle_next {
            Some(n) if stream => n,
            _ => now_mono + lead,
        };
        // streaming, the grid gives the lead: a start time snaps to the nearest slot (not before
        // the next); silent, a start time less than the lead ahead means as soon as possible
        let requested = match start {
            Some(st) if stream => now_mono + st.saturating_sub(now_sys),
            Some(st) if st > now_sys + lead => now_mono + (st - now_sys),
            _ => earliest,
        }
        .max(earliest);
        if stream && requested > earliest + dt_ns / 2 {
            return None;
        }
        let mut job = self.queue.pop()?;
        job.set_bases(&self.values);
        let t0 = if stream { earliest } else { requested };
        let p = Playing {
            job,
            t0_mono: t0,
            start_time: Time::from_nanos(self.stamp(t0)),
            k: 0,
            last_wake: None,
            c: Counters::default(),
        };
        self.report.commands += 1;
        let queued = self.queue.len();
        let now = clock.system_ns();
        self.status(out, &p, Event::Started, now, queued, p.job.note());
        self.playing = Some(p);
        Some(Step::Started)
    }

    /// Playing `p`: sleep until its tick `k` is due, publish it, take messages, advance (`p`
    /// is put back unless it is done).
    fn tick<C: Clock, I: Inbox, O: Sink>(
        &mut self,
        mut p: Playing,
        clock: &mut C,
        inbox: &mut I,
        out: &mut O,
    ) -> Step {
        let (s, dt_ns) = (&self.s, self.dt_ns);
        let deadline = p.t0_mono + p.k * dt_ns;
        clock.sleep_until(deadline);
        let wake = clock.monotonic_ns();
        let lateness = wake.saturating_sub(deadline);
        if lateness >= s.skip_after_ns {
            // hopelessly behind: skip to the current tick, keep the grid
            let behind = (lateness / dt_ns).min(p.job.n_ticks().saturating_sub(p.k + 1));
            p.k += behind;
            p.c.skipped += behind;
            self.report.ticks_skipped += behind;
        }
        let k = p.k;
        // never a NaN or an infinity on the wire (a servo's forward controller would take it):
        // such a joint keeps the setpoint before it, and is counted
        self.report.non_finite += p.job.write_setpoints(k, s, &mut self.values);
        let stamp = self.stamp(p.t0_mono + k * dt_ns);
        let before_publish = clock.monotonic_ns();
        let result = out.publish_setpoints(&self.values, stamp);
        if self.report.publish_us.len() < self.report.publish_us.capacity() {
            let d = clock.monotonic_ns().saturating_sub(before_publish);
            record(&mut self.report.publish_us, d as f32 / 1e3);
        }
        if result.is_ok() {
            p.c.sent += 1;
            self.report.ticks_sent += 1;
        } else {
            p.c.failed += 1;
            self.report.ticks_failed += 1;
        }
        // the wake-up lateness as it happened, before any skip re-aligned the tick
        let late_us = lateness as f64 / 1e3;
        if lateness > s.late_threshold_ns {
            p.c.late += 1;
            self.report.ticks_late += 1;
        }
        p.c.max_lateness_us = p.c.max_lateness_us.max(late_us);
        record(&mut self.report.lateness_us, late_us as f32);
        if let Some(prev) = p.last_wake {
            let e = (wake as f64 - prev as f64 - dt_ns as f64) / 1e3;
            record(&mut self.report.period_error_us, e as f32);
        }
        p.last_wake = Some(wake);
        self.drain(clock, inbox, out, true);
        p.k += 1;
        let queued = self.queue.len();
        if p.k >= p.job.n_ticks() {
            // the idle stream goes on on the command's grid
            self.idle_next = Some(p.t0_mono + p.k * dt_ns);
            self.status(out, &p, Event::Done, stamp, queued, "");
        } else {
            if p.k.is_multiple_of(self.s.status_every_ticks) {
                self.status(out, &p, Event::Progress, stamp, queued, "");
            }
            self.playing = Some(p);
        }
        Step::Tick { k }
    }

    /// Idle, streaming: sleep until the next idle tick, publish the held setpoint, take
    /// messages; a wake-up `skip_after` or more late moves the grid on by whole periods.
    fn idle_tick<C: Clock, I: Inbox, O: Sink>(
        &mut self,
        clock: &mut C,
        inbox: &mut I,
        out: &mut O,
    ) -> Step {
        let dt_ns = self.dt_ns;
        let deadline = match self.idle_next {
            Some(d) => d,
            None => clock.monotonic_ns() + dt_ns,
        };
        clock.sleep_until(deadline);
        self.report.idle_ticks += 1;
        if out
            .publish_setpoints(&self.values, self.stamp(deadline))
            .is_err()
        {
            self.report.idle_failed += 1;
        }
        self.drain(clock, inbox, out, false);
        let mut next = deadline + dt_ns;
        let now = clock.monotonic_ns();
        if now >= next + self.s.skip_after_ns {
            let behind = (now - next) / dt_ns;
            next += behind * dt_ns;
            self.report.idle_skipped += behind;
        }
        self.idle_next = Some(next);
        Step::Idle
    }

    /// Take every message waiting (never blocks).
    fn drain<C: Clock, I: Inbox, O: Sink>(
        &mut self,
        clock: &mut C,
        inbox: &mut I,
        out: &mut O,
        playing: bool,
    ) {
        while let Recv::Msg(m) = inbox.try_recv() {
            if let Some(r) = self.queue.offer(m, playing) {
                self.reject(clock, out, &r);
            }
        }
    }

    /// The aborted status of a Play that is not played.
    fn reject<C: Clock, O: Sink>(&mut self, clock: &mut C, out: &mut O, r: &Rejection) {
        let st = Status {
            event: Event::Rejected,
            stamp_ns: clock.system_ns(),
            command_id: &r.command_id,
            progress: 0.0,
            counters: Counters::default(),
            start_time: Time::default(),
            queued: self.queue.len() as u32,
            message: r.reason.text(),
        };
        if out.publish_status(&st).is_err() {
            self.report.status_failed += 1;
        }
    }

    /// The status of the playing command `p`, stamped `stamp_ns` (system time).
    fn status<O: Sink>(
        &mut self,
        out: &mut O,
        p: &Playing,
        event: Event,
        stamp_ns: u64,
        queued: usize,
        message: &str,
    ) {
        let st = Status {
            event,
            stamp_ns,
            command_id: p.job.command_id(),
            progress: p.job.progress(p.k, self.s.dt),
            counters: p.c,
            start_time: p.start_time,
            queued: queued as u32,
            message,
        };
        if out.publish_status(&st).is_err() {
            self.report.status_failed += 1;
        }
    }
}
