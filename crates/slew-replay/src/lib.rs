//! Reading, analysing, plotting, pacing and recovering MCAP recordings of slew runs.
//!
//! Any MCAP with the `ros2` profile and `cdr` messages can be read (slew's own recorder, the
//! Python `mcap` writer, rosbag2): [`read::Recording`] keeps every schema, channel and message
//! and reports in [`read::Integrity`] what a truncated file (a recorder killed by SIGKILL) lost.
//!
//! - [`info::info`]: channels, types, counts, duration, the commands on `/slew/solutions`;
//! - [`analyze::analyze`]: per move rise/settling time, residual, overshoot; setpoint timing,
//!   counts, sequence losses, latency;
//! - [`plot::plot_recording`]: SVG of setpoints and response, one panel per move;
//! - [`pacing::Schedule`]: replay deadlines (pure), [`replay::replay_to_file`]: real-time
//!   replay into a new MCAP (or a timing rehearsal);
//! - [`recover::recover`]: a valid, finished MCAP from whatever of a file can be read;
//! - [`cli`]: the `slew info|analyze|replay|recover` subcommands.
//!
//! With the feature `bus`, the module `bus` republishes a recording onto the ROS 2 bus (through
//! slew-bus's loopback-restricted DDS setup, raw CDR under the recorded type names).
//!
//! ```no_run
//! use slew_replay::{analyze::{analyze, AnalyzeOptions}, read::Recording};
//! let rec = Recording::read("run.mcap".as_ref())?;
//! let a = analyze(&rec, "run.mcap", &AnalyzeOptions::default());
//! for m in &a.moves {
//!     println!("{:?} settles (2 %) in {:?} s", m.command_id, m.settling_time_2pct_s);
//! }
//! # Ok::<(), slew_replay::ReplayError>(())
//! ```

pub mod analyze;
#[cfg(feature = "bus")]
pub mod bus;
pub mod cli;
pub mod error;
pub mod info;
pub mod msgs;
pub mod pacing;
pub mod plot;
pub mod read;
pub mod recover;
pub mod replay;

pub use error::ReplayError;
pub use plot::plot_recording;
pub use recover::recover;
