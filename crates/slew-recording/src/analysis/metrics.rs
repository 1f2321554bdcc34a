//! The response figures of one move, on the driven joint's measured positions y(t) (the
//! joint states in the move's window, [t = 0, next t = 0): see [`super::moves`]).
//!
//! Times are seconds from the move's t = 0 on the event time base ([`super::samples`]): the
//! stamps of the data (a setpoint's tick, a joint state's `header.stamp`), so none of these
//! figures depends on when a message was sent or received. With slew's plant the state
//! stamped t_k is the state at tick k, before setpoint k acts (`slew_bus::plant`).
//!
//! - initial position y0: the last position with t < t = 0 (the plant before it can have seen
//!   the move), else the first one in the window;
//! - target = y0 + dc_gain · du, with du the recorded solution's `final_value` (slew's
//!   commands are relative to the setpoint at their start; a tail may still be decaying in the
//!   last setpoint), else u_f - u_prev (u_f the last setpoint in the window, u_prev the last
//!   before it, y0 / dc_gain when there is none): the plant at rest before the move;
//! - move size dy = target - y0 (no further figure when |dy| <= 1e-12);
//! - t10, t90: the first times at which (y - y0) / dy reaches 0.1 and 0.9, linearly
//!   interpolated between the sample before and the first sample at or above the level; rise
//!   time = t90 - t10;
//! - settling time to b (2 % and 5 %): the time of the first sample from which every later
//!   sample of the window has |y - target| <= b |dy| (0 when all do; null when the last sample
//!   is outside the band);
//! - command end: the event time of the last setpoint in the window (from t = 0 - period/2)
//!   that differs from the one before it (the setpoint reaches u_f); arrival time: t_n of the
//!   recorded solution;
//! - peak residual: max |y - target| over the window's samples at t >= t_n + one period,
//!   t_n = the arrival time when the solution is known, else the command end (the plant
//!   answers a setpoint one tick later); absolute and in % of |dy|;
//! - overshoot: max(0, max over the window of (y - target) sign(dy)) / |dy|, in %.

use serde::Serialize;

use slew_msgs::Solution;

use super::moves::{changed, MoveSpan};
use super::samples::{secs, Series};
use super::AnalyzeOptions;

/// The response figures of one move (positions in the recording's units, rad for slew;
/// times in s from t = 0). See the module doc for each definition.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Response {
    pub initial_position: Option<f64>,
    pub target: Option<f64>,
    pub move_size: Option<f64>,
    pub t10_s: Option<f64>,
    pub t90_s: Option<f64>,
    pub rise_time_s: Option<f64>,
    pub settling_time_2pct_s: Option<f64>,
    pub settling_time_5pct_s: Option<f64>,
    /// Last setpoint change (s).
    pub command_end_s: Option<f64>,
    /// t_n of the recorded solution (s).
    pub arrival_time_s: Option<f64>,
    pub peak_residual: Option<f64>,
    pub peak_residual_pct: Option<f64>,
    pub overshoot_pct: Option<f64>,
}

/// The first time (s from `start`) at which `r` reaches `level`, interpolated linearly
/// between the sample before and the first sample at or above it.
pub fn crossing(t: &[u64], r: &[f64], level: f64, start: u64) -> Option<f64> {
    let i = r.iter().position(|&x| x >= level)?;
    let ti = secs(t[i], start);
    if i == 0 || r[i] == r[i - 1] {
        return Some(ti);
    }
    let tp = secs(t[i - 1], start);
    let f = (level - r[i - 1]) / (r[i] - r[i - 1]);
    Some(tp + f.clamp(0.0, 1.0) * (ti - tp))
}

/// Settling time (s from `start`) into |y - target| <= `band`: the time of the first sample
/// from which every later one is inside (0 from `start` when all are); `None` when the last
/// sample is outside.
pub fn settling(t: &[u64], y: &[f64], target: f64, band: f64, start: u64) -> Option<f64> {
    match (0..y.len()).rev().find(|&i| (y[i] - target).abs() > band) {
        None => t.first().map(|&t0| (t0.max(start) - start) as f64 / 1e9),
        Some(i) if i + 1 < y.len() => Some((t[i + 1] - start) as f64 / 1e9),
        Some(_) => None,
    }
}

/// max |y - target| over the samples at t >= `from_ns`; `None` when there is none.
pub fn peak_residual(t: &[u64], y: &[f64], target: f64, from_ns: u64) -> Option<f64> {
    t.iter()
        .zip(y)
        .filter(|(t, _)| **t >= from_ns)
        .map(|(_, v)| (v - target).abs())
        .reduce(f64::max)
}

/// Overshoot in % of |dy|: max(0, max (y - target) sign(dy)) / |dy|.
pub fn overshoot_pct(y: &[f64], target: f64, dy: f64) -> f64 {
    let over = y
        .iter()
        .map(|v| (v - target) * dy.signum())
        .fold(0.0_f64, f64::max);
    100.0 * over / dy.abs()
}

/// The response figures of the move `span` (module doc).
pub fn response(
    span: &MoveSpan,
    sp: &Series,
    ys: &Series,
    sol: Option<&Solution>,
    o: &AnalyzeOptions,
) -> Response {
    let half = (o.period_s * 0.5e9) as u64;
    let (s, e) = (span.start, span.end);
    let mut r = Response {
        arrival_time_s: sol.map(|x| x.arrival_time),
        ..Default::default()
    };
    // command end: the last change of the setpoint inside the window
    let sp_rng = sp.range(s.saturating_sub(half), e);
    let sps = &sp.v[sp_rng.clone()];
    let spt = &sp.t_ns[sp_rng.clone()];
    let prev_u = sp.v[..sp_rng.start].last().copied();
    let end_idx = (0..sps.len()).rev().find(|&i| {
        let before = if i == 0 { prev_u } else { Some(sps[i - 1]) };
        before.is_none_or(|b| changed(sps[i], b))
    });
    r.command_end_s = end_idx.map(|i| secs(spt[i], s));
    let y_rng = ys.range(s, e);
    let y = &ys.v[y_rng.clone()];
    let yt = &ys.t_ns[y_rng.clone()];
    let y0 = ys.v[..y_rng.start].last().copied().or(y.first().copied());
    let (Some(y0), Some(&u_f)) = (y0, sps.last()) else {
        return r;
    };
    let u_prev = prev_u.unwrap_or(y0 / o.dc_gain);
    let du = sol.map_or(u_f - u_prev, |x| x.final_value);
    let target = y0 + o.dc_gain * du;
    let dy = target - y0;
    r.initial_position = Some(y0);
    r.target = Some(target);
    r.move_size = Some(dy);
    if !dy.is_finite() || dy.abs() <= 1e-12 || y.is_empty() {
        return r;
    }
    let norm: Vec<f64> = y.iter().map(|v| (v - y0) / dy).collect();
    r.t10_s = crossing(yt, &norm, 0.1, s);
    r.t90_s = crossing(yt, &norm, 0.9, s);
    r.rise_time_s = match (r.t10_s, r.t90_s) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    r.settling_time_2pct_s = settling(yt, y, target, 0.02 * dy.abs(), s);
    r.settling_time_5pct_s = settling(yt, y, target, 0.05 * dy.abs(), s);
    if let Some(t_n) = r.arrival_time_s.or(r.command_end_s) {
        let from = s + ((t_n.max(0.0) + o.period_s) * 1e9).round() as u64;
        r.peak_residual = peak_residual(yt, y, target, from);
        r.peak_residual_pct = r.peak_residual.map(|p| 100.0 * p / dy.abs());
    }
    r.overshoot_pct = Some(overshoot_pct(y, target, dy));
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rise_and_settling_on_a_first_order_step() {
        // y = 1 - exp(-t / tau), tau = 0.1 s, sampled every 1 ms from t = 0
        let tau = 0.1;
        let t: Vec<u64> = (0..3000u64).map(|k| k * 1_000_000).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&n| 1.0 - (-(n as f64 / 1e9) / tau).exp())
            .collect();
        let t10 = crossing(&t, &y, 0.1, 0).unwrap();
        let t90 = crossing(&t, &y, 0.9, 0).unwrap();
        assert!((t90 - t10 - tau * 9f64.ln()).abs() < 1e-4);
        let s2 = settling(&t, &y, 1.0, 0.02, 0).unwrap();
        assert!((s2 - tau * 50f64.ln()).abs() < 1.5e-3, "{s2}");
        assert_eq!(settling(&t, &y, 2.0, 0.02, 0), None);
    }

    #[test]
    fn settling_is_the_first_sample_of_the_final_stay_in_the_band() {
        let t = [0, 1_000_000, 2_000_000, 3_000_000, 4_000_000];
        // inside, outside, inside, outside, inside: settles at the last sample (4 ms)
        let y = [1.0, 1.5, 1.0, 0.5, 1.0];
        assert_eq!(settling(&t, &y, 1.0, 0.1, 0), Some(0.004));
        // all inside: settled from t = 0 (or from the first sample after it)
        assert_eq!(settling(&t, &[1.0; 5], 1.0, 0.1, 0), Some(0.0));
        assert_eq!(settling(&t[1..], &[1.0; 4], 1.0, 0.1, 0), Some(0.001));
    }

    #[test]
    fn peak_residual_and_overshoot() {
        let t = [0, 1, 2, 3];
        let y = [0.0, 1.3, 0.9, 1.05];
        // from t = 2: |0.9 - 1| and |1.05 - 1|; the 1.3 before is not counted
        assert!((peak_residual(&t, &y, 1.0, 2).unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(peak_residual(&t, &y, 1.0, 4), None);
        assert!((overshoot_pct(&y, 1.0, 1.0) - 30.0).abs() < 1e-9);
        // a negative move overshoots below the target
        let yn = [0.0, -1.2, -1.0];
        assert!((overshoot_pct(&yn, -1.0, -1.0) - 20.0).abs() < 1e-9);
        assert_eq!(overshoot_pct(&[0.0, 0.5], 1.0, 1.0), 0.0);
    }
}
