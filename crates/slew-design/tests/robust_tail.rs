//! Robust (5.1.3, Figs. 5.6-5.8) and tail-limited (5.2, Figs. 5.9-5.12) commands on the
//! spring-mass system of section 4.5: each is slower than the time-optimal command and more
//! insensitive where it was designed to be, measured as 5 % insensitivity widths.
//!
//! These depend on the solver's `design.robust` and `design.tail_settle`.

use slew_design::insensitivity::{curves, ratio_grid};
use slew_design::{design, CommandKind, Curve, Designed};
use slew_solver::Problem;

fn spring_mass() -> Problem {
    let path = format!(
        "{}/../../config/spring_mass.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Problem::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn widths(p: &Problem, d: &Designed) -> Vec<Curve> {
    let model = p.system.to_model().unwrap();
    curves(&model, d, p.motion.dy, &ratio_grid(0.5, 1.5, 101).unwrap()).unwrap()
}

/// Widths of (complex pole, real pole, complex zero).
fn by_root(cs: &[Curve]) -> (f64, f64, f64) {
    let find = |what: &str, complex: bool| {
        cs.iter()
            .find(|c| c.item.what == what && (c.item.nominal[1] != 0.0) == complex)
            .map(|c| c.width.width)
            .unwrap()
    };
    (find("pole", true), find("pole", false), find("zero", true))
}

#[test]
fn robust_commands_are_slower_and_wider_at_their_poles() {
    let p = spring_mass();
    let to = design(&p, &CommandKind::TimeOptimal).unwrap();
    assert!(
        (to.move_time - 1.72924).abs() < 1e-4,
        "t_n {}",
        to.move_time
    );
    let (c0, r0, z0) = by_root(&widths(&p, &to));

    // Robust at the complex pole only (Fig. 5.7): "2" is the second-slowest non-rigid pole.
    let rc = design(&p, &"robust:2".parse().unwrap()).unwrap();
    assert!(rc.move_time > to.move_time * 1.5 && rc.move_time < to.move_time * 2.5);
    let (c1, r1, _) = by_root(&widths(&p, &rc));
    assert!(
        c1 > 3.0 * c0,
        "complex-pole width {c1} vs time-optimal {c0}"
    );
    assert!(c1 > 0.6);
    assert!(r1 > r0 * 0.9);

    // Robust at both the real and the complex pole (Fig. 5.8): about three times slower.
    let rb = design(&p, &"robust".parse().unwrap()).unwrap();
    assert!(rb.move_time > rc.move_time && rb.move_time < to.move_time * 4.5);
    let (c2, r2, z2) = by_root(&widths(&p, &rb));
    assert!(
        c2 > 3.0 * c0 && r2 > 5.0 * r0,
        "widths {c2} {r2} vs {c0} {r0}"
    );
    // Not designed for the zero: little change there (Fig. 5.8, third plot).
    assert!(z2 < 2.0 * z0);
}

#[test]
fn tail_limited_commands_are_slower_and_wider_at_the_zero() {
    let p = spring_mass();
    let to = design(&p, &CommandKind::TimeOptimal).unwrap();
    let (_, _, z0) = by_root(&widths(&p, &to));
    let u_lim = 1.0;
    let mut last_time = to.move_time;
    let mut last_width = z0;
    for t in [12.0, 6.0] {
        let d = design(&p, &CommandKind::TailLimited { time: t }).unwrap();
        assert!(
            d.move_time > last_time,
            "tail {t}: t_n {} not > {last_time}",
            d.move_time
        );
        let tail = d.tail_length(0.05, u_lim).unwrap();
        assert!(tail <= t + 0.05, "tail {t}: settles after {tail}");
        let (_, _, z) = by_root(&widths(&p, &d));
        assert!(
            z > last_width,
            "tail {t}: zero width {z} not > {last_width}"
        );
        last_time = d.move_time;
        last_width = z;
    }
    // No tail at all: insensitive to the zero over the whole range (Fig. 5.12).
    let nt = design(&p, &CommandKind::NoTail).unwrap();
    assert!(nt.command.tail.is_empty() && nt.move_time > last_time);
    let cs = widths(&p, &nt);
    let zero = cs.iter().find(|c| c.item.what == "zero").unwrap();
    assert!(zero.width.open && zero.residual_percent.iter().all(|r| *r < 1e-6));
}
