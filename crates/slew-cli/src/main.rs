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
    Analysis(slew_analysis::cli::AnalysisCommand),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("SLEW_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Solve(args) => solve_cmd::run(&args),
        Command::Analysis(cmd) => slew_analysis::cli::run(cmd),
    }
}
