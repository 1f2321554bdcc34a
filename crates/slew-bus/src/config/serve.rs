//! `[serve]`: the solver service's store, admission queue, worker pool, time budget and cache
//! (see [`crate::serve`] for what each bound does under load).

use std::time::Duration;

use serde::Deserialize;

use super::error::{ensure, ConfigError};
use super::playback::check_in;

/// Largest `workers`, `max_abandoned`; largest `queue_depth`, `cache`.
pub const MAX_SERVE_WORKERS: usize = 64;
pub const MAX_SERVE_QUEUE: usize = 4096;

/// Solver service settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServeConfig {
    /// How many solved commands are kept (by id); the oldest is dropped first.
    pub keep: usize,
    /// Solver threads; 0 = one per core but one (at least 1), so that a flood of solves leaves
    /// a core to the bus and the 500 Hz loops.
    pub workers: usize,
    /// Requests that may wait for a worker; one more is refused at once (`error_kind =
    /// "busy"`).
    pub queue_depth: usize,
    /// Time from a request's receipt to its reply (s): a request still waiting or solving then
    /// is answered `error_kind = "timeout"`.
    pub budget_s: f64,
    /// Solves past their budget whose worker slot is released while they finish (their result
    /// is dropped); beyond this many, a late solve keeps its slot until it ends. Solver threads
    /// are at most `workers + max_abandoned`.
    pub max_abandoned: usize,
    /// Solutions kept by normalised request (problem after parsing + kind), least recently
    /// used dropped first; 0 = no cache.
    pub cache: usize,
    /// `nice` value of the solver threads (0..=19; higher = lower priority than the bus).
    pub worker_nice: i32,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            keep: 64,
            workers: 0,
            queue_depth: 32,
            budget_s: 5.0,
            max_abandoned: 1,
            cache: 128,
            worker_nice: 10,
        }
    }
}

impl ServeConfig {
    /// The number of solver threads: `workers`, or for 0 the cores but one (at least 1).
    pub fn worker_count(&self) -> usize {
        if self.workers > 0 {
            return self.workers;
        }
        std::thread::available_parallelism()
            .map_or(1, |n| n.get().saturating_sub(1))
            .max(1)
    }

    /// `budget_s` as a duration (checked at load: finite, 0.001..=3600 s).
    pub fn budget(&self) -> Duration {
        Duration::try_from_secs_f64(self.budget_s).unwrap_or(Duration::from_secs(5))
    }

    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        ensure(
            self.keep >= 1,
            "serve.keep",
            self.keep,
            "at least 1 kept command",
        )?;
        ensure(
            self.workers <= MAX_SERVE_WORKERS,
            "serve.workers",
            self.workers,
            "0 (one per core but one) or 1..=64 solver threads",
        )?;
        ensure(
            (1..=MAX_SERVE_QUEUE).contains(&self.queue_depth),
            "serve.queue_depth",
            self.queue_depth,
            "1..=4096 waiting requests",
        )?;
        check_in(
            "serve.budget_s",
            self.budget_s,
            0.001,
            3600.0,
            "a reply budget of 0.001 to 3600 s",
        )?;
        ensure(
            self.max_abandoned <= MAX_SERVE_WORKERS,
            "serve.max_abandoned",
            self.max_abandoned,
            "0..=64 abandoned solves",
        )?;
        ensure(
            self.cache <= MAX_SERVE_QUEUE,
            "serve.cache",
            self.cache,
            "0 (no cache) ..=4096 cached solutions",
        )?;
        ensure(
            (0..=19).contains(&self.worker_nice),
            "serve.worker_nice",
            self.worker_nice,
            "a nice value 0..=19",
        )
    }
}
