//! `cdr::decode` on bytes from a peer: never a panic, always `Ok` or a [`CdrError`].
//!
//! Every message type of the bus (Time, Header, Float64MultiArray, JointState, DiagnosticArray, Play,
//! PlaybackStatus, Solution, SolveCommandRequest, SolveCommandResponse) is decoded from
//! (1) arbitrary bytes behind a valid or arbitrary encapsulation header, (2) a valid encoding
//! with bytes flipped, (3) every kind of strict prefix of a valid encoding (`Truncated`, but
//! for a prefix that keeps every required field of a Play, whose per-joint fields are optional:
//! that decodes), (4) a valid encoding with bytes appended (decodes to the same message), and
//! (5) a valid encoding with one 4-byte aligned word set to a huge sequence length. A
//! counting allocator checks that a length prefix of `0xFFFF_FFFF` allocates nothing large:
//! cdr-encoding's sequence access gives serde no size hint, so `Vec` grows only with elements
//! actually read (no guard in `decode` is needed).
//!
//! Inputs: each `proptest!` test runs `SLEW_FUZZ_CASES` cases (default 2000) per message type,
//! i.e. 9 × 2000 = 18 000 decodes per test and 90 000 for the file by default.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use slew_fuzz::{cases, runner};
use slew_msgs::cdr::{self, CdrError};
use slew_msgs::*;

/// Records the largest single allocation, to show no length prefix is trusted.
struct Largest;
static LARGEST: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LARGEST.fetch_max(new, Ordering::Relaxed);
        System.realloc(p, l, new)
    }
}
#[global_allocator]
static ALLOC: Largest = Largest;

fn text() -> impl Strategy<Value = String> {
    "\\PC{0,12}"
}
fn floats() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(any::<f64>(), 0..6)
}
fn time() -> impl Strategy<Value = Time> {
    (any::<i32>(), any::<u32>()).prop_map(|(sec, nanosec)| Time { sec, nanosec })
}

/// A message type with a strategy for its valid values.
trait Sample: RosLike {
    fn strategy() -> BoxedStrategy<Self>;
    /// The shortest prefix of `m`'s encoding that decodes: all of it, but for a type whose
    /// trailing fields are optional (Play: the per-joint fields an old sender lacks).
    fn required_len(m: &Self) -> usize {
        cdr::encode(m).unwrap().len()
    }
}

/// What the tests need of a message type (the service types are not [`RosType`]s).
trait RosLike:
    serde::Serialize + serde::de::DeserializeOwned + std::fmt::Debug + Clone + PartialEq + 'static
{
}
impl<T> RosLike for T where
    T: serde::Serialize
        + serde::de::DeserializeOwned
        + std::fmt::Debug
        + Clone
        + PartialEq
        + 'static
{
}

impl Sample for Time {
    fn strategy() -> BoxedStrategy<Self> {
        time().boxed()
    }
}
impl Sample for Header {
    fn strategy() -> BoxedStrategy<Self> {
        (time(), text())
            .prop_map(|(stamp, frame_id)| Header { stamp, frame_id })
            .boxed()
    }
}
impl Sample for Float64MultiArray {
    fn strategy() -> BoxedStrategy<Self> {
        let dim = (text(), any::<u32>(), any::<u32>()).prop_map(|(label, size, stride)| {
            MultiArrayDimension {
                label,
                size,
                stride,
            }
        });
        (prop::collection::vec(dim, 0..3), any::<u32>(), floats())
            .prop_map(|(dim, data_offset, data)| Float64MultiArray {
                layout: MultiArrayLayout { dim, data_offset },
                data,
            })
            .boxed()
    }
}
impl Sample for JointState {
    fn strategy() -> BoxedStrategy<Self> {
        (
            Header::strategy(),
            prop::collection::vec(text(), 0..3),
            floats(),
            floats(),
            floats(),
        )
            .prop_map(|(header, name, position, velocity, effort)| JointState {
                header,
                name,
                position,
                velocity,
                effort,
            })
            .boxed()
    }
}
impl Sample for DiagnosticArray {
    fn strategy() -> BoxedStrategy<Self> {
        let kv = (text(), text()).prop_map(|(key, value)| KeyValue { key, value });
        let status = (
            any::<u8>(),
            text(),
            text(),
            text(),
            prop::collection::vec(kv, 0..4),
        )
            .prop_map(
                |(level, name, message, hardware_id, values)| DiagnosticStatus {
                    level,
                    name,
                    message,
                    hardware_id,
                    values,
                },
            );
        (Header::strategy(), prop::collection::vec(status, 0..3))
            .prop_map(|(header, status)| DiagnosticArray { header, status })
            .boxed()
    }
}
impl Sample for Play {
    fn strategy() -> BoxedStrategy<Self> {
        let joints = (
            prop::collection::vec(text(), 0..3),
            prop::collection::vec(text(), 0..3),
            prop::collection::vec(text(), 0..3),
            text(),
        );
        ((text(), text(), text(), time(), any::<f64>()), joints)
            .prop_map(
                |(
                    (command_id, problem_toml, method, start_time, hold_s),
                    (joints, joint_command_ids, joint_problems_toml, sync),
                )| Play {
                    command_id,
                    problem_toml,
                    method,
                    start_time,
                    hold_s,
                    joints,
                    joint_command_ids,
                    joint_problems_toml,
                    sync,
                },
            )
            .boxed()
    }
    fn required_len(m: &Self) -> usize {
        // the layout before the per-joint fields (a tuple encodes as a struct does)
        let old = (
            &m.command_id,
            &m.problem_toml,
            &m.method,
            m.start_time,
            m.hold_s,
        );
        cdr::encode(&old).unwrap().len()
    }
}
impl Sample for PlaybackStatus {
    fn strategy() -> BoxedStrategy<Self> {
        (
            (time(), text(), any::<u8>(), any::<f64>()),
            (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>()),
            (any::<f64>(), time(), any::<u32>(), text()),
        )
            .prop_map(
                |((stamp, command_id, state, progress), t, m)| PlaybackStatus {
                    stamp,
                    command_id,
                    state,
                    progress,
                    ticks_sent: t.0,
                    ticks_late: t.1,
                    ticks_skipped: t.2,
                    ticks_failed: t.3,
                    max_lateness_us: m.0,
                    start_time: m.1,
                    queued: m.2,
                    message: m.3,
                },
            )
            .boxed()
    }
}
/// The four piece arrays of Solution and SolveCommandResponse.
#[allow(clippy::type_complexity)]
fn pieces() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<u32>, Vec<f64>)> {
    (
        floats(),
        floats(),
        prop::collection::vec(any::<u32>(), 0..4),
        floats(),
    )
}
impl Sample for Solution {
    fn strategy() -> BoxedStrategy<Self> {
        (
            (text(), text(), floats(), floats(), floats(), floats()),
            (
                floats(),
                floats(),
                prop::collection::vec(any::<u32>(), 0..4),
            ),
            (
                any::<f64>(),
                any::<f64>(),
                text(),
                any::<f64>(),
                any::<f64>(),
            ),
            (any::<f64>(), prop::collection::vec(text(), 0..3)),
            pieces(),
        )
            .prop_map(|(a, b, c, d, p)| Solution {
                command_id: a.0,
                method: a.1,
                switch_times: a.2,
                amplitudes: a.3,
                tail_zeros_re: a.4,
                tail_zeros_im: a.5,
                tail_coefficients_re: b.0,
                tail_coefficients_im: b.1,
                tail_powers: b.2,
                final_value: c.0,
                arrival_time: c.1,
                pmp: c.2,
                max_residual: c.3,
                peak_command: c.4,
                solve_time_us: d.0,
                notes: d.1,
                piece_starts: p.0,
                piece_ends: p.1,
                piece_sizes: p.2,
                piece_coefficients: p.3,
            })
            .boxed()
    }
}
impl Sample for SolveCommandRequest {
    fn strategy() -> BoxedStrategy<Self> {
        (text(), text())
            .prop_map(|(problem_toml, method)| SolveCommandRequest {
                problem_toml,
                method,
            })
            .boxed()
    }
}
impl Sample for SolveCommandResponse {
    fn strategy() -> BoxedStrategy<Self> {
        (Solution::strategy(), text(), text())
            .prop_map(|(s, kind, message)| {
                let mut r = SolveCommandResponse::from_solution(&s);
                r.error_kind = kind;
                r.error_message = message;
                r
            })
            .boxed()
    }
}

/// `Ok`, or one of the decode errors (never `Encode`), with `Short` and `Encapsulation`
/// exactly when the header says so.
fn decodes_or_names_why<T: RosLike>(bytes: &[u8]) -> Result<Option<T>, TestCaseError> {
    let r = cdr::decode::<T>(bytes);
    let header_ok = bytes.len() >= 4 && bytes[0] == 0 && bytes[1] <= 1;
    match &r {
        Err(CdrError::Short(n)) => prop_assert!(*n == bytes.len() && *n < 4),
        Err(CdrError::Encapsulation(_)) => prop_assert!(bytes.len() >= 4 && !header_ok),
        Err(CdrError::Truncated | CdrError::BadValue(_)) => prop_assert!(header_ok),
        Err(CdrError::Encode(e)) => prop_assert!(false, "decode gave an encode error: {e}"),
        Ok(m) => {
            prop_assert!(header_ok);
            // what was decoded can be sent on again
            prop_assert!(cdr::encode(m).is_ok());
        }
    }
    Ok(r.ok())
}

/// The encapsulation header: little- or big-endian CDR, or four arbitrary bytes.
fn encapsulation() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => Just(vec![0, 1, 0, 0]),
        2 => Just(vec![0, 0, 0, 0]),
        1 => prop::collection::vec(any::<u8>(), 0..=4),
    ]
}

fn arbitrary_bytes<T: Sample>() {
    let s = (encapsulation(), prop::collection::vec(any::<u8>(), 0..256));
    runner(cases())
        .run(&s, |(mut head, body)| {
            head.extend_from_slice(&body);
            decodes_or_names_why::<T>(&head).map(|_| ())
        })
        .unwrap();
}

fn flipped<T: Sample>() {
    let s = (
        T::strategy(),
        prop::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..6),
    );
    runner(cases())
        .run(&s, |(m, flips)| {
            let mut p = cdr::encode(&m).unwrap();
            for (i, x) in flips {
                let i = i.index(p.len());
                p[i] ^= x;
            }
            decodes_or_names_why::<T>(&p).map(|_| ())
        })
        .unwrap();
}

fn truncated<T: Sample>() {
    let s = (T::strategy(), any::<prop::sample::Index>());
    runner(cases())
        .run(&s, |(m, cut)| {
            let p = cdr::encode(&m).unwrap();
            let cut = cut.index(p.len());
            if cut >= T::required_len(&m) {
                // the optional trailing fields cut off: a valid message of the older layout
                prop_assert!(decodes_or_names_why::<T>(&p[..cut])?.is_some());
                return Ok(());
            }
            let want = if cut < 4 {
                CdrError::Short(cut)
            } else {
                CdrError::Truncated
            };
            prop_assert_eq!(cdr::decode::<T>(&p[..cut]), Err(want));
            Ok(())
        })
        .unwrap();
}

fn extended<T: Sample>() {
    let s = (T::strategy(), prop::collection::vec(any::<u8>(), 1..64));
    runner(cases())
        .run(&s, |(m, tail)| {
            let mut p = cdr::encode(&m).unwrap();
            p.extend_from_slice(&tail);
            let back = decodes_or_names_why::<T>(&p)?;
            // NaN != NaN: compare the encodings
            let back = back.ok_or_else(|| TestCaseError::fail("extended payload refused"))?;
            prop_assert_eq!(cdr::encode(&back).unwrap(), cdr::encode(&m).unwrap());
            Ok(())
        })
        .unwrap();
}

fn huge_length<T: Sample>() {
    let s = (
        T::strategy(),
        any::<prop::sample::Index>(),
        prop_oneof![Just(u32::MAX), Just(0x8000_0000), 0x0100_0000u32..],
    );
    runner(cases())
        .run(&s, |(m, at, len)| {
            let mut p = cdr::encode(&m).unwrap();
            let words = (p.len() - 4) / 4;
            if words > 0 {
                let w = 4 + 4 * at.index(words);
                p[w..w + 4].copy_from_slice(&len.to_le_bytes());
            }
            decodes_or_names_why::<T>(&p).map(|_| ())
        })
        .unwrap();
}

macro_rules! for_every_type {
    ($f:ident) => {{
        $f::<Time>();
        $f::<Header>();
        $f::<Float64MultiArray>();
        $f::<JointState>();
        $f::<DiagnosticArray>();
        $f::<Play>();
        $f::<PlaybackStatus>();
        $f::<Solution>();
        $f::<SolveCommandRequest>();
        $f::<SolveCommandResponse>();
    }};
}

#[test]
fn arbitrary_bytes_decode_or_name_why() {
    for_every_type!(arbitrary_bytes);
}

#[test]
fn flipped_bytes_decode_or_name_why() {
    for_every_type!(flipped);
}

#[test]
fn every_prefix_is_truncated() {
    for_every_type!(truncated);
}

#[test]
fn trailing_bytes_are_ignored() {
    for_every_type!(extended);
}

#[test]
fn huge_lengths_decode_or_name_why() {
    for_every_type!(huge_length);
}

/// A sequence or string length of `0xFFFF_FFFF` in a short payload fails as `Truncated`
/// without allocating for the claimed length.
#[test]
fn a_huge_length_prefix_allocates_nothing_large() {
    // JointState: stamp (8), frame_id "" (4 + 1, padded to 4), then name: Vec<String>
    let mut p = cdr::encode(&JointState::default()).unwrap();
    let name_len = 4 + 8 + 8;
    p[name_len..name_len + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    // Float64MultiArray: dim length first
    let mut q = cdr::encode(&Float64MultiArray::default()).unwrap();
    q[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    // a string of claimed length 0xFFFF_FFFF
    let mut r = cdr::encode(&SolveCommandRequest::default()).unwrap();
    r[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    let before = LARGEST.load(Ordering::Relaxed);
    assert_eq!(cdr::decode::<JointState>(&p), Err(CdrError::Truncated));
    assert_eq!(
        cdr::decode::<Float64MultiArray>(&q),
        Err(CdrError::Truncated)
    );
    assert_eq!(
        cdr::decode::<SolveCommandRequest>(&r),
        Err(CdrError::Truncated)
    );
    // other tests run in parallel: allow their (small) allocations
    let largest = LARGEST.load(Ordering::Relaxed).max(before);
    assert!(largest < 16 << 20, "an allocation of {largest} bytes");
}
