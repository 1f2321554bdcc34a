//! Solve time of the thesis and MACE problems (including PMP and simulation
//! checks), and its scaling with the number of modes.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
mod common;

use common::{config, modes_problem, SHIPPED};
use slew_solver::solve;

fn shipped(c: &mut Criterion) {
    let mut g = c.benchmark_group("solve");
    g.sample_size(30);
    for name in SHIPPED {
        let p = config(name);
        g.bench_function(name, |b| {
            b.iter(|| solve(std::hint::black_box(&p)).expect("solves"))
        });
    }
    g.finish();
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
