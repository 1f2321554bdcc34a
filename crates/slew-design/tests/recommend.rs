//! `slew recommend` (issue 11): the recommended kind's worst residual over the band, checked
//! by exact simulation (the state propagated exactly across every step of the command, then
//! sampled every millisecond for 10 s; not the closed form the recommendation uses), is under
//! the tolerance at every perturbation tried and at fresh random ones; and every faster kind
//! fails the tolerance somewhere in the band.

use slew_design::recommend::{flexible, perturbations, perturbed, recommend, Band};
use slew_design::{default_kinds, design};
use slew_model::Model;
use slew_solver::Problem;

fn mace() -> Problem {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace_4mode.toml"
    ))
    .unwrap();
    Problem::from_toml_str(&text).unwrap()
}

/// `max |y(t) - dy|` (% of dy) for t from the last step to 10 s after it, every 1 ms, the
/// command (steps only) applied exactly.
fn simulated_residual(m: &Model, steps: &[slew_command::Step], dy: f64) -> f64 {
    let ss = m.realize();
    let mut x = nalgebra::DVector::zeros(ss.order());
    let (mut t, mut u) = (0.0, 0.0);
    for s in steps {
        if s.time > t {
            ss.zoh(s.time - t).step(&mut x, u);
            t = s.time;
        }
        u += s.amplitude;
    }
    let z = ss.zoh(0.001);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        worst = worst.max((ss.output(&x, u) - dy).abs());
        z.step(&mut x, u);
    }
    100.0 * worst / dy.abs()
}

#[test]
fn the_recommended_kind_stays_under_the_tolerance_by_exact_simulation() {
    let p = mace();
    let model = p.system.to_model().unwrap();
    let band = Band {
        frequency: 0.1,
        damping: 0.1,
    };
    let kinds = default_kinds(&model);
    let r = recommend(&p, &kinds, band, 5.0, 100, 7).unwrap();
    eprintln!("{}", r.to_text());
    let kind = r.recommended.clone().expect("a kind within 5 % at +-10 %");
    let cmd = design(&p, &kind.parse().unwrap()).unwrap();
    assert!(
        cmd.command.pieces.is_empty() && cmd.command.tail.is_empty(),
        "{kind}"
    );
    let dy = p.motion.dy;
    // every perturbation the recommendation tried, then 100 fresh draws
    let modes = flexible(&model).len();
    let tried = perturbations(modes, band, 100, 7);
    let fresh = perturbations(modes, band, 100, 12345).split_off(8 * modes + 256);
    let sim = |sets: &[Vec<(f64, f64)>]| {
        sets.iter()
            .map(|set| simulated_residual(&perturbed(&model, set).unwrap(), &cmd.command.steps, dy))
            .fold(0.0, f64::max)
    };
    let (on_tried, on_fresh) = (sim(&tried), sim(&fresh));
    let claimed = r
        .candidates
        .iter()
        .find(|c| c.kind == kind)
        .unwrap()
        .worst_residual_percent;
    eprintln!(
        "{kind}: worst residual by simulation {on_tried:.4} % (fresh draws {on_fresh:.4} %), by the closed form {claimed:.4} %"
    );
    assert!(
        on_tried <= 5.0 && on_fresh <= 5.0,
        "{kind}: {on_tried} / {on_fresh} % by simulation"
    );
    // on the same perturbations, sampling every ms finds a peak at most the true one, and
    // close to it
    assert!(
        on_tried <= claimed * 1.001 + 1e-9,
        "{on_tried} vs {claimed}"
    );
    assert!(on_tried >= 0.98 * claimed, "{on_tried} vs {claimed}");
    // the rule: every faster kind leaves more than the tolerance somewhere in the band
    let t = r
        .candidates
        .iter()
        .find(|c| c.kind == kind)
        .unwrap()
        .move_time;
    for c in r.candidates.iter().filter(|c| c.move_time < t) {
        assert!(
            !c.within_tolerance && c.worst_residual_percent > 5.0,
            "{c:?}"
        );
    }
}

#[test]
fn a_tighter_band_admits_a_faster_kind_and_bad_settings_are_refused() {
    let p = mace();
    let kinds: Vec<_> = ["time-optimal", "zv", "zvd", "ei", "ei2"]
        .iter()
        .map(|k| k.parse().unwrap())
        .collect();
    let pick = |f: f64| {
        let r = recommend(
            &p,
            &kinds,
            Band {
                frequency: f,
                damping: f,
            },
            5.0,
            50,
            1,
        )
        .unwrap();
        let k = r.recommended.clone().unwrap();
        let t = r.candidates.iter().find(|c| c.kind == k).unwrap().move_time;
        (k, t)
    };
    let (narrow, wide) = (pick(0.02), pick(0.2));
    assert!(narrow.1 <= wide.1, "{narrow:?} vs {wide:?}");
    let bad = |f: f64, tol: f64| {
        recommend(
            &p,
            &kinds,
            Band {
                frequency: f,
                damping: f,
            },
            tol,
            10,
            1,
        )
    };
    assert!(bad(1.5, 5.0)
        .unwrap_err()
        .to_string()
        .contains("--uncertainty"));
    assert!(bad(0.1, -1.0)
        .unwrap_err()
        .to_string()
        .contains("--max-residual"));
}
