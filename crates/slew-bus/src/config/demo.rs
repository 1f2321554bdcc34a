//! `[demo]` and `[[demo.commands]]`: what `slew demo` plays.

use serde::{Deserialize, Deserializer};
use slew_design::CommandKind;
use slew_solver::{Design, Problem};

use super::error::{ensure, ConfigError};
use super::problem::check_problem;
use crate::solve;

/// One command the demo plays: a kind, and the problem's `[design]` options.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoCommand {
    pub name: String,
    /// The command kind as the service's `method` spells it ([`solve::parse_method`]: the
    /// `slew solve --kind` names); absent means time-optimal. Only kinds the
    /// `slew_interfaces/msg/Solution` message carries are accepted.
    #[serde(default, deserialize_with = "method")]
    pub method: Option<CommandKind>,
    /// `[design]` options of the command's problem (zeros, robust, ...). Given, they replace
    /// the base problem's `[design.design]`; absent, the base's are used.
    #[serde(default)]
    pub design: Option<Design>,
    /// The joints this move drives at once (names of `joints.names`), each with its own
    /// problem (`[axes.<joint>.design]`, else `[design]`) and this command's kind and design
    /// options, in one Play the playback solves; absent: the configured joint alone, solved
    /// by the service.
    #[serde(default)]
    pub axes: Option<Vec<String>>,
    /// With `axes`: `"arrival"` makes every axis arrive with the slowest (Play.sync).
    #[serde(default)]
    pub sync: Option<String>,
    /// Not a Play: this many seconds of joystick targets ([`crate::demo::joystick`]) on
    /// `topics.targets` through the live-shaping node (`[shape]`), which streams instead of the
    /// playback (stopped for it and started again after). Refused with `method`, `design`,
    /// `axes` or `sync`.
    #[serde(default)]
    pub live_shaping_s: Option<f64>,
}

fn method<'de, D: Deserializer<'de>>(d: D) -> Result<Option<CommandKind>, D::Error> {
    let s = String::deserialize(d)?;
    solve::parse_method(&s)
        .map(Some)
        .map_err(serde::de::Error::custom)
}

impl DemoCommand {
    /// The kind to request (time-optimal when `method` is absent).
    pub fn kind(&self) -> CommandKind {
        self.method.unwrap_or(CommandKind::TimeOptimal)
    }

    /// The command's problem: `base` with this command's `[design]` options, if it has any.
    pub fn problem(&self, base: &Problem) -> Problem {
        Problem {
            design: self.design.clone().unwrap_or_else(|| base.design.clone()),
            ..base.clone()
        }
    }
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

impl DemoConfig {
    /// Every command named once, of a kind the service can send, with a problem the solver
    /// accepts on top of `base`; `settle_s` 1 to 600 s.
    pub(crate) fn check(
        &self,
        base: &Problem,
        joints: &[String],
        rates_hz: (f64, f64),
    ) -> Result<(), ConfigError> {
        ensure(
            self.settle_s.is_finite() && (1.0..=600.0).contains(&self.settle_s),
            "demo.settle_s",
            self.settle_s,
            "1 to 600 s (the residual must show and settle)",
        )?;
        for (i, c) in self.commands.iter().enumerate() {
            let key = format!("demo.commands[{i}]");
            let taken = self.commands[..i].iter().any(|o| o.name == c.name);
            ensure(
                !c.name.trim().is_empty() && !taken,
                format!("{key}.name"),
                &c.name,
                "a name no other demo command has",
            )?;
            if let Some(secs) = c.live_shaping_s {
                ensure(
                    secs.is_finite() && (0.5..=60.0).contains(&secs),
                    format!("{key}.live_shaping_s"),
                    secs,
                    "0.5 to 60 s of joystick targets",
                )?;
                ensure(
                    c.method.is_none() && c.design.is_none() && c.axes.is_none() && c.sync.is_none(),
                    format!("{key}.live_shaping_s"),
                    secs,
                    "a live-shaped segment alone (no method, design, axes or sync: the shapers are [shape]'s)",
                )?;
                ensure(
                    rates_hz.0 == rates_hz.1,
                    "shape.rate_hz",
                    rates_hz.1,
                    &format!(
                        "playback.rate_hz = {} (the demo's live-shaped segment and its plays on one period)",
                        rates_hz.0
                    ),
                )?;
            }
            if c.design.is_some() {
                check_problem("design", &format!("{key}.design"), &c.problem(base))?;
            }
            let axes = c.axes.as_deref().unwrap_or_default();
            for (k, a) in axes.iter().enumerate() {
                ensure(
                    joints.contains(a) && !axes[..k].contains(a),
                    format!("{key}.axes[{k}]"),
                    a,
                    &format!("a joint of joints.names {joints:?}, each once"),
                )?;
            }
            ensure(
                c.axes.as_ref().is_none_or(|a| !a.is_empty()),
                format!("{key}.axes"),
                &c.axes,
                "at least one joint (or no axes: the configured joint)",
            )?;
            ensure(
                match c.sync.as_deref() {
                    None => true,
                    Some("arrival") => c.axes.is_some(),
                    Some(_) => false,
                },
                format!("{key}.sync"),
                &c.sync,
                "\"arrival\", with axes",
            )?;
        }
        Ok(())
    }
}
