//! A command ready to play, the messages the node sends to the loop, and the loop's queue.
//!
//! Everything slow about a command is done in [`Job::new`], on the node's thread, when its Play
//! is resolved: above all the tail's settle time (a scan of the tail envelope over up to
//! `tail_cap_s`), which fixes how many ticks the command lasts. The loop thread only reads
//! [`Job::n_ticks`]; it never computes anything per command between fixing tick 0 and sending it.

use std::collections::VecDeque;

use super::settings::LoopSettings;
use crate::command::Command;
use crate::config::BusyPolicy;

/// A command ready to play.
#[derive(Clone, Debug)]
pub struct Job {
    command_id: String,
    command: Command,
    start_system_ns: Option<u64>,
    arrival_s: f64,
    n_ticks: u64,
}

impl Job {
    /// A command with its length fixed: it is streamed for `hold_s` after its arrival time, or
    /// until the tail envelope is below `tail_tolerance` if that is later (at most `tail_cap_s`
    /// after arrival; stopping earlier truncates the command), so it has
    /// `n = ceil((t_n + max(hold, settle)) / dt) + 1` ticks, `k = 0 .. n-1`.
    /// `start_system_ns`: tick 0 due at this system time (ns since epoch); `None` = at once.
    pub fn new(
        command_id: String,
        command: Command,
        start_system_ns: Option<u64>,
        hold_s: f64,
        s: &LoopSettings,
    ) -> Job {
        let settle_s = command.tail_settle_time(s.tail_tolerance, s.tail_cap_s);
        let after = hold_s.max(0.0).max(settle_s);
        let arrival_s = command.end_time();
        let n_ticks = (((arrival_s + after) / s.dt).ceil() as u64).saturating_add(1);
        Job {
            command_id,
            command,
            start_system_ns,
            arrival_s,
            n_ticks,
        }
    }

    pub fn command_id(&self) -> &str {
        &self.command_id
    }

    /// The number of ticks the command is streamed for.
    pub fn n_ticks(&self) -> u64 {
        self.n_ticks
    }

    /// The id, consuming the job (a dropped job keeps its id for the status).
    pub(super) fn into_command_id(self) -> String {
        self.command_id
    }

    pub(super) fn start_system_ns(&self) -> Option<u64> {
        self.start_system_ns
    }

    /// The setpoint of tick `k` relative to the position before the move.
    pub(super) fn setpoint(&self, k: u64, s: &LoopSettings) -> f64 {
        self.command.setpoint(k, s.dt, s.sampling)
    }

    /// The status's progress after `k` ticks: `min(k dt / t_n, 1)` (1 for a plain step).
    pub(super) fn progress(&self, k: u64, dt: f64) -> f64 {
        if self.arrival_s > 0.0 {
            ((k as f64 * dt) / self.arrival_s).min(1.0)
        } else {
            1.0
        }
    }
}

/// Messages to the loop thread.
#[derive(Debug)]
pub enum LoopMsg {
    Play(Job),
    /// A Play that could not be resolved (unknown id, solve failure): reported as aborted.
    Reject {
        command_id: String,
        reason: String,
    },
}

/// Why a Play is not played (the `message` of its aborted status).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reason {
    /// A command is playing and `busy = "reject"`.
    Busy,
    /// `queue_depth` commands are waiting already.
    QueueFull,
    /// Its start time is more than [`MAX_START_AHEAD_NS`] ahead.
    TooFarAhead,
    /// The node could not resolve it (unknown command id, solve failure).
    Unresolved(String),
}

impl Reason {
    pub fn text(&self) -> &str {
        match self {
            Reason::Busy => "busy: a command is playing (busy = \"reject\")",
            Reason::QueueFull => "queue full",
            Reason::TooFarAhead => "start_time is more than 60 s ahead",
            Reason::Unresolved(r) => r,
        }
    }
}

/// A Play that is not played.
#[derive(Debug)]
pub struct Rejection {
    pub command_id: String,
    pub reason: Reason,
}

/// A Play whose start time is further ahead than this is rejected (it would block the queue).
pub const MAX_START_AHEAD_NS: u64 = 60_000_000_000;

/// The commands waiting to play, in order of arrival (capacity fixed at `queue_depth`).
#[derive(Debug)]
pub(super) struct Queue {
    jobs: VecDeque<Job>,
    depth: usize,
    busy: BusyPolicy,
}

impl Queue {
    pub(super) fn new(s: &LoopSettings) -> Queue {
        Queue {
            jobs: VecDeque::with_capacity(s.queue_depth),
            depth: s.queue_depth,
            busy: s.busy,
        }
    }

    /// Take a message: a Play is queued unless a command is `playing` under
    /// `busy = "reject"` or the queue is full; what is not queued is returned, with the reason.
    pub(super) fn offer(&mut self, m: LoopMsg, playing: bool) -> Option<Rejection> {
        match m {
            LoopMsg::Reject { command_id, reason } => Some(Rejection {
                command_id,
                reason: Reason::Unresolved(reason),
            }),
            LoopMsg::Play(job) => {
                let reason = if playing && self.busy == BusyPolicy::Reject {
                    Reason::Busy
                } else if self.jobs.len() >= self.depth {
                    Reason::QueueFull
                } else {
                    self.jobs.push_back(job);
                    return None;
                };
                Some(Rejection {
                    command_id: job.command_id,
                    reason,
                })
            }
        }
    }

    pub(super) fn front(&self) -> Option<&Job> {
        self.jobs.front()
    }

    pub(super) fn pop(&mut self) -> Option<Job> {
        self.jobs.pop_front()
    }

    pub(super) fn len(&self) -> usize {
        self.jobs.len()
    }
}
