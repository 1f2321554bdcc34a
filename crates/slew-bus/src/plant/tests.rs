//! The plant's noise, setpoint stamps and catch-up, simulation and diagnostics, and the
//! residuals by simulation (on the shipped MACE scenario and an undamped one-mode plant).

use super::*;
use crate::config::{BusConfig, Sampling};
use slew_msgs::DiagnosticStatus;

fn mace() -> BusConfig {
    BusConfig::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/mace.toml"
    )))
    .unwrap()
}

#[test]
fn noise_is_seeded_and_scaled() {
    let mut a = Noise::new(7, 0.5);
    let mut b = Noise::new(7, 0.5);
    let xs: Vec<f64> = (0..20000).map(|_| a.sample()).collect();
    let ys: Vec<f64> = (0..20000).map(|_| b.sample()).collect();
    assert_eq!(xs, ys);
    let var = xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64;
    assert!((var.sqrt() - 0.5).abs() < 0.02, "{}", var.sqrt());
    assert_eq!(Noise::new(1, 0.0).sample(), 0.0);
}

#[test]
fn setpoint_stamps_come_from_the_source_timestamp_when_usable() {
    let recv = 1_800_000_000_000_000_000u64;
    let at = |src: Option<i64>| {
        let s = Setpoint::new(vec![0.0], src, recv);
        (s.stamp_ns, s.stamped)
    };
    let src = recv - 123_456;
    assert_eq!(at(Some(src as i64)), (src, true));
    assert_eq!(at(None), (recv, false));
    assert_eq!(at(Some(0)), (recv, false));
    assert_eq!(at(Some(-5)), (recv, false));
    let far = (recv - MAX_STAMP_OFFSET_NS - 1) as i64;
    assert_eq!(at(Some(far)), (recv, false));
}

#[test]
fn skipped_or_lost_ticks_on_the_grid_are_caught_up() {
    let dt = 2_000_000u64;
    let t = 1_800_000_000_000_000_000u64;
    assert_eq!(periods_between(None, t, dt), 1, "the first setpoint");
    assert_eq!(periods_between(Some(t), t + dt, dt), 1);
    assert_eq!(
        periods_between(Some(t), t + 4 * dt, dt),
        4,
        "three ticks missing"
    );
    assert_eq!(
        periods_between(Some(t), t + 4 * dt + GRID_TOLERANCE_NS, dt),
        4
    );
    assert_eq!(
        periods_between(Some(t), t + 4 * dt + GRID_TOLERANCE_NS + 1, dt),
        1,
        "off the grid: a receive time or another grid"
    );
    assert_eq!(periods_between(Some(t), t + 2 * dt + 300_000, dt), 1);
    let cap = MAX_CATCH_UP_PERIODS;
    assert_eq!(periods_between(Some(t), t + cap * dt, dt), cap);
    assert_eq!(periods_between(Some(t), t + (cap + 1) * dt, dt), 1, "a gap");
    assert_eq!(periods_between(Some(t), t, dt), 1, "a repeated stamp");
    assert_eq!(periods_between(Some(t + dt), t, dt), 1, "out of order");
}

#[test]
fn plant_reaches_dc_gain_times_input() {
    let cfg = mace();
    let truth = cfg.plant.truth_model().unwrap();
    let (ss, dc) = (truth.realize(), truth.dc_gain());
    let mut p = PlantSim::new(ss.clone(), 0.002, dc, 0.0);
    p.set_input(0.01);
    for _ in 0..20000 {
        p.advance();
    }
    assert!((p.position() - 0.01 * dc).abs() < 1e-9);
    assert!(p.velocity().abs() < 1e-9);
    let q = PlantSim::new(ss, 0.002, dc, 0.3);
    assert!((q.position() - 0.3).abs() < 1e-9);
}

#[test]
fn at_rest_at_an_input_the_plant_does_not_move() {
    let cfg = mace();
    let truth = cfg.plant.truth_model().unwrap();
    let (ss, dc) = (truth.realize(), truth.dc_gain());
    let mut p = PlantSim::new(ss, 0.002, dc, 0.0);
    p.rest_at(0.02);
    let y0 = p.position();
    assert!((y0 - 0.02 * dc).abs() < 1e-12);
    for _ in 0..1000 {
        p.advance();
    }
    assert!((p.position() - y0).abs() < 1e-12 && p.velocity().abs() < 1e-12);
}

#[test]
fn diagnostics_say_what_the_plant_holds_and_read_back_exactly() {
    let names = vec!["elevation".to_string(), "azimuth".to_string()];
    let held = [0.1 + 0.2, -1.0 / 3.0];
    let rep = PlantReport::default();
    let d = diagnostics(PlantState::Holding, &names, &held, Some(7), 9, &rep);
    let st = &d.status[0];
    assert_eq!(st.level, DiagnosticStatus::WARN);
    assert_eq!(st.value("state"), Some("holding"));
    assert_eq!(st.value("last_setpoint_stamp_ns"), Some("7"));
    // bit for bit through the text
    assert_eq!(held_setpoints(&d, &names), Some(held.to_vec()));
    let ok = diagnostics(PlantState::Streaming, &names, &held, None, 9, &rep);
    assert_eq!(ok.status[0].level, DiagnosticStatus::OK);
    // another component's status, a missing joint, a non-finite value: not a held setpoint
    let mut other = d.clone();
    other.status[0].name = "another driver".into();
    assert_eq!(held_setpoints(&other, &names), None);
    assert_eq!(held_setpoints(&d, &["pitch".to_string()]), None);
    let mut nan = d.clone();
    nan.status[0].values[1].value = "NaN".into();
    assert_eq!(held_setpoints(&nan, &names), None);
}

/// The figure of the sampling choice: residual after the move, design model = truth model.
#[test]
fn sampling_residual_on_mace() {
    let cfg = mace();
    let truth = cfg.plant.truth_model().unwrap();
    let (ss, dc) = (truth.realize(), truth.dc_gain());
    let dy = 0.017453292519943295;
    for cmd in cfg
        .demo
        .commands
        .iter()
        .filter(|c| c.method.is_none() && c.live_shaping_s.is_none())
    {
        let text = cfg.problem_toml(cmd);
        let Ok(sol) = crate::solve::solve_text(&text, "", "x") else {
            eprintln!("WARNING {}: not solved; see solve::tests", cmd.name);
            continue;
        };
        let prof = crate::command::from_msg(&sol).unwrap();
        let mut r = Vec::new();
        for s in [Sampling::Area, Sampling::Midpoint, Sampling::Start] {
            r.push(sampling_residual(&ss, dc, &prof, sol.final_value, 0.002, s, 1.5) / dy);
        }
        eprintln!(
            "{:40} residual/dy: area {:.2e} midpoint {:.2e} start {:.2e}",
            cmd.name, r[0], r[1], r[2]
        );
        // the chosen sampling beats plain sample-and-hold and stays below 1 % of the move
        assert!(
            r[0] < 0.01,
            "{}: area residual {:.3e} of dy",
            cmd.name,
            r[0]
        );
        assert!(
            r[0] < r[2],
            "{}: area {:.3e} vs start {:.3e}",
            cmd.name,
            r[0],
            r[2]
        );
    }
}

/// An undamped 5 Hz mode, DC gain 1: a step leaves y = 1 - cos(wt) (residual 1 per unit
/// move); the ZV shaped step (half, then half after half a period = 50 ticks at 2 ms)
/// leaves none.
#[test]
fn a_zv_shaped_stream_leaves_no_residual_and_a_step_all_of_it() {
    let spec: slew_model::SystemSpec =
        toml::from_str("modes = [{ hz = 5.0, zeta = 0.0 }]").unwrap();
    let m = spec.to_model().unwrap();
    let (ss, dc) = (m.realize(), m.dc_gain());
    let (v0, dy) = (0.3, 0.02);
    let step: Vec<f64> = (0..600)
        .map(|k| if k < 10 { v0 } else { v0 + dy })
        .collect();
    let zv: Vec<f64> = (0..600)
        .map(|k| match k {
            0..=9 => v0,
            10..=59 => v0 + dy / 2.0,
            _ => v0 + dy,
        })
        .collect();
    let r_step = stream_residual(&ss, dc, &step, 0.002) / dy;
    let r_zv = stream_residual(&ss, dc, &zv, 0.002) / dy;
    assert!((r_step - 1.0).abs() < 1e-3, "step: {r_step}");
    assert!(r_zv < 1e-9, "zv: {r_zv}");
    assert_eq!(stream_residual(&ss, dc, &[v0; 50], 0.002), 0.0);
    assert_eq!(stream_residual(&ss, dc, &[], 0.002), 0.0);
}
