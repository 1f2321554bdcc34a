//! The ROS 2 messages slew puts on the bus, as serde structs.
//!
//! CDR is positional: every struct lists its fields in exactly the order of its `.msg` file
//! (`interfaces/slew_interfaces/` for slew's own types, `ros_msgs/` for the standard ones), and
//! every field has the CDR type of the `.msg` type (`float64` = `f64`, `uint32` = `u32`,
//! `string` = `String`, `T[]` = `Vec<T>`). Constants of a `.msg` are not serialized; they are
//! associated constants here. [`RosType::FULL_NAME`] is the `pkg/msg/Type` name used for the
//! DDS type name and the MCAP schema.

use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// A ROS 2 message type: its package and name, as in `pkg/msg/Type`. (The DDS glue, e.g.
/// ros2-client's `MessageTypeName`, is built from these by the bus crate.)
pub trait RosType: Serialize + DeserializeOwned + Clone + Send + 'static {
    /// The package, e.g. `std_msgs`.
    const PACKAGE: &'static str;
    /// The type name, e.g. `Float64MultiArray`.
    const NAME: &'static str;
    /// `pkg/msg/Type`.
    const FULL_NAME: &'static str;
}

macro_rules! ros_type {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl RosType for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const FULL_NAME: &'static str = concat!($pkg, "/msg/", $name);
        }
    };
}

/// The system (wall-clock) time in ns since the Unix epoch: what DDS source timestamps, MCAP
/// log times and ROS header stamps are measured in (0 before 1970).
pub fn system_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
ros_type!(Time, "builtin_interfaces", "Time");

impl Time {
    /// From nanoseconds since the Unix epoch (saturating at the `i32` seconds range).
    pub fn from_nanos(ns: u64) -> Time {
        let sec = (ns / 1_000_000_000).min(i32::MAX as u64) as i32;
        Time {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the Unix epoch; negative times clamp to 0.
    pub fn to_nanos(self) -> u64 {
        if self.sec < 0 {
            return 0;
        }
        self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec.min(999_999_999))
    }

    /// `true` for the all-zero time, which slew's messages use for "not set".
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }

    /// The current system time.
    pub fn now() -> Time {
        Time::from_nanos(system_now_ns())
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}
ros_type!(Header, "std_msgs", "Header");

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}
ros_type!(MultiArrayDimension, "std_msgs", "MultiArrayDimension");

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}
ros_type!(MultiArrayLayout, "std_msgs", "MultiArrayLayout");

/// `std_msgs/msg/Float64MultiArray`: the setpoints on `/gimbal/commands`, one value per
/// configured joint in the joints' order (the ros2_control ForwardCommandController convention:
/// empty layout, flat data).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}
ros_type!(Float64MultiArray, "std_msgs", "Float64MultiArray");

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}
ros_type!(JointState, "sensor_msgs", "JointState");

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}
ros_type!(KeyValue, "diagnostic_msgs", "KeyValue");

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}
ros_type!(DiagnosticStatus, "diagnostic_msgs", "DiagnosticStatus");

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;

    /// The value of `key`, if present.
    pub fn value(&self, key: &str) -> Option<&str> {
        self.values
            .iter()
            .find(|kv| kv.key == key)
            .map(|kv| kv.value.as_str())
    }
}

/// `diagnostic_msgs/msg/DiagnosticArray`: what the plant says about itself on `/diagnostics`
/// (the ROS convention for drivers; rqt_robot_monitor and Foxglove show it).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}
ros_type!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

/// `slew_interfaces/msg/Play`.
///
/// Decoding takes the layout before the per-joint fields too: a Play from a sender built on the
/// old `Play.msg` (or replayed from an old recording) ends after `hold_s`; the fields it lacks
/// take their defaults (no joints: the configured joint; no sync). The five fields of that
/// layout are required.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Play {
    pub command_id: String,
    pub problem_toml: String,
    pub method: String,
    pub start_time: Time,
    pub hold_s: f64,
    pub joints: Vec<String>,
    pub joint_command_ids: Vec<String>,
    pub joint_problems_toml: Vec<String>,
    pub sync: String,
}
ros_type!(Play, "slew_interfaces", "Play");

impl<'de> Deserialize<'de> for Play {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Play, D::Error> {
        const FIELDS: &[&str] = &[
            "command_id",
            "problem_toml",
            "method",
            "start_time",
            "hold_s",
            "joints",
            "joint_command_ids",
            "joint_problems_toml",
            "sync",
        ];
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Play;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("slew_interfaces/msg/Play")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Play, A::Error> {
                use serde::de::Error;
                let missing = |i: usize| A::Error::invalid_length(i, &"the 5 fields of Play");
                let command_id = seq.next_element()?.ok_or_else(|| missing(0))?;
                let problem_toml = seq.next_element()?.ok_or_else(|| missing(1))?;
                let method = seq.next_element()?.ok_or_else(|| missing(2))?;
                let start_time = seq.next_element()?.ok_or_else(|| missing(3))?;
                let hold_s = seq.next_element()?.ok_or_else(|| missing(4))?;
                let mut p = Play {
                    command_id,
                    problem_toml,
                    method,
                    start_time,
                    hold_s,
                    ..Play::default()
                };
                // the per-joint tail: absent (an old sender) means the defaults; the first
                // field that cannot be read ends it
                read_tail(&mut seq, &mut p);
                Ok(p)
            }
        }
        fn read_tail<'de, A: serde::de::SeqAccess<'de>>(seq: &mut A, p: &mut Play) -> Option<()> {
            p.joints = seq.next_element().ok()??;
            p.joint_command_ids = seq.next_element().ok()??;
            p.joint_problems_toml = seq.next_element().ok()??;
            p.sync = seq.next_element().ok()??;
            Some(())
        }
        d.deserialize_struct("Play", FIELDS, V)
    }
}

/// `slew_interfaces/msg/PlaybackStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlaybackStatus {
    pub stamp: Time,
    pub command_id: String,
    pub state: u8,
    pub progress: f64,
    pub ticks_sent: u64,
    pub ticks_late: u64,
    pub ticks_skipped: u64,
    pub ticks_failed: u64,
    pub max_lateness_us: f64,
    pub start_time: Time,
    pub queued: u32,
    pub message: String,
}
ros_type!(PlaybackStatus, "slew_interfaces", "PlaybackStatus");

impl PlaybackStatus {
    pub const STATE_IDLE: u8 = 0;
    pub const STATE_PLAYING: u8 = 1;
    pub const STATE_DONE: u8 = 2;
    pub const STATE_ABORTED: u8 = 3;

    /// The state constant's name, for logs and tables.
    pub fn state_name(state: u8) -> &'static str {
        match state {
            Self::STATE_IDLE => "idle",
            Self::STATE_PLAYING => "playing",
            Self::STATE_DONE => "done",
            Self::STATE_ABORTED => "aborted",
            _ => "unknown",
        }
    }
}

/// `slew_interfaces/msg/Solution`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    pub command_id: String,
    pub method: String,
    pub switch_times: Vec<f64>,
    pub amplitudes: Vec<f64>,
    pub tail_zeros_re: Vec<f64>,
    pub tail_zeros_im: Vec<f64>,
    pub tail_coefficients_re: Vec<f64>,
    pub tail_coefficients_im: Vec<f64>,
    pub tail_powers: Vec<u32>,
    pub final_value: f64,
    pub arrival_time: f64,
    pub pmp: String,
    pub max_residual: f64,
    pub peak_command: f64,
    pub solve_time_us: f64,
    pub notes: Vec<String>,
    pub piece_starts: Vec<f64>,
    pub piece_ends: Vec<f64>,
    pub piece_sizes: Vec<u32>,
    pub piece_coefficients: Vec<f64>,
}
ros_type!(Solution, "slew_interfaces", "Solution");

impl Solution {
    /// Decode a recorded Solution; `legacy` (the recording's schema has no `piece_starts`: it
    /// was written before the message carried polynomial pieces) reads the old layout, whose
    /// payload ends where the piece fields begin, as a Solution without pieces.
    pub fn decode_recorded(payload: &[u8], legacy: bool) -> Result<Solution, crate::CdrError> {
        if !legacy {
            return crate::cdr::decode(payload);
        }
        // the four empty sequences the old layout lacks: up to 3 bytes of padding to a 4-byte
        // boundary and four zero lengths (trailing bytes beyond them are ignored)
        let mut p = payload.to_vec();
        p.extend_from_slice(&[0u8; 3 + 16]);
        crate::cdr::decode(&p)
    }

    /// Whether a `ros2msg` schema text of Solution is the layout before polynomial pieces.
    pub fn is_legacy_schema(schema: &str) -> bool {
        !schema.contains("piece_starts")
    }
}

/// `slew_interfaces/srv/SolveCommand` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveCommandRequest {
    pub problem_toml: String,
    pub method: String,
}

/// `slew_interfaces/srv/SolveCommand` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveCommandResponse {
    pub command_id: String,
    pub switch_times: Vec<f64>,
    pub amplitudes: Vec<f64>,
    pub tail_zeros_re: Vec<f64>,
    pub tail_zeros_im: Vec<f64>,
    pub tail_coefficients_re: Vec<f64>,
    pub tail_coefficients_im: Vec<f64>,
    pub tail_powers: Vec<u32>,
    pub final_value: f64,
    pub arrival_time: f64,
    pub pmp: String,
    pub max_residual: f64,
    pub peak_command: f64,
    pub solve_time_us: f64,
    pub error_kind: String,
    pub error_message: String,
    pub piece_starts: Vec<f64>,
    pub piece_ends: Vec<f64>,
    pub piece_sizes: Vec<u32>,
    pub piece_coefficients: Vec<f64>,
}

impl SolveCommandResponse {
    /// An error response (no command).
    pub fn error(kind: &str, message: impl Into<String>) -> Self {
        SolveCommandResponse {
            error_kind: kind.to_string(),
            error_message: message.into(),
            ..Default::default()
        }
    }

    /// The solution carried by a successful response (`None` when `error_kind` is set). The
    /// response does not carry the method or the notes: `method` is the one requested, `notes`
    /// are empty.
    pub fn solution(&self, method: &str) -> Option<Solution> {
        if !self.error_kind.is_empty() {
            return None;
        }
        let mut s = Solution {
            method: method.to_string(),
            ..Default::default()
        };
        exchange_shared(&mut s, &mut self.clone());
        Some(s)
    }

    /// A successful response carrying `s`.
    pub fn from_solution(s: &Solution) -> Self {
        let mut r = SolveCommandResponse::default();
        exchange_shared(&mut s.clone(), &mut r);
        r
    }
}

/// Swaps the fields a [`Solution`] and a [`SolveCommandResponse`] share: every field of the
/// response but the error, every field of the Solution but `method` and `notes`. The one list
/// of them, for both conversions; the structs themselves keep their `.msg` field order.
fn exchange_shared(s: &mut Solution, r: &mut SolveCommandResponse) {
    use std::mem::swap;
    swap(&mut s.command_id, &mut r.command_id);
    swap(&mut s.switch_times, &mut r.switch_times);
    swap(&mut s.amplitudes, &mut r.amplitudes);
    swap(&mut s.tail_zeros_re, &mut r.tail_zeros_re);
    swap(&mut s.tail_zeros_im, &mut r.tail_zeros_im);
    swap(&mut s.tail_coefficients_re, &mut r.tail_coefficients_re);
    swap(&mut s.tail_coefficients_im, &mut r.tail_coefficients_im);
    swap(&mut s.tail_powers, &mut r.tail_powers);
    swap(&mut s.final_value, &mut r.final_value);
    swap(&mut s.arrival_time, &mut r.arrival_time);
    swap(&mut s.pmp, &mut r.pmp);
    swap(&mut s.max_residual, &mut r.max_residual);
    swap(&mut s.peak_command, &mut r.peak_command);
    swap(&mut s.solve_time_us, &mut r.solve_time_us);
    swap(&mut s.piece_starts, &mut r.piece_starts);
    swap(&mut s.piece_ends, &mut r.piece_ends);
    swap(&mut s.piece_sizes, &mut r.piece_sizes);
    swap(&mut s.piece_coefficients, &mut r.piece_coefficients);
}

#[cfg(test)]
mod tests;
