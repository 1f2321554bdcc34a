//! The command of a linear system scales with its limits and move: solving in
//! radians instead of degrees must give the same switch times and the scaled
//! amplitudes, tail and residual, with levels exactly at the limits.

use slew_solver::{solve, PmpStatus, Problem};

fn load(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn degrees_and_radians_give_the_same_command() {
    for name in ["mace_4mode", "mace_zeros", "mace_robust", "spring_mass"] {
        let deg = load(name);
        let k = std::f64::consts::PI / 180.0;
        let mut rad = deg.clone();
        rad.limits.u_min *= k;
        rad.limits.u_max *= k;
        rad.motion.dy *= k;
        let (a, b) = (
            solve(&deg).unwrap(),
            solve(&rad).unwrap_or_else(|e| panic!("{name} in radians: {e}")),
        );
        assert_eq!(b.verification.pmp, PmpStatus::Optimal, "{name}");
        assert_eq!(a.switch_times.len(), b.switch_times.len(), "{name}");
        for (x, y) in a.switch_times.iter().zip(&b.switch_times) {
            assert!((x - y).abs() < 1e-9, "{name}: {x} vs {y}");
        }
        for (x, y) in a.amplitudes.iter().zip(&b.amplitudes) {
            assert!((x * k - y).abs() < 1e-9 * k, "{name}: {x} vs {y}");
        }
        assert!(
            b.levels()
                .iter()
                .all(|&l| l == rad.limits.u_max || l == rad.limits.u_min),
            "{name}: {:?}",
            b.levels()
        );
        assert!(
            b.verification.max_residual < 1e-9 * rad.motion.dy.abs(),
            "{name}"
        );
        assert!((b.verification.peak_command - a.verification.peak_command * k).abs() < 1e-9 * k);
    }
}
