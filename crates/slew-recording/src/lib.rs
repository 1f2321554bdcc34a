//! MCAP recordings of slew runs: writing, reading, analysing, plotting, pacing and recovering.
//!
//! Any MCAP with the `ros2` profile and `cdr` messages can be read (slew's own recorder, the
//! Python `mcap` writer, rosbag2): [`read::Recording`] keeps every schema, channel and message
//! and reports in [`read::Integrity`] what a truncated file (a recorder killed by SIGKILL) lost.
//!
//! - [`info::info`]: channels, types, counts, duration, the commands on `/slew/solutions`;
//! - [`analysis::analyze`]: the one analysis of recordings (per move rise/settling time,
//!   residual, overshoot; setpoint timing, counts, losses, latency), also behind `slew demo`'s
//!   table and `bench-bus`;
//! - [`stats::percentile`]: the one percentile (nearest rank); [`timestamp`]: the one date
//!   formatting;
//! - [`plot::plot_recording`]: SVG of setpoints and response, one panel per move;
//! - [`pacing::Schedule`]: replay deadlines (pure), [`replay::replay_to_file`]: real-time
//!   replay into a new MCAP (or a timing rehearsal);
//! - [`recover::recover`]: a valid, finished MCAP from whatever of a file can be read;
//! - [`cli`]: the `slew info|analyze|replay|recover` subcommands.
//!
//! - [`writer`]: the MCAP writer of slew's recorder (rosbag2 conventions).
//!
//! This crate has no DDS dependency: the bus crate (`slew-bus`) records with [`writer`] and
//! republishes recordings onto the bus through [`cli::BusTarget`].
//!
//! ```no_run
//! use slew_recording::{analysis::{analyze, AnalyzeOptions}, read::Recording};
//! let rec = Recording::read("run.mcap".as_ref())?;
//! let a = analyze(&rec, "run.mcap", &AnalyzeOptions::default());
//! for m in &a.moves {
//!     println!("{:?} settles (2 %) in {:?} s", m.command_id, m.response.settling_time_2pct_s);
//! }
//! # Ok::<(), slew_recording::ReplayError>(())
//! ```

pub mod analysis;
pub mod checks;
pub mod cli;
pub mod error;
pub mod info;
pub mod pacing;
pub mod plot;
pub mod read;
pub mod recover;
pub mod replay;
pub mod stats;
pub mod timestamp;
pub mod writer;

pub use error::ReplayError;
pub use plot::plot_recording;
pub use recover::recover;
