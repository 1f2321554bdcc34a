//! Resolving a Play into a [`Job`] for the loop, on the node's thread: by command id (the
//! solutions seen on `/slew/solutions`; a Play naming one not seen yet waits up to
//! [`PENDING_WAIT`] for it), or by solving its inline problem. What cannot be resolved goes to
//! the loop as [`LoopMsg::Reject`], to be reported aborted in order with the rest.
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
    /// The inline solver task ([`inline::spawn_solver`]).
    solver: tokio::sync::mpsc::UnboundedSender<InlineRequest>,
    /// Messages in arrival order from the first inline problem still solving (`None`) on.
    ordered: VecDeque<(u64, Option<LoopMsg>)>,
    next_seq: u64,
}

impl Resolver {
    /// `budget`: how long an inline problem may take to solve; outcomes come back on
    /// `solved`, to be handed to [`Resolver::on_inline_solved`]. Starts the inline solver task
    /// on the current tokio runtime.
    pub(super) fn new(
        settings: LoopSettings,
        default_hold_s: f64,
        tx: mpsc::Sender<LoopMsg>,
        budget: Duration,
        solved: tokio::sync::mpsc::UnboundedSender<InlineSolved>,
    ) -> Resolver {
        Resolver {
            settings,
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

    /// A Play: by command id (now, or pending), or with an inline problem, solved off this
    /// loop (id `play-<pid>-<n>`; its outcome comes back to [`Resolver::on_inline_solved`]).
    pub(super) fn on_play(&mut self, play: Play) {
        if !play.command_id.is_empty() {
            match self.known.get(&play.command_id) {
                Some(c) => {
                    let job = self.job(&play, c.clone(), play.command_id.clone());
                    self.in_order(LoopMsg::Play(job));
                }
                None => self.pending.push((play, Instant::now() + PENDING_WAIT)),
            }
            return;
        }
        if play.problem_toml.is_empty() {
            let reason = "Play has neither command_id nor problem_toml";
            self.in_order(LoopMsg::Reject {
                command_id: String::new(),
                reason: reason.into(),
            });
            return;
        }
        self.inline_n += 1;
        let id = format!("play-{}-{}", std::process::id(), self.inline_n);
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
            id,
            received,
        };
        if let Err(e) = self.solver.send(r) {
            // the solver task is gone only if it panicked
            self.on_inline_solved(InlineSolved {
                seq,
                play: e.0.play,
                id: e.0.id,
                result: Err("solver task failed".into()),
            });
        }
    }

    /// An inline problem's outcome: its job (or reject) takes its place in arrival order; the
    /// messages from the front that are ready go to the loop.
    pub(super) fn on_inline_solved(&mut self, s: InlineSolved) {
        let m = match s.result {
            Ok(sol) => match command::from_msg(&sol) {
                Ok(c) => LoopMsg::Play(self.job(&s.play, c, s.id)),
                Err(e) => LoopMsg::Reject {
                    command_id: s.id,
                    reason: e.to_string(),
                },
            },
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

#[cfg(test)]
mod tests {
    use super::*;

    fn resolver() -> (Resolver, mpsc::Receiver<LoopMsg>) {
        let (r, rx, _) = resolver_with(Duration::from_secs(5));
        (r, rx)
    }

    type Solved = tokio::sync::mpsc::UnboundedReceiver<InlineSolved>;

    fn resolver_with(budget: Duration) -> (Resolver, mpsc::Receiver<LoopMsg>, Solved) {
        let s = LoopSettings {
            queue_depth: 4,
            sample_capacity: 16,
            ..LoopSettings::default()
        };
        let (tx, rx) = mpsc::channel();
        let (solved, solved_rx) = tokio::sync::mpsc::unbounded_channel();
        (Resolver::new(s, 0.199, tx, budget, solved), rx, solved_rx)
    }

    fn solution(id: &str) -> Solution {
        Solution {
            command_id: id.into(),
            switch_times: vec![0.0, 0.01],
            amplitudes: vec![1.0, -0.5],
            ..Default::default()
        }
    }

    fn summary(m: LoopMsg) -> (String, Result<u64, String>) {
        match m {
            LoopMsg::Play(j) => (j.command_id().to_string(), Ok(j.n_ticks())),
            LoopMsg::Reject { command_id, reason } => (command_id, Err(reason)),
        }
    }

    #[tokio::test]
    async fn plays_by_id_now_later_or_never() {
        let (mut r, rx) = resolver();
        r.on_solution(&solution("a"));
        // known: played at once, with its hold (10 ms + 0.499 s: n = ceil(254.5) + 1)
        let hold = |id: &str, hold_s: f64| Play {
            command_id: id.into(),
            hold_s,
            ..Default::default()
        };
        r.on_play(hold("a", 0.499));
        assert_eq!(summary(rx.try_recv().unwrap()), ("a".into(), Ok(256)));
        // hold 0, negative or not finite: the default 0.199 s (n = ceil(104.5) + 1)
        for h in [0.0, -1.0, f64::NAN] {
            r.on_play(hold("a", h));
            assert_eq!(summary(rx.try_recv().unwrap()), ("a".into(), Ok(106)));
        }
        // unknown: waits for its solution
        r.on_play(hold("b", 0.499));
        r.on_play(hold("c", 0.499));
        assert!(rx.try_recv().is_err());
        r.on_solution(&solution("b"));
        assert_eq!(summary(rx.try_recv().unwrap()), ("b".into(), Ok(256)));
        assert!(rx.try_recv().is_err());
        // ... at most PENDING_WAIT
        r.expire(Instant::now());
        assert!(rx.try_recv().is_err());
        r.expire(Instant::now() + PENDING_WAIT);
        assert_eq!(
            summary(rx.try_recv().unwrap()),
            ("c".into(), Err("unknown command id \"c\"".into()))
        );
        // neither id nor problem
        r.on_play(Play::default());
        assert_eq!(
            summary(rx.try_recv().unwrap()),
            (
                String::new(),
                Err("Play has neither command_id nor problem_toml".into())
            )
        );
        // a solution that cannot be played is not remembered
        r.on_solution(&Solution {
            command_id: "bad".into(),
            ..Default::default()
        });
        r.on_play(hold("bad", 0.499));
        assert!(rx.try_recv().is_err());
    }

    const INLINE: &str = "[system]\npoles = [[-1.0, 0.0], [-2.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.25\n";

    fn inline_play() -> Play {
        Play {
            problem_toml: INLINE.into(),
            hold_s: 0.1,
            ..Default::default()
        }
    }

    #[tokio::test]
    async fn an_inline_problem_is_solved_off_the_loop_and_keeps_its_place() {
        let (mut r, rx, mut solved) = resolver_with(Duration::from_secs(30));
        r.on_solution(&solution("a"));
        // on_play hands the problem to the solver task; the Play by id after it waits for it
        r.on_play(inline_play());
        r.on_play(Play {
            command_id: "a".into(),
            hold_s: 0.1,
            ..Default::default()
        });
        assert!(rx.try_recv().is_err());
        r.on_inline_solved(solved.recv().await.unwrap());
        let first = summary(rx.try_recv().unwrap());
        assert!(first.0.starts_with("play-") && first.1.is_ok(), "{first:?}");
        assert_eq!(summary(rx.try_recv().unwrap()).0, "a");
        // nothing held any more: a Play by id goes at once
        r.on_play(Play {
            command_id: "a".into(),
            ..Default::default()
        });
        assert_eq!(summary(rx.try_recv().unwrap()).0, "a");
        // a bad problem comes back as a reject with the solver's reason
        r.on_play(Play {
            problem_toml: "[system\n".into(),
            ..Default::default()
        });
        r.on_inline_solved(solved.recv().await.unwrap());
        let (_, e) = summary(rx.try_recv().unwrap());
        assert!(e.is_err(), "{e:?}");
    }

    #[tokio::test]
    async fn an_inline_solve_past_the_budget_is_rejected_by_the_budget() {
        let (mut r, rx, mut solved) = resolver_with(Duration::from_nanos(1));
        r.on_play(inline_play());
        r.on_inline_solved(solved.recv().await.unwrap());
        let (id, e) = summary(rx.try_recv().unwrap());
        assert!(id.starts_with("play-"));
        let e = e.unwrap_err();
        assert!(e.contains("timeout") && e.contains("serve.budget_s"), "{e}");
    }
}
