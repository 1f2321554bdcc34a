//! What the reader checks before it trusts the bytes of a record (any file may be cut or
//! corrupt): a chunk's declared sizes, the records inside a chunk, the CRCs of the data and
//! summary sections (<https://mcap.dev/spec>). Every failure is a reason, reported in
//! [`crate::read::Integrity`]; nothing here panics or allocates more than the file justifies.

use mcap::records::Record;

/// Largest uncompressed chunk the reader decompresses (bytes). slew writes 1 MiB chunks and
/// rosbag2 768 KiB ones by default; the `mcap` crate allocates (and zero-fills) the declared
/// size before decompressing, so a corrupt size must be refused first.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Largest ratio of uncompressed to compressed chunk bytes: zstd's densest block (a 4-byte
/// RLE block for 128 KiB) allows 32768; lz4 at most 255.
const MAX_COMPRESSION_RATIO: u64 = 1 << 15;

/// Refuse a chunk whose declared uncompressed size cannot be right: more than
/// [`MAX_CHUNK_BYTES`], more than [`MAX_COMPRESSION_RATIO`] times its `compressed` bytes (plus
/// a frame header's worth), or, uncompressed, different from its stored bytes. `Ok` holds the
/// largest record the chunk can hold (its larger size).
pub(crate) fn chunk_size(
    h: &mcap::records::ChunkHeader,
    compressed: usize,
) -> Result<usize, String> {
    let (size, compressed) = (h.uncompressed_size, compressed as u64);
    let stored = h.compression.is_empty();
    let bound = if stored {
        compressed
    } else {
        compressed
            .saturating_add(64)
            .saturating_mul(MAX_COMPRESSION_RATIO)
            .min(MAX_CHUNK_BYTES)
    };
    if size > bound || (stored && size != compressed) {
        return Err(format!(
            "declared uncompressed size {size} bytes is impossible for {compressed} {} bytes (at most {bound})",
            if stored { "stored" } else { "compressed" }
        ));
    }
    Ok(size.max(compressed) as usize)
}

/// The records inside the chunk record `raw` (opcode, length, body), its CRC checked before
/// any is returned, none longer than `limit` bytes. (`mcap::read::ChunkReader` has no length
/// limit: a record length inside a chunk whose CRC is 0, i.e. not computed, would make it
/// allocate that many bytes.)
pub(crate) fn chunk_records(raw: &[u8], limit: usize) -> Result<Vec<Record<'static>>, String> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut rd = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    let (mut rest, mut out) = (raw, Vec::new());
    while let Some(event) = rd.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                rd.insert(n).copy_from_slice(&rest[..n]);
                rd.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { opcode, data } => out.push(
                mcap::parse_record(opcode, data)
                    .map_err(|e| e.to_string())?
                    .into_owned(),
            ),
        }
    }
    Ok(out)
}

/// The CRC a record carries of the bytes before it, checked: the data end record's
/// `data_section_crc` (of every byte from the leading magic up to the data end record) and the
/// footer's `summary_crc` (from `summary_start`, or the footer when there is no summary, up to
/// and including the footer's `summary_offset_start`). A CRC of 0 is "not computed". `pos` is
/// the record's offset in `bytes`. `Some` is the problem found.
pub(crate) fn section_crc(r: &Record<'_>, bytes: &[u8], pos: usize) -> Option<String> {
    let (what, saved, covered) = match r {
        Record::DataEnd(d) if d.data_section_crc != 0 => {
            ("data section", d.data_section_crc, bytes.get(..pos))
        }
        Record::Footer(f) if f.summary_crc != 0 => {
            // opcode, length, summary_start, summary_offset_start
            let end = pos + 1 + 8 + 8 + 8;
            let start = match usize::try_from(f.summary_start) {
                Ok(0) => Some(pos),
                Ok(s) if s <= pos => Some(s),
                _ => None,
            };
            (
                "summary",
                f.summary_crc,
                start.and_then(|s| bytes.get(s..end)),
            )
        }
        _ => return None,
    };
    let Some(covered) = covered else {
        return Some(format!(
            "the {what} CRC at byte {pos} covers bytes outside the file"
        ));
    };
    let calculated = crc32fast::hash(covered);
    (calculated != saved).then(|| {
        format!(
            "{what} CRC mismatch at byte {pos}: saved {saved:#010x}, calculated {calculated:#010x}"
        )
    })
}
