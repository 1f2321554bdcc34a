//! Resolving a Play into a [`Job`] for the loop, on the node's thread: each axis by command id
//! (the solutions seen on `/slew/solutions`; a Play all by id whose ids are not all seen yet
//! waits up to [`PENDING_WAIT`] for them), or by solving its inline problems (the ids of a Play
//! that also has problems must be known when they are solved). What cannot be resolved (a
//! Play that breaks the rules of [`super::request`], an unknown id, a failed solve) goes to the
//! loop as [`LoopMsg::Reject`], to be reported aborted in order with the rest.
//!
//! Inline problems are solved off this loop ([`super::inline`]); Plays that arrive while one
//! is solving are held back and sent after it, so the loop gets Plays in their order of
//! arrival (but for those waiting for their solution, as before). At most `queue_depth`
//! inline problems are in hand; one more is rejected.

use std::collections::{HashMap, VecDeque};
use std::sync::mpsc;
use std::time::Duration;

use tokio::time::Instant;

use super::inline::{self, InlineRequest, InlineSolved};
use super::job::{Job, LoopMsg};
use super::request::{self, PlayRequest, Source};
use super::settings::LoopSettings;
use crate::command::{self, Command};
use slew_msgs::{Play, Solution};

/// Solutions kept by id (the oldest is forgotten first).
const KEEP: usize = 256;

/// How long a Play naming an unknown command id waits for its solution.
pub const PENDING_WAIT: Duration = Duration::from_secs(3);

/// The longest `hold_s` a Play may ask for (s).
const MAX_HOLD_S: f64 = 3600.0;

pub(super) struct Resolver {
    settings: LoopSettings,
    default_hold_s: f64,
    tx: mpsc::Sender<LoopMsg>,
    /// The joints of the setpoint array (`joints.names`).
    names: Vec<String>,
    known: HashMap<String, Command>,
    order: VecDeque<String>,
    /// Plays naming a command not seen yet (its solution may still be in flight), until when.
    pending: Vec<(Play, PlayRequest, Instant)>,
    inline_n: u64,
    /// The inline solver task ([`inline::spawn_solver`]).
    solver: tokio::sync::mpsc::UnboundedSender<InlineRequest>,
    /// Messages in arrival order from the first inline problem still solving (`None`) on.
    ordered: VecDeque<(u64, Option<LoopMsg>)>,
    next_seq: u64,
}

impl Resolver {
    /// `names`: the joints of the setpoint array (`settings.joints` of them). `budget`: how
    /// long an inline problem may take to solve; outcomes come back on `solved`, to be handed
    /// to [`Resolver::on_inline_solved`]. Starts the inline solver task on the current tokio
    /// runtime.
    pub(super) fn new(
        settings: LoopSettings,
        names: Vec<String>,
        default_hold_s: f64,
        tx: mpsc::Sender<LoopMsg>,
        budget: Duration,
        solved: tokio::sync::mpsc::UnboundedSender<InlineSolved>,
    ) -> Resolver {
        Resolver {
            settings,
            names,
            default_hold_s,
            tx,
            known: HashMap::new(),
            order: VecDeque::new(),
            pending: Vec::new(),
            inline_n: 0,
            solver: inline::spawn_solver(budget, solved),
            ordered: VecDeque::new(),
            next_seq: 0,
        }
    }

    /// The job of `play` with one command per joint: its length (the tails' settle times) is
    /// fixed here, before the loop sees it. `hold_s` <= 0 or not finite means the configured
    /// default.
    fn job(&self, play: &Play, axes: Vec<(usize, Command)>, id: String) -> Job {
        let start = (!play.start_time.is_zero()).then(|| play.start_time.to_nanos());
        let hold_s = if play.hold_s > 0.0 && play.hold_s.is_finite() {
            play.hold_s.min(MAX_HOLD_S)
        } else {
            self.default_hold_s
        };
        Job::on_joints(id, axes, start, hold_s, &self.settings)
    }

    /// The commands of a Play all by id, if every one is known.
    fn by_ids(&self, r: &PlayRequest) -> Option<Vec<(usize, Command)>> {
        r.ids()
            .map(|(j, id)| self.known.get(id).map(|c| (j, c.clone())))
            .collect()
    }

    /// The ids of `r` not known, as a reason.
    fn unknown_ids(&self, r: &PlayRequest) -> String {
        let missing: Vec<String> = r
            .ids()
            .filter(|(_, id)| !self.known.contains_key(*id))
            .map(|(_, id)| format!("{id:?}"))
            .collect();
        format!("unknown command id {}", missing.join(", "))
    }

    fn send(&self, m: LoopMsg) {
        // the loop is gone only when the node stops
        let _ = self.tx.send(m);
    }

    fn reject(&self, command_id: String, reason: String) {
        self.send(LoopMsg::Reject { command_id, reason });
    }

    /// Send `m` now, or after the inline problems that arrived before it.
    fn in_order(&mut self, m: LoopMsg) {
        if self.ordered.is_empty() {
            self.send(m);
        } else {
            self.ordered.push_back((self.next_seq, Some(m)));
            self.next_seq += 1;
        }
    }

    /// A solution seen on the bus: remember it, and play the Plays that waited for it.
    pub(super) fn on_solution(&mut self, sol: &Solution) {
        let c = match command::from_msg(sol) {
            Ok(c) => c,
            Err(e) => {
                tracing::warn!("solution {:?} cannot be played: {e}", sol.command_id);
                return;
            }
        };
        if self.known.insert(sol.command_id.clone(), c).is_none() {
            self.order.push_back(sol.command_id.clone());
            if self.order.len() > KEEP {
                if let Some(old) = self.order.pop_front() {
                    self.known.remove(&old);
                }
            }
        }
        let mut still = Vec::new();
        for (play, req, until) in std::mem::take(&mut self.pending) {
            match self.by_ids(&req) {
                Some(axes) => self.send(LoopMsg::Play(self.job(&play, axes, req.joined_ids()))),
                None => still.push((play, req, until)),
            }
        }
        self.pending = still;
    }

    /// A Play: all by command id (now, or pending; id of the job: the Play's name, else the
    /// ids joined by `+`), or with inline problems, solved off this loop (id: the Play's name,
    /// else `play-<pid>-<n>`; the outcome comes back to [`Resolver::on_inline_solved`]).
    pub(super) fn on_play(&mut self, play: Play) {
        let req = match request::parse(&play, &self.names, self.settings.driven) {
            Ok(r) => r,
            Err(reason) => {
                let command_id = play.command_id.clone();
                self.in_order(LoopMsg::Reject { command_id, reason });
                return;
            }
        };
        if req.problems().next().is_none() {
            match self.by_ids(&req) {
                Some(axes) => {
                    let job = self.job(&play, axes, req.joined_ids());
                    self.in_order(LoopMsg::Play(job));
                }
                None => self
                    .pending
                    .push((play, req, Instant::now() + PENDING_WAIT)),
            }
            return;
        }
        self.inline_n += 1;
        let id = req
            .name
            .clone()
            .unwrap_or_else(|| format!("play-{}-{}", std::process::id(), self.inline_n));
        let solving = self.ordered.iter().filter(|(_, m)| m.is_none()).count();
        if solving >= self.settings.queue_depth {
            let reason =
                format!("busy: {solving} inline problems are being solved (playback.queue_depth)");
            self.in_order(LoopMsg::Reject {
                command_id: id,
                reason,
            });
            return;
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        self.ordered.push_back((seq, None));
        let received = Instant::now();
        let r = InlineRequest {
            seq,
            play,
            request: req,
            id,
            received,
        };
        if let Err(e) = self.solver.send(r) {
            // the solver task is gone only if it panicked
            self.on_inline_solved(InlineSolved {
                seq,
                play: e.0.play,
                request: e.0.request,
                id: e.0.id,
                result: Err((None, "solver task failed".into())),
            });
        }
    }

    /// An inline problem's outcome: its job (or reject) takes its place in arrival order; the
    /// messages from the front that are ready go to the loop.
    pub(super) fn on_inline_solved(&mut self, s: InlineSolved) {
        let m = match self.inline_axes(&s) {
            Ok(axes) => {
                // how a synchronised move was made, for its start status
                let note = s.result.as_ref().map_or(String::new(), |sols| {
                    let joints = s.request.problems().map(|(j, _)| &self.names[j]);
                    sols.iter()
                        .zip(joints)
                        .filter_map(|(sol, name)| {
                            let n = sol.notes.iter().find(|n| n.starts_with("sync = "))?;
                            Some(format!("{name}: {n}"))
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                });
                LoopMsg::Play(self.job(&s.play, axes, s.id).with_note(note))
            }
            Err(reason) => LoopMsg::Reject {
                command_id: s.id,
                reason,
            },
        };
        if let Some(entry) = self.ordered.iter_mut().find(|(q, _)| *q == s.seq) {
            entry.1 = Some(m);
        }
        while matches!(self.ordered.front(), Some((_, Some(_)))) {
            if let Some((_, Some(m))) = self.ordered.pop_front() {
                self.send(m);
            }
        }
    }

    /// The commands of an inline outcome, axis by axis: a problem's solution (in the order of
    /// the request's problems), or a known command by id. A failure of a Play with joints
    /// names the joint.
    fn inline_axes(&self, s: &InlineSolved) -> Result<Vec<(usize, Command)>, String> {
        let named = |joint: usize, e: String| {
            if s.play.joints.is_empty() {
                e
            } else {
                format!("joint {:?}: {e}", self.names[joint])
            }
        };
        let problem_joints: Vec<usize> = s.request.problems().map(|(j, _)| j).collect();
        let sols = s.result.as_ref().map_err(|(i, e)| match i {
            Some(i) => named(problem_joints[*i], e.clone()),
            None => e.clone(),
        })?;
        let mut sols = sols.iter();
        s.request
            .axes
            .iter()
            .map(|a| match &a.source {
                Source::Problem(_) => {
                    let sol = sols.next().ok_or("the solver returned too few commands")?;
                    command::from_msg(sol)
                        .map(|c| (a.joint, c))
                        .map_err(|e| named(a.joint, e.to_string()))
                }
                Source::Id(id) => self
                    .known
                    .get(id)
                    .map(|c| (a.joint, c.clone()))
                    .ok_or_else(|| named(a.joint, format!("unknown command id {id:?}"))),
            })
            .collect()
    }

    /// Plays whose solutions did not all come within [`PENDING_WAIT`]: rejected.
    pub(super) fn expire(&mut self, now: Instant) {
        let (expired, keep): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|(_, _, until)| *until <= now);
        self.pending = keep;
        for (_, req, _) in expired {
            let reason = self.unknown_ids(&req);
            self.reject(req.joined_ids(), reason);
        }
    }
}

#[cfg(test)]
mod tests;
