//! The playback node: `/slew/play` in, 500 Hz setpoints on `/gimbal/commands` out.
//!
//! The setpoint loop runs on a dedicated OS thread ([`run_loop`]) with absolute deadlines
//! `t0 + k dt` on `CLOCK_MONOTONIC` (`clock_nanosleep(TIMER_ABSTIME)`), minimal timer slack and
//! SCHED_FIFO when configured and permitted. Each setpoint's DDS source timestamp is the time
//! of its tick on that grid (system clock), not when it went out ([`machine`]: Stamps). It
//! never blocks on the bus: it queues its setpoints and statuses for a sender thread (normal
//! priority) that owns the DDS writers ([`ports::run_sender`]), and a full queue is counted as
//! a refused publish. Every tick of a
//! command is accounted: sent, late (wake-up later than the threshold; the largest lateness is
//! reported), skipped (deadline passed by more than `skip_after_periods` periods: not sent, the
//! loop jumps to the current tick), failed (publish refused).
//!
//! At start the node waits (at most `playback.resume_wait_s`) for the plant's diagnostics
//! ([`crate::plant`]) and streams from the setpoint the plant holds: a playback restarted
//! after a crash resumes where the servo is, with no jump.
//!
//! Commands are relative moves: setpoint = position before the move + the sampled command
//! ([`Command::setpoint`]). After the move's arrival time the stream goes on for `hold_s`,
//! or until the tail has decayed below `tail_tolerance` if that is later (capped at
//! `tail_cap_s`), then the node is idle. Idle, it keeps streaming the held setpoint on the same
//! 500 Hz grid (`idle = "stream"`, [`IdleMode`]; a command starts on the next tick of that grid,
//! or at its requested start time) or sends nothing (`idle = "silent"`). A Play that arrives
//! while playing is queued or rejected ([`BusyPolicy`]), never interleaved.
//!
//! The parts: this module is the node (subscriptions, the loop thread); `resolve` turns a Play
//! into a [`Job`] (`inline` solves a Play's inline problem off the node's loop, within
//! `serve.budget_s`); [`machine`] is the loop as a state machine, pure but for the [`ports`] it is
//! given (clock, publisher, inbox); [`job`] the command with its length fixed, and the queue;
//! [`report`] the counters; [`settings`] the loop's settings.
//!
//! [`Command::setpoint`]: crate::command::Command::setpoint
//! [`IdleMode`]: crate::config::IdleMode
//! [`BusyPolicy`]: crate::config::BusyPolicy

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::Context;

use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use crate::{plant, rt};
use resolve::Resolver;
use slew_msgs::{DiagnosticArray, Float64MultiArray, Play, PlaybackStatus, Solution};

mod inline;
pub mod job;
pub mod machine;
pub mod ports;
pub mod report;
mod request;
mod resolve;
pub mod settings;
#[cfg(test)]
mod tests;

pub use job::{Job, LoopMsg, MAX_START_AHEAD_NS};
pub use machine::{Machine, Step};
pub use ports::{Clock, DdsSink, DdsWriters, Inbox, RtClock, SenderReport, Sink};
pub use report::{Counters, LoopReport};
pub use settings::LoopSettings;

/// The setpoint loop: [`Machine::step`] until `stop` is set or (idle and silent) the inbox is
/// closed; a command still playing is then reported aborted.
pub fn run_loop<C: Clock, I: Inbox, O: Sink>(
    s: LoopSettings,
    stop: &AtomicBool,
    clock: &mut C,
    inbox: &mut I,
    out: &mut O,
) -> LoopReport {
    let mut m = Machine::new(s);
    while !stop.load(Ordering::Relaxed) {
        if m.step(clock, inbox, out) == Step::Closed {
            break;
        }
    }
    m.finish(clock, out)
}

/// Errors of the playback node.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("the playback thread panicked")]
    Thread,
}

/// Wait until `playback.wait_subscribers` readers have matched the setpoint topic (so that the
/// recorder gets every setpoint the plant gets), at most `playback.wait_subscribers_s`.
pub(crate) async fn wait_for_subscribers(
    commands: &mut dds::StampedPublisher<Float64MultiArray>,
    cfg: &BusConfig,
    stop: &tokio::sync::watch::Receiver<bool>,
) {
    let want = cfg.playback.wait_subscribers;
    if want == 0 {
        return;
    }
    let secs = cfg.playback.wait_subscribers_s;
    let until = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut have = 0;
    while !*stop.borrow() {
        have = commands.subscription_count();
        if have >= want {
            tracing::info!("{} has {have} subscribers: streaming", cfg.topics.commands);
            return;
        }
        if tokio::time::Instant::now() >= until {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if *stop.borrow() {
        return;
    }
    tracing::warn!(
        "{} has {have} of {want} subscribers after {secs} s: streaming anyway",
        cfg.topics.commands
    );
}

/// After the first diagnostics message, the history that comes with it is taken for this
/// long before the newest message is chosen.
const HISTORY_SETTLE: Duration = Duration::from_millis(300);

/// The setpoints the plant says it holds (its transient-local diagnostics, [`crate::plant`]):
/// of the messages that arrive within [`HISTORY_SETTLE`] of the first one, the newest by
/// header stamp; waiting at most `playback.resume_wait_s` for the first. `None` when the
/// plant says nothing in that time.
pub(crate) async fn plant_held_setpoints(
    node: &mut ros2_client::Node,
    cfg: &BusConfig,
    stop: &tokio::sync::watch::Receiver<bool>,
) -> Result<Option<Vec<f64>>, DdsError> {
    let secs = cfg.playback.resume_wait_s;
    if secs <= 0.0 {
        return Ok(None);
    }
    let sub =
        dds::subscription::<DiagnosticArray>(node, &cfg.topics.diagnostics, &cfg.qos.diagnostics)?;
    let mut stream = std::pin::pin!(sub.async_stream());
    let mut stop = stop.clone();
    let deadline = tokio::time::sleep(Duration::from_secs_f64(secs));
    tokio::pin!(deadline);
    // (stamp, values) of the newest message so far
    let mut newest: Option<(slew_msgs::Time, Vec<f64>)> = None;
    loop {
        tokio::select! {
            _ = &mut deadline => return Ok(newest.map(|n| n.1)),
            _ = stop.changed() => return Ok(None),
            Some(r) = stream.next() => {
                if let Ok((d, _)) = r {
                    if let Some(v) = plant::held_setpoints(&d, &cfg.joints.names) {
                        if newest.as_ref().is_none_or(|n| d.header.stamp >= n.0) {
                            if newest.is_none() {
                                deadline.as_mut().reset(tokio::time::Instant::now() + HISTORY_SETTLE);
                            }
                            newest = Some((d.header.stamp, v));
                        }
                    }
                }
            }
        }
    }
}

/// Run the playback node until `stop` changes to `true`.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<LoopReport, PlaybackError> {
    let mut node = dds::node(ctx, "playback")?;
    let mut commands = dds::setpoint_publisher(ctx, &mut node, &cfg)?;
    let status = dds::publisher::<PlaybackStatus>(&mut node, &cfg.topics.status, &cfg.qos.status)?;
    let plays = dds::subscription::<Play>(&mut node, &cfg.topics.play, &cfg.qos.play)?;
    let solutions =
        dds::subscription::<Solution>(&mut node, &cfg.topics.solutions, &cfg.qos.solutions)?;
    dds::spawn_spinner(&mut node)?;

    let mut settings = LoopSettings::from_config(&cfg)?;
    wait_for_subscribers(&mut commands, &cfg, &stop).await;
    match plant_held_setpoints(&mut node, &cfg, &stop).await? {
        Some(v) => {
            tracing::info!("the plant holds {v:?}: the stream starts there");
            settings.initial = v;
        }
        None if cfg.playback.resume_wait_s > 0.0 => tracing::info!(
            "no plant diagnostics within {} s: the stream starts at joints.initial = {}",
            cfg.playback.resume_wait_s,
            cfg.joints.initial
        ),
        None => {}
    }
    let (tx, rx) = mpsc::channel();
    let (out_tx, out_rx) = mpsc::sync_channel(ports::SEND_QUEUE);
    let writers = DdsWriters {
        commands,
        status: Some(status),
    };
    let sender = ports::spawn_sender(out_rx, writers, settings.fifo_priority)
        .map_err(|_| PlaybackError::Thread)?;
    let stop_flag = Arc::new(AtomicBool::new(false));
    let sf = stop_flag.clone();
    let s = settings.clone();
    let handle = std::thread::Builder::new()
        .name("slew-playback".into())
        .spawn(move || {
            let rt = rt::setup_thread(s.fifo_priority);
            let (mut rx, mut out) = (rx, DdsSink { tx: out_tx });
            let mut report = run_loop(s, &sf, &mut RtClock, &mut rx, &mut out);
            report.rt = rt;
            report
        })
        .map_err(|_| PlaybackError::Thread)?;
    tracing::info!(
        "playback ready: {} -> {}",
        cfg.topics.play,
        cfg.topics.commands
    );

    let (solved_tx, mut solved_rx) = tokio::sync::mpsc::unbounded_channel();
    let budget = cfg.serve.budget();
    let names = cfg.joints.names.clone();
    let mut resolver = Resolver::new(settings, names, cfg.playback.hold_s, tx, budget, solved_tx);
    let mut play_stream = std::pin::pin!(plays.async_stream());
    let mut sol_stream = std::pin::pin!(solutions.async_stream());
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            Some(r) = sol_stream.next() => match r {
                Ok((sol, _)) => resolver.on_solution(&sol),
                Err(e) => tracing::warn!("bad solution sample: {e:?}"),
            },
            Some(r) = play_stream.next() => match r {
                Ok((play, _)) => resolver.on_play(play),
                Err(e) => tracing::warn!("bad Play sample: {e:?}"),
            },
            Some(s) = solved_rx.recv() => resolver.on_inline_solved(s),
            _ = tick.tick() => resolver.expire(tokio::time::Instant::now()),
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    drop(resolver); // closes the loop's inbox
    let mut report = tokio::task::spawn_blocking(move || handle.join())
        .await
        .map_err(|_| PlaybackError::Thread)?
        .map_err(|_| PlaybackError::Thread)?;
    // the loop's end of the queue is gone with its thread: the sender ends once it is empty
    report.sender = tokio::task::spawn_blocking(move || sender.join())
        .await
        .map_err(|_| PlaybackError::Thread)?
        .map_err(|_| PlaybackError::Thread)?;
    if report.status_failed > 0 || report.sender.statuses_dropped > 0 {
        tracing::warn!(
            "{} status messages refused by the send queue, {} by the writer",
            report.status_failed,
            report.sender.statuses_dropped
        );
    }
    drop(node);
    Ok(report)
}
