//! Stand-alone front end for the analysis subcommands (the `slew` binary embeds the same
//! `AnalysisCommand`); used to regenerate the figures under `docs/`:
//!
//! ```text
//! cargo run --release -p slew-design --example analysis -- compare config/mace_zeros.toml --out docs/compare-mace.svg
//! ```

use clap::Parser;
use slew_design::cli::{run, AnalysisCommand};

#[derive(Parser)]
#[command(name = "slew-design")]
struct Cli {
    #[command(subcommand)]
    cmd: AnalysisCommand,
}

fn main() -> std::process::ExitCode {
    run(Cli::parse().cmd)
}
