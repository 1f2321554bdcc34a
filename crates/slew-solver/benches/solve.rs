//! Solve time of the thesis and MACE problems (including PMP and simulation
//! checks), and its scaling with the number of modes.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use slew_model::{Mode, SystemSpec};
use slew_solver::{solve, Limits, Move, Problem};

fn config(name: &str) -> Problem {
    let path = format!("{}/../../config/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_toml_str(&std::fs::read_to_string(&path).expect("config file")).expect("problem")
}

fn shipped(c: &mut Criterion) {
    let mut g = c.benchmark_group("solve");
    g.sample_size(30);
    for name in [
        "spring_mass",
        "spring_mass_no_zeros",
        "mace_3mode",
        "mace_4mode",
        "mace_zeros",
        "mace_robust",
    ] {
        let p = config(name);
        g.bench_function(name, |b| {
            b.iter(|| solve(std::hint::black_box(&p)).expect("solves"))
        });
    }
    g.finish();
}

/// n lightly damped modes from 0.5 Hz up, plus a rigid-body pole: a gimbal-like plant.
fn modes_problem(n: usize) -> Problem {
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
        limits: Limits {
            u_min: -1.0,
            u_max: 1.0,
        },
        motion: Move { dy: 1.0 },
        design: Default::default(),
    }
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("modes");
    g.sample_size(15);
    for n in 1..=10 {
        let p = modes_problem(n);
        g.bench_with_input(BenchmarkId::from_parameter(n), &p, |b, p| {
            b.iter(|| solve(std::hint::black_box(p)).expect("solves"))
        });
    }
    g.finish();
}

criterion_group!(benches, shipped, scaling);
criterion_main!(benches);
