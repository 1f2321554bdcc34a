//! Minimal reproduction of issue 14, "a fresh client participant never matches the solver
//! service", against ros2-client 0.12.1 / RustDDS 0.15.1 only (no slew code in the plain mode).
//!
//! One server participant with one service (`/repro/add`, `ServiceMapping::Enhanced`, reliable
//! keep-last QoS) answers requests; then `--trials` fresh client participants are made in
//! sequence, each with the service client (and `--extra` more publishers and subscriptions, as
//! slew's clients have), its spinner started, and `--wait`:
//! - `plain`: ros2-client's `Client::wait_for_service` with a `--timeout-s` timeout (what slew
//!   did until issue 14);
//! - `rearm`: slew's [`slew_bus::client::wait_for_service`] (the mitigation).
//!
//! A trial that times out is then examined: does RustDDS's discovery database hold the
//! server's request reader and reply writer, does a *new* `wait_for_service` future resolve at
//! once (then the match is in ros2-client's tables), is a call answered, and (plain) is the
//! trial's own future still pending 1 s after that (then its wake-up was lost for good)?
//! See docs/discovery-flake.md. Run it inside a private network namespace, e.g.
//!
//! ```text
//! unshare --net bash -c 'ip link set lo up; ip link set lo multicast on;
//!   target/debug/examples/discovery_repro --trials 200 --timeout-s 3'
//! ```
//!
//! `RUST_LOG=ros2_client=debug` shows the events ros2-client drops (`send_status_event: Send
//! error ... Full`).

use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile, ServiceMapping,
    ServiceTypeName,
};
use rustdds::{DomainParticipantBuilder, RTPSEntity};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Wait {
    /// `Client::wait_for_service` once, with the timeout
    Plain,
    /// `slew_bus::client::wait_for_service` (re-armed: re-reads the match tables)
    Rearm,
}

#[derive(Parser, Debug)]
struct Args {
    /// Client participants tried, one after the other.
    #[arg(long, default_value_t = 50)]
    trials: u32,
    /// How long one client waits for the service.
    #[arg(long, default_value_t = 5.0)]
    timeout_s: f64,
    /// How the client waits.
    #[arg(long, value_enum, default_value_t = Wait::Plain)]
    wait: Wait,
    /// Extra publisher + subscription pairs on each client node (slew's clients have 1-2).
    #[arg(long, default_value_t = 1)]
    extra: u32,
    /// Worker threads of the tokio runtime (the multi-process tests use 2).
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// DDS domain.
    #[arg(long, default_value_t = 0)]
    domain: u16,
    /// Other participants on the bus all along (like slew's plant, playback and recorder),
    /// each with a publisher and a subscription on each of the `--extra` topics.
    #[arg(long, default_value_t = 0)]
    bystanders: u32,
    /// Pause between trials, in ms.
    #[arg(long, default_value_t = 0)]
    pause_ms: u64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct AddRequest {
    a: i64,
    b: i64,
}
impl ros2_client::Message for AddRequest {}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct AddResponse {
    sum: i64,
}
impl ros2_client::Message for AddResponse {}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Text {
    data: String,
}
impl ros2_client::Message for Text {}

const SERVICE: (&str, &str) = ("/repro", "add");
const REQUEST_TOPIC: &str = "rq/repro/addRequest";
const REPLY_TOPIC: &str = "rr/repro/addReply";

fn qos() -> QosProfile {
    use ros2_client::qos::{Durability, History, Reliability, WhenFull};
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Fail,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 16 })
}

/// A participant on loopback only, as a ros2-client context.
fn context(domain: u16) -> Context {
    let dp = DomainParticipantBuilder::new(domain)
        .with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)])
        .build()
        .expect("participant");
    Context::from_domain_participant(dp).expect("context")
}

fn node(ctx: &Context, name: &str) -> Node {
    ctx.new_node(
        NodeName::new("/repro", name).unwrap(),
        NodeOptions::new().enable_rosout(false),
    )
    .expect("node")
}

fn spawn_spinner(node: &mut Node) {
    let sp = node.spinner().expect("spinner");
    tokio::spawn(async move {
        if let Err(e) = sp.spin().await {
            eprintln!("spinner ended: {e:?}");
        }
    });
}

fn extra_topic(n: &mut Node, k: u32) -> rustdds::Topic {
    n.create_topic(
        &Name::new("/repro", &format!("extra_{k}")).unwrap(),
        MessageTypeName::new("std_msgs", "String"),
        &qos(),
    )
    .expect("topic")
}

fn service_name() -> Name {
    Name::new(SERVICE.0, SERVICE.1).unwrap()
}

fn service_type() -> ServiceTypeName {
    ServiceTypeName::new("repro_interfaces", "Add")
}

/// What one trial saw.
#[derive(Debug)]
struct Trial {
    /// How long `wait_for_service` took (`None`: timed out).
    matched: Option<Duration>,
    /// `--wait rearm`: how many `wait_for_service` futures were made (1: the first resolved),
    /// and whether the last one resolved when first polled (the match was in the tables already).
    arms: u32,
    at_once: bool,
    /// After a timeout: the server's request reader / reply writer in the discovery database.
    db_reader: bool,
    db_writer: bool,
    /// After a timeout: a new `wait_for_service` future resolved within 100 ms.
    rewait: bool,
    /// After a timeout: a call was answered within 3 s.
    answered: bool,
    /// `--wait plain`, after a timeout: the match was in the tables (`rewait`) and the first
    /// future still did not resolve within 1 s more: its wake-up was lost, it would wait forever.
    hung: bool,
}

async fn trial(args: &Args, i: u32, server: rustdds::GUID) -> Trial {
    let ctx = context(args.domain);
    let mut n = node(&ctx, &format!("client_{i}"));
    let client = n
        .create_client::<AddRequest, AddResponse>(
            ServiceMapping::Enhanced,
            &service_name(),
            &service_type(),
            qos(),
            qos(),
        )
        .expect("client");
    // more endpoints, like slew's clients (Play publisher, PlaybackStatus subscription)
    let mut extra_pubs = Vec::new();
    let mut extra_subs = Vec::new();
    for k in 0..args.extra {
        let t = extra_topic(&mut n, k);
        extra_pubs.push(n.create_publisher::<Text>(&t, Some(qos())).expect("pub"));
        extra_subs.push(n.create_subscription::<Text>(&t, Some(qos())).expect("sub"));
    }
    spawn_spinner(&mut n);
    let limit = Duration::from_secs_f64(args.timeout_s);
    let t0 = Instant::now();
    let mut arms = 0;
    let at_once = std::cell::Cell::new(false);
    // kept after a timeout: does it stay pending while a new one resolves at once?
    let mut first = std::pin::pin!(client.wait_for_service(&n));
    let matched = match args.wait {
        Wait::Plain => tokio::time::timeout(limit, first.as_mut())
            .await
            .ok()
            .map(|()| t0.elapsed()),
        // slew_bus::client::wait_for_service is `rearmed(limit, || client.wait_for_service(..))`;
        // spelled out here to count the futures it makes
        Wait::Rearm => slew_bus::client::rearmed(limit, || {
            arms += 1;
            let f = client.wait_for_service(&n);
            let at_once = &at_once;
            async move {
                let mut f = std::pin::pin!(f);
                at_once.set(futures::poll!(f.as_mut()).is_ready());
                if !at_once.get() {
                    f.await;
                }
            }
        })
        .await
        .then(|| t0.elapsed()),
    };
    let mut t = Trial {
        matched,
        arms,
        at_once: at_once.get(),
        db_reader: false,
        db_writer: false,
        rewait: false,
        answered: false,
        hung: false,
    };
    if t.matched.is_none() {
        let dp = ctx.domain_participant();
        t.db_reader = dp.discovered_readers().iter().any(|r| {
            r.subscription_topic_data.topic_name == REQUEST_TOPIC
                && r.reader_proxy.remote_reader_guid.prefix == server.prefix
        });
        t.db_writer = dp.discovered_writers().iter().any(|w| {
            w.publication_topic_data.topic_name == REPLY_TOPIC
                && w.writer_proxy.remote_writer_guid.prefix == server.prefix
        });
        t.rewait = tokio::time::timeout(Duration::from_millis(100), client.wait_for_service(&n))
            .await
            .is_ok();
        // the match is in the tables: the plain future has had all the time to see it
        t.hung = args.wait == Wait::Plain
            && t.rewait
            && tokio::time::timeout(Duration::from_secs(1), first.as_mut())
                .await
                .is_err();
        let call = client.async_call_service(AddRequest {
            a: i64::from(i),
            b: 1,
        });
        t.answered = matches!(
            tokio::time::timeout(Duration::from_secs(3), call).await,
            Ok(Ok(AddResponse { sum })) if sum == i64::from(i) + 1
        );
    }
    // (dropped in reverse order: endpoints, the wait, client, node, participant)
    drop(extra_pubs);
    drop(extra_subs);
    t
}

fn main() {
    let args = Args::parse();
    slew_bus::cli::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(args.workers)
        .enable_all()
        .build()
        .expect("runtime");
    rt.block_on(async {
        // the server: one participant, one node, one service, answering
        let sctx = context(args.domain);
        let server_guid = sctx.domain_participant().guid();
        let mut snode = node(&sctx, "server");
        let server = snode
            .create_server::<AddRequest, AddResponse>(
                ServiceMapping::Enhanced,
                &service_name(),
                &service_type(),
                qos(),
                qos(),
            )
            .expect("server");
        spawn_spinner(&mut snode);
        let answering = tokio::spawn(async move {
            loop {
                match server.async_receive_request().await {
                    Ok((id, AddRequest { a, b })) => {
                        let _ = server
                            .async_send_response(id, AddResponse { sum: a + b })
                            .await;
                    }
                    Err(e) => eprintln!("request error: {e:?}"),
                }
            }
        });

        let mut bystanders = Vec::new();
        for b in 0..args.bystanders {
            let ctx = context(args.domain);
            let mut n = node(&ctx, &format!("bystander_{b}"));
            let mut ends = Vec::new();
            for k in 0..args.extra {
                let t = extra_topic(&mut n, k);
                let p = n.create_publisher::<Text>(&t, Some(qos())).expect("pub");
                let s = n.create_subscription::<Text>(&t, Some(qos())).expect("sub");
                ends.push((p, s));
            }
            spawn_spinner(&mut n);
            bystanders.push((ctx, n, ends));
        }
        tokio::time::sleep(Duration::from_secs(1)).await;

        let mut times = Vec::new();
        let mut failed = Vec::new();
        let mut rescued = 0;
        let start = Instant::now();
        for i in 0..args.trials {
            eprintln!("=== trial {i} start");
            let at = start.elapsed().as_secs_f64();
            print!("[{at:6.1} s] ");
            let t = trial(&args, i, server_guid).await;
            match t.matched {
                Some(d) => {
                    let again = if t.arms > 1 && t.at_once {
                        rescued += 1;
                        format!(
                            " (RESCUED: future {} of the re-armed wait found the match in the \
                             tables; the one before had missed it)",
                            t.arms
                        )
                    } else {
                        String::new()
                    };
                    println!("trial {i}: matched in {:.1} ms{again}", d.as_secs_f64() * 1e3);
                    times.push(d);
                }
                None => {
                    println!(
                        "trial {i}: NOT MATCHED within {} s; server reader in discovery db: {}, \
                         writer: {}; a new wait_for_service resolves at once: {}; call answered: {}; first future still \
                         pending 1 s later (lost wake-up): {}",
                        args.timeout_s, t.db_reader, t.db_writer, t.rewait, t.answered, t.hung
                    );
                    failed.push((i, t));
                }
            }
            eprintln!("=== trial {i} end");
            if args.pause_ms > 0 {
                tokio::time::sleep(Duration::from_millis(args.pause_ms)).await;
            }
        }
        times.sort();
        let pct = |p: f64| {
            times
                .get(((times.len() as f64 - 1.0) * p).round() as usize)
                .map_or(f64::NAN, |d| d.as_secs_f64() * 1e3)
        };
        println!(
            "summary: wait={:?} trials={} matched={} not_matched={} ({:.1} %); match time ms \
             p50 {:.1} p90 {:.1} max {:.1}",
            args.wait,
            args.trials,
            times.len(),
            failed.len(),
            100.0 * failed.len() as f64 / f64::from(args.trials.max(1)),
            pct(0.5),
            pct(0.9),
            pct(1.0),
        );
        let in_tables = failed
            .iter()
            .filter(|(_, t)| t.rewait && t.answered)
            .count();
        let hung = failed.iter().filter(|(_, t)| t.hung).count();
        println!(
            "summary: of the not matched, {in_tables} were matched in ros2-client's tables \
             (a new wait resolved at once) and answered a call; {hung} lost wake-ups (the \
             first future still pending 1 s after a new one resolved at once)"
        );
        if args.wait == Wait::Rearm {
            println!(
                "summary: {rescued} rescued: matched in the tables while the previous future \
                 still waited (plain wait_for_service would have hung or waited for a later \
                 event)"
            );
        }
        answering.abort();
        drop(bystanders);
        drop(snode);
        drop(sctx);
    });
}
