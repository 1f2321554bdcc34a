//! The demo's live-shaped segment: joystick targets through the shaping node (`slew shape`),
//! and its figures from the recording (the segment's rows and notes under the demo's table).
//!
//! The joystick ([`joystick`]) is a deterministic hand: positions along a stick profile (push,
//! hold, pull back past the start, settle at a new point) with a small tremor, published at
//! irregular intervals of 4 to 40 ms with one burst of targets inside a tick. Which tick of
//! the 500 Hz grid each target lands on depends on when it arrives (the stream is live), so
//! the figures of this segment are not load-invariant like those of the played moves; what
//! does not depend on arrival is checked instead ([`explain`]): every recorded setpoint
//! array of the segment is, **bit for bit**, the output of the configured shapers for the
//! recorded targets held on the ticks they landed on ([`crate::shape::held_targets`]).

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use slew_msgs::{cdr, Float64MultiArray};
use slew_recording::analysis::{decode, Analysis, MoveReport};
use slew_recording::read::Recording;

use super::{analyze_options, AnalysisError};
use crate::config::BusConfig;
use crate::dds;
use crate::plant;
use crate::shape::{self, held_targets, FilterBank};

/// The stick's full deflection on the first joint (rad): 0.5 deg. Joint `i` moves
/// `(-1/2)^i` times as far.
pub const STICK_RAD: f64 = 0.008726646259971648;

/// The stick profile at `u` in [0, 1] (fraction of full deflection): piecewise linear through
/// push, hold, pull back past the start, settle; the last key is where it rests.
fn stick(u: f64) -> f64 {
    const KEYS: [(f64, f64); 9] = [
        (0.0, 0.0),
        (0.08, 1.0),
        (0.3, 1.0),
        (0.42, 0.3),
        (0.55, 0.3),
        (0.68, -0.6),
        (0.8, -0.6),
        (0.92, 0.5),
        (1.0, 0.5),
    ];
    let u = u.clamp(0.0, 1.0);
    let i = KEYS
        .iter()
        .rposition(|k| k.0 <= u)
        .unwrap_or(0)
        .min(KEYS.len() - 2);
    let ((u0, p0), (u1, p1)) = (KEYS[i], KEYS[i + 1]);
    p0 + (p1 - p0) * (u - u0) / (u1 - u0)
}

/// The joystick's targets for `seconds`, per target the offset of each of `joints` joints
/// from where it starts (rad) and the pause after it (s): intervals of 4 to 40 ms from a fixed
/// pseudo-random sequence, a 2 % tremor at 3 Hz, after the first second a burst of 10 targets
/// with no pause (all but the last superseded within a tick), and a last target exactly at
/// the profile's rest point.
pub fn joystick(seconds: f64, joints: usize) -> Vec<(Vec<f64>, f64)> {
    let at = |p: f64| {
        (0..joints)
            .map(|i| p * STICK_RAD * (-0.5f64).powi(i as i32))
            .collect::<Vec<f64>>()
    };
    let mut out = Vec::new();
    let (mut t, mut s, mut burst) = (0.0, 0x9e37_79b9_7f4a_7c15u64, false);
    while t < seconds {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let pause = 0.004 + (s >> 33) as f64 / (1u64 << 31) as f64 * 0.036;
        let tremor = 0.02 * (2.0 * std::f64::consts::PI * 3.0 * t).sin();
        if !burst && t >= 1.0 {
            burst = true;
            for k in 0..10 {
                out.push((at(stick(t / seconds) + tremor + 0.01 * f64::from(k)), 0.0));
            }
        }
        out.push((at(stick(t / seconds) + tremor), pause));
        t += pause;
    }
    out.push((at(stick(1.0)), 0.0));
    out
}

/// Publish the joystick for `seconds` on `topics.targets`, offsets from `held` (what each
/// joint holds), from a node of its own once the shaping node and the recorder take targets
/// (at most 30 s); the number of targets published.
pub(crate) async fn publish_joystick(
    cfg: &BusConfig,
    seconds: f64,
    held: &[f64],
) -> Result<usize, String> {
    let ctx = dds::context(cfg).map_err(|e| e.to_string())?;
    let mut node = dds::node(&ctx, "demo_joystick").map_err(|e| e.to_string())?;
    let mut publ = dds::stamped_publisher::<Float64MultiArray>(
        &ctx,
        &mut node,
        &cfg.topics.targets,
        &cfg.qos.targets,
    )
    .map_err(|e| e.to_string())?;
    dds::spawn_spinner(&mut node).map_err(|e| e.to_string())?;
    let until = tokio::time::Instant::now() + Duration::from_secs(30);
    while publ.subscription_count() < 2 {
        if tokio::time::Instant::now() >= until {
            return Err(format!(
                "{} not taken by the shaping node and the recorder within 30 s",
                cfg.topics.targets
            ));
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let targets = joystick(seconds, held.len());
    for (offsets, pause) in &targets {
        let data = held.iter().zip(offsets).map(|(h, o)| h + o).collect();
        let m = Float64MultiArray {
            data,
            ..Default::default()
        };
        publ.publish_at(m, slew_msgs::system_now_ns())
            .map_err(|e| format!("target refused by the writer: {e:?}"))?;
        if *pause > 0.0 {
            tokio::time::sleep(Duration::from_secs_f64(*pause)).await;
        }
    }
    // every reader (the shaping node, the recorder) has every target before the writer goes:
    // a recorder that had not yet acknowledged the last one lost it once when the writer was
    // dropped at once (the shaping node had it)
    if !tokio::task::block_in_place(|| publ.flush(Duration::from_secs(10))) {
        tracing::warn!("joystick targets not acknowledged by every reader within 10 s");
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    Ok(targets.len())
}

/// A live-shaped segment of a recording, explained.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveSegment {
    /// t = 0 of its move: the first tick whose setpoint changed (ns since the epoch).
    pub start_ns: u64,
    /// Setpoint arrays of the segment (from the tick before t = 0 to the end of its window).
    pub ticks: usize,
    /// Targets recorded in it, and on how many ticks a new one landed.
    pub targets: usize,
    pub landed: usize,
    /// `Err(k)`: tick `k` of the segment is no output of the shapers for the held targets.
    pub explained: Result<(), usize>,
    /// Per joint: the residual of the recorded stream by offline simulation of the joint's
    /// truth model, and the residual the same targets, held on the same ticks, would leave
    /// unshaped (rad; [`plant::stream_residual`]).
    pub sim: Vec<f64>,
    pub unshaped: Vec<f64>,
}

/// The live-shaped segments of the recording at `path` made with `cfg`: the moves of the
/// driven joint's analysis (`driven`) that no Play sent (found on the setpoints), each with the
/// targets recorded from `quiet_s` before its t = 0 to the end of its window, explained.
pub fn explain(
    path: &Path,
    cfg: &BusConfig,
    driven: &Analysis,
) -> Result<Vec<LiveSegment>, AnalysisError> {
    let rec = Recording::read(path)?;
    let o = analyze_options(cfg)?;
    let d = decode(&rec, &o);
    let dt = 1.0 / cfg.shape.rate_hz;
    let dt_ns = (dt * 1e9).round() as u64;
    let quiet_ns = (o.quiet_s * 1e9) as u64;
    let shapers = cfg.shape.shapers(&cfg.joints, &cfg.design_model()?)?;
    let truths = (0..cfg.joints.names.len())
        .map(|j| cfg.truth_model_for(j).map(|m| (m.realize(), m.dc_gain())))
        .collect::<Result<Vec<_>, _>>()?;
    let mut out = Vec::new();
    for (i, m) in driven.moves.iter().enumerate() {
        if m.source != "setpoints" {
            continue;
        }
        let end = driven.moves.get(i + 1).map_or(u64::MAX, |n| n.start_ns);
        let from = m.start_ns.saturating_sub(dt_ns);
        let arrays: Vec<Vec<f64>> = d
            .setpoint_arrays
            .iter()
            .filter(|(s, _)| (from..end).contains(&s.t_ns))
            .map(|(_, v)| v.clone())
            .collect();
        let targets: Vec<Vec<f64>> = rec
            .topic_messages(&cfg.topics.targets)
            .filter(|r| (m.start_ns.saturating_sub(quiet_ns)..end).contains(&r.log_time))
            .filter_map(|r| cdr::decode::<Float64MultiArray>(&r.data).ok())
            .map(|t| t.data)
            .filter(|t| crate::shape::check_target(t, cfg.joints.names.len()).is_none())
            .collect();
        let Some(initial) = arrays.first().cloned() else {
            continue;
        };
        let bank = FilterBank::new(&shapers, dt, cfg.shape.delay.mode(), &initial)?;
        let held = held_targets(&bank, &initial, &targets, &arrays);
        let per_tick = held.as_ref().ok();
        let landed = per_tick.map_or(0, |h| h.windows(2).filter(|w| w[0] != w[1]).count());
        let mut sim = Vec::new();
        let mut unshaped = Vec::new();
        for (j, (ss, dc)) in truths.iter().enumerate() {
            let stream = column(arrays.iter().map(Vec::as_slice), j);
            sim.push(plant::stream_residual(ss, *dc, &stream, dt));
            unshaped.push(per_tick.map_or(f64::NAN, |h| {
                let held = h
                    .iter()
                    .map(|c| c.map_or(initial.as_slice(), |k| targets[k].as_slice()));
                plant::stream_residual(ss, *dc, &column(held, j), dt)
            }));
        }
        out.push(LiveSegment {
            start_ns: m.start_ns,
            ticks: arrays.len(),
            targets: targets.len(),
            landed,
            explained: held.map(|_| ()),
            sim,
            unshaped,
        });
    }
    Ok(out)
}

/// Element `j` of every row (NaN where a row is too short).
fn column<'a>(rows: impl Iterator<Item = &'a [f64]>, j: usize) -> Vec<f64> {
    rows.map(|r| r.get(j).copied().unwrap_or(f64::NAN))
        .collect()
}

/// One live-shaped segment: the shaping node in this process streams instead of the
/// (stopped) playback, from where the plant holds; `seconds` of joystick targets, then the
/// shapers' delay, `demo.settle_s` and `gap` of hold. The stamp of the last setpoint it sent.
pub(super) async fn live_segment(
    cfg: &Arc<BusConfig>,
    seconds: f64,
    gap: Duration,
) -> Result<u64, String> {
    tokio::time::sleep(gap).await;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let task = {
        let (cfg, ctx) = (cfg.clone(), dds::context(cfg).map_err(|e| e.to_string())?);
        tokio::spawn(async move { shape::run(cfg, &ctx, stop_rx, Some(ready_tx)).await })
    };
    let held = match tokio::time::timeout(Duration::from_secs(60), ready_rx).await {
        Ok(Ok(v)) => Ok(v),
        _ => Err("the shaping node was not streaming within 60 s".to_string()),
    };
    let published = match &held {
        Ok(h) => publish_joystick(cfg, seconds, h).await,
        Err(e) => Err(e.clone()),
    };
    if published.is_ok() {
        let delay = cfg
            .shape
            .shapers(&cfg.joints, &cfg.design_model().map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?
            .iter()
            .flatten()
            .map(slew_shaping::Shaper::duration)
            .fold(0.0, f64::max);
        tokio::time::sleep(Duration::from_secs_f64(delay + cfg.demo.settle_s) + gap).await;
    }
    let _ = stop_tx.send(true);
    let report = task
        .await
        .map_err(|e| format!("the shaping node: {e}"))?
        .map_err(|e| format!("the shaping node: {e}"))?;
    let n = published?;
    tracing::info!(
        "live shaping: {n} targets published, {} taken, {} rejected; {} ticks, {} late, {} refused",
        report.stream.targets,
        report.rejected,
        report.stream.ticks,
        report.stream.late,
        report.stream.refused
    );
    Ok(report.stream.last_stamp_ns)
}

/// The table rows of live-shaped segment `seg` (one per joint it moved, from that joint's
/// analysis: the move no Play sent that starts with the segment) and its notes.
pub(super) fn live_rows(
    cfg: &BusConfig,
    name: &str,
    seg: &LiveSegment,
    shapers: &[Option<slew_shaping::Shaper>],
    analyses: &[(usize, Analysis, slew_model::StateSpace, f64)],
    rows: &mut Vec<(String, MoveReport, f64)>,
    notes: &mut Vec<String>,
) {
    let dt_ns = (1e9 / cfg.shape.rate_hz).round() as u64;
    let mdeg = |x: f64| x.to_degrees() * 1e3;
    notes.push(format!(
        "{name}: {} recorded targets landed on {} ticks; the {} setpoints are {} the [shape] shapers' output for them",
        seg.targets,
        seg.landed,
        seg.ticks,
        if seg.explained.is_ok() { "bit for bit" } else { "NOT" }
    ));
    for (j, analysis, _, _) in analyses {
        let Some(m) = analysis.moves.iter().find(|m| {
            m.source == "setpoints"
                && m.start_ns + dt_ns >= seg.start_ns
                && m.start_ns <= seg.start_ns + dt_ns
        }) else {
            continue;
        };
        let joint = &cfg.joints.names[*j];
        let shaped = shapers.get(*j).and_then(Option::as_ref);
        let how = match (shaped, cfg.shape.shapers.get(joint)) {
            (Some(s), Some(kind)) => format!("{kind}, {} impulses", s.impulses().len()),
            _ => "unshaped".to_string(),
        };
        rows.push((format!("{name} [{joint}, {how}]"), m.clone(), seg.sim[*j]));
        if shaped.is_some() {
            notes.push(format!(
                "{name} [{joint}]: the same targets unshaped (held on the ticks they landed on) would leave {:.4} mdeg (sim; shaped {:.4})",
                mdeg(seg.unshaped[*j]),
                mdeg(seg.sim[*j])
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_joystick_is_irregular_bursty_and_ends_at_rest() {
        let t = joystick(3.0, 2);
        let total: f64 = t.iter().map(|x| x.1).sum();
        assert!((3.0..3.05).contains(&total), "{total} s");
        assert!(t.iter().all(|x| x.0.len() == 2));
        // the second joint at -1/2 of the first
        assert!(t.iter().all(|x| (x.0[1] + x.0[0] / 2.0).abs() < 1e-15));
        // one burst of 10 with no pause, the rest 4 to 40 ms apart
        let zero = t.iter().filter(|x| x.1 == 0.0).count();
        assert_eq!(zero, 10 + 1, "the burst and the last target");
        assert!(t[..t.len() - 1]
            .iter()
            .filter(|x| x.1 > 0.0)
            .all(|x| (0.004..=0.040).contains(&x.1)));
        assert_eq!(t.last().unwrap().0[0], 0.5 * STICK_RAD);
        // the stick reaches full deflection and goes back past the start
        let peak = t.iter().map(|x| x.0[0]).fold(f64::MIN, f64::max);
        let low = t.iter().map(|x| x.0[0]).fold(f64::MAX, f64::min);
        assert!(
            peak > 0.95 * STICK_RAD && low < -0.5 * STICK_RAD,
            "{peak} {low}"
        );
        // deterministic
        assert_eq!(t, joystick(3.0, 2));
    }

    #[test]
    fn the_stick_profile_is_continuous_and_clamped() {
        assert_eq!(stick(0.0), 0.0);
        assert_eq!(stick(1.0), 0.5);
        assert_eq!(stick(2.0), 0.5);
        assert_eq!(stick(-1.0), 0.0);
        for k in 0..1000 {
            let u = f64::from(k) / 1000.0;
            assert!((stick(u + 1e-6) - stick(u)).abs() < 1e-4, "jump at {u}");
        }
    }
}
