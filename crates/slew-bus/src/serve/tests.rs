//! The pool's admission, budget and abandonment with fake solves of controlled duration; the
//! cache; the store.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::time::Instant;

use super::cache::{normalised_key, SolutionCache, MAX_ALIASES};
use super::pool::{Finished, Limits, Pool, PoolStats, Stage};
use super::request::{solve_cached, Solved};
use super::SolutionStore;
use slew_msgs::Solution;

/// The tests' unit of time: a "millisecond" stretched 3x, so every margin below (written in
/// these units, >= 200 of them) is >= 600 ms of wall time against a loaded machine's
/// scheduling noise. Budgets are given in the same unit.
const MS: Duration = Duration::from_micros(3000);

/// A fake solve: sleeps `d`, tracking how many run at once (`now`, `peak`).
#[derive(Clone, Default)]
struct Gauge {
    now: Arc<AtomicUsize>,
    peak: Arc<AtomicUsize>,
}

impl Gauge {
    fn job(&self, d: Duration, v: u32) -> impl FnOnce() -> u32 + Send + 'static {
        let g = self.clone();
        move || {
            let n = g.now.fetch_add(1, Ordering::SeqCst) + 1;
            g.peak.fetch_max(n, Ordering::SeqCst);
            std::thread::sleep(d);
            g.now.fetch_sub(1, Ordering::SeqCst);
            v
        }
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

// Durations are long against scheduling noise: the margins below are >= 200 ms, as a loaded
// 2-core machine can delay a thread's wake-up by tens of ms.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_refuses_and_every_admitted_request_ends_by_its_budget() {
    let pool = Pool::new(limits(1, 2, 600, 0));
    let g = Gauge::default();
    // one solving, two waiting, the next two refused at once
    let a = spawn(&pool, g.job(300 * MS, 1));
    tokio::time::sleep(20 * MS).await;
    let b = spawn(&pool, g.job(600 * MS, 2));
    let c = spawn(&pool, g.job(600 * MS, 3));
    for _ in 0..2 {
        let busy = pool
            .submit(Instant::now(), g.job(MS, 9), |_| ())
            .err()
            .expect("busy");
        assert_eq!((busy.queue_depth, busy.workers), (2, 1));
        assert!(busy.to_string().contains("serve.queue_depth = 2"), "{busy}");
    }
    let (a, ta) = a.await.unwrap();
    let (b, tb) = b.await.unwrap();
    let (c, tc) = c.await.unwrap();
    assert!(matches!(a, Finished::Done { value: 1, .. }), "{a:?}");
    // b got the worker at ~300 ms and was still solving at its budget (620 ms); c never got one
    assert_eq!(stage(&b), Some(Stage::Solving), "{b:?}");
    assert_eq!(stage(&c), Some(Stage::Waiting), "{c:?}");
    for t in [ta, tb, tc] {
        assert!(t <= 850 * MS, "ended {t:?} after receipt (budget 600 ms)");
    }
    let s = pool.stats();
    assert_eq!((s.admitted, s.busy), (3, 2));
    assert_eq!((s.timeout_solving, s.timeout_waiting), (1, 1));
    assert_eq!(s.waiting_peak, 2);
    let (kind, msg) = b.refusal().unwrap();
    assert_eq!(kind, "timeout");
    let budget = format!("{} s", (600 * MS).as_secs_f64());
    assert!(msg.contains(&budget) && msg.contains("abandoned"), "{msg}");
    assert!(c.refusal().unwrap().1.contains("not solved"));
    // b's solve ends at ~900 ms: its late result is counted, the worker comes back
    tokio::time::sleep(500 * MS).await;
    let s = pool.stats();
    assert_eq!((s.late_results, s.abandoned, s.abandoned_peak), (1, 0, 1));
    assert_eq!(g.peak.load(Ordering::SeqCst), 1);
    let (d, _) = spawn(&pool, g.job(MS, 4)).await.unwrap();
    assert!(matches!(d, Finished::Done { value: 4, .. }), "{d:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn abandoned_solves_free_their_worker_up_to_the_bound() {
    // workers 1, max_abandoned 1: at most two solves run at once
    let pool = Pool::new(limits(1, 8, 800, 1));
    let g = Gauge::default();
    let late = Arc::new(Mutex::new(Vec::new()));
    let submit = |d: Duration, v: u32| {
        let late = late.clone();
        let t0 = Instant::now();
        let fut = pool
            .submit(t0, g.job(d, v), move |v| late.lock().unwrap().push(v))
            .expect("admitted");
        tokio::spawn(async move { (fut.await, t0.elapsed()) })
    };
    let a = submit(2400 * MS, 1); // abandoned at 800 ms with the abandon permit
    tokio::time::sleep(250 * MS).await;
    let b = submit(20 * MS, 2); // gets the freed worker at ~800 ms: done by ~820 ms
                                // (waiters take the worker in the order they first wait for it, and a ticket first waits
                                // when its task is polled: c's task must start after b's)
    tokio::time::sleep(20 * MS).await;
    let c = submit(2400 * MS, 3); // worker at ~820 ms, abandoned at 1070 ms, keeps the worker
    tokio::time::sleep(630 * MS).await;
    let d = submit(20 * MS, 4); // waits behind c: times out at ~1700 ms
    let (a, _) = a.await.unwrap();
    let (b, tb) = b.await.unwrap();
    let (c, _) = c.await.unwrap();
    let (d, td) = d.await.unwrap();
    assert_eq!(stage(&a), Some(Stage::Solving), "{a:?}");
    assert!(matches!(b, Finished::Done { value: 2, .. }), "{b:?}");
    assert!(tb <= 800 * MS, "{tb:?}");
    assert_eq!(stage(&c), Some(Stage::Solving), "{c:?}");
    assert_eq!(stage(&d), Some(Stage::Waiting), "{d:?}");
    assert!(td <= 1050 * MS, "{td:?}");
    assert_eq!(pool.stats().abandoned_peak, 2);
    // both late results arrive (a at ~2.4 s, c at ~3.2 s) and are handed to `late`
    let t = Instant::now();
    let settled = |s: PoolStats| s.late_results == 2 && s.abandoned == 0;
    while !settled(pool.stats()) && t.elapsed() < 5000 * MS {
        tokio::time::sleep(50 * MS).await;
    }
    let s = pool.stats();
    assert_eq!((s.late_results, s.abandoned), (2, 0), "{s:?}");
    let mut got = late.lock().unwrap().clone();
    got.sort_unstable();
    assert_eq!(got, vec![1, 3]);
    assert_eq!(g.peak.load(Ordering::SeqCst), 2, "workers + max_abandoned");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_solve_is_reported_and_frees_its_worker() {
    // a long budget: printing the panic's backtrace alone can take a second
    let pool = Pool::new(limits(1, 4, 30_000, 0));
    let (p, _) = spawn(&pool, || panic!("solver bug")).await.unwrap();
    assert!(matches!(p, Finished::Panicked), "{p:?}");
    assert_eq!(p.refusal().unwrap().0, "internal");
    let (ok, t) = spawn(&pool, || 7).await.unwrap();
    assert!(matches!(ok, Finished::Done { value: 7, .. }), "{ok:?}");
    assert!(t < 1000 * MS, "{t:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dropped_ticket_gives_its_queue_slot_back() {
    let pool = Pool::new(limits(1, 1, 1000, 0));
    let g = Gauge::default();
    let running = spawn(&pool, g.job(100 * MS, 1));
    tokio::time::sleep(10 * MS).await;
    let waiting = pool.submit(Instant::now(), g.job(MS, 2), |_| ()).unwrap();
    assert!(pool.submit(Instant::now(), g.job(MS, 3), |_| ()).is_err());
    drop(waiting);
    assert_eq!(pool.stats().waiting, 0);
    assert!(pool.submit(Instant::now(), g.job(MS, 4), |_| ()).is_ok());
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
    // the exact look-up the receive loop does: microseconds
    let t = std::time::Instant::now();
    let hit = super::request::lock(&cache).get_text("", PROBLEM);
    let dt = t.elapsed();
    assert_eq!(hit.unwrap().command_id, "x-1");
    eprintln!(
        "cache hit in {:.1} us (solve {:.0} us)",
        dt.as_secs_f64() * 1e6,
        first.solve_time_us
    );
    assert!(dt < 5 * MS, "{dt:?}");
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
