//! Node settings, read from a TOML file under `config/` (`config/mace.toml` is the default
//! scenario), one module per table.
//!
//! [`BusConfig::load`] checks the file whole before any node starts: every table denies unknown
//! keys (a misspelt setting is an error, not a silent default), the scenario's problem and the
//! plant's truth model are typed (`slew_solver::Problem`, `slew_model::SystemSpec`) and must
//! describe realizable models, and every value is range-checked. A [`ConfigError`] names the
//! key (`plant.truth.modes[1].zeta`) and what it accepts.

mod dds;
mod demo;
mod error;
mod plant;
mod playback;
mod problem;
mod serve;
mod shape;

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;
use slew_model::SystemSpec;
use slew_solver::Problem;

pub use dds::{
    DdsConfig, Durability, QosConfig, QosSetting, Reliability, ServiceMappingSetting, Topics,
    WhenFull, MAX_DOMAIN_ID, MAX_QOS_DEPTH,
};
pub use demo::{DemoCommand, DemoConfig};
pub use error::{ConfigError, KeyError};
pub use plant::{PlantClock, PlantConfig};
pub use playback::{BusyPolicy, IdleMode, PlaybackConfig, Sampling};
pub use serve::{ServeConfig, MAX_SERVE_QUEUE, MAX_SERVE_WORKERS};
pub use shape::{ShapeConfig, ShapeDelay};

use error::ensure;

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
    /// Live shaping of a target stream (`slew shape`).
    #[serde(default)]
    pub shape: ShapeConfig,
    /// The base problem of the scenario: the tables of a problem file under `[design]`
    /// (`[design.system]`, `[design.limits]`, `[design.move]`, optional `[design.design]`).
    #[serde(rename = "design")]
    pub problem: Problem,
    /// Per-joint models: `[axes.<joint name>]` (issue 10).
    #[serde(default)]
    pub axes: BTreeMap<String, AxisConfig>,
    #[serde(default)]
    pub demo: DemoConfig,
}

/// One joint's own models, `[axes.<joint name>]`: what a joint does not say is the scenario's
/// (`[plant.truth]`, `[design]`).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// The plant's model of this joint (a `[system]` table), instead of `[plant.truth]`.
    pub truth: Option<SystemSpec>,
    /// This joint's problem (the tables of a problem file: `[axes.<joint>.design.system]`,
    /// `.limits`, `.move`, optional `.design`), instead of `[design]`.
    pub design: Option<Problem>,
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
    /// Index of the driven joint (checked at load, so an error only for joints changed since).
    pub fn driven_index(&self) -> Result<usize, ConfigError> {
        self.index(&self.driven).ok_or_else(|| {
            error::range(
                "joints.driven",
                &self.driven,
                &format!("one of joints.names {:?}", self.names),
            )
        })
    }

    /// The index of joint `name` in `names` (the setpoint array), if it is one.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    fn check(&self) -> Result<(), ConfigError> {
        ensure(
            !self.names.is_empty(),
            "joints.names",
            &self.names,
            "at least one joint name",
        )?;
        for (i, n) in self.names.iter().enumerate() {
            ensure(
                !n.trim().is_empty() && !self.names[..i].contains(n),
                format!("joints.names[{i}]"),
                n,
                "a nonempty name no other joint has",
            )?;
        }
        self.driven_index()?;
        ensure(
            self.initial.is_finite(),
            "joints.initial",
            self.initial,
            "a finite position (rad)",
        )
    }
}

/// Recorder settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderConfig {
    /// zstd level of the chunks (0 = no compression).
    pub zstd_level: u32,
    pub chunk_size: u64,
    /// A chunk is closed (written to the file) when it is this old, however small: what a
    /// recorder killed without warning loses is at most this much (s, 0.05..=60).
    pub chunk_interval_s: f64,
}

impl Default for RecorderConfig {
    fn default() -> Self {
        RecorderConfig {
            zstd_level: 3,
            chunk_size: 1 << 20,
            chunk_interval_s: 0.5,
        }
    }
}

impl BusConfig {
    /// Read and check a configuration file.
    pub fn load(path: &Path) -> Result<BusConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, dir).map_err(|e| e.in_file(&path.display().to_string()))
    }

    /// Parse and check configuration text (errors name the file `<text>`; relative paths are
    /// taken relative to the current directory).
    pub fn from_toml_str(text: &str) -> Result<BusConfig, ConfigError> {
        Self::parse(text, Path::new(".")).map_err(|e| e.in_file("<text>"))
    }

    fn parse(text: &str, dir: &Path) -> Result<BusConfig, ConfigError> {
        let mut c: BusConfig = toml::from_str(text).map_err(|e| error::from_toml(text, &e))?;
        c.dds.resolve_paths(dir);
        c.check()?;
        Ok(c)
    }

    /// Every table's checks, in file order.
    fn check(&self) -> Result<(), ConfigError> {
        self.dds.check()?;
        self.topics.check()?;
        self.qos.check()?;
        self.joints.check()?;
        self.serve.check()?;
        self.playback.check()?;
        self.plant.check()?;
        ensure(
            self.recorder.zstd_level <= 22,
            "recorder.zstd_level",
            self.recorder.zstd_level,
            "a zstd level 0..=22 (0 = no compression)",
        )?;
        ensure(
            self.recorder.chunk_size >= 1,
            "recorder.chunk_size",
            self.recorder.chunk_size,
            "a chunk size of at least 1 byte",
        )?;
        playback::check_in(
            "recorder.chunk_interval_s",
            self.recorder.chunk_interval_s,
            0.05,
            60.0,
            "0.05 to 60 s",
        )?;
        problem::check_problem("design", "design.design", &self.problem)?;
        for (name, axis) in &self.axes {
            ensure(
                self.joints.names.contains(name),
                format!("axes.{name}"),
                name,
                &format!("a joint of joints.names {:?}", self.joints.names),
            )?;
            if let Some(t) = &axis.truth {
                problem::check_system(&format!("axes.{name}.truth"), t)?;
            }
            if let Some(p) = &axis.design {
                let key = format!("axes.{name}.design");
                problem::check_problem(&key, &format!("{key}.design"), p)?;
            }
        }
        self.shape.check(&self.joints, &self.design_model()?)?;
        self.demo.check(
            &self.problem,
            &self.joints.names,
            (self.playback.rate_hz, self.shape.rate_hz),
        )
    }

    /// The model of `[design.system]` (checked at load).
    pub fn design_model(&self) -> Result<slew_model::Model, ConfigError> {
        problem::check_system("design.system", &self.problem.system)
    }

    /// The plant's model of joint `joint` (an index of `joints.names`): `[axes.<joint>.truth]`,
    /// else `[plant.truth]` (checked at load).
    pub fn truth_model_for(&self, joint: usize) -> Result<slew_model::Model, ConfigError> {
        match self.axis(joint).and_then(|a| a.truth.as_ref()) {
            Some(t) => {
                problem::check_system(&format!("axes.{}.truth", self.joints.names[joint]), t)
            }
            None => self.plant.truth_model(),
        }
    }

    /// The problem of joint `joint`: `[axes.<joint>.design]`, else `[design]`.
    pub fn problem_for(&self, joint: usize) -> &Problem {
        self.axis(joint)
            .and_then(|a| a.design.as_ref())
            .unwrap_or(&self.problem)
    }

    fn axis(&self, joint: usize) -> Option<&AxisConfig> {
        self.axes.get(self.joints.names.get(joint)?)
    }

    /// The domain id: `ROS_DOMAIN_ID` if set (and valid), else `dds.domain_id`.
    pub fn domain_id(&self) -> Result<u16, ConfigError> {
        match std::env::var("ROS_DOMAIN_ID") {
            Ok(v) if !v.trim().is_empty() => v
                .trim()
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= MAX_DOMAIN_ID)
                .ok_or(ConfigError::DomainId { value: v }),
            _ => Ok(self.dds.domain_id),
        }
    }

    /// The problem of one demo command: the base problem with the command's design options.
    pub fn problem(&self, cmd: &DemoCommand) -> Problem {
        cmd.problem(&self.problem)
    }

    /// The problem-file TOML of one demo command ([`BusConfig::problem`] as text), as a
    /// `SolveCommand` request or a `Play` carries it.
    pub fn problem_toml(&self, cmd: &DemoCommand) -> String {
        toml::to_string(&self.problem(cmd)).unwrap_or_default()
    }

    /// The problem-file TOML of one demo command for joint `joint`: its problem
    /// ([`BusConfig::problem_for`]) with the command's design options.
    pub fn problem_toml_for(&self, joint: usize, cmd: &DemoCommand) -> String {
        toml::to_string(&cmd.problem(self.problem_for(joint))).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests;
