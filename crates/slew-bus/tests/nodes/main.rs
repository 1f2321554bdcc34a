//! The bus crate's integration tests, one binary (each test binary links the whole DDS stack:
//! one link instead of ten, a tenth of the disk). A module per subject; the ones that need
//! DDS are `#[ignore]`d and run by `tests/bus/run.sh` inside a private network namespace,
//! one module at a time by name (`cargo test --test nodes -- --ignored flood::`).
//!
//! `playback_alloc` stays a binary of its own: its counting global allocator and its tracing
//! subscriber would count the other modules' work.

mod common;

mod faults;
mod flood;
mod fuzz_peer;
mod live_recording;
mod load;
mod multi_process;
mod replay_roundtrip;
mod send;
mod shape;
mod tune;
