//! Decoding the slew topics of a recording into time-stamped samples.
//!
//! # Time base
//! Every sample carries its *event time* `t`, the time the data belongs to, not when it
//! travelled:
//! - a setpoint: the MCAP `publish_time`, which slew's recorder sets to the DDS source
//!   timestamp; slew's playback stamps each setpoint with the time of its tick on the 500 Hz
//!   grid (recordings made before that, and other publishers, have the send time there);
//! - a joint state: its `header.stamp`, which slew's plant sets to the time of the state it
//!   reports (= the tick of the setpoint it answers, see `slew_bus::plant`); the
//!   `publish_time` when the stamp is zero;
//! - either: the `log_time` (when the recorder received the message) where the writer left
//!   `publish_time` at 0 ([`crate::read::event_time`]).
//!
//! So states and setpoints are aligned by their stamps, and every plant and command figure of
//! the analysis (t = 0 of a move, rise, settling, residual, own setpoints) is on event times:
//! it does not depend on how late a message was sent or received. A sample also keeps its
//! `log_time` (transport timing: latency and arrival jitter, [`super::timing`]) and its MCAP
//! sequence number (continuity). Series are sorted by event time; equal times keep the order
//! of the file.
//!
//! Messages that do not decode as their topic's type are counted per topic and skipped.

use std::collections::BTreeMap;

use crate::read::{event_time, MessageRec, Recording};
use slew_msgs::{cdr, Float64MultiArray, JointState, Play, PlaybackStatus, Solution};

use super::AnalyzeOptions;

/// When a message happened: its event time (see the module doc), receipt time and sequence.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stamp {
    /// Event time (ns since the epoch).
    pub t_ns: u64,
    /// MCAP log time: receipt by the recorder (ns since the epoch).
    pub log_ns: u64,
    /// MCAP sequence number (0 when the writer did not set it).
    pub sequence: u32,
}

impl Stamp {
    fn of(m: &MessageRec) -> Stamp {
        Stamp {
            t_ns: event_time(m),
            log_ns: m.log_time,
            sequence: m.sequence,
        }
    }

    /// A joint state's: its header stamp, else as [`Stamp::of`] (module doc).
    fn of_state(m: &MessageRec, header_stamp: slew_msgs::Time) -> Stamp {
        let mut s = Stamp::of(m);
        if !header_stamp.is_zero() {
            s.t_ns = header_stamp.to_nanos();
        }
        s
    }
}

/// A time series of one joint (one element of the setpoint or position arrays), sorted by
/// event time.
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Event times (ns since the epoch).
    pub t_ns: Vec<u64>,
    pub v: Vec<f64>,
    /// Log (receipt) times, parallel to `t_ns`.
    pub log_ns: Vec<u64>,
    /// MCAP sequence numbers, parallel to `t_ns`.
    pub sequence: Vec<u32>,
}

impl Series {
    pub(crate) fn sorted(mut pts: Vec<(Stamp, f64)>) -> Series {
        pts.sort_by_key(|p| p.0.t_ns);
        Series {
            t_ns: pts.iter().map(|p| p.0.t_ns).collect(),
            v: pts.iter().map(|p| p.1).collect(),
            log_ns: pts.iter().map(|p| p.0.log_ns).collect(),
            sequence: pts.iter().map(|p| p.0.sequence).collect(),
        }
    }

    /// Indices of the samples with `a <= t < b` (event times).
    pub fn range(&self, a: u64, b: u64) -> std::ops::Range<usize> {
        self.t_ns.partition_point(|&t| t < a)..self.t_ns.partition_point(|&t| t < b)
    }
}

/// Decoded inputs of the analysis.
#[derive(Clone, Debug, Default)]
pub struct Decoded {
    /// Every setpoint array (`data` of `Float64MultiArray`), sorted by event time.
    pub setpoint_arrays: Vec<(Stamp, Vec<f64>)>,
    /// Every joint state (`position` of `JointState`), sorted by event time (its header
    /// stamp).
    pub state_arrays: Vec<(Stamp, Vec<f64>)>,
    /// `name` of the first joint state.
    pub joint_names: Vec<String>,
    /// Playback statuses in file order.
    pub statuses: Vec<PlaybackStatus>,
    /// Solutions by command id (the last recorded one wins).
    pub solutions: BTreeMap<String, Solution>,
    /// Plays of several joints by command id (the last recorded one wins): which command each
    /// joint of such a move played.
    pub joint_plays: BTreeMap<String, Play>,
    /// Messages that failed to decode, per topic.
    pub decode_errors: BTreeMap<String, u64>,
}

impl Decoded {
    /// The command that move `command_id` played on joint `joint` (an index of the setpoint
    /// array): the Solution of that id, or for a Play of several joints (recorded on the play
    /// topic) the Solution of the command it gave that joint, found by the joint's name in the
    /// joint states. `None` when not recorded, when the Play gave the joint no command (it
    /// held), or when its commands were inline problems (solved by the playback, never on the
    /// solutions topic).
    pub fn solution_for(&self, command_id: &str, joint: Option<usize>) -> Option<&Solution> {
        if let Some(s) = self.solutions.get(command_id) {
            return Some(s);
        }
        let play = self.joint_plays.get(command_id)?;
        let name = self.joint_names.get(joint?)?;
        let k = play.joints.iter().position(|j| j == name)?;
        self.solutions.get(play.joint_command_ids.get(k)?)
    }
}

/// The Solutions recorded on `topic`, in file order, each decoded by the layout of its
/// channel's schema ([`Solution::decode_recorded`]: recordings made before the message carried
/// polynomial pieces read as Solutions without pieces).
pub fn recorded_solutions<'a>(
    rec: &'a Recording,
    topic: &'a str,
) -> impl Iterator<Item = Result<Solution, slew_msgs::CdrError>> + 'a {
    rec.topic_messages(topic).map(move |m| {
        let legacy = rec
            .channels
            .get(&m.channel_id)
            .and_then(|c| rec.schemas.get(&c.schema_id))
            .is_some_and(|s| Solution::is_legacy_schema(&String::from_utf8_lossy(&s.data)));
        Solution::decode_recorded(&m.data, legacy)
    })
}

/// Decode the slew topics of a recording (the topics of `o`).
pub fn decode(rec: &Recording, o: &AnalyzeOptions) -> Decoded {
    let mut d = Decoded::default();
    let mut errors: BTreeMap<String, u64> = BTreeMap::new();
    let mut fail = |topic: &str| *errors.entry(topic.to_string()).or_default() += 1;
    for m in rec.topic_messages(&o.commands_topic) {
        match cdr::decode::<Float64MultiArray>(&m.data) {
            Ok(v) => d.setpoint_arrays.push((Stamp::of(m), v.data)),
            Err(_) => fail(&o.commands_topic),
        }
    }
    for m in rec.topic_messages(&o.states_topic) {
        match cdr::decode::<JointState>(&m.data) {
            Ok(v) => {
                if d.joint_names.is_empty() {
                    d.joint_names = v.name.clone();
                }
                d.state_arrays
                    .push((Stamp::of_state(m, v.header.stamp), v.position));
            }
            Err(_) => fail(&o.states_topic),
        }
    }
    for m in rec.topic_messages(&o.status_topic) {
        match cdr::decode::<PlaybackStatus>(&m.data) {
            Ok(v) => d.statuses.push(v),
            Err(_) => fail(&o.status_topic),
        }
    }
    for m in rec.topic_messages(&o.play_topic) {
        match cdr::decode::<Play>(&m.data) {
            Ok(v) if !v.joints.is_empty() => {
                d.joint_plays.insert(v.command_id.clone(), v);
            }
            Ok(_) => {}
            Err(_) => fail(&o.play_topic),
        }
    }
    for r in recorded_solutions(rec, &o.solutions_topic) {
        match r {
            Ok(v) => {
                d.solutions.insert(v.command_id.clone(), v);
            }
            Err(_) => fail(&o.solutions_topic),
        }
    }
    d.setpoint_arrays.sort_by_key(|p| p.0.t_ns);
    d.state_arrays.sort_by_key(|p| p.0.t_ns);
    d.decode_errors = errors;
    d
}

/// The arrays the joint is picked from: the setpoints, or the joint states when there is no
/// setpoint.
fn pick_arrays(d: &Decoded) -> &[(Stamp, Vec<f64>)] {
    if d.setpoint_arrays.is_empty() {
        &d.state_arrays
    } else {
        &d.setpoint_arrays
    }
}

/// The span of element `j`'s finite values over `arrays` (-1 when it has none).
fn joint_range(arrays: &[(Stamp, Vec<f64>)], j: usize) -> f64 {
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
}

/// The driven joint: `o.joint` if given, else the element of the setpoint arrays (of the
/// joint states when there is no setpoint) whose finite values span the widest range (ties
/// to the lowest index); `None` without any array.
pub fn pick_joint(d: &Decoded, o: &AnalyzeOptions) -> Option<usize> {
    if let Some(j) = o.joint {
        return Some(j);
    }
    let arrays = pick_arrays(d);
    let width = arrays.iter().map(|a| a.1.len()).max()?;
    let range = |j: usize| joint_range(arrays, j);
    (0..width).max_by(|&a, &b| range(a).total_cmp(&range(b)).then(b.cmp(&a)))
}

/// Every element of the setpoint arrays (of the joint states when there is no setpoint)
/// whose finite values are not all the same: the joints that were driven, ascending.
pub fn moving_joints(d: &Decoded) -> Vec<usize> {
    let arrays = pick_arrays(d);
    let width = arrays.iter().map(|a| a.1.len()).max().unwrap_or(0);
    (0..width)
        .filter(|&j| joint_range(arrays, j) > 0.0)
        .collect()
}

fn column(arrays: &[(Stamp, Vec<f64>)], j: usize) -> Series {
    Series::sorted(
        arrays
            .iter()
            .filter_map(|(s, v)| v.get(j).map(|x| (*s, *x)))
            .collect(),
    )
}

/// The driven joint's setpoints and measured positions (arrays without element `joint` are
/// left out).
pub fn joint_series(d: &Decoded, joint: usize) -> (Series, Series) {
    (
        column(&d.setpoint_arrays, joint),
        column(&d.state_arrays, joint),
    )
}

/// `a - b` in seconds, exact for epoch nanoseconds.
pub(crate) fn secs(a: u64, b: u64) -> f64 {
    (i128::from(a) - i128::from(b)) as f64 / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solution(id: &str, arrival_time: f64) -> Solution {
        Solution {
            command_id: id.into(),
            arrival_time,
            ..Default::default()
        }
    }

    #[test]
    fn a_move_of_several_joints_finds_each_joints_command_through_its_play() {
        let mut d = Decoded {
            joint_names: vec!["el".into(), "az".into(), "roll".into()],
            ..Default::default()
        };
        for (id, t) in [("one", 1.0), ("c-el", 2.0), ("c-az", 3.0)] {
            d.solutions.insert(id.into(), solution(id, t));
        }
        d.joint_plays.insert(
            "move-7".into(),
            Play {
                command_id: "move-7".into(),
                joints: vec!["az".into(), "el".into()],
                joint_command_ids: vec!["c-az".into(), "c-el".into()],
                ..Default::default()
            },
        );
        let t = |id: &str, j: Option<usize>| d.solution_for(id, j).map(|s| s.arrival_time);
        // a move by command id: its Solution whatever the joint
        assert_eq!(t("one", Some(2)), Some(1.0));
        // a move of several joints: the joint's own command, by name, in the Play's order
        assert_eq!(t("move-7", Some(0)), Some(2.0));
        assert_eq!(t("move-7", Some(1)), Some(3.0));
        // a joint the Play did not drive, no joint, a joint without a name, an unknown move
        assert_eq!(t("move-7", Some(2)), None);
        assert_eq!(t("move-7", None), None);
        assert_eq!(t("move-7", Some(5)), None);
        assert_eq!(t("move-8", Some(0)), None);
    }
}
