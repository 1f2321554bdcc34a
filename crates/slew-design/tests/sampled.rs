//! Sampled commands: the shortest ZOH sequence reaches rest exactly; on the continuous plant
//! under the hold the residual after the last sample is below 1e-9 of the move, while plainly
//! sampling the continuous-time time-optimal command leaves a visible residual.

mod common;

use common::{max_deviation, simulate_steps};
use slew_design::{design, CommandKind};
use slew_shaping::rest_state;
use slew_solver::Problem;

fn problem(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}", env!("CARGO_MANIFEST_DIR"));
    Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn check(name: &str, period: f64) -> f64 {
    let p = problem(name);
    let model = p.system.to_model().unwrap();
    let ss = model.realize();
    let d = design(&p, &CommandKind::Sampled { period }).unwrap();
    let steps: Vec<(f64, f64)> = d
        .command
        .steps
        .iter()
        .map(|s| (s.time, s.amplitude))
        .collect();
    let (x, u) = simulate_steps(&ss, &steps, d.move_time);
    let dy = p.motion.dy;
    let (xf, _) = rest_state(&ss.a, &ss.b, &ss.c, ss.d, dy, model.rigid_body_poles() > 0).unwrap();
    // Within the limits, and at rest: the state equals the rest state, so y stays at dy.
    assert!(steps
        .iter()
        .scan(0.0, |acc, s| {
            *acc += s.1;
            Some(*acc)
        })
        .all(|v| v >= p.limits.u_min - 1e-12 && v <= p.limits.u_max + 1e-12));
    let span = 5.0 * d.move_time.max(1.0);
    let dev = max_deviation(&ss, &x, u, dy, span, 5000);
    assert!(dev < 1e-9 * dy.abs(), "{name}: residual {dev}");
    assert!((&x - &xf).amax() < 1e-9 * dy.abs().max(1.0));
    d.move_time
}

#[test]
fn sampled_spring_mass_reaches_rest() {
    let t = check("spring_mass.toml", 0.02);
    // No faster than the continuous tail-free optimum (3.842 s), within one period of it.
    assert!((3.84 - 1e-9..=3.842 + 0.02 + 1e-9).contains(&t), "{t}");
}

#[test]
fn sampled_mace_reaches_rest() {
    check("mace_4mode.toml", 0.002);
}

#[test]
fn plain_sampling_of_the_continuous_command_leaves_residual() {
    let p = problem("mace_4mode.toml");
    let model = p.system.to_model().unwrap();
    let ss = model.realize();
    let h = 0.002;
    let to = design(&p, &CommandKind::TimeOptimal).unwrap();
    let n = (to.move_time / h).ceil() as usize + 1;
    let mut steps = Vec::new();
    let mut prev = 0.0;
    for k in 0..=n {
        let v = to.command.value_at(k as f64 * h);
        steps.push((k as f64 * h, v - prev));
        prev = v;
    }
    let (x, u) = simulate_steps(&ss, &steps, (n + 1) as f64 * h);
    let plain = max_deviation(&ss, &x, u, p.motion.dy, 3.0, 3000);
    let exact = check("mace_4mode.toml", h);
    assert!(exact >= to.move_time - 1e-9);
    assert!(
        plain > 1e-4 * p.motion.dy,
        "plain sampling residual {plain}"
    );
    eprintln!("plain sampling of the time-optimal command at {h} s: residual {plain:.3e}");
}
