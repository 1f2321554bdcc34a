//! The one analysis of slew recordings: per-move response figures, setpoint timing, counts,
//! losses and latency. `slew analyze [--json]`, `slew plot RECORDING`, `slew demo`'s table and
//! `slew bench-bus` all read their figures from [`analyze`].
//!
//! Each figure is defined once, in the module that computes it:
//! - [`samples`]: decoding the topics into samples, and the time base (event time = the time
//!   the data belong to: a setpoint's MCAP `publish_time` = its DDS source timestamp = its
//!   tick, a joint state's `header.stamp`; `log_time` where there is none), so that states
//!   and setpoints are aligned by their stamps, whatever the transport did;
//! - [`moves`]: the moves (from `/slew/status`, else from setpoint changes), their t = 0, their
//!   window [t = 0, next t = 0) and their own setpoints [t = 0 - period/2, last status];
//! - [`metrics`]: initial position, target, rise time, settling time (2 %, 5 %), command end,
//!   peak residual after t_n + one period, overshoot;
//! - [`timing`]: setpoint stream gaps, and (transport timing, on log times) period error and
//!   lateness; per-topic sequence continuity and one-hop latency; per move ticks
//!   sent/late/skipped, setpoints lost, period error and end-to-end latency (playback ->
//!   plant -> recorder);
//! - [`report`]: the JSON and text output.
//!
//! Percentiles are nearest rank ([`crate::stats::percentile`]).

pub mod metrics;
pub mod moves;
pub mod report;
pub mod samples;
pub mod timing;

pub use metrics::Response;
pub use moves::MoveSpan;
pub use report::{Analysis, MoveReport};
pub use samples::{decode, joint_series, pick_joint, recorded_solutions, Decoded, Series, Stamp};
pub use timing::{MoveStream, SetpointTiming, TopicStats};

use crate::read::Recording;
use moves::{find_moves, Moves};

/// Topics and thresholds of the analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyzeOptions {
    pub commands_topic: String,
    pub states_topic: String,
    pub status_topic: String,
    pub solutions_topic: String,
    /// Plays (which command each joint of a move of several joints played).
    pub play_topic: String,
    /// Nominal setpoint period (s).
    pub period_s: f64,
    /// Steady-state gain from setpoint to measured position.
    pub dc_gain: f64,
    /// Setpoint-detected moves: a constant setpoint for this long ends a move (s).
    pub quiet_s: f64,
    /// A tick later than this after its deadline is late (s).
    pub late_s: f64,
    /// An interval longer than this is a pause between runs, not a gap (s).
    pub pause_s: f64,
    /// Index of the driven joint; `None` picks the setpoint element that moves most.
    pub joint: Option<usize>,
}

impl Default for AnalyzeOptions {
    fn default() -> Self {
        AnalyzeOptions {
            commands_topic: "/gimbal/commands".into(),
            states_topic: "/joint_states".into(),
            status_topic: "/slew/status".into(),
            solutions_topic: "/slew/solutions".into(),
            play_topic: "/slew/play".into(),
            period_s: 0.002,
            dc_gain: 1.0,
            quiet_s: 0.5,
            late_s: 0.0005,
            pause_s: 0.05,
            joint: None,
        }
    }
}

fn move_report(
    index: usize,
    span: &MoveSpan,
    m: &Moves,
    d: &Decoded,
    o: &AnalyzeOptions,
    rec_start: u64,
) -> MoveReport {
    let (sp, ys) = (&m.setpoints, &m.positions);
    let st = span.status.as_ref();
    // a play that did not move this joint (a one-joint Play analysed on another joint) has no
    // command here: its figures are the held setpoint's
    // (from the setpoint before its own: a step changes at its tick 0)
    let own = span.own_setpoints(sp, o.period_s);
    let moved = sp.v[own.start.saturating_sub(1)..own.end]
        .windows(2)
        .any(|w| moves::changed(w[0], w[1]));
    let sol = st
        .and_then(|s| d.solution_for(&s.command_id, m.joint))
        .filter(|_| moved);
    let y_rng = ys.range(span.start, span.end);
    let t_last = ys.t_ns[y_rng].last().copied().unwrap_or(span.start);
    MoveReport {
        index,
        source: if st.is_some() { "status" } else { "setpoints" }.into(),
        command_id: st.map(|s| s.command_id.clone()),
        kind: sol.map(|x| x.method.clone()),
        state: st.map(|s| slew_msgs::PlaybackStatus::state_name(s.state).into()),
        start_ns: span.start,
        start_s: span.start.saturating_sub(rec_start) as f64 / 1e9,
        window_s: t_last.saturating_sub(span.start) as f64 / 1e9,
        response: metrics::response(span, sp, ys, sol, o),
        stream: timing::move_stream(span, sp, ys, o),
    }
}

/// Analyse a recording (`file` is only echoed in the report).
pub fn analyze(rec: &Recording, file: &str, o: &AnalyzeOptions) -> Analysis {
    let d = decode(rec, o);
    let m = find_moves(&d, o);
    let span = rec.time_span();
    let rec_start = span.map(|s| s.0).unwrap_or(0);
    let reports = m
        .spans
        .iter()
        .enumerate()
        .map(|(i, s)| move_report(i, s, &m, &d, o, rec_start))
        .collect();
    let sp_times: Vec<u64> = d.setpoint_arrays.iter().map(|p| p.0.t_ns).collect();
    let sp_logs: Vec<u64> = d.setpoint_arrays.iter().map(|p| p.0.log_ns).collect();
    Analysis {
        file: file.to_string(),
        integrity: rec.integrity.clone(),
        start_ns: span.map(|s| s.0),
        duration_s: span.map(|(a, b)| (b - a) as f64 / 1e9).unwrap_or(0.0),
        messages: rec.messages.len() as u64,
        topics: timing::topic_stats(rec),
        driven_joint: m.joint,
        driven_joint_name: m.joint.and_then(|j| d.joint_names.get(j).cloned()),
        setpoints: (!sp_times.is_empty())
            .then(|| timing::setpoint_timing(&sp_times, &sp_logs, &m.spans, o)),
        moves: reports,
        decode_errors: d.decode_errors,
    }
}

/// One analysis per driven joint ([`samples::moving_joints`]: every joint whose setpoints
/// change), each as [`analyze`] with that joint; the one analysis of [`analyze`] (its own pick)
/// when no joint moves.
pub fn analyze_joints(rec: &Recording, file: &str, o: &AnalyzeOptions) -> Vec<Analysis> {
    let joints = samples::moving_joints(&decode(rec, o));
    if joints.is_empty() {
        return vec![analyze(rec, file, o)];
    }
    joints
        .into_iter()
        .map(|j| {
            let oj = AnalyzeOptions {
                joint: Some(j),
                ..o.clone()
            };
            analyze(rec, file, &oj)
        })
        .collect()
}

/// The plotting view of a recording: per move (t = 0, window end), and the driven joint's
/// setpoints and positions.
pub fn plot_data(rec: &Recording, o: &AnalyzeOptions) -> (Vec<(u64, u64)>, Series, Series) {
    let m = find_moves(&decode(rec, o), o);
    (
        m.spans.iter().map(|s| (s.start, s.end)).collect(),
        m.setpoints,
        m.positions,
    )
}
