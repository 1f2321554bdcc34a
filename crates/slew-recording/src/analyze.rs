//! `analyze`: per-move response figures, setpoint timing, counts, losses and latency.
//!
//! # Moves
//! A move is a `/slew/status` play (statuses with a start time: t = 0 at its tick 0, id and
//! kind from `/slew/solutions`, state and counts from its last status: `done`, `aborted`, or
//! `playing` when the recording ends first), or, when the recording holds no such status, a run of setpoint changes on the driven joint of `/gimbal/commands` (a new move
//! starts when the setpoint changes after having been constant for `quiet_s`; t = 0 at the
//! first changed setpoint). A move's window ends where the next one starts (or at the last
//! joint state). Times of messages are their MCAP `publish_time` (the DDS source timestamp),
//! or `log_time` when the writer left `publish_time` at 0.
//!
//! With y0 the measured position at t = 0, u_prev the setpoint before the move and u_f the
//! last setpoint in the window, the target is `y0 + dc_gain du` (the plant at rest before the
//! move) with `du` = the recorded solution's `final_value` (slew's commands are relative to
//! the setpoint at their start), else `u_f - u_prev`; the move size is `dy = target - y0`. Then, on the measured positions y(t)
//! of `/joint_states` (the driven joint's index in `position`):
//! - rise time: t90 - t10, the first times (linearly interpolated between samples) at which
//!   (y - y0) / dy reaches 0.1 and 0.9;
//! - settling time to b (2 % and 5 %): the time of the first sample from which every later
//!   sample in the window has |y - target| <= b |dy| (null if the last sample is outside);
//! - command end: the time of the last setpoint change in the window (when the setpoint
//!   reaches u_f); arrival time: t_n of the recorded solution;
//! - peak residual: max |y - target| over samples at t >= t_n + one period (t_n = the
//!   solution's arrival time, else the command end; the plant publishes its response to a
//!   setpoint one tick later), absolute and in % of |dy|;
//! - overshoot: max(0, max (y - target) sign(dy)) / |dy| in %.
//!
//! # Timing
//! Setpoint intervals (consecutive `/gimbal/commands` publish times) are grouped into runs,
//! split at move starts and at pauses longer than `pause_s`; in a run, the error of an interval
//! is |interval - period|, a gap is an interval > 1.5 periods (its missing ticks =
//! round(interval / period) - 1), and a tick is late when it is more than `late_s` after its
//! deadline `run start + k period` (k = the nearest whole number of periods since the run's
//! first tick, so lateness is relative to that first tick and can be negative). Latency is `log_time - publish_time` per topic.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::read::{event_time, Integrity, Recording};
use slew_msgs::{cdr, Float64MultiArray, JointState, PlaybackStatus, Solution};

/// Topics and thresholds of the analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct AnalyzeOptions {
    pub commands_topic: String,
    pub states_topic: String,
    pub status_topic: String,
    pub solutions_topic: String,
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
            period_s: 0.002,
            dc_gain: 1.0,
            quiet_s: 0.5,
            late_s: 0.0005,
            pause_s: 0.05,
            joint: None,
        }
    }
}

/// p50 / p99 / max of a sample (null fields when empty).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Quantiles {
    pub n: usize,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

/// Nearest-rank percentile of sorted data.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    Some(sorted[rank.clamp(1, sorted.len()) - 1])
}

impl Quantiles {
    pub fn of(mut v: Vec<f64>) -> Quantiles {
        v.retain(|x| x.is_finite());
        v.sort_by(f64::total_cmp);
        Quantiles {
            n: v.len(),
            p50: percentile(&v, 50.0),
            p99: percentile(&v, 99.0),
            max: v.last().copied(),
        }
    }
}

/// Per-topic counts, sequence continuity and latency.
#[derive(Clone, Debug, Serialize)]
pub struct TopicStats {
    pub topic: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub messages: u64,
    /// Sequence numbers missing between consecutive recorded messages (0 when the writer
    /// left sequences at 0).
    pub sequence_missing: u64,
    /// Consecutive messages whose sequence did not increase.
    pub sequence_out_of_order: u64,
    /// log_time - publish_time (us), over messages with a publish time.
    pub latency_us: Quantiles,
}

/// Setpoint stream timing.
#[derive(Clone, Debug, Serialize)]
pub struct SetpointTiming {
    pub topic: String,
    pub nominal_period_us: f64,
    pub runs: usize,
    pub intervals: usize,
    /// |interval - period| (us).
    pub period_error_us: Quantiles,
    pub gaps: u64,
    pub gap_periods: u64,
    pub late_ticks: u64,
    pub late_threshold_us: f64,
    /// Lateness after the absolute deadline (us; negative = early).
    pub lateness_us: Quantiles,
}

/// The figures of one move. Times in s from the move's t = 0; positions in the recording's
/// units (rad for slew).
#[derive(Clone, Debug, Default, Serialize)]
pub struct MoveReport {
    pub index: usize,
    /// `"status"` or `"setpoints"`.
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
    /// Length of the analysed window (s).
    pub window_s: f64,
    pub initial_position: Option<f64>,
    pub target: Option<f64>,
    pub move_size: Option<f64>,
    pub t10_s: Option<f64>,
    pub t90_s: Option<f64>,
    pub rise_time_s: Option<f64>,
    pub settling_time_2pct_s: Option<f64>,
    pub settling_time_5pct_s: Option<f64>,
    /// Last setpoint change (s).
    pub command_end_s: Option<f64>,
    /// t_n of the recorded solution (s).
    pub arrival_time_s: Option<f64>,
    pub peak_residual: Option<f64>,
    pub peak_residual_pct: Option<f64>,
    pub overshoot_pct: Option<f64>,
    /// Setpoints recorded in the move.
    pub setpoints_recorded: u64,
    /// Ticks playback reports sent (status moves).
    pub ticks_sent: Option<u64>,
    pub ticks_late_reported: Option<u64>,
    /// ticks_sent - setpoints_recorded.
    pub setpoints_lost: Option<i64>,
    pub states_recorded: u64,
}

/// The whole analysis (`slew analyze --json` prints this).
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    pub file: String,
    pub integrity: Integrity,
    pub start_ns: Option<u64>,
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

/// A time series of one joint.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub t_ns: Vec<u64>,
    pub v: Vec<f64>,
}

impl Series {
    fn sorted(mut pts: Vec<(u64, f64)>) -> Series {
        pts.sort_by_key(|p| p.0);
        Series {
            t_ns: pts.iter().map(|p| p.0).collect(),
            v: pts.iter().map(|p| p.1).collect(),
        }
    }

    /// Indices with `a <= t < b`.
    fn range(&self, a: u64, b: u64) -> std::ops::Range<usize> {
        self.t_ns.partition_point(|&t| t < a)..self.t_ns.partition_point(|&t| t < b)
    }
}

/// Decoded inputs of the analysis.
#[derive(Clone, Debug, Default)]
pub struct Decoded {
    /// All setpoint arrays: (time, data).
    pub setpoint_arrays: Vec<(u64, Vec<f64>)>,
    /// All joint states: (time, positions).
    pub state_arrays: Vec<(u64, Vec<f64>)>,
    pub joint_names: Vec<String>,
    pub statuses: Vec<PlaybackStatus>,
    pub solutions: BTreeMap<String, Solution>,
    pub decode_errors: BTreeMap<String, u64>,
}

/// Decode the slew topics of a recording.
pub fn decode(rec: &Recording, o: &AnalyzeOptions) -> Decoded {
    let mut d = Decoded::default();
    let mut errors: BTreeMap<String, u64> = BTreeMap::new();
    for m in rec.topic_messages(&o.commands_topic) {
        match cdr::decode::<Float64MultiArray>(&m.data) {
            Ok(v) => d.setpoint_arrays.push((event_time(m), v.data)),
            Err(_) => *errors.entry(o.commands_topic.clone()).or_default() += 1,
        }
    }
    for m in rec.topic_messages(&o.states_topic) {
        match cdr::decode::<JointState>(&m.data) {
            Ok(v) => {
                if d.joint_names.is_empty() {
                    d.joint_names = v.name.clone();
                }
                d.state_arrays.push((event_time(m), v.position));
            }
            Err(_) => *errors.entry(o.states_topic.clone()).or_default() += 1,
        }
    }
    for m in rec.topic_messages(&o.status_topic) {
        match cdr::decode::<PlaybackStatus>(&m.data) {
            Ok(v) => d.statuses.push(v),
            Err(_) => *errors.entry(o.status_topic.clone()).or_default() += 1,
        }
    }
    for m in rec.topic_messages(&o.solutions_topic) {
        match cdr::decode::<Solution>(&m.data) {
            Ok(v) => {
                d.solutions.insert(v.command_id.clone(), v);
            }
            Err(_) => *errors.entry(o.solutions_topic.clone()).or_default() += 1,
        }
    }
    d.setpoint_arrays.sort_by_key(|p| p.0);
    d.state_arrays.sort_by_key(|p| p.0);
    d.decode_errors = errors;
    d
}

fn pick_joint(d: &Decoded, o: &AnalyzeOptions) -> Option<usize> {
    if let Some(j) = o.joint {
        return Some(j);
    }
    let arrays = if d.setpoint_arrays.is_empty() {
        &d.state_arrays
    } else {
        &d.setpoint_arrays
    };
    let width = arrays.iter().map(|a| a.1.len()).max()?;
    (0..width).max_by(|&a, &b| {
        let range = |j: usize| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for (_, v) in arrays {
                if let Some(x) = v.get(j).filter(|x| x.is_finite()) {
                    lo = lo.min(*x);
                    hi = hi.max(*x);
                }
            }
            if hi >= lo {
                hi - lo
            } else {
                -1.0
            }
        };
        // ties go to the lowest index
        range(a).total_cmp(&range(b)).then(b.cmp(&a))
    })
}

fn column(arrays: &[(u64, Vec<f64>)], j: usize) -> Series {
    Series::sorted(
        arrays
            .iter()
            .filter_map(|(t, v)| v.get(j).map(|x| (*t, *x)))
            .collect(),
    )
}

/// The driven joint's setpoints and measured positions.
pub fn joint_series(d: &Decoded, joint: usize) -> (Series, Series) {
    (
        column(&d.setpoint_arrays, joint),
        column(&d.state_arrays, joint),
    )
}

/// One move's t = 0, window end and what the status says about it.
#[derive(Clone, Debug)]
struct MoveSpan {
    start: u64,
    end: u64,
    /// Status: id, state, ticks sent/late, status stamp.
    status: Option<(String, u8, u64, u64, u64)>,
}

fn status_moves(d: &Decoded) -> Vec<MoveSpan> {
    // every play that started (a start time is set), with its last status: `done` or
    // `aborted`, or still `playing` when the recording ends first (a truncated file)
    let mut by_key: BTreeMap<(u64, String), &PlaybackStatus> = BTreeMap::new();
    for s in &d.statuses {
        if !s.start_time.is_zero() && s.state != PlaybackStatus::STATE_IDLE {
            let key = (s.start_time.to_nanos(), s.command_id.clone());
            let keep = by_key.get(&key).is_some_and(|old| {
                old.state != PlaybackStatus::STATE_PLAYING
                    && s.state == PlaybackStatus::STATE_PLAYING
            });
            if !keep {
                by_key.insert(key, s);
            }
        }
    }
    by_key
        .into_iter()
        .map(|((start, id), s)| MoveSpan {
            start,
            end: u64::MAX,
            status: Some((id, s.state, s.ticks_sent, s.ticks_late, s.stamp.to_nanos())),
        })
        .collect()
}

fn changed(a: f64, b: f64) -> bool {
    (a - b).abs() > 1e-12 * a.abs().max(b.abs()).max(1.0)
}

fn setpoint_moves(sp: &Series, quiet_ns: u64) -> Vec<MoveSpan> {
    let mut out = Vec::new();
    let mut last_change: Option<u64> = None;
    for i in 1..sp.v.len() {
        if changed(sp.v[i], sp.v[i - 1]) {
            let t = sp.t_ns[i];
            if last_change.is_none_or(|l| t - l > quiet_ns) {
                out.push(MoveSpan {
                    start: t,
                    end: u64::MAX,
                    status: None,
                });
            }
            last_change = Some(t);
        }
    }
    out
}

/// `a - b` in seconds, exact for epoch nanoseconds.
fn secs(a: u64, b: u64) -> f64 {
    (i128::from(a) - i128::from(b)) as f64 / 1e9
}

fn crossing(t: &[u64], r: &[f64], level: f64, start: u64) -> Option<f64> {
    for i in 0..r.len() {
        if r[i] >= level {
            let ti = secs(t[i], start);
            if i == 0 || r[i] == r[i - 1] {
                return Some(ti);
            }
            let tp = secs(t[i - 1], start);
            let f = (level - r[i - 1]) / (r[i] - r[i - 1]);
            return Some(tp + f.clamp(0.0, 1.0) * (ti - tp));
        }
    }
    None
}

fn settling(t: &[u64], y: &[f64], target: f64, band: f64, start: u64) -> Option<f64> {
    match (0..y.len()).rev().find(|&i| (y[i] - target).abs() > band) {
        None => t.first().map(|&t0| (t0.max(start) - start) as f64 / 1e9),
        Some(i) if i + 1 < y.len() => Some((t[i + 1] - start) as f64 / 1e9),
        Some(_) => None,
    }
}

fn move_report(
    index: usize,
    span: &MoveSpan,
    sp: &Series,
    ys: &Series,
    d: &Decoded,
    o: &AnalyzeOptions,
    rec_start: u64,
) -> MoveReport {
    let half = (o.period_s * 0.5e9) as u64;
    let s = span.start;
    let e = span.end;
    let mut r = MoveReport {
        index,
        source: if span.status.is_some() {
            "status"
        } else {
            "setpoints"
        }
        .into(),
        start_ns: s,
        start_s: (s.saturating_sub(rec_start)) as f64 / 1e9,
        ..Default::default()
    };
    let sol = span
        .status
        .as_ref()
        .and_then(|(id, ..)| d.solutions.get(id));
    if let Some((id, state, sent, late, stamp)) = &span.status {
        r.command_id = Some(id.clone());
        r.state = Some(PlaybackStatus::state_name(*state).into());
        r.ticks_sent = Some(*sent);
        r.ticks_late_reported = Some(*late);
        let rng = sp.range(s.saturating_sub(half), stamp.saturating_add(1));
        r.setpoints_recorded = rng.len() as u64;
        r.setpoints_lost = Some(*sent as i64 - rng.len() as i64);
    }
    r.kind = sol.map(|x| x.method.clone());
    r.arrival_time_s = sol.map(|x| x.arrival_time);
    let sp_rng = sp.range(s.saturating_sub(half), e);
    if span.status.is_none() {
        r.setpoints_recorded = sp_rng.len() as u64;
    }
    let y_rng = ys.range(s, e);
    r.states_recorded = y_rng.len() as u64;
    let t_last = ys.t_ns[y_rng.clone()].last().copied().unwrap_or(s);
    r.window_s = (t_last.saturating_sub(s)) as f64 / 1e9;
    // command end: last change of the setpoint inside the window
    let sps = &sp.v[sp_rng.clone()];
    let spt = &sp.t_ns[sp_rng.clone()];
    let prev_u = sp.v[..sp_rng.start].last().copied();
    let mut end_idx = None;
    for i in 0..sps.len() {
        let before = if i == 0 { prev_u } else { Some(sps[i - 1]) };
        if before.is_none_or(|b| changed(sps[i], b)) {
            end_idx = Some(i);
        }
    }
    r.command_end_s = end_idx.map(|i| secs(spt[i], s));
    let y = &ys.v[y_rng.clone()];
    let yt = &ys.t_ns[y_rng.clone()];
    let y0 = ys.v[..y_rng.start].last().copied().or(y.first().copied());
    let (Some(y0), Some(&u_f)) = (y0, sps.last()) else {
        return r;
    };
    let u_prev = prev_u.unwrap_or(y0 / o.dc_gain);
    // the command's own final value when the solution is known (a tail may still be decaying
    // in the last recorded setpoint), else the last setpoint
    let du = sol.map_or(u_f - u_prev, |x| x.final_value);
    let target = y0 + o.dc_gain * du;
    let dy = target - y0;
    r.initial_position = Some(y0);
    r.target = Some(target);
    r.move_size = Some(dy);
    if !dy.is_finite() || dy.abs() <= 1e-12 || y.is_empty() {
        return r;
    }
    let norm: Vec<f64> = y.iter().map(|v| (v - y0) / dy).collect();
    r.t10_s = crossing(yt, &norm, 0.1, s);
    r.t90_s = crossing(yt, &norm, 0.9, s);
    r.rise_time_s = match (r.t10_s, r.t90_s) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    r.settling_time_2pct_s = settling(yt, y, target, 0.02 * dy.abs(), s);
    r.settling_time_5pct_s = settling(yt, y, target, 0.05 * dy.abs(), s);
    if let Some(t_end) = r.arrival_time_s.or(r.command_end_s) {
        let from = s + ((t_end.max(0.0) + o.period_s) * 1e9).round() as u64;
        let peak = yt
            .iter()
            .zip(y)
            .filter(|(t, _)| **t >= from)
            .map(|(_, v)| (v - target).abs())
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        r.peak_residual = peak;
        r.peak_residual_pct = peak.map(|p| 100.0 * p / dy.abs());
    }
    let over = y
        .iter()
        .map(|v| (v - target) * dy.signum())
        .fold(0.0_f64, f64::max);
    r.overshoot_pct = Some(100.0 * over / dy.abs());
    r
}

fn setpoint_timing(sp_times: &[u64], moves: &[MoveSpan], o: &AnalyzeOptions) -> SetpointTiming {
    let dt = o.period_s * 1e9;
    let pause = (o.pause_s * 1e9) as u64;
    let starts: Vec<u64> = moves.iter().map(|m| m.start).collect();
    let half = (dt / 2.0) as u64;
    let mut errors = Vec::new();
    let mut lateness = Vec::new();
    let (mut gaps, mut missing, mut late, mut runs) = (0u64, 0u64, 0u64, 0usize);
    let mut run_start: Option<u64> = None;
    for i in 0..sp_times.len() {
        let t = sp_times[i];
        let new_run = match (i.checked_sub(1).map(|p| sp_times[p]), run_start) {
            (Some(prev), Some(_)) => {
                t - prev > pause
                    || starts
                        .iter()
                        .any(|&s| prev < s.saturating_sub(half) && t + half >= s)
            }
            _ => true,
        };
        if new_run {
            runs += 1;
            run_start = Some(t);
            lateness.push(0.0);
            continue;
        }
        let prev = sp_times[i - 1];
        let d = (t - prev) as f64;
        errors.push((d - dt).abs() / 1e3);
        if d > 1.5 * dt {
            gaps += 1;
            missing += ((d / dt).round() as u64).saturating_sub(1);
        }
        let rs = run_start.unwrap_or(t);
        let k = ((t - rs) as f64 / dt).round();
        let lat = (t - rs) as f64 - k * dt;
        lateness.push(lat / 1e3);
        if lat > o.late_s * 1e9 {
            late += 1;
        }
    }
    SetpointTiming {
        topic: o.commands_topic.clone(),
        nominal_period_us: dt / 1e3,
        runs,
        intervals: errors.len(),
        period_error_us: Quantiles::of(errors),
        gaps,
        gap_periods: missing,
        late_ticks: late,
        late_threshold_us: o.late_s * 1e6,
        lateness_us: Quantiles::of(lateness),
    }
}

fn topic_stats(rec: &Recording) -> Vec<TopicStats> {
    rec.channels
        .values()
        .map(|c| {
            let ms: Vec<_> = rec
                .messages
                .iter()
                .filter(|m| m.channel_id == c.id)
                .collect();
            let (mut missing, mut ooo) = (0u64, 0u64);
            if ms.iter().any(|m| m.sequence != 0) {
                for w in ms.windows(2) {
                    let (a, b) = (w[0].sequence, w[1].sequence);
                    if b > a {
                        missing += u64::from(b - a - 1);
                    } else {
                        ooo += 1;
                    }
                }
            }
            let lat: Vec<f64> = ms
                .iter()
                .filter(|m| m.publish_time != 0)
                .map(|m| (i128::from(m.log_time) - i128::from(m.publish_time)) as f64 / 1e3)
                .collect();
            TopicStats {
                topic: c.topic.clone(),
                type_name: rec.type_of(c.id).to_string(),
                messages: ms.len() as u64,
                sequence_missing: missing,
                sequence_out_of_order: ooo,
                latency_us: Quantiles::of(lat),
            }
        })
        .collect()
}

/// The moves (t = 0 and window end) of a decoded recording, and the driven joint's series.
fn spans(d: &Decoded, o: &AnalyzeOptions) -> (Option<usize>, Series, Series, Vec<MoveSpan>) {
    let Some(j) = pick_joint(d, o) else {
        return (None, Series::default(), Series::default(), Vec::new());
    };
    let (sp, ys) = joint_series(d, j);
    let mut moves = status_moves(d);
    if moves.is_empty() {
        moves = setpoint_moves(&sp, (o.quiet_s * 1e9) as u64);
    }
    let last = ys
        .t_ns
        .last()
        .copied()
        .max(sp.t_ns.last().copied())
        .unwrap_or(0);
    for i in 0..moves.len() {
        moves[i].end = moves
            .get(i + 1)
            .map(|n| n.start)
            .unwrap_or(last.saturating_add(1));
    }
    (Some(j), sp, ys, moves)
}

/// Analyse a recording.
pub fn analyze(rec: &Recording, file: &str, o: &AnalyzeOptions) -> Analysis {
    let d = decode(rec, o);
    let (joint, sp, ys, moves) = spans(&d, o);
    let span = rec.time_span();
    let rec_start = span.map(|s| s.0).unwrap_or(0);
    let reports = moves
        .iter()
        .enumerate()
        .map(|(i, m)| move_report(i, m, &sp, &ys, &d, o, rec_start))
        .collect();
    let sp_times: Vec<u64> = d.setpoint_arrays.iter().map(|p| p.0).collect();
    Analysis {
        file: file.to_string(),
        integrity: rec.integrity.clone(),
        start_ns: span.map(|s| s.0),
        duration_s: span.map(|(a, b)| (b - a) as f64 / 1e9).unwrap_or(0.0),
        messages: rec.messages.len() as u64,
        topics: topic_stats(rec),
        driven_joint: joint,
        driven_joint_name: joint.and_then(|j| d.joint_names.get(j).cloned()),
        setpoints: (!sp_times.is_empty()).then(|| setpoint_timing(&sp_times, &moves, o)),
        moves: reports,
        decode_errors: d.decode_errors,
    }
}

/// The plotting view of a recording: per move, (t = 0, window end), and the joint series.
pub fn plot_data(rec: &Recording, o: &AnalyzeOptions) -> (Vec<(u64, u64)>, Series, Series) {
    let d = decode(rec, o);
    let (_, sp, ys, moves) = spans(&d, o);
    (moves.iter().map(|m| (m.start, m.end)).collect(), sp, ys)
}

fn fmt_opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map(|x| format!("{:.*}", digits, x * scale))
        .unwrap_or_else(|| "-".into())
}

impl Analysis {
    /// The human-readable report.
    pub fn to_text(&self) -> String {
        use std::fmt::Write as _;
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
            "{:<4} {:<14} {:<13} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>11} {:>7} {:>6}",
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
            "lost"
        );
        for m in &self.moves {
            let _ = writeln!(
                s,
                "{:<4} {:<14} {:<13} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>11} {:>7} {:>6}",
                m.index,
                m.command_id.as_deref().unwrap_or("-"),
                m.kind.as_deref().unwrap_or(&m.source),
                fmt_opt(m.move_size, 1.0, 5),
                fmt_opt(m.rise_time_s, 1.0, 3),
                fmt_opt(m.settling_time_2pct_s, 1.0, 3),
                fmt_opt(m.settling_time_5pct_s, 1.0, 3),
                fmt_opt(m.command_end_s, 1.0, 3),
                fmt_opt(m.arrival_time_s, 1.0, 4),
                fmt_opt(m.peak_residual_pct, 1.0, 4),
                fmt_opt(m.overshoot_pct, 1.0, 2),
                m.setpoints_lost
                    .map(|l| l.to_string())
                    .unwrap_or_else(|| "-".into())
            );
        }
        if let Some(t) = &self.setpoints {
            let _ = writeln!(
                s,
                "setpoints {}: {} intervals in {} runs, period error p50 {} us, p99 {} us, max {} us; {} gaps ({} periods without a setpoint), {} late (> {:.0} us)",
                t.topic,
                t.intervals,
                t.runs,
                fmt_opt(t.period_error_us.p50, 1.0, 1),
                fmt_opt(t.period_error_us.p99, 1.0, 1),
                fmt_opt(t.period_error_us.max, 1.0, 1),
                t.gaps,
                t.gap_periods,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), Some(50.0));
        assert_eq!(percentile(&v, 99.0), Some(99.0));
        assert_eq!(percentile(&[], 50.0), None);
        let q = Quantiles::of(vec![3.0, f64::NAN, 1.0, 2.0]);
        assert_eq!((q.n, q.p50, q.max), (3, Some(2.0), Some(3.0)));
    }

    #[test]
    fn rise_and_settling_on_a_first_order_step() {
        // y = 1 - exp(-t / tau), tau = 0.1 s, sampled every 1 ms from t = 0
        let tau = 0.1;
        let t: Vec<u64> = (0..3000u64).map(|k| k * 1_000_000).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&n| 1.0 - (-(n as f64 / 1e9) / tau).exp())
            .collect();
        let t10 = crossing(&t, &y, 0.1, 0).unwrap();
        let t90 = crossing(&t, &y, 0.9, 0).unwrap();
        assert!((t90 - t10 - tau * 9f64.ln()).abs() < 1e-4);
        let s2 = settling(&t, &y, 1.0, 0.02, 0).unwrap();
        assert!((s2 - tau * 50f64.ln()).abs() < 1.5e-3, "{s2}");
        assert_eq!(settling(&t, &y, 2.0, 0.02, 0), None);
    }

    #[test]
    fn setpoint_moves_split_on_quiet_time() {
        let mut pts = Vec::new();
        for k in 0..2000u64 {
            let t = k * 2_000_000;
            let v = match k {
                0..=99 => 0.0,
                100..=149 => 1.0 + (k % 7) as f64 * 0.01,
                150..=999 => 1.0,
                1000..=1009 => 2.0 + k as f64 * 1e-3,
                _ => 2.0,
            };
            pts.push((t, v));
        }
        let sp = Series::sorted(pts);
        let m = setpoint_moves(&sp, 500_000_000);
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].start, 100 * 2_000_000);
        assert_eq!(m[1].start, 1000 * 2_000_000);
    }

    #[test]
    fn timing_counts_gaps_and_late_ticks() {
        let mut t: Vec<u64> = (0..100u64).map(|k| 1_000_000_000 + k * 2_000_000).collect();
        t.retain(|&x| x != 1_000_000_000 + 50 * 2_000_000); // one missing tick
        t[10] += 600_000; // one late tick (0.6 ms, not a gap)
        let o = AnalyzeOptions::default();
        let s = setpoint_timing(&t, &[], &o);
        assert_eq!(s.runs, 1);
        assert_eq!(s.gaps, 1);
        assert_eq!(s.gap_periods, 1);
        assert_eq!(s.late_ticks, 1);
        assert_eq!(s.period_error_us.max, Some(2000.0));
    }
}
