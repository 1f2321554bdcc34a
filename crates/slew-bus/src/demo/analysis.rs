//! The analysis of a recording of the bus: its options for a run's config
//! ([`analyze_options`]) and the analysis itself ([`analyze_recording`]), by slew-recording's
//! one analysis ([`slew_recording::analysis`]).

use std::path::Path;

use crate::config::BusConfig;
use slew_recording::analysis::{analyze, Analysis, AnalyzeOptions};
use slew_recording::read::Recording;
use slew_recording::ReplayError;

/// Errors analysing a recording of the bus.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Recording(#[from] ReplayError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("the shapers of [shape]: {0}")]
    Shaping(#[from] slew_shaping::ShapingError),
    #[error("{path}: {count} messages on {topic} could not be decoded")]
    Decode {
        path: String,
        topic: String,
        count: u64,
    },
}

/// The options of the recording analysis for a run with `cfg`: its topics, the setpoint
/// period 1 / `playback.rate_hz`, the driven joint and the DC gain of its truth model.
pub fn analyze_options(cfg: &BusConfig) -> Result<AnalyzeOptions, AnalysisError> {
    analyze_options_for(cfg, cfg.joints.driven_index()?)
}

/// [`analyze_options`] for joint `joint` (an index of `joints.names`).
pub fn analyze_options_for(cfg: &BusConfig, joint: usize) -> Result<AnalyzeOptions, AnalysisError> {
    let dc_gain = cfg.truth_model_for(joint)?.dc_gain();
    let t = &cfg.topics;
    Ok(AnalyzeOptions {
        commands_topic: t.commands.clone(),
        states_topic: t.joint_states.clone(),
        status_topic: t.status.clone(),
        solutions_topic: t.solutions.clone(),
        play_topic: t.play.clone(),
        period_s: 1.0 / cfg.playback.rate_hz,
        dc_gain,
        joint: Some(joint),
        ..Default::default()
    })
}

/// The analysis of a recording made with `cfg` (what `slew analyze` reports, with the
/// options of [`analyze_options`]); a message that does not decode is an error.
pub fn analyze_recording(path: &Path, cfg: &BusConfig) -> Result<Analysis, AnalysisError> {
    analyze_recording_for(path, cfg, cfg.joints.driven_index()?)
}

/// [`analyze_recording`] of joint `joint`'s moves.
pub fn analyze_recording_for(
    path: &Path,
    cfg: &BusConfig,
    joint: usize,
) -> Result<Analysis, AnalysisError> {
    let rec = Recording::read(path)?;
    let a = analyze(
        &rec,
        &path.display().to_string(),
        &analyze_options_for(cfg, joint)?,
    );
    if let Some((topic, &count)) = a.decode_errors.iter().next() {
        return Err(AnalysisError::Decode {
            path: a.file.clone(),
            topic: topic.clone(),
            count,
        });
    }
    Ok(a)
}
