//! The recorder node: every slew topic into one MCAP file (see [`crate::recorder`]).
//!
//! One task per topic takes samples as they arrive (log time = receive time, publish time = DDS
//! source timestamp where the sample has one, else the receive time; sequence = DDS sequence
//! number) and re-encodes them as CDR (the message types mirror the .msg files field for
//! field, so the bytes are those on the wire); a writer thread appends them to the file. The
//! playback's source timestamp of a setpoint is the time of its tick, so a setpoint's publish
//! time is its place on the 500 Hz grid, and its log time - publish time the tick's lateness
//! plus transport. The recorder's readers use a deep keep-last history so a
//! briefly delayed task loses nothing. On stop (SIGINT/SIGTERM for `slew record`) at time T each
//! task goes on taking what was published before T and is still in flight (a recorder that
//! lags under load would otherwise drop it): it ends at the first sample published after T, or
//! when its topic has been quiet for [`DRAIN_QUIET_POLLS`] of the task's own [`DRAIN_POLL`]
//! polls, at most [`DRAIN_CAP`] after T. Quiet is counted in polls, not in wall time, so a
//! recorder starved of CPU (its polls come late) waits longer instead of mistaking the
//! starvation for silence: that is what lost a playback's final status once on a saturated
//! machine when quiet was a 500 ms timer. Then the queue drains and the file is finished
//! (summary and statistics). Progress: on `/diagnostics` (status `slew recorder`, twice a
//! second) the recorder says, per topic, how many messages it took and the publish time of
//! the newest ([`progress`]; not recorded itself); a recorder running behind on a loaded machine shows it (WARN, its
//! lag), and [`wait_recorded`] lets a caller (the demo, the tests) stop it only once it holds
//! what they published. While recording, the writer thread closes a chunk when its first
//! message is `recorder.chunk_interval_s` old (and at least that often while messages come),
//! so a recorder killed without warning (SIGKILL, power) loses at most about that much: `slew
//! recover` restores every closed chunk.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{Context, Node};

use crate::config::{BusConfig, QosSetting};
use crate::dds::{self, DdsError};
use crate::rt;
use slew_msgs::{
    cdr, DiagnosticArray, DiagnosticStatus, Float64MultiArray, Header, JointState, KeyValue, Play,
    PlaybackStatus, RosType, Solution, Time,
};
use slew_recording::writer::{RecordSummary, RecorderError, RecorderOptions};

/// Errors of the record node.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    #[error("the writer thread failed")]
    Thread,
}

/// After the stop: how often a draining topic task looks for silence.
pub const DRAIN_POLL: Duration = Duration::from_millis(10);
/// After the stop: a topic with no sample over this many consecutive polls (500 ms on a free
/// machine) has nothing more in flight.
pub const DRAIN_QUIET_POLLS: u32 = 50;
/// After the stop: the longest a topic goes on draining (wall time).
pub const DRAIN_CAP: Duration = Duration::from_secs(10);

struct Entry {
    channel: u16,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    payload: Vec<u8>,
}

/// What one topic task has taken: messages, and the publish time of the newest (ns).
#[derive(Default)]
struct Taken {
    messages: AtomicU64,
    newest_ns: AtomicU64,
}

/// The `name` of the recorder's `DiagnosticStatus`.
pub const DIAGNOSTICS_NAME: &str = "slew recorder";

/// How often the recorder reports its progress.
pub const PROGRESS_PERIOD: Duration = Duration::from_millis(500);

/// A lag (now − newest publish time taken on the busiest topic) above this is reported WARN.
pub const BEHIND_NS: u64 = 1_000_000_000;

/// The key of `topic`'s newest publish time in the recorder's diagnostics.
pub fn newest_key(topic: &str) -> String {
    format!("newest_publish_ns{topic}")
}

/// The recorder's progress as diagnostics: per topic `messages<topic>` and
/// [`newest_key`]`(topic)` (ns; 0 before the first message), and `lag_ms`, the time since the
/// newest publish time taken on any topic.
fn progress(topics: &[(String, Arc<Taken>)], now_ns: u64) -> DiagnosticArray {
    let newest = topics
        .iter()
        .map(|(_, t)| t.newest_ns.load(Ordering::Relaxed))
        .max()
        .unwrap_or(0);
    let lag = now_ns.saturating_sub(newest);
    let mut values = vec![KeyValue {
        key: "lag_ms".into(),
        value: format!("{:.1}", lag as f64 / 1e6),
    }];
    for (topic, t) in topics {
        values.push(KeyValue {
            key: format!("messages{topic}"),
            value: t.messages.load(Ordering::Relaxed).to_string(),
        });
        values.push(KeyValue {
            key: newest_key(topic),
            value: t.newest_ns.load(Ordering::Relaxed).to_string(),
        });
    }
    let behind = newest > 0 && lag > BEHIND_NS;
    DiagnosticArray {
        header: Header {
            stamp: Time::from_nanos(now_ns),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level: if behind {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: DIAGNOSTICS_NAME.into(),
            message: if behind {
                format!(
                    "behind: the newest message taken was published {:.1} s ago",
                    lag as f64 / 1e9
                )
            } else {
                "recording".into()
            },
            hardware_id: String::new(),
            values,
        }],
    }
}

/// Wait at most `limit` until the recorder's diagnostics say it has taken a message of `topic`
/// published at `t_ns` or later (reading the diagnostics on `node`); `true` if it has. For a
/// caller about to stop the recorder: what it published is then in the file.
pub async fn wait_recorded(
    node: &mut Node,
    cfg: &BusConfig,
    topic: &str,
    t_ns: u64,
    limit: Duration,
) -> Result<bool, DdsError> {
    let sub =
        dds::subscription::<DiagnosticArray>(node, &cfg.topics.diagnostics, &cfg.qos.diagnostics)?;
    let mut stream = std::pin::pin!(sub.async_stream());
    let key = newest_key(topic);
    let seen = tokio::time::timeout(limit, async {
        while let Some(r) = stream.next().await {
            let Ok((d, _)) = r else { continue };
            let newest = d
                .status
                .iter()
                .filter(|s| s.name == DIAGNOSTICS_NAME)
                .filter_map(|s| s.value(&key)?.parse::<u64>().ok())
                .max();
            if newest.is_some_and(|n| n >= t_ns) {
                return;
            }
        }
    })
    .await;
    Ok(seen.is_ok())
}

/// Where one topic's messages go: the file's channel, the progress counters, and which
/// messages are the recorder's own (not recorded).
struct Take<M> {
    channel: u16,
    taken: Arc<Taken>,
    own: fn(&M) -> bool,
}

/// What a topic task does with one sample.
enum Took {
    Kept,
    /// Published after the stop (or past the drain cap), or the writer thread is gone: the
    /// task ends.
    End,
}

impl<M: serde::Serialize> Take<M> {
    /// Queue one sample for the file (module doc: its times and sequence), unless it is the
    /// recorder's own; `stopped` is (system time of the stop, end of the drain).
    fn sample(
        &self,
        m: &M,
        info: &ros2_client::MessageInfo,
        stopped: Option<(u64, tokio::time::Instant)>,
        tx: &mpsc::Sender<Entry>,
        topic: &str,
    ) -> Took {
        let log_time = rt::system_now_ns();
        let publish_time = info
            .source_timestamp()
            .and_then(|t| u64::try_from(t.to_nanos()).ok())
            .filter(|&t| t > 0)
            .unwrap_or(log_time);
        if let Some((at, cap)) = stopped {
            if publish_time > at || tokio::time::Instant::now() > cap {
                return Took::End;
            }
        }
        if (self.own)(m) {
            return Took::Kept;
        }
        match cdr::encode(m) {
            Ok(payload) => {
                self.taken.messages.fetch_add(1, Ordering::Relaxed);
                self.taken
                    .newest_ns
                    .fetch_max(publish_time, Ordering::Relaxed);
                let e = Entry {
                    channel: self.channel,
                    sequence: info.sequence_number().clamp(0, i64::from(u32::MAX)) as u32,
                    log_time,
                    publish_time,
                    payload,
                };
                if tx.send(e).is_err() {
                    return Took::End;
                }
            }
            Err(e) => tracing::warn!("{topic}: {e}"),
        }
        Took::Kept
    }
}

fn spawn_topic<M: RosType + serde::Serialize + Sync>(
    node: &mut Node,
    topic: &str,
    q: &QosSetting,
    take: Take<M>,
    tx: mpsc::Sender<Entry>,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<tokio::task::JoinHandle<u64>, DdsError> {
    let mut deep = q.clone();
    deep.depth = deep.depth.max(1024);
    let sub = dds::subscription::<M>(node, topic, &deep)?;
    let topic = topic.to_string();
    Ok(tokio::spawn(async move {
        let mut stream = std::pin::pin!(sub.async_stream());
        // (system time of the stop, when draining ends at the latest)
        let mut stopped: Option<(u64, tokio::time::Instant)> = None;
        let mut poll = tokio::time::interval(DRAIN_POLL);
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut quiet_polls = 0u32;
        // samples the drain polls took that the stream had not delivered
        let mut missed = 0u64;
        loop {
            tokio::select! {
                _ = stop.changed(), if stopped.is_none() => {
                    stopped = Some((rt::system_now_ns(), tokio::time::Instant::now() + DRAIN_CAP));
                    poll.reset();
                }
                _ = poll.tick(), if stopped.is_some() => {
                    // the stream's wake-up can be missed once a writer has gone (the last
                    // samples of a node that exited stayed unread until the next sample,
                    // which never came): each drain poll also takes what is in the reader
                    let mut end = false;
                    while let Ok(Some((m, info))) = sub.take() {
                        quiet_polls = 0;
                        missed += 1;
                        if let Took::End = take.sample(&m, &info, stopped, &tx, &topic) {
                            end = true;
                            break;
                        }
                    }
                    quiet_polls += 1;
                    let cap = stopped.is_some_and(|(_, cap)| tokio::time::Instant::now() > cap);
                    if end || quiet_polls >= DRAIN_QUIET_POLLS || cap {
                        break;
                    }
                }
                r = stream.next() => match r {
                    Some(Ok((m, info))) => {
                        quiet_polls = 0;
                        if let Took::End = take.sample(&m, &info, stopped, &tx, &topic) {
                            break;
                        }
                    }
                    Some(Err(e)) => tracing::warn!("{topic}: bad sample: {e:?}"),
                    None => break,
                },
            }
        }
        if missed > 0 {
            tracing::info!(
                "{topic}: {missed} samples taken at the drain that the stream had not woken for"
            );
        }
        take.taken.messages.load(Ordering::Relaxed)
    }))
}

/// Record every slew topic into `out` until `stop` changes to `true`; returns what was written.
/// `ready` (if given) is sent once all subscriptions exist.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    out: PathBuf,
    stop: tokio::sync::watch::Receiver<bool>,
    ready: Option<tokio::sync::oneshot::Sender<()>>,
) -> Result<RecordSummary, RecordError> {
    let mut rec = RecorderOptions::new()
        .zstd_level(cfg.recorder.zstd_level)
        .chunk_size(cfg.recorder.chunk_size)
        .create(&out)?;
    let mut node = dds::node(ctx, "recorder")?;
    let (tx, rx) = mpsc::channel::<Entry>();
    let t = &cfg.topics;
    let q = &cfg.qos;
    let mut tasks = Vec::new();
    let mut taken: Vec<(String, Arc<Taken>)> = Vec::new();
    macro_rules! topic {
        ($ty:ty, $name:expr, $qos:expr) => {
            topic!($ty, $name, $qos, |_| false)
        };
        ($ty:ty, $name:expr, $qos:expr, $own:expr) => {{
            let ch = rec.add_channel($name, <$ty as RosType>::FULL_NAME, Some($qos))?;
            let t = Arc::new(Taken::default());
            taken.push(($name.to_string(), t.clone()));
            let take = Take::<$ty> {
                channel: ch,
                taken: t,
                own: $own,
            };
            tasks.push(spawn_topic::<$ty>(
                &mut node,
                $name,
                $qos,
                take,
                tx.clone(),
                stop.clone(),
            )?);
        }};
    }
    topic!(Float64MultiArray, &t.commands, &q.commands);
    topic!(Float64MultiArray, &t.targets, &q.targets);
    topic!(JointState, &t.joint_states, &q.joint_states);
    topic!(PlaybackStatus, &t.status, &q.status);
    topic!(Play, &t.play, &q.play);
    topic!(Solution, &t.solutions, &q.solutions);
    // the recorder's own progress is not recorded (it describes the recording, not the system)
    topic!(
        DiagnosticArray,
        &t.diagnostics,
        &q.diagnostics,
        |d: &DiagnosticArray| {
            !d.status.is_empty() && d.status.iter().all(|s| s.name == DIAGNOSTICS_NAME)
        }
    );
    drop(tx);
    let diag = dds::publisher::<DiagnosticArray>(&mut node, &t.diagnostics, &cfg.qos.diagnostics)?;
    dds::spawn_spinner(&mut node)?;
    let (done_tx, mut done_rx) = tokio::sync::oneshot::channel::<()>();
    let reporter = tokio::spawn(async move {
        let mut every = tokio::time::interval(PROGRESS_PERIOD);
        loop {
            tokio::select! {
                _ = every.tick() => {}
                _ = &mut done_rx => break,
            }
            if diag.publish(progress(&taken, rt::system_now_ns())).is_err() {
                tracing::debug!("recorder progress not published");
            }
        }
    });
    tracing::info!("recording to {}", out.display());
    let interval = Duration::from_secs_f64(cfg.recorder.chunk_interval_s);
    let writer = std::thread::Builder::new()
        .name("slew-recorder".into())
        .spawn(move || -> Result<RecordSummary, RecorderError> {
            // when the open chunk's first message arrived (None: the chunk is empty)
            let mut open_since: Option<std::time::Instant> = None;
            loop {
                let wait = open_since.map_or(Duration::from_secs(3600), |t| {
                    interval.saturating_sub(t.elapsed())
                });
                match rx.recv_timeout(wait) {
                    Ok(e) => {
                        rec.write(
                            e.channel,
                            e.sequence,
                            e.log_time,
                            e.publish_time,
                            &e.payload,
                        )?;
                        open_since.get_or_insert_with(std::time::Instant::now);
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => break,
                }
                if open_since.is_some_and(|t| t.elapsed() >= interval) {
                    rec.flush()?;
                    open_since = None;
                }
            }
            rec.finish()
        })
        .map_err(|_| RecordError::Thread)?;
    if let Some(r) = ready {
        let _ = r.send(());
    }
    for t in tasks {
        let _ = t.await;
    }
    let _ = done_tx.send(());
    let _ = reporter.await;
    let summary = tokio::task::spawn_blocking(move || writer.join())
        .await
        .map_err(|_| RecordError::Thread)?
        .map_err(|_| RecordError::Thread)??;
    drop(node);
    tracing::info!(
        "recorded {} messages to {}",
        summary.total(),
        summary.path.display()
    );
    Ok(summary)
}
