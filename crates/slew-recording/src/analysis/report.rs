//! What the analysis reports: [`Analysis`] (the JSON of `slew analyze --json`, field names
//! kept stable for other tools) and its text form.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::Serialize;

use crate::read::Integrity;

use super::metrics::Response;
use super::timing::{MoveStream, SetpointTiming, TopicStats};

/// The figures of one move. Times in s from the move's t = 0; positions in the recording's
/// units (rad for slew). The response and stream figures are flattened into the move's
/// JSON object.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MoveReport {
    pub index: usize,
    /// `"status"` or `"setpoints"`: how the move was found ([`super::moves`]).
    pub source: String,
    pub command_id: Option<String>,
    /// The method of the solution (`time_optimal`, `step`, ...).
    pub kind: Option<String>,
    /// Last playback state (`done`, `aborted`; `playing` if the recording ends first) for
    /// status moves.
    pub state: Option<String>,
    /// t = 0 (ns since the epoch) and from the recording's first message (s).
    pub start_ns: u64,
    pub start_s: f64,
    /// From t = 0 to the last joint state of the window (s).
    pub window_s: f64,
    /// Rise, settling, residual, overshoot ([`super::metrics`]).
    #[serde(flatten)]
    pub response: Response,
    /// Counts, losses, period error and latency of the move's own setpoints
    /// ([`super::timing`]).
    #[serde(flatten)]
    pub stream: MoveStream,
}

/// The whole analysis (`slew analyze --json` prints this).
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    pub file: String,
    pub integrity: Integrity,
    /// First log time (ns since the epoch).
    pub start_ns: Option<u64>,
    /// Last - first log time (s).
    pub duration_s: f64,
    pub messages: u64,
    pub topics: Vec<TopicStats>,
    pub driven_joint: Option<usize>,
    pub driven_joint_name: Option<String>,
    pub setpoints: Option<SetpointTiming>,
    pub moves: Vec<MoveReport>,
    /// Messages that failed to decode, per topic.
    pub decode_errors: BTreeMap<String, u64>,
}

/// `v · scale` with `digits` decimals, `-` for none.
fn fmt_opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map(|x| format!("{:.*}", digits, x * scale))
        .unwrap_or_else(|| "-".into())
}

impl Analysis {
    /// The move played for `command_id` that reached `done` or `aborted` (the first such).
    pub fn finished_move(&self, command_id: &str) -> Option<&MoveReport> {
        self.moves.iter().find(|m| {
            m.command_id.as_deref() == Some(command_id)
                && matches!(m.state.as_deref(), Some("done" | "aborted"))
        })
    }

    /// The human-readable report.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {} messages over {:.3} s; {}",
            self.file,
            self.messages,
            self.duration_s,
            self.integrity.describe()
        );
        if let Some(j) = self.driven_joint {
            let _ = writeln!(
                s,
                "driven joint: index {j}{}",
                self.driven_joint_name
                    .as_ref()
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            );
        }
        let _ = writeln!(
            s,
            "{:<4} {:<14} {:<13} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>11} {:>7} {:>6} {:>9}",
            "move",
            "id",
            "kind",
            "size",
            "rise[s]",
            "set2%[s]",
            "set5%[s]",
            "end[s]",
            "t_n[s]",
            "resid[%]",
            "over[%]",
            "lost",
            "no-state"
        );
        for m in &self.moves {
            let r = &m.response;
            let _ = writeln!(
                s,
                "{:<4} {:<14} {:<13} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>11} {:>7} {:>6} {:>9}",
                m.index,
                m.command_id.as_deref().unwrap_or("-"),
                m.kind.as_deref().unwrap_or(&m.source),
                fmt_opt(r.move_size, 1.0, 5),
                fmt_opt(r.rise_time_s, 1.0, 3),
                fmt_opt(r.settling_time_2pct_s, 1.0, 3),
                fmt_opt(r.settling_time_5pct_s, 1.0, 3),
                fmt_opt(r.command_end_s, 1.0, 3),
                fmt_opt(r.arrival_time_s, 1.0, 4),
                fmt_opt(r.peak_residual_pct, 1.0, 4),
                fmt_opt(r.overshoot_pct, 1.0, 2),
                m.stream
                    .setpoints_lost
                    .map(|l| l.to_string())
                    .unwrap_or_else(|| "-".into()),
                m.stream.states_missing
            );
        }
        for m in self.moves.iter().filter(|m| m.stream.state_gaps > 0) {
            let _ = writeln!(
                s,
                "move {}: the plant did not answer {} of its setpoints ({} gaps in /joint_states: \
                 the plant was down); its response figures cover only what was answered",
                m.index, m.stream.states_missing, m.stream.state_gaps
            );
        }
        if let Some(t) = &self.setpoints {
            let _ = writeln!(
                s,
                "setpoints {}: {} intervals in {} runs, period error p50 {} us, p99 {} us, max {} us; {} gaps ({} periods without a setpoint); transport: arrival period error p99 {} us, {} received late (> {:.0} us after their tick)",
                t.topic,
                t.intervals,
                t.runs,
                fmt_opt(t.period_error_us.p50, 1.0, 1),
                fmt_opt(t.period_error_us.p99, 1.0, 1),
                fmt_opt(t.period_error_us.max, 1.0, 1),
                t.gaps,
                t.gap_periods,
                fmt_opt(t.arrival_period_error_us.p99, 1.0, 1),
                t.late_ticks,
                t.late_threshold_us
            );
        }
        for t in &self.topics {
            let _ = writeln!(
                s,
                "  {:<20} {:<36} {:>7} msgs, seq missing {:>4}, latency p50 {} us, p99 {} us",
                t.topic,
                t.type_name,
                t.messages,
                t.sequence_missing,
                fmt_opt(t.latency_us.p50, 1.0, 0),
                fmt_opt(t.latency_us.p99, 1.0, 0)
            );
        }
        for (topic, n) in &self.decode_errors {
            let _ = writeln!(s, "  {topic}: {n} messages could not be decoded");
        }
        s
    }
}
