//! `slew solve PROBLEM.toml [--json]`, and `slew solve --batch PROBLEMS.jsonl`
//! (see [`batch`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use serde::Serialize;
use serde_json::json;
use slew_solver::{solve, Problem, SolveError};

#[path = "batch.rs"]
mod batch;

#[derive(Args)]
pub struct SolveArgs {
    /// Problem file (TOML: [system], [limits], [move], optional [design]).
    #[arg(required_unless_present = "batch", conflicts_with = "batch")]
    pub problem: Option<PathBuf>,
    /// Solve every problem of a JSON-lines file (one problem per line: a JSON string
    /// of TOML text, {"problem_toml": TOML, "kind": K}, or a problem object) in
    /// parallel; one compact JSON answer per line, in input order.
    #[arg(long, value_name = "PROBLEMS.jsonl")]
    pub batch: Option<PathBuf>,
    /// Print the command as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Command kind: time-optimal (default; robust and tail-limited designs come
    /// from [design]), or zv, zvd, zvdd, ei, ei2, ei3, um-zv, um-zvd, step, pulse,
    /// smooth, sampled[:PERIOD] (see `slew compare`).
    #[arg(long)]
    pub kind: Option<String>,
}

/// Reads and solves; maps errors to exit status 2.
pub fn run(args: &SolveArgs) -> ExitCode {
    let problem = match (&args.batch, &args.problem) {
        (Some(batch), _) => return batch::run(batch, args.kind.as_deref()),
        (None, Some(p)) => p.as_path(),
        (None, None) => {
            eprintln!("slew: give a problem file or --batch PROBLEMS.jsonl");
            return ExitCode::from(2);
        }
    };
    if let Some(kind) = args.kind.as_deref().filter(|k| *k != "time-optimal") {
        return run_kind(args, problem, kind);
    }
    // design.sample_period selects the sampled command of that period.
    if let Some(h) = std::fs::read_to_string(problem)
        .ok()
        .and_then(|t| Problem::from_toml_str(&t).ok())
        .and_then(|p| p.design.sample_period)
    {
        return run_kind(args, problem, &format!("sampled:{h}"));
    }
    let result = std::fs::read_to_string(problem)
        .map_err(|e| SolveError::Parse(format!("cannot read {}: {e}", problem.display())))
        .and_then(|text| Problem::from_toml_str(&text))
        .and_then(|p| solve(&p));
    match result {
        Ok(sol) if args.json => print_json(&sol, "solution"),
        Ok(sol) => {
            let label = std::fs::read_to_string(problem)
                .ok()
                .and_then(|t| Problem::from_toml_str(&t).ok())
                .map_or("time-optimal", |p| p.command_label());
            out(&sol.table(label));
            ExitCode::SUCCESS
        }
        Err(e) => fail(args.json, e.kind(), e.to_string()),
    }
}

/// Prints `value` as pretty JSON: success, or exit status 1 if the `what` cannot be encoded.
fn print_json(value: &impl Serialize, what: &str) -> ExitCode {
    match serde_json::to_string_pretty(value) {
        Ok(s) => {
            out(&format!("{s}\n"));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("slew: cannot encode the {what}: {e}");
            ExitCode::from(1)
        }
    }
}

/// Reports a failure of `kind` on stderr (and, with `--json`, as
/// `{"error": {"kind", "message"}}` on stdout): exit status 2.
fn fail(json: bool, kind: &str, message: String) -> ExitCode {
    eprintln!("slew: {message}");
    if json {
        out(&format!(
            "{}\n",
            json!({ "error": { "kind": kind, "message": message } })
        ));
    }
    ExitCode::from(2)
}

/// `--kind K` other than time-optimal: designed by slew-design.
fn run_kind(args: &SolveArgs, path: &Path, kind: &str) -> ExitCode {
    let kind: slew_design::CommandKind = match kind.parse() {
        Ok(k) => k,
        Err(e) => return fail(args.json, "kind", format!("{e}")),
    };
    let problem = match slew_design::cli::load(path) {
        Ok(p) => p,
        Err(e) => return fail(args.json, "parse", e.to_string()),
    };
    match slew_design::design(&problem, &kind) {
        Ok(d) if args.json => print_json(&d, "command"),
        Ok(d) => {
            out(&d.table());
            ExitCode::SUCCESS
        }
        Err(e) => fail(args.json, "design", e.to_string()),
    }
}

/// Write to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn out(text: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().write_all(text.as_bytes());
}
