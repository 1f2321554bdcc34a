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
    /// Bad options (rate, start, topics, same input and output, ...).
    #[error("{0}")]
    BadOption(String),
    /// The bus (DDS participant, topics, publishers) failed.
    #[error("bus: {0}")]
    Bus(String),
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
            ReplayError::BadOption(_) => "bad_option",
            ReplayError::Bus(_) => "bus",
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
        )
    }
}
