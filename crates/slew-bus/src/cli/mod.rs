//! The bus subcommands of `slew` (`serve`, `play`, `plant`, `record`, `demo`, `bench-bus`).
//!
//! Exit codes: 0 success, 1 a runtime failure (DDS, file, node), 2 a bad configuration or
//! argument.

mod args;
mod node;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use crate::config::BusConfig;
use crate::{bench, demo, plant, playback, recorder, serve};
use node::run_node;

pub use args::{
    BenchArgs, BusCommand, DemoArgs, NodeArgs, PlantArgs, RecordArgs, RtArgs, TuneArgs,
};
pub use node::shutdown_signal;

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
