//! MCAP recorder with the rosbag2 (`ros2` profile) conventions.
//!
//! - channels: message encoding `cdr`; payload = 4-byte encapsulation header `00 01 00 00`, then
//!   little-endian CDR (what rosbag2 stores);
//! - schemas: encoding `ros2msg`, named `pkg/msg/Type`, text from [`crate::schema`];
//! - channel metadata `offered_qos_profiles`: the publisher's QoS in rosbag2's YAML form;
//! - message `log_time` = receive time, `publish_time` = the DDS source timestamp (as rosbag2
//!   records the sample's `send_timestamp`; slew's playback sets it to the time of each
//!   setpoint's tick, so there it is the setpoint's data time), `sequence` = the DDS sequence
//!   number (both times in ns since the Unix epoch; the reader's [`crate::read::event_time`]
//!   falls back to `log_time` where `publish_time` is 0);
//! - zstd chunks (closed by size, or by [`Recorder::flush`]: the record node closes one at
//!   least every `recorder.chunk_interval_s`), message indexes, statistics and summary,
//!   written by [`Recorder::finish`]
//!   (called on normal end and on SIGINT/SIGTERM by the `record` node), see
//!   <https://mcap.dev/spec> and <https://mcap.dev/spec/registry>.
//!
//! ```no_run
//! use slew_recording::writer::RecorderOptions;
//! let mut rec = RecorderOptions::new().zstd_level(3).create("out.mcap".as_ref())?;
//! let ch = rec.add_channel("/gimbal/commands", "std_msgs/msg/Float64MultiArray", None)?;
//! rec.write(ch, 1, 1_000, 900, &[0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])?;
//! let summary = rec.finish()?;
//! # Ok::<(), slew_recording::writer::RecorderError>(())
//! ```

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use slew_msgs::qos::{offered_qos_yaml, QosSetting};
use slew_msgs::schema::{self, SchemaError};

/// Recorder errors.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error("cannot create {path}: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error(transparent)]
    Schema(#[from] SchemaError),
    #[error("unknown channel id {0}")]
    UnknownChannel(u16),
    #[error("the recorder was already finished")]
    Finished,
}

/// Options of a recording (a builder, like `mcap::WriteOptions`).
#[derive(Clone, Debug)]
pub struct RecorderOptions {
    zstd_level: u32,
    chunk_size: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self::new()
    }
}

impl RecorderOptions {
    /// zstd level 3, 1 MiB chunks.
    pub fn new() -> Self {
        RecorderOptions {
            zstd_level: 3,
            chunk_size: 1 << 20,
        }
    }

    /// zstd compression level of the chunks; 0 writes uncompressed chunks.
    pub fn zstd_level(mut self, level: u32) -> Self {
        self.zstd_level = level;
        self
    }

    /// Target uncompressed chunk size in bytes.
    pub fn chunk_size(mut self, bytes: u64) -> Self {
        self.chunk_size = bytes.max(1024);
        self
    }

    /// Create the file (and its parent directory) and write the MCAP header.
    pub fn create(&self, path: &Path) -> Result<Recorder, RecorderError> {
        let f = create_file(path).map_err(|source| RecorderError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let compression = (self.zstd_level > 0).then_some(mcap::Compression::Zstd);
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("slew-bus ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(self.zstd_level)
            .chunk_size(Some(self.chunk_size))
            .create(BufWriter::new(f))?;
        Ok(Recorder {
            writer: Some(writer),
            path: path.to_path_buf(),
            schemas: HashMap::new(),
            counts: BTreeMap::new(),
            topics: HashMap::new(),
        })
    }
}

/// An open recording.
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    schemas: HashMap<String, u16>,
    counts: BTreeMap<u16, u64>,
    topics: HashMap<u16, String>,
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordSummary {
    pub path: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

impl RecordSummary {
    /// All messages.
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

impl Recorder {
    /// Add a channel for `topic` of ROS type `type_name` (`pkg/msg/Type`), with its schema
    /// (added once per type) and the publisher's QoS as `offered_qos_profiles`.
    pub fn add_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        offered_qos: Option<&QosSetting>,
    ) -> Result<u16, RecorderError> {
        let w = self.writer.as_mut().ok_or(RecorderError::Finished)?;
        let schema_id = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let text = schema::ros2msg_schema(type_name)?;
                let id = w.add_schema(type_name, "ros2msg", text.as_bytes())?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let mut md = BTreeMap::new();
        md.insert(
            "offered_qos_profiles".to_string(),
            offered_qos.map(offered_qos_yaml).unwrap_or_default(),
        );
        let id = w.add_channel(schema_id, topic, "cdr", &md)?;
        self.counts.entry(id).or_insert(0);
        self.topics.insert(id, topic.to_string());
        Ok(id)
    }

    /// Write one message (`payload` = encapsulation header + CDR).
    pub fn write(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        payload: &[u8],
    ) -> Result<(), RecorderError> {
        let w = self.writer.as_mut().ok_or(RecorderError::Finished)?;
        let count = self
            .counts
            .get_mut(&channel)
            .ok_or(RecorderError::UnknownChannel(channel))?;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence,
                log_time: log_time_ns,
                publish_time: publish_time_ns,
            },
            payload,
        )?;
        *count += 1;
        Ok(())
    }

    /// Close the current chunk (if it holds anything) and write it through to the file: what
    /// a crash loses afterwards is only what comes later (`slew recover` restores a file that
    /// has chunks but no summary).
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.writer
            .as_mut()
            .ok_or(RecorderError::Finished)?
            .flush()?;
        Ok(())
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write the summary (statistics, indexes) and footer and flush the file. Idempotent in
    /// effect: a second call returns [`RecorderError::Finished`].
    pub fn finish(&mut self) -> Result<RecordSummary, RecorderError> {
        let mut w = self.writer.take().ok_or(RecorderError::Finished)?;
        w.finish()?;
        let mut inner = w.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| RecorderError::Create {
            path: self.path.clone(),
            source,
        })?;
        Ok(RecordSummary {
            path: self.path.clone(),
            messages: self
                .counts
                .iter()
                .map(|(id, n)| (self.topics.get(id).cloned().unwrap_or_default(), *n))
                .collect(),
        })
    }
}

/// Creates the directory `path` is to be written in, if it names one that is missing.
pub(crate) fn create_parent_dir(path: &Path) -> std::io::Result<()> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir),
        None => Ok(()),
    }
}

/// Creates (or truncates) the file `path`, and its parent directory first.
pub(crate) fn create_file(path: &Path) -> std::io::Result<File> {
    create_parent_dir(path)?;
    File::create(path)
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.writer.is_some() {
            if let Err(e) = self.finish() {
                tracing::error!("finishing {}: {e}", self.path.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use slew_msgs::{cdr, Float64MultiArray, JointState};

    #[test]
    fn writes_a_readable_ros2_mcap() {
        let dir = std::env::temp_dir().join(format!("slew-rec-test-{}", std::process::id()));
        let path = dir.join("t.mcap");
        let mut rec = RecorderOptions::new().create(&path).unwrap();
        let q = QosSetting {
            reliability: slew_msgs::qos::Reliability::Reliable,
            durability: slew_msgs::qos::Durability::Volatile,
            depth: 8,
            when_full: slew_msgs::qos::WhenFull::Fail,
        };
        let c1 = rec
            .add_channel(
                "/gimbal/commands",
                "std_msgs/msg/Float64MultiArray",
                Some(&q),
            )
            .unwrap();
        let c2 = rec
            .add_channel("/joint_states", "sensor_msgs/msg/JointState", Some(&q))
            .unwrap();
        for i in 0..100u32 {
            let m = Float64MultiArray {
                data: vec![f64::from(i)],
                ..Default::default()
            };
            let p = cdr::encode(&m).unwrap();
            rec.write(c1, i + 1, 1000 + u64::from(i), 999, &p).unwrap();
        }
        let js = JointState {
            name: vec!["a".into()],
            position: vec![0.5],
            ..Default::default()
        };
        rec.write(c2, 1, 5000, 4000, &cdr::encode(&js).unwrap())
            .unwrap();
        assert!(matches!(
            rec.write(77, 1, 1, 1, &[]),
            Err(RecorderError::UnknownChannel(77))
        ));
        let s = rec.finish().unwrap();
        assert_eq!(s.total(), 101);
        assert!(matches!(rec.finish(), Err(RecorderError::Finished)));

        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, 101);
        assert_eq!(stats.channel_count, 2);
        let mut n = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(m.channel.message_encoding, "cdr");
            assert!(m.channel.metadata["offered_qos_profiles"].contains("reliability: 1"));
            if m.channel.topic == "/joint_states" {
                let back: JointState = cdr::decode(&m.data).unwrap();
                assert_eq!(back, js);
                assert_eq!(m.publish_time, 4000);
            }
            n += 1;
        }
        assert_eq!(n, 101);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
