//! The solver service under a flood while a move plays (issue 14, "load held"): `slew serve`,
//! `slew play`, `slew plant`, `slew record` as separate processes; this test process is the
//! player and N = 8 service clients (each its own participant), each writing M = 25 requests
//! back to back without waiting (valid small, repeated, invalid TOML, 300 KiB, slow 10-mode
//! robust problems), three times.
//!
//! Asserted: every request gets a reply (solved, an error, `busy` or `timeout`) within the
//! budget + a margin; the move played during the flood has lost = 0 in the recording, like a
//! quiet move before it, no tick skipped, and every setpoint stamped on the 500 Hz grid (the
//! intervals between the recording's /gimbal/commands publish times are exactly one period,
//! `slew_recording`'s analysis); `slew serve`'s RSS does not grow from one flood to the next
//! beyond a bound. The transport and wake-up timing (arrival period error, playback lateness,
//! end-to-end latency) is printed (`--nocapture`), not asserted: timings are benchmarks'.
//!
//! It needs a private network namespace: `tests/bus/run.sh` runs it with `--ignored`. The
//! `slew` binary is taken from `SLEW_BIN`, else from this test's target directory.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

use slew_bus::client::{SolveCaller, SolveClient};
use slew_bus::config::BusConfig;
use slew_bus::demo;
use slew_msgs::{Play, PlaybackStatus, SolveCommandRequest};
use slew_recording::stats::Quantiles;

use crate::common;
use common::{config_path, no_zeros_command, out_dir, recorded, rt, wait_status, Nodes, QUIET_LOG};

const CLIENTS: usize = 8;
const REQUESTS: usize = 25;
const BUDGET_S: f64 = 2.0;
/// Floods, one after the other, during one move: memory must level off.
const ROUNDS: usize = 3;
/// Reply latency allowed beyond the budget, which the service counts from its receipt: the
/// request's and the reply's transport and the client's scheduling on a loaded 2-core machine.
/// 1 s was exceeded once in a clean CI run (a slow request solved, answered 3.77 s after it
/// was sent, budget 2 s): where the extra 1.8 s went (server receipt or client reader) is not
/// established.
const MARGIN_S: f64 = 2.5;

/// VmRSS of process `pid` (KiB).
fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS")
}

/// What a request of the flood is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// A small valid problem, distinct per request (a real solve).
    Valid,
    /// The same small valid problem every time (a cache hit after the first).
    Repeated,
    InvalidToml,
    /// 300 KiB of text (over the service's limit).
    Huge,
    /// A 10-mode robust problem (seconds in a debug build), distinct per request.
    Slow,
}

fn kind_of(j: usize) -> Kind {
    match j % 5 {
        0 => Kind::Valid,
        1 => Kind::Repeated,
        2 => Kind::InvalidToml,
        3 => Kind::Huge,
        _ => Kind::Slow,
    }
}

/// Ten lightly damped modes, robust (two extra copies) at the first six: about 4 s to solve in
/// a debug build.
fn slow_problem(dy: f64) -> String {
    let modes: Vec<(f64, f64)> = (0..10)
        .map(|i| (0.5 + 0.37 * i as f64, 0.02 + 0.01 * (i % 3) as f64))
        .collect();
    let mut s = String::from("[system]\nmodes = [\n");
    for (hz, z) in &modes {
        s += &format!("  {{ hz = {hz}, zeta = {z} }},\n");
    }
    s += &format!("]\ndc_gain = 1.0\n[limits]\nu_min = -2.0\nu_max = 2.0\n[move]\ndy = {dy}\n");
    s += "[design]\nrobust = [\n";
    for (hz, z) in &modes[..6] {
        let w = 2.0 * std::f64::consts::PI * hz;
        let (re, im) = (-z * w, w * (1.0 - z * z).sqrt());
        s += &format!("  {{ pole = [{re:?}, {im:?}], extra = 2 }},\n");
    }
    s + "]\n"
}

fn no_zeros(c: &BusConfig) -> slew_solver::Problem {
    c.problem(no_zeros_command(c))
}

/// Request `j` of client `client` in flood `round`.
fn request(c: &BusConfig, round: usize, client: usize, j: usize) -> SolveCommandRequest {
    let n = (round * CLIENTS + client) * REQUESTS + j;
    let base = no_zeros(c);
    let text = match kind_of(j) {
        Kind::Valid => {
            let mut p = base;
            p.motion.dy *= 1.0 + 1e-4 * n as f64;
            toml::to_string(&p).unwrap()
        }
        Kind::Repeated => toml::to_string(&base).unwrap(),
        Kind::InvalidToml => "[system\nnot toml".into(),
        Kind::Huge => {
            let mut t = "# padding\n".repeat(300 * 1024 / 10);
            t += &toml::to_string(&base).unwrap();
            t
        }
        Kind::Slow => slow_problem(1.0 + 1e-4 * n as f64),
    };
    SolveCommandRequest {
        problem_toml: text,
        method: String::new(),
    }
}

/// One reply: the request's kind, its `error_kind` (empty: solved), send-to-reply latency.
type Reply = (Kind, String, Duration);

/// Write all of `client`'s requests back to back, then collect the replies (by request id)
/// until all are in or `wait` has passed; returns the replies and the requests unanswered.
async fn flood_client(
    caller: &SolveCaller,
    c: &BusConfig,
    round: usize,
    client: usize,
    wait: Duration,
) -> (Vec<Reply>, usize) {
    let mut pending = BTreeMap::new();
    for j in 0..REQUESTS {
        let req = request(c, round, client, j);
        let sent = Instant::now();
        let id = caller.send(req).await.expect("send request");
        pending.insert(id, (kind_of(j), sent));
    }
    let start = Instant::now();
    let mut got = Vec::new();
    while !pending.is_empty() && start.elapsed() < wait {
        match caller.try_receive() {
            Ok(Some((id, resp))) => {
                if let Some((kind, sent)) = pending.remove(&id) {
                    got.push((kind, resp.error_kind, sent.elapsed()));
                }
            }
            Ok(None) => tokio::time::sleep(Duration::from_millis(1)).await,
            Err(e) => eprintln!("client {client}: bad reply sample: {e:?}"),
        }
    }
    (got, pending.len())
}

fn quantiles_ms(lat: &[Duration]) -> String {
    let q = Quantiles::of(lat.iter().map(|d| d.as_secs_f64() * 1e3).collect());
    let f = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.1}"));
    format!(
        "p50 {} ms, p99 {} ms, max {} ms",
        f(q.p50),
        f(q.p99),
        f(q.max)
    )
}

/// The scenario with a 2 s budget (the shipped 5 s would only make the test longer).
fn flood_config(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(config_path()).unwrap();
    let variant = text.replacen("budget_s = 5.0", &format!("budget_s = {BUDGET_S:?}"), 1);
    assert!(variant.contains(&format!("budget_s = {BUDGET_S:?}")));
    let p = dir.join("flood.toml");
    std::fs::write(&p, variant).unwrap();
    p
}

#[test]
#[ignore = "needs a private network namespace: tests/bus/run.sh runs it"]
fn a_flood_of_requests_is_answered_within_budget_while_a_move_streams() {
    let out = out_dir("slew-flood");
    let rec = out.join("flood.mcap");
    let _ = std::fs::remove_file(&rec);
    let cfg_path = flood_config(&out);
    let serve_log = out.join("flood-serve.log");
    let (cp, os) = (cfg_path.display().to_string(), rec.display().to_string());
    let mut nodes = Nodes::start_logged(&[
        (&["record", "--config", &cp, "--out", &os], QUIET_LOG, None),
        (
            &["serve", "--config", &cp],
            &format!("{QUIET_LOG},slew_bus::serve=info"),
            Some(&serve_log),
        ),
        (&["plant", "--config", &cp], QUIET_LOG, None),
        (&["play", "--config", &cp], QUIET_LOG, None),
    ]);
    let serve_pid = nodes.pid("serve");
    let c = Arc::new(BusConfig::load(&cfg_path).unwrap());
    let rt = rt();
    let c2 = c.clone();
    let (quiet_id, flood_id, replies, rss, flood_span, move_ends) = rt.block_on(async move {
        let c = c2;
        let common::Session {
            mut node,
            client,
            play,
            status,
        } = common::session(&c, "flood_player", true).await;
        let mut clients = Vec::new();
        for i in 0..CLIENTS {
            let cl = SolveClient::connect(&c, &format!("flood_client_{i}"), |_| Ok(()))
                .await
                .expect("flood client");
            assert_eq!(
                cl.client.attempts, 1,
                "issue 14: solver service matched only on attempt {}",
                cl.client.attempts
            );
            clients.push(cl);
        }
        let solve = |text: String| {
            let f = client.call(SolveCommandRequest {
                problem_toml: text,
                method: String::new(),
            });
            async move { f.await.expect("call") }
        };
        let text = toml::to_string(&no_zeros(&c)).unwrap();
        let q = solve(text.clone()).await;
        assert_eq!(q.error_kind, "", "{}", q.error_message);
        // the same request again: from the cache, under an id of its own, and playable
        let f = solve(text).await;
        assert_eq!(f.error_kind, "", "{}", f.error_message);
        assert_ne!(f.command_id, q.command_id);
        assert_eq!(f.switch_times, q.switch_times);
        let mut st = std::pin::pin!(status.async_stream());
        // quiet: a move with nothing else going on
        let hold_s = 12.0;
        play.publish(Play {
            command_id: q.command_id.clone(),
            hold_s,
            ..Default::default()
        })
        .expect("play");
        let quiet_done = wait_status(&mut st, &q.command_id, PlaybackStatus::STATE_DONE).await;
        assert_eq!(
            quiet_done.state,
            PlaybackStatus::STATE_DONE,
            "{}",
            quiet_done.message
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
        let rss_before = rss_kib(serve_pid);
        // the floods, one after the other, during the second move
        play.publish(Play {
            command_id: f.command_id.clone(),
            hold_s,
            ..Default::default()
        })
        .expect("play");
        wait_status(&mut st, &f.command_id, PlaybackStatus::STATE_PLAYING).await;
        // the status is sent as the move is admitted, just before its first tick
        tokio::time::sleep(Duration::from_millis(50)).await;
        let flood_start = slew_msgs::system_now_ns();
        let wait = Duration::from_secs_f64(BUDGET_S + MARGIN_S + 10.0);
        let mut rounds = Vec::new();
        let mut rss = vec![rss_before];
        for round in 0..ROUNDS {
            let t = Instant::now();
            let all = futures::future::join_all(
                clients
                    .iter()
                    .enumerate()
                    .map(|(i, cl)| flood_client(&cl.client, &c, round, i, wait)),
            )
            .await;
            eprintln!(
                "flood round {round}: {} requests answered in {:.2} s",
                CLIENTS * REQUESTS,
                t.elapsed().as_secs_f64()
            );
            tokio::time::sleep(Duration::from_millis(500)).await;
            rss.push(rss_kib(serve_pid));
            rounds.push(all);
        }
        let flood_end = slew_msgs::system_now_ns();
        let flood_done = wait_status(&mut st, &f.command_id, PlaybackStatus::STATE_DONE).await;
        assert_eq!(
            flood_done.state,
            PlaybackStatus::STATE_DONE,
            "{}",
            flood_done.message
        );
        let move_end = flood_done.start_time.to_nanos() + flood_done.ticks_sent * 2_000_000;
        recorded(&mut node, &c, &flood_done).await;
        drop(clients);
        drop(node);
        (
            q.command_id,
            f.command_id,
            rounds,
            rss,
            (flood_start, flood_end),
            (flood_done.start_time.to_nanos(), move_end),
        )
    });
    drop(rt);
    common::assert_clean_exit(&nodes.stop());
    let serve_summary: Vec<String> = std::fs::read_to_string(&serve_log)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.contains("serve: "))
        .map(str::to_string)
        .collect();

    // every request answered within budget + margin, with a reason when not solved
    let limit = Duration::from_secs_f64(BUDGET_S + MARGIN_S);
    for (round, all) in replies.iter().enumerate() {
        let mut by_outcome: BTreeMap<(Kind, String), usize> = BTreeMap::new();
        let mut lat = Vec::new();
        for (client, (got, unanswered)) in all.iter().enumerate() {
            assert_eq!(
                *unanswered, 0,
                "round {round}: client {client} got no reply to {unanswered} requests"
            );
            for (kind, err, d) in got {
                *by_outcome.entry((*kind, err.clone())).or_default() += 1;
                lat.push(*d);
                assert!(*d <= limit, "round {round}: a {kind:?} request answered {err:?} after {d:?} (budget {BUDGET_S} s)");
                let expected: &[&str] = match kind {
                    Kind::Valid | Kind::Repeated | Kind::Slow => &["", "busy", "timeout"],
                    Kind::InvalidToml => &["parse", "busy", "timeout"],
                    Kind::Huge => &["too_large"],
                };
                assert!(
                    expected.contains(&err.as_str()),
                    "round {round}: {kind:?} answered {err:?}"
                );
            }
        }
        let count = |f: &dyn Fn(&str) -> bool| {
            by_outcome
                .iter()
                .filter(|((_, e), _)| f(e))
                .map(|(_, n)| n)
                .sum::<usize>()
        };
        eprintln!(
            "round {round}: {} replies: {} solved, {} errors, {} busy, {} timeout; latency {}",
            lat.len(),
            count(&|e| e.is_empty()),
            count(&|e| !e.is_empty() && e != "busy" && e != "timeout"),
            count(&|e| e == "busy"),
            count(&|e| e == "timeout"),
            quantiles_ms(&lat)
        );
        eprintln!("round {round} by kind: {by_outcome:?}");
        assert_eq!(lat.len(), CLIENTS * REQUESTS);
        // repeated requests are answered from the cache, even when the workers are busy
        assert_eq!(
            by_outcome.get(&(Kind::Repeated, String::new())),
            Some(&(CLIENTS * REQUESTS / 5)),
            "{by_outcome:?}"
        );
    }
    for l in &serve_summary {
        eprintln!("{l}");
    }

    // the stream: lost = 0 in both moves; the flood happened during the second
    let (move_start, move_end) = move_ends;
    assert!(
        flood_span.0 >= move_start && flood_span.1 <= move_end,
        "the flood ({} .. {} ns) was not within the move ({move_start} .. {move_end} ns)",
        flood_span.0,
        flood_span.1
    );
    let analysis = demo::analyze_recording(&rec, &c).unwrap();
    let mut arrival = Vec::new();
    for (what, id) in [("quiet", &quiet_id), ("flood", &flood_id)] {
        let m = analysis
            .finished_move(id)
            .unwrap_or_else(|| panic!("{what} move in the recording"));
        let s = &m.stream;
        eprintln!(
            "{what} move: {} setpoints recorded of {:?} sent, lost {:?}, period error p50 {:?} us p99 {:?} us max {:?} us, playback max lateness {:?} us",
            s.setpoints_recorded, s.ticks_sent, s.setpoints_lost, s.period_error_us.p50, s.period_error_us.p99, s.period_error_us.max, s.max_lateness_us_reported
        );
        assert_eq!(s.setpoints_lost, Some(0), "{what} move lost setpoints");
        assert_eq!(
            (s.sequence_missing, s.sequence_out_of_order),
            (0, 0),
            "{what}"
        );
        assert_eq!(s.ticks_skipped_reported, Some(0), "{what}");
        // every setpoint carries its tick's grid time (stamps = tick time, issue 14): the
        // intervals between a move's own stamps are exactly one period, a skipped or
        // mis-stamped tick would show here
        assert_eq!(
            s.period_error_us.max,
            Some(0.0),
            "{what} move: setpoint stamps off the 500 Hz grid"
        );
        arrival.push((
            s.arrival_period_error_us.p99,
            s.max_lateness_us_reported,
            s.end_to_end_latency_us.p99,
        ));
    }
    // transport and wake-up timing: reported, not asserted (timings belong in benchmarks)
    for (what, (a, l, e2e)) in ["quiet", "flood"].iter().zip(&arrival) {
        eprintln!(
            "{what} move: arrival period error p99 {a:?} us, playback max lateness {l:?} us, end-to-end p99 {e2e:?} us"
        );
    }

    // memory: bounded, and level from one flood to the next once the request reader's cache
    // (256 samples, some of them 300 KiB) is full
    let mib = |k: u64| k as f64 / 1024.0;
    let figures: Vec<String> = rss.iter().map(|k| format!("{:.1}", mib(*k))).collect();
    eprintln!(
        "slew serve VmRSS (MiB) before and after each flood: {}",
        figures.join(", ")
    );
    let (first, last) = (rss[1], rss[ROUNDS]);
    assert!(
        last <= rss[ROUNDS - 1] + 16 * 1024,
        "serve grew {:.1} MiB in the last flood",
        mib(last.saturating_sub(rss[ROUNDS - 1]))
    );
    assert!(
        last <= first + 48 * 1024 && last <= rss[0] + 160 * 1024,
        "serve grew from {:.1} to {:.1} MiB",
        mib(rss[0]),
        mib(last)
    );
}
