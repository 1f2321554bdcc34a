//! The playback loop allocates nothing and logs nothing on its per-tick path.
//!
//! A counting global allocator (armed per thread, so the test harness's own threads do not
//! count) and a counting `tracing` subscriber watch [`Machine::step`] over a whole scenario
//! on a fake clock, a preloaded inbox and a publisher that store nothing: idle stream, a Play
//! taken, ~400 command ticks with progress statuses, late, skipped and refused ticks, a Play
//! queued and one rejected while playing, the queued one played right after, idle again, stop.
//! Every allocation the loop makes is in `Machine::new`. The only heap traffic after it is
//! freeing a job (its id and command) when it ends or is rejected on arrival: counted
//! separately, there is none on the other ticks.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};

use slew_bus::command::{self, Command};
use slew_bus::playback::ports::{Recv, Refused, Status};
use slew_bus::playback::{Clock, Inbox, Job, LoopMsg, LoopSettings, Machine, Sink, Step};
use slew_msgs::Solution;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
}

fn count(c: &'static std::thread::LocalKey<Cell<u64>>) {
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = c.try_with(|n| n.set(n.get() + 1));
    }
}

struct Counting;

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count(&ALLOCS);
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        count(&ALLOCS);
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        count(&ALLOCS);
        unsafe { System.realloc(p, l, new) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        count(&FREES);
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// (allocations, frees) made by `f` on this thread.
fn heap_traffic<R>(f: impl FnOnce() -> R) -> (R, u64, u64) {
    let (a0, f0) = (ALLOCS.with(Cell::get), FREES.with(Cell::get));
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    (r, ALLOCS.with(Cell::get) - a0, FREES.with(Cell::get) - f0)
}

/// Counts every `tracing` event and span.
struct CountingSubscriber;
static TRACING: AtomicU64 = AtomicU64::new(0);

impl tracing::Subscriber for CountingSubscriber {
    fn enabled(&self, _: &tracing::Metadata<'_>) -> bool {
        true
    }
    fn new_span(&self, _: &tracing::span::Attributes<'_>) -> tracing::span::Id {
        TRACING.fetch_add(1, Ordering::Relaxed);
        tracing::span::Id::from_u64(1)
    }
    fn record(&self, _: &tracing::span::Id, _: &tracing::span::Record<'_>) {}
    fn record_follows_from(&self, _: &tracing::span::Id, _: &tracing::span::Id) {}
    fn event(&self, _: &tracing::Event<'_>) {
        TRACING.fetch_add(1, Ordering::Relaxed);
    }
    fn enter(&self, _: &tracing::span::Id) {}
    fn exit(&self, _: &tracing::span::Id) {}
}

const DT: u64 = 2_000_000;

/// Time moves only when the machine sleeps; listed deadlines wake late.
struct Clk<'a> {
    now: &'a Cell<u64>,
    late: [(u64, u64); 3],
}

impl Clock for Clk<'_> {
    fn monotonic_ns(&mut self) -> u64 {
        self.now.get()
    }
    fn system_ns(&mut self) -> u64 {
        self.now.get() + 1_700_000_000_000_000_000
    }
    fn sleep_until(&mut self, d: u64) {
        if self.now.get() < d {
            let extra = self.late.iter().find(|x| x.0 == d).map_or(0, |x| x.1);
            self.now.set(d + extra);
        }
    }
}

/// Messages due at given times, preloaded (popping does not allocate).
struct Msgs<'a> {
    now: &'a Cell<u64>,
    q: VecDeque<(u64, LoopMsg)>,
}

impl Inbox for Msgs<'_> {
    fn try_recv(&mut self) -> Recv {
        match self.q.front() {
            Some((t, _)) if *t <= self.now.get() => {
                self.q.pop_front().map_or(Recv::Empty, |m| Recv::Msg(m.1))
            }
            _ => Recv::Empty,
        }
    }
    fn wait(&mut self, _: u64) -> Recv {
        Recv::Empty
    }
}

/// Counts, stores nothing; refuses setpoint publish number 50.
#[derive(Default)]
struct Out {
    setpoints: u64,
    refused: u64,
    statuses: [u64; 4],
    last: [f64; 4],
}

impl Sink for Out {
    fn publish_setpoints(&mut self, v: &[f64], _stamp_ns: u64) -> Result<(), Refused> {
        self.setpoints += 1;
        self.last[..v.len()].copy_from_slice(v);
        if self.setpoints == 50 {
            self.refused += 1;
            return Err(Refused);
        }
        Ok(())
    }
    fn publish_status(&mut self, s: &Status<'_>) -> Result<(), Refused> {
        self.statuses[usize::from(s.event.state())] += 1;
        Ok(())
    }
}

fn settings() -> LoopSettings {
    LoopSettings {
        queue_depth: 1,
        joints: 2,
        driven: 1,
        ..LoopSettings::default()
    }
}

fn command() -> Command {
    // a bang-bang move with a decaying oscillating tail: the per-tick work of a real command
    command::from_msg(&Solution {
        switch_times: vec![0.0, 0.1, 0.25, 0.3],
        amplitudes: vec![1.0, -2.0, 1.5, -0.3],
        tail_zeros_re: vec![-20.0, -20.0],
        tail_zeros_im: vec![30.0, -30.0],
        tail_coefficients_re: vec![0.01, 0.01],
        tail_coefficients_im: vec![0.02, -0.02],
        tail_powers: vec![0, 0],
        ..Default::default()
    })
    .expect("command")
}

#[test]
fn the_loop_allocates_nothing_and_logs_nothing() {
    tracing::subscriber::set_global_default(CountingSubscriber).expect("subscriber");
    // the counters work: one allocation, one event
    let (b, a, _) = heap_traffic(|| Box::new(7u64));
    assert_eq!((*b, a), (7, 1));
    tracing::info!("probe");
    assert_eq!(TRACING.swap(0, Ordering::Relaxed), 1);
    let s = settings();
    let t = 1_000_000_000;
    let job = |id: &str| Job::new(id.into(), command(), None, 0.5, &s);
    let n = job("a").n_ticks();
    let mut q = VecDeque::with_capacity(4);
    q.push_back((t + 20 * DT, LoopMsg::Play(job("a"))));
    q.push_back((t + 200 * DT, LoopMsg::Play(job("b")))); // queued
    q.push_back((t + 210 * DT, LoopMsg::Play(job("c")))); // queue full: rejected
    let now = Cell::new(t);
    let mut clock = Clk {
        now: &now,
        // a late tick, a skipped stretch (12.5 periods), a late idle tick
        late: [
            (t + 100 * DT, 700_000),
            (t + 300 * DT, 25_000_000),
            (t + 1500 * DT, 800_000),
        ],
    };
    let mut inbox = Msgs { now: &now, q };
    let mut out = Out::default();
    let mut m = Machine::new(s.clone());
    let (mut steps, mut tick_allocs, mut tick_frees, mut all_allocs) = (0u64, 0, 0, 0);
    let (mut idle, mut ticks) = (0u64, 0u64);
    while idle < 1200 {
        let taken = inbox.q.len();
        let (step, a, f) = heap_traffic(|| m.step(&mut clock, &mut inbox, &mut out));
        let taken = taken - inbox.q.len();
        all_allocs += a;
        match step {
            Step::Idle => idle += 1,
            Step::Tick { .. } => {
                ticks += 1;
                tick_allocs += a;
                // a job is freed when it ends, or when it is rejected on arrival
                if m.is_playing() && taken == 0 {
                    tick_frees += f;
                }
            }
            Step::Started => {}
            s => panic!("unexpected {s:?}"),
        }
        steps += 1;
    }
    let (report, a, _) = heap_traffic(|| m.finish(&mut clock, &mut out));
    all_allocs += a;
    eprintln!(
        "{steps} steps: {ticks} command ticks, {idle} idle ticks, {} setpoints, statuses {:?}",
        out.setpoints, out.statuses
    );
    assert_eq!(all_allocs, 0, "allocations in Machine::step / finish");
    assert_eq!(tick_allocs, 0);
    assert_eq!(tick_frees, 0, "frees while a command plays");
    assert_eq!(
        TRACING.load(Ordering::Relaxed),
        0,
        "tracing calls in the loop"
    );
    // the scenario covered what it says
    assert_eq!(report.commands, 2);
    assert_eq!(report.ticks_skipped, 12);
    assert_eq!(
        report.ticks_sent + report.ticks_failed + report.ticks_skipped,
        2 * n
    );
    assert_eq!(report.ticks_failed, 1);
    assert!(report.ticks_late >= 2);
    assert!(
        out.statuses[1] >= 2 + 20,
        "started and progress: {:?}",
        out.statuses
    );
    assert_eq!(out.statuses[2], 2, "two done");
    assert_eq!(out.statuses[3], 1, "one rejected");
    assert_eq!(report.idle_ticks, idle);
    assert_eq!(report.idle_skipped, 0);
}
