//! `slew bench-bus`: a long stream over separate node processes, measured from the recording.
//!
//! Spawns `slew serve`, `slew play`, `slew plant` and `slew record` (this executable) as four
//! processes, plays one time-optimal command with a `--duration` hold (a 60 s stream by default)
//! (`--all-joints`: one Play moving every joint, each with its own problem) and reports:
//! setpoint period error p50/p99/max of the recorded DDS source timestamps (the
//! ticks' times: nonzero only where ticks are missing) and of the recorder's receive times
//! (transport), late/skipped ticks (playback status), lost messages (ticks sent - setpoints recorded),
//! end-to-end latency playback -> plant -> recorder p50/p99, and the CPU of all node processes
//! together (from /proc, % of one core). Every figure but the CPU is the command's move in the
//! one recording analysis ([`slew_recording::analysis`], per-move stream figures), with its
//! nearest-rank percentiles.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;

use crate::cli::BenchArgs;
use crate::config::{BusConfig, DemoCommand};
use crate::dds::{self, DdsError};
use crate::demo::{analyze_recording, AnalysisError};
use crate::seconds::{self, BadSeconds};
use slew_msgs::{Float64MultiArray, Play, PlaybackStatus};
use slew_recording::analysis::{MoveSpan, MoveStream};

/// Errors of the benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("cannot start {0}: {1}")]
    Spawn(String, std::io::Error),
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("{0}")]
    Run(String),
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Seconds(#[from] BadSeconds),
}

/// The longest `--duration` stream, seconds: the longest hold a Play may ask of the playback.
pub const MAX_STREAM_S: f64 = 3600.0;

/// `clap` parser of `bench-bus --duration SECONDS`: finite, 0 to [`MAX_STREAM_S`].
pub fn parse_stream_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    seconds::duration("--duration", v, MAX_STREAM_S)
        .map(|_| v)
        .map_err(|e| e.to_string())
}

/// How long the bench waits after the Done status before it stops the nodes (the recorder,
/// at normal priority, may be that far behind the bench's own subscriber under load).
const RECORDER_LAG: Duration = Duration::from_secs(2);

/// The figures.
#[derive(Debug)]
pub struct BenchReport {
    pub duration_s: f64,
    pub fifo_priority: i32,
    /// What streamed: "a played command", "every joint", "live shaping".
    pub mode: &'static str,
    /// The stream figures: of the command's move in the recording's analysis, or (live
    /// shaping) of the whole shaped stream.
    pub stream: MoveStream,
    pub cpu_percent_total: f64,
    pub cpu_percent: Vec<(String, f64)>,
    pub recording: PathBuf,
}

impl BenchReport {
    pub fn format(&self) -> String {
        let r = &self.stream;
        let (p50, p99, pmax) = r.period_error_us.triple();
        let (a50, a99, amax) = r.arrival_period_error_us.triple();
        let (l50, l99, lmax) = r.end_to_end_latency_us.triple();
        let mut s = format!(
            "bench-bus: {:.0} s stream at 500 Hz ({}), SCHED_FIFO priority {} (0 = off)\n",
            self.duration_s, self.mode, self.fifo_priority
        );
        s += &format!(
            "  period error |dt_k - 2 ms| of the stamps (the grid: ticks missing): p50 {p50:.1} us, p99 {p99:.1} us, max {pmax:.1} us\n"
        );
        s += &format!(
            "  arrival period error at the recorder (transport): p50 {a50:.1} us, p99 {a99:.1} us, max {amax:.1} us\n"
        );
        match r.ticks_sent {
            Some(sent) => {
                s += &format!(
                    "  ticks: {sent} sent, {} late (> threshold), {} skipped, {} failed, max wake lateness {:.0} us\n",
                    r.ticks_late_reported.unwrap_or(0),
                    r.ticks_skipped_reported.unwrap_or(0),
                    r.ticks_failed_reported.unwrap_or(0),
                    r.max_lateness_us_reported.unwrap_or(f64::NAN)
                );
                s += &format!(
                    "  lost between playback and recorder: {} (recorded {}), sequence numbers missing: {}, out of order: {}\n",
                    r.setpoints_lost.unwrap_or(0),
                    r.setpoints_recorded,
                    r.sequence_missing,
                    r.sequence_out_of_order
                );
            }
            None => {
                s += &format!(
                    "  setpoints recorded {} (no status: lost = DDS sequence numbers missing {}, out of order {})\n",
                    r.setpoints_recorded, r.sequence_missing, r.sequence_out_of_order
                );
            }
        }
        s += &format!(
            "  latency playback -> plant -> recorder: p50 {l50:.0} us, p99 {l99:.0} us, max {lmax:.0} us ({} samples)\n",
            r.end_to_end_latency_us.n
        );
        s += &format!(
            "  CPU of all nodes: {:.1} % of one core (",
            self.cpu_percent_total
        );
        s += &self
            .cpu_percent
            .iter()
            .map(|(n, c)| format!("{n} {c:.1} %"))
            .collect::<Vec<_>>()
            .join(", ");
        s += &format!(")\n  recording: {}\n", self.recording.display());
        s
    }

    pub fn json(&self) -> String {
        let r = &self.stream;
        let (p, l) = (&r.period_error_us, &r.end_to_end_latency_us);
        let a = &r.arrival_period_error_us;
        serde_json::json!({
            "duration_s": self.duration_s,
            "mode": self.mode,
            "fifo_priority": self.fifo_priority,
            "period_error_us": { "p50": p.p50, "p99": p.p99, "max": p.max },
            "arrival_period_error_us": { "p50": a.p50, "p99": a.p99, "max": a.max },
            "ticks": { "sent": r.ticks_sent, "late": r.ticks_late_reported, "skipped": r.ticks_skipped_reported, "failed": r.ticks_failed_reported, "max_lateness_us": r.max_lateness_us_reported },
            "lost": r.setpoints_lost, "recorded": r.setpoints_recorded, "out_of_order": r.sequence_out_of_order, "sequence_missing": r.sequence_missing,
            "latency_us": { "p50": l.p50, "p99": l.p99, "max": l.max },
            "cpu_percent_total": self.cpu_percent_total,
            "recording": self.recording.display().to_string(),
        })
        .to_string()
    }
}

/// utime + stime of a process, in seconds.
fn cpu_seconds(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // fields after "pid (comm) ": state=0 ... utime=11 stime=12
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((ut + st) / hz.max(1.0))
}

struct Children(Vec<(String, Child)>);

impl Children {
    fn stop(&mut self) {
        for (_, c) in &self.0 {
            // SAFETY: sending a signal to our own child process.
            unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGINT) };
        }
        let t = Instant::now();
        for (name, c) in &mut self.0 {
            loop {
                match c.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if t.elapsed() < Duration::from_secs(45) => {
                        std::thread::sleep(Duration::from_millis(50))
                    }
                    _ => {
                        tracing::warn!("{name} did not stop; killing it");
                        let _ = c.kill();
                        let _ = c.wait();
                        break;
                    }
                }
            }
        }
        self.0.clear();
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Run the benchmark.
pub async fn run(cfg: Arc<BusConfig>, a: BenchArgs) -> Result<BenchReport, BenchError> {
    // checked before any node is started (`--duration` is checked when parsed, too)
    let limit =
        seconds::duration("--duration", a.duration, MAX_STREAM_S)? + Duration::from_secs(60);
    let exe = std::env::current_exe().map_err(|e| BenchError::Spawn("current exe".into(), e))?;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(
            crate::demo::default_out()
                .to_string_lossy()
                .replace("demo-", "bench-"),
        )
    });
    let cfg_path = a.config.display().to_string();
    let fifo = a.fifo_priority.to_string();
    let out_s = out.display().to_string();
    let specs: Vec<(&str, Vec<&str>)> = vec![
        (
            "record",
            vec!["record", "--config", &cfg_path, "--out", &out_s],
        ),
        ("serve", vec!["serve", "--config", &cfg_path]),
        (
            "plant",
            vec!["plant", "--config", &cfg_path, "--fifo-priority", &fifo],
        ),
        (
            if a.shape { "shape" } else { "play" },
            vec![
                if a.shape { "shape" } else { "play" },
                "--config",
                &cfg_path,
                "--fifo-priority",
                &fifo,
            ],
        ),
    ];
    let mut children = Children(Vec::new());
    for (name, args) in specs {
        let c = Command::new(&exe)
            .args(&args)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG")
                    .unwrap_or_else(|_| "warn,rustdds=off,ros2_client=error".into()),
            )
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .map_err(|e| BenchError::Spawn(name.to_string(), e))?;
        children.0.push((name.to_string(), c));
    }

    let ctx = dds::context(&cfg)?;
    let mut node = dds::node(&ctx, "bench")?;
    let cpu_now = |children: &Children| -> Vec<Option<f64>> {
        children
            .0
            .iter()
            .map(|(_, c)| cpu_seconds(c.id()))
            .collect()
    };
    let (cpu0, cpu1, wall, done_id) = if a.shape {
        let targets =
            dds::publisher::<Float64MultiArray>(&mut node, &cfg.topics.targets, &cfg.qos.targets)?;
        dds::spawn_spinner(&mut node)?;
        appeared(&targets, &node, "shaping").await?;
        let cpu0 = cpu_now(&children);
        let t0 = Instant::now();
        joystick(&targets, &cfg, a.duration).await?;
        // the shaped output settles one shaper length after the last target
        tokio::time::sleep(Duration::from_secs(2)).await;
        let wall = t0.elapsed().as_secs_f64();
        (cpu0, cpu_now(&children), wall, None)
    } else {
        let play_pub = dds::publisher::<Play>(&mut node, &cfg.topics.play, &cfg.qos.play)?;
        let status_sub =
            dds::subscription::<PlaybackStatus>(&mut node, &cfg.topics.status, &cfg.qos.status)?;
        dds::spawn_spinner(&mut node)?;
        appeared(&play_pub, &node, "playback").await?;
        let cmd = cfg
            .demo
            .commands
            .iter()
            .find(|c| c.method.is_none() && c.axes.is_none() && c.live_shaping_s.is_none())
            .cloned()
            .unwrap_or(DemoCommand {
                name: "default".into(),
                method: None,
                design: None,
                axes: None,
                sync: None,
                live_shaping_s: None,
            });
        let cpu0 = cpu_now(&children);
        let t0 = Instant::now();
        let play = if a.all_joints {
            let n = cfg.joints.names.len();
            Play {
                hold_s: a.duration,
                joints: cfg.joints.names.clone(),
                joint_problems_toml: (0..n).map(|j| cfg.problem_toml_for(j, &cmd)).collect(),
                ..Default::default()
            }
        } else {
            Play {
                problem_toml: cfg.problem_toml(&cmd),
                hold_s: a.duration,
                ..Default::default()
            }
        };
        play_pub
            .publish(play)
            .map_err(|e| BenchError::Run(format!("Play publish failed: {e:?}")))?;
        let mut statuses = std::pin::pin!(status_sub.async_stream());
        let done = tokio::time::timeout(limit, async {
            while let Some(r) = statuses.next().await {
                if let Ok((s, _)) = r {
                    if s.state == PlaybackStatus::STATE_DONE
                        || s.state == PlaybackStatus::STATE_ABORTED
                    {
                        return Some(s);
                    }
                }
            }
            None
        })
        .await
        .ok()
        .flatten()
        .ok_or_else(|| BenchError::Run("no done status from the playback node".into()))?;
        let wall = t0.elapsed().as_secs_f64();
        let cpu1 = cpu_now(&children);
        if done.state != PlaybackStatus::STATE_DONE {
            return Err(BenchError::Run(format!(
                "playback aborted: {}",
                done.message
            )));
        }
        (cpu0, cpu1, wall, Some(done.command_id))
    };
    // the recorder may lag the bench's own subscriber by most of a second on a loaded machine:
    // give it time to take the last messages before it is stopped
    tokio::time::sleep(RECORDER_LAG).await;
    let names: Vec<String> = children.0.iter().map(|(n, _)| n.clone()).collect();
    tokio::task::block_in_place(|| children.stop());
    drop(node);

    let mut cpu = Vec::new();
    let mut total = 0.0;
    for (i, n) in names.iter().enumerate() {
        if let (Some(a0), Some(a1)) = (cpu0[i], cpu1[i]) {
            let pc = 100.0 * (a1 - a0) / wall;
            total += pc;
            cpu.push((n.clone(), pc));
        }
    }
    let (mode, stream) = match done_id {
        Some(id) => {
            let analysis = analyze_recording(&out, &cfg)?;
            let row = analysis
                .finished_move(&id)
                .ok_or_else(|| BenchError::Run("the command is not in the recording".into()))?;
            let mode = if a.all_joints {
                "a played command on every joint"
            } else {
                "a played command"
            };
            (mode, row.stream.clone())
        }
        None => ("live shaping", whole_stream(&out, &cfg)?),
    };
    Ok(BenchReport {
        duration_s: a.duration,
        fifo_priority: a.fifo_priority,
        mode,
        stream,
        cpu_percent_total: total,
        cpu_percent: cpu,
        recording: out,
    })
}

/// Wait (at most 60 s) until the `what` node reads `p`, then 3 s more for the recorder and the
/// plant to finish discovery too.
async fn appeared<M: serde::Serialize>(
    p: &ros2_client::Publisher<M>,
    node: &ros2_client::Node,
    what: &str,
) -> Result<(), BenchError> {
    if !crate::client::wait_for_subscription(p, node, Duration::from_secs(60)).await {
        return Err(BenchError::Run(format!(
            "the {what} node did not appear within 60 s"
        )));
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    Ok(())
}

/// A seeded joystick-like target stream on `topics.targets` for `duration_s`: every 10-40 ms
/// (splitmix64) a new target for every joint, a random walk of steps up to 0.1 deg within
/// +-1 deg of `joints.initial`; then the last target is held.
async fn joystick(
    targets: &ros2_client::Publisher<Float64MultiArray>,
    cfg: &BusConfig,
    duration_s: f64,
) -> Result<(), BenchError> {
    let mut rng = crate::plant::Noise::new(7, 1.0);
    let n = cfg.joints.names.len();
    let mut v = vec![cfg.joints.initial; n];
    let (step, span) = (0.1f64.to_radians(), 1.0f64.to_radians());
    let end = Instant::now() + Duration::from_secs_f64(duration_s);
    while Instant::now() < end {
        for x in v.iter_mut() {
            let d = (rng.sample() * step).clamp(-step, step);
            *x = (*x + d).clamp(cfg.joints.initial - span, cfg.joints.initial + span);
        }
        let m = Float64MultiArray {
            data: v.clone(),
            ..Default::default()
        };
        targets
            .publish(m)
            .map_err(|e| BenchError::Run(format!("target publish failed: {e:?}")))?;
        let gap_ms = 10.0 + 30.0 * (0.5 + 0.5 * (rng.sample() / 3.0).clamp(-1.0, 1.0));
        tokio::time::sleep(Duration::from_secs_f64(gap_ms / 1e3)).await;
    }
    Ok(())
}

/// The stream figures of every setpoint in the recording at `out` (the configured joint's):
/// one span from the first setpoint to the last.
fn whole_stream(out: &std::path::Path, cfg: &BusConfig) -> Result<MoveStream, BenchError> {
    let rec = slew_recording::read::Recording::read(out)
        .map_err(|e| BenchError::Analysis(AnalysisError::Recording(e)))?;
    let o = crate::demo::analyze_options(cfg)?;
    let d = slew_recording::analysis::decode(&rec, &o);
    let (sp, ys) = slew_recording::analysis::joint_series(&d, cfg.joints.driven_index()?);
    let (Some(&start), Some(&last)) = (sp.t_ns.first(), sp.t_ns.last()) else {
        return Err(BenchError::Run("no setpoints recorded".into()));
    };
    let span = MoveSpan {
        start,
        end: last + 1,
        status: None,
    };
    Ok(slew_recording::analysis::timing::move_stream(
        &span, &sp, &ys, &o,
    ))
}
