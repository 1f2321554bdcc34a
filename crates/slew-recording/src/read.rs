//! Reading MCAP files record by record, tolerant of truncation.
//!
//! A recorder killed with SIGKILL leaves a file without summary, footer or end magic, and
//! usually with a last chunk cut mid-way. [`Recording::from_bytes`] walks the top-level records
//! itself (`opcode: u8, length: u64 LE, body`, <https://mcap.dev/spec>), hands every complete
//! record to [`mcap::parse_record`], decompresses every complete chunk with
//! [`mcap::read::ChunkReader`], and stops at the first record that does not fit in the file.
//! What could not be read is described by [`Integrity`]: the offset where the file was cut, the
//! time span of a cut chunk, and how many messages the statistics record (when present) counted
//! but were not read.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::{op, Record};
use serde::Serialize;

use crate::checks;
use crate::error::ReplayError;

/// The 8 magic bytes at both ends of an MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A schema record.
#[derive(Clone, Debug, PartialEq)]
pub struct SchemaRec {
    pub id: u16,
    /// `pkg/msg/Type` for ros2msg schemas.
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

/// A channel record.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelRec {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// One message, as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct MessageRec {
    pub channel_id: u16,
    pub sequence: u32,
    /// Receive time, ns since the epoch.
    pub log_time: u64,
    /// Publish (source) time, ns since the epoch; 0 if the writer did not set it.
    pub publish_time: u64,
    /// The payload (for `cdr`: encapsulation header + CDR).
    pub data: Vec<u8>,
}

/// An attachment record.
#[derive(Clone, Debug, PartialEq)]
pub struct AttachmentRec {
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    pub create_time: u64,
    pub data: Vec<u8>,
}

/// A chunk that could not be read (cut by the end of the file, or corrupt).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LostChunk {
    /// Byte offset of the chunk record in the file.
    pub offset: u64,
    /// Log time span of the messages in the chunk (ns), when its header survived.
    pub message_start_time: Option<u64>,
    pub message_end_time: Option<u64>,
    pub reason: String,
}

/// What the reader found about the file's completeness.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Integrity {
    /// File size in bytes.
    pub file_bytes: u64,
    /// Bytes up to the end of the last complete top-level record (the closing magic is not
    /// counted).
    pub bytes_read: u64,
    /// The footer record and the closing magic were found.
    pub finished: bool,
    /// The data end record was found (the writer got as far as the summary).
    pub data_end: bool,
    /// Message count of the statistics record, when the summary survived.
    pub statistics_message_count: Option<u64>,
    /// Messages read.
    pub messages_read: u64,
    /// Offset of the first top-level record that does not fit in the file (or is malformed).
    pub truncated_at: Option<u64>,
    /// Chunks whose messages are lost.
    pub lost_chunks: Vec<LostChunk>,
    /// Other problems (records that failed to parse, messages on unknown channels, ...).
    pub problems: Vec<String>,
}

impl Integrity {
    /// `true` when nothing was lost: finished file, no cut, no lost chunk, no problem (a CRC
    /// that does not match is one), and as many messages read as the statistics count.
    pub fn is_intact(&self) -> bool {
        self.finished
            && self.truncated_at.is_none()
            && self.lost_chunks.is_empty()
            && self.problems.is_empty()
            && self
                .statistics_message_count
                .is_none_or(|n| n == self.messages_read)
    }

    /// Bytes after the last complete record (what the cut cost).
    pub fn bytes_lost(&self) -> u64 {
        if self.truncated_at.is_some() {
            self.file_bytes.saturating_sub(self.bytes_read)
        } else {
            0
        }
    }

    /// One line for humans: `intact`, or what was lost.
    pub fn describe(&self) -> String {
        if self.is_intact() {
            return "intact".into();
        }
        let mut parts = Vec::new();
        if !self.finished {
            parts.push("not finished (no footer: summary, statistics and indexes missing)".into());
        }
        if let Some(at) = self.truncated_at {
            parts.push(format!(
                "cut at byte {at} of {} ({} bytes lost)",
                self.file_bytes,
                self.bytes_lost()
            ));
        }
        for c in &self.lost_chunks {
            let span = match (c.message_start_time, c.message_end_time) {
                (Some(a), Some(b)) => format!(
                    ", messages logged {} to {}",
                    crate::timestamp::utc(a),
                    crate::timestamp::utc(b)
                ),
                _ => String::new(),
            };
            parts.push(format!(
                "chunk at byte {} lost ({}{span})",
                c.offset, c.reason
            ));
        }
        if let Some(n) = self.statistics_message_count {
            if n != self.messages_read {
                parts.push(format!(
                    "statistics count {n} messages, {} read",
                    self.messages_read
                ));
            }
        }
        parts.extend(self.problems.iter().cloned());
        parts.join("; ")
    }
}

/// A recording read into memory.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    pub profile: String,
    pub library: String,
    pub schemas: BTreeMap<u16, SchemaRec>,
    pub channels: BTreeMap<u16, ChannelRec>,
    /// Messages in file order.
    pub messages: Vec<MessageRec>,
    pub metadata: Vec<mcap::records::Metadata>,
    pub attachments: Vec<AttachmentRec>,
    pub integrity: Integrity,
}

fn mcap_in_dir(dir: &Path) -> Result<std::path::PathBuf, ReplayError> {
    let rd = std::fs::read_dir(dir).map_err(|source| ReplayError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut found: Vec<std::path::PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    match found.len() {
        1 => Ok(found.remove(0)),
        n => Err(ReplayError::NotMcap(format!(
            "{} is a directory with {n} .mcap files (expected exactly one)",
            dir.display()
        ))),
    }
}

fn le_u64(b: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(..8)?.try_into().ok()?))
}

impl Recording {
    /// Read a file (see [`Recording::from_bytes`]). A rosbag2 directory holding exactly one
    /// `.mcap` file is read as that file.
    pub fn read(path: &Path) -> Result<Recording, ReplayError> {
        let file = if path.is_dir() {
            mcap_in_dir(path)?
        } else {
            path.to_path_buf()
        };
        let bytes = std::fs::read(&file).map_err(|source| ReplayError::Read {
            path: file.clone(),
            source,
        })?;
        Recording::from_bytes(&bytes)
    }

    /// Read every complete record of an MCAP file held in memory. Fails only when the bytes
    /// are not MCAP at all; everything lost after the start is reported in
    /// [`Recording::integrity`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Recording, ReplayError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(ReplayError::NotMcap(format!(
                "the first {} bytes are not {:?}",
                MAGIC.len(),
                String::from_utf8_lossy(MAGIC)
            )));
        }
        let mut rec = Recording::default();
        rec.integrity.file_bytes = bytes.len() as u64;
        let mut pos = MAGIC.len();
        rec.integrity.bytes_read = pos as u64;
        loop {
            if rec.integrity.finished {
                let rest = &bytes[pos..];
                if rest != MAGIC {
                    rec.integrity.problems.push(if MAGIC.starts_with(rest) {
                        format!("the closing magic is cut ({} of 8 bytes)", rest.len())
                    } else {
                        format!(
                            "the {} bytes after the footer are not the closing magic",
                            rest.len()
                        )
                    });
                }
                break;
            }
            if pos == bytes.len() {
                // clean end without footer and magic: cut exactly between records
                rec.integrity.truncated_at = Some(pos as u64);
                break;
            }
            let Some(hdr) = bytes.get(pos..pos + 9) else {
                rec.integrity.truncated_at = Some(pos as u64);
                break;
            };
            let opcode = hdr[0];
            let len = le_u64(&hdr[1..]).unwrap_or(u64::MAX);
            let body_start = pos + 9;
            let available = (bytes.len() - body_start) as u64;
            if len > available {
                rec.integrity.truncated_at = Some(pos as u64);
                if opcode == op::CHUNK {
                    let body = &bytes[body_start..];
                    // the mcap crate writes a chunk's length (and times) as placeholders and
                    // fills them in when the chunk is closed: u64::MAX = still open
                    let open = len == u64::MAX;
                    let time = |t: Option<u64>| t.filter(|&t| !open && t != 0);
                    rec.integrity.lost_chunks.push(LostChunk {
                        offset: pos as u64,
                        message_start_time: time(le_u64(body)),
                        message_end_time: time(body.get(8..).and_then(le_u64)),
                        reason: if open {
                            format!(
                                "chunk still open when the writer stopped ({available} bytes on disk; its messages were buffered in the writer)"
                            )
                        } else {
                            format!("cut by the end of the file: {available} of {len} bytes present")
                        },
                    });
                }
                break;
            }
            let body = &bytes[body_start..body_start + len as usize];
            let next = body_start + len as usize;
            match mcap::parse_record(opcode, body) {
                Ok(r) => {
                    if let Some(p) = checks::section_crc(&r, bytes, pos) {
                        rec.integrity.problems.push(p);
                    }
                    rec.take_top_level(r, pos as u64, &bytes[pos..next])
                }
                Err(e) => {
                    if opcode == op::CHUNK {
                        rec.integrity.lost_chunks.push(LostChunk {
                            offset: pos as u64,
                            message_start_time: le_u64(body),
                            message_end_time: body.get(8..).and_then(le_u64),
                            reason: e.to_string(),
                        });
                    } else {
                        rec.integrity
                            .problems
                            .push(format!("record {opcode:#04x} at byte {pos}: {e}"));
                    }
                }
            }
            pos = next;
            rec.integrity.bytes_read = pos as u64;
        }
        rec.integrity.messages_read = rec.messages.len() as u64;
        let unknown = rec
            .messages
            .iter()
            .filter(|m| !rec.channels.contains_key(&m.channel_id))
            .count();
        if unknown > 0 {
            rec.integrity
                .problems
                .push(format!("{unknown} messages on channels never defined"));
        }
        Ok(rec)
    }

    /// Take a top-level record `r`, read at `offset` from the bytes `raw` (opcode, length and
    /// body).
    fn take_top_level(&mut self, r: Record<'_>, offset: u64, raw: &[u8]) {
        match r {
            Record::Header(h) => {
                self.profile = h.profile;
                self.library = h.library;
            }
            Record::Footer(_) => self.integrity.finished = true,
            Record::DataEnd(_) => self.integrity.data_end = true,
            Record::Statistics(s) => {
                self.integrity.statistics_message_count = Some(s.message_count)
            }
            Record::Chunk { header, data } => {
                let span = (header.message_start_time, header.message_end_time);
                let result = checks::chunk_size(&header, data.len())
                    .and_then(|limit| checks::chunk_records(raw, limit));
                match result {
                    Ok(inner) => {
                        for r in inner {
                            self.take_record(r);
                        }
                    }
                    Err(reason) => self.integrity.lost_chunks.push(LostChunk {
                        offset,
                        message_start_time: Some(span.0),
                        message_end_time: Some(span.1),
                        reason,
                    }),
                }
            }
            other => self.take_record(other),
        }
    }

    fn take_record(&mut self, r: Record<'_>) {
        match r {
            Record::Schema { header, data } => {
                self.schemas.entry(header.id).or_insert(SchemaRec {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                });
            }
            Record::Channel(c) => {
                self.channels.entry(c.id).or_insert(ChannelRec {
                    id: c.id,
                    schema_id: c.schema_id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                });
            }
            Record::Message { header, data } => self.messages.push(MessageRec {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time: header.log_time,
                publish_time: header.publish_time,
                data: data.into_owned(),
            }),
            Record::Metadata(m) => self.metadata.push(m),
            Record::Attachment { header, data, .. } => self.attachments.push(AttachmentRec {
                name: header.name,
                media_type: header.media_type,
                log_time: header.log_time,
                create_time: header.create_time,
                data: data.into_owned(),
            }),
            // indexes and summary records are rebuilt by writers; nothing to keep
            _ => {}
        }
    }

    /// The channel of a topic (the first, if a topic has several).
    pub fn channel_of(&self, topic: &str) -> Option<&ChannelRec> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// The schema name (ROS type, `pkg/msg/Type`) of a channel; empty without schema.
    pub fn type_of(&self, channel_id: u16) -> &str {
        self.channels
            .get(&channel_id)
            .and_then(|c| self.schemas.get(&c.schema_id))
            .map(|s| s.name.as_str())
            .unwrap_or("")
    }

    /// The messages of one channel, in file order.
    pub fn channel_messages(&self, channel_id: u16) -> impl Iterator<Item = &MessageRec> {
        self.messages
            .iter()
            .filter(move |m| m.channel_id == channel_id)
    }

    /// The messages of one topic, in file order.
    pub fn topic_messages<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a MessageRec> {
        self.messages.iter().filter(move |m| {
            self.channels
                .get(&m.channel_id)
                .is_some_and(|c| c.topic == topic)
        })
    }

    /// First and last log time over all messages (ns).
    pub fn time_span(&self) -> Option<(u64, u64)> {
        let lo = self.messages.iter().map(|m| m.log_time).min()?;
        let hi = self.messages.iter().map(|m| m.log_time).max()?;
        Some((lo, hi))
    }
}

/// The time of a message used for physical timing: the publish (source) time when the writer
/// set it, else the log (receive) time.
pub fn event_time(m: &MessageRec) -> u64 {
    if m.publish_time != 0 {
        m.publish_time
    } else {
        m.log_time
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_non_mcap() {
        assert!(matches!(
            Recording::from_bytes(b"hello world, not mcap"),
            Err(ReplayError::NotMcap(_))
        ));
    }

    #[test]
    fn magic_only_is_a_cut_file() {
        let r = Recording::from_bytes(MAGIC).unwrap();
        assert_eq!(r.integrity.truncated_at, Some(8));
        assert!(!r.integrity.finished);
        assert!(r.messages.is_empty());
    }
}
