//! The settings of a tune ([`TuneOptions`]) and when it plays the excitation ([`Excite`]).

use serde::Serialize;

use slew_design::CommandKind;

/// When to play the excitation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Excite {
    /// Only when the fit of the first move is poor.
    Auto,
    /// Always, and identify from both moves.
    Always,
    /// Never.
    Never,
}

/// Settings of a tune.
#[derive(Clone, Debug)]
pub struct TuneOptions {
    /// The command of the design model played first.
    pub kind: CommandKind,
    pub excite: Excite,
    pub excitation: CommandKind,
    /// Each move is held this long after its command ends (s).
    pub hold_s: f64,
    /// Rest between the last identification move's end and the redesigned move (s).
    pub rest_s: f64,
    /// The recommendation's tolerance (% of the move).
    pub max_residual_percent: f64,
    /// Monte-Carlo draws of the recommendation, and their seed.
    pub samples: usize,
    pub seed: u64,
}

impl Default for TuneOptions {
    fn default() -> Self {
        TuneOptions {
            kind: CommandKind::TimeOptimal,
            excite: Excite::Auto,
            excitation: "excite:chirp".parse().unwrap_or(CommandKind::TimeOptimal),
            hold_s: 6.0,
            rest_s: 8.0,
            max_residual_percent: 5.0,
            samples: 200,
            seed: 1,
        }
    }
}
