//! Problems of the random sweep (tests/random_systems.rs) that once failed, kept with the fix
//! they needed. Each must solve, verify in simulation and pass the PMP test.

use slew_solver::{solve, PmpStatus, Problem};

fn solve_file(name: &str) -> slew_solver::Solution {
    let path = format!(
        "{}/tests/regressions/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("regression problem");
    let p = Problem::from_toml_str(&text).expect("problem");
    let s = solve(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        s.verification.max_residual <= 1e-6 * p.motion.dy.abs(),
        "{name}"
    );
    assert_eq!(s.verification.pmp, PmpStatus::Optimal, "{name}");
    s
}

/// The LP pressed the tail on the lower limit at its start (τ = 0) and at an interior peak
/// 14 ms later; both tracked onto the same extremum, a duplicate KKT row on which every line
/// search failed at every cell count. Fixed by merging coincident extrema before Newton starts.
#[test]
fn tail_peak_at_the_tail_start() {
    let s = solve_file("tail_peak_at_tail_start");
    assert_eq!(s.switch_times.len(), 5);
    assert!(
        (s.arrival_time - 1.193994).abs() < 1e-6,
        "{}",
        s.arrival_time
    );
}
