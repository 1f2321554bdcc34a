//! Move detection: where each move starts (its t = 0), where its window ends, and which
//! setpoints are its own.
//!
//! # From the playback status (preferred)
//! Every play on `/slew/status` that started (a status with a nonzero `start_time` and a state
//! other than `idle`) is one move, keyed by (start_time, command_id). t = 0 is its
//! `start_time` (the deadline of its tick 0, on the playback's clock = the setpoints' event
//! time base). Its counts and state are those of its last status in file order (`done`,
//! `aborted`, or `playing` when the recording ends first), except that a `playing` status
//! recorded after a final one does not replace it. Id and kind come from the
//! `/slew/solutions` message with the same command id; for a Play of several joints (its move
//! id names no Solution), from the Solution of the command the recorded Play gave the analysed
//! joint ([`super::Decoded::solution_for`]).
//!
//! # From the setpoints (recordings without status, and what no play sent)
//! On the driven joint's setpoints, a move starts at the first setpoint that differs from the
//! one before it (relative difference > 1e-12, see [`changed`]) after the setpoint had been
//! constant for more than `quiet_s`; t = 0 is that setpoint's event time. In a recording with
//! plays, such a move is kept only where it starts outside the own setpoints of every play
//! (below): another publisher's stream on the same topic between plays, e.g. `slew shape`'s
//! live-shaped targets after the playback stopped, is a move of its own and ends the window
//! of the play before it.
//!
//! # Window and own setpoints
//! A move's window is [t = 0, the next move's t = 0), the last one's ends just after the last
//! setpoint or joint state. Its *own setpoints* are those with event time t in
//! [t0 - period/2, end]: end = the stamp of its last status for a status move (what this play
//! sent, hold included), the window end (exclusive) for a setpoint move. The half period
//! admits tick 0 published a little before its deadline (recordings whose setpoints carry
//! their send time). slew's playback stamps each setpoint with its tick and its last status
//! with the last tick's stamp, so there the own setpoints are exactly ticks 0 .. n-1.

use std::collections::BTreeMap;

use slew_msgs::PlaybackStatus;

use super::samples::{joint_series, pick_joint, Decoded, Series};
use super::AnalyzeOptions;

/// What the last status of a play reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StatusFacts {
    pub command_id: String,
    pub state: u8,
    pub ticks_sent: u64,
    pub ticks_late: u64,
    pub ticks_skipped: u64,
    pub ticks_failed: u64,
    /// Largest wake-up lateness of the loop the playback saw (us).
    pub max_lateness_us: f64,
    /// The status's own stamp (ns since the epoch).
    pub stamp_ns: u64,
}

/// One move: t = 0, window end and, for status moves, what the status says.
#[derive(Clone, Debug, PartialEq)]
pub struct MoveSpan {
    /// t = 0 (ns since the epoch).
    pub start: u64,
    /// Window end (exclusive, ns since the epoch).
    pub end: u64,
    pub status: Option<StatusFacts>,
}

impl MoveSpan {
    /// The move's own setpoints (module doc): indices into `sp`.
    pub fn own_setpoints(&self, sp: &Series, period_s: f64) -> std::ops::Range<usize> {
        let half = (period_s * 0.5e9) as u64;
        let end = match &self.status {
            Some(s) => s.stamp_ns.saturating_add(1),
            None => self.end,
        };
        sp.range(self.start.saturating_sub(half), end)
    }
}

/// The plays recorded on the status topic, in order of (start_time, command id).
pub fn status_moves(d: &Decoded) -> Vec<MoveSpan> {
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
        .map(|((start, command_id), s)| MoveSpan {
            start,
            end: u64::MAX,
            status: Some(StatusFacts {
                command_id,
                state: s.state,
                ticks_sent: s.ticks_sent,
                ticks_late: s.ticks_late,
                ticks_skipped: s.ticks_skipped,
                ticks_failed: s.ticks_failed,
                max_lateness_us: s.max_lateness_us,
                stamp_ns: s.stamp.to_nanos(),
            }),
        })
        .collect()
}

/// Two setpoints differ: |a - b| > 1e-12 max(|a|, |b|, 1).
pub fn changed(a: f64, b: f64) -> bool {
    (a - b).abs() > 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// Moves found on the setpoints alone (module doc); `quiet_ns` = `quiet_s` in ns.
pub fn setpoint_moves(sp: &Series, quiet_ns: u64) -> Vec<MoveSpan> {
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

/// The driven joint, its setpoints and positions, and the moves with their window ends.
pub struct Moves {
    pub joint: Option<usize>,
    pub setpoints: Series,
    pub positions: Series,
    pub spans: Vec<MoveSpan>,
}

/// Find the moves of a decoded recording: the plays of the status, and the setpoint moves that
/// start outside every play's own setpoints (module doc), in order of t = 0.
pub fn find_moves(d: &Decoded, o: &AnalyzeOptions) -> Moves {
    let Some(j) = pick_joint(d, o) else {
        return Moves {
            joint: None,
            setpoints: Series::default(),
            positions: Series::default(),
            spans: Vec::new(),
        };
    };
    let (sp, ys) = joint_series(d, j);
    let mut spans = status_moves(d);
    let half = (o.period_s * 0.5e9) as u64;
    let owned: Vec<(u64, u64)> = spans
        .iter()
        .filter_map(|s| Some((s.start.saturating_sub(half), s.status.as_ref()?.stamp_ns)))
        .collect();
    spans.extend(
        setpoint_moves(&sp, (o.quiet_s * 1e9) as u64)
            .into_iter()
            .filter(|m| !owned.iter().any(|&(a, b)| (a..=b).contains(&m.start))),
    );
    spans.sort_by_key(|s| s.start);
    let last = ys
        .t_ns
        .last()
        .copied()
        .max(sp.t_ns.last().copied())
        .unwrap_or(0);
    for i in 0..spans.len() {
        spans[i].end = spans
            .get(i + 1)
            .map(|n| n.start)
            .unwrap_or(last.saturating_add(1));
    }
    Moves {
        joint: Some(j),
        setpoints: sp,
        positions: ys,
        spans,
    }
}

#[cfg(test)]
mod tests {
    use super::super::samples::Stamp;
    use super::*;

    fn series(pts: &[(u64, f64)]) -> Series {
        Series::sorted(
            pts.iter()
                .map(|&(t, v)| {
                    (
                        Stamp {
                            t_ns: t,
                            log_ns: t,
                            sequence: 0,
                        },
                        v,
                    )
                })
                .collect(),
        )
    }

    #[test]
    fn setpoint_moves_split_on_quiet_time() {
        let pts: Vec<(u64, f64)> = (0..2000u64)
            .map(|k| {
                let v = match k {
                    0..=99 => 0.0,
                    100..=149 => 1.0 + (k % 7) as f64 * 0.01,
                    150..=999 => 1.0,
                    1000..=1009 => 2.0 + k as f64 * 1e-3,
                    _ => 2.0,
                };
                (k * 2_000_000, v)
            })
            .collect();
        let m = setpoint_moves(&series(&pts), 500_000_000);
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].start, 100 * 2_000_000);
        assert_eq!(m[1].start, 1000 * 2_000_000);
    }

    #[test]
    fn a_stream_no_play_sent_is_a_move_of_its_own_and_ends_the_play_before_it() {
        // a play from tick 100 to its last status at tick 400, then quiet, then another
        // publisher's changing setpoints from tick 1000 (a live-shaped stream)
        let t = |k: u64| k * 2_000_000;
        let pts: Vec<(u64, f64)> = (0..2000u64)
            .map(|k| {
                let v = match k {
                    0..=99 => 0.0,
                    100..=299 => k as f64 * 1e-3,
                    300..=999 => 0.3,
                    1000..=1200 => 0.3 + k as f64 * 1e-4,
                    _ => 0.5,
                };
                (t(k), v)
            })
            .collect();
        let sp = series(&pts);
        let status = PlaybackStatus {
            command_id: "m".into(),
            state: PlaybackStatus::STATE_DONE,
            start_time: slew_msgs::Time::from_nanos(t(100)),
            stamp: slew_msgs::Time::from_nanos(t(400)),
            ..Default::default()
        };
        let d = Decoded {
            setpoint_arrays: pts
                .iter()
                .map(|&(t, v)| {
                    (
                        Stamp {
                            t_ns: t,
                            log_ns: t,
                            sequence: 0,
                        },
                        vec![v],
                    )
                })
                .collect(),
            statuses: vec![status],
            ..Default::default()
        };
        let m = find_moves(&d, &AnalyzeOptions::default());
        assert_eq!(m.setpoints.v, sp.v);
        let starts: Vec<(u64, bool)> = m
            .spans
            .iter()
            .map(|s| (s.start, s.status.is_some()))
            .collect();
        // the play's own first change (tick 100) is not a second move
        assert_eq!(starts, vec![(t(100), true), (t(1000), false)]);
        assert_eq!(
            m.spans[0].end,
            t(1000),
            "the play's window ends at the stream"
        );
        assert_eq!(m.spans[1].end, t(1999) + 1);
    }

    #[test]
    fn own_setpoints_run_from_half_a_period_before_t0_to_the_last_status() {
        let sp = series(&(0..10u64).map(|k| (k * 2_000_000, 0.0)).collect::<Vec<_>>());
        let mut m = MoveSpan {
            start: 4_000_000 + 999_999, // tick 2 is 1 ms - 1 ns before t = 0: admitted
            end: 18_000_000,
            status: Some(StatusFacts {
                stamp_ns: 12_000_000,
                ..Default::default()
            }),
        };
        assert_eq!(m.own_setpoints(&sp, 0.002), 2..7);
        m.status = None;
        assert_eq!(m.own_setpoints(&sp, 0.002), 2..9);
    }
}
