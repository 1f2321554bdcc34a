//! A stand-alone front end for trying the subcommands before `slew` dispatches them:
//! `cargo run -p slew-recording --example replay_cli -- info FILE.mcap`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[derive(Parser)]
#[command(name = "slew-recording")]
enum Cli {
    #[command(flatten)]
    Replay(slew_recording::cli::ReplayCommand),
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
        Cli::Replay(c) => slew_recording::cli::run(c),
        Cli::Plot {
            file,
            out,
            topics,
            json,
        } => slew_recording::cli::plot_cmd(&file, &out, &topics, json),
    }
}
