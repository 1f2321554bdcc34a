//! slew against CasADi + IPOPT on the same problems, in the same run (issue 12: the
//! general optimal-control route a user would otherwise take).
//!
//! For each case the bench times slew's solve (median and p99 of `SLEW_BENCH_RUNS`,
//! default 200, including the PMP test and the simulation check) and hands the same
//! plant — the state-space realization of the user's model, limits and move — to
//! `benches/casadi/min_time.py`, which solves the minimum-time problem by direct
//! multiple shooting with a free final time (`SLEW_CASADI_INTERVALS` intervals,
//! default 100) and times `SLEW_CASADI_RUNS` (default 10) IPOPT solves from one cold
//! start; see that file for the formulation. The table gives both arrival times (the
//! grid's can only be as late or later, by about t_n / N) and the ratio of the medians.
//!
//! Set up once: `bash crates/slew-solver/benches/casadi/setup.sh` (a virtual
//! environment under target/ with the pinned CasADi), then
//! `cargo bench -p slew-solver --bench casadi`. `SLEW_CASADI_PYTHON` names another
//! interpreter with casadi and numpy. Without one the bench stops with that advice.
//! `SLEW_CASADI_ONLY=a,b` compares only the cases named.

mod common;
#[path = "common/timing.rs"]
mod timing;

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use common::{config, modes_problem, SHIPPED};
use serde_json::{json, Value};
use slew_solver::{solve, Problem};
use timing::percentiles;

/// The problems compared: thesis 4.1 and 4.3, the shipped problems and the scaling
/// family at 4 modes, each where slew's answer is a pulse train (a grid of
/// piecewise-constant values cannot hold the decaying tail at the zeros of the others).
/// Not modes/10: there one IPOPT solve takes minutes (21 states, 22 RK4 substeps an
/// interval), too long for a bench run.
fn cases() -> Vec<(String, Problem)> {
    let mut all: Vec<(String, Problem)> = ["ex4_1_rigid_body", "ex4_3_complex_poles"]
        .into_iter()
        .chain(SHIPPED)
        .map(|n| (n.to_string(), config(n)))
        .collect();
    all.push(("modes/4".to_string(), modes_problem(4)));
    // issue 13: a rate limit (pure-rate, and with amplitude holds), a fuel budget, a deflection
    // limit
    let mut pure_rate = config("mace_3mode_rate");
    pure_rate.limits.rate = Some(30.0);
    all.push(("mace_3mode_rate30".to_string(), pure_rate));
    for name in [
        "mace_3mode_rate",
        "spacecraft_fuel",
        "mace_3mode_deflection",
    ] {
        all.push((name.to_string(), config(name)));
    }
    // SLEW_CASADI_ONLY=a,b: only those cases
    if let Ok(only) = std::env::var("SLEW_CASADI_ONLY") {
        let only: Vec<&str> = only.split(',').map(str::trim).collect();
        all.retain(|(name, _)| only.contains(&name.as_str()));
    }
    all.retain(|(name, p)| {
        let pulse_train = solve(p).expect("solves").tail.is_empty();
        if !pulse_train {
            println!("{name}: a tail at the zeros, not compared");
        }
        pulse_train
    });
    all
}

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The rows of a realization's A.
fn rows(ss: &slew_model::StateSpace) -> Vec<Vec<f64>> {
    let n = ss.order();
    (0..n)
        .map(|i| (0..n).map(|j| ss.a[(i, j)]).collect())
        .collect()
}

/// The reference problem for min_time.py: the user's plant realized (A, B, C, D), and each
/// deflection output's realization with its bound.
fn reference(name: &str, p: &Problem, intervals: usize, runs: usize) -> Value {
    let ss = p.system.to_model().expect("model").realize();
    let deflection: Vec<Value> = p
        .limits
        .deflection
        .iter()
        .map(|d| {
            let o = d.system.to_model().expect("output model").realize();
            json!({ "a": rows(&o), "b": o.b.iter().collect::<Vec<_>>(), "c": o.c.iter().collect::<Vec<_>>(), "max": d.max })
        })
        .collect();
    json!({
        "name": name,
        "a": rows(&ss),
        "b": ss.b.iter().collect::<Vec<_>>(),
        "c": ss.c.iter().collect::<Vec<_>>(),
        "d": ss.d,
        "deflection": deflection,
        "u_min": p.limits.u_min,
        "u_max": p.limits.u_max,
        "dy": p.motion.dy,
        "intervals": intervals,
        "runs": runs,
        "rate": p.limits.rate,
        "fuel": p.limits.fuel,
    })
}

fn python() -> PathBuf {
    if let Ok(p) = std::env::var("SLEW_CASADI_PYTHON") {
        return PathBuf::from(p);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/casadi-venv/bin/python")
}

fn main() {
    let runs = env_usize("SLEW_BENCH_RUNS", 200);
    let intervals = env_usize("SLEW_CASADI_INTERVALS", 100);
    let casadi_runs = env_usize("SLEW_CASADI_RUNS", 10);
    let py = python();
    if !py.exists() {
        eprintln!(
            "no Python with CasADi at {} : run `bash crates/slew-solver/benches/casadi/setup.sh` or set SLEW_CASADI_PYTHON",
            py.display()
        );
        std::process::exit(2);
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/casadi/min_time.py");
    let problems = cases();
    let mut child = Command::new(&py)
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("start min_time.py");
    {
        let mut stdin = child.stdin.take().expect("stdin");
        for (name, p) in &problems {
            writeln!(stdin, "{}", reference(name, p, intervals, casadi_runs)).expect("write");
        }
    }
    // CasADi first (it runs while nothing else does), then slew on the same machine state.
    let out = child.wait_with_output().expect("min_time.py");
    assert!(out.status.success(), "min_time.py failed: {}", out.status);
    let answers: Vec<Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("min_time.py output"))
        .collect();
    println!(
        "{:<22} {:>10} {:>10} {:>10} | {:>10} {:>10} {:>10} {:>6} {:>16} | {:>9}",
        "case",
        "slew [us]",
        "p99 [us]",
        "t_n [s]",
        "IPOPT [ms]",
        "p99 [ms]",
        "t_n [s]",
        "iter",
        "status",
        "ratio"
    );
    for ((name, p), a) in problems.iter().zip(&answers) {
        let t_n = solve(p).expect("solves").arrival_time;
        let (m, p99) = percentiles(p, runs);
        let cm = a["median_s"].as_f64().unwrap_or(f64::NAN) * 1e3;
        let cp = a["p99_s"].as_f64().unwrap_or(f64::NAN) * 1e3;
        println!(
            "{:<22} {:>10.0} {:>10.0} {:>10.5} | {:>10.1} {:>10.1} {:>10.5} {:>6} {:>16} | {:>8.0}x",
            name,
            m,
            p99,
            t_n,
            cm,
            cp,
            a["t_n"].as_f64().unwrap_or(f64::NAN),
            a["iterations"].as_u64().unwrap_or(0),
            a["status"].as_str().unwrap_or("?"),
            cm * 1e3 / m
        );
    }
    println!(
        "slew: {runs} solves per case; CasADi {}: {casadi_runs} IPOPT solves per case, {intervals} intervals; ratio = median IPOPT / median slew",
        answers
            .first()
            .and_then(|a| a["casadi"].as_str())
            .unwrap_or("?")
    );
}
