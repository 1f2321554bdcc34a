//! The simulated plant: the gimbal servo and the flexible structure.
//!
//! Each setpoint on `/gimbal/commands` is a zero-order hold at the servo rate: the configured
//! continuous "truth" model is integrated exactly over each period with the
//! [`slew_model::Zoh`] discretisation (matrix exponential, no Euler steps). The truth model is
//! configured separately from the design model (`[plant.truth]`).
//!
//! Timing convention (causal): when setpoint `k` arrives the plant first advances one period
//! with the previously held input, publishes the state reached (the position at `t_k`, which
//! does not depend on setpoint `k`), then holds setpoint `k`. Every joint is simulated, each
//! with its own truth model (`[axes.<joint>.truth]`, else `[plant.truth]`) and its own seeded
//! noise ([`joint_noise_seed`]).
//!
//! Stamps: the state published on arrival of setpoint `k` is the state at `t_k`, so its
//! `header.stamp` is `t_k`, the setpoint's DDS source timestamp (the playback stamps each
//! setpoint with the time of its tick on the 500 Hz grid), never the time the state happens
//! to be sent: on a loaded machine a state published late still carries the time it belongs
//! to. A setpoint without a usable source timestamp (none, or more than
//! [`MAX_STAMP_OFFSET_NS`] away from its receipt) is stamped with its receive time instead
//! and counted ([`PlantReport::unstamped`]).
//!
//! Diagnostics: on `/diagnostics` (`diagnostic_msgs/DiagnosticArray`, transient-local) the
//! plant says what it does ([`PlantState`]: waiting, streaming, or holding the last setpoint
//! because setpoints stopped, level WARN) and the setpoint each joint holds, on every change
//! and about once a second ([`diagnostics`]); a playback that starts late (a restart after a
//! crash) reads the held setpoint there and resumes the stream from it, with no jump. A
//! plant (re)started while setpoints already stream starts at rest at its first setpoint.
//!
//! What happens without setpoints is the `[plant] clock` setting ([`PlantClock`]):
//! - `setpoints` (default): nothing. Simulated time is the setpoint grid: each setpoint
//!   advances the plant one period, or `n` periods holding the previous setpoint (as a servo
//!   holds its last input) when its stamp lies exactly `n` periods after the previous
//!   setpoint's (`1 < n <=` [`MAX_CATCH_UP_PERIODS`], within [`GRID_TOLERANCE_NS`]): ticks
//!   the playback skipped or the bus lost ([`PlantReport::caught_up`]). Without such ticks the
//!   published sequence is a pure function of the received one and the noise seed: replaying a
//!   recording's `/gimbal/commands` into a fresh plant reproduces its `/joint_states` bit for
//!   bit (positions, velocities, noise; the header stamps are those of the replayed
//!   setpoints). The playback node streams the held setpoint between commands
//!   (`[playback] idle = "stream"`), so the structure keeps moving between moves and
//!   `/joint_states` keeps flowing at 500 Hz.
//! - `own`: with no setpoint for `hold_timeout_periods` periods it advances on its own 500 Hz
//!   clock holding the last setpoint (a free-running servo; how many such steps happen depends
//!   on wall-clock timing, so such runs do not repeat exactly). The `n`-th such step after
//!   setpoint `k` is stamped `t_k + n dt` (before the first setpoint, from the time of the
//!   first step).
//!
//! [`PlantClock`]: crate::config::PlantClock
//! [`diagnostics`]: fn@diagnostics

mod diagnostics;
mod residual;
mod setpoint;
mod sim;
#[cfg(test)]
mod tests;
mod thread;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

use futures::StreamExt;
use ros2_client::Context;

use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use crate::rt;
use slew_msgs::{DiagnosticArray, Float64MultiArray, Header, JointState};
use thread::PlantLoop;

pub use diagnostics::{
    diagnostics, held_key, held_setpoints, PlantState, DIAGNOSTICS_NAME, DIAGNOSTICS_PERIOD_NS,
    HOLD_REPORT_NS,
};
pub use residual::{sampling_residual, stream_residual};
pub use setpoint::{
    periods_between, Setpoint, GRID_TOLERANCE_NS, MAX_CATCH_UP_PERIODS, MAX_STAMP_OFFSET_NS,
};
pub use sim::{joint_noise_seed, Noise, PlantSim};

/// Keep-last depth of the plant's setpoint reader (at least): 1 s at 500 Hz.
pub const SETPOINT_HISTORY: usize = 500;

/// Errors of the plant node.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("the plant thread failed")]
    Thread,
}

/// Totals of a plant run.
#[derive(Clone, Debug, Default)]
pub struct PlantReport {
    pub setpoints: u64,
    pub rejected: u64,
    /// Steps on the plant's own clock (`clock = "own"` only).
    pub hold_ticks: u64,
    /// Gaps of more than `hold_timeout_periods` between setpoints (`clock = "setpoints"`).
    pub gaps: u64,
    /// Periods simulated for ticks whose setpoint never arrived (`clock = "setpoints"`).
    pub caught_up: u64,
    /// Setpoints without a usable source timestamp, stamped with their receive time.
    pub unstamped: u64,
    pub published: u64,
    pub publish_failed: u64,
}

/// Run the plant node until `stop` changes to `true`.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<PlantReport, PlantError> {
    let dt = 1.0 / cfg.plant.rate_hz;
    let joints = cfg.joints.names.len();
    let sims = (0..joints)
        .map(|j| {
            let truth = cfg.truth_model_for(j)?;
            let (ss, dc) = (truth.realize(), truth.dc_gain());
            Ok(PlantSim::new(ss, dt, dc, cfg.joints.initial))
        })
        .collect::<Result<Vec<_>, crate::config::ConfigError>>()?;
    let noise = (0..joints)
        .map(|j| {
            Noise::new(
                joint_noise_seed(cfg.plant.noise_seed, j),
                cfg.plant.noise_std,
            )
        })
        .collect();
    let mut node = dds::node(ctx, "plant")?;
    let out =
        dds::publisher::<JointState>(&mut node, &cfg.topics.joint_states, &cfg.qos.joint_states)?;
    // a deep reader history: a subscription task the scheduler holds back takes every
    // setpoint once it runs again (the plant's time is the setpoints', not the wall clock's)
    let mut deep = cfg.qos.commands.clone();
    deep.depth = deep.depth.max(SETPOINT_HISTORY);
    let sub = dds::subscription::<Float64MultiArray>(&mut node, &cfg.topics.commands, &deep)?;
    let diag = dds::publisher::<DiagnosticArray>(
        &mut node,
        &cfg.topics.diagnostics,
        &cfg.qos.diagnostics,
    )?;
    dds::spawn_spinner(&mut node)?;
    let lp = PlantLoop {
        sims,
        dt_ns: (dt * 1e9).round() as u64,
        timeout_ns: (dt * cfg.plant.hold_timeout_periods * 1e9).round() as u64,
        clock: cfg.plant.clock,
        noise,
        msg: JointState {
            header: Header::default(),
            name: cfg.joints.names.clone(),
            position: vec![cfg.joints.initial; joints],
            velocity: vec![0.0; joints],
            effort: Vec::new(),
        },
        fifo: (cfg.plant.sched_fifo_priority > 0).then_some(cfg.plant.sched_fifo_priority),
        names: cfg.joints.names.clone(),
    };
    let (tx, rx) = mpsc::channel::<Setpoint>();
    let stop_flag = Arc::new(AtomicBool::new(false));
    let sf = stop_flag.clone();
    let handle = std::thread::Builder::new()
        .name("slew-plant".into())
        .spawn(move || lp.run(rx, sf, out, diag))
        .map_err(|_| PlantError::Thread)?;
    tracing::info!(
        "plant ready: {} -> {}",
        cfg.topics.commands,
        cfg.topics.joint_states
    );
    let (mut rejected, mut unstamped) = (0u64, 0u64);
    let mut stream = std::pin::pin!(sub.async_stream());
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            Some(r) = stream.next() => match r {
                Ok((m, info)) => {
                    let received = rt::system_now_ns();
                    if m.data.len() == joints && m.data.iter().all(|v| v.is_finite()) {
                        let source = info.source_timestamp().map(|t| t.to_nanos());
                        let sp = Setpoint::new(m.data, source, received);
                        if !sp.stamped {
                            unstamped += 1;
                            if unstamped <= 10 {
                                tracing::warn!("setpoint without a usable source timestamp ({source:?} ns): stamped with its receive time");
                            }
                        }
                        if tx.send(sp).is_err() { break; }
                    } else {
                        rejected += 1;
                        if rejected < 10 {
                            tracing::warn!("setpoint ignored: {} values (expected {joints}, all finite)", m.data.len());
                        }
                    }
                }
                Err(e) => tracing::warn!("bad setpoint sample: {e:?}"),
            },
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    drop(tx);
    let mut rep = tokio::task::spawn_blocking(move || handle.join())
        .await
        .map_err(|_| PlantError::Thread)?
        .map_err(|_| PlantError::Thread)?;
    rep.rejected = rejected;
    drop(node);
    Ok(rep)
}
