//! `slew solve PROBLEM.toml [--json]`, and `slew solve --batch PROBLEMS.jsonl`
//! (see [`batch`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use serde::Serialize;
use serde_json::json;
use slew_solver::{solve, Problem, Solution, SolveError};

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
            let label = match std::fs::read_to_string(problem)
                .ok()
                .and_then(|t| Problem::from_toml_str(&t).ok())
            {
                Some(p) if p.design.staircase => "positive-staircase",
                Some(p) if p.design.tail_settle.is_some() => "tail-limited time-efficient",
                Some(p) if !p.design.robust.is_empty() => "robust time-optimal",
                _ => "time-optimal",
            };
            print!("{}", table(&sol, label));
            ExitCode::SUCCESS
        }
        Err(e) => fail(args.json, e.kind(), e.to_string()),
    }
}

/// Prints `value` as pretty JSON: success, or exit status 1 if the `what` cannot be encoded.
fn print_json(value: &impl Serialize, what: &str) -> ExitCode {
    match serde_json::to_string_pretty(value) {
        Ok(s) => {
            println!("{s}");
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
        println!(
            "{}",
            json!({ "error": { "kind": kind, "message": message } })
        );
    }
    ExitCode::from(2)
}

/// A readable rendering of a solution.
pub fn table(s: &Solution, label: &str) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let levels = s.levels();
    let _ = writeln!(
        out,
        "{label} command: {} switches, arrival t_n = {:.6} s",
        s.switch_times.len(),
        s.arrival_time
    );
    let _ = writeln!(
        out,
        "{:>4}  {:>12}  {:>12}  {:>12}",
        "j", "t_j [s]", "a_j", "level after"
    );
    let mut acc = 0.0;
    for (j, (&t, &a)) in s.switch_times.iter().zip(&s.amplitudes).enumerate() {
        acc += a;
        let _ = writeln!(out, "{:>4}  {:>12.6}  {:>12.6}  {:>12.6}", j, t, a, acc);
    }
    debug_assert_eq!(levels.len() + 1, s.amplitudes.len());
    if !s.tail.is_empty() {
        let _ = writeln!(out, "tail after t_n (τ = t − t_n): Σ c·τ^k/k!·e^(zτ)");
        for term in &s.tail {
            let _ = writeln!(
                out,
                "  z = {:>10.6} {:+.6}i   c = {:>10.6} {:+.6}i{}",
                term.zero[0],
                term.zero[1],
                term.coefficient[0],
                term.coefficient[1],
                if term.power > 0 {
                    format!("   k = {}", term.power)
                } else {
                    String::new()
                }
            );
        }
    }
    let _ = writeln!(out, "final command level: {:.6}", s.final_value);
    let v = &s.verification;
    let _ = writeln!(
        out,
        "verification: PMP {:?}, max residual after t_n {:.2e}, peak |u| {:.6}",
        v.pmp, v.max_residual, v.peak_command
    );
    for n in &s.notes {
        let _ = writeln!(out, "note: {n}");
    }
    let _ = writeln!(out, "solved in {:.0} µs", s.solve_time_us);
    out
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
            println!(
                "{} command: {} steps, move time {:.6} s, peak |u| {:.6}",
                d.kind,
                d.command.steps.len(),
                d.move_time,
                d.peak_command()
            );
            println!("{:>4}  {:>12}  {:>12}", "j", "t_j [s]", "a_j");
            for (j, s) in d.command.steps.iter().enumerate() {
                println!("{:>4}  {:>12.6}  {:>12.6}", j, s.time, s.amplitude);
            }
            for n in &d.notes {
                println!("note: {n}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => fail(args.json, "design", e.to_string()),
    }
}
