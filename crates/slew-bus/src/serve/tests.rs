//! The pool's admission, budget and abandonment with fake solves the test ends itself; the
//! cache; the store.
//!
//! The pool's tests run on tokio's paused clock: time moves only when the test advances it
//! (and never while a solve runs on the blocking pool, which inhibits the clock's
//! auto-advance), and a fake solve returns only when the test releases it. So each outcome is
//! a consequence of the order of events the test sets up, whatever the machine's load, and
//! every time asserted is exact.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use tokio::time::{advance, Instant};

use super::cache::{normalised_key, SolutionCache, MAX_ALIASES};
use super::pool::{Finished, Limits, Pool, Stage};
use super::request::{solve_cached, Solved};
use super::SolutionStore;
use slew_msgs::Solution;

const MS: Duration = Duration::from_millis(1);

/// Fake solves that run until released, tracking how many run at once (`now`, `peak`) and
/// how many have ended.
#[derive(Clone, Default)]
struct Gauge {
    now: Arc<AtomicUsize>,
    peak: Arc<AtomicUsize>,
    ended: Arc<AtomicUsize>,
}

/// Ends its fake solve.
struct Release {
    tx: mpsc::Sender<()>,
    gauge: Gauge,
}

impl Release {
    /// Let the solve return, and wait (real time) until it has and the runtime took its result.
    async fn now(self) {
        let before = self.gauge.ended.load(Ordering::SeqCst);
        self.tx.send(()).expect("the solve started");
        let t = std::time::Instant::now();
        while self.gauge.ended.load(Ordering::SeqCst) == before {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "the solve did not end"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        settle().await;
    }
}

impl Gauge {
    /// A solve returning `v` once released.
    fn gated(&self, v: u32) -> (impl FnOnce() -> u32 + Send + 'static, Release) {
        let (tx, rx) = mpsc::channel();
        let g = self.clone();
        let job = move || {
            let n = g.now.fetch_add(1, Ordering::SeqCst) + 1;
            g.peak.fetch_max(n, Ordering::SeqCst);
            let _ = rx.recv();
            g.now.fetch_sub(1, Ordering::SeqCst);
            g.ended.fetch_add(1, Ordering::SeqCst);
            v
        };
        (
            job,
            Release {
                tx,
                gauge: self.clone(),
            },
        )
    }

    fn running(&self) -> usize {
        self.now.load(Ordering::SeqCst)
    }
}

/// Let every task that can make progress do so (real time for a solve to start on the
/// blocking pool; virtual time does not move).
async fn settle() {
    for _ in 0..50 {
        tokio::task::yield_now().await;
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn limits(workers: usize, queue_depth: usize, budget_ms: u64, max_abandoned: usize) -> Limits {
    Limits {
        workers,
        queue_depth,
        budget: MS * u32::try_from(budget_ms).expect("a test budget"),
        max_abandoned,
    }
}

/// Submit `job` now and run its ticket on a task; the task returns the outcome and the time
/// from receipt to the end.
fn spawn<F>(pool: &Pool, job: F) -> tokio::task::JoinHandle<(Finished<u32>, Duration)>
where
    F: FnOnce() -> u32 + Send + 'static,
{
    let t0 = Instant::now();
    let fut = pool.submit(t0, job, |_| ()).expect("admitted");
    tokio::spawn(async move { (fut.await, t0.elapsed()) })
}

fn stage(f: &Finished<u32>) -> Option<Stage> {
    match f {
        Finished::Timeout { stage, .. } => Some(*stage),
        _ => None,
    }
}

/// Advance the paused clock by `ms` and let the tasks run.
async fn at_plus(ms: u64) {
    advance(MS * u32::try_from(ms).expect("ms")).await;
    settle().await;
}

#[tokio::test(start_paused = true)]
async fn a_full_queue_refuses_and_every_admitted_request_ends_by_its_budget() {
    let pool = Pool::new(limits(1, 2, 600, 0));
    let g = Gauge::default();
    // one solving, two waiting, the next two refused at once
    let (ja, ra) = g.gated(1);
    let a = spawn(&pool, ja);
    settle().await;
    assert_eq!(g.running(), 1);
    at_plus(20).await;
    let (jb, rb) = g.gated(2);
    let b = spawn(&pool, jb);
    let (jc, _rc) = g.gated(3);
    let c = spawn(&pool, jc);
    for _ in 0..2 {
        let (j, _r) = g.gated(9);
        let busy = pool.submit(Instant::now(), j, |_| ()).err().expect("busy");
        assert_eq!((busy.queue_depth, busy.workers), (2, 1));
        assert!(busy.to_string().contains("serve.queue_depth = 2"), "{busy}");
    }
    // a ends at 300 ms; b takes the worker, c waits; both reach their budget at 620 ms
    at_plus(280).await;
    ra.now().await;
    assert_eq!(g.running(), 1, "b solving");
    at_plus(320).await;
    let (a, ta) = a.await.unwrap();
    let (b, tb) = b.await.unwrap();
    let (c, tc) = c.await.unwrap();
    assert!(matches!(a, Finished::Done { value: 1, .. }), "{a:?}");
    assert_eq!(stage(&b), Some(Stage::Solving), "{b:?}");
    assert_eq!(stage(&c), Some(Stage::Waiting), "{c:?}");
    assert_eq!((ta, tb, tc), (300 * MS, 600 * MS, 600 * MS));
    let s = pool.stats();
    assert_eq!((s.admitted, s.busy), (3, 2));
    assert_eq!((s.timeout_solving, s.timeout_waiting), (1, 1));
    assert_eq!(s.waiting_peak, 2);
    let (kind, msg) = b.refusal().unwrap();
    assert_eq!(kind, "timeout");
    let budget = format!("{} s", (600 * MS).as_secs_f64());
    assert!(msg.contains(&budget) && msg.contains("abandoned"), "{msg}");
    assert!(c.refusal().unwrap().1.contains("not solved"));
    // b's solve ends later: its late result is counted and the worker comes back
    rb.now().await;
    let s = pool.stats();
    assert_eq!((s.late_results, s.abandoned, s.abandoned_peak), (1, 0, 1));
    assert_eq!(g.peak.load(Ordering::SeqCst), 1);
    let (d, _) = spawn(&pool, || 4).await.unwrap();
    assert!(matches!(d, Finished::Done { value: 4, .. }), "{d:?}");
}

#[tokio::test(start_paused = true)]
async fn abandoned_solves_free_their_worker_up_to_the_bound() {
    // workers 1, max_abandoned 1: at most two solves run at once
    let pool = Pool::new(limits(1, 8, 800, 1));
    let g = Gauge::default();
    let late = Arc::new(Mutex::new(Vec::new()));
    let submit = |v: u32| {
        let (job, release) = g.gated(v);
        let late = late.clone();
        let t0 = Instant::now();
        let fut = pool
            .submit(t0, job, move |v| late.lock().unwrap().push(v))
            .expect("admitted");
        (
            tokio::spawn(async move { (fut.await, t0.elapsed()) }),
            release,
        )
    };
    let (a, ra) = submit(1); // abandoned at 800 ms with the abandon permit
    settle().await;
    at_plus(250).await;
    let (b, rb) = submit(2); // gets the worker a frees at 800 ms
    settle().await;
    at_plus(20).await;
    let (c, rc) = submit(3); // waits behind b for the worker
    settle().await;
    at_plus(530).await; // 800 ms: a abandoned, b solving
    assert_eq!(g.running(), 2, "a (abandoned) and b");
    rb.now().await; // b done at 800 ms; c takes the worker
    assert_eq!(g.running(), 2, "a (abandoned) and c");
    at_plus(100).await;
    let (d, _rd) = submit(4); // 900 ms: waits behind c, which keeps the worker when abandoned
    settle().await;
    at_plus(170).await; // 1070 ms: c's budget (abandon permit taken: c keeps the worker)
    at_plus(630).await; // 1700 ms: d's budget
    let (a, _) = a.await.unwrap();
    let (b, tb) = b.await.unwrap();
    let (c, _) = c.await.unwrap();
    let (d, td) = d.await.unwrap();
    assert_eq!(stage(&a), Some(Stage::Solving), "{a:?}");
    assert!(matches!(b, Finished::Done { value: 2, .. }), "{b:?}");
    assert_eq!(tb, 550 * MS);
    assert_eq!(stage(&c), Some(Stage::Solving), "{c:?}");
    assert_eq!(stage(&d), Some(Stage::Waiting), "{d:?}");
    assert_eq!(td, 800 * MS);
    assert_eq!(pool.stats().abandoned_peak, 2);
    // both late results arrive and are handed to `late`
    ra.now().await;
    rc.now().await;
    let s = pool.stats();
    assert_eq!((s.late_results, s.abandoned), (2, 0), "{s:?}");
    let mut got = late.lock().unwrap().clone();
    got.sort_unstable();
    assert_eq!(got, vec![1, 3]);
    assert_eq!(g.peak.load(Ordering::SeqCst), 2, "workers + max_abandoned");
}

#[tokio::test(start_paused = true)]
async fn a_panicking_solve_is_reported_and_frees_its_worker() {
    let pool = Pool::new(limits(1, 4, 1000, 0));
    let (p, _) = spawn(&pool, || panic!("solver bug")).await.unwrap();
    assert!(matches!(p, Finished::Panicked), "{p:?}");
    assert_eq!(p.refusal().unwrap().0, "internal");
    let (ok, t) = spawn(&pool, || 7).await.unwrap();
    assert!(matches!(ok, Finished::Done { value: 7, .. }), "{ok:?}");
    assert_eq!(t, Duration::ZERO, "no time passes while a solve runs");
}

#[tokio::test(start_paused = true)]
async fn a_dropped_ticket_gives_its_queue_slot_back() {
    let pool = Pool::new(limits(1, 1, 1000, 0));
    let g = Gauge::default();
    let (j1, r1) = g.gated(1);
    let running = spawn(&pool, j1);
    settle().await;
    let (j2, _r2) = g.gated(2);
    let waiting = pool.submit(Instant::now(), j2, |_| ()).unwrap();
    let (j3, _r3) = g.gated(3);
    assert!(pool.submit(Instant::now(), j3, |_| ()).is_err());
    drop(waiting);
    assert_eq!(pool.stats().waiting, 0);
    let (j4, _r4) = g.gated(4);
    assert!(pool.submit(Instant::now(), j4, |_| ()).is_ok());
    r1.now().await;
    running.await.unwrap();
}

fn sol(id: &str, t_n: f64) -> Solution {
    Solution {
        command_id: id.into(),
        arrival_time: t_n,
        ..Default::default()
    }
}

const PROBLEM: &str =
    "[system]\npoles = [[-1.0, 0.0], [-2.0, 0.0]]\n[limits]\nu_min = -1.0\nu_max = 1.0\n[move]\ndy = 0.25\n";
/// `PROBLEM` spelt differently: comments, other number spellings, other layout.
const RESPELT: &str = "# the same\n[move]\ndy = 2.5e-1\n[system]\npoles = [ [ -1, 0 ], [-2.0, 0.0] ]\n[limits]\nu_max = 1.0\nu_min = -1e0\n";

#[test]
fn the_cache_keys_by_the_parsed_problem_and_drops_the_least_recently_used() {
    use slew_design::CommandKind;
    let key = |text: &str, kind: CommandKind| {
        normalised_key(&slew_solver::Problem::from_toml_str(text).unwrap(), &kind).unwrap()
    };
    let k = key(PROBLEM, CommandKind::TimeOptimal);
    assert_eq!(k, key(RESPELT, CommandKind::TimeOptimal));
    assert_ne!(k, key(PROBLEM, CommandKind::Step));
    let mut c = SolutionCache::new(2);
    c.insert(k.clone(), "", PROBLEM, sol("a", 1.0));
    assert_eq!(c.get_text("", PROBLEM).unwrap().command_id, "a");
    assert!(c.get_text("", RESPELT).is_none(), "exact index only");
    assert!(c.get_text("step", PROBLEM).is_none());
    assert_eq!(c.get(&k, "", RESPELT).unwrap().command_id, "a");
    assert!(
        c.get_text("", RESPELT).is_some(),
        "remembered as a spelling"
    );
    // capacity 2: b, then a used, then c drops b
    c.insert("b".into(), "", "b", sol("b", 2.0));
    assert!(c.get_text("", PROBLEM).is_some());
    c.insert("c".into(), "", "c", sol("c", 3.0));
    assert_eq!(c.len(), 2);
    assert!(c.get_text("", "b").is_none() && c.get_text("", "c").is_some());
    // spellings per entry are bounded
    for i in 0..10 {
        assert!(c.get(&k, "", &format!("{PROBLEM}# {i}\n")).is_some());
    }
    let kept = (0..10)
        .filter(|i| c.get_text("", &format!("{PROBLEM}# {i}\n")).is_some())
        .count();
    assert_eq!(kept, MAX_ALIASES);
    let mut off = SolutionCache::new(0);
    off.insert(k, "", PROBLEM, sol("a", 1.0));
    assert!(off.is_empty());
}

#[test]
fn a_repeated_request_is_answered_from_the_cache_with_its_own_id() {
    let cache = Arc::new(Mutex::new(SolutionCache::new(8)));
    let first = match solve_cached(&cache, PROBLEM, "", "x-1").unwrap() {
        Solved::Fresh(s) => s,
        other => panic!("{other:?}"),
    };
    let again = solve_cached(&cache, RESPELT, "", "x-2").unwrap();
    assert!(matches!(again, Solved::Cached(_)), "{again:?}");
    let reply = again.into_reply("x-2");
    assert_eq!(reply.command_id, "x-2");
    assert_eq!(reply.switch_times, first.switch_times);
    assert!(
        reply.notes.last().unwrap().contains("x-1"),
        "{:?}",
        reply.notes
    );
    // the exact look-up the receive loop does (its speed is a benchmark's, not asserted here)
    let hit = super::request::lock(&cache).get_text("", PROBLEM);
    assert_eq!(hit.unwrap().command_id, "x-1");
    // failures are typed as solve_text's and not cached
    let e = solve_cached(&cache, "[system\n", "", "x-3").unwrap_err();
    assert_eq!(e.kind(), "parse");
    let big = "#".repeat(crate::solve::MAX_PROBLEM_BYTES + 1);
    assert_eq!(
        solve_cached(&cache, &big, "", "x-4").unwrap_err().kind(),
        "too_large"
    );
}

#[test]
fn a_request_with_another_move_is_continued_from_its_neighbour() {
    let cache = Arc::new(Mutex::new(SolutionCache::new(8)));
    let fresh = |text: &str, id: &str| match solve_cached(&cache, text, "", id).unwrap() {
        Solved::Fresh(s) => s,
        other => panic!("{other:?}"),
    };
    let continued = |s: &Solution| s.notes.iter().any(|n| n.starts_with("continued"));
    let first = fresh(PROBLEM, "n-1");
    assert!(!continued(&first), "{:?}", first.notes);
    let other = PROBLEM.replace("dy = 0.25", "dy = 0.26");
    let second = fresh(&other, "n-2");
    assert!(continued(&second), "{:?}", second.notes);
    // the cold answer of the same request, to the Newton tolerance
    let cold = crate::solve::solve_text(&other, "", "cold").unwrap();
    assert!((second.arrival_time - cold.arrival_time).abs() <= 1e-9 * cold.arrival_time);
    assert_eq!(second.switch_times.len(), cold.switch_times.len());
    // other limits are not a neighbour
    let wider = PROBLEM.replace("u_max = 1.0", "u_max = 2.0");
    assert!(!continued(&fresh(&wider, "n-5")));
    // the neighbours are bounded by the capacity, least recently used dropped first
    let mut c = SolutionCache::new(1);
    let s = slew_solver::solve(&slew_solver::Problem::from_toml_str(PROBLEM).unwrap()).unwrap();
    c.insert_neighbour("a".into(), s.clone());
    c.insert_neighbour("b".into(), s);
    assert!(c.neighbour("a").is_none() && c.neighbour("b").is_some());
}

#[test]
fn store_is_bounded_and_replaces() {
    let mut s = SolutionStore::new(2);
    for id in ["a", "b", "c", "b"] {
        s.insert(Solution {
            command_id: id.into(),
            ..Default::default()
        });
    }
    assert_eq!(s.len(), 2);
    assert!(s.get("a").is_none());
    assert!(s.get("b").is_some() && s.get("c").is_some());
}
