//! Problems of the random sweep (tests/random_systems.rs) that once failed, kept with the fix
//! they needed. Each must solve, verify in simulation and pass the PMP test — or, where the
//! solver cannot yet solve it, fail with a typed error rather than return a wrong command;
//! every returned command is checked by the sweep's independent checker (tests/independent).

mod independent;

use independent::{grid_lp::Bound, Cmd, Plant};
use num_complex::Complex64 as C;
use slew_solver::{solve, PmpStatus, Problem, SolveError};

fn load(name: &str) -> Problem {
    let path = format!(
        "{}/tests/regressions/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("regression problem");
    Problem::from_toml_str(&text).expect("problem")
}

fn solve_file(name: &str) -> slew_solver::Solution {
    let p = load(name);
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

/// Roots as the sweep generated them, each with its multiplicity.
fn roots(list: &[[f64; 2]]) -> Vec<(C, usize)> {
    let mut out: Vec<(C, usize)> = Vec::new();
    for r in list {
        let v = C::new(r[0], r[1]);
        match out.iter_mut().find(|(w, _)| *w == v) {
            Some(e) => e.1 += 1,
            None => out.push((v, 1)),
        }
    }
    out
}

/// The answer to a problem whose returned tail once left the limits: a typed error, or a
/// command the independent checker accepts (inside the limits by its own tail scan, at
/// rest by residues, and not beaten by the grid LP 0.1 % sooner). Returns whether it solved.
fn never_over_the_limits(name: &str, plant: &Plant) -> bool {
    let p = load(name);
    let (u_min, u_max, dy) = (p.limits.u_min, p.limits.u_max, p.motion.dy);
    let s = match solve(&p) {
        Err(SolveError::NoSolution(_) | SolveError::NotOptimal(_)) => return false,
        Err(e) => panic!("{name}: unexpected error {e}"),
        Ok(s) => s,
    };
    let cmd = Cmd::from_solution(&s);
    let peak = plant.peak_ratio(&cmd, u_min, u_max);
    assert!(
        peak <= 1.0 + 1e-9,
        "{name}: command reaches {peak} of the limit"
    );
    let residual = plant.residual(&cmd, dy);
    assert!(residual <= 1e-6 * dy.abs(), "{name}: residual {residual:e}");
    let tn = s.arrival_time;
    let early = plant.grid_lp_defect((u_min, u_max), dy, tn * 0.999, 200, Bound::Lower);
    let late = plant.grid_lp_defect((u_min, u_max), dy, tn * 1.01, 200, Bound::Upper);
    assert!(
        matches!((early, late), (Some(e), Some(l)) if l < 1e-6 && e > 1e-8 && e > 30.0 * l),
        "{name}: grid LP defects {early:?} at 0.999 t_n, {late:?} at 1.01 t_n"
    );
    true
}

fn plant_of(name: &str) -> Plant {
    let sys = load(name).system;
    let (poles, zeros) = (sys.poles.expect("poles"), sys.zeros.unwrap_or_default());
    Plant::new(roots(&poles), roots(&zeros), 1.0)
}

/// Sweep case 1128 of 10 000 (rigid body, two real poles, two modes, two zero pairs): the
/// returned tail reached 1.51 of the lower limit. The solver now rejects any candidate
/// whose pulse levels or tail extrema leave the limits, and this case solves at a finer
/// start; the independent checker confirms the command.
#[test]
fn tail_beyond_the_limits_case_1128_solves_inside_them() {
    let name = "tail_over_limits_1128";
    assert!(
        never_over_the_limits(name, &plant_of(name)),
        "{name} solves"
    );
}

/// Sweep case 5444 (two undamped modes among ten poles, two zero pairs): the tail reached
/// 1.28 of the limit. Every start now either leaves the limits (rejected) or fails Newton:
/// a typed error, never the over-limit command.
#[test]
fn tail_beyond_the_limits_case_5444_is_not_returned() {
    let name = "tail_over_limits_5444";
    never_over_the_limits(name, &plant_of(name));
}

/// Sweep case 8786 (num/den with a rigid-body pole and an undamped mode): the tail reached
/// 1.0005 of the limit. The exact roots the sweep generated the polynomials from are
/// given here, for the independent check.
#[test]
fn tail_beyond_the_limits_case_8786_is_not_returned() {
    let poles = [
        [0.0, 0.0],
        [-4.803454922372384, 0.0],
        [0.0, 14.876782668024841],
        [0.0, -14.876782668024841],
        [-7.719551865346366, 13.514921830733522],
        [-7.719551865346366, -13.514921830733522],
    ];
    let zeros = [
        [-5.358332451644148, 0.0],
        [-0.6362871475089835, 0.0],
        [-1.8388457746041709, 22.229109844515254],
        [-1.8388457746041709, -22.229109844515254],
    ];
    let plant = Plant::new(roots(&poles), roots(&zeros), 1.0);
    never_over_the_limits("tail_over_limits_8786", &plant);
}
