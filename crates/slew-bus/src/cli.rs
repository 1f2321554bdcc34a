//! The bus subcommands of `slew` (`serve`, `play`, `plant`, `record`, `demo`, `bench-bus`).
//!
//! Exit codes: 0 success, 1 a runtime failure (DDS, file, node), 2 a bad configuration or
//! argument.

use std::future::Future;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use clap::{Args, Subcommand};
use ros2_client::Context;
use tokio::sync::watch;

use crate::config::{BusConfig, PlantClock};
use crate::{bench, dds, demo, plant, playback, recorder, serve};

/// Options every node takes.
#[derive(Args, Debug, Clone)]
pub struct NodeArgs {
    /// Scenario configuration (topics, QoS, joints, rates, models).
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long, value_parser = crate::seconds::parse_run_seconds)]
    pub duration: Option<Duration>,
}

/// Options of the real-time nodes.
#[derive(Args, Debug, Clone)]
pub struct RtArgs {
    #[command(flatten)]
    pub node: NodeArgs,
    /// SCHED_FIFO priority of the loop thread (0 = normal scheduler); overrides the config.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
}

impl RtArgs {
    /// The node's configuration with `--fifo-priority` written into its loop priority (the
    /// field `priority` picks) and the other overrides applied by `edit`, and the priority
    /// the process takes (see [`process_fifo`]); a bad file is exit code 2.
    fn load(
        &self,
        priority: fn(&mut BusConfig) -> &mut i32,
        edit: impl FnOnce(&mut BusConfig),
    ) -> Result<(Arc<BusConfig>, Option<i32>), ExitCode> {
        let mut fifo = 0;
        let cfg = load(&self.node.config, |c| {
            if let Some(p) = self.fifo_priority {
                *priority(c) = p;
            }
            edit(c);
            fifo = *priority(c);
        })?;
        Ok((cfg, Some(fifo)))
    }
}

/// Options of `slew plant`.
#[derive(Args, Debug, Clone)]
pub struct PlantArgs {
    #[command(flatten)]
    pub rt: RtArgs,
    /// Seed of the sensor noise; overrides `plant.noise_seed` (a replay into a fresh plant
    /// reproduces a recording only with the seed it was made with).
    #[arg(long)]
    pub seed: Option<u64>,
    /// What advances simulated time: `setpoints` (one period per setpoint, deterministic) or
    /// `own` (also the plant's own 500 Hz clock when setpoints stop); overrides `plant.clock`.
    #[arg(long, value_enum)]
    pub clock: Option<PlantClock>,
}

/// Options of `slew record`.
#[derive(Args, Debug, Clone)]
pub struct RecordArgs {
    #[command(flatten)]
    pub node: NodeArgs,
    /// Output file (default recordings/record-<time>.mcap).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Run the whole process (DDS threads included) under SCHED_FIFO at this priority.
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// Instead of recording: write a valid, finished MCAP from a truncated one
    /// (a recorder killed with SIGKILL). Handled by the `slew` binary.
    #[arg(long, num_args = 2, value_names = ["IN", "OUT"])]
    pub recover: Option<Vec<PathBuf>>,
}

/// Options of `slew demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Recording (default recordings/demo-<time>.mcap); the SVG plot is written next to it.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Options of `slew tune`.
#[derive(Args, Debug, Clone)]
pub struct TuneArgs {
    /// The scenario: its plant is the truth, its `[design]` problem the model believed.
    #[arg(long, default_value = "config/mace-perturbed.toml")]
    pub config: PathBuf,
    /// Recording (default recordings/tune-<time>.mcap); the SVG plot is written next to it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The design model's command, played first (any kind of `slew compare`).
    #[arg(long, default_value = "time-optimal", value_parser = parse_kind)]
    pub kind: slew_design::CommandKind,
    /// When to play the excitation: when the first fit is poor, always, never.
    #[arg(long, value_enum, default_value_t = crate::tune::Excite::Auto)]
    pub excite: crate::tune::Excite,
    /// The excitation played (an `excite:` kind, or any other).
    #[arg(long, default_value = "excite:chirp", value_parser = parse_kind)]
    pub excitation: slew_design::CommandKind,
    /// Seconds each move is held after its command ends (the identification's data).
    #[arg(long, default_value_t = 6.0, value_parser = parse_tune_seconds)]
    pub hold: f64,
    /// Seconds of rest before the redesigned move (the structure stops ringing).
    #[arg(long, default_value_t = 8.0, value_parser = parse_tune_seconds)]
    pub rest: f64,
    /// The recommendation's tolerance: the largest worst-case residual, % of the move.
    #[arg(long, default_value_t = 5.0)]
    pub max_residual: f64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Seconds of a tune's hold or rest: 0 to 600.
fn parse_tune_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{s:?}: {e}"))?;
    crate::seconds::duration("the seconds", v, 600.0)
        .map(|_| v)
        .map_err(|e| e.to_string())
}

fn parse_kind(s: &str) -> Result<slew_design::CommandKind, String> {
    s.parse()
        .map_err(|e: slew_design::AnalysisError| e.to_string())
}

/// Options of `slew bench-bus`.
#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Stream length in seconds (the hold of the played command: 0 to 3600).
    #[arg(long, default_value_t = 60.0, value_parser = crate::bench::parse_stream_seconds)]
    pub duration: f64,
    /// SCHED_FIFO priority for the playback and plant processes (0 = normal scheduler).
    #[arg(long, default_value_t = 80)]
    pub fifo_priority: i32,
    /// Recording of the run (default recordings/bench-<time>.mcap).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the figures as JSON too.
    #[arg(long)]
    pub json: bool,
    /// Drive every joint: one Play with one problem per joint (`[axes.<joint>.design]`, else
    /// `[design]`), all on one tick grid; the figures are the configured joint's move.
    #[arg(long)]
    pub all_joints: bool,
    /// Live shaping instead of a played command: `slew shape` instead of `slew play`, fed a
    /// seeded joystick-like target stream on topics.targets (a new target every 10-40 ms for
    /// `--duration`); the figures are the whole shaped stream's (the shaper sends no status).
    #[arg(long, conflicts_with = "all_joints")]
    pub shape: bool,
}

/// The bus subcommands (flattened into `slew`'s command enum).
#[derive(Subcommand, Debug, Clone)]
pub enum BusCommand {
    /// Run the solver service node: /slew/solve, /slew/solutions.
    Serve(NodeArgs),
    /// Run the playback node: /slew/play -> 500 Hz setpoints on /gimbal/commands.
    Play(RtArgs),
    /// Run the simulated gimbal plant: /gimbal/commands -> /joint_states.
    Plant(PlantArgs),
    /// Live shaping: raw targets on /gimbal/targets -> shaped 500 Hz setpoints on
    /// /gimbal/commands (the shapers of `[shape]`; instead of `slew play`).
    Shape(RtArgs),
    /// Record every slew topic to an MCAP file (finished on SIGINT/SIGTERM).
    Record(RecordArgs),
    /// Run all four nodes, play every command kind of the scenario, print the table.
    Demo(DemoArgs),
    /// Measure a long stream over separate node processes (period error, lost, latency, CPU).
    BenchBus(BenchArgs),
    /// Call /slew/solve with a problem file and print the answer as `slew solve` does; with
    /// --play publish a Play of it, with --wait follow it until done.
    Send(crate::send::SendArgs),
    /// Play the design model's command on the plant, identify the plant from the recording,
    /// redesign (the recommended kind on the identified model), play it, print before/after.
    Tune(TuneArgs),
}

/// Install the stderr tracing subscriber, unless one is installed already. `SLEW_LOG` (or
/// else `RUST_LOG`) filters it; by default the nodes report progress and RustDDS's harmless
/// shutdown noise is silenced.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_env("SLEW_LOG")
        .or_else(|_| tracing_subscriber::EnvFilter::try_from_default_env())
        .unwrap_or_else(|_| {
            tracing_subscriber::EnvFilter::new("info,rustdds=off,ros2_client=error")
        });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// Run one bus subcommand: exit code 0, 1 (runtime failure) or 2 (bad configuration).
pub fn run(cmd: BusCommand) -> ExitCode {
    init_logging();
    match run_inner(cmd) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}

fn run_inner(cmd: BusCommand) -> Result<(), ExitCode> {
    match cmd {
        BusCommand::Serve(a) => run_node(
            "serve",
            load(&a.config, |_| ())?,
            None,
            a.duration,
            |cfg, ctx, stop| async move { serve::run(cfg, &ctx, stop).await },
            |r| {
                eprintln!(
                    "serve: {} requests, {} solved, {} failed",
                    r.requests, r.solved, r.failed
                )
            },
        ),
        BusCommand::Play(a) => {
            let (cfg, fifo) = a.load(|c| &mut c.playback.sched_fifo_priority, |_| ())?;
            run_node(
                "play",
                cfg,
                fifo,
                a.node.duration,
                |cfg, ctx, stop| async move { playback::run(cfg, &ctx, stop).await },
                print_play,
            )
        }
        BusCommand::Plant(a) => {
            let (cfg, fifo) = a.rt.load(
                |c| &mut c.plant.sched_fifo_priority,
                |c| {
                    if let Some(seed) = a.seed {
                        c.plant.noise_seed = seed;
                    }
                    if let Some(clock) = a.clock {
                        c.plant.clock = clock;
                    }
                },
            )?;
            run_node(
                "plant",
                cfg,
                fifo,
                a.rt.node.duration,
                |cfg, ctx, stop| async move { plant::run(cfg, &ctx, stop).await },
                |r| {
                    eprintln!(
                        "plant: {} setpoints, {} own-clock steps, {} gaps, {} ticks caught up, {} setpoints without a source timestamp, {} states published, {} rejected",
                        r.setpoints, r.hold_ticks, r.gaps, r.caught_up, r.unstamped, r.published, r.rejected
                    )
                },
            )
        }
        BusCommand::Shape(a) => {
            let (cfg, fifo) = a.load(|c| &mut c.shape.sched_fifo_priority, |_| ())?;
            run_node(
                "shape",
                cfg,
                fifo,
                a.node.duration,
                |cfg, ctx, stop| async move { crate::shape::run(cfg, &ctx, stop, None).await },
                |r| {
                    let s = r.stream;
                    eprintln!(
                        "shape: {} ticks, {} late (max {:.0} us), {} refused; {} targets taken, {} rejected; sender wrote {} ({} dropped), tick to write at most {:.0} us (fifo: {})",
                        s.ticks, s.late, s.max_lateness_us, s.refused, s.targets, r.rejected,
                        r.sender.setpoints, r.sender.setpoints_dropped, r.sender.max_delay_us, r.rt.fifo
                    )
                },
            )
        }
        BusCommand::Record(a) => {
            let out = a.out.clone().unwrap_or_else(|| {
                let p = demo::default_out();
                PathBuf::from(p.to_string_lossy().replace("demo-", "record-"))
            });
            run_node(
                "record",
                load(&a.node.config, |_| ())?,
                a.fifo_priority,
                a.node.duration,
                |cfg, ctx, stop| async move { recorder::run(cfg, &ctx, out, stop, None).await },
                |s| {
                    eprintln!("record: {} messages in {}", s.total(), s.path.display());
                    for (t, n) in &s.messages {
                        eprintln!("  {t}: {n}");
                    }
                },
            )
        }
        BusCommand::Demo(a) => {
            let cfg = load(&a.config, |_| ())?;
            let out = a.out.clone().unwrap_or_else(demo::default_out);
            let t0 = std::time::Instant::now();
            let rep = runtime()?
                .block_on(demo::run(cfg, out))
                .map_err(|e| fail("demo", e))?;
            let mut o = std::io::stdout();
            // a closed pipe (`| head`) is not an error worth a panic
            let _ = write!(o, "{}", demo::format_table(&rep));
            let _ = writeln!(o, "recording: {}", rep.recording.display());
            match &rep.plot {
                Ok(svg) => {
                    let _ = writeln!(o, "plot:      {}", svg.display());
                }
                Err(e) => {
                    let _ = writeln!(o, "plot:      not drawn: {e}");
                }
            }
            let _ = writeln!(o, "demo took {:.1} s", t0.elapsed().as_secs_f64());
            if rep.failures.is_empty() {
                Ok(())
            } else {
                Err(ExitCode::from(1))
            }
        }
        BusCommand::Send(a) => {
            let cfg = load(&a.config, |_| ())?;
            match runtime()?.block_on(crate::send::run(&cfg, &a)) {
                Ok(out) => {
                    print!("{out}");
                    Ok(())
                }
                Err(e) => {
                    eprintln!("slew send: {e}");
                    if a.json {
                        println!(
                            "{}",
                            serde_json::json!({"error": {"kind": e.kind(), "message": e.to_string()}})
                        );
                    }
                    Err(ExitCode::from(e.exit_code()))
                }
            }
        }
        BusCommand::Tune(a) => {
            let cfg = load(&a.config, |_| ())?;
            let out = a.out.clone().unwrap_or_else(|| {
                PathBuf::from(format!(
                    "recordings/tune-{}.mcap",
                    slew_recording::timestamp::file_stamp(crate::rt::system_now_ns())
                ))
            });
            let o = crate::tune::TuneOptions {
                kind: a.kind,
                excite: a.excite,
                excitation: a.excitation,
                hold_s: a.hold,
                rest_s: a.rest,
                max_residual_percent: a.max_residual,
                ..Default::default()
            };
            let t0 = std::time::Instant::now();
            let rep = runtime()?
                .block_on(crate::tune::run(cfg, out, &o))
                .map_err(|e| fail("tune", e))?;
            let mut o = std::io::stdout();
            if a.json {
                let _ = writeln!(
                    o,
                    "{}",
                    serde_json::to_string_pretty(&rep).unwrap_or_default()
                );
            } else {
                let _ = write!(o, "{}", crate::tune::format_report(&rep));
                let _ = writeln!(o, "tune took {:.1} s", t0.elapsed().as_secs_f64());
            }
            Ok(())
        }
        BusCommand::BenchBus(a) => {
            let cfg = load(&a.config, |_| ())?;
            let rep = runtime()?
                .block_on(bench::run(cfg, a.clone()))
                .map_err(|e| fail("bench-bus", e))?;
            print!("{}", rep.format());
            if a.json {
                println!("{}", rep.json());
            }
            Ok(())
        }
    }
}

/// Run one node until SIGINT/SIGTERM or `duration` seconds, then print its report: the four
/// node subcommands (`serve`, `play`, `plant`, `record`). The process goes under SCHED_FIFO
/// first if `fifo` asks for it (see [`process_fifo`]), then the runtime and the DDS context
/// are made; `node` gets the configuration, the context and the stop signal. A failure to
/// start or of the node is exit code 1.
fn run_node<R, E, F>(
    what: &'static str,
    cfg: Arc<BusConfig>,
    fifo: Option<i32>,
    duration: Option<Duration>,
    node: impl FnOnce(Arc<BusConfig>, Context, watch::Receiver<bool>) -> F,
    report: impl FnOnce(R),
) -> Result<(), ExitCode>
where
    F: Future<Output = Result<R, E>> + Send + 'static,
    R: Send + 'static,
    E: std::fmt::Display + Send + 'static,
{
    process_fifo(fifo);
    runtime()?.block_on(async move {
        let ctx = dds::context(&cfg).map_err(|e| fail(what, e))?;
        let (tx, rx) = watch::channel(false);
        let task = tokio::spawn(node(cfg, ctx, rx));
        shutdown_signal(duration).await;
        let _ = tx.send(true);
        let r = task
            .await
            .map_err(|e| fail(what, e))?
            .map_err(|e| fail(what, e))?;
        report(r);
        Ok(())
    })
}

fn print_play(r: playback::LoopReport) {
    eprintln!(
        "play: {} commands, {} ticks sent, {} late, {} skipped, {} failed, {} non-finite held (fifo: {}); idle stream: {} sent, {} failed, {} skipped",
        r.commands,
        r.ticks_sent,
        r.ticks_late,
        r.ticks_skipped,
        r.ticks_failed,
        r.non_finite,
        r.rt.fifo,
        r.idle_ticks,
        r.idle_failed,
        r.idle_skipped
    );
    let (l50, l99, lmax) = playback::LoopReport::stats(&r.lateness_us);
    let (p50, p99, pmax) = playback::LoopReport::stats(&r.period_error_us);
    let (u50, u99, umax) = playback::LoopReport::stats(&r.publish_us);
    eprintln!(
        "play: loop wake lateness p50/p99/max {l50:.1}/{l99:.1}/{lmax:.1} us, wake period error {p50:.1}/{p99:.1}/{pmax:.1} us, publish() {u50:.1}/{u99:.1}/{umax:.1} us"
    );
    let w = &r.sender;
    eprintln!(
        "play: sender thread wrote {} setpoints ({} dropped, refused for {:?}) and {} statuses ({} dropped); tick to write at most {:.0} us",
        w.setpoints,
        w.setpoints_dropped,
        playback::ports::SEND_RETRY,
        w.statuses,
        w.statuses_dropped,
        w.max_delay_us
    );
}

/// The configuration at `path` with the command line's overrides applied by `edit`; a bad
/// file is exit code 2.
fn load(path: &Path, edit: impl FnOnce(&mut BusConfig)) -> Result<Arc<BusConfig>, ExitCode> {
    let mut cfg = BusConfig::load(path).map_err(|e| {
        eprintln!("slew: {e}");
        ExitCode::from(2)
    })?;
    edit(&mut cfg);
    Ok(Arc::new(cfg))
}

fn fail(what: &str, e: impl std::fmt::Display) -> ExitCode {
    eprintln!("slew {what}: {e}");
    ExitCode::from(1)
}

/// Put the calling (main) thread under SCHED_FIFO at `priority` before the runtime and the DDS
/// participant exist, so their threads inherit it: the RustDDS event loop must not be preempted
/// by ordinary load while the real-time loop waits on its locks (priority inversion). The
/// real-time loop itself runs 10 above. No-op for `None`/0; failure is logged.
fn process_fifo(priority: Option<i32>) {
    if let Some(p) = priority.filter(|p| *p > 0) {
        let p = (p - 10).max(1);
        match crate::rt::set_sched_fifo(p) {
            Ok(()) => tracing::info!("process threads under SCHED_FIFO {p}"),
            Err(e) => tracing::warn!("SCHED_FIFO {p} not permitted ({e}); normal scheduler"),
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, ExitCode> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| {
            eprintln!("slew: cannot start the async runtime: {e}");
            ExitCode::from(1)
        })
}

/// Resolves on SIGINT or SIGTERM, or after `duration`.
pub async fn shutdown_signal(duration: Option<Duration>) {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = match signal(SignalKind::terminate()) {
        Ok(s) => Some(s),
        Err(e) => {
            tracing::warn!("no SIGTERM handler: {e}");
            None
        }
    };
    let term_fut = async {
        match term.as_mut() {
            Some(t) => {
                t.recv().await;
            }
            None => std::future::pending::<()>().await,
        }
    };
    let dur = async {
        match duration {
            Some(d) => tokio::time::sleep(d).await,
            None => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {},
        _ = term_fut => {},
        _ = dur => {},
    }
}
