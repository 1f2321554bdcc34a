//! The bus subcommands of `slew` (`serve`, `play`, `plant`, `record`, `demo`, `bench-bus`).
//!
//! Exit codes: 0 success, 1 a runtime failure (DDS, file, node), 2 a bad configuration or
//! argument.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use clap::{Args, Subcommand};

use crate::config::{BusConfig, PlantClock};
use crate::{bench, dds, demo, plant, playback, recorder, serve};

/// Options every node takes.
#[derive(Args, Debug, Clone)]
pub struct NodeArgs {
    /// Scenario configuration (topics, QoS, joints, rates, models).
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Stop after this many seconds (default: run until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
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

/// Options of `slew bench-bus`.
#[derive(Args, Debug, Clone)]
pub struct BenchArgs {
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Stream length in seconds.
    #[arg(long, default_value_t = 60.0)]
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
    /// Record every slew topic to an MCAP file (finished on SIGINT/SIGTERM).
    Record(RecordArgs),
    /// Run all four nodes, play every command kind of the scenario, print the table.
    Demo(DemoArgs),
    /// Measure a long stream over separate node processes (period error, lost, latency, CPU).
    BenchBus(BenchArgs),
}

/// Install a stderr tracing subscriber unless the binary already did (RUST_LOG overrides).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        tracing_subscriber::EnvFilter::new("info,rustdds=off,ros2_client=error")
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn load(path: &std::path::Path) -> Result<Arc<BusConfig>, ExitCode> {
    BusConfig::load(path).map(Arc::new).map_err(|e| {
        eprintln!("slew: {e}");
        ExitCode::from(2)
    })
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

/// Resolves on SIGINT or SIGTERM, or after `duration` seconds.
pub async fn shutdown_signal(duration: Option<f64>) {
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
            Some(d) if d.is_finite() && d >= 0.0 => {
                tokio::time::sleep(Duration::from_secs_f64(d)).await
            }
            _ => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {},
        _ = term_fut => {},
        _ = dur => {},
    }
}

fn with_fifo(cfg: Arc<BusConfig>, p: Option<i32>, plant_too: bool) -> Arc<BusConfig> {
    match p {
        None => cfg,
        Some(p) => {
            let mut c = (*cfg).clone();
            c.playback.sched_fifo_priority = p;
            if plant_too {
                c.plant.sched_fifo_priority = p;
            }
            Arc::new(c)
        }
    }
}

/// Draws the SVG of a recording (`recording`, `svg`); `slew` passes slew-recording's plot.
pub type Plotter = fn(&Path, &Path) -> Result<(), String>;

/// Run one bus subcommand (`slew demo` draws no plot: see [`run_with`]).
pub fn run(cmd: BusCommand) -> ExitCode {
    run_with(cmd, None)
}

/// Run one bus subcommand; `slew demo` draws its plot with `plot`.
pub fn run_with(cmd: BusCommand, plot: Option<Plotter>) -> ExitCode {
    init_logging();
    match run_inner(cmd, plot) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}

fn fail(what: &str, e: impl std::fmt::Display) -> ExitCode {
    eprintln!("slew {what}: {e}");
    ExitCode::from(1)
}

fn run_inner(cmd: BusCommand, plot: Option<Plotter>) -> Result<(), ExitCode> {
    match cmd {
        BusCommand::Serve(a) => {
            let cfg = load(&a.config)?;
            runtime()?.block_on(async move {
                let ctx = dds::context(&cfg).map_err(|e| fail("serve", e))?;
                let (tx, rx) = tokio::sync::watch::channel(false);
                let c = cfg.clone();
                let task = tokio::spawn(async move { serve::run(c, &ctx, rx).await });
                shutdown_signal(a.duration).await;
                let _ = tx.send(true);
                let rep = task
                    .await
                    .map_err(|e| fail("serve", e))?
                    .map_err(|e| fail("serve", e))?;
                eprintln!(
                    "serve: {} requests, {} solved, {} failed",
                    rep.requests, rep.solved, rep.failed
                );
                Ok(())
            })
        }
        BusCommand::Play(a) => {
            let cfg = with_fifo(load(&a.node.config)?, a.fifo_priority, false);
            process_fifo(Some(cfg.playback.sched_fifo_priority));
            runtime()?.block_on(async move {
                let ctx = dds::context(&cfg).map_err(|e| fail("play", e))?;
                let (tx, rx) = tokio::sync::watch::channel(false);
                let c = cfg.clone();
                let task = tokio::spawn(async move { playback::run(c, &ctx, rx).await });
                shutdown_signal(a.node.duration).await;
                let _ = tx.send(true);
                let rep = task
                    .await
                    .map_err(|e| fail("play", e))?
                    .map_err(|e| fail("play", e))?;
                eprintln!(
                    "play: {} commands, {} ticks sent, {} late, {} skipped, {} failed (fifo: {}); idle stream: {} sent, {} failed, {} skipped",
                    rep.commands,
                    rep.ticks_sent,
                    rep.ticks_late,
                    rep.ticks_skipped,
                    rep.ticks_failed,
                    rep.rt.fifo,
                    rep.idle_ticks,
                    rep.idle_failed,
                    rep.idle_skipped
                );
                let (l50, l99, lmax) = playback::LoopReport::stats(&rep.lateness_us);
                let (p50, p99, pmax) = playback::LoopReport::stats(&rep.period_error_us);
                let (u50, u99, umax) = playback::LoopReport::stats(&rep.publish_us);
                eprintln!(
                    "play: loop wake lateness p50/p99/max {l50:.1}/{l99:.1}/{lmax:.1} us, wake period error {p50:.1}/{p99:.1}/{pmax:.1} us, publish() {u50:.1}/{u99:.1}/{umax:.1} us"
                );
                Ok(())
            })
        }
        BusCommand::Plant(pa) => {
            let a = &pa.rt;
            let mut c = (*load(&a.node.config)?).clone();
            if let Some(p) = a.fifo_priority {
                c.plant.sched_fifo_priority = p;
            }
            if let Some(seed) = pa.seed {
                c.plant.noise_seed = seed;
            }
            if let Some(clock) = pa.clock {
                c.plant.clock = clock;
            }
            let cfg = Arc::new(c);
            process_fifo(Some(cfg.plant.sched_fifo_priority));
            runtime()?.block_on(async move {
                let ctx = dds::context(&cfg).map_err(|e| fail("plant", e))?;
                let (tx, rx) = tokio::sync::watch::channel(false);
                let c = cfg.clone();
                let task = tokio::spawn(async move { plant::run(c, &ctx, rx).await });
                shutdown_signal(a.node.duration).await;
                let _ = tx.send(true);
                let rep = task
                    .await
                    .map_err(|e| fail("plant", e))?
                    .map_err(|e| fail("plant", e))?;
                eprintln!(
                    "plant: {} setpoints, {} own-clock steps, {} gaps, {} states published, {} rejected",
                    rep.setpoints, rep.hold_ticks, rep.gaps, rep.published, rep.rejected
                );
                Ok(())
            })
        }
        BusCommand::Record(a) => {
            let cfg = load(&a.node.config)?;
            let out = a.out.clone().unwrap_or_else(|| {
                let p = demo::default_out();
                PathBuf::from(p.to_string_lossy().replace("demo-", "record-"))
            });
            process_fifo(a.fifo_priority);
            runtime()?.block_on(async move {
                let ctx = dds::context(&cfg).map_err(|e| fail("record", e))?;
                let (tx, rx) = tokio::sync::watch::channel(false);
                let c = cfg.clone();
                let task = tokio::spawn(async move { recorder::run(c, &ctx, out, rx, None).await });
                shutdown_signal(a.node.duration).await;
                let _ = tx.send(true);
                let s = task
                    .await
                    .map_err(|e| fail("record", e))?
                    .map_err(|e| fail("record", e))?;
                eprintln!("record: {} messages in {}", s.total(), s.path.display());
                for (t, n) in &s.messages {
                    eprintln!("  {t}: {n}");
                }
                Ok(())
            })
        }
        BusCommand::Demo(a) => {
            let cfg = load(&a.config)?;
            let out = a.out.clone().unwrap_or_else(demo::default_out);
            let t0 = std::time::Instant::now();
            let rep = runtime()?
                .block_on(demo::run(cfg, out))
                .map_err(|e| fail("demo", e))?;
            print!("{}", demo::format_table(&rep));
            println!("recording: {}", rep.recording.display());
            let svg = demo::svg_for(&rep.recording);
            match plot.map(|p| p(&rep.recording, &svg)) {
                Some(Ok(())) => println!("plot:      {}", svg.display()),
                Some(Err(e)) => println!("plot:      not drawn: {e}"),
                None => println!(
                    "plot:      `slew plot {} --out F.svg` draws it",
                    rep.recording.display()
                ),
            }
            println!("demo took {:.1} s", t0.elapsed().as_secs_f64());
            if rep.failures.is_empty() {
                Ok(())
            } else {
                Err(ExitCode::from(1))
            }
        }
        BusCommand::BenchBus(a) => {
            let cfg = load(&a.config)?;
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
