//! Problems shared by the benches.

use slew_model::{Mode, SystemSpec};
use slew_solver::{Limits, Move, Problem};

/// The shipped problems every bench times: thesis 4.5 and the MACE designs.
pub const SHIPPED: [&str; 6] = [
    "spring_mass",
    "spring_mass_no_zeros",
    "mace_3mode",
    "mace_4mode",
    "mace_zeros",
    "mace_robust",
];

/// A shipped problem file from `config/`.
pub fn config(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_toml_str(&std::fs::read_to_string(&path).expect("config file")).expect("problem")
}

/// n lightly damped modes from 0.5 Hz up (×1.37 each), plus a rigid-body pole:
/// a gimbal-like plant for the scaling study.
pub fn modes_problem(n: usize) -> Problem {
    let modes = (0..n)
        .map(|k| Mode {
            hz: 0.5 * 1.37f64.powi(k as i32),
            zeta: 0.02 + 0.01 * k as f64,
        })
        .collect();
    Problem {
        system: SystemSpec {
            modes: Some(modes),
            rigid_body_poles: Some(1),
            dc_gain: Some(1.0),
            ..Default::default()
        },
        limits: Limits::amplitude(-1.0, 1.0),
        motion: Move { dy: 1.0 },
        design: Default::default(),
    }
}
