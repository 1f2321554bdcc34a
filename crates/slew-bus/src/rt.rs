//! Real-time helpers for the 500 Hz loops: absolute-deadline sleeping on `CLOCK_MONOTONIC`,
//! minimal timer slack and optional `SCHED_FIFO`.
//!
//! Relative sleeps drift (each period adds the wake-up latency of the previous one); these loops
//! sleep until `t0 + k * dt` with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, so lateness
//! never accumulates. Tokio's timer wheel (1 ms resolution) is not used for pacing.

use std::io;

/// Nanoseconds on `clock` (`clock_gettime`).
fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clocks used here always exist on Linux.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Nanoseconds on `CLOCK_MONOTONIC`.
pub fn monotonic_now_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

pub use slew_msgs::system_now_ns;

/// Sleep until the absolute `CLOCK_MONOTONIC` time `deadline_ns` (returns at once if it has
/// passed). Interrupted sleeps are resumed.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// Set this thread's timer slack to 1 ns (`prctl(PR_SET_TIMERSLACK, 1)`); the default 50 us slack
/// is added to every wake-up otherwise.
pub fn set_min_timer_slack() -> io::Result<()> {
    // SAFETY: PR_SET_TIMERSLACK takes one unsigned long argument and affects only this thread.
    let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Switch this thread to `SCHED_FIFO` at `priority` (1..=99). Fails without CAP_SYS_NICE or an
/// RLIMIT_RTPRIO allowance; callers log and continue with the normal scheduler.
pub fn set_sched_fifo(priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority.clamp(1, 99),
    };
    // SAFETY: `param` is valid; pid 0 = the calling thread.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The realtime setup requested for a loop thread, and what was actually obtained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RtSetup {
    /// Timer slack reduced to 1 ns.
    pub min_slack: bool,
    /// Running under SCHED_FIFO.
    pub fifo: bool,
}

/// Apply the realtime setup to the calling thread: always minimal timer slack, SCHED_FIFO at
/// `fifo_priority` when `Some` (failures are logged, not fatal).
pub fn setup_thread(fifo_priority: Option<i32>) -> RtSetup {
    let min_slack = match set_min_timer_slack() {
        Ok(()) => true,
        Err(e) => {
            tracing::warn!("PR_SET_TIMERSLACK failed: {e}");
            false
        }
    };
    let fifo = match fifo_priority {
        Some(p) => match set_sched_fifo(p) {
            Ok(()) => true,
            Err(e) => {
                tracing::warn!("SCHED_FIFO {p} not permitted ({e}); using the normal scheduler");
                false
            }
        },
        None => false,
    };
    RtSetup { min_slack, fifo }
}

/// CPU time (user + system) consumed by this process so far, in nanoseconds.
pub fn process_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_past_returns() {
        let t = monotonic_now_ns();
        sleep_until_ns(t.saturating_sub(1_000_000));
        sleep_until_ns(t + 200_000);
        assert!(monotonic_now_ns() >= t + 200_000);
    }
}
