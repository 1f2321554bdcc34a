//! Solve-time percentiles (median, p99) for the shipped problems and the
//! 1..10-mode scaling family, with each figure also given as a ratio to a
//! baseline measured in the same run (the thesis 4.1 rigid-body solve), so that
//! numbers from a noisy shared machine can be compared.
//!
//! `cargo bench -p slew-solver --bench percentiles` (SLEW_BENCH_RUNS sets the
//! number of timed solves per case, default 200).

mod common;
#[path = "common/timing.rs"]
mod timing;

use common::{config, modes_problem, SHIPPED};
use slew_solver::Problem;
use timing::percentiles;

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
        println!(
            "{:<22} {:>12.0} {:>12.0} {:>10.1} {:>10.1}",
            name,
            m,
            p99,
            m / base,
            p99 / base
        );
    }
    println!("baseline b = median of ex4_1_rigid_body in this run: {base:.0} us; {runs} solves per case (modes >= 10, rate60, fuel, deflection: a quarter)");
}
