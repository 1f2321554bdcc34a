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
    /// Command ticks whose setpoint came out NaN or infinite: the previous setpoint was sent
    /// instead (a received command is checked to make finite setpoints, so 0 unless a bug).
    pub non_finite: u64,
    /// Wake-up lateness of every sent command tick (us), up to the preallocated capacity.
    pub lateness_us: Vec<f32>,
    /// Wake-to-wake period error of consecutive ticks (us), same capacity.
    pub period_error_us: Vec<f32>,
    /// Duration of each setpoint publish (us; the hand-over to the sender thread), same
    /// capacity.
    pub publish_us: Vec<f32>,
    pub rt: rt::RtSetup,
    /// What the sender thread wrote (filled in by the node when the thread has ended).
    pub sender: super::ports::SenderReport,
}

impl LoopReport {
    /// An empty report whose timing samples hold `capacity` values each; they never grow.
    /// Their memory is written once here, so that filling them later on the loop thread
    /// takes no page fault (a fault can wait for the process's memory map lock, held by any
    /// other thread).
    pub fn with_capacity(capacity: usize) -> LoopReport {
        let touched = |n: usize| {
            let mut v = Vec::with_capacity(n);
            v.resize(n, 0.0f32); // written element by element (not calloc's untouched pages)
            v.clear();
            v
        };
        LoopReport {
            lateness_us: touched(capacity),
            period_error_us: touched(capacity),
            publish_us: touched(capacity),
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
