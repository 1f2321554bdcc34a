//! Solve-time percentiles (median, p99) for the shipped problems and the
//! 1..10-mode scaling family, with each figure also given as a ratio to a
//! baseline measured in the same run (the thesis 4.1 rigid-body solve), so that
//! numbers from a noisy shared machine can be compared.
//!
//! Rows `NAME near` time `solve_near`: the problem with a move 3 % larger, continued from
//! the command of NAME's own move (a service answering a stream of nearby moves); each row
//! checks that the continued path answered (else the bench stops: it would time the cold
//! solve under another name).
//!
//! `cargo bench -p slew-solver --bench percentiles` (SLEW_BENCH_RUNS sets the
//! number of timed solves per case, default 200).

mod common;
#[path = "common/timing.rs"]
mod timing;

use common::{config, modes_problem, SHIPPED};
use slew_solver::{solve, solve_near, Problem};
use timing::{percentiles, percentiles_of};

/// The cases with a `near` row (continuation from the same problem's command at dy).
const NEAR: [&str; 6] = [
    "ex4_3_complex_poles",
    "spring_mass",
    "mace_3mode",
    "mace_4mode",
    "mace_zeros",
    "modes/10",
];

fn main() {
    // `cargo bench` passes --bench; nothing else to parse.
    let runs: usize = std::env::var("SLEW_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    // thesis 4.1 (the baseline) and 4.3 (the 2-pole oscillator of issue 12's targets) first
    let mut cases: Vec<(String, Problem)> = ["ex4_1_rigid_body", "ex4_3_complex_poles"]
        .into_iter()
        .chain(SHIPPED)
        .collect::<Vec<_>>()
        .iter()
        .map(|n| (n.to_string(), config(n)))
        .collect();
    for n in 1..=10 {
        cases.push((format!("modes/{n}"), modes_problem(n)));
    }
    // issue 13: a rate limit (pure-rate, and with amplitude holds) and a fuel budget
    let mut pure_rate = config("mace_3mode_rate");
    pure_rate.limits.rate = Some(30.0);
    cases.push(("mace_3mode_rate30".into(), pure_rate));
    cases.push(("mace_3mode_rate60".into(), config("mace_3mode_rate")));
    cases.push(("spacecraft_fuel".into(), config("spacecraft_fuel")));
    cases.push((
        "mace_3mode_deflection".into(),
        config("mace_3mode_deflection"),
    ));
    let (base, _) = percentiles(&cases[0].1, runs);
    println!(
        "{:<22} {:>12} {:>12} {:>10} {:>10}",
        "case", "median [us]", "p99 [us]", "median/b", "p99/b"
    );
    for (name, p) in &cases {
        let r = if (name.starts_with("modes/") && name.len() > 7)
            || name.ends_with("rate60")
            || name.ends_with("fuel")
            || name.ends_with("deflection")
        {
            runs / 4
        } else {
            runs
        };
        let (m, p99) = percentiles(p, r.max(20));
        row(name, m, p99, base);
        if NEAR.contains(&name.as_str()) {
            let near = solve(p).expect("solves");
            let mut q = p.clone();
            q.motion.dy *= 1.03;
            let continued = solve_near(&q, &near).expect("solves");
            assert!(
                continued.notes.iter().any(|n| n.starts_with("continued")),
                "{name}: the 3 % larger move was not continued"
            );
            let (m, p99) =
                percentiles_of(|| solve_near(std::hint::black_box(&q), &near), r.max(20));
            row(&format!("{name} near"), m, p99, base);
        }
    }
    println!("near: solve_near of the move x 1.03 from the command of the row above's move");
    println!("baseline b = median of ex4_1_rigid_body in this run: {base:.0} us; {runs} solves per case (modes >= 10, rate60, fuel, deflection: a quarter)");
}

fn row(name: &str, median: f64, p99: f64, base: f64) {
    println!(
        "{:<22} {:>12.0} {:>12.0} {:>10.1} {:>10.1}",
        name,
        median,
        p99,
        median / base,
        p99 / base
    );
}
