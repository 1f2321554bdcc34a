//! Resolving a Play into a [`Job`] for the loop, on the node's thread: by command id (the
//! solutions seen on `/slew/solutions`; a Play naming one not seen yet waits up to
//! [`PENDING_WAIT`] for it), or by solving its inline problem. What cannot be resolved goes to
//! the loop as [`LoopMsg::Reject`], to be reported aborted in order with the rest.

use std::collections::{HashMap, VecDeque};
use std::sync::mpsc;
use std::time::Duration;

use tokio::time::Instant;

use super::job::{Job, LoopMsg};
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
    known: HashMap<String, Command>,
    order: VecDeque<String>,
    /// Plays naming a command not seen yet (its solution may still be in flight), until when.
    pending: Vec<(Play, Instant)>,
    inline_n: u64,
}

impl Resolver {
    pub(super) fn new(
        settings: LoopSettings,
        default_hold_s: f64,
        tx: mpsc::Sender<LoopMsg>,
    ) -> Resolver {
        Resolver {
            settings,
            default_hold_s,
            tx,
            known: HashMap::new(),
            order: VecDeque::new(),
            pending: Vec::new(),
            inline_n: 0,
        }
    }

    /// The job of `play` with command `c`: its length (the tail's settle time) is fixed here,
    /// before the loop sees it. `hold_s` <= 0 or not finite means the configured default.
    fn job(&self, play: &Play, c: Command, id: String) -> Job {
        let start = (!play.start_time.is_zero()).then(|| play.start_time.to_nanos());
        let hold_s = if play.hold_s > 0.0 && play.hold_s.is_finite() {
            play.hold_s.min(MAX_HOLD_S)
        } else {
            self.default_hold_s
        };
        Job::new(id, c, start, hold_s, &self.settings)
    }

    fn send(&self, m: LoopMsg) {
        // the loop is gone only when the node stops
        let _ = self.tx.send(m);
    }

    fn reject(&self, command_id: String, reason: String) {
        self.send(LoopMsg::Reject { command_id, reason });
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
        for (play, until) in std::mem::take(&mut self.pending) {
            match self.known.get(&play.command_id) {
                Some(c) => self.send(LoopMsg::Play(self.job(
                    &play,
                    c.clone(),
                    play.command_id.clone(),
                ))),
                None => still.push((play, until)),
            }
        }
        self.pending = still;
    }

    /// A Play: by command id (now, or pending), or with an inline problem, solved on a blocking
    /// task (id `play-<pid>-<n>`).
    pub(super) async fn on_play(&mut self, play: Play) {
        if !play.command_id.is_empty() {
            match self.known.get(&play.command_id) {
                Some(c) => {
                    let job = self.job(&play, c.clone(), play.command_id.clone());
                    self.send(LoopMsg::Play(job));
                }
                None => self.pending.push((play, Instant::now() + PENDING_WAIT)),
            }
            return;
        }
        if play.problem_toml.is_empty() {
            let reason = "Play has neither command_id nor problem_toml";
            self.reject(String::new(), reason.into());
            return;
        }
        self.inline_n += 1;
        let id = format!("play-{}-{}", std::process::id(), self.inline_n);
        let (text, method, id2) = (play.problem_toml.clone(), play.method.clone(), id.clone());
        let solved =
            tokio::task::spawn_blocking(move || crate::solve::solve_text(&text, &method, &id2))
                .await;
        match solved {
            Ok(Ok(sol)) => match command::from_msg(&sol) {
                Ok(c) => self.send(LoopMsg::Play(self.job(&play, c, id))),
                Err(e) => self.reject(id, e.to_string()),
            },
            Ok(Err(e)) => self.reject(id, e.to_string()),
            Err(_) => self.reject(id, "solver task failed".into()),
        }
    }

    /// Plays whose solution did not come within [`PENDING_WAIT`]: rejected.
    pub(super) fn expire(&mut self, now: Instant) {
        let (expired, keep): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|(_, until)| *until <= now);
        self.pending = keep;
        for (play, _) in expired {
            let reason = format!("unknown command id {:?}", play.command_id);
            self.reject(play.command_id, reason);
        }
    }
}
