//! `Recording::from_bytes` and `recover` on the shipped `recordings/mace-demo.mcap` cut and
//! corrupted in every offset class: never a panic; the result is a named error
//! ([`ReplayError`]) or a recording whose [`Integrity`] reports the loss, and never different
//! messages reported as intact.
//!
//! The offset classes come from the file's actual records (walked here as the MCAP spec lays
//! them out): the leading magic, the header record, a chunk's record header (opcode + length),
//! a chunk's own header (times, sizes, CRC, compression), a chunk's compressed data, a message
//! index, the data end record, the summary (schemas, channels, statistics, indexes, summary
//! offsets), the footer and the closing magic.
//!
//! Inputs (`SLEW_FUZZ_CASES`, default 2000, sets `N`): [`cut_in_every_class`] N random cuts
//! plus every record boundary of the file (start, start + 1, start + 9 and end − 1 of each
//! record); [`corrupt_in_every_class`] N random corruptions (1 to 4 bytes xored, or an 8-byte
//! field set to 0, `u64::MAX` or a large value); [`recover_what_can_be_read`] N / 20 cuts or
//! corruptions, each recovered to a file and read back.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::TestCaseError;
use slew_fuzz::{cases, runner};
use slew_recording::read::{Recording, MAGIC};
use slew_recording::ReplayError;

/// Where a byte of the file is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Class {
    Magic,
    Header,
    ChunkRecordHeader,
    ChunkHeader,
    ChunkData,
    MessageIndex,
    DataEnd,
    Summary,
    Footer,
    EndMagic,
}

const CLASSES: [Class; 10] = [
    Class::Magic,
    Class::Header,
    Class::ChunkRecordHeader,
    Class::ChunkHeader,
    Class::ChunkData,
    Class::MessageIndex,
    Class::DataEnd,
    Class::Summary,
    Class::Footer,
    Class::EndMagic,
];

/// The bytes of each class, in file order.
type Regions = Vec<(Class, Range<usize>)>;

struct File {
    bytes: Vec<u8>,
    full: Recording,
    regions: Regions,
    /// Start offsets of the top-level records.
    records: Vec<Range<usize>>,
}

fn u64_at(b: &[u8], at: usize) -> usize {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap()) as usize
}

/// The file's bytes by class, walked record by record (opcode u8, length u64, body).
fn regions(b: &[u8]) -> (Regions, Vec<Range<usize>>) {
    let mut out = vec![(Class::Magic, 0..8)];
    let mut records = Vec::new();
    let mut pos = 8;
    let mut summary = false;
    while pos + 9 <= b.len() {
        let (op, len) = (b[pos], u64_at(b, pos + 1));
        let end = pos + 9 + len;
        records.push(pos..end);
        match op {
            0x01 => out.push((Class::Header, pos..end)),
            0x06 => {
                // start, end time, uncompressed size (u64 ×3), crc (u32), compression
                // (u32 length + text), compressed size (u64), data
                let body = pos + 9;
                let clen = u32::from_le_bytes(b[body + 28..body + 32].try_into().unwrap());
                let data = body + 32 + clen as usize + 8;
                out.push((Class::ChunkRecordHeader, pos..body));
                out.push((Class::ChunkHeader, body..data));
                out.push((Class::ChunkData, data..end));
            }
            0x07 => out.push((Class::MessageIndex, pos..end)),
            0x0F => {
                out.push((Class::DataEnd, pos..end));
                summary = true;
            }
            0x02 => out.push((Class::Footer, pos..end)),
            _ if summary => out.push((Class::Summary, pos..end)),
            op => panic!("unexpected top-level record {op:#04x} at {pos}"),
        }
        pos = end;
    }
    out.push((Class::EndMagic, pos..b.len()));
    (out, records)
}

fn shipped() -> &'static File {
    static FILE: OnceLock<File> = OnceLock::new();
    FILE.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/mace-demo.mcap");
        let bytes = std::fs::read(path).unwrap();
        let full = Recording::from_bytes(&bytes).unwrap();
        assert!(full.integrity.is_intact(), "{}", full.integrity.describe());
        let (regions, records) = regions(&bytes);
        for c in CLASSES {
            assert!(regions.iter().any(|(k, _)| *k == c), "no {c:?} in the file");
        }
        File {
            bytes,
            full,
            regions,
            records,
        }
    })
}

/// An offset in class `c`: `which` picks the region, `at` the byte in it.
fn offset_in(f: &File, c: Class, which: Index, at: Index) -> (usize, Range<usize>) {
    let rs: Vec<&Range<usize>> = f
        .regions
        .iter()
        .filter(|(k, _)| *k == c)
        .map(|(_, r)| r)
        .collect();
    let r = rs[which.index(rs.len())].clone();
    (r.start + at.index(r.len()), r)
}

/// The property of every damaged file: a named error, or a reported loss, or exactly the
/// messages, channels and schemas of the intact file.
fn named_or_reported(f: &File, r: Result<Recording, ReplayError>) -> Result<(), TestCaseError> {
    match r {
        Err(e) => {
            prop_assert!(!e.kind().is_empty());
            prop_assert!(!e.to_string().is_empty());
        }
        Ok(rec) => {
            let i = &rec.integrity;
            // what is said of the loss can be printed
            prop_assert!(!i.describe().is_empty());
            if i.is_intact() {
                prop_assert!(rec.messages == f.full.messages, "messages changed, intact");
                prop_assert!(rec.channels == f.full.channels, "channels changed, intact");
                prop_assert!(rec.schemas == f.full.schemas, "schemas changed, intact");
            }
            prop_assert_eq!(i.messages_read, rec.messages.len() as u64);
        }
    }
    Ok(())
}

/// A cut file: a named error inside the magic; else a reported loss, and the messages read are
/// the first messages of the intact file.
fn check_cut(f: &File, cut: usize) -> Result<(), TestCaseError> {
    let r = Recording::from_bytes(&f.bytes[..cut]);
    if cut < MAGIC.len() {
        prop_assert!(matches!(r, Err(ReplayError::NotMcap(_))), "cut at {}", cut);
        return Ok(());
    }
    let rec = r.map_err(|e| TestCaseError::fail(format!("cut at {cut}: {e}")))?;
    prop_assert!(!rec.integrity.is_intact(), "cut at {} is intact", cut);
    let n = rec.messages.len();
    prop_assert!(rec.messages[..] == f.full.messages[..n], "cut at {}", cut);
    Ok(())
}

#[test]
fn cut_in_every_class() {
    let f = shipped();
    // every record boundary
    for r in &f.records {
        for cut in [r.start, r.start + 1, r.start + 9, r.end - 1] {
            check_cut(f, cut).unwrap();
        }
    }
    for cut in 0..MAGIC.len() {
        check_cut(f, cut).unwrap();
    }
    let s = (
        prop::sample::select(&CLASSES[..]),
        any::<Index>(),
        any::<Index>(),
    );
    runner(cases())
        .run(&s, |(c, which, at)| {
            check_cut(f, offset_in(f, c, which, at).0)
        })
        .unwrap();
}

/// Damage: xor 1 to 4 bytes from the offset, or set the 8 bytes from it to a length-like value.
#[derive(Clone, Debug)]
enum Damage {
    Xor(Vec<u8>),
    Word(u64),
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        3 => prop::collection::vec(1u8..=255, 1..=4).prop_map(Damage::Xor),
        1 => prop_oneof![Just(0u64), Just(u64::MAX), Just(1 << 40), any::<u64>()]
            .prop_map(Damage::Word),
    ]
}

fn damaged(f: &File, at: usize, d: &Damage) -> Vec<u8> {
    let mut b = f.bytes.clone();
    match d {
        Damage::Xor(x) => {
            for (i, x) in x.iter().enumerate() {
                if let Some(v) = b.get_mut(at + i) {
                    *v ^= x;
                }
            }
        }
        Damage::Word(w) => {
            for (i, v) in w.to_le_bytes().iter().enumerate() {
                if let Some(old) = b.get_mut(at + i) {
                    *old = *v;
                }
            }
        }
    }
    b
}

#[test]
fn corrupt_in_every_class() {
    let f = shipped();
    let s = (
        prop::sample::select(&CLASSES[..]),
        any::<Index>(),
        any::<Index>(),
        damage(),
    );
    runner(cases())
        .run(&s, |(c, which, at, d)| {
            let (at, _) = offset_in(f, c, which, at);
            let b = damaged(f, at, &d);
            let r = Recording::from_bytes(&b);
            if c == Class::Magic && b[..8] != f.bytes[..8] {
                prop_assert!(matches!(r, Err(ReplayError::NotMcap(_))));
            }
            named_or_reported(f, r)
        })
        .unwrap();
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("slew-fuzz-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `recover` of a cut or corrupt file: a named error, or a finished, intact file holding
/// exactly the messages the reader could read.
#[test]
fn recover_what_can_be_read() {
    let f = shipped();
    let (input, output) = (tmp("in.mcap"), tmp("out.mcap"));
    let s = (
        prop::sample::select(&CLASSES[..]),
        any::<Index>(),
        any::<Index>(),
        prop::option::of(damage()),
    );
    runner(cases() / 20)
        .run(&s, |(c, which, at, d)| {
            let (at, _) = offset_in(f, c, which, at);
            let b = match &d {
                Some(d) => damaged(f, at, d),
                None => f.bytes[..at].to_vec(),
            };
            std::fs::write(&input, &b).unwrap();
            let _ = std::fs::remove_file(&output);
            let read = Recording::from_bytes(&b);
            match slew_recording::recover::recover(&input, &output) {
                Err(e) => {
                    prop_assert!(read.is_err(), "recover failed ({e}) on a readable file");
                    prop_assert!(!e.kind().is_empty());
                }
                Ok(rep) => {
                    let read = read.map_err(|e| TestCaseError::fail(e.to_string()))?;
                    let back = Recording::read(&output).unwrap();
                    prop_assert!(back.integrity.is_intact(), "{}", back.integrity.describe());
                    let kept: Vec<_> = read
                        .messages
                        .iter()
                        .filter(|m| read.channels.contains_key(&m.channel_id))
                        .cloned()
                        .collect();
                    prop_assert_eq!(rep.messages_written, kept.len() as u64);
                    prop_assert!(back.messages == kept);
                }
            }
            Ok(())
        })
        .unwrap();
    let _ = std::fs::remove_dir_all(input.parent().unwrap());
}
