//! A stand-alone front end for trying the subcommands before `slew` dispatches them:
//! `cargo run -p slew-replay --example replay_cli -- info FILE.mcap`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[derive(Parser)]
#[command(name = "slew-replay")]
enum Cli {
    #[command(flatten)]
    Replay(slew_replay::cli::ReplayCommand),
    /// Plot setpoints and response of a recording to SVG.
    Plot {
        file: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    match Cli::parse() {
        Cli::Replay(c) => slew_replay::cli::run(c),
        Cli::Plot {
            file,
            out,
            topics,
            json,
        } => slew_replay::cli::plot_cmd(&file, &out, &topics, json),
    }
}
