//! Solve-time percentiles shared by the percentiles and CasADi benches (not by the
//! criterion bench, which times on its own).

use std::time::Instant;

use slew_recording::stats;
use slew_solver::{solve, Problem, Solution, SolveError};

/// Median and p99 (µs, nearest rank: the one percentile definition of slew,
/// `slew_recording::stats`) of `runs` timed solves of `p`, after three untimed ones.
pub fn percentiles(p: &Problem, runs: usize) -> (f64, f64) {
    percentiles_of(|| solve(std::hint::black_box(p)), runs)
}

/// [`percentiles`] of any solve.
pub fn percentiles_of(
    mut solve: impl FnMut() -> Result<Solution, SolveError>,
    runs: usize,
) -> (f64, f64) {
    for _ in 0..3 {
        solve().expect("solves");
    }
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            std::hint::black_box(solve().expect("solves"));
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    stats::sort(&mut t);
    let q = |p: f64| stats::percentile(&t, p).unwrap_or(f64::NAN);
    (q(50.0), q(99.0))
}
