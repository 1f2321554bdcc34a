//! The loop thread's settings, taken from `[playback]` and `[joints]` of the configuration.

use crate::config::{BusConfig, BusyPolicy, IdleMode, PlaybackConfig, Sampling};
use crate::dds::DdsError;

/// The loop thread's settings.
#[derive(Clone, Debug)]
pub struct LoopSettings {
    pub dt: f64,
    pub sampling: Sampling,
    pub busy: BusyPolicy,
    pub queue_depth: usize,
    pub late_threshold_ns: u64,
    /// A tick later than this is skipped (not sent) and the loop jumps to the current tick;
    /// later ticks below it are sent late (stamped with their tick: the plant steps once per
    /// setpoint, so a late setpoint still holds for exactly one period of simulated time, and
    /// it simulates the periods of skipped ticks holding the setpoint before them).
    pub skip_after_ns: u64,
    pub status_every_ticks: u64,
    /// The stream lasts until the tail envelope is below this (command units) ...
    pub tail_tolerance: f64,
    /// ... or this many seconds after arrival at most.
    pub tail_cap_s: f64,
    pub fifo_priority: Option<i32>,
    pub idle: IdleMode,
    pub joints: usize,
    pub driven: usize,
    /// The setpoint of every joint before the first command: `joints.initial`, or (a restart)
    /// what the plant says it holds; `values.len() == joints`.
    pub initial: Vec<f64>,
    /// Preallocated capacity of the timing samples.
    pub sample_capacity: usize,
}

/// The settings of the default `[playback]` for one joint, driven, held at 0 before the first
/// command.
impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings::from_playback(&PlaybackConfig::default())
    }
}

impl LoopSettings {
    /// From the configuration.
    pub fn from_config(cfg: &BusConfig) -> Result<LoopSettings, DdsError> {
        Ok(LoopSettings {
            joints: cfg.joints.names.len(),
            driven: cfg.joints.driven_index()?,
            initial: vec![cfg.joints.initial; cfg.joints.names.len()],
            ..LoopSettings::from_playback(&cfg.playback)
        })
    }

    /// From `[playback]` alone, for one joint, driven, held at 0 before the first command.
    fn from_playback(p: &PlaybackConfig) -> LoopSettings {
        LoopSettings {
            dt: 1.0 / p.rate_hz,
            sampling: p.sampling,
            busy: p.busy,
            queue_depth: p.queue_depth,
            late_threshold_ns: (p.late_threshold_us * 1e3) as u64,
            skip_after_ns: ((p.skip_after_periods.max(1.0) / p.rate_hz) * 1e9) as u64,
            status_every_ticks: p.status_every_ticks.max(1),
            tail_tolerance: p.tail_tolerance,
            tail_cap_s: p.tail_cap_s,
            fifo_priority: (p.sched_fifo_priority > 0).then_some(p.sched_fifo_priority),
            idle: p.idle,
            joints: 1,
            driven: 0,
            initial: vec![0.0],
            sample_capacity: 1 << 16,
        }
    }

    /// The period in nanoseconds (`round(dt 1e9)`): the grid all deadlines are on.
    pub fn dt_ns(&self) -> u64 {
        (self.dt * 1e9).round() as u64
    }
}
