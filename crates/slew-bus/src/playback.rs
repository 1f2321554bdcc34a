//! The playback node: `/slew/play` in, 500 Hz setpoints on `/gimbal/commands` out.
//!
//! The setpoint loop runs on a dedicated OS thread ([`run_loop`]) with absolute deadlines
//! `t0 + k dt` on `CLOCK_MONOTONIC` (`clock_nanosleep(TIMER_ABSTIME)`), minimal timer slack and
//! SCHED_FIFO when configured and permitted. It never blocks on the bus: the publisher's QoS
//! fails fast when the send window is full, and the loop counts the failure. Every tick of a
//! command is accounted: sent, late (wake-up later than the threshold; the largest lateness is
//! reported), skipped (deadline passed by more than `skip_after_periods` periods: not sent, the
//! loop jumps to the current tick), failed (publish refused).
//!
//! Commands are relative moves: setpoint = position before the move + the sampled command
//! ([`CommandProfile::setpoint`]). After the move's arrival time the stream goes on for `hold_s`,
//! or until the tail has decayed below `tail_tolerance` if that is later (capped at
//! `tail_cap_s`), then the node is idle. Idle, it keeps streaming the held setpoint on the same
//! 500 Hz grid (`idle = "stream"`, [`IdleMode`]; a command starts on the next tick of that grid,
//! or at its requested start time) or sends nothing (`idle = "silent"`). A Play that arrives
//! while playing is queued or rejected ([`BusyPolicy`]), never interleaved.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{Context, Publisher};

use crate::command::CommandProfile;
use crate::config::{BusConfig, BusyPolicy, IdleMode, PlaybackConfig, Sampling};
use crate::dds::{self, DdsError};
use crate::rt;
use slew_msgs::{Float64MultiArray, Play, PlaybackStatus, Solution, Time};

/// A Play whose start time is further ahead than this is rejected (it would block the queue).
pub const MAX_START_AHEAD_NS: u64 = 60_000_000_000;

/// Extra distance (beyond half a period) between the last idle setpoint and a command's first.
const SEPARATION_MARGIN_NS: u64 = 50_000;

/// A command ready to play.
#[derive(Clone, Debug)]
pub struct Job {
    pub command_id: String,
    pub profile: CommandProfile,
    /// Tick 0 due at this system time (ns since epoch); `None` = as soon as possible.
    pub start_system_ns: Option<u64>,
    /// Seconds of final value after arrival.
    pub hold_s: f64,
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

/// Totals over the life of the loop, returned when it stops.
#[derive(Clone, Debug, Default)]
pub struct LoopReport {
    pub commands: u64,
    pub ticks_sent: u64,
    pub ticks_late: u64,
    pub ticks_skipped: u64,
    pub ticks_failed: u64,
    /// Held setpoints streamed between commands (`idle = "stream"`) ...
    pub idle_ticks: u64,
    /// ... of which refused by the publisher ...
    pub idle_failed: u64,
    /// ... and idle ticks skipped because the loop woke more than `skip_after_periods` late.
    pub idle_skipped: u64,
    /// Wake-up lateness of every sent command tick (us), up to the preallocated capacity.
    pub lateness_us: Vec<f32>,
    /// Wake-to-wake period error of consecutive ticks (us), same capacity.
    pub period_error_us: Vec<f32>,
    /// Duration of each setpoint `publish()` call (us), same capacity.
    pub publish_us: Vec<f32>,
    pub rt: rt::RtSetup,
}

impl LoopReport {
    /// p50 / p99 / max of a timing sample (us), for the exit summary.
    pub fn stats(v: &[f32]) -> (f64, f64, f64) {
        let mut s: Vec<f64> = v.iter().map(|x| f64::from(x.abs())).collect();
        s.sort_by(f64::total_cmp);
        (
            rt::percentile(&s, 50.0),
            rt::percentile(&s, 99.0),
            s.last().copied().unwrap_or(f64::NAN),
        )
    }
}

/// Per-command counters.
#[derive(Clone, Debug, Default)]
struct Counters {
    sent: u64,
    late: u64,
    skipped: u64,
    failed: u64,
    max_lateness_us: f64,
}

/// The loop thread's settings.
#[derive(Clone, Debug)]
pub struct LoopSettings {
    pub dt: f64,
    pub sampling: Sampling,
    pub busy: BusyPolicy,
    pub queue_depth: usize,
    pub late_threshold_ns: u64,
    /// A tick later than this is skipped (not sent) and the loop jumps to the current tick;
    /// later ticks below it are sent late (the plant steps once per setpoint, so a late
    /// setpoint still holds for exactly one period of simulated time).
    pub skip_after_ns: u64,
    pub status_every_ticks: u64,
    /// The stream lasts until the tail envelope is below this (command units) ...
    pub tail_tolerance: f64,
    /// ... or this many seconds after arrival at most.
    pub tail_cap_s: f64,
    pub fifo_priority: Option<i32>,
    pub idle: IdleMode,
    pub joints: usize,
    pub driven: usize,
    pub initial: f64,
    /// Preallocated capacity of the timing samples.
    pub sample_capacity: usize,
}

impl LoopSettings {
    /// From the configuration.
    pub fn from_config(cfg: &BusConfig) -> Result<LoopSettings, DdsError> {
        let p: &PlaybackConfig = &cfg.playback;
        Ok(LoopSettings {
            dt: 1.0 / p.rate_hz,
            sampling: p.sampling,
            busy: p.busy,
            queue_depth: p.queue_depth,
            late_threshold_ns: (p.late_threshold_us * 1e3) as u64,
            skip_after_ns: ((p.skip_after_periods.max(1.0) / p.rate_hz) * 1e9) as u64,
            status_every_ticks: p.status_every_ticks.max(1),
            tail_tolerance: p.tail_tolerance,
            tail_cap_s: p.tail_cap_s,
            fifo_priority: (p.sched_fifo_priority > 0).then_some(p.sched_fifo_priority),
            idle: p.idle,
            joints: cfg.joints.names.len(),
            driven: cfg.joints.driven_index()?,
            initial: cfg.joints.initial,
            sample_capacity: 1 << 16,
        })
    }
}

struct Playing {
    job: Job,
    t0_mono: u64,
    start_time: Time,
    k: u64,
    n_ticks: u64,
    base: f64,
    last_value: f64,
    last_wake: Option<u64>,
    c: Counters,
}

/// The setpoint loop. Runs until `stop` is set or `rx` is disconnected (an active command is
/// then reported aborted). `publish` and `status` are called from this thread only.
pub fn run_loop(
    s: LoopSettings,
    rx: mpsc::Receiver<LoopMsg>,
    stop: Arc<AtomicBool>,
    commands: Publisher<Float64MultiArray>,
    status: Publisher<PlaybackStatus>,
) -> LoopReport {
    let mut report = LoopReport {
        rt: rt::setup_thread(s.fifo_priority),
        lateness_us: Vec::with_capacity(s.sample_capacity),
        period_error_us: Vec::with_capacity(s.sample_capacity),
        publish_us: Vec::with_capacity(s.sample_capacity),
        ..Default::default()
    };
    let dt_ns = (s.dt * 1e9).round() as u64;
    let mut queue: VecDeque<Job> = VecDeque::with_capacity(s.queue_depth);
    let mut values = vec![s.initial; s.joints.max(1)];
    let mut held = s.initial;
    let mut playing: Option<Playing> = None;
    let idle_stream = s.idle == IdleMode::Stream;
    // the deadline of the next idle tick (the grid the stream is on)
    let mut idle_next: Option<u64> = None;
    // when the last idle publish() returned: a command's first tick comes more than half a
    // period after it, so the command's setpoints are told apart from the idle stream by
    // their source timestamps alone (the analysis counts setpoints from start_time - dt/2)
    let mut idle_last_end: Option<u64> = None;
    let mut msg = Float64MultiArray {
        data: values.clone(),
        ..Default::default()
    };
    let send_status =
        |st: &Publisher<PlaybackStatus>, p: &Playing, state: u8, queued: usize, message: &str| {
            let progress = if p.job.profile.arrival_time > 0.0 {
                ((p.k as f64 * s.dt) / p.job.profile.arrival_time).min(1.0)
            } else {
                1.0
            };
            let m = PlaybackStatus {
                stamp: Time::now(),
                command_id: p.job.command_id.clone(),
                state,
                progress,
                ticks_sent: p.c.sent,
                ticks_late: p.c.late,
                ticks_skipped: p.c.skipped,
                ticks_failed: p.c.failed,
                max_lateness_us: p.c.max_lateness_us,
                start_time: p.start_time,
                queued: queued as u32,
                message: message.to_string(),
            };
            if st.publish(m).is_err() {
                tracing::warn!("status publish refused");
            }
        };
    let reject = |st: &Publisher<PlaybackStatus>, id: &str, reason: &str, queued: usize| {
        let m = PlaybackStatus {
            stamp: Time::now(),
            command_id: id.to_string(),
            state: PlaybackStatus::STATE_ABORTED,
            queued: queued as u32,
            message: reason.to_string(),
            ..Default::default()
        };
        tracing::warn!("play {id:?} rejected: {reason}");
        let _ = st.publish(m);
    };
    // Handle one incoming message (never blocks).
    let on_msg = |m: LoopMsg, playing: bool, queue: &mut VecDeque<Job>| match m {
        LoopMsg::Reject { command_id, reason } => {
            reject(&status, &command_id, &reason, queue.len())
        }
        LoopMsg::Play(job) => {
            if playing && s.busy == BusyPolicy::Reject {
                reject(
                    &status,
                    &job.command_id,
                    "busy: a command is playing (busy = \"reject\")",
                    queue.len(),
                );
            } else if queue.len() >= s.queue_depth {
                reject(&status, &job.command_id, "queue full", queue.len());
            } else {
                queue.push_back(job);
            }
        }
    };

    loop {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let Some(p) = playing.as_mut() else {
            // idle: start the next job when its tick is due, else stream the held setpoint
            // (idle = "stream") or wait for work (idle = "silent", not a real-time phase)
            if let Some(job) = queue.front() {
                let now_mono = rt::monotonic_now_ns();
                let now_sys = rt::system_now_ns();
                if job
                    .start_system_ns
                    .is_some_and(|st| st > now_sys + MAX_START_AHEAD_NS)
                {
                    let id = job.command_id.clone();
                    queue.pop_front();
                    reject(
                        &status,
                        &id,
                        "start_time is more than 60 s ahead",
                        queue.len(),
                    );
                    continue;
                }
                let lead = 2 * dt_ns; // time to get the first tick out on schedule
                let earliest = match idle_next {
                    Some(n) if idle_stream => n,
                    _ => now_mono + lead,
                };
                let t0 = match job.start_system_ns {
                    Some(st) if st > now_sys + lead => (now_mono + (st - now_sys)).max(earliest),
                    _ => earliest,
                };
                // streaming: a start time between two idle ticks snaps to the nearer one
                let due = !idle_stream || t0 <= earliest + dt_ns / 2;
                if let (true, Some(job)) = (due, queue.pop_front()) {
                    let mut t0 = if idle_stream { earliest } else { t0 };
                    if let Some(end) = idle_last_end {
                        while t0 <= end + dt_ns / 2 + SEPARATION_MARGIN_NS {
                            t0 += dt_ns; // the idle tick went out late: leave one grid slot out
                        }
                    }
                    // play the tail until it has decayed (stopping earlier truncates the command)
                    let tail_s = job.profile.tail_settle_time(s.tail_tolerance, s.tail_cap_s);
                    let after = job.hold_s.max(0.0).max(tail_s);
                    let n_ticks = ((job.profile.arrival_time + after) / s.dt).ceil() as u64 + 1;
                    let start_time = Time::from_nanos((now_sys + t0).saturating_sub(now_mono));
                    let pl = Playing {
                        job,
                        t0_mono: t0,
                        start_time,
                        k: 0,
                        n_ticks,
                        base: held,
                        last_value: held,
                        last_wake: None,
                        c: Counters::default(),
                    };
                    report.commands += 1;
                    send_status(&status, &pl, PlaybackStatus::STATE_PLAYING, queue.len(), "");
                    playing = Some(pl);
                    continue;
                }
            }
            if idle_stream {
                let deadline = *idle_next.get_or_insert_with(|| rt::monotonic_now_ns() + dt_ns);
                rt::sleep_until_ns(deadline);
                values[s.driven] = held;
                msg.data.clear();
                msg.data.extend_from_slice(&values);
                report.idle_ticks += 1;
                if commands.publish(msg.clone()).is_err() {
                    report.idle_failed += 1;
                }
                idle_last_end = Some(rt::monotonic_now_ns());
                while let Ok(m) = rx.try_recv() {
                    on_msg(m, false, &mut queue);
                }
                let mut next = deadline + dt_ns;
                let now = rt::monotonic_now_ns();
                if now >= next + s.skip_after_ns {
                    let behind = (now - next) / dt_ns;
                    next += behind * dt_ns;
                    report.idle_skipped += behind;
                }
                idle_next = Some(next);
                continue;
            }
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(m) => on_msg(m, false, &mut queue),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            continue;
        };

        // playing: one tick
        let deadline = p.t0_mono + p.k * dt_ns;
        rt::sleep_until_ns(deadline);
        let wake = rt::monotonic_now_ns();
        let lateness = wake.saturating_sub(deadline);
        // the wake-up lateness as it happened (reported), before any skip re-aligns the tick
        let raw_late_us = lateness as f64 / 1e3;
        if lateness >= s.skip_after_ns {
            // hopelessly behind: skip to the current tick, keep the grid
            let behind = lateness / dt_ns;
            let behind = behind.min(p.n_ticks.saturating_sub(p.k + 1));
            p.k += behind;
            p.c.skipped += behind;
            report.ticks_skipped += behind;
        }
        let rel = p.job.profile.setpoint(p.k, s.dt, s.sampling);
        let v = p.base + rel;
        values[s.driven] = v;
        msg.data.clear();
        msg.data.extend_from_slice(&values);
        let before_publish = rt::monotonic_now_ns();
        let result = commands.publish(msg.clone());
        if report.publish_us.len() < report.publish_us.capacity() {
            let d = rt::monotonic_now_ns().saturating_sub(before_publish);
            report.publish_us.push(d as f32 / 1e3);
        }
        match result {
            Ok(()) => {
                p.c.sent += 1;
                report.ticks_sent += 1;
            }
            Err(_) => {
                p.c.failed += 1;
                report.ticks_failed += 1;
            }
        }
        p.last_value = v;
        if raw_late_us * 1e3 > s.late_threshold_ns as f64 {
            p.c.late += 1;
            report.ticks_late += 1;
        }
        p.c.max_lateness_us = p.c.max_lateness_us.max(raw_late_us);
        if report.lateness_us.len() < report.lateness_us.capacity() {
            report.lateness_us.push(raw_late_us as f32);
        }
        if let Some(prev) = p.last_wake {
            if report.period_error_us.len() < report.period_error_us.capacity() {
                let e = (wake as f64 - prev as f64 - dt_ns as f64) / 1e3;
                report.period_error_us.push(e as f32);
            }
        }
        p.last_wake = Some(wake);
        while let Ok(m) = rx.try_recv() {
            on_msg(m, true, &mut queue);
        }
        p.k += 1;
        if p.k >= p.n_ticks {
            held = p.last_value;
            // the idle stream goes on on the command's grid
            idle_next = Some(p.t0_mono + p.k * dt_ns);
            send_status(&status, p, PlaybackStatus::STATE_DONE, queue.len(), "");
            tracing::info!(
                "played {}: {} sent, {} late, {} skipped, {} failed, max lateness {:.0} us",
                p.job.command_id,
                p.c.sent,
                p.c.late,
                p.c.skipped,
                p.c.failed,
                p.c.max_lateness_us
            );
            playing = None;
        } else if p.k % s.status_every_ticks == 0 {
            send_status(&status, p, PlaybackStatus::STATE_PLAYING, queue.len(), "");
        }
    }
    if let Some(p) = playing.as_ref() {
        send_status(
            &status,
            p,
            PlaybackStatus::STATE_ABORTED,
            queue.len(),
            "playback stopped",
        );
    }
    report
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
async fn wait_for_subscribers(
    commands: &Publisher<Float64MultiArray>,
    node: &ros2_client::Node,
    cfg: &BusConfig,
    stop: &tokio::sync::watch::Receiver<bool>,
) {
    let want = cfg.playback.wait_subscribers;
    if want == 0 {
        return;
    }
    let secs = cfg.playback.wait_subscribers_s;
    let until = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut stopped = stop.clone();
    // the first match first: the node knows the writer (and can count its readers) only then
    let first = tokio::select! {
        r = tokio::time::timeout_at(until, commands.wait_for_subscription(node)) => r.is_ok(),
        _ = stopped.wait_for(|s| *s) => return,
    };
    let mut have = usize::from(first);
    while first && !*stop.borrow() {
        have = commands.get_subscription_count(node);
        if have >= want {
            tracing::info!("{} has {have} subscribers: streaming", cfg.topics.commands);
            return;
        }
        if tokio::time::Instant::now() >= until {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    tracing::warn!(
        "{} has {have} of {want} subscribers after {secs} s: streaming anyway",
        cfg.topics.commands
    );
}

/// Run the playback node until `stop` changes to `true`.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<LoopReport, PlaybackError> {
    let mut node = dds::node(ctx, "playback")?;
    let commands =
        dds::publisher::<Float64MultiArray>(&mut node, &cfg.topics.commands, &cfg.qos.commands)?;
    let status = dds::publisher::<PlaybackStatus>(&mut node, &cfg.topics.status, &cfg.qos.status)?;
    let plays = dds::subscription::<Play>(&mut node, &cfg.topics.play, &cfg.qos.play)?;
    let solutions =
        dds::subscription::<Solution>(&mut node, &cfg.topics.solutions, &cfg.qos.solutions)?;
    dds::spawn_spinner(&mut node)?;

    let settings = LoopSettings::from_config(&cfg)?;
    wait_for_subscribers(&commands, &node, &cfg, &stop).await;
    let (tx, rx) = mpsc::channel();
    let stop_flag = Arc::new(AtomicBool::new(false));
    let sf = stop_flag.clone();
    let handle = std::thread::Builder::new()
        .name("slew-playback".into())
        .spawn(move || run_loop(settings, rx, sf, commands, status))
        .map_err(|_| PlaybackError::Thread)?;
    tracing::info!(
        "playback ready: {} -> {}",
        cfg.topics.play,
        cfg.topics.commands
    );

    let default_hold = cfg.playback.hold_s;
    let mut known: HashMap<String, CommandProfile> = HashMap::new();
    let mut order: VecDeque<String> = VecDeque::new();
    // Plays naming a command not seen yet wait here (the solution may still be in flight).
    let mut pending: Vec<(Play, tokio::time::Instant)> = Vec::new();
    let mut play_stream = std::pin::pin!(plays.async_stream());
    let mut sol_stream = std::pin::pin!(solutions.async_stream());
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut inline_n = 0u64;

    let make_job = |play: &Play, profile: CommandProfile, id: String| Job {
        command_id: id,
        profile,
        start_system_ns: (!play.start_time.is_zero()).then(|| play.start_time.to_nanos()),
        hold_s: if play.hold_s > 0.0 && play.hold_s.is_finite() {
            play.hold_s.min(3600.0)
        } else {
            default_hold
        },
    };

    loop {
        tokio::select! {
            _ = stop.changed() => break,
            Some(r) = sol_stream.next() => match r {
                Ok((sol, _)) => match CommandProfile::from_msg(&sol) {
                    Ok(p) => {
                        if known.insert(sol.command_id.clone(), p).is_none() {
                            order.push_back(sol.command_id.clone());
                            if order.len() > 256 {
                                if let Some(old) = order.pop_front() { known.remove(&old); }
                            }
                        }
                        let mut still = Vec::new();
                        for (play, t) in pending.drain(..) {
                            match known.get(&play.command_id) {
                                Some(p) => { let _ = tx.send(LoopMsg::Play(make_job(&play, p.clone(), play.command_id.clone()))); }
                                None => still.push((play, t)),
                            }
                        }
                        pending = still;
                    }
                    Err(e) => tracing::warn!("solution {:?} cannot be played: {e}", sol.command_id),
                },
                Err(e) => tracing::warn!("bad solution sample: {e:?}"),
            },
            Some(r) = play_stream.next() => match r {
                Ok((play, _)) => {
                    if !play.command_id.is_empty() {
                        match known.get(&play.command_id) {
                            Some(p) => { let _ = tx.send(LoopMsg::Play(make_job(&play, p.clone(), play.command_id.clone()))); }
                            None => pending.push((play, tokio::time::Instant::now() + Duration::from_secs(3))),
                        }
                    } else if !play.problem_toml.is_empty() {
                        inline_n += 1;
                        let id = format!("play-{}-{inline_n}", std::process::id());
                        let (text, method, id2) = (play.problem_toml.clone(), play.method.clone(), id.clone());
                        let r = tokio::task::spawn_blocking(move || crate::solve::solve_text(&text, &method, &id2)).await;
                        let msg = match r {
                            Ok(Ok(sol)) => match CommandProfile::from_msg(&sol) {
                                Ok(p) => LoopMsg::Play(make_job(&play, p, id)),
                                Err(e) => LoopMsg::Reject { command_id: id, reason: e.to_string() },
                            },
                            Ok(Err(e)) => LoopMsg::Reject { command_id: id, reason: e.to_string() },
                            Err(_) => LoopMsg::Reject { command_id: id, reason: "solver task failed".into() },
                        };
                        let _ = tx.send(msg);
                    } else {
                        let _ = tx.send(LoopMsg::Reject { command_id: String::new(), reason: "Play has neither command_id nor problem_toml".into() });
                    }
                }
                Err(e) => tracing::warn!("bad Play sample: {e:?}"),
            },
            _ = tick.tick() => {
                let now = tokio::time::Instant::now();
                let (expired, keep): (Vec<_>, Vec<_>) = pending.drain(..).partition(|(_, t)| *t <= now);
                pending = keep;
                for (play, _) in expired {
                    let _ = tx.send(LoopMsg::Reject { command_id: play.command_id.clone(), reason: format!("unknown command id {:?}", play.command_id) });
                }
            }
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    drop(tx);
    let report = tokio::task::spawn_blocking(move || handle.join())
        .await
        .map_err(|_| PlaybackError::Thread)?
        .map_err(|_| PlaybackError::Thread)?;
    drop(node);
    Ok(report)
}
