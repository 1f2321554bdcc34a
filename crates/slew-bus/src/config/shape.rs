//! `[shape]`: live shaping of a target stream (`slew shape`, [`crate::shape`]).

use std::collections::BTreeMap;

use serde::Deserialize;
use slew_design::{flexible_modes, shaper_for, CommandKind, MultiMode};
use slew_model::Model;
use slew_shaping::{DelayMode, Shaper, ShaperKind};

use super::error::{ensure, range, ConfigError};
use super::playback::{check_fifo, check_in, check_rate};
use super::JointsConfig;

/// How a shaper's impulse delays that fall between two samples are realised.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShapeDelay {
    /// Linear interpolation between the two neighbouring samples (exact for ramps, keeps each
    /// impulse's centroid at its time).
    #[default]
    Interpolated,
    /// The nearest sample (residual vibration grows with the rounding).
    Rounded,
}

impl ShapeDelay {
    pub fn mode(self) -> DelayMode {
        match self {
            ShapeDelay::Interpolated => DelayMode::Interpolated,
            ShapeDelay::Rounded => DelayMode::Rounded,
        }
    }
}

/// Live shaping settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShapeConfig {
    /// Joint name -> shaper kind, spelled as `slew compare --kind` spells it (`zv`, `zvd`,
    /// `zvdd`, `zv-conv`, `zvd-conv`, `zvdd-conv`, `ei[:VTOL]`, `ei2`, `ei3`, `um-zv`,
    /// `um-zvd`), designed for the flexible modes of `[design.system]`. A joint not listed
    /// passes its targets through unshaped.
    pub shapers: BTreeMap<String, String>,
    /// Fractional impulse delays.
    pub delay: ShapeDelay,
    /// Output rate (Hz): the stream's grid.
    pub rate_hz: f64,
    /// A tick sent later than this after its deadline is counted late (us).
    pub late_threshold_us: f64,
    /// SCHED_FIFO priority of the loop thread when permitted (0 = normal scheduler).
    pub sched_fifo_priority: i32,
}

impl Default for ShapeConfig {
    fn default() -> Self {
        ShapeConfig {
            shapers: BTreeMap::new(),
            delay: ShapeDelay::Interpolated,
            rate_hz: 500.0,
            late_threshold_us: 500.0,
            sched_fifo_priority: 0,
        }
    }
}

/// The shaper kinds `[shape] shapers` accepts.
const ACCEPTED: &str = "a shaper kind: zv, zvd, zvdd, zv-conv, zvd-conv, zvdd-conv, ei[:VTOL], \
                        ei2[:VTOL], ei3[:VTOL], um-zv, um-zvd";

impl ShapeConfig {
    /// One entry per joint of `joints.names`, in that order: its shaper kind, or `None`
    /// (passed through). Errors name the key (`shape.shapers.<joint>`) and what it accepts.
    fn kinds(
        &self,
        joints: &JointsConfig,
    ) -> Result<Vec<Option<(ShaperKind, MultiMode)>>, ConfigError> {
        for joint in self.shapers.keys() {
            ensure(
                joints.names.contains(joint),
                format!("shape.shapers.{joint}"),
                joint,
                &format!("a joint of joints.names {:?}", joints.names),
            )?;
        }
        joints
            .names
            .iter()
            .map(|joint| {
                let Some(text) = self.shapers.get(joint) else {
                    return Ok(None);
                };
                match text.parse::<CommandKind>() {
                    Ok(CommandKind::Shaper { shaper, multi }) => Ok(Some((shaper, multi))),
                    _ => Err(range(format!("shape.shapers.{joint}"), text, ACCEPTED)),
                }
            })
            .collect()
    }

    /// One entry per joint of `joints.names`, in that order: its shaper, designed for the
    /// flexible modes of `model`, or `None` (passed through). Errors name the key
    /// (`shape.shapers.<joint>`) and what it accepts.
    pub fn shapers(
        &self,
        joints: &JointsConfig,
        model: &Model,
    ) -> Result<Vec<Option<Shaper>>, ConfigError> {
        self.kinds(joints)?
            .into_iter()
            .zip(&joints.names)
            .map(|(kind, joint)| {
                let Some((shaper, multi)) = kind else {
                    return Ok(None);
                };
                shaper_for(model, shaper, multi).map(Some).map_err(|e| {
                    range(
                        format!("shape.shapers.{joint}"),
                        &self.shapers[joint],
                        &format!("a shaper the design model allows ({e})"),
                    )
                })
            })
            .collect()
    }

    /// The settings and the kinds; that the design model has modes to shape for (the shapers
    /// themselves are designed when `slew shape` starts: a joint multi-mode design is a
    /// Newton solve, too slow to repeat at every configuration load).
    pub(crate) fn check(&self, joints: &JointsConfig, model: &Model) -> Result<(), ConfigError> {
        check_rate("shape.rate_hz", self.rate_hz)?;
        check_fifo("shape.sched_fifo_priority", self.sched_fifo_priority)?;
        check_in(
            "shape.late_threshold_us",
            self.late_threshold_us,
            f64::MIN_POSITIVE,
            1e6,
            "0 < threshold <= 1e6 us",
        )?;
        let kinds = self.kinds(joints)?;
        if let Some((joint, _)) = joints.names.iter().zip(&kinds).find(|(_, k)| k.is_some()) {
            ensure(
                !flexible_modes(model).is_empty(),
                format!("shape.shapers.{joint}"),
                &self.shapers[joint],
                "a design model ([design.system]) with flexible modes to shape for",
            )?;
        }
        Ok(())
    }
}
