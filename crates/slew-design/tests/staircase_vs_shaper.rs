//! Two independent routes to the shortest positive multi-mode shaper must agree:
//! the solver's positive staircase (thesis 5.3, exact Newton on times and
//! amplitudes) and slew-shaping's joint ZV (an LP on a fine grid).

use slew_design::{design, CommandKind};
use slew_solver::{solve, Problem};

#[test]
fn mace_staircase_matches_the_joint_zv_shaper() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/mace_4mode.toml");
    let mut p = Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    p.design.staircase = true;
    let stair = solve(&p).expect("staircase");
    p.design.staircase = false;
    let zv = design(&p, &"zv".parse::<CommandKind>().unwrap()).expect("joint zv");
    // The LP grid can only make the shaper longer, by at most one grid step (~0.5 %).
    assert!(
        zv.move_time >= stair.arrival_time - 1e-9,
        "{} < {}",
        zv.move_time,
        stair.arrival_time
    );
    assert!(
        zv.move_time <= stair.arrival_time * 1.005,
        "{} vs {}",
        zv.move_time,
        stair.arrival_time
    );
    assert!(stair.verification.max_residual < 1e-9);
    assert!(stair.amplitudes.iter().all(|&a| a > 0.0));
}
