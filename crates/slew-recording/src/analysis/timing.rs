//! Timing, counts, losses and latency: of the whole setpoint stream, of each topic, and of
//! each move's own setpoints ([`super::moves`]). Percentiles are [`crate::stats`]'s (nearest
//! rank); times are event times ([`super::samples`]: the times the data belong to, a
//! setpoint's tick and a state's stamp) unless said otherwise; `period` is the nominal
//! setpoint period (`period_s`). Counts, gaps and period errors are facts of the data (with
//! tick-stamped setpoints the period error is that of the grid: nonzero only where ticks are
//! missing); the *transport* figures (arrival period error, lateness, latency) are on log
//! times, when the recorder received the messages, and are the only figures here that depend
//! on scheduling and load.
//!
//! # Setpoint stream ([`SetpointTiming`])
//! All setpoints (every array on the setpoint topic) are split into runs at move starts (a
//! move starting within half a period of a setpoint begins a new run there) and at intervals
//! longer than `pause_s`. Within a run, for each interval d between consecutive setpoints
//! (event times) and the interval d_log between their log times:
//! - period error = |d - period|;
//! - d > 1.5 period is a gap, missing round(d / period) - 1 ticks;
//! - arrival period error = |d_log - period| (arrival jitter at the recorder);
//! - lateness of a tick = (log - t_run) - k period, k = round((t - t_run) / period): its
//!   receipt after its slot on the run's grid (t_run = the event time of the run's first tick;
//!   with tick-stamped setpoints, log - t: the tick's deadline to the recorder); the tick is
//!   late when its lateness > `late_s`.
//!
//! # Per topic ([`TopicStats`])
//! - latency = `log_time - publish_time` of each message with a publish time: one hop,
//!   publisher to recorder;
//! - sequence continuity over the topic's messages in file order ([`sequence_continuity`]).
//!
//! # Per move ([`MoveStream`])
//! - setpoints recorded = the move's own setpoints; setpoints lost = ticks sent (last status)
//!   - setpoints recorded;
//! - period error = |d - period| over the intervals between consecutive own setpoints (no run
//!   split: a lost tick shows as one interval of two periods); arrival period error the same
//!   on their log times;
//! - end-to-end latency, playback -> plant -> recorder: for each own setpoint (event time
//!   t_u), the first joint state with event time t_y >= t_u; when t_y - t_u < period, the
//!   latency is that state's log time - t_u (receipt by the recorder of the plant's answer;
//!   with slew's stamps t_y = t_u, so this is the state's log time - its stamp);
//! - sequence continuity of the own setpoints;
//! - states missing: own setpoints with no joint state in `[t_u, t_u + period)` (the plant
//!   was down: killed, restarting), and the gaps they form ([`unanswered`]).

use serde::Serialize;

use crate::read::Recording;
use crate::stats::Quantiles;

use super::moves::MoveSpan;
use super::samples::Series;
use super::AnalyzeOptions;

/// Sequence continuity of messages in order: (missing, out of order). Missing = the sum of
/// b - a - 1 over consecutive sequence numbers a, b with b > a; out of order = consecutive
/// pairs with b <= a. Both are 0 when every sequence number is 0 (the writer did not set
/// them).
pub fn sequence_continuity(seq: &[u32]) -> (u64, u64) {
    let (mut missing, mut ooo) = (0u64, 0u64);
    if seq.iter().any(|&s| s != 0) {
        for w in seq.windows(2) {
            if w[1] > w[0] {
                missing += u64::from(w[1] - w[0] - 1);
            } else {
                ooo += 1;
            }
        }
    }
    (missing, ooo)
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
    /// |log-time interval - period| (us): transport.
    pub arrival_period_error_us: Quantiles,
    pub gaps: u64,
    pub gap_periods: u64,
    pub late_ticks: u64,
    pub late_threshold_us: f64,
    /// Receipt after the tick's slot on its run's grid (us; negative = early).
    pub lateness_us: Quantiles,
}

/// The stream figures of one move's own setpoints (module doc).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct MoveStream {
    /// The move's own setpoints in the recording.
    pub setpoints_recorded: u64,
    /// Ticks playback reports sent (status moves).
    pub ticks_sent: Option<u64>,
    /// Ticks the playback reports late, skipped, failed (status moves).
    pub ticks_late_reported: Option<u64>,
    pub ticks_skipped_reported: Option<u64>,
    pub ticks_failed_reported: Option<u64>,
    /// Largest wake-up lateness the playback reports (us, status moves).
    pub max_lateness_us_reported: Option<f64>,
    /// ticks_sent - setpoints_recorded.
    pub setpoints_lost: Option<i64>,
    /// Joint states in the window.
    pub states_recorded: u64,
    /// Own setpoints the plant did not answer (no joint state within a period of the tick):
    /// a plant down or restarting; and the gaps they form (maximal runs of such ticks).
    pub states_missing: u64,
    pub state_gaps: u64,
    /// |interval - period| between consecutive own setpoints (us).
    pub period_error_us: Quantiles,
    /// |log-time interval - period| between consecutive own setpoints (us): transport.
    pub arrival_period_error_us: Quantiles,
    /// Setpoint publish -> recorder's receipt of the plant's answer (us).
    pub end_to_end_latency_us: Quantiles,
    /// Sequence continuity of the own setpoints.
    pub sequence_missing: u64,
    pub sequence_out_of_order: u64,
}

/// The end-to-end latencies (us) of the setpoints `sp[rng]` (module doc).
pub fn end_to_end_latencies(
    sp: &Series,
    rng: std::ops::Range<usize>,
    ys: &Series,
    period_s: f64,
) -> Vec<f64> {
    let dt = period_s * 1e9;
    let mut out = Vec::with_capacity(rng.len());
    for i in rng {
        let tu = sp.t_ns[i];
        let j = ys.t_ns.partition_point(|&t| t < tu);
        if let Some(&ty) = ys.t_ns.get(j) {
            if ((ty - tu) as f64) < dt {
                out.push((i128::from(ys.log_ns[j]) - i128::from(tu)) as f64 / 1e3);
            }
        }
    }
    out
}

/// `(setpoints without an answer, gaps)` among `sp[rng]`: a setpoint at t_u is answered when a
/// joint state has an event time in `[t_u, t_u + period)`; a gap is a maximal run of
/// unanswered setpoints.
pub fn unanswered(
    sp: &Series,
    rng: std::ops::Range<usize>,
    ys: &Series,
    period_s: f64,
) -> (u64, u64) {
    let dt = period_s * 1e9;
    let (mut missing, mut gaps, mut in_gap) = (0u64, 0u64, false);
    for i in rng {
        let tu = sp.t_ns[i];
        let j = ys.t_ns.partition_point(|&t| t < tu);
        let answered = ys.t_ns.get(j).is_some_and(|&ty| ((ty - tu) as f64) < dt);
        if !answered {
            missing += 1;
            gaps += u64::from(!in_gap);
        }
        in_gap = !answered;
    }
    (missing, gaps)
}

/// The stream figures of the move `span` (module doc).
pub fn move_stream(span: &MoveSpan, sp: &Series, ys: &Series, o: &AnalyzeOptions) -> MoveStream {
    let own = span.own_setpoints(sp, o.period_s);
    let dt = o.period_s * 1e9;
    let t = &sp.t_ns[own.clone()];
    let errors = t
        .windows(2)
        .map(|w| ((w[1] - w[0]) as f64 - dt).abs() / 1e3)
        .collect();
    let arrival = sp.log_ns[own.clone()]
        .windows(2)
        .map(|w| ((i128::from(w[1]) - i128::from(w[0])) as f64 - dt).abs() / 1e3)
        .collect();
    let (missing, ooo) = sequence_continuity(&sp.sequence[own.clone()]);
    let (states_missing, state_gaps) = unanswered(sp, own.clone(), ys, o.period_s);
    let st = span.status.as_ref();
    MoveStream {
        setpoints_recorded: own.len() as u64,
        ticks_sent: st.map(|s| s.ticks_sent),
        ticks_late_reported: st.map(|s| s.ticks_late),
        ticks_skipped_reported: st.map(|s| s.ticks_skipped),
        ticks_failed_reported: st.map(|s| s.ticks_failed),
        max_lateness_us_reported: st.map(|s| s.max_lateness_us),
        setpoints_lost: st.map(|s| s.ticks_sent as i64 - own.len() as i64),
        states_recorded: ys.range(span.start, span.end).len() as u64,
        states_missing,
        state_gaps,
        period_error_us: Quantiles::of(errors),
        arrival_period_error_us: Quantiles::of(arrival),
        end_to_end_latency_us: Quantiles::of(end_to_end_latencies(sp, own, ys, o.period_s)),
        sequence_missing: missing,
        sequence_out_of_order: ooo,
    }
}

/// The timing of the whole setpoint stream `sp_times` (event times, sorted; `sp_logs` their
/// log times, in the same order), split at the starts of `moves` (module doc).
pub fn setpoint_timing(
    sp_times: &[u64],
    sp_logs: &[u64],
    moves: &[MoveSpan],
    o: &AnalyzeOptions,
) -> SetpointTiming {
    let log_of = |i: usize| i128::from(sp_logs.get(i).copied().unwrap_or(sp_times[i]));
    let dt = o.period_s * 1e9;
    let pause = (o.pause_s * 1e9) as u64;
    let half = (dt / 2.0) as u64;
    let mut errors = Vec::new();
    let mut arrival = Vec::new();
    let mut lateness = Vec::new();
    let (mut gaps, mut missing, mut late, mut runs) = (0u64, 0u64, 0u64, 0usize);
    let mut run_start = 0u64;
    for (i, &t) in sp_times.iter().enumerate() {
        let new_run = i == 0 || {
            let prev = sp_times[i - 1];
            t - prev > pause
                || moves
                    .iter()
                    .any(|m| prev < m.start.saturating_sub(half) && t + half >= m.start)
        };
        if new_run {
            runs += 1;
            run_start = t;
            let lat = (log_of(i) - i128::from(t)) as f64;
            lateness.push(lat / 1e3);
            if lat > o.late_s * 1e9 {
                late += 1;
            }
            continue;
        }
        let d = (t - sp_times[i - 1]) as f64;
        let d_log = (log_of(i) - log_of(i - 1)) as f64;
        errors.push((d - dt).abs() / 1e3);
        arrival.push((d_log - dt).abs() / 1e3);
        if d > 1.5 * dt {
            gaps += 1;
            missing += ((d / dt).round() as u64).saturating_sub(1);
        }
        let k = ((t - run_start) as f64 / dt).round();
        let lat = (log_of(i) - i128::from(run_start)) as f64 - k * dt;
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
        arrival_period_error_us: Quantiles::of(arrival),
        gaps,
        gap_periods: missing,
        late_ticks: late,
        late_threshold_us: o.late_s * 1e6,
        lateness_us: Quantiles::of(lateness),
    }
}

/// Counts, sequence continuity and one-hop latency of every channel (module doc).
pub fn topic_stats(rec: &Recording) -> Vec<TopicStats> {
    rec.channels
        .values()
        .map(|c| {
            let ms: Vec<_> = rec.channel_messages(c.id).collect();
            let seq: Vec<u32> = ms.iter().map(|m| m.sequence).collect();
            let (missing, ooo) = sequence_continuity(&seq);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_counts_gaps_and_late_ticks() {
        let mut t: Vec<u64> = (0..100u64).map(|k| 1_000_000_000 + k * 2_000_000).collect();
        t.retain(|&x| x != 1_000_000_000 + 50 * 2_000_000); // one missing tick
                                                            // stamped on the grid; received 100 us after, one of them 0.6 ms late (not a gap)
        let mut logs: Vec<u64> = t.iter().map(|x| x + 100_000).collect();
        logs[10] += 600_000;
        let o = AnalyzeOptions::default();
        let s = setpoint_timing(&t, &logs, &[], &o);
        assert_eq!(s.runs, 1);
        assert_eq!(s.gaps, 1);
        assert_eq!(s.gap_periods, 1);
        assert_eq!(s.late_ticks, 1);
        assert_eq!(s.period_error_us.max, Some(2000.0));
        // the late receipt: intervals of 2.6 and 1.4 ms on the log times
        assert_eq!(s.arrival_period_error_us.max, Some(2000.0));
        assert_eq!(s.arrival_period_error_us.n, s.period_error_us.n);
        assert_eq!(s.lateness_us.max, Some(700.0));
        assert_eq!(s.lateness_us.p50, Some(100.0));
    }

    fn series(t: Vec<u64>) -> Series {
        let n = t.len();
        Series {
            log_ns: t.clone(),
            t_ns: t,
            v: vec![0.0; n],
            sequence: vec![0; n],
        }
    }

    #[test]
    fn setpoints_the_plant_did_not_answer_are_counted_in_gaps() {
        let dt = 2_000_000u64;
        let sp = series((0..20u64).map(|k| k * dt).collect());
        // states for ticks 0..5, 8..15 (3 missing), 17..20 (2 missing); one 1 ns late is fine
        let ys = series(
            (0..20u64)
                .filter(|k| !(5..8).contains(k) && !(15..17).contains(k))
                .map(|k| k * dt + u64::from(k == 9))
                .collect(),
        );
        assert_eq!(unanswered(&sp, 0..20, &ys, 0.002), (5, 2));
        assert_eq!(unanswered(&sp, 0..5, &ys, 0.002), (0, 0));
        // a state a whole period after its tick is the next tick's, not an answer
        let late = series(vec![dt]);
        assert_eq!(unanswered(&sp, 0..1, &late, 0.002), (1, 1));
    }

    #[test]
    fn sequence_gaps_and_reorderings() {
        assert_eq!(sequence_continuity(&[1, 2, 3, 4]), (0, 0));
        assert_eq!(sequence_continuity(&[1, 2, 5, 6]), (2, 0));
        assert_eq!(sequence_continuity(&[1, 3, 2, 4]), (1 + 1, 1));
        assert_eq!(sequence_continuity(&[5, 5]), (0, 1));
        assert_eq!(sequence_continuity(&[0, 0, 0]), (0, 0));
    }
}
