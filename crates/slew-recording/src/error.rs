//! The errors of slew-recording, one variant per failing step.

use std::path::PathBuf;

/// Everything that can go wrong reading, analysing, plotting, pacing or writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file could not be created or written.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The bytes do not start with the MCAP magic.
    #[error("not an MCAP file (bad magic): {0}")]
    NotMcap(String),
    /// The file holds no complete message at all.
    #[error("no messages could be read from {0}")]
    Empty(String),
    /// The MCAP writer (recover, replay into a file) failed.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A numeric option out of its range (`--period-ms`, `--dc-gain`).
    #[error("{option} {value} must be {expected}")]
    BadNumber {
        option: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The pacing options (`--rate`, `--start`) give no schedule.
    #[error(transparent)]
    Pacing(#[from] crate::pacing::PacingError),
    /// A topic asked for is not in the recording (`recording` names it, or says "the
    /// recording").
    #[error("topic {topic} is not in {recording}")]
    UnknownTopic { topic: String, recording: String },
    /// An option that does not go with the others (`--clock` without the bus, `--loop` into a
    /// file without `--passes`).
    #[error("{option} {conflict}")]
    Conflicting {
        option: &'static str,
        conflict: &'static str,
    },
    /// Republishing onto the bus was asked of a binary without the bus.
    #[error(
        "republishing onto the bus needs the bus (the `slew` binary); use --out FILE or --dry-run"
    )]
    NoBus,
    /// The output file is the input file.
    #[error("recover would overwrite its input {}; give another output", path.display())]
    SameInputAndOutput { path: PathBuf },
    /// A topic of a type the plot does not draw.
    #[error("cannot plot {topic} of type {ty:?} (Float64MultiArray setpoints or JointState only)")]
    NotPlottable { topic: String, ty: String },
    /// Nothing to plot on the setpoint and joint state topics.
    #[error("{recording} holds neither setpoints on {commands} nor joint states on {states}")]
    NothingToPlot {
        recording: String,
        commands: String,
        states: String,
    },
    /// A channel whose schema name is not a ROS 2 `pkg/msg/Type` (cannot be republished).
    #[error("{topic}: type {ty:?} is not pkg/msg/Type")]
    NotRosType { topic: String, ty: String },
    /// The bus configuration of a republish did not load (its error names the key).
    #[error("{0}")]
    BusConfig(Box<dyn std::error::Error + Send + Sync>),
    /// The bus (DDS participant, topics, publishers) failed.
    #[error("bus: {0}")]
    Bus(String),
    /// `--wait-matching-subscriptions`: a topic did not reach the readers asked for in time.
    #[error(
        "{topic} has {matched} matched subscription(s) after {waited_s} s, waiting for {wanted} \
         (--wait-matching-subscriptions); nothing was replayed"
    )]
    NoSubscribers {
        topic: String,
        matched: usize,
        wanted: usize,
        waited_s: f64,
    },
    /// The plot could not be drawn.
    #[error("cannot draw the plot: {0}")]
    Plot(String),
}

impl ReplayError {
    /// A stable machine-readable kind, used in `{"error":{"kind","message"}}`.
    pub fn kind(&self) -> &'static str {
        match self {
            ReplayError::Read { .. } => "read",
            ReplayError::Write { .. } => "write",
            ReplayError::NotMcap(_) => "not_mcap",
            ReplayError::Empty(_) => "empty",
            ReplayError::Mcap(_) => "mcap",
            ReplayError::BadNumber { .. }
            | ReplayError::Pacing(_)
            | ReplayError::UnknownTopic { .. }
            | ReplayError::Conflicting { .. }
            | ReplayError::NoBus
            | ReplayError::SameInputAndOutput { .. }
            | ReplayError::NotPlottable { .. }
            | ReplayError::NothingToPlot { .. }
            | ReplayError::NotRosType { .. }
            | ReplayError::BusConfig(_) => "bad_option",
            ReplayError::Bus(_) => "bus",
            ReplayError::NoSubscribers { .. } => "no_subscribers",
            ReplayError::Plot(_) => "plot",
        }
    }

    /// Whether the error is the user's input (exit code 2) rather than a failure to write.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            ReplayError::Write { .. }
                | ReplayError::Plot(_)
                | ReplayError::Mcap(_)
                | ReplayError::Bus(_)
                | ReplayError::NoSubscribers { .. }
        )
    }
}
