//! `solve_near` (continuation from a neighbouring problem's command) returns the command the
//! cold `solve` returns for the same problem, takes the continued path where the switch
//! structure persists (its note says so: a test that cannot tell the paths apart would pass
//! with a continuation that always falls back), and falls back to the cold solve where the
//! structure changes or the path does not apply.

use slew_solver::{solve, solve_near, Problem, Solution};

const CONTINUED: &str = "continued from a neighbouring problem's command";

fn config(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn with_dy(p: &Problem, dy: f64) -> Problem {
    let mut q = p.clone();
    q.motion.dy = dy;
    q
}

fn continued(s: &Solution) -> bool {
    s.notes.iter().any(|n| n == CONTINUED)
}

/// The continued answer is the cold one: the same levels, switch times and arrival (to the
/// Newton tolerance, 1e-9 of t_n), the same tail, and both checked optimal.
fn assert_same(cont: &Solution, cold: &Solution, what: &str) {
    let tn = cold.arrival_time;
    assert!(
        (cont.arrival_time - tn).abs() <= 1e-9 * tn,
        "{what}: t_n {} vs cold {}",
        cont.arrival_time,
        tn
    );
    assert_eq!(cont.switch_times.len(), cold.switch_times.len(), "{what}");
    for (a, b) in cont.switch_times.iter().zip(&cold.switch_times) {
        assert!((a - b).abs() <= 1e-8 * tn, "{what}: switch {a} vs {b}");
    }
    for (a, b) in cont.amplitudes.iter().zip(&cold.amplitudes) {
        assert!(
            (a - b).abs() <= 1e-8 * b.abs().max(1.0),
            "{what}: step {a} vs {b}"
        );
    }
    assert_eq!(cont.tail.len(), cold.tail.len(), "{what}");
    for (a, b) in cont.tail.iter().zip(&cold.tail) {
        assert_eq!(a.zero, b.zero, "{what}");
        for k in 0..2 {
            let (x, y) = (a.coefficient[k], b.coefficient[k]);
            assert!(
                (x - y).abs() <= 1e-6 * y.abs().max(1e-3),
                "{what}: tail {x} vs {y}"
            );
        }
    }
    assert_eq!(cont.verification.pmp, cold.verification.pmp, "{what}");
    assert_eq!(
        cont.verification.pmp,
        slew_solver::PmpStatus::Optimal,
        "{what}"
    );
    assert!(cont.verification.max_residual <= 1e-6 * cold.final_value.abs().max(1e-3));
}

#[test]
fn a_nearby_move_is_continued_to_the_cold_answer() {
    // the shipped problems of the percentiles bench, the thesis' rigid-body examples, a
    // tail at four zero pairs (MACE), limits of another scale (±2 deg)
    for name in [
        "ex4_1_rigid_body",
        "ex4_3_complex_poles",
        "ex4_4_zero_two_rigid",
        "spring_mass",
        "spring_mass_no_zeros",
        "mace_3mode",
        "mace_4mode",
        "mace_zeros",
    ] {
        let p = config(name);
        let dy = p.motion.dy;
        let near = solve(&p).unwrap();
        for f in [0.97, 1.05] {
            let q = with_dy(&p, f * dy);
            let cold = solve(&q).unwrap();
            let cont = solve_near(&q, &near).unwrap();
            let what = format!("{name}, dy x {f}");
            assert!(continued(&cont), "{what}: fell back to the cold solve");
            assert!(!continued(&cold), "{what}");
            assert_same(&cont, &cold, &what);
        }
    }
}

#[test]
fn the_opposite_move_is_continued_mirrored() {
    for name in ["ex4_1_rigid_body", "spring_mass", "mace_zeros"] {
        let p = config(name);
        let near = solve(&p).unwrap();
        let q = with_dy(&p, -1.02 * p.motion.dy);
        let cont = solve_near(&q, &near).unwrap();
        assert!(continued(&cont), "{name}");
        assert_same(&cont, &solve(&q).unwrap(), name);
    }
}

#[test]
fn a_far_neighbour_or_another_path_still_gives_the_cold_answer() {
    // a move ten times larger: spring-mass with zeros may change its structure; whichever
    // path answers, the answer is the cold one
    let p = config("spring_mass");
    let near = solve(&p).unwrap();
    let q = with_dy(&p, 10.0 * p.motion.dy);
    assert_same(
        &solve_near(&q, &near).unwrap(),
        &solve(&q).unwrap(),
        "dy x 10",
    );
    // the neighbour of another system entirely (MACE's command for the spring-mass)
    let mace = solve(&config("mace_zeros")).unwrap();
    assert_same(
        &solve_near(&p, &mace).unwrap(),
        &solve(&p).unwrap(),
        "MACE start",
    );
    // a rate-limited problem is not continued: the cold rate-limited solve answers
    let r = config("mace_3mode_rate");
    let cold = solve(&r).unwrap();
    let cont = solve_near(&r, &solve(&config("mace_3mode")).unwrap()).unwrap();
    assert!(!continued(&cont));
    assert_eq!(cont.switch_times, cold.switch_times);
}

#[test]
fn an_infeasible_move_is_refused_as_the_cold_solve_refuses_it() {
    // dy/G(0) beyond the limits: the same typed error, continued or not
    let p = config("mace_zeros");
    let near = solve(&p).unwrap();
    let q = with_dy(&p, 5.0);
    let cold = solve(&q).unwrap_err().to_string();
    let cont = solve_near(&q, &near).unwrap_err().to_string();
    assert_eq!(cont, cold);
}

#[test]
fn a_malformed_neighbour_is_ignored() {
    // a hand-edited answer (NaN, falling times, no switches): the cold solve answers
    let p = config("mace_zeros");
    let cold = solve(&p).unwrap();
    let mut nan = cold.clone();
    nan.switch_times[1] = f64::NAN;
    let mut falling = cold.clone();
    falling.switch_times.reverse();
    let mut empty = cold.clone();
    empty.switch_times.clear();
    empty.amplitudes.clear();
    let mut inf_tail = cold.clone();
    inf_tail.tail[0].coefficient[0] = f64::INFINITY;
    for (what, near) in [
        ("NaN", nan),
        ("falling", falling),
        ("empty", empty),
        ("tail", inf_tail),
    ] {
        let s = solve_near(&p, &near).unwrap();
        assert!(!continued(&s), "{what}");
        assert_eq!(s.switch_times, cold.switch_times, "{what}");
    }
}
