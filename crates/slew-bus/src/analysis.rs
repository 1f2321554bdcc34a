//! Figures computed from a recording: per-command table (move time, peak residual after the
//! move, ticks sent/late/lost, latency), stream timing, and the SVG plot.
//!
//! Everything here reads the MCAP file back (with the same CDR types), so the numbers describe
//! what went over the bus, not what the nodes believe they sent.

use std::collections::HashMap;
use std::path::Path;

use crate::config::BusConfig;
use crate::rt::percentile;
use slew_msgs::{cdr, Float64MultiArray, JointState, PlaybackStatus, Solution};

/// Errors reading a recording.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("{topic}: {source}")]
    Decode {
        topic: String,
        source: slew_msgs::CdrError,
    },
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
}

/// One recorded setpoint (driven joint).
#[derive(Clone, Copy, Debug)]
pub struct SetpointSample {
    pub sequence: u32,
    pub log_ns: u64,
    pub publish_ns: u64,
    pub value: f64,
}

/// One recorded joint state (driven joint).
#[derive(Clone, Copy, Debug)]
pub struct StateSample {
    pub log_ns: u64,
    pub publish_ns: u64,
    pub position: f64,
}

/// The decoded recording.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    pub setpoints: Vec<SetpointSample>,
    pub states: Vec<StateSample>,
    /// (publish ns, status)
    pub statuses: Vec<(u64, PlaybackStatus)>,
    pub solutions: HashMap<String, Solution>,
    pub messages: u64,
}

/// Read a recording made with the topics and joints of `cfg`.
pub fn load(path: &Path, cfg: &BusConfig) -> Result<Recording, AnalysisError> {
    let driven = cfg.joints.driven_index()?;
    let t = &cfg.topics;
    let (commands_topic, states_topic, status_topic, solutions_topic) =
        (&t.commands, &t.joint_states, &t.status, &t.solutions);
    let bytes = std::fs::read(path).map_err(|source| AnalysisError::Read {
        path: path.display().to_string(),
        source,
    })?;
    let mut r = Recording::default();
    let dec = |topic: &str, e| AnalysisError::Decode {
        topic: topic.to_string(),
        source: e,
    };
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        r.messages += 1;
        let topic = m.channel.topic.as_str();
        if topic == commands_topic {
            let v: Float64MultiArray = cdr::decode(&m.data).map_err(|e| dec(topic, e))?;
            r.setpoints.push(SetpointSample {
                sequence: m.sequence,
                log_ns: m.log_time,
                publish_ns: m.publish_time,
                value: v.data.get(driven).copied().unwrap_or(f64::NAN),
            });
        } else if topic == states_topic {
            let v: JointState = cdr::decode(&m.data).map_err(|e| dec(topic, e))?;
            r.states.push(StateSample {
                log_ns: m.log_time,
                publish_ns: m.publish_time,
                position: v.position.get(driven).copied().unwrap_or(f64::NAN),
            });
        } else if topic == status_topic {
            let v: PlaybackStatus = cdr::decode(&m.data).map_err(|e| dec(topic, e))?;
            r.statuses.push((m.publish_time, v));
        } else if topic == solutions_topic {
            let v: Solution = cdr::decode(&m.data).map_err(|e| dec(topic, e))?;
            r.solutions.insert(v.command_id.clone(), v);
        }
    }
    r.setpoints.sort_by_key(|s| (s.publish_ns, s.sequence));
    r.states.sort_by_key(|s| s.publish_ns);
    r.statuses.sort_by_key(|s| s.0);
    Ok(r)
}

/// The figures of one played command.
#[derive(Clone, Debug, Default)]
pub struct CommandRow {
    pub command_id: String,
    pub method: String,
    pub state: String,
    /// Arrival time t_n of the command (s).
    pub move_time: f64,
    /// max |y - target| after the move (t >= t_n + dt) until the end of the command (rad).
    pub peak_residual: f64,
    /// Time from tick 0 until |y - target| stays within 2 % of the move (s).
    pub settle_time: f64,
    pub target: f64,
    pub start_ns: u64,
    pub end_ns: u64,
    pub ticks_sent: u64,
    pub ticks_late: u64,
    pub ticks_skipped: u64,
    pub ticks_failed: u64,
    pub max_lateness_us: f64,
    /// Setpoints of this command found in the recording.
    pub recorded: u64,
    /// ticks_sent - recorded.
    pub lost: i64,
    /// Consecutive recorded setpoints whose DDS sequence numbers do not increase by exactly 1.
    pub out_of_order: u64,
    /// Setpoint publish -> joint state (that used it) received by the recorder, us.
    pub latency_p50_us: f64,
    pub latency_p99_us: f64,
    pub latency_max_us: f64,
    /// Period error of the recorded setpoint publish times (source timestamps), us.
    pub period_err_p50_us: f64,
    pub period_err_p99_us: f64,
    pub period_err_max_us: f64,
    pub latencies_us: Vec<f64>,
}

/// The table rows, one per command that reached `done` or `aborted` after starting.
/// `dc_gain` is the truth model's, `dt` the setpoint period.
pub fn command_rows(r: &Recording, dc_gain: f64, dt: f64) -> Vec<CommandRow> {
    let dt_ns = (dt * 1e9) as u64;
    let mut finals: Vec<&PlaybackStatus> = Vec::new();
    for (_, s) in &r.statuses {
        if (s.state == PlaybackStatus::STATE_DONE || s.state == PlaybackStatus::STATE_ABORTED)
            && !s.start_time.is_zero()
        {
            finals.push(s);
        }
    }
    let mut rows = Vec::new();
    for st in finals {
        let start = st.start_time.to_nanos();
        let end = st.stamp.to_nanos();
        let sol = r.solutions.get(&st.command_id);
        let sps: Vec<&SetpointSample> = r
            .setpoints
            .iter()
            .filter(|s| s.publish_ns + dt_ns / 2 >= start && s.publish_ns <= end)
            .collect();
        let mut row = CommandRow {
            command_id: st.command_id.clone(),
            method: sol.map(|s| s.method.clone()).unwrap_or_default(),
            state: PlaybackStatus::state_name(st.state).to_string(),
            move_time: sol.map(|s| s.arrival_time).unwrap_or(f64::NAN),
            start_ns: start,
            end_ns: end,
            ticks_sent: st.ticks_sent,
            ticks_late: st.ticks_late,
            ticks_skipped: st.ticks_skipped,
            ticks_failed: st.ticks_failed,
            max_lateness_us: st.max_lateness_us,
            recorded: sps.len() as u64,
            lost: st.ticks_sent as i64 - sps.len() as i64,
            ..Default::default()
        };
        row.out_of_order = sps
            .windows(2)
            .filter(|w| w[1].sequence != w[0].sequence.wrapping_add(1))
            .count() as u64;
        let mut periods: Vec<f64> = sps
            .windows(2)
            .map(|w| (w[1].publish_ns as f64 - w[0].publish_ns as f64 - dt_ns as f64).abs() / 1e3)
            .collect();
        periods.sort_by(f64::total_cmp);
        row.period_err_p50_us = percentile(&periods, 50.0);
        row.period_err_p99_us = percentile(&periods, 99.0);
        row.period_err_max_us = periods.last().copied().unwrap_or(f64::NAN);
        // latency: setpoint publish -> first joint state published after it (within one period)
        let mut lat = Vec::with_capacity(sps.len());
        let mut j = r
            .states
            .partition_point(|s| s.publish_ns < start.saturating_sub(dt_ns));
        for sp in &sps {
            while j < r.states.len() && r.states[j].publish_ns < sp.publish_ns {
                j += 1;
            }
            if let Some(js) = r.states.get(j) {
                if js.publish_ns - sp.publish_ns < dt_ns {
                    lat.push((js.log_ns as f64 - sp.publish_ns as f64) / 1e3);
                }
            }
        }
        let mut sorted = lat.clone();
        sorted.sort_by(f64::total_cmp);
        row.latency_p50_us = percentile(&sorted, 50.0);
        row.latency_p99_us = percentile(&sorted, 99.0);
        row.latency_max_us = sorted.last().copied().unwrap_or(f64::NAN);
        row.latencies_us = lat;
        // residual: the position before the move, the target, the worst error after t_n
        let first_pub = sps.first().map(|s| s.publish_ns).unwrap_or(start);
        let y0 = r
            .states
            .iter()
            .rev()
            .find(|s| s.publish_ns <= first_pub)
            .map(|s| s.position)
            .unwrap_or(0.0);
        let u_final = sol.map(|s| s.final_value).unwrap_or(0.0);
        row.target = y0 + dc_gain * u_final;
        let t_n = if row.move_time.is_finite() {
            row.move_time
        } else {
            0.0
        };
        let after = start + ((t_n + dt) * 1e9) as u64;
        let dy = (row.target - y0).abs().max(1e-12);
        let mut peak: f64 = 0.0;
        let mut last_out = start;
        for s in r
            .states
            .iter()
            .filter(|s| s.publish_ns >= start && s.publish_ns <= end)
        {
            let e = (s.position - row.target).abs();
            if s.publish_ns >= after {
                peak = peak.max(e);
            }
            if e > 0.02 * dy {
                last_out = s.publish_ns;
            }
        }
        row.peak_residual = peak;
        row.settle_time = (last_out.saturating_sub(start)) as f64 / 1e9;
        rows.push(row);
    }
    rows
}
