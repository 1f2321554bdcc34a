//! Replaying a recording in real time, paced by [`crate::pacing::Schedule`].
//!
//! The messages are emitted at their absolute deadlines (`t0 + deadline`, slept on with
//! `std::thread::sleep` to the deadline, never relative to the previous message) into a
//! sink: a new MCAP file ([`replay_to_file`]) whose log and publish times are the emission
//! times, or nothing (a timing rehearsal). The lateness of every emission is reported.
//!
//! Republishing onto the ROS 2 bus uses the same pacing loop ([`run_paced`]); it lives in
//! the module `bus` (feature `bus`).

use std::path::Path;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::error::ReplayError;
use crate::pacing::{Pacing, Schedule};
use crate::read::{MessageRec, Recording};
use crate::stats::Quantiles;

/// What a replay did.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayReport {
    pub messages: u64,
    pub passes: u64,
    pub topics: Vec<String>,
    pub rate: f64,
    pub start_s: f64,
    /// Wall time of the replay (s).
    pub wall_s: f64,
    /// Emission time - deadline (us).
    pub lateness_us: Quantiles,
    /// The file written, if any.
    pub output: Option<String>,
    /// Messages the bus refused (or could not copy verbatim); 0 for file replays.
    pub publish_failures: u64,
}

/// The messages selected for replay, in log-time order (stable for equal times).
pub fn select<'a>(rec: &'a Recording, topics: &[String]) -> Vec<&'a MessageRec> {
    let mut v: Vec<&MessageRec> = rec
        .messages
        .iter()
        .filter(|m| {
            rec.channels
                .get(&m.channel_id)
                .is_some_and(|c| topics.is_empty() || topics.contains(&c.topic))
        })
        .collect();
    v.sort_by_key(|m| m.log_time);
    v
}

/// Run the schedule in real time, calling `emit(message, wall-clock ns)` at each deadline.
/// Returns (emissions, passes, lateness of each emission in us, wall time in s).
pub fn run_paced<'a>(
    msgs: &[&'a MessageRec],
    pacing: &Pacing,
    mut emit: impl FnMut(&'a MessageRec, u64) -> Result<(), ReplayError>,
) -> Result<(u64, u64, Vec<f64>, f64), ReplayError> {
    let times: Vec<u64> = msgs.iter().map(|m| m.log_time).collect();
    let sched = Schedule::new(&times, pacing)?;
    let t0 = Instant::now();
    let mut late = Vec::new();
    let (mut n, mut passes) = (0u64, 0u64);
    for due in sched.iter() {
        let deadline = t0 + Duration::from_nanos(due.deadline_ns);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let at = Instant::now();
        late.push(at.saturating_duration_since(deadline).as_secs_f64() * 1e6);
        emit(msgs[due.message], slew_msgs::system_now_ns())?;
        n += 1;
        passes = due.pass + 1;
    }
    Ok((n, passes, late, t0.elapsed().as_secs_f64()))
}

/// Replay `rec` in real time into a new MCAP at `out` (same schemas, channels, sequence
/// numbers and payload bytes; log and publish time = emission time), or only pace it when
/// `out` is `None`.
pub fn replay_to_file(
    rec: &Recording,
    topics: &[String],
    pacing: &Pacing,
    out: Option<&Path>,
) -> Result<ReplayReport, ReplayError> {
    if pacing.looping && pacing.passes.is_none() && out.is_some() {
        return Err(ReplayError::Conflicting {
            option: "--loop",
            conflict: "into a file needs a number of passes (--passes N)",
        });
    }
    for t in topics {
        if rec.channel_of(t).is_none() {
            return Err(ReplayError::UnknownTopic {
                topic: t.clone(),
                recording: "the recording".into(),
            });
        }
    }
    let msgs = select(rec, topics);
    let mut emitted: Vec<(&MessageRec, u64)> = Vec::new();
    let keep = out.is_some();
    let (n, passes, late, wall) = run_paced(&msgs, pacing, |m, t| {
        if keep {
            emitted.push((m, t));
        }
        Ok(())
    })?;
    if let Some(out) = out {
        crate::recover::write_with(rec, out, emitted.iter().map(|(m, t)| (*m, *t, *t)))?;
    }
    Ok(ReplayReport {
        messages: n,
        passes,
        topics: if topics.is_empty() {
            let mut all: Vec<String> = rec.channels.values().map(|c| c.topic.clone()).collect();
            all.dedup();
            all
        } else {
            topics.to_vec()
        },
        rate: pacing.rate,
        start_s: pacing.start_s,
        wall_s: wall,
        lateness_us: Quantiles::of(late),
        output: out.map(|p| p.display().to_string()),
        publish_failures: 0,
    })
}
