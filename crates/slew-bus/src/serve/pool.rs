//! Admission and the solver workers: a bounded queue in front of a bounded pool of blocking
//! threads, and a reply budget per request. Pure but for tokio: the node hands it closures, the
//! tests hand it fakes with controlled durations.
//!
//! Contract, for a request received at `t0` with budget `B` ([`Limits`]):
//! - [`Pool::submit`] decides at once: with `queue_depth` requests already waiting for a
//!   worker it refuses ([`Busy`]), else the request takes a queue slot;
//! - it waits for one of `workers` worker permits until `t0 + B`; past that it ends
//!   [`Finished::Timeout`] in [`Stage::Waiting`] (the solve never starts);
//! - with a permit, the closure runs on a blocking thread (`spawn_blocking`); if it returns
//!   before `t0 + B` the request ends [`Finished::Done`], if it panics [`Finished::Panicked`];
//! - otherwise it ends [`Finished::Timeout`] in [`Stage::Solving`] at `t0 + B`. A running solve
//!   cannot be cancelled: it is *abandoned*, its result (when it comes) is handed to the
//!   `late` closure and dropped from the reply. Up to `max_abandoned` abandoned solves give
//!   their worker permit back at once (so later requests get a worker); beyond that, an
//!   abandoned solve keeps its permit until it ends. Blocking threads running solves are
//!   therefore at most `workers + max_abandoned`, requests held at most `queue_depth` waiting
//!   plus `workers + max_abandoned` solving.

use std::future::Future;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::{oneshot, OwnedSemaphorePermit, Semaphore};
use tokio::time::Instant;

/// The bounds of a [`Pool`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Worker permits (concurrent solves), at least 1.
    pub workers: usize,
    /// Requests that may wait for a permit.
    pub queue_depth: usize,
    /// From receipt to reply.
    pub budget: Duration,
    /// Abandoned solves that give their permit back.
    pub max_abandoned: usize,
}

/// A refusal of [`Pool::submit`]: `queue_depth` requests already wait for `workers` workers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the solver queue is full: {queue_depth} requests already wait for {workers} worker(s) (serve.queue_depth = {queue_depth}); retry later")]
pub struct Busy {
    pub queue_depth: usize,
    pub workers: usize,
}

/// Where a request was when its budget ran out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Waiting for a worker: it was never solved.
    Waiting,
    /// Solving: the solve goes on, abandoned; its result is dropped.
    Solving,
}

/// How a submitted request ended.
#[derive(Debug)]
pub enum Finished<T> {
    /// The closure returned `value` within the budget.
    Done {
        value: T,
        waited: Duration,
        ran: Duration,
    },
    /// The budget ran out (see [`Stage`]).
    Timeout {
        stage: Stage,
        budget: Duration,
        waited: Duration,
    },
    /// The closure panicked.
    Panicked,
}

/// Counters of a [`Pool`] (a snapshot).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PoolStats {
    /// Requests admitted / refused busy.
    pub admitted: u64,
    pub busy: u64,
    /// Budgets that ran out waiting / solving.
    pub timeout_waiting: u64,
    pub timeout_solving: u64,
    /// Abandoned solves that finished later (their results dropped from the reply).
    pub late_results: u64,
    /// Abandoned solves still running, and the most at any time.
    pub abandoned: u64,
    pub abandoned_peak: u64,
    /// Requests waiting for a worker now, and the most at any time.
    pub waiting: u64,
    pub waiting_peak: u64,
}

#[derive(Debug, Default)]
struct Counters {
    admitted: AtomicU64,
    busy: AtomicU64,
    timeout_waiting: AtomicU64,
    timeout_solving: AtomicU64,
    late_results: AtomicU64,
    abandoned: AtomicU64,
    abandoned_peak: AtomicU64,
    waiting: AtomicUsize,
    waiting_peak: AtomicUsize,
}

/// The admission queue and the worker pool (module doc).
#[derive(Clone, Debug)]
pub struct Pool {
    limits: Limits,
    workers: Arc<Semaphore>,
    abandon: Arc<Semaphore>,
    counters: Arc<Counters>,
}

/// A queue slot, given back when the request gets a worker or ends.
struct Slot(Arc<Counters>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.waiting.fetch_sub(1, Ordering::AcqRel);
    }
}

/// What keeps an abandoned solve accounted until it ends.
enum Held {
    /// An abandon permit (the worker permit was given back).
    Abandoned(OwnedSemaphorePermit),
    /// The worker permit itself (no abandon permit was free).
    Worker(OwnedSemaphorePermit),
}

impl Pool {
    pub fn new(limits: Limits) -> Pool {
        let limits = Limits {
            workers: limits.workers.max(1),
            ..limits
        };
        Pool {
            workers: Arc::new(Semaphore::new(limits.workers)),
            abandon: Arc::new(Semaphore::new(limits.max_abandoned)),
            counters: Arc::default(),
            limits,
        }
    }

    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// Admit `job` for a request received at `received`, or refuse it at once (module doc).
    /// The returned future ends by the budget (`received + budget`, plus scheduling); dropping
    /// it before it ends gives the queue slot back (a running solve is then abandoned).
    /// `late` gets the result of an abandoned solve.
    pub fn submit<T, F, L>(
        &self,
        received: Instant,
        job: F,
        late: L,
    ) -> Result<impl Future<Output = Finished<T>> + Send + 'static, Busy>
    where
        T: Send + 'static,
        F: FnOnce() -> T + Send + 'static,
        L: FnOnce(T) + Send + 'static,
    {
        let c = self.counters.clone();
        let depth = self.limits.queue_depth;
        let admitted = c
            .waiting
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |w| {
                (w < depth).then_some(w + 1)
            });
        let Ok(before) = admitted else {
            c.busy.fetch_add(1, Ordering::Relaxed);
            return Err(Busy {
                queue_depth: depth,
                workers: self.limits.workers,
            });
        };
        c.admitted.fetch_add(1, Ordering::Relaxed);
        c.waiting_peak.fetch_max(before + 1, Ordering::Relaxed);
        let slot = Slot(c.clone());
        let (workers, abandon, budget) = (
            self.workers.clone(),
            self.abandon.clone(),
            self.limits.budget,
        );
        Ok(async move {
            let deadline = received + budget;
            let permit = match tokio::time::timeout_at(deadline, workers.acquire_owned()).await {
                Ok(Ok(p)) => p,
                // the semaphore is never closed; treat it like a timeout if it were
                Ok(Err(_)) | Err(_) => {
                    c.timeout_waiting.fetch_add(1, Ordering::Relaxed);
                    return Finished::Timeout {
                        stage: Stage::Waiting,
                        budget,
                        waited: received.elapsed(),
                    };
                }
            };
            drop(slot);
            let (started, waited) = (Instant::now(), received.elapsed());
            let (tx, mut rx) = oneshot::channel();
            tokio::task::spawn_blocking(move || {
                // a panic drops `tx`: the receiver sees the channel closed
                let _ = tx.send(job());
            });
            match tokio::time::timeout_at(deadline, &mut rx).await {
                Ok(Ok(value)) => Finished::Done {
                    value,
                    waited,
                    ran: started.elapsed(),
                },
                Ok(Err(_)) => Finished::Panicked,
                Err(_) => {
                    c.timeout_solving.fetch_add(1, Ordering::Relaxed);
                    let held = match abandon.try_acquire_owned() {
                        Ok(a) => {
                            drop(permit);
                            Held::Abandoned(a)
                        }
                        Err(_) => Held::Worker(permit),
                    };
                    let now = c.abandoned.fetch_add(1, Ordering::AcqRel) + 1;
                    c.abandoned_peak.fetch_max(now, Ordering::Relaxed);
                    let c2 = c.clone();
                    tokio::spawn(async move {
                        if let Ok(v) = rx.await {
                            c2.late_results.fetch_add(1, Ordering::Relaxed);
                            late(v);
                        }
                        c2.abandoned.fetch_sub(1, Ordering::AcqRel);
                        match held {
                            Held::Abandoned(p) | Held::Worker(p) => drop(p),
                        }
                    });
                    Finished::Timeout {
                        stage: Stage::Solving,
                        budget,
                        waited,
                    }
                }
            }
        })
    }

    /// The counters now.
    pub fn stats(&self) -> PoolStats {
        let c = &self.counters;
        let get = |a: &AtomicU64| a.load(Ordering::Acquire);
        PoolStats {
            admitted: get(&c.admitted),
            busy: get(&c.busy),
            timeout_waiting: get(&c.timeout_waiting),
            timeout_solving: get(&c.timeout_solving),
            late_results: get(&c.late_results),
            abandoned: get(&c.abandoned),
            abandoned_peak: get(&c.abandoned_peak),
            waiting: c.waiting.load(Ordering::Acquire) as u64,
            waiting_peak: c.waiting_peak.load(Ordering::Acquire) as u64,
        }
    }
}

impl<T> Finished<T> {
    /// The `(error_kind, error_message)` of a reply that carries no result of the closure.
    pub fn refusal(&self) -> Option<(&'static str, String)> {
        match self {
            Finished::Done { .. } => None,
            Finished::Panicked => Some(("internal", "the solver task panicked".into())),
            Finished::Timeout {
                stage: Stage::Waiting,
                budget,
                waited,
            } => Some((
                "timeout",
                format!(
                    "no solver worker became free within the budget of {} s (waited {:.3} s; \
                     serve.budget_s); the request was not solved",
                    budget.as_secs_f64(),
                    waited.as_secs_f64()
                ),
            )),
            Finished::Timeout {
                stage: Stage::Solving,
                budget,
                waited,
            } => Some((
                "timeout",
                format!(
                    "the solve did not finish within the budget of {} s (waited {:.3} s for a \
                     worker; serve.budget_s); it was abandoned and its late result is dropped",
                    budget.as_secs_f64(),
                    waited.as_secs_f64()
                ),
            )),
        }
    }
}
