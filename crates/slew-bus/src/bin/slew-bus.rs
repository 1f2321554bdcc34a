//! `slew-bus`: the bus subcommands alone (the same as `slew serve|play|plant|record|demo|bench-bus`).

use clap::Parser;

#[derive(Parser)]
#[command(name = "slew-bus", about = "slew on a ROS 2 bus")]
struct Cli {
    #[command(subcommand)]
    cmd: slew_bus::cli::BusCommand,
}

fn main() -> std::process::ExitCode {
    slew_bus::cli::run(Cli::parse().cmd)
}
