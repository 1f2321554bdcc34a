//! `[plant]` and `[plant.truth]`: the simulated gimbal.

use serde::Deserialize;
use slew_model::{Model, SystemSpec};

use super::error::{ensure, ConfigError};
use super::playback::{check_fifo, check_in, check_rate};
use super::problem::check_system;

/// What advances the simulated plant's time.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlantClock {
    /// Exactly one period per setpoint received, nothing else: simulated time is the setpoint
    /// count, so `/joint_states` is a pure function of the `/gimbal/commands` sequence (and the
    /// noise seed). A recording's setpoints replayed into a fresh plant reproduce its joint
    /// states bit for bit. With no setpoint the plant waits (and publishes nothing).
    #[default]
    Setpoints,
    /// One period per setpoint, and with no setpoint for `hold_timeout_periods` periods the
    /// plant steps on its own 500 Hz clock holding the last setpoint (a free-running servo;
    /// how many such steps happen depends on wall-clock timing, so runs do not repeat exactly).
    Own,
}

/// Simulated plant settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// The plant's "truth" model (a `[system]` table of a problem file), separate from the
    /// design model so a scenario can perturb modes or add unmodelled ones. Checked at load
    /// (see [`PlantConfig::truth_model`]).
    pub truth: SystemSpec,
    /// Standard deviation of the sensor noise added to the published position (0 = none).
    #[serde(default)]
    pub noise_std: f64,
    #[serde(default = "default_seed")]
    pub noise_seed: u64,
    /// What advances simulated time: setpoints only (deterministic), or also the plant's own
    /// clock when setpoints stop.
    #[serde(default)]
    pub clock: PlantClock,
    /// With `clock = "own"`: with no setpoint for this many periods the plant steps on its own
    /// clock (holding the last setpoint). With `clock = "setpoints"`: a gap this long is logged.
    #[serde(default = "default_hold_timeout")]
    pub hold_timeout_periods: f64,
    #[serde(default)]
    pub sched_fifo_priority: i32,
}

fn default_rate() -> f64 {
    500.0
}
fn default_seed() -> u64 {
    1
}
fn default_hold_timeout() -> f64 {
    4.0
}

impl PlantConfig {
    /// The truth model. A loaded configuration has had it checked, so this fails only for a
    /// `PlantConfig` changed after loading; the error names `plant.truth`.
    pub fn truth_model(&self) -> Result<Model, ConfigError> {
        check_system("plant.truth", &self.truth)
    }

    pub(crate) fn check(&self) -> Result<(), ConfigError> {
        check_rate("plant.rate_hz", self.rate_hz)?;
        check_fifo("plant.sched_fifo_priority", self.sched_fifo_priority)?;
        ensure(
            self.noise_std.is_finite() && self.noise_std >= 0.0,
            "plant.noise_std",
            self.noise_std,
            "a standard deviation >= 0 (0 = no noise)",
        )?;
        check_in(
            "plant.hold_timeout_periods",
            self.hold_timeout_periods,
            1.0,
            1e6,
            "at least 1 period",
        )?;
        self.truth_model().map(|_| ())
    }
}
