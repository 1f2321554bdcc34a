//! Closed forms of the rigid body, the limits of the limits, and the grid reference.

use crate::{solve, Limits, PmpStatus, Problem};

fn rigid(u: f64, dy: f64, rate: Option<f64>, fuel: Option<f64>) -> Problem {
    let mut p = Problem::from_toml_str(&format!(
        "[system]\nnum = [1.0]\nden = [1.0, 0.0, 0.0]\n[limits]\nu_min = {}\nu_max = {u}\n[move]\ndy = {dy}\n",
        -u
    ))
    .unwrap();
    p.limits.rate = rate;
    p.limits.fuel = fuel;
    p
}

/// `p` with the system 1/den(s).
fn with_den(mut p: Problem, den: &str) -> Problem {
    let text = format!("[system]\nnum = [1.0]\nden = {den}\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 1.0\n");
    p.system = Problem::from_toml_str(&text).unwrap().system;
    p
}

/// y'' = u, |u| <= U, |u'| <= r, move D: the symmetric trapezoid (ramp a = U/r, hold h),
/// D = U (a + h)(2a + h), T = 4a + 2h; below D = 2U³/r² the triangle T = 4 (D/2r)^{1/3}.
fn trapezoid_time(u: f64, r: f64, d: f64) -> f64 {
    let a = u / r;
    if d <= 2.0 * u * a * a {
        4.0 * (d / (2.0 * r)).cbrt()
    } else {
        let h = 0.5 * (-3.0 * a + (a * a + 4.0 * d / u).sqrt());
        4.0 * a + 2.0 * h
    }
}

#[test]
fn rigid_body_with_a_rate_limit_is_the_trapezoid() {
    for (u, r, d) in [
        (1.0, 4.0, 1.0),
        (2.0, 3.0, 0.7),
        (1.0, 1.0, 5.0),
        (0.5, 20.0, 2.0),
    ] {
        let sol = solve(&rigid(u, d, Some(r), None)).unwrap();
        let t = trapezoid_time(u, r, d);
        assert!(
            (sol.arrival_time - t).abs() < 1e-9 * t,
            "U {u} r {r} D {d}: {} vs {t}",
            sol.arrival_time
        );
        assert!(sol.verification.peak_command <= u * (1.0 + 1e-9));
        assert!(sol.verification.max_residual < 1e-6 * d);
        assert!(sol
            .slopes
            .iter()
            .all(|s| (s.abs() - r).abs() < 1e-9 * r || *s == 0.0));
    }
}

#[test]
fn pure_rate_rigid_body_is_the_triangle_with_its_pmp_proof() {
    // D = 0.1 < 2U³/r² = 2: the amplitude limit is never reached.
    let sol = solve(&rigid(1.0, 0.1, Some(1.0), None)).unwrap();
    let t = 4.0 * (0.1f64 / 2.0).cbrt();
    assert!(
        (sol.arrival_time - t).abs() < 1e-9 * t,
        "{} vs {t}",
        sol.arrival_time
    );
    assert_eq!(sol.verification.pmp, PmpStatus::Optimal);
    assert!(
        sol.notes.iter().any(|n| n.contains("pure-rate")),
        "{:?}",
        sol.notes
    );
}

/// y'' = u, |u| <= U, ∫|u| <= F below the bang-bang fuel 2√(DU): bang-coast-bang with
/// pulses t1 = F/2U and coast (D − U t1²)/(U t1).
#[test]
fn rigid_body_with_a_fuel_budget_is_bang_coast_bang() {
    for (u, d, f) in [(1.0f64, 1.0, 1.0), (2.0, 3.0, 2.5), (1.0, 0.5, 0.2)] {
        assert!(f < 2.0 * (d * u).sqrt());
        let sol = solve(&rigid(u, d, None, Some(f))).unwrap();
        let t1 = f / (2.0 * u);
        let t = 2.0 * t1 + (d - u * t1 * t1) / (u * t1);
        assert!(
            (sol.arrival_time - t).abs() < 1e-9 * t,
            "U {u} D {d} F {f}: {} vs {t}",
            sol.arrival_time
        );
        assert!((sol.fuel.unwrap() - f).abs() < 1e-9 * f);
        assert_eq!(sol.verification.pmp, PmpStatus::Optimal, "{:?}", sol.notes);
        assert_eq!(sol.levels().iter().filter(|l| **l == 0.0).count(), 1);
    }
}

#[test]
fn a_loose_budget_gives_the_bang_bang_command() {
    let plain = solve(&rigid(1.0, 1.0, None, None)).unwrap();
    let sol = solve(&rigid(1.0, 1.0, None, Some(10.0))).unwrap();
    assert!((sol.arrival_time - plain.arrival_time).abs() < 1e-12);
    assert!((sol.fuel.unwrap() - 2.0).abs() < 1e-9);
}

#[test]
fn a_fast_rate_approaches_the_amplitude_only_answer() {
    let plain = solve(&rigid(1.0, 1.0, None, None)).unwrap();
    let mut last = f64::INFINITY;
    for r in [10.0, 100.0, 1000.0, 1e4] {
        let t = solve(&rigid(1.0, 1.0, Some(r), None)).unwrap().arrival_time;
        assert!(t < last && t > plain.arrival_time, "rate {r}: {t}");
        assert!(
            t - plain.arrival_time < 3.0 / r,
            "rate {r}: {t} vs {}",
            plain.arrival_time
        );
        last = t;
    }
}

#[test]
fn bad_values_and_unsupported_combinations_are_named() {
    let e = solve(&rigid(1.0, 1.0, Some(-1.0), None)).unwrap_err();
    assert!(
        e.to_string()
            .contains("limits.rate must be a finite value > 0"),
        "{e}"
    );
    let e = solve(&rigid(1.0, 1.0, Some(1.0), Some(1.0))).unwrap_err();
    assert!(e.to_string().contains("together"), "{e}");
    let stable = with_den(rigid(1.0, 0.5, None, Some(1.0)), "[1.0, 1.0]");
    let e = solve(&stable).unwrap_err();
    assert!(e.to_string().contains("rigid-body pole"), "{e}");
    // 1/s needs ∫u = D: a budget below D cannot make the move
    let mut single = with_den(rigid(1.0, 1.0, None, Some(0.5)), "[1.0, 0.0]");
    let e = solve(&single).unwrap_err();
    assert_eq!(e.kind(), "move", "{e}");
    assert!(e.to_string().contains("|dy|/K = 1"), "{e}");
    // just above the least: solved, and it spends no more than the budget
    single.limits.fuel = Some(1.05);
    let s = solve(&single).unwrap();
    assert!(s.fuel.unwrap() <= 1.05 * (1.0 + 1e-9));
}

#[test]
fn the_grid_reference_bounds_the_exact_answer_and_closes_in() {
    let p = rigid(1.0, 1.0, Some(4.0), None);
    let exact = solve(&p).unwrap().arrival_time;
    let mut last = f64::INFINITY;
    for cells in [32, 64, 128, 256] {
        let g = crate::limited::grid_optimum(&p, cells).unwrap();
        assert!(
            g.horizon >= exact * (1.0 - 1e-9),
            "{cells}: {} < {exact}",
            g.horizon
        );
        assert!(
            g.horizon <= last * (1.0 + 1e-9),
            "{cells}: {} > {last}",
            g.horizon
        );
        assert!(
            g.horizon - exact <= 4.0 * g.horizon / cells as f64,
            "{cells}: gap {}",
            g.horizon - exact
        );
        last = g.horizon;
    }
    let _ = Limits::amplitude(-1.0, 1.0);
}

/// y'' = u, |u| <= U, arriving by T_m with the least fuel: bang-coast-bang with
/// T_m = t₁ + D/(U t₁), t₁ = (T_m − √(T_m² − 4D/U))/2, fuel 2U t₁.
#[test]
fn the_fuel_optimal_rigid_body_command_is_the_closed_form() {
    let (u, d) = (1.5f64, 2.0);
    let t0 = 2.0 * (d / u).sqrt();
    for tm in [1.1 * t0, 1.5 * t0, 3.0 * t0] {
        let mut p = rigid(u, d, None, None);
        p.design.move_time = Some(tm);
        let s = solve(&p).unwrap();
        let t1 = 0.5 * (tm - (tm * tm - 4.0 * d / u).sqrt());
        assert!(
            (s.arrival_time - tm).abs() < 1e-8 * tm,
            "{} vs {tm}",
            s.arrival_time
        );
        assert!(
            (s.fuel.unwrap() - 2.0 * u * t1).abs() < 1e-7,
            "{:?} vs {}",
            s.fuel,
            2.0 * u * t1
        );
    }
    let mut p = rigid(u, d, None, None);
    p.design.move_time = Some(0.9 * t0);
    assert_eq!(solve(&p).unwrap_err().kind(), "move");
}

#[test]
fn the_fuel_sweep_follows_the_closed_form_and_slows_as_the_budget_falls() {
    let (u, d) = (1.0f64, 1.0);
    let pts = crate::limited::fuel_sweep(&rigid(u, d, None, None), 8).unwrap();
    assert_eq!(pts.len(), 8);
    assert!((pts[0].budget - 2.0 * (d * u).sqrt()).abs() < 1e-9);
    let mut last = 0.0;
    for p in &pts {
        let t = p.arrival_time.unwrap();
        let t1 = p.budget / (2.0 * u);
        assert!((t - (t1 + d / (u * t1))).abs() < 1e-8 * t, "{p:?}");
        assert!(t > last);
        last = t;
    }
}

/// The worked examples against their grid references: every grid arrives no sooner, and on
/// nested grids the gap shrinks (printed for docs/solver.md with --nocapture).
#[test]
fn the_worked_examples_close_in_on_their_grid_references() {
    for name in ["mace_3mode_rate", "spacecraft_fuel"] {
        let path = format!("{}/../../config/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let p = Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let exact = solve(&p).unwrap().arrival_time;
        let mut last = f64::INFINITY;
        for cells in [64, 128, 256, 512] {
            let g = crate::limited::grid_optimum(&p, cells).unwrap();
            let gap = g.horizon - exact;
            eprintln!(
                "{name}: {cells} cells, grid {:.6} s, exact {exact:.6} s, gap {gap:.2e} s",
                g.horizon
            );
            assert!(
                gap >= -1e-6 * exact && gap < last,
                "{name} {cells}: gap {gap}"
            );
            last = gap.max(0.0);
        }
    }
}
