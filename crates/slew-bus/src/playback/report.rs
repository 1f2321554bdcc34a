//! What the loop counts: per command (carried by every status) and over the loop's life.

use crate::rt;

/// Per-command counters, the tick fields of `slew_interfaces/msg/PlaybackStatus`.
///
/// Every tick of a command is exactly one of: sent, failed (publish refused) or skipped (its
/// deadline had passed by more than `skip_after`: not sent). Late is a property of a sent or
/// failed tick (its wake-up was later than `late_threshold`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counters {
    pub sent: u64,
    pub late: u64,
    pub skipped: u64,
    pub failed: u64,
    /// The largest wake-up lateness of the command's ticks (us), before any skip.
    pub max_lateness_us: f64,
}

/// Totals over the life of the loop, returned when it stops.
#[derive(Clone, Debug, Default)]
pub struct LoopReport {
    pub commands: u64,
    pub ticks_sent: u64,
    pub ticks_late: u64,
    pub ticks_skipped: u64,
    pub ticks_failed: u64,
    /// Held setpoints streamed between commands (`idle = "stream"`) ...
    pub idle_ticks: u64,
    /// ... of which refused by the publisher ...
    pub idle_failed: u64,
    /// ... and idle ticks skipped because the loop woke more than `skip_after_periods` late.
    pub idle_skipped: u64,
    /// Status messages the publisher refused (counted, not logged, on the loop thread).
    pub status_failed: u64,
    /// Wake-up lateness of every sent command tick (us), up to the preallocated capacity.
    pub lateness_us: Vec<f32>,
    /// Wake-to-wake period error of consecutive ticks (us), same capacity.
    pub period_error_us: Vec<f32>,
    /// Duration of each setpoint `publish()` call (us), same capacity.
    pub publish_us: Vec<f32>,
    pub rt: rt::RtSetup,
}

impl LoopReport {
    /// An empty report whose timing samples hold `capacity` values each; they never grow.
    pub fn with_capacity(capacity: usize) -> LoopReport {
        LoopReport {
            lateness_us: Vec::with_capacity(capacity),
            period_error_us: Vec::with_capacity(capacity),
            publish_us: Vec::with_capacity(capacity),
            ..Default::default()
        }
    }

    /// p50 / p99 (nearest rank, [`slew_recording::stats`]) / max of |x| over a timing
    /// sample (us), for the exit summary; NaN when empty.
    pub fn stats(v: &[f32]) -> (f64, f64, f64) {
        slew_recording::stats::Quantiles::of(v.iter().map(|x| f64::from(x.abs())).collect())
            .triple()
    }
}

/// Append `x` to a timing sample while it has room (never reallocates).
pub(super) fn record(sample: &mut Vec<f32>, x: f32) {
    if sample.len() < sample.capacity() {
        sample.push(x);
    }
}
