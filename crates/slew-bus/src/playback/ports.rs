//! What the loop touches outside itself, as traits: the clock, the publisher, the inbox.
//!
//! The state machine ([`super::machine::Machine`]) sees time only through [`Clock`], sends only
//! through [`Sink`] and receives only through [`Inbox`], so it runs unchanged on a fake clock
//! in the tests (as `slew_recording::pacing` makes replay pacing a pure function). The real
//! implementations are here: [`RtClock`] (`CLOCK_MONOTONIC`, `clock_nanosleep(TIMER_ABSTIME)`),
//! [`DdsSink`] (the ros2-client publishers) and `mpsc::Receiver<LoopMsg>`.

use std::sync::mpsc;
use std::time::Duration;

use ros2_client::Publisher;

use super::job::LoopMsg;
use super::report::Counters;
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
    /// Publish one setpoint array (one value per joint, in the joints' order).
    fn publish_setpoints(&mut self, values: &[f64]) -> Result<(), Refused>;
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
    /// System time (ns since epoch).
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

/// The real publishers.
///
/// ros2-client's `publish()` takes the message by value, so each setpoint publish copies the
/// array into a new `Float64MultiArray` (one `Vec` per tick) and RustDDS serializes it into
/// buffers of its own; a status builds its `PlaybackStatus` (two `String`s). That is the only
/// allocation of the loop thread; the machine allocates nothing (tests/playback_alloc.rs). The
/// two log lines of a command (done; rejected) are written here, at those state changes only.
pub struct DdsSink {
    pub commands: Publisher<Float64MultiArray>,
    pub status: Publisher<PlaybackStatus>,
}

impl Sink for DdsSink {
    fn publish_setpoints(&mut self, values: &[f64]) -> Result<(), Refused> {
        let msg = Float64MultiArray {
            data: values.to_vec(),
            ..Default::default()
        };
        self.commands.publish(msg).map_err(|_| Refused)
    }

    fn publish_status(&mut self, s: &Status<'_>) -> Result<(), Refused> {
        let c = &s.counters;
        match s.event {
            Event::Done => tracing::info!(
                "played {}: {} sent, {} late, {} skipped, {} failed, max lateness {:.0} us",
                s.command_id,
                c.sent,
                c.late,
                c.skipped,
                c.failed,
                c.max_lateness_us
            ),
            Event::Rejected => tracing::warn!("play {:?} rejected: {}", s.command_id, s.message),
            Event::Started | Event::Progress | Event::Stopped => {}
        }
        self.status.publish(s.to_msg()).map_err(|_| Refused)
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
