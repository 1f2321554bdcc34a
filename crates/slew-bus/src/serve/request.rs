//! One request's work on a solver thread: parse, look up the cache by normalised request,
//! solve, keep the solution in the cache.

use std::sync::{Arc, Mutex, MutexGuard};

use slew_msgs::Solution;

use super::cache::{neighbour_key, normalised_key, SolutionCache};
use crate::solve::{self, SolveFailure};

/// The cache, shared by the receive path and the solver threads.
pub type SharedCache = Arc<Mutex<SolutionCache>>;

/// The cache, also after a thread panicked holding it (its maps stay consistent: every
/// mutation completes before the lock is released, and no solver code runs under it).
pub fn lock(cache: &SharedCache) -> MutexGuard<'_, SolutionCache> {
    cache.lock().unwrap_or_else(|e| e.into_inner())
}

/// A request's solution: solved now, or found in the cache (as it was first solved, with the
/// `command_id` of that first request).
#[derive(Clone, Debug)]
pub enum Solved {
    Fresh(Solution),
    Cached(Solution),
}

impl Solved {
    /// The solution to send for request `command_id`: a cached one gets that id (every reply
    /// names a command of its own, published on `/slew/solutions` like a fresh one) and a note
    /// naming the request it was solved for; its `solve_time_us` stays that solve's.
    pub fn into_reply(self, command_id: &str) -> Solution {
        match self {
            Solved::Fresh(s) => s,
            Solved::Cached(mut s) => {
                s.notes.push(format!(
                    "served from the solution cache: the same problem and method were solved \
                     as {}",
                    s.command_id
                ));
                s.command_id = command_id.to_string();
                s
            }
        }
    }
}

/// The request `(text, method)` as command `command_id`: checked and parsed as
/// [`solve::solve_text`] does, answered from `cache` when its normalised key is there, else
/// solved (continued from a neighbour in `cache` if there is one) and kept in `cache`.
pub fn solve_cached(
    cache: &SharedCache,
    text: &str,
    method: &str,
    command_id: &str,
) -> Result<Solved, SolveFailure> {
    let (problem, kind) = solve::parse_request(text, method)?;
    let key = normalised_key(&problem, &kind);
    if let Some(k) = &key {
        if let Some(s) = lock(cache).get(k, method, text) {
            return Ok(Solved::Cached(s));
        }
    }
    // a neighbour (the same problem but the move) starts the solve: [`super::cache`]
    let nkey = neighbour_key(&problem, &kind);
    let near = nkey.as_ref().and_then(|k| lock(cache).neighbour(k));
    let (s, own) = solve::solve_near(&problem, &kind, command_id, near.as_ref())?;
    let mut c = lock(cache);
    if let Some(k) = key {
        c.insert(k, method, text, s.clone());
    }
    if let (Some(k), Some(own)) = (nkey, own) {
        c.insert_neighbour(k, own);
    }
    Ok(Solved::Fresh(s))
}

/// Give the calling thread the `nice` value `nice` (Linux: per thread). Best effort: a thread
/// that may not change it keeps its priority.
pub fn set_thread_nice(nice: i32) {
    // SAFETY: gettid and setpriority take no pointers; on Linux PRIO_PROCESS with a thread id
    // sets that thread's nice value only.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, nice);
    }
}
