//! What the demo produced ([`DemoReport`]), its table ([`format_table`]) and where its plot
//! goes ([`svg_for`]).

use std::path::{Path, PathBuf};

use slew_recording::analysis::MoveReport;
use slew_recording::ReplayError;

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    pub recording: PathBuf,
    /// Per played command: its name, its move in the recording's analysis, and the
    /// simulated sampling residual (rad).
    pub rows: Vec<(String, MoveReport, f64)>,
    /// Lines under the table (the live-shaped segments: what was checked, the unshaped
    /// comparison).
    pub notes: Vec<String>,
    pub failures: Vec<(String, String)>,
    /// Moves whose tick 0 was not at the start time asked for (the Play came too late), and
    /// by how much (ns): their figures may differ from run to run.
    pub off_schedule: Vec<(String, i128)>,
    /// The SVG drawn next to the recording ([`svg_for`]), or why it was not.
    pub plot: Result<PathBuf, ReplayError>,
}

/// The demo's table (angles in millidegrees: the move is 1 deg = 1000 mdeg).
///
/// The columns up to `lost` are figures of the data: the plant's response and the command,
/// on the stamps of the recorded setpoints (their ticks) and joint states (the ticks they
/// belong to), so they do not depend on the machine's load ([`slew_recording::analysis`]).
/// The last four are transport timing: ticks the playback woke late for or skipped, and the
/// end-to-end latency (a setpoint's tick to the recorder's receipt of the state stamped with
/// it).
pub fn format_table(rep: &DemoReport) -> String {
    let mut s = String::new();
    let w = rep.rows.iter().map(|r| r.0.len()).fold(34, usize::max);
    s.push_str(&format!(
        "{:w$} {:>8} {:>8} {:>13} {:>12} {:>9} {:>6} {:>5} | {:>5} {:>5} {:>9} {:>9}\n",
        "command",
        "t_n [s]",
        "end [s]",
        "resid [mdeg]",
        "sim [mdeg]",
        "settle[s]",
        "sent",
        "lost",
        "late",
        "skip",
        "lat p50",
        "lat p99"
    ));
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    // "-": not reported (a move no Play sent has no playback counts)
    fn count<T: ToString>(x: Option<T>) -> String {
        x.map_or_else(|| "-".to_string(), |n| n.to_string())
    }
    for (name, m, sim) in &rep.rows {
        let (r, st) = (&m.response, &m.stream);
        s.push_str(&format!(
            "{:w$} {:>8.4} {:>8.4} {:>13.4} {:>12.2e} {:>9} {:>6} {:>5} | {:>5} {:>5} {:>7.0}us {:>7.0}us\n",
            name,
            nan(r.arrival_time_s),
            nan(r.command_end_s),
            nan(r.peak_residual).to_degrees() * 1e3,
            sim.to_degrees() * 1e3,
            // "-": not within 2 % by the end of the recorded window
            r.settling_time_2pct_s
                .map_or_else(|| "-".to_string(), |t| format!("{t:.3}")),
            count(st.ticks_sent),
            count(st.setpoints_lost),
            count(st.ticks_late_reported),
            count(st.ticks_skipped_reported),
            nan(st.end_to_end_latency_us.p50),
            nan(st.end_to_end_latency_us.p99)
        ));
    }
    s.push_str("resid: max |y - target| on /joint_states from t_n + 2 ms (from the recording); sim: the same\n");
    s.push_str("by offline simulation of the truth model with the 2 ms sampled command (no bus): with truth =\n");
    s.push_str("design model (config/mace.toml) it is the residual of the sampling itself. end: the last change of\n");
    s.push_str("the setpoint; settle: from t = 0 until |y - target| stays within 2 % of the move (-: not by the\nend of the window). These figures are\n");
    s.push_str("on the stamps (setpoint = its tick, joint state = the tick it belongs to): load does not change them.\n");
    s.push_str("After the bar, transport timing: late/skip as the playback reports them; lat: a setpoint's tick ->\n");
    s.push_str("recorder's receipt of the state stamped with it (nearest-rank percentiles; slew analyze reports the same).\n");
    s.push_str("A live-shaped row (no t_n): resid from its setpoint's last change; sim: the recorded stream simulated;
");
    s.push_str("its figures depend on the tick each target landed on (a live stream), the check below does not.
");
    for n in &rep.notes {
        s.push_str(n);
        s.push('\n');
    }
    for (name, late) in &rep.off_schedule {
        s.push_str(&format!(
            "OFF SCHEDULE {name}: tick 0 {:.3} ms from its requested start (the figures of this move depend on it)\n",
            *late as f64 / 1e6
        ));
    }
    for (name, why) in &rep.failures {
        s.push_str(&format!("FAILED {name}: {why}\n"));
    }
    s
}

/// The SVG next to the recording: `x.mcap` -> `x.svg`.
pub fn svg_for(out: &Path) -> PathBuf {
    out.with_extension("svg")
}
