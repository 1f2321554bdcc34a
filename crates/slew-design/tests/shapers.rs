//! Shapers against exact simulation: zero residual vibration at the design frequency for the
//! zero-vibration family (single and multi-mode, damped and undamped), and exactly Vtol for EI.

mod common;

use common::{max_deviation, simulate_steps};
use slew_model::SystemSpec;
use slew_shaping::{convolved, joint, shaped_move, Mode, MoveSpec, ShaperKind};

fn system(modes: &[(f64, f64)]) -> slew_model::Model {
    SystemSpec {
        modes: Some(modes.iter().map(|&(hz, zeta)| Mode { hz, zeta }).collect()),
        dc_gain: Some(1.0),
        ..Default::default()
    }
    .to_model()
    .unwrap()
}

fn spec() -> MoveSpec {
    MoveSpec {
        rigid_body_poles: 0,
        dc_gain: 1.0,
        u_min: -2.0,
        u_max: 2.0,
        dy: 1.0,
    }
}

/// Residual peak (fraction of the move) after the shaped step, by exact simulation.
fn residual(model: &slew_model::Model, shaper: &slew_shaping::Shaper, span: f64) -> f64 {
    let ss = model.realize();
    let cmd = shaped_move(&spec(), shaper).unwrap();
    let steps: Vec<(f64, f64)> = cmd.steps.iter().map(|s| (s.time, s.amplitude)).collect();
    let (x, u) = simulate_steps(&ss, &steps, cmd.end_time());
    max_deviation(&ss, &x, u, 1.0, span, 4000)
}

#[test]
fn zero_vibration_family_leaves_no_residual() {
    for &(hz, zeta) in &[(1.0, 0.0), (1.55, 0.04), (2.0, 0.3)] {
        let model = system(&[(hz, zeta)]);
        for kind in [
            ShaperKind::Zv,
            ShaperKind::Zvd,
            ShaperKind::Zvdd,
            ShaperKind::UmZv,
            ShaperKind::UmZvd,
        ] {
            let s = kind.design(Mode { hz, zeta }).unwrap();
            let r = residual(&model, &s, 3.0 / hz);
            assert!(
                r < 1e-9,
                "{} at {hz} Hz, zeta {zeta}: residual {r}",
                kind.name()
            );
        }
    }
}

/// Amplitude of the damped oscillation `e(t) = y - dy` from the state:
/// `sqrt(e^2 + ((e' + sigma e)/w_d)^2)`.
fn amplitude(ss: &slew_model::StateSpace, x: &nalgebra::DVector<f64>, u: f64, mode: Mode) -> f64 {
    let p = mode.pole();
    let e = ss.output(x, u) - 1.0;
    let de = ss.output_rate(x, u);
    (e * e + ((de - p.re * e) / p.im).powi(2)).sqrt()
}

#[test]
fn ei_leaves_vtol_at_the_design_frequency() {
    // Singer & Seering's V: the shaped vibration amplitude at the last impulse over the
    // unshaped step's amplitude at t = 0.
    for &(hz, zeta) in &[(1.0, 0.0), (0.8, 0.05)] {
        let model = system(&[(hz, zeta)]);
        let ss = model.realize();
        let mode = Mode { hz, zeta };
        let unshaped = amplitude(&ss, &nalgebra::DVector::zeros(2), 1.0, mode);
        for kind in [
            ShaperKind::Ei { vtol: 0.05 },
            ShaperKind::Ei3 { vtol: 0.05 },
        ] {
            let s = kind.design(mode).unwrap();
            let cmd = shaped_move(&spec(), &s).unwrap();
            let steps: Vec<(f64, f64)> = cmd.steps.iter().map(|s| (s.time, s.amplitude)).collect();
            let (x, u) = simulate_steps(&ss, &steps, cmd.end_time());
            let v = amplitude(&ss, &x, u, mode) / unshaped;
            assert!(
                (v - 0.05).abs() < 1e-9,
                "{} at zeta {zeta}: V = {v}",
                kind.name()
            );
        }
    }
}

#[test]
fn multi_mode_shapers_cancel_all_mace_modes() {
    let modes = [(1.55, 0.04), (3.86, 0.22), (4.03, 0.46), (7.43, 0.03)];
    let model = system(&modes);
    let ms: Vec<Mode> = modes
        .iter()
        .map(|&(h, z)| Mode { hz: h, zeta: z })
        .collect();
    let conv = convolved(ShaperKind::Zvd, &ms).unwrap();
    let joint = joint(&ms, 2).unwrap();
    assert!(
        joint.duration() < conv.duration(),
        "joint {} conv {}",
        joint.duration(),
        conv.duration()
    );
    for s in [&conv, &joint] {
        assert!(residual(&model, s, 2.0) < 1e-8);
    }
}
