//! What the loop touches outside itself, as traits: the clock, the publisher, the inbox.
//!
//! The state machine ([`super::machine::Machine`]) sees time only through [`Clock`], sends only
//! through [`Sink`] and receives only through [`Inbox`], so it runs unchanged on a fake clock
//! in the tests (as `slew_recording::pacing` makes replay pacing a pure function). The real
//! implementations are here: [`RtClock`] (`CLOCK_MONOTONIC`, `clock_nanosleep(TIMER_ABSTIME)`),
//! [`DdsSink`] (a queue to the sender thread, [`run_sender`], which owns the DDS writers) and
//! `mpsc::Receiver<LoopMsg>`.

use std::sync::mpsc;
use std::time::Duration;

use ros2_client::Publisher;

use super::job::LoopMsg;
use super::report::Counters;
use crate::dds::StampedPublisher;
use crate::rt;
use slew_msgs::{Float64MultiArray, PlaybackStatus, Time};

/// Time as the loop sees it.
pub trait Clock {
    /// `CLOCK_MONOTONIC` now (ns): every deadline is on this clock.
    fn monotonic_ns(&mut self) -> u64;
    /// The system (epoch) time now (ns): Play start times and status stamps are on it.
    fn system_ns(&mut self) -> u64;
    /// Sleep until the monotonic time `deadline_ns`; return at once if it has passed.
    fn sleep_until(&mut self, deadline_ns: u64);
}

/// A publish that did not go out (the send window is full; the QoS fails fast, never waits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Refused;

/// Where the loop's output goes. Neither call may block.
pub trait Sink {
    /// Publish one setpoint array (one value per joint, in the joints' order) with the time
    /// of its tick, `stamp_ns` (system time, ns since the epoch: the tick's deadline on the
    /// grid, not the time it is sent) as its DDS source timestamp.
    fn publish_setpoints(&mut self, values: &[f64], stamp_ns: u64) -> Result<(), Refused>;
    /// Publish one status.
    fn publish_status(&mut self, status: &Status<'_>) -> Result<(), Refused>;
}

/// What received messages look like to the loop.
pub enum Recv {
    Msg(LoopMsg),
    Empty,
    /// The sender is gone.
    Closed,
}

/// Where the loop's input comes from.
pub trait Inbox {
    /// The next message if one is there (never blocks).
    fn try_recv(&mut self) -> Recv;
    /// Wait at most `timeout_ns` for a message (only when idle with `idle = "silent"`).
    fn wait(&mut self, timeout_ns: u64) -> Recv;
}

/// Why a status is sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// Tick 0 of the command is fixed (state playing).
    Started,
    /// Every `status_every_ticks` ticks while playing (state playing).
    Progress,
    /// The last tick went out (state done).
    Done,
    /// The Play is not played (state aborted, message = the reason).
    Rejected,
    /// The loop stopped while the command played (state aborted, "playback stopped").
    Stopped,
}

impl Event {
    /// The `PlaybackStatus.state` constant.
    pub fn state(self) -> u8 {
        match self {
            Event::Started | Event::Progress => PlaybackStatus::STATE_PLAYING,
            Event::Done => PlaybackStatus::STATE_DONE,
            Event::Rejected | Event::Stopped => PlaybackStatus::STATE_ABORTED,
        }
    }
}

/// A status as the loop produces it: borrowed, so that producing one allocates nothing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status<'a> {
    pub event: Event,
    /// System time (ns since epoch): for `Progress` and `Done` the time of the tick just sent
    /// (its setpoint's stamp), else when the status is sent.
    pub stamp_ns: u64,
    pub command_id: &'a str,
    pub progress: f64,
    pub counters: Counters,
    /// The system time of tick 0 (zero for a rejected Play).
    pub start_time: Time,
    pub queued: u32,
    pub message: &'a str,
}

impl Status<'_> {
    /// The `slew_interfaces/msg/PlaybackStatus` (allocates its two strings).
    pub fn to_msg(&self) -> PlaybackStatus {
        PlaybackStatus {
            stamp: Time::from_nanos(self.stamp_ns),
            command_id: self.command_id.to_string(),
            state: self.event.state(),
            progress: self.progress,
            ticks_sent: self.counters.sent,
            ticks_late: self.counters.late,
            ticks_skipped: self.counters.skipped,
            ticks_failed: self.counters.failed,
            max_lateness_us: self.counters.max_lateness_us,
            start_time: self.start_time,
            queued: self.queued,
            message: self.message.to_string(),
        }
    }
}

/// The real clock: [`rt::monotonic_now_ns`], [`rt::system_now_ns`], [`rt::sleep_until_ns`].
#[derive(Clone, Copy, Debug, Default)]
pub struct RtClock;

impl Clock for RtClock {
    fn monotonic_ns(&mut self) -> u64 {
        rt::monotonic_now_ns()
    }
    fn system_ns(&mut self) -> u64 {
        rt::system_now_ns()
    }
    fn sleep_until(&mut self, deadline_ns: u64) {
        rt::sleep_until_ns(deadline_ns)
    }
}

/// Joints whose setpoints travel to the sender thread inline (no allocation on the loop).
pub const INLINE_JOINTS: usize = 8;

/// One setpoint array on its way to the sender thread: inline up to [`INLINE_JOINTS`]
/// joints, else on the heap.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    Inline([f64; INLINE_JOINTS], usize),
    Heap(Vec<f64>),
}

impl Values {
    /// A copy of `v` (allocates only beyond [`INLINE_JOINTS`] joints).
    pub fn of(v: &[f64]) -> Values {
        if v.len() <= INLINE_JOINTS {
            let mut a = [0.0; INLINE_JOINTS];
            a[..v.len()].copy_from_slice(v);
            Values::Inline(a, v.len())
        } else {
            Values::Heap(v.to_vec())
        }
    }

    pub fn into_vec(self) -> Vec<f64> {
        match self {
            Values::Inline(a, n) => a[..n.min(INLINE_JOINTS)].to_vec(),
            Values::Heap(v) => v,
        }
    }
}

/// What the loop thread hands to the sender thread.
#[derive(Debug)]
pub enum Outgoing {
    Setpoints { values: Values, stamp_ns: u64 },
    Status { msg: PlaybackStatus, event: Event },
}

/// The real sink of the loop: a bounded queue to the sender thread ([`run_sender`]), which owns
/// the DDS writers.
///
/// The loop thread never calls into RustDDS: a DataWriter's write takes a mutex that the
/// participant's event thread also takes, and under load that thread (normal priority) can be
/// preempted holding it, which stalled a SCHED_FIFO loop for tens of milliseconds (ticks
/// skipped). Here a publish is a `try_send` on a bounded channel whose receiver never sleeps
/// on it (it polls), so the loop neither blocks nor wakes anyone; a full queue is a refused
/// publish (`failed`). A setpoint array travels inline ([`Values`], no allocation up to
/// [`INLINE_JOINTS`] joints); a status builds its `PlaybackStatus` (two `String`s), the only
/// allocation of the loop thread; the machine allocates nothing (tests/playback_alloc.rs).
pub struct DdsSink {
    pub tx: mpsc::SyncSender<Outgoing>,
}

impl Sink for DdsSink {
    fn publish_setpoints(&mut self, values: &[f64], stamp_ns: u64) -> Result<(), Refused> {
        let m = Outgoing::Setpoints {
            values: Values::of(values),
            stamp_ns,
        };
        self.tx.try_send(m).map_err(|_| Refused)
    }

    fn publish_status(&mut self, s: &Status<'_>) -> Result<(), Refused> {
        let m = Outgoing::Status {
            msg: s.to_msg(),
            event: s.event,
        };
        self.tx.try_send(m).map_err(|_| Refused)
    }
}

/// Setpoints the loop may have queued for the sender thread (4 s at 500 Hz).
pub const SEND_QUEUE: usize = 2048;
/// How long the sender thread retries a setpoint or status the DDS writer refuses (its
/// reliable send window is full until the readers acknowledge) before it drops it.
pub const SEND_RETRY: Duration = Duration::from_secs(1);

/// The DDS writers of the playback (or of the shaping node, which has no status writer: it
/// queues no status), used by the sender thread.
pub struct DdsWriters {
    pub commands: StampedPublisher<Float64MultiArray>,
    pub status: Option<Publisher<PlaybackStatus>>,
}

/// What the sender thread did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SenderReport {
    pub setpoints: u64,
    /// Setpoints the writer still refused after [`SEND_RETRY`] (not sent; the recording shows
    /// them lost).
    pub setpoints_dropped: u64,
    pub statuses: u64,
    pub statuses_dropped: u64,
    /// The largest delay from a setpoint's tick to its write (us): transport timing.
    pub max_delay_us: f64,
}

/// Write `m` with `write`, retrying for [`SEND_RETRY`] while it is refused.
fn write_retrying<M: Clone, E>(m: M, mut write: impl FnMut(M) -> Result<(), E>) -> bool {
    let until = std::time::Instant::now() + SEND_RETRY;
    loop {
        if write(m.clone()).is_ok() {
            return true;
        }
        if std::time::Instant::now() >= until {
            return false;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// Starts the sender thread ([`run_sender`]) beside a loop that runs at SCHED_FIFO
/// `loop_priority`: the sender then runs at one priority below it (at least 1), so that it
/// never preempts the loop and no normal-priority work delays it (the DDS write used to be
/// made on the loop thread, at its priority). Measured gain over a normal-priority sender in
/// `bench-bus --duration 60` on the quiet VM: within run-to-run noise (latency p50 211 vs
/// 218 us); it is kept for loaded machines, where the loop's own priority already matters.
pub fn spawn_sender(
    rx: mpsc::Receiver<Outgoing>,
    out: DdsWriters,
    loop_priority: Option<i32>,
) -> std::io::Result<std::thread::JoinHandle<SenderReport>> {
    std::thread::Builder::new()
        .name("slew-sender".into())
        .spawn(move || {
            rt::setup_thread(loop_priority.map(|p| (p - 1).max(1)));
            run_sender(rx, out)
        })
}

/// The sender thread: write everything the loop queues, in order, until the loop's end of the
/// queue is dropped and the queue is empty. The two log lines of a command (done; rejected)
/// are written here, so the loop thread makes no `tracing` call.
///
/// It blocks on the queue (the loop's `try_send` wakes it: one futex wake per tick on the loop
/// thread, no allocation). It used to poll every 400 us instead, which made every setpoint
/// wait ~250 us on this VM before it was written (`bench-bus --duration 60`, same run: latency
/// playback -> recorder p50 167 -> 410 us and 20.5 % instead of 15.2 % CPU against the loop
/// before the sender thread existed).
pub fn run_sender(rx: mpsc::Receiver<Outgoing>, mut out: DdsWriters) -> SenderReport {
    let mut rep = SenderReport::default();
    loop {
        match rx.recv() {
            Ok(Outgoing::Setpoints { values, stamp_ns }) => {
                let delay = rt::system_now_ns().saturating_sub(stamp_ns) as f64 / 1e3;
                rep.max_delay_us = rep.max_delay_us.max(delay);
                let msg = Float64MultiArray {
                    data: values.into_vec(),
                    ..Default::default()
                };
                if write_retrying(msg, |m| {
                    out.commands.publish_at(m, stamp_ns).map_err(|_| ())
                }) {
                    rep.setpoints += 1;
                } else {
                    rep.setpoints_dropped += 1;
                    if rep.setpoints_dropped <= 10 {
                        tracing::warn!(
                            "setpoint of tick {stamp_ns} refused for {SEND_RETRY:?}: dropped"
                        );
                    }
                }
                // the writer's matched readers, now and then (its status queue is short)
                if rep.setpoints.is_multiple_of(500) {
                    out.commands.subscription_count();
                }
            }
            Ok(Outgoing::Status { msg, event }) => {
                log_status(&msg, event);
                let Some(status) = &out.status else {
                    rep.statuses_dropped += 1;
                    continue;
                };
                if write_retrying(msg, |m| status.publish(m).map_err(|_| ())) {
                    rep.statuses += 1;
                } else {
                    rep.statuses_dropped += 1;
                }
            }
            Err(mpsc::RecvError) => break,
        }
    }
    if !out.commands.flush(SEND_RETRY) {
        tracing::warn!(
            "setpoints not acknowledged by every reader within {SEND_RETRY:?} of the end"
        );
    }
    // the writer lingers, so that a reader still repairing the last samples gets them from it
    std::thread::sleep(LINGER);
    rep
}

/// How long the sender keeps the writer after the last setpoint is acknowledged. Once (one run
/// of six of the live-shaping test beside busy loops) both readers missed the last 2 of 3823
/// setpoints though the writer had them acknowledged; cause not established.
const LINGER: Duration = Duration::from_millis(100);

/// The log line of a status, at the two state changes that have one.
fn log_status(s: &PlaybackStatus, event: Event) {
    match event {
        Event::Done => tracing::info!(
            "played {}: {} sent, {} late, {} skipped, {} failed, max lateness {:.0} us",
            s.command_id,
            s.ticks_sent,
            s.ticks_late,
            s.ticks_skipped,
            s.ticks_failed,
            s.max_lateness_us
        ),
        Event::Rejected => tracing::warn!("play {:?} rejected: {}", s.command_id, s.message),
        Event::Started | Event::Progress | Event::Stopped => {}
    }
}

impl Inbox for mpsc::Receiver<LoopMsg> {
    fn try_recv(&mut self) -> Recv {
        match mpsc::Receiver::try_recv(self) {
            Ok(m) => Recv::Msg(m),
            Err(mpsc::TryRecvError::Empty) => Recv::Empty,
            Err(mpsc::TryRecvError::Disconnected) => Recv::Closed,
        }
    }

    fn wait(&mut self, timeout_ns: u64) -> Recv {
        match self.recv_timeout(Duration::from_nanos(timeout_ns)) {
            Ok(m) => Recv::Msg(m),
            Err(mpsc::RecvTimeoutError::Timeout) => Recv::Empty,
            Err(mpsc::RecvTimeoutError::Disconnected) => Recv::Closed,
        }
    }
}
