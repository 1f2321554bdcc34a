//! `recover`: write a valid, finished MCAP from whatever of a file can be read.
//!
//! Schemas and channels keep their ids, messages keep their order, times, sequence numbers and
//! payload bytes; metadata and attachments are copied. The new file has zstd chunks, message
//! indexes, statistics and a summary, so `mcap::Summary::read`, `ros2 bag info` and indexed
//! readers accept it.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use serde::Serialize;

use crate::error::ReplayError;
use crate::read::{Integrity, MessageRec, Recording};
use crate::writer::create_file;

/// What a recovery wrote.
#[derive(Clone, Debug, Serialize)]
pub struct RecoverReport {
    pub input: String,
    pub output: String,
    pub messages_written: u64,
    pub channels: usize,
    pub schemas: usize,
    /// What the input had lost (see [`Integrity`]).
    pub input_integrity: Integrity,
}

fn create_writer(
    rec: &Recording,
    out: &Path,
) -> Result<mcap::Writer<BufWriter<File>>, ReplayError> {
    let f = create_file(out).map_err(|source| ReplayError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let profile = if rec.profile.is_empty() {
        "ros2"
    } else {
        rec.profile.as_str()
    };
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .library(concat!("slew-recording ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(BufWriter::new(f))?;
    for s in rec.schemas.values() {
        w.add_schema_with_id(s.id, &s.name, &s.encoding, &s.data)?;
    }
    for c in rec.channels.values() {
        let schema = if rec.schemas.contains_key(&c.schema_id) {
            c.schema_id
        } else {
            0
        };
        w.add_channel_with_id(c.id, schema, &c.topic, &c.message_encoding, &c.metadata)?;
    }
    for m in &rec.metadata {
        w.write_metadata(m)?;
    }
    for a in &rec.attachments {
        w.attach(&mcap::Attachment {
            log_time: a.log_time,
            create_time: a.create_time,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: std::borrow::Cow::Borrowed(&a.data),
        })?;
    }
    Ok(w)
}

/// Write `rec`'s schemas, channels, metadata and attachments and the messages produced by
/// `messages` (each with the times given) to a new, finished MCAP at `out`.
pub(crate) fn write_with<'a>(
    rec: &Recording,
    out: &Path,
    messages: impl IntoIterator<Item = (&'a MessageRec, u64, u64)>,
) -> Result<u64, ReplayError> {
    let mut w = create_writer(rec, out)?;
    let mut n = 0u64;
    for (m, log_time, publish_time) in messages {
        if !rec.channels.contains_key(&m.channel_id) {
            continue;
        }
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: m.channel_id,
                sequence: m.sequence,
                log_time,
                publish_time,
            },
            &m.data,
        )?;
        n += 1;
    }
    w.finish()?;
    let mut inner = w.into_inner();
    std::io::Write::flush(&mut inner).map_err(|source| ReplayError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    Ok(n)
}

/// Write everything readable of `rec` to `out` (messages on undefined channels are dropped).
pub fn write_recording(rec: &Recording, out: &Path) -> Result<u64, ReplayError> {
    write_with(
        rec,
        out,
        rec.messages.iter().map(|m| (m, m.log_time, m.publish_time)),
    )
}

/// Read `input` tolerantly and write a valid, finished copy to `output`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, ReplayError> {
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(ReplayError::SameInputAndOutput {
            path: input.to_path_buf(),
        });
    }
    let rec = Recording::read(input)?;
    let n = write_recording(&rec, output)?;
    Ok(RecoverReport {
        input: input.display().to_string(),
        output: output.display().to_string(),
        messages_written: n,
        channels: rec.channels.len(),
        schemas: rec.schemas.len(),
        input_integrity: rec.integrity,
    })
}
