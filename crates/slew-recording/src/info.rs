//! `info`: what a recording holds, like `ros2 bag info`.

use std::fmt::Write as _;

use serde::Serialize;

use crate::read::{Integrity, Recording};
use crate::timestamp::utc;

/// One channel.
#[derive(Clone, Debug, Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    /// ROS type (schema name), e.g. `sensor_msgs/msg/JointState`.
    #[serde(rename = "type")]
    pub type_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub messages: u64,
    /// Mean rate over the channel's own first..last log time (Hz); null for < 2 messages.
    pub rate_hz: Option<f64>,
    /// The channel carries rosbag2's `offered_qos_profiles` metadata.
    pub has_offered_qos: bool,
}

/// One command recorded on `/slew/solutions`.
#[derive(Clone, Debug, Serialize)]
pub struct CommandInfo {
    pub command_id: String,
    pub method: String,
    /// t_n (s).
    pub arrival_time_s: f64,
    /// Switch times of the pulse train (including t_0 = 0).
    pub switches: usize,
    pub tail_terms: usize,
    pub final_value: f64,
    pub pmp: String,
    pub max_residual: f64,
}

/// The summary of a recording.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    pub file: String,
    pub profile: String,
    pub library: String,
    pub file_bytes: u64,
    pub messages: u64,
    /// First and last log time (ns since the epoch), null when there is no message.
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub start_utc: Option<String>,
    pub end_utc: Option<String>,
    pub duration_s: f64,
    pub channels: Vec<ChannelInfo>,
    pub commands: Vec<CommandInfo>,
    pub metadata_records: usize,
    pub attachments: usize,
    pub integrity: Integrity,
}

/// The commands recorded on `solutions_topic` (each id once, the last recorded wins).
pub fn commands(rec: &Recording, solutions_topic: &str) -> Vec<CommandInfo> {
    let mut out: Vec<CommandInfo> = Vec::new();
    for r in crate::analysis::recorded_solutions(rec, solutions_topic) {
        let Ok(s) = r else {
            continue;
        };
        let c = CommandInfo {
            command_id: s.command_id.clone(),
            method: s.method.clone(),
            arrival_time_s: s.arrival_time,
            switches: s.switch_times.len(),
            tail_terms: s.tail_powers.len(),
            final_value: s.final_value,
            pmp: s.pmp.clone(),
            max_residual: s.max_residual,
        };
        match out.iter_mut().find(|o| o.command_id == c.command_id) {
            Some(o) => *o = c,
            None => out.push(c),
        }
    }
    out
}

/// Summarise a recording.
pub fn info(rec: &Recording, file: &str, solutions_topic: &str) -> Info {
    let span = rec.time_span();
    let channels = rec
        .channels
        .values()
        .map(|c| {
            let times: Vec<u64> = rec.channel_messages(c.id).map(|m| m.log_time).collect();
            let n = times.len() as u64;
            let rate_hz = match (times.iter().min(), times.iter().max()) {
                (Some(a), Some(b)) if n >= 2 && b > a => {
                    Some((n - 1) as f64 / ((b - a) as f64 / 1e9))
                }
                _ => None,
            };
            let schema = rec.schemas.get(&c.schema_id);
            ChannelInfo {
                id: c.id,
                topic: c.topic.clone(),
                type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                messages: n,
                rate_hz,
                has_offered_qos: c.metadata.contains_key("offered_qos_profiles"),
            }
        })
        .collect();
    Info {
        file: file.to_string(),
        profile: rec.profile.clone(),
        library: rec.library.clone(),
        file_bytes: rec.integrity.file_bytes,
        messages: rec.messages.len() as u64,
        start_ns: span.map(|s| s.0),
        end_ns: span.map(|s| s.1),
        start_utc: span.map(|s| utc(s.0)),
        end_utc: span.map(|s| utc(s.1)),
        duration_s: span.map(|(a, b)| (b - a) as f64 / 1e9).unwrap_or(0.0),
        channels,
        commands: commands(rec, solutions_topic),
        metadata_records: rec.metadata.len(),
        attachments: rec.attachments.len(),
        integrity: rec.integrity.clone(),
    }
}

impl Info {
    /// The human-readable table.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "Files:             {}", self.file);
        let _ = writeln!(
            s,
            "Bag size:          {:.1} KiB",
            self.file_bytes as f64 / 1024.0
        );
        let _ = writeln!(
            s,
            "Profile:           {} (written by {})",
            if self.profile.is_empty() {
                "(none)"
            } else {
                &self.profile
            },
            if self.library.is_empty() {
                "?"
            } else {
                &self.library
            }
        );
        let _ = writeln!(s, "Duration:          {:.3} s", self.duration_s);
        let _ = writeln!(
            s,
            "Start:             {}",
            self.start_utc.as_deref().unwrap_or("-")
        );
        let _ = writeln!(
            s,
            "End:               {}",
            self.end_utc.as_deref().unwrap_or("-")
        );
        let _ = writeln!(s, "Messages:          {}", self.messages);
        let _ = writeln!(s, "Integrity:         {}", self.integrity.describe());
        let _ = writeln!(s, "Topic information:");
        for c in &self.channels {
            let _ = writeln!(
                s,
                "  Topic: {} | Type: {} | Count: {} | Rate: {} | Serialization: {}{}",
                c.topic,
                c.type_name,
                c.messages,
                c.rate_hz
                    .map(|r| format!("{r:.1} Hz"))
                    .unwrap_or_else(|| "-".into()),
                c.message_encoding,
                if c.has_offered_qos {
                    ""
                } else {
                    " | no QoS metadata"
                }
            );
        }
        if !self.commands.is_empty() {
            let _ = writeln!(s, "Commands (/slew/solutions):");
            for c in &self.commands {
                let _ = writeln!(
                    s,
                    "  {} {}: t_n = {:.4} s, {} switches, {} tail terms, final {:.6}, pmp {}",
                    c.command_id,
                    c.method,
                    c.arrival_time_s,
                    c.switches,
                    c.tail_terms,
                    c.final_value,
                    c.pmp
                );
            }
        }
        s
    }
}
