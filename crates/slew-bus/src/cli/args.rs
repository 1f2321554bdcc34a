//! The options of the bus subcommands ([`BusCommand`] and its argument structs).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use clap::{Args, Subcommand};

use super::load;
use crate::config::{BusConfig, PlantClock};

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
    /// the process takes (see [`process_fifo`](super::node::process_fifo)); a bad file is exit
    /// code 2.
    pub(super) fn load(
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
