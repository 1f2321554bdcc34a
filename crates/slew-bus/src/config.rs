//! Node settings, read from a TOML file under `config/` (`config/mace.toml` is the default
//! scenario). Every table denies unknown keys, so a misspelt setting is an error, not a silent
//! default.

use std::net::IpAddr;
use std::path::Path;

use serde::Deserialize;

pub use slew_msgs::qos::{Durability, QosSetting, Reliability, WhenFull};

/// Errors reading or validating a bus configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("invalid configuration {path}: {message}")]
    Parse { path: String, message: String },
    #[error("invalid configuration: {0}")]
    Invalid(String),
}

/// The whole configuration file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    #[serde(default)]
    pub dds: DdsConfig,
    #[serde(default)]
    pub topics: Topics,
    #[serde(default)]
    pub qos: QosConfig,
    pub joints: JointsConfig,
    #[serde(default)]
    pub serve: ServeConfig,
    #[serde(default)]
    pub playback: PlaybackConfig,
    pub plant: PlantConfig,
    #[serde(default)]
    pub recorder: RecorderConfig,
    /// The base problem of the scenario: `[design.system]`, `[design.limits]`, `[design.move]`
    /// (the tables of a problem file). Each demo command adds its own `[design]` options.
    pub design: toml::Table,
    #[serde(default)]
    pub demo: DemoConfig,
}

/// DDS participant settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DdsConfig {
    /// Domain id; the environment variable `ROS_DOMAIN_ID` overrides it when set.
    #[serde(default)]
    pub domain_id: u16,
    /// Addresses of the interfaces DDS may use. Default: loopback only, so nothing leaves the
    /// machine unless a configuration names an interface.
    #[serde(default = "default_interfaces")]
    pub interfaces: Vec<IpAddr>,
    /// Service mapping: `enhanced` (Fast DDS peers, default) or `cyclone` (Cyclone peers).
    /// `basic` is refused: it is broken in ros2-client 0.12.1.
    #[serde(default)]
    pub service_mapping: ServiceMappingSetting,
}

impl Default for DdsConfig {
    fn default() -> Self {
        DdsConfig {
            domain_id: 0,
            interfaces: default_interfaces(),
            service_mapping: ServiceMappingSetting::Enhanced,
        }
    }
}

fn default_interfaces() -> Vec<IpAddr> {
    vec![IpAddr::from([127, 0, 0, 1])]
}

/// The service mappings slew supports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ServiceMappingSetting {
    #[default]
    Enhanced,
    Cyclone,
}

/// Topic and service names.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    pub commands: String,
    pub joint_states: String,
    pub play: String,
    pub status: String,
    pub solutions: String,
    pub solve_service: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            commands: "/gimbal/commands".into(),
            joint_states: "/joint_states".into(),
            play: "/slew/play".into(),
            status: "/slew/status".into(),
            solutions: "/slew/solutions".into(),
            solve_service: "/slew/solve".into(),
        }
    }
}

/// Explicit QoS for every topic (publisher and subscriber use the same profile).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QosConfig {
    pub commands: QosSetting,
    pub joint_states: QosSetting,
    pub play: QosSetting,
    pub status: QosSetting,
    pub solutions: QosSetting,
    pub service: QosSetting,
}

impl Default for QosConfig {
    fn default() -> Self {
        let stream = QosSetting {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth: 8,
            when_full: WhenFull::Fail,
        };
        let control = QosSetting {
            depth: 16,
            when_full: WhenFull::Fail,
            ..stream.clone()
        };
        QosConfig {
            commands: stream.clone(),
            joint_states: stream,
            play: control.clone(),
            status: control.clone(),
            solutions: QosSetting {
                durability: Durability::TransientLocal,
                depth: 32,
                ..control.clone()
            },
            service: QosSetting {
                depth: 8,
                ..control
            },
        }
    }
}

/// The joints on `/gimbal/commands` and `/joint_states`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointsConfig {
    /// Joint names, in the order of the setpoint array.
    pub names: Vec<String>,
    /// The joint the slew command drives; the others hold `initial`.
    pub driven: String,
    /// Initial position of every joint (rad).
    #[serde(default)]
    pub initial: f64,
}

impl JointsConfig {
    /// Index of the driven joint.
    pub fn driven_index(&self) -> Result<usize, ConfigError> {
        self.names
            .iter()
            .position(|n| *n == self.driven)
            .ok_or_else(|| {
                ConfigError::Invalid(format!(
                    "joints.driven = {:?} is not one of joints.names {:?}",
                    self.driven, self.names
                ))
            })
    }
}

/// Solver service settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServeConfig {
    /// How many solved commands are kept (by id); the oldest is dropped first.
    pub keep: usize,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig { keep: 64 }
    }
}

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

/// How the continuous command is turned into 2 ms setpoints.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Setpoint k is the mean of u(t) over [k dt, (k+1) dt): the held sample has the same
    /// impulse as the command, so the net move and its first moment error stay O(dt^2).
    #[default]
    Area,
    /// Setpoint k is u(k dt + dt/2).
    Midpoint,
    /// Setpoint k is u(k dt) (plain sample and hold).
    Start,
}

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
        }
    }
}

/// Simulated plant settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// The plant's "truth" model (the `[system]` table of a problem file), separate from the
    /// design model so a scenario can perturb modes or add unmodelled ones.
    pub truth: toml::Table,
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

/// Recorder settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// zstd level of the chunks (0 = no compression).
    pub zstd_level: u32,
    pub chunk_size: u64,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        RecorderConfig {
            zstd_level: 3,
            chunk_size: 1 << 20,
        }
    }
}

/// One command kind the demo plays.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoCommand {
    pub name: String,
    /// `time_optimal` (default) or `step`.
    #[serde(default)]
    pub method: Option<String>,
    /// `[design]` options of the problem (zeros, robust, ...), merged into the base problem.
    #[serde(default)]
    pub design: Option<toml::Table>,
}

/// Demo settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemoConfig {
    pub commands: Vec<DemoCommand>,
    /// Seconds to hold after each move's arrival (>= 1 s so the residual shows and settles).
    pub settle_s: f64,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            commands: Vec::new(),
            settle_s: 1.5,
        }
    }
}

impl BusConfig {
    /// Read and validate a configuration file.
    pub fn load(path: &Path) -> Result<BusConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse {
                path: path.display().to_string(),
                message,
            },
            other => other,
        })
    }

    /// Parse and validate configuration text.
    pub fn from_toml_str(text: &str) -> Result<BusConfig, ConfigError> {
        let c: BusConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: "<text>".into(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if self.joints.names.is_empty() {
            return bad("joints.names is empty".into());
        }
        self.joints.driven_index()?;
        for (what, r) in [
            ("playback.rate_hz", self.playback.rate_hz),
            ("plant.rate_hz", self.plant.rate_hz),
        ] {
            if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
                return bad(format!("{what} = {r} (expected 0 < rate <= 10000)"));
            }
        }
        if !(self.plant.noise_std.is_finite() && self.plant.noise_std >= 0.0) {
            return bad(format!("plant.noise_std = {}", self.plant.noise_std));
        }
        if self.plant.hold_timeout_periods.is_nan() || self.plant.hold_timeout_periods < 1.0 {
            return bad("plant.hold_timeout_periods must be >= 1".into());
        }
        let w = self.playback.wait_subscribers_s;
        if !(w.is_finite() && (0.0..=600.0).contains(&w)) {
            return bad(format!(
                "playback.wait_subscribers_s = {w} (expected 0 to 600 s)"
            ));
        }
        if self.dds.interfaces.is_empty() {
            return bad("dds.interfaces is empty (use [\"127.0.0.1\"] for loopback)".into());
        }
        if self.demo.settle_s.is_nan() || self.demo.settle_s < 1.0 {
            return bad(format!(
                "demo.settle_s = {} (must be >= 1 s)",
                self.demo.settle_s
            ));
        }
        for q in [
            &self.qos.commands,
            &self.qos.joint_states,
            &self.qos.play,
            &self.qos.status,
            &self.qos.solutions,
            &self.qos.service,
        ] {
            if q.depth == 0 {
                return bad("a qos depth is 0".into());
            }
        }
        for t in ["system", "limits", "move"] {
            if !self.design.contains_key(t) {
                return bad(format!("[design.{t}] is missing"));
            }
        }
        Ok(())
    }

    /// The domain id: `ROS_DOMAIN_ID` if set (and valid), else `dds.domain_id`.
    pub fn domain_id(&self) -> Result<u16, ConfigError> {
        match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or_else(|| {
                    ConfigError::Invalid(format!("ROS_DOMAIN_ID = {v:?} (expected 0..=232)"))
                }),
            _ => Ok(self.dds.domain_id),
        }
    }

    /// The problem-file TOML of one demo command: the base `[design]` tables (system, limits,
    /// move, and any base design options) with the command's design options merged in.
    pub fn problem_toml(&self, cmd: &DemoCommand) -> String {
        let mut t = self.design.clone();
        if let Some(extra) = &cmd.design {
            let entry = t
                .entry("design")
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(d) = entry {
                for (k, v) in extra {
                    d.insert(k.clone(), v.clone());
                }
            }
        }
        toml::to_string(&t).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
[joints]
names = ["a", "b"]
driven = "b"
[plant.truth]
poles = [[-1.0, 0.0]]
[design.system]
poles = [[-1.0, 0.0]]
[design.limits]
u_min = -1.0
u_max = 1.0
[design.move]
dy = 0.5
"#;

    #[test]
    fn minimal_config_gets_defaults() {
        let c = BusConfig::from_toml_str(MIN).unwrap();
        assert_eq!(c.joints.driven_index().unwrap(), 1);
        assert_eq!(c.dds.interfaces, vec![IpAddr::from([127, 0, 0, 1])]);
        assert_eq!(c.qos.solutions.durability, Durability::TransientLocal);
        assert_eq!(c.playback.rate_hz, 500.0);
        assert_eq!(c.plant.clock, PlantClock::Setpoints);
        assert_eq!(c.playback.idle, IdleMode::Stream);
        assert_eq!(c.playback.wait_subscribers, 0);
    }

    #[test]
    fn clock_and_idle_modes() {
        let s = MIN.replace("[plant.truth]", "[plant]\nclock = \"own\"\n[plant.truth]")
            + "[playback]\nidle = \"silent\"\nwait_subscribers = 2\n";
        let c = BusConfig::from_toml_str(&s).unwrap();
        assert_eq!(c.plant.clock, PlantClock::Own);
        assert_eq!(c.playback.idle, IdleMode::Silent);
        assert_eq!(c.playback.wait_subscribers, 2);
        // a misspelt mode names the accepted ones
        let bad = MIN.replace("[plant.truth]", "[plant]\nclock = \"wall\"\n[plant.truth]");
        match BusConfig::from_toml_str(&bad) {
            Err(ConfigError::Parse { message, .. }) => {
                assert!(
                    message.contains("setpoints") && message.contains("own"),
                    "{message}"
                )
            }
            r => panic!("{r:?}"),
        }
        let neg = format!("{MIN}[playback]\nwait_subscribers_s = -1.0\n");
        assert!(matches!(
            BusConfig::from_toml_str(&neg),
            Err(ConfigError::Invalid(_))
        ));
    }

    #[test]
    fn unknown_key_is_an_error() {
        let s = format!("{MIN}\n[playback]\nrate = 3\n");
        assert!(matches!(
            BusConfig::from_toml_str(&s),
            Err(ConfigError::Parse { .. })
        ));
    }

    #[test]
    fn bad_driven_joint() {
        let s = MIN.replace("driven = \"b\"", "driven = \"c\"");
        assert!(matches!(
            BusConfig::from_toml_str(&s),
            Err(ConfigError::Invalid(_))
        ));
    }

    #[test]
    fn problem_merges_design_options() {
        let c = BusConfig::from_toml_str(MIN).unwrap();
        let mut d = toml::Table::new();
        d.insert("zeros".into(), toml::Value::String("ignore".into()));
        let p = c.problem_toml(&DemoCommand {
            name: "x".into(),
            method: None,
            design: Some(d),
        });
        let v: toml::Table = toml::from_str(&p).unwrap();
        assert_eq!(v["design"]["zeros"].as_str(), Some("ignore"));
        assert!(v.contains_key("system"));
    }

    #[test]
    fn shipped_configs_parse() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config");
        for name in ["mace.toml", "mace-perturbed.toml"] {
            let p = std::path::Path::new(dir).join(name);
            BusConfig::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
