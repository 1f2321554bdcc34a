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
use crate::read::{AttachmentRec, Integrity, MessageRec, Recording};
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

/// Add `metadata` records and `attachments` to the finished recording at `path`, so the file
/// explains itself (what `slew tune` identified and recommended). MCAP has no append once a
/// file is finished, so the file is written again beside itself (everything kept as
/// [`recover`] keeps it) and renamed over the original only once the copy holds every
/// message: a failure leaves the original as it was. Refused for a file that is not intact.
pub fn annotate(
    path: &Path,
    metadata: Vec<mcap::records::Metadata>,
    attachments: Vec<AttachmentRec>,
) -> Result<u64, ReplayError> {
    let mut rec = Recording::read(path)?;
    if !rec.integrity.is_intact() {
        return Err(ReplayError::NotMcap(format!(
            "{} is not intact ({}): recover it first",
            path.display(),
            rec.integrity.describe()
        )));
    }
    rec.metadata.extend(metadata);
    rec.attachments.extend(attachments);
    let tmp = path.with_extension("mcap.annotating");
    let n = write_recording(&rec, &tmp)?;
    let expected = rec.messages.len() as u64;
    if n != expected {
        let _ = std::fs::remove_file(&tmp);
        return Err(ReplayError::NotMcap(format!(
            "{}: the annotated copy holds {n} of {expected} messages; the original is kept",
            path.display()
        )));
    }
    std::fs::rename(&tmp, path).map_err(|source| ReplayError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(n)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::RecorderOptions;
    use slew_msgs::{cdr, Float64MultiArray};

    #[test]
    fn annotate_adds_metadata_and_attachments_and_keeps_every_message() {
        let dir = std::env::temp_dir().join(format!("slew-annotate-{}", std::process::id()));
        let path = dir.join("a.mcap");
        let mut rec = RecorderOptions::new().create(&path).unwrap();
        let ch = rec
            .add_channel("/gimbal/commands", "std_msgs/msg/Float64MultiArray", None)
            .unwrap();
        for i in 0..50u32 {
            let m = Float64MultiArray {
                data: vec![f64::from(i)],
                ..Default::default()
            };
            let t = 1_000 + u64::from(i);
            rec.write(ch, i + 1, t + 7, t, &cdr::encode(&m).unwrap())
                .unwrap();
        }
        rec.finish().unwrap();
        let before = Recording::read(&path).unwrap();
        let meta = mcap::records::Metadata {
            name: "slew.tune".into(),
            metadata: [("after_kind".to_string(), "zvd".to_string())].into(),
        };
        let att = AttachmentRec {
            name: "identified.json".into(),
            media_type: "application/json".into(),
            log_time: 5,
            create_time: 5,
            data: b"{\"modes\": []}".to_vec(),
        };
        assert_eq!(
            annotate(&path, vec![meta.clone()], vec![att.clone()]).unwrap(),
            50
        );
        let after = Recording::read(&path).unwrap();
        assert!(after.integrity.is_intact());
        assert_eq!(after.metadata, vec![meta]);
        assert_eq!(after.attachments.len(), 1);
        assert_eq!(after.attachments[0].data, att.data);
        assert_eq!(after.attachments[0].name, att.name);
        let key = |r: &Recording| -> Vec<(u32, u64, u64, Vec<u8>)> {
            r.messages
                .iter()
                .map(|m| (m.sequence, m.log_time, m.publish_time, m.data.clone()))
                .collect()
        };
        assert_eq!(key(&after), key(&before));
        // the index readers accept it: a summary with the new records counted
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(
            (
                stats.message_count,
                stats.metadata_count,
                stats.attachment_count
            ),
            (50, 1, 1)
        );
        assert!(!path.with_extension("mcap.annotating").exists());
        // a file that is not MCAP is refused and left alone
        let bad = dir.join("bad.mcap");
        std::fs::write(&bad, b"not an mcap").unwrap();
        assert!(annotate(&bad, vec![], vec![]).is_err());
        assert_eq!(std::fs::read(&bad).unwrap(), b"not an mcap");
        let _ = std::fs::remove_dir_all(dir);
    }
}
