//! `[playback]`: the 500 Hz setpoint stream.

use serde::Deserialize;

use super::error::{ensure, ConfigError};

/// What the playback node does with a Play that arrives while it is playing.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BusyPolicy {
    /// Queue it (up to `queue_depth`), play it after the current one.
    #[default]
    Queue,
    /// Reject it (status `aborted` for the new command id, with a message).
    Reject,
}

/// What the playback node sends between commands.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum IdleMode {
    /// Keep the 500 Hz stream going with the held setpoint (a servo command stream never stops;
    /// a plant on `clock = "setpoints"` keeps moving in simulated time between commands).
    #[default]
    Stream,
    /// Send nothing between commands.
    Silent,
}

/// How the continuous command is turned into 2 ms setpoints (`area`, `midpoint`, `start`).
pub use slew_command::Sampling;

/// Playback node settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlaybackConfig {
    pub rate_hz: f64,
    pub sampling: Sampling,
    pub busy: BusyPolicy,
    pub queue_depth: usize,
    /// Seconds the final value is streamed after the move's arrival time (Play.hold_s overrides).
    pub hold_s: f64,
    /// A tick whose wake-up is later than this is counted late.
    pub late_threshold_us: f64,
    /// A tick later than this many periods is skipped (not sent); below it, it is sent late.
    pub skip_after_periods: f64,
    /// SCHED_FIFO priority of the loop thread; 0 = normal scheduler.
    pub sched_fifo_priority: i32,
    /// Publish a status every this many ticks while playing (and on every state change).
    pub status_every_ticks: u64,
    /// Keep streaming until the command's tail envelope is below this (command units, rad) ...
    pub tail_tolerance: f64,
    /// ... but at most this many seconds after arrival.
    pub tail_cap_s: f64,
    /// Between commands: keep streaming the held setpoint, or send nothing.
    pub idle: IdleMode,
    /// Before the first setpoint, wait until this many subscribers (the plant, the recorder)
    /// have matched `/gimbal/commands`, so that every setpoint the plant gets is recorded ...
    pub wait_subscribers: usize,
    /// ... but at most this many seconds (then stream anyway, with a warning).
    pub wait_subscribers_s: f64,
    /// At start, wait at most this long (s) for the plant's diagnostics and hold the setpoint
    /// the plant reports it holds, so a restarted playback resumes where the servo is, with
    /// no jump (0 = start at `joints.initial` without asking).
    pub resume_wait_s: f64,
}

impl Default for PlaybackConfig {
    fn default() -> Self {
        PlaybackConfig {
            rate_hz: 500.0,
            sampling: Sampling::Area,
            busy: BusyPolicy::Queue,
            queue_depth: 8,
            hold_s: 0.2,
            late_threshold_us: 500.0,
            skip_after_periods: 10.0,
            sched_fifo_priority: 0,
            status_every_ticks: 25,
            tail_tolerance: 1e-5,
            tail_cap_s: 30.0,
            idle: IdleMode::Stream,
            wait_subscribers: 0,
            wait_subscribers_s: 10.0,
            resume_wait_s: 2.0,
        }
    }
}

/// Check a node's loop rate: `1 Hz <= rate <= 10 kHz` (a period of at most 1 s keeps the tick
/// arithmetic in ns far from overflow; a denormal rate would make the period infinite).
pub(crate) fn check_rate(key: &str, rate_hz: f64) -> Result<(), ConfigError> {
    ensure(
        rate_hz.is_finite() && (1.0..=10_000.0).contains(&rate_hz),
        key,
        rate_hz,
        "a rate 1 <= rate_hz <= 10000 (Hz)",
    )
}

/// Check a SCHED_FIFO priority: 0 (normal scheduler) or 1..=99.
pub(crate) fn check_fifo(key: &str, priority: i32) -> Result<(), ConfigError> {
    ensure(
        (0..=99).contains(&priority),
        key,
        priority,
        "0 (normal scheduler) or a SCHED_FIFO priority 1..=99",
    )
}

/// `Ok` if `v` is finite and within `lo..=hi`.
pub(crate) fn check_in(key: &str, v: f64, lo: f64, hi: f64, what: &str) -> Result<(), ConfigError> {
    ensure(v.is_finite() && (lo..=hi).contains(&v), key, v, what)
}

impl PlaybackConfig {
    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        check_rate("playback.rate_hz", self.rate_hz)?;
        check_fifo("playback.sched_fifo_priority", self.sched_fifo_priority)?;
        check_in("playback.hold_s", self.hold_s, 0.0, 3600.0, "0 to 3600 s")?;
        check_in(
            "playback.late_threshold_us",
            self.late_threshold_us,
            f64::MIN_POSITIVE,
            1e6,
            "more than 0 and at most 1e6 us",
        )?;
        check_in(
            "playback.skip_after_periods",
            self.skip_after_periods,
            1.0,
            1e6,
            "at least 1 period",
        )?;
        ensure(
            self.status_every_ticks >= 1,
            "playback.status_every_ticks",
            self.status_every_ticks,
            "at least 1 tick",
        )?;
        check_in(
            "playback.tail_tolerance",
            self.tail_tolerance,
            f64::MIN_POSITIVE,
            f64::MAX,
            "a tolerance > 0 (command units)",
        )?;
        check_in(
            "playback.tail_cap_s",
            self.tail_cap_s,
            0.0,
            3600.0,
            "0 to 3600 s",
        )?;
        check_in(
            "playback.wait_subscribers_s",
            self.wait_subscribers_s,
            0.0,
            600.0,
            "0 to 600 s",
        )?;
        check_in(
            "playback.resume_wait_s",
            self.resume_wait_s,
            0.0,
            60.0,
            "0 to 60 s",
        )
    }
}
