//! The residual vibration a command leaves, by simulation of the plant's timing convention
//! (the [`plant`](super) module doc): of a sampled command profile ([`sampling_residual`]) and
//! of a setpoint stream ([`stream_residual`]).

use slew_model::StateSpace;

use super::PlantSim;
use crate::command::Command;
use crate::config::Sampling;

/// The residual a sampling rule causes, by simulation of the plant convention (the
/// [`plant`](super) module doc): `max |y(t_k) - y_target|` over ticks with `t_k >= t_n + dt` up
/// to `t_n + settle_s`, for the command `profile` sampled at `dt` and held,
/// `y_target = dc_gain * final command`.
pub fn sampling_residual(
    ss: &StateSpace,
    dc_gain: f64,
    profile: &Command,
    final_value: f64,
    dt: f64,
    sampling: Sampling,
    settle_s: f64,
) -> f64 {
    let mut p = PlantSim::new(ss.clone(), dt, dc_gain, 0.0);
    let target = dc_gain * final_value;
    let n = ((profile.end_time() + settle_s) / dt).ceil() as u64 + 1;
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 * dt;
        // state at t_k (after the previous hold), then hold setpoint k
        // from the first tick whose previous hold lies entirely after t_n (with a feedthrough
        // term, y(t_k-) still contains the input held before t_k)
        if t >= profile.end_time() + dt - 1e-12 {
            worst = worst.max((p.position() - target).abs());
        }
        p.set_input(profile.setpoint(k, dt, sampling));
        p.advance();
    }
    worst
}

/// The residual of a setpoint stream (one value per tick, each held for `dt`), by simulation
/// of the plant convention (the [`plant`](super) module doc) from rest at the first value:
/// `max |y(t_k) - y_target|` over the ticks after the last change (`k >= L + 1`, value `L` the
/// first of the final run), with `y_target = dc_gain * final value`; relative to the start, so
/// a rigid-body plant works too. 0 for a stream that never changes.
pub fn stream_residual(ss: &StateSpace, dc_gain: f64, values: &[f64], dt: f64) -> f64 {
    let (Some(&v0), Some(&last)) = (values.first(), values.last()) else {
        return 0.0;
    };
    let settled_from = values.iter().rposition(|&v| v != last).map_or(0, |i| i + 1);
    let mut p = PlantSim::new(ss.clone(), dt, dc_gain, 0.0);
    let target = dc_gain * (last - v0);
    let mut worst: f64 = 0.0;
    for (k, &v) in values.iter().enumerate() {
        if settled_from > 0 && k > settled_from {
            worst = worst.max((p.position() - target).abs());
        }
        p.set_input(v - v0);
        p.advance();
    }
    worst
}
