//! The `slew info | analyze | replay | recover` subcommands (and [`plot_cmd`] for
//! `slew plot FILE.mcap`).
//!
//! Exit codes: 0 success; 2 bad input (unreadable file, not MCAP, no message, bad option), with
//! one line on stderr, or `{"error":{"kind","message"}}` on stdout with `--json`; 1 when the
//! output could not be written. A truncated input is not an error: what was lost is reported.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::analysis::{analyze, analyze_joints, AnalyzeOptions};
use crate::error::ReplayError;
use crate::info::info;
use crate::pacing::Pacing;
use crate::read::Recording;
use crate::{plot, recover, replay};

/// The recording subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum ReplayCommand {
    /// Channels, types, counts, duration and recorded commands of an MCAP file (like `ros2 bag info`).
    Info(InfoArgs),
    /// Per-move response figures, setpoint timing, losses and latency of a recording.
    Analyze(AnalyzeArgs),
    /// Replay a recording with its relative timing (into a new MCAP with --out, or a timing rehearsal).
    Replay(ReplayArgs),
    /// Write a valid, finished MCAP from a truncated or damaged one.
    Recover(RecoverArgs),
}

/// `slew info`.
#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Topic of the recorded solutions.
    #[arg(long, default_value = "/slew/solutions")]
    pub solutions_topic: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `slew analyze`.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Setpoint topic (std_msgs/msg/Float64MultiArray).
    #[arg(long, default_value = "/gimbal/commands")]
    pub commands_topic: String,
    /// Measured positions (sensor_msgs/msg/JointState).
    #[arg(long, default_value = "/joint_states")]
    pub states_topic: String,
    /// Playback status (slew_interfaces/msg/PlaybackStatus).
    #[arg(long, default_value = "/slew/status")]
    pub status_topic: String,
    /// Solutions (slew_interfaces/msg/Solution).
    #[arg(long, default_value = "/slew/solutions")]
    pub solutions_topic: String,
    /// Plays (slew_interfaces/msg/Play): which command each joint of a move played.
    #[arg(long, default_value = "/slew/play")]
    pub play_topic: String,
    /// Nominal setpoint period in ms.
    #[arg(long, default_value_t = 2.0)]
    pub period_ms: f64,
    /// Steady-state gain setpoint -> position.
    #[arg(long, default_value_t = 1.0)]
    pub dc_gain: f64,
    /// Index of the driven joint (default: the setpoint element that moves most).
    #[arg(long, conflicts_with = "all_joints")]
    pub joint: Option<usize>,
    /// Report every driven joint (each joint whose setpoints change), one analysis per joint
    /// (with --json: an array).
    #[arg(long)]
    pub all_joints: bool,
    /// Setpoint-detected moves: seconds of constant setpoint that end a move.
    #[arg(long, default_value_t = 0.5)]
    pub quiet_s: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `slew replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The MCAP file.
    pub file: PathBuf,
    /// Topics to replay, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Speed factor.
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    /// Start again after the last message.
    #[arg(long = "loop")]
    pub looping: bool,
    /// With --loop: number of passes (default: until interrupted).
    #[arg(long)]
    pub passes: Option<u64>,
    /// Skip the first S seconds.
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// Also publish /clock (rosgraph_msgs/msg/Clock, the recorded log times; bus replays only).
    #[arg(long)]
    pub clock: bool,
    /// Give each message the DDS source timestamp it was recorded with (its publish time, else
    /// its log time), all shifted by one constant so that the first goes out stamped now
    /// (default: the time it is sent). The data keep their own times: slew's setpoints their
    /// ticks, so a fresh plant sees the same grid, gaps included. Bus replays only, one pass.
    #[arg(long)]
    pub keep_stamps: bool,
    /// Write the replayed messages (times = emission times) to this MCAP instead of the bus.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only pace the messages and report the timing (publish nothing).
    #[arg(long)]
    pub dry_run: bool,
    /// Bus configuration (DDS domain and interfaces) for republishing.
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Seconds to wait for subscribers to match before the first message (with
    /// --wait-matching-subscriptions: at most this long).
    #[arg(long, default_value_t = 1.0)]
    pub wait: f64,
    /// Keep-last depth of every republished topic's writer instead of the recorded one (its
    /// `offered_qos_profiles`): a reliable writer repairs a lost message only while it is in
    /// this history, so a faster-than-recorded replay (`--rate`) onto a busy machine wants more
    /// than a recording's small depth. 1 to 100000.
    #[arg(long, value_name = "N")]
    pub qos_depth: Option<usize>,
    /// Start once every replayed topic has N matched subscriptions and the counts have held
    /// still for 0.5 s (2 s with DDS Security), instead of after a fixed --wait; fail if that
    /// does not happen within --wait seconds (the name of `ros2 topic pub`'s option). 0: the
    /// fixed wait.
    #[arg(long, default_value_t = 0)]
    pub wait_matching_subscriptions: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `slew recover` (also `slew record --recover IN OUT`).
#[derive(Debug, clap::Args)]
pub struct RecoverArgs {
    /// The damaged MCAP.
    pub input: PathBuf,
    /// The valid copy to write.
    pub output: PathBuf,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| {
        serde_json::json!({"error": {"kind": "internal", "message": e.to_string()}}).to_string()
    })
}

fn read_nonempty(path: &std::path::Path) -> Result<Recording, ReplayError> {
    let rec = Recording::read(path)?;
    if rec.messages.is_empty() {
        return Err(ReplayError::Empty(format!(
            "{} ({})",
            path.display(),
            rec.integrity.describe()
        )));
    }
    Ok(rec)
}

fn warn_lost(rec: &Recording, json: bool) {
    if !json && !rec.integrity.is_intact() {
        eprintln!("warning: {}", rec.integrity.describe());
    }
}

fn info_cmd(a: &InfoArgs) -> Result<String, ReplayError> {
    let rec = Recording::read(&a.file)?;
    let i = info(&rec, &a.file.display().to_string(), &a.solutions_topic);
    Ok(if a.json { to_json(&i) } else { i.to_text() })
}

fn analyze_cmd(a: &AnalyzeArgs) -> Result<String, ReplayError> {
    if !(a.period_ms.is_finite() && a.period_ms > 0.0) {
        return Err(ReplayError::BadNumber {
            option: "--period-ms",
            value: a.period_ms,
            expected: "> 0",
        });
    }
    if !(a.dc_gain.is_finite() && a.dc_gain != 0.0) {
        return Err(ReplayError::BadNumber {
            option: "--dc-gain",
            value: a.dc_gain,
            expected: "finite and nonzero",
        });
    }
    let rec = read_nonempty(&a.file)?;
    warn_lost(&rec, a.json);
    let o = AnalyzeOptions {
        commands_topic: a.commands_topic.clone(),
        states_topic: a.states_topic.clone(),
        status_topic: a.status_topic.clone(),
        solutions_topic: a.solutions_topic.clone(),
        play_topic: a.play_topic.clone(),
        period_s: a.period_ms / 1e3,
        dc_gain: a.dc_gain,
        quiet_s: a.quiet_s.max(0.0),
        joint: a.joint,
        ..Default::default()
    };
    let file = a.file.display().to_string();
    if a.all_joints {
        let all = analyze_joints(&rec, &file, &o);
        return Ok(if a.json {
            to_json(&all)
        } else {
            all.iter()
                .map(|r| r.to_text())
                .collect::<Vec<_>>()
                .join("\n")
        });
    }
    let r = analyze(&rec, &file, &o);
    Ok(if a.json { to_json(&r) } else { r.to_text() })
}

/// Where `slew replay` sends a recording when neither `--out` nor `--dry-run` is given: onto
/// the ROS 2 bus. This crate has no DDS dependency; the bus crate implements it
/// (`slew_bus::republish`) and the `slew` binary passes it to [`run_replay`].
pub trait BusTarget {
    /// Republish `rec` (the topics of `a`, or all) paced by `p`.
    fn republish(
        &self,
        rec: &Recording,
        a: &ReplayArgs,
        p: &Pacing,
    ) -> Result<replay::ReplayReport, ReplayError>;
}

fn replay_cmd(a: &ReplayArgs, bus: Option<&dyn BusTarget>) -> Result<String, ReplayError> {
    let to_bus = a.out.is_none() && !a.dry_run;
    if a.clock && !to_bus {
        return Err(ReplayError::Conflicting {
            option: "--clock",
            conflict: "publishes on the bus: not with --out or --dry-run",
        });
    }
    if a.keep_stamps && !to_bus {
        return Err(ReplayError::Conflicting {
            option: "--keep-stamps",
            conflict: "stamps what goes on the bus: not with --out or --dry-run",
        });
    }
    if a.qos_depth.is_some() && !to_bus {
        return Err(ReplayError::Conflicting {
            option: "--qos-depth",
            conflict: "sets the bus writers' history: not with --out or --dry-run",
        });
    }
    if a.wait_matching_subscriptions > 0 && !to_bus {
        return Err(ReplayError::Conflicting {
            option: "--wait-matching-subscriptions",
            conflict: "waits for readers on the bus: not with --out or --dry-run",
        });
    }
    if a.keep_stamps && a.looping {
        return Err(ReplayError::Conflicting {
            option: "--keep-stamps",
            conflict: "one pass only: not with --loop",
        });
    }
    if to_bus && bus.is_none() {
        return Err(ReplayError::NoBus);
    }
    let rec = read_nonempty(&a.file)?;
    warn_lost(&rec, a.json);
    let p = Pacing {
        rate: a.rate,
        start_s: a.start,
        looping: a.looping,
        passes: a.passes,
    };
    let r = if let (true, Some(bus)) = (to_bus, bus) {
        for t in &a.topics {
            if rec.channel_of(t).is_none() {
                return Err(ReplayError::UnknownTopic {
                    topic: t.clone(),
                    recording: "the recording".into(),
                });
            }
        }
        bus.republish(&rec, a, &p)?
    } else {
        replay::replay_to_file(&rec, &a.topics, &p, a.out.as_deref())?
    };
    Ok(if a.json {
        to_json(&r)
    } else {
        format!(
            "replayed {} messages ({} passes) in {:.3} s; lateness p50 {:.0} us, p99 {:.0} us, max {:.0} us{}{}",
            r.messages,
            r.passes,
            r.wall_s,
            r.lateness_us.p50.unwrap_or(f64::NAN),
            r.lateness_us.p99.unwrap_or(f64::NAN),
            r.lateness_us.max.unwrap_or(f64::NAN),
            if r.publish_failures > 0 {
                format!("; {} publish failures", r.publish_failures)
            } else {
                String::new()
            },
            r.output.map(|o| format!("; written to {o}")).unwrap_or_default()
        )
    })
}

fn recover_cmd(a: &RecoverArgs) -> Result<String, ReplayError> {
    let r = recover::recover(&a.input, &a.output)?;
    Ok(if a.json {
        to_json(&r)
    } else {
        format!(
            "wrote {} messages on {} channels to {}; input: {}",
            r.messages_written,
            r.channels,
            r.output,
            r.input_integrity.describe()
        )
    })
}

fn finish(result: Result<String, ReplayError>, json: bool) -> ExitCode {
    match result {
        Ok(out) => {
            // a closed pipe (`| head`) is not an error worth a panic
            let _ = writeln!(std::io::stdout(), "{}", out.trim_end());
            ExitCode::SUCCESS
        }
        Err(e) => {
            let code = if e.is_bad_input() { 2 } else { 1 };
            if json {
                let _ = writeln!(
                    std::io::stdout(),
                    "{}",
                    serde_json::json!({"error": {"kind": e.kind(), "message": e.to_string()}})
                );
            } else {
                eprintln!("error: {}", e.to_string().replace('\n', " "));
            }
            ExitCode::from(code)
        }
    }
}

/// Run one subcommand without printing: its output text (or JSON) or the error.
pub fn execute(cmd: &ReplayCommand) -> Result<String, ReplayError> {
    match cmd {
        ReplayCommand::Info(a) => info_cmd(a),
        ReplayCommand::Analyze(a) => analyze_cmd(a),
        ReplayCommand::Replay(a) => replay_cmd(a, None),
        ReplayCommand::Recover(a) => recover_cmd(a),
    }
}

/// Run one subcommand; prints its output and maps the outcome to the exit code.
pub fn run(cmd: ReplayCommand) -> ExitCode {
    let json = match &cmd {
        ReplayCommand::Info(a) => a.json,
        ReplayCommand::Analyze(a) => a.json,
        ReplayCommand::Replay(a) => a.json,
        ReplayCommand::Recover(a) => a.json,
    };
    finish(execute(&cmd), json)
}

/// `slew replay` with the bus as the target of a replay without `--out` / `--dry-run`.
pub fn run_replay(a: &ReplayArgs, bus: &dyn BusTarget) -> ExitCode {
    finish(replay_cmd(a, Some(bus)), a.json)
}

/// `slew plot FILE.mcap --out FILE.svg [--topics ...]`, for the lead's dispatcher: same exit
/// code contract as [`run`].
pub fn plot_cmd(
    file: &std::path::Path,
    out: &std::path::Path,
    topics: &[String],
    json: bool,
) -> ExitCode {
    let r = plot::plot_recording(file, out, topics).map(|s| {
        if json {
            to_json(&s)
        } else {
            format!("wrote {} ({} panels)", s.output, s.panels)
        }
    });
    finish(r, json)
}
