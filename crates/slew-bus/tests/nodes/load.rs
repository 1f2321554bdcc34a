//! The demo's figures hold under load (issue 14, "time that belongs to the data"): `slew demo`
//! (its own process: serve, playback, plant and recorder nodes on the bus) runs the demo
//! scenario twice, once on a quiet machine and once while busy loops started by this test
//! (threads spinning at normal priority, two per core) saturate every core. The scenario is
//! `config/mace.toml`: the playback loop and the plant thread run under SCHED_FIFO where
//! permitted (root in the test's namespace), everything else (the sender thread and the DDS
//! threads that carry the setpoints to the plant and the states to the recorder, the
//! recorder, the solver) at normal priority beside the busy loops, so setpoints reach the
//! plant late, in bursts, and joint states are sent late: the figures must not care.
//!
//! The scenario's `skip_after_periods = 250` (0.5 s) matters here: a skipped tick is not sent
//! at all, so the plant gets another command (it holds the setpoint before it) and its figures
//! change for a reason that is not timing; the playback reports it (`skip` in the demo table).
//! On the machines this was written on (a VM whose kernel does not preempt kernel code,
//! `PREEMPT_NONE`, beside other builds) even a SCHED_FIFO loop that went to sleep in time is
//! sometimes woken 25 to 60 ms late (about once in six loaded demo runs): with a 20 ms limit
//! those ticks were skipped, with 0.5 s they are sent late, with the time of their tick, and
//! change nothing. Without real-time priority (`sched_fifo_priority = 0`) on such a machine
//! the loop is 20 to 120 ms late several times per run.
//!
//! Asserted: the plant and command figures of every move (residual, settling times, rise,
//! overshoot, command end, initial position, target, setpoints sent and recorded, setpoints
//! lost = 0, the moves' spacing on the grid, joint states per window) are the same in both
//! runs, within the plant's own noise (`noise_std`, 0 in this scenario: then identical). They
//! are computed on the stamps of the data (setpoint = its tick, joint state = the tick it
//! belongs to). Transport timing (end-to-end latency, the playback's late ticks and lateness,
//! joint states published more than a period after their tick) is printed for both runs,
//! never asserted.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`. The
//! `slew` binary is taken from `SLEW_BIN`, else from this test's target directory.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use slew_bus::config::BusConfig;
use slew_bus::demo;
use slew_msgs::{cdr, JointState};
use slew_recording::analysis::{Analysis, MoveReport};
use slew_recording::read::Recording;

use crate::common;
use common::{config_path, out_dir, repo, slew_bin, QUIET_LOG};

/// Where this file's tests write, unless `SLEW_BUS_OUT` says.
const OUT: &str = "slew-bus-load";
/// The longest one demo run may take (solving and playing four moves, loaded).
const DEMO_LIMIT: Duration = Duration::from_secs(600);

/// Run `slew demo --config cfg --out out` to its end; panics unless it exits with 0.
fn run_demo(cfg: &Path, out: &Path) -> Duration {
    let _ = std::fs::remove_file(out);
    let t = Instant::now();
    let mut child = Command::new(slew_bin())
        .args(["demo", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .current_dir(repo())
        .env("RUST_LOG", QUIET_LOG)
        .stdin(Stdio::null())
        .spawn()
        .expect("start slew demo");
    let status = loop {
        match child.try_wait().expect("wait for slew demo") {
            Some(s) => break s,
            None if t.elapsed() < DEMO_LIMIT => std::thread::sleep(Duration::from_millis(100)),
            None => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("slew demo still running after {DEMO_LIMIT:?}");
            }
        }
    };
    assert_eq!(status.code(), Some(0), "slew demo {}", out.display());
    t.elapsed()
}

/// Busy loops on every core: `n` threads spinning until dropped.
struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl Load {
    fn start(n: usize) -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|i| {
                let stop = stop.clone();
                std::thread::Builder::new()
                    .name(format!("busy-{i}"))
                    .spawn(move || {
                        let (mut x, mut spins) = (i as u64 | 1, 0u64);
                        while !stop.load(Ordering::Relaxed) {
                            for _ in 0..10_000 {
                                x = std::hint::black_box(x.wrapping_mul(6364136223846793005) + 1);
                            }
                            spins += 1;
                        }
                        spins
                    })
                    .unwrap()
            })
            .collect();
        Load { stop, threads }
    }

    /// Stop the loops; returns their rounds of 10 000 multiplications.
    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.threads.into_iter().map(|t| t.join().unwrap()).sum()
    }
}

/// (busy, total) jiffies of all cores so far (`/proc/stat`; busy = all but idle and iowait).
fn machine_jiffies() -> (u64, u64) {
    let stat = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let v: Vec<u64> = stat
        .lines()
        .next()
        .unwrap_or_default()
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    let total: u64 = v.iter().take(8).sum();
    let idle = v.get(3).copied().unwrap_or(0) + v.get(4).copied().unwrap_or(0);
    (total - idle, total)
}

/// CPU time of this process so far (ns).
fn process_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid, writable timespec; the clock exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Joint states published (DDS source timestamp = the plant's send time) more than `dt_ns`
/// after the time they are stamped with: each would have been taken for a later state had
/// the analysis aligned states by their publish times; and the largest such delay (us).
fn states_published_late(path: &Path, topic: &str, dt_ns: u64) -> (usize, f64) {
    let rec = Recording::read(path).unwrap();
    let mut late = 0;
    let mut worst = 0u64;
    for m in rec.topic_messages(topic) {
        if let Ok(js) = cdr::decode::<JointState>(&m.data) {
            let d = m.publish_time.saturating_sub(js.header.stamp.to_nanos());
            worst = worst.max(d);
            if d > dt_ns {
                late += 1;
            }
        }
    }
    (late, worst as f64 / 1e3)
}

fn fmt(x: Option<f64>, scale: f64) -> String {
    x.map(|v| format!("{:.6}", v * scale))
        .unwrap_or_else(|| "-".into())
}

fn print_run(what: &str, a: &Analysis, took: Duration, late_states: (usize, f64)) {
    eprintln!(
        "{what} run ({:.1} s): {} moves; {} joint states published more than a period after their tick (worst {:.0} us)",
        took.as_secs_f64(),
        a.moves.len(),
        late_states.0,
        late_states.1
    );
    eprintln!(
        "  {:<3} {:<13} {:>13} {:>9} {:>9} {:>9} {:>6} {:>8} {:>5} | {:>5} {:>10} {:>9} {:>9}",
        "#",
        "kind",
        "resid[mdeg]",
        "set2%[s]",
        "end[s]",
        "rise[s]",
        "sent",
        "recorded",
        "lost",
        "late",
        "maxlate_us",
        "e2e p50",
        "e2e p99"
    );
    for m in &a.moves {
        let (r, s) = (&m.response, &m.stream);
        eprintln!(
            "  {:<3} {:<13} {:>13} {:>9} {:>9} {:>9} {:>6} {:>8} {:>5} | {:>5} {:>10.0} {:>9.0} {:>9.0}",
            m.index,
            m.kind.as_deref().unwrap_or("-"),
            fmt(r.peak_residual, 1f64.to_degrees() * 1e3),
            fmt(r.settling_time_2pct_s, 1.0),
            fmt(r.command_end_s, 1.0),
            fmt(r.rise_time_s, 1.0),
            s.ticks_sent.unwrap_or(0),
            s.setpoints_recorded,
            s.setpoints_lost.map_or_else(|| "-".to_string(), |n| n.to_string()),
            s.ticks_late_reported.unwrap_or(0),
            s.max_lateness_us_reported.unwrap_or(f64::NAN),
            s.end_to_end_latency_us.p50.unwrap_or(f64::NAN),
            s.end_to_end_latency_us.p99.unwrap_or(f64::NAN),
        );
    }
}

/// `a` and `b` agree within `tol` (both absent also agrees).
fn same(what: &str, a: Option<f64>, b: Option<f64>, tol: f64) -> Result<(), String> {
    match (a, b) {
        (None, None) => Ok(()),
        (Some(x), Some(y)) if (x - y).abs() <= tol => Ok(()),
        _ => Err(format!(
            "{what}: quiet {a:?}, loaded {b:?} (tolerance {tol:e})"
        )),
    }
}

/// Every plant and command figure of move `q` (quiet) against `l` (loaded); `noise` = the
/// plant's noise standard deviation (rad), `last`: the move ends the recording (its window,
/// and so its joint state count, runs to the recorder's stop).
fn compare(q: &MoveReport, l: &MoveReport, noise: f64, last: bool) -> Vec<String> {
    let (rq, rl) = (&q.response, &l.response);
    let (sq, sl) = (&q.stream, &l.stream);
    // positions: identical without noise; with noise, a few standard deviations
    let pos = 1e-12 + 6.0 * noise;
    // times: stamps are exact; with noise a threshold crossing may move by a sample or two
    let time = if noise > 0.0 { 0.0041 } else { 1e-9 };
    let pct = |p: f64| p * 100.0 / rq.move_size.unwrap_or(1.0).abs().max(1e-12);
    let mut bad = Vec::new();
    let mut check = |r: Result<(), String>| {
        if let Err(e) = r {
            bad.push(format!("move {} ({:?}): {e}", q.index, q.kind));
        }
    };
    check(if q.kind == l.kind && q.state == l.state {
        Ok(())
    } else {
        Err(format!(
            "kind/state {:?}/{:?} vs {:?}/{:?}",
            q.kind, q.state, l.kind, l.state
        ))
    });
    // (figure, quiet, loaded, tolerance)
    let figures = [
        (
            "initial position",
            rq.initial_position,
            rl.initial_position,
            pos,
        ),
        ("target", rq.target, rl.target, pos),
        ("move size", rq.move_size, rl.move_size, pos),
        (
            "peak residual",
            rq.peak_residual,
            rl.peak_residual,
            2.0 * pos,
        ),
        (
            "peak residual %",
            rq.peak_residual_pct,
            rl.peak_residual_pct,
            pct(2.0 * pos) + 1e-9,
        ),
        (
            "overshoot %",
            rq.overshoot_pct,
            rl.overshoot_pct,
            pct(2.0 * pos) + 1e-9,
        ),
        ("arrival time", rq.arrival_time_s, rl.arrival_time_s, 0.0),
        ("command end", rq.command_end_s, rl.command_end_s, 1e-9),
        ("t10", rq.t10_s, rl.t10_s, time),
        ("t90", rq.t90_s, rl.t90_s, time),
        ("rise time", rq.rise_time_s, rl.rise_time_s, 2.0 * time),
        (
            "settling 2 %",
            rq.settling_time_2pct_s,
            rl.settling_time_2pct_s,
            time,
        ),
        (
            "settling 5 %",
            rq.settling_time_5pct_s,
            rl.settling_time_5pct_s,
            time,
        ),
    ];
    for (what, a, b, tol) in figures {
        check(same(what, a, b, tol));
    }
    let counts = |s: &slew_recording::analysis::MoveStream| {
        (
            s.ticks_sent,
            s.ticks_skipped_reported,
            s.ticks_failed_reported,
            s.setpoints_recorded,
            s.setpoints_lost,
        )
    };
    check(
        if counts(sq) == counts(sl) && sq.setpoints_lost == Some(0) {
            Ok(())
        } else {
            Err(format!(
                "setpoints (sent, skipped, failed, recorded, lost): quiet {:?}, loaded {:?}",
                counts(sq),
                counts(sl)
            ))
        },
    );
    if !last {
        check(if sq.states_recorded == sl.states_recorded {
            Ok(())
        } else {
            Err(format!(
                "joint states in the window: quiet {}, loaded {}",
                sq.states_recorded, sl.states_recorded
            ))
        });
    }
    bad
}

#[test]
#[ignore = "needs DDS inside a private network namespace: tests/bus/run.sh runs it with --ignored"]
fn demo_figures_are_the_same_on_a_quiet_and_on_a_saturated_machine() {
    let dir = out_dir(OUT);
    let cfg_path = config_path();
    let cfg = BusConfig::load(&cfg_path).unwrap();
    let dt_ns = (1e9 / cfg.playback.rate_hz).round() as u64;
    let (quiet, loaded) = (dir.join("demo-quiet.mcap"), dir.join("demo-loaded.mcap"));

    let took_quiet = run_demo(&cfg_path, &quiet);

    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let spinners = (2 * cores).max(4);
    let (cpu0, t0, j0) = (process_cpu_ns(), Instant::now(), machine_jiffies());
    let load = Load::start(spinners);
    let took_loaded = run_demo(&cfg_path, &loaded);
    let rounds = load.stop();
    let ours = (process_cpu_ns() - cpu0) as f64 / t0.elapsed().as_nanos() as f64;
    let j1 = machine_jiffies();
    let busy = (j1.0 - j0.0) as f64 / (j1.1 - j0.1).max(1) as f64;
    eprintln!(
        "load: {spinners} busy threads on {cores} cores took {ours:.2} cores on average during the loaded run ({rounds} rounds); the cores were {:.1} % busy",
        100.0 * busy
    );
    // the load was there: every core busy nearly all the time
    assert!(
        busy >= 0.9,
        "the cores were only {:.1} % busy during the loaded run: no load",
        100.0 * busy
    );

    let a = demo::analyze_recording(&quiet, &cfg).unwrap();
    let b = demo::analyze_recording(&loaded, &cfg).unwrap();
    let topic = &cfg.topics.joint_states;
    print_run(
        "quiet",
        &a,
        took_quiet,
        states_published_late(&quiet, topic, dt_ns),
    );
    print_run(
        "loaded",
        &b,
        took_loaded,
        states_published_late(&loaded, topic, dt_ns),
    );

    let n = cfg.demo.commands.len();
    assert_eq!(a.moves.len(), n, "quiet: every demo command played");
    assert_eq!(b.moves.len(), n, "loaded: every demo command played");
    // the live-shaped segment (a move no Play sent): its figures depend on the tick each
    // target landed on, so what is asserted of it in both runs is that its stream is the
    // shapers' output for the recorded targets, bit for bit
    for (run, path, x) in [("quiet", &quiet, &a), ("loaded", &loaded, &b)] {
        let live = demo::live::explain(path, &cfg, x).unwrap();
        let want = cfg
            .demo
            .commands
            .iter()
            .filter(|c| c.live_shaping_s.is_some())
            .count();
        assert_eq!(live.len(), want, "{run}: the live-shaped segments");
        for seg in &live {
            assert_eq!(
                seg.explained,
                Ok(()),
                "{run}: the live-shaped stream is the filter of its targets"
            );
            assert!(seg.landed > 50, "{run}: {} targets landed", seg.landed);
            eprintln!(
                "{run} live segment: {} targets on {} ticks, {} setpoints = the shapers' output bit for bit; residual by sim {:?} mdeg, unshaped {:?} mdeg",
                seg.targets,
                seg.landed,
                seg.ticks,
                seg.sim.iter().map(|r| r.to_degrees() * 1e3).collect::<Vec<_>>(),
                seg.unshaped.iter().map(|r| r.to_degrees() * 1e3).collect::<Vec<_>>()
            );
        }
    }
    let played = |x: &Analysis| -> Vec<MoveReport> {
        x.moves
            .iter()
            .filter(|m| m.source == "status")
            .cloned()
            .collect()
    };
    let (a, b) = (
        Analysis {
            moves: played(&a),
            ..a
        },
        Analysis {
            moves: played(&b),
            ..b
        },
    );
    let n = a.moves.len();
    // the moves' places on the grid, relative to the first
    let offsets = |x: &Analysis| -> Vec<u64> {
        x.moves
            .iter()
            .map(|m| m.start_ns - x.moves[0].start_ns)
            .collect()
    };
    assert_eq!(offsets(&a), offsets(&b), "the moves' spacing (ns)");
    assert!(
        offsets(&a).iter().all(|o| o % dt_ns == 0),
        "tick 0 of every move on one grid: {:?}",
        offsets(&a)
    );
    let mut bad = Vec::new();
    for (i, (q, l)) in a.moves.iter().zip(&b.moves).enumerate() {
        bad.extend(compare(q, l, cfg.plant.noise_std, i + 1 == n));
    }
    assert!(
        bad.is_empty(),
        "figures differ between the quiet and the loaded run:\n{}",
        bad.join("\n")
    );
    eprintln!(
        "all plant and command figures of the {n} moves identical (noise_std {}) quiet vs loaded",
        cfg.plant.noise_std
    );
}
