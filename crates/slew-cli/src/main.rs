//! `slew`: time-optimal feedforward commands, and the nodes that play them on a
//! ROS 2 bus.
//!
//! Exit codes: 0 success, 1 runtime failure (I/O, bus), 2 bad input (the
//! problem, the system or the arguments), with a one-line message on stderr.

mod solve_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "slew",
    version,
    about = "Time-optimal rest-to-rest commands for linear systems, on a ROS 2 bus"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a problem file and print the command (table, or JSON with --json).
    Solve(solve_cmd::SolveArgs),
    #[command(flatten)]
    Analysis(slew_design::cli::AnalysisCommand),
    #[command(flatten)]
    Bus(slew_bus::cli::BusCommand),
    #[command(flatten)]
    Replay(slew_recording::cli::ReplayCommand),
    /// Identify the plant from a recording: modes with standard errors, DC gain, zeros, fit
    /// quality, and a problem file for `slew solve`.
    Identify(slew_identify::cli::IdentifyArgs),
}

fn main() -> ExitCode {
    slew_bus::cli::init_logging();
    let cli = Cli::parse();
    match cli.command {
        Command::Solve(args) => solve_cmd::run(&args),
        // `slew plot` takes a problem file or a recording.
        Command::Analysis(slew_design::cli::AnalysisCommand::Plot(args))
            if args.problem.extension().is_some_and(|e| e == "mcap") =>
        {
            slew_recording::cli::plot_cmd(&args.problem, &args.out, &args.topics, args.json)
        }
        Command::Analysis(cmd) => slew_design::cli::run(cmd),
        Command::Bus(slew_bus::cli::BusCommand::Record(args)) if args.recover.is_some() => {
            let paths = args.recover.unwrap_or_default();
            slew_recording::cli::run(slew_recording::cli::ReplayCommand::Recover(
                slew_recording::cli::RecoverArgs {
                    input: paths[0].clone(),
                    output: paths[1].clone(),
                    json: false,
                },
            ))
        }
        Command::Bus(cmd) => slew_bus::cli::run(cmd),
        // `slew replay FILE` without --out/--dry-run republishes onto the bus.
        Command::Replay(slew_recording::cli::ReplayCommand::Replay(args)) => {
            slew_recording::cli::run_replay(&args, &slew_bus::republish::Bus)
        }
        Command::Replay(cmd) => slew_recording::cli::run(cmd),
        Command::Identify(args) => slew_identify::cli::run(&args),
    }
}
