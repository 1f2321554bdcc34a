//! Serde mirrors of the ROS 2 messages slew records, and the `cdr` payload codec.
//!
//! CDR is positional: every struct lists the fields of its `.msg` in order (the same layout as
//! `slew_bus::msgs`; this crate keeps its own copy so that reading recordings does not pull in
//! the DDS stack). The CDR itself is done by the `cdr-encoding` crate (the one RustDDS uses).
//! A payload is the 4-byte encapsulation header (`00 01 00 00` = CDR little endian,
//! `00 00 00 00` = CDR big endian) followed by the CDR body.

use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch (negative clamps to 0).
    pub fn to_nanos(self) -> u64 {
        if self.sec < 0 {
            return 0;
        }
        self.sec as u64 * 1_000_000_000 + u64::from(self.nanosec.min(999_999_999))
    }

    /// From nanoseconds since the epoch.
    pub fn from_nanos(ns: u64) -> Time {
        Time {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// The all-zero time ("not set").
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray` (the setpoints on `/gimbal/commands`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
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

impl PlaybackStatus {
    pub const STATE_IDLE: u8 = 0;
    pub const STATE_PLAYING: u8 = 1;
    pub const STATE_DONE: u8 = 2;
    pub const STATE_ABORTED: u8 = 3;

    /// The name of a state constant.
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

/// `slew_interfaces/msg/Solution` (on `/slew/solutions`).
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
}

/// A `cdr` payload that could not be decoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CdrError {
    #[error("payload of {0} bytes is shorter than the 4-byte encapsulation header")]
    Short(usize),
    #[error("unsupported encapsulation kind {0:#04x} (only plain CDR is supported)")]
    Encapsulation(u8),
    #[error("CDR: {0}")]
    Decode(String),
}

/// Decode a `cdr` payload (encapsulation header + CDR body, either byte order).
pub fn decode<M: DeserializeOwned>(payload: &[u8]) -> Result<M, CdrError> {
    if payload.len() < 4 {
        return Err(CdrError::Short(payload.len()));
    }
    let body = &payload[4..];
    let r = match (payload[0], payload[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        (_, k) => return Err(CdrError::Encapsulation(k)),
    };
    r.map(|(m, _)| m)
        .map_err(|e| CdrError::Decode(e.to_string()))
}

/// Encode a message as a `cdr` payload (`00 01 00 00` + little-endian CDR).
pub fn encode<M: Serialize>(m: &M) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(m)
        .map_err(|e| CdrError::Decode(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float64_multi_array_layout_matches_rosbag2() {
        let m = Float64MultiArray {
            layout: MultiArrayLayout::default(),
            data: vec![1.5, -2.0],
        };
        let p = encode(&m).unwrap();
        assert_eq!(&p[..4], &[0, 1, 0, 0]);
        // dim length, data_offset, data length, 4 bytes padding to 8, two f64
        assert_eq!(&p[4..16], &[0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(p.len(), 4 + 12 + 4 + 16);
        assert_eq!(decode::<Float64MultiArray>(&p).unwrap(), m);
    }

    #[test]
    fn bad_payloads_say_why() {
        assert_eq!(decode::<JointState>(&[0, 1]), Err(CdrError::Short(2)));
        assert_eq!(
            decode::<JointState>(&[0, 7, 0, 0, 1]),
            Err(CdrError::Encapsulation(7))
        );
        assert!(matches!(
            decode::<JointState>(&[0, 1, 0, 0, 255, 255, 255, 255]),
            Err(CdrError::Decode(_))
        ));
    }
}
