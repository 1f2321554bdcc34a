//! The live-shaping node (`slew shape`): raw position targets in, shaped setpoints out at a
//! fixed rate, for a joystick or a planner that publishes positions rather than moves.
//!
//! It subscribes to `topics.targets` (`std_msgs/Float64MultiArray`, one value per joint in
//! `joints.names` order, any rate, irregular) and streams `topics.commands` on the 500 Hz grid
//! of absolute deadlines, each setpoint stamped with its tick's time, like the playback
//! ([`stream`]: the loop; the same sender thread and DDS writer as the playback). Each joint
//! listed in `[shape] shapers` gets its shaper (designed for the flexible modes of
//! `[design.system]`) as a causal filter ([`slew_shaping::ShaperFilter`]: `y[k] = sum_i A_i
//! x(k h - t_i)`, fractional delays interpolated); the others pass their target through.
//! A held target gives a held, settled output (bit for bit once the shaper's duration has
//! passed). A target of the wrong length, with a NaN or an infinity, or beyond [`MAX_TARGET`]
//! is rejected (counted, logged) before it reaches the loop: nothing non-finite is ever
//! streamed.
//!
//! At start the stream holds the setpoint the plant reports holding (its `/diagnostics`, as a
//! restarted playback does), else `joints.initial`, until the first target. `slew shape` and
//! `slew play` both publish on `topics.commands`: run one of them.

pub mod offline;
pub mod stream;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

use futures::StreamExt;
use ros2_client::Context;

use crate::config::{BusConfig, ConfigError};
use crate::dds::{self, DdsError};
use crate::playback::ports::{self, DdsSink, DdsWriters, SenderReport, Values};
use crate::playback::{plant_held_setpoints, wait_for_subscribers, RtClock};
use crate::rt::{self, RtSetup};
pub use offline::held_targets;
use slew_msgs::Float64MultiArray;
pub use stream::{FilterBank, ShapeStream, StreamReport, StreamSettings};

/// Errors of the shaping node.
#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("shaper filter: {0}")]
    Filter(#[from] slew_shaping::ShapingError),
    #[error("the shaping thread failed")]
    Thread,
}

/// What the node did.
#[derive(Debug, Clone, Copy, Default)]
pub struct ShapeReport {
    pub stream: StreamReport,
    /// Targets rejected (wrong length, not finite).
    pub rejected: u64,
    pub sender: SenderReport,
    pub rt: RtSetup,
}

/// The largest |target| taken (rad): far beyond any joint, small enough that no shaper's
/// arithmetic on targets can overflow (a filter output is bounded by `(1 + sum |A_i|)` times
/// the largest target).
pub const MAX_TARGET: f64 = 1e6;

/// Why a target is refused, or `None` if it is taken.
pub fn check_target(data: &[f64], joints: usize) -> Option<String> {
    if data.len() != joints {
        return Some(format!(
            "{} values, expected {joints} (one per joint of joints.names)",
            data.len()
        ));
    }
    data.iter()
        .position(|x| !(x.is_finite() && x.abs() <= MAX_TARGET))
        .map(|i| {
            format!(
                "value {i} is {}, expected a finite position within +-{MAX_TARGET:e} rad",
                data[i]
            )
        })
}

/// Run the node until `stop` changes to `true`; `ready` (if given) gets the values the stream
/// starts at once it streams and takes targets.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
    ready: Option<tokio::sync::oneshot::Sender<Vec<f64>>>,
) -> Result<ShapeReport, ShapeError> {
    let joints = cfg.joints.names.len();
    let shapers = cfg.shape.shapers(&cfg.joints, &cfg.design_model()?)?;
    let mut node = dds::node(ctx, "shape")?;
    let mut commands = dds::setpoint_publisher(ctx, &mut node, &cfg)?;
    let targets =
        dds::subscription::<Float64MultiArray>(&mut node, &cfg.topics.targets, &cfg.qos.targets)?;
    dds::spawn_spinner(&mut node)?;
    wait_for_subscribers(&mut commands, &cfg, &stop).await;
    let initial = match plant_held_setpoints(&mut node, &cfg, &stop).await? {
        Some(v) => {
            tracing::info!("the plant holds {v:?}: the stream starts there");
            v
        }
        None => vec![cfg.joints.initial; joints],
    };
    let dt = 1.0 / cfg.shape.rate_hz;
    let bank = FilterBank::new(&shapers, dt, cfg.shape.delay.mode(), &initial)?;
    for (name, s) in cfg.joints.names.iter().zip(&shapers) {
        if let Some(s) = s {
            tracing::info!(
                "{name}: {} impulses over {:.4} s",
                s.impulses().len(),
                s.duration()
            );
        }
    }
    let settings = StreamSettings {
        dt_ns: (dt * 1e9).round() as u64,
        late_ns: (cfg.shape.late_threshold_us * 1e3).round() as u64,
    };
    let (out_tx, out_rx) = mpsc::sync_channel(ports::SEND_QUEUE);
    let writers = DdsWriters {
        commands,
        status: None,
    };
    let fifo = (cfg.shape.sched_fifo_priority > 0).then_some(cfg.shape.sched_fifo_priority);
    let sender = ports::spawn_sender(out_rx, writers, fifo).map_err(|_| ShapeError::Thread)?;
    let (tx, rx) = mpsc::channel::<Values>();
    let stop_flag = Arc::new(AtomicBool::new(false));
    let sf = stop_flag.clone();
    let start = initial.clone();
    let handle = std::thread::Builder::new()
        .name("slew-shape".into())
        .spawn(move || {
            let rt = rt::setup_thread(fifo);
            let mut out = DdsSink { tx: out_tx };
            let mut s = ShapeStream::new(settings, bank, &initial);
            while !sf.load(Ordering::Relaxed) && s.step(&mut RtClock, &rx, &mut out) {}
            (*s.report(), rt)
        })
        .map_err(|_| ShapeError::Thread)?;
    tracing::info!(
        "shaping ready: {} -> {}",
        cfg.topics.targets,
        cfg.topics.commands
    );
    let mut rejected = 0u64;
    let mut stream = std::pin::pin!(targets.async_stream());
    if let Some(r) = ready {
        let _ = r.send(start);
    }
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            Some(r) = stream.next() => match r {
                Ok((m, _)) => match check_target(&m.data, joints) {
                    None => {
                        if tx.send(Values::of(&m.data)).is_err() {
                            break;
                        }
                    }
                    Some(why) => {
                        rejected += 1;
                        if rejected <= 10 {
                            tracing::warn!("target rejected: {why}");
                        }
                    }
                },
                Err(e) => {
                    rejected += 1;
                    tracing::warn!("bad target sample: {e:?}");
                }
            },
        }
    }
    stop_flag.store(true, Ordering::Relaxed);
    drop(tx);
    let (stream, rt) = tokio::task::spawn_blocking(move || handle.join())
        .await
        .map_err(|_| ShapeError::Thread)?
        .map_err(|_| ShapeError::Thread)?;
    let sender = tokio::task::spawn_blocking(move || sender.join())
        .await
        .map_err(|_| ShapeError::Thread)?
        .map_err(|_| ShapeError::Thread)?;
    drop(node);
    Ok(ShapeReport {
        stream,
        rejected,
        sender,
        rt,
    })
}

#[cfg(test)]
mod tests {
    use super::check_target;

    #[test]
    fn targets_of_the_wrong_length_or_not_finite_are_refused() {
        assert_eq!(check_target(&[0.1, 0.2], 2), None);
        let e = check_target(&[0.1], 2).unwrap();
        assert!(e.contains("1 values, expected 2"), "{e}");
        let e = check_target(&[0.1, f64::NAN], 2).unwrap();
        assert!(e.contains("value 1 is NaN"), "{e}");
        assert!(check_target(&[f64::INFINITY, 0.0], 2).is_some());
        assert!(check_target(&[0.0, 2e6], 2).is_some());
    }
}
