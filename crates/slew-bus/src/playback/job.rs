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

/// One joint's command in a [`Job`].
#[derive(Clone, Debug)]
struct Axis {
    /// Index in `joints.names` (the setpoint array).
    joint: usize,
    command: Command,
    /// The joint's setpoint before the move, set when tick 0 is fixed.
    base: f64,
}

/// A command ready to play: one command per driven joint, all on one tick grid.
#[derive(Clone, Debug)]
pub struct Job {
    command_id: String,
    axes: Vec<Axis>,
    start_system_ns: Option<u64>,
    arrival_s: f64,
    n_ticks: u64,
    /// Said in the status of its start (how a synchronised move was made).
    note: String,
}

impl Job {
    /// A command for the configured joint (`s.driven`); see [`Job::on_joints`].
    pub fn new(
        command_id: String,
        command: Command,
        start_system_ns: Option<u64>,
        hold_s: f64,
        s: &LoopSettings,
    ) -> Job {
        Job::on_joints(
            command_id,
            vec![(s.driven, command)],
            start_system_ns,
            hold_s,
            s,
        )
    }

    /// One move of several joints (`(index in joints.names, command)`, each joint once), all
    /// starting on tick 0. Its length is fixed here: it is streamed for `hold_s` after the
    /// latest arrival time `t_n` of its commands, or until every tail envelope is below
    /// `tail_tolerance` if that is later (command i's tail settles `settle_i` after its own
    /// arrival `t_i`, at most `tail_cap_s`; stopping earlier truncates it), so it has
    /// `n = ceil(max(t_n + hold, max_i(t_i + settle_i)) / dt) + 1` ticks, `k = 0 .. n-1`; a
    /// command that arrives earlier holds its final value to the end.
    /// `start_system_ns`: tick 0 due at this system time (ns since epoch); `None` = at once.
    pub fn on_joints(
        command_id: String,
        axes: Vec<(usize, Command)>,
        start_system_ns: Option<u64>,
        hold_s: f64,
        s: &LoopSettings,
    ) -> Job {
        let arrival_s = axes.iter().map(|(_, c)| c.end_time()).fold(0.0, f64::max);
        // the stream ends `hold` after the job's arrival, or when the last tail has settled
        let settled_s = axes
            .iter()
            .map(|(_, c)| c.end_time() + c.tail_settle_time(s.tail_tolerance, s.tail_cap_s))
            .fold(0.0, f64::max);
        let end_s = (arrival_s + hold_s.max(0.0)).max(settled_s);
        let n_ticks = ((end_s / s.dt).ceil() as u64).saturating_add(1);
        Job {
            command_id,
            axes: axes
                .into_iter()
                .map(|(joint, command)| Axis {
                    joint,
                    command,
                    base: 0.0,
                })
                .collect(),
            start_system_ns,
            arrival_s,
            n_ticks,
            note: String::new(),
        }
    }

    /// The job with `note` in the message of its start status.
    pub fn with_note(self, note: String) -> Job {
        Job { note, ..self }
    }

    pub(super) fn note(&self) -> &str {
        &self.note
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

    /// Fix each axis's base: the setpoint its joint holds before the move (`held`, the whole
    /// setpoint array; a joint beyond it starts from 0).
    pub(super) fn set_bases(&mut self, held: &[f64]) {
        for a in &mut self.axes {
            a.base = held.get(a.joint).copied().unwrap_or(0.0);
        }
    }

    /// Write tick `k` into the setpoint array: `base + setpoint(k)` of each axis. A value that
    /// is not finite is not written (the joint keeps its previous setpoint: never a NaN on the
    /// wire); returns how many were not.
    pub(super) fn write_setpoints(&self, k: u64, s: &LoopSettings, values: &mut [f64]) -> u64 {
        let mut skipped = 0;
        for a in &self.axes {
            let v = a.base + a.command.setpoint(k, s.dt, s.sampling);
            match values.get_mut(a.joint) {
                Some(slot) if v.is_finite() => *slot = v,
                _ => skipped += 1,
            }
        }
        skipped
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

    /// Take a message: a Play is queued unless, under `busy = "reject"`, a command is
    /// `playing` or waiting to start (two Plays that arrive in one tick: the second is refused,
    /// as if the first had started), or the queue is full; what is not queued is returned,
    /// with the reason.
    pub(super) fn offer(&mut self, m: LoopMsg, playing: bool) -> Option<Rejection> {
        match m {
            LoopMsg::Reject { command_id, reason } => Some(Rejection {
                command_id,
                reason: Reason::Unresolved(reason),
            }),
            LoopMsg::Play(job) => {
                let busy = playing || !self.jobs.is_empty();
                let reason = if busy && self.busy == BusyPolicy::Reject {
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
