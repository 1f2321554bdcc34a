//! The samples a fit uses: one joint's setpoint `u_k` and measured position `y_k` on the
//! uniform grid of the joint states, from a recording.
//!
//! Each joint state (event time `t_k`: its header stamp, [`slew_recording::analysis::decode`])
//! is paired with the newest setpoint whose event time is at or before `t_k`: in slew's own
//! recordings that is the setpoint of the same tick (the plant stamps the state it publishes on
//! setpoint `k` with `t_k`), in others the setpoint held when the state was measured. The grid
//! must be uniform (every interval within 1 % of the median): a gap in the joint states would
//! make a simulated fit meaningless, so it is an error naming the gap, and `--window` can cut it
//! out. The fit assumes the plant at rest at the window's start.

use slew_recording::analysis::{decode, AnalyzeOptions};
use slew_recording::read::Recording;

use crate::IdentifyError;

/// The fewest samples a fit accepts.
pub const MIN_SAMPLES: usize = 200;

/// Which joint and which part of a recording.
#[derive(Clone, Debug, Default)]
pub struct DataOptions {
    /// Topics (setpoints, joint states; the rest is unused).
    pub topics: AnalyzeOptions,
    /// Joint by index into the setpoint array (default: the one that moves most).
    pub joint: Option<usize>,
    /// `[start, end)` in seconds from the recording's first message.
    pub window: Option<(f64, f64)>,
}

/// Setpoints and measured positions on one uniform grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    /// Period (s).
    pub dt: f64,
    /// Event time of the first sample (ns since the epoch) and from the recording's start (s).
    pub t0_ns: u64,
    pub t0_s: f64,
    pub joint: usize,
    pub joint_name: Option<String>,
    pub u: Vec<f64>,
    pub y: Vec<f64>,
}

impl Samples {
    /// Samples given directly (a simulation, another source), checked like a recording's.
    pub fn new(dt: f64, u: Vec<f64>, y: Vec<f64>) -> Result<Samples, IdentifyError> {
        let s = Samples {
            dt,
            t0_ns: 0,
            t0_s: 0.0,
            joint: 0,
            joint_name: None,
            u,
            y,
        };
        s.check()?;
        Ok(s)
    }

    /// Duration covered (s).
    pub fn duration(&self) -> f64 {
        self.y.len() as f64 * self.dt
    }

    fn check(&self) -> Result<(), IdentifyError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(IdentifyError::Data(format!(
                "sample period {} s: expected a finite period > 0",
                self.dt
            )));
        }
        if self.u.len() != self.y.len() {
            return Err(IdentifyError::Data(format!(
                "{} setpoints but {} positions: expected one of each per sample",
                self.u.len(),
                self.y.len()
            )));
        }
        if self.y.len() < MIN_SAMPLES {
            return Err(IdentifyError::Data(format!(
                "{} samples ({:.3} s): too short a window, at least {MIN_SAMPLES} samples are needed",
                self.y.len(),
                self.duration()
            )));
        }
        for (what, v) in [("setpoint", &self.u), ("position", &self.y)] {
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(IdentifyError::Data(format!(
                    "{what} {k} is {}: expected finite values (cut it out with --window)",
                    v[k]
                )));
            }
        }
        let u0 = self.u[0];
        if self.u.iter().all(|&x| x == u0) {
            return Err(IdentifyError::Data(format!(
                "the setpoint is constant ({u0}) over the window: nothing excites the plant; \
                 choose a window with moves, or play an excitation (--kind excite:chirp)"
            )));
        }
        Ok(())
    }
}

/// The samples of `rec` for the options (module doc).
pub fn from_recording(rec: &Recording, o: &DataOptions) -> Result<Samples, IdentifyError> {
    let topics = AnalyzeOptions {
        joint: o.joint,
        ..o.topics.clone()
    };
    let d = decode(rec, &topics);
    if d.setpoint_arrays.is_empty() {
        return Err(IdentifyError::Data(format!(
            "no setpoints on {}: identification needs the commands the plant got",
            topics.commands_topic
        )));
    }
    if d.state_arrays.is_empty() {
        return Err(IdentifyError::Data(format!(
            "no joint states on {}: identification needs the measured positions",
            topics.states_topic
        )));
    }
    let width = d
        .setpoint_arrays
        .iter()
        .map(|s| s.1.len())
        .max()
        .unwrap_or(0);
    let joint = match o.joint {
        Some(j) if j < width => j,
        Some(j) => {
            return Err(IdentifyError::Data(format!(
                "joint {j}: the setpoints have {width} joints (0 to {})",
                width.saturating_sub(1)
            )))
        }
        None => slew_recording::analysis::pick_joint(&d, &topics).unwrap_or(0),
    };
    let rec_start = rec.time_span().map_or(0, |s| s.0);
    let (from, to) = match o.window {
        Some((a, b)) => {
            if !(a.is_finite() && b.is_finite() && a >= 0.0 && b > a) {
                return Err(IdentifyError::Data(format!(
                    "window {a}:{b}: expected START:END in seconds from the recording's start, 0 <= START < END"
                )));
            }
            (
                rec_start.saturating_add((a * 1e9) as u64),
                rec_start.saturating_add((b * 1e9) as u64),
            )
        }
        None => (0, u64::MAX),
    };
    let states: Vec<(u64, f64)> = d
        .state_arrays
        .iter()
        .filter(|(s, _)| (from..to).contains(&s.t_ns))
        .map(|(s, v)| (s.t_ns, v.get(joint).copied().unwrap_or(f64::NAN)))
        .collect();
    if states.len() < 2 {
        return Err(IdentifyError::Data(format!(
            "{} joint states in the window: too short a window, at least {MIN_SAMPLES} samples are needed",
            states.len()
        )));
    }
    // pair each state with the newest setpoint at or before it
    let mut u = Vec::with_capacity(states.len());
    let mut y = Vec::with_capacity(states.len());
    let mut i = 0;
    let sp = &d.setpoint_arrays;
    let mut first = None;
    for &(t, pos) in &states {
        while i + 1 < sp.len() && sp[i + 1].0.t_ns <= t {
            i += 1;
        }
        if sp[i].0.t_ns > t {
            continue; // a state before any setpoint
        }
        first.get_or_insert(t);
        u.push(sp[i].1.get(joint).copied().unwrap_or(f64::NAN));
        y.push(pos);
    }
    let times: Vec<u64> = states
        .iter()
        .map(|s| s.0)
        .filter(|&t| first.is_some_and(|f| t >= f))
        .collect();
    let mut gaps: Vec<u64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_unstable();
    let median = gaps.get(gaps.len() / 2).copied().unwrap_or(0);
    if median == 0 {
        return Err(IdentifyError::Data(
            "the joint states have no usable period (repeated stamps)".into(),
        ));
    }
    if let Some(w) = times
        .windows(2)
        .find(|w| ((w[1] - w[0]) as f64 - median as f64).abs() > 0.01 * median as f64)
    {
        return Err(IdentifyError::Data(format!(
            "the joint states are not on one grid: {:.3} ms between the states at {:.3} s and {:.3} s (period {:.3} ms); choose a --window without the gap",
            (w[1] - w[0]) as f64 / 1e6,
            w[0].saturating_sub(rec_start) as f64 / 1e9,
            w[1].saturating_sub(rec_start) as f64 / 1e9,
            median as f64 / 1e6
        )));
    }
    let t0 = first.unwrap_or(0);
    let s = Samples {
        dt: median as f64 / 1e9,
        t0_ns: t0,
        t0_s: t0.saturating_sub(rec_start) as f64 / 1e9,
        joint,
        joint_name: d.joint_names.get(joint).cloned(),
        u,
        y,
    };
    s.check()?;
    Ok(s)
}
