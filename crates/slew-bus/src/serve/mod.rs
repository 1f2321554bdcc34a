//! The solver service node: `/slew/solve` (`slew_interfaces/srv/SolveCommand`).
//!
//! Each request carries a problem file's text and a method (a command kind as `slew solve
//! --kind` names it, empty for time-optimal: [`solve::parse_method`]); the response carries the
//! command and its `command_id`, or `error_kind` + `error_message` ([`solve::SolveFailure`]).
//! Solved commands are kept ([`SolutionStore`]) and published on `/slew/solutions` with
//! transient-local durability, so the playback node and the recorder get them even if they join
//! later.
//!
//! # Under load
//! Every request is answered, by its budget (`serve.budget_s` from its receipt):
//! - the receive loop only takes requests off the DDS reader and decides: a text over
//!   [`solve::MAX_PROBLEM_BYTES`] is refused at once (`too_large`), a request found in the
//!   [`cache`] by its exact text is answered at once, anything else goes to the [`pool`]: a
//!   bounded queue (`serve.queue_depth`; one more is refused `busy`, naming the depth) in front
//!   of `serve.workers` solver threads (`spawn_blocking` behind a semaphore, niced by
//!   `serve.worker_nice`); a request whose budget runs out waiting or solving is answered
//!   `timeout` and a late result is dropped (the abandoned solve is counted and bounded by
//!   `serve.max_abandoned`, see [`pool`]);
//! - so the reader is drained as fast as samples arrive, and the DDS request cache only has
//!   to hold what arrives between two polls of this loop. Why that matters: RustDDS keeps a
//!   topic's received samples in one cache of `max(depth, 64)` samples per participant and
//!   evicts the oldest beyond it, taken or not; a reader that is not taken from while more
//!   samples arrive loses them without a trace. The serial loop this replaces took one request
//!   per solve, so a burst of 200 requests lost all but about 64 + the few taken meanwhile
//!   (71 replies of 200 were seen with a Cyclone DDS client). `[qos.service]` is reliable,
//!   keep-last 256 in the shipped scenarios: a burst of 8 x 25 requests fits even if this loop
//!   is not scheduled for a while. Reliable writers' send windows are RustDDS's 8192 samples
//!   (not the depth), so replies are never refused for lack of window;
//! - memory is bounded: waiting requests by `serve.queue_depth` (each at most
//!   [`solve::MAX_PROBLEM_BYTES`] of text), solves by `workers + max_abandoned`, kept commands
//!   by `serve.keep`, cached ones by `serve.cache` ([`cache`]), DDS samples by the depth.
//!
//! A repeated request (the same problem after parsing and the same kind) costs a cache look-up;
//! its reply still gets a fresh `command_id`, published on `/slew/solutions` like any solved
//! command (so a Play of either id plays it), with a note naming the first solve.

pub mod cache;
pub mod pool;
pub mod request;
mod store;
#[cfg(test)]
mod tests;

use std::sync::{Arc, Mutex};

use futures::StreamExt;
use ros2_client::service::RmwRequestId;
use ros2_client::{Context, Publisher, ServiceTypeName};
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::config::BusConfig;
use crate::dds::{self, DdsError, SolveRequest, SolveResponse};
use crate::solve::{self, SolveFailure};
use slew_msgs::{Solution, SolveCommandResponse};

pub use cache::SolutionCache;
pub use pool::{Busy, Finished, Limits, Pool, PoolStats, Stage};
pub use request::Solved;
pub use store::SolutionStore;

/// The ROS 2 service type of `/slew/solve`.
pub fn service_type() -> ServiceTypeName {
    ServiceTypeName::new("slew_interfaces", "SolveCommand")
}

/// Errors of the serve node.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("cannot create the service server: {0}")]
    Server(String),
}

/// Totals of a serve run. `requests = solved + failed`; `failed` counts every error reply,
/// `busy` and `timeouts` among them.
#[derive(Clone, Debug, Default)]
pub struct ServeReport {
    pub requests: u64,
    pub solved: u64,
    pub failed: u64,
    /// Solved replies answered from the cache.
    pub cached: u64,
    /// Refused because the queue was full.
    pub busy: u64,
    /// Answered `timeout` (waiting or solving).
    pub timeouts: u64,
    /// The pool's counters at the end (late results dropped, abandoned solves, queue peak).
    pub pool: PoolStats,
}

/// What a solver task hands back to the receive loop.
type Done = (RmwRequestId, String, Finished<Result<Solved, SolveFailure>>);

/// The pool's bounds from `[serve]`.
pub fn limits(cfg: &BusConfig) -> Limits {
    let s = &cfg.serve;
    Limits {
        workers: s.worker_count(),
        queue_depth: s.queue_depth,
        budget: s.budget(),
        max_abandoned: s.max_abandoned,
    }
}

/// Run the service until `stop` changes to `true`.
pub async fn run(
    cfg: Arc<BusConfig>,
    ctx: &Context,
    mut stop: tokio::sync::watch::Receiver<bool>,
) -> Result<ServeReport, ServeError> {
    let mut node = dds::node(ctx, "solver")?;
    let q = dds::qos(&cfg.qos.service);
    let server = node
        .create_server::<SolveRequest, SolveResponse>(
            dds::service_mapping(cfg.dds.service_mapping),
            &dds::ros_name(&cfg.topics.solve_service)?,
            &service_type(),
            q.clone(),
            q,
        )
        .map_err(|e| ServeError::Server(format!("{e:?}")))?;
    let solutions =
        dds::publisher::<Solution>(&mut node, &cfg.topics.solutions, &cfg.qos.solutions)?;
    dds::spawn_spinner(&mut node)?;
    let pool = Pool::new(limits(&cfg));
    let l = pool.limits();
    tracing::info!(
        "solver service ready on {}: {} worker(s), queue {}, budget {} s",
        cfg.topics.solve_service,
        l.workers,
        l.queue_depth,
        l.budget.as_secs_f64()
    );

    let mut node_state = Serving {
        store: SolutionStore::new(cfg.serve.keep),
        cache: Arc::new(Mutex::new(SolutionCache::new(cfg.serve.cache))),
        report: ServeReport::default(),
        solutions,
        prefix: format!("{:x}", std::process::id()),
    };
    // every admitted request sends exactly one message: in flight at most queue + solving
    let (done_tx, mut done_rx) =
        mpsc::channel::<Done>(l.queue_depth + l.workers + l.max_abandoned + 1);
    let nice = cfg.serve.worker_nice;
    let mut requests = Box::pin(server.receive_request_stream());
    loop {
        let reply = tokio::select! {
            _ = stop.changed() => break,
            Some(r) = requests.next() => match r {
                Ok((req_id, SolveRequest(req))) => {
                    let (id, early) = node_state.admit(&pool, &done_tx, req_id, req, nice);
                    early.map(|resp| (req_id, id, resp))
                }
                Err(e) => {
                    tracing::warn!("bad request sample: {e:?}");
                    None
                }
            },
            Some((req_id, id, finished)) = done_rx.recv() => {
                let resp = node_state.finished(&id, finished);
                Some((req_id, id, resp))
            }
        };
        if let Some((req_id, id, resp)) = reply {
            if let Err(e) = server
                .async_send_response(req_id, SolveResponse(resp))
                .await
            {
                tracing::warn!("sending the response to {id} failed: {e:?}");
            }
        }
    }
    let mut report = node_state.report;
    report.pool = pool.stats();
    let p = &report.pool;
    tracing::info!(
        "serve: {} requests: {} solved ({} from the cache), {} failed ({} busy, {} timeout); \
         {} late results dropped, abandoned solves at most {}, queue at most {}",
        report.requests,
        report.solved,
        report.cached,
        report.failed,
        report.busy,
        report.timeouts,
        p.late_results,
        p.abandoned_peak,
        p.waiting_peak
    );
    drop(requests);
    drop(server);
    drop(node);
    Ok(report)
}

/// The receive loop's state: kept and cached commands, the counters, the publisher.
struct Serving {
    store: SolutionStore,
    cache: request::SharedCache,
    report: ServeReport,
    solutions: Publisher<Solution>,
    prefix: String,
}

impl Serving {
    /// Take a request: its id, and its reply if it is answered at once (too large, cached,
    /// busy); otherwise it is on the pool and its reply comes back on `done`.
    fn admit(
        &mut self,
        pool: &Pool,
        done: &mpsc::Sender<Done>,
        req_id: RmwRequestId,
        req: slew_msgs::SolveCommandRequest,
        nice: i32,
    ) -> (String, Option<SolveCommandResponse>) {
        let received = Instant::now();
        self.report.requests += 1;
        let id = format!("{}-{}", self.prefix, self.report.requests);
        let bytes = req.problem_toml.len();
        if bytes > solve::MAX_PROBLEM_BYTES {
            let e = SolveFailure::TooLarge { bytes };
            let resp = self.failed(&id, &e);
            return (id, Some(resp));
        }
        let hit = request::lock(&self.cache).get_text(&req.method, &req.problem_toml);
        if let Some(s) = hit {
            let resp = self.solved(Solved::Cached(s), &id);
            return (id, Some(resp));
        }
        let (cache, id2) = (self.cache.clone(), id.clone());
        let job = move || {
            request::set_thread_nice(nice);
            request::solve_cached(&cache, &req.problem_toml, &req.method, &id2)
        };
        let late_id = id.clone();
        let late = move |r: Result<Solved, SolveFailure>| {
            tracing::info!("late result of {late_id} dropped (ok: {})", r.is_ok());
        };
        match pool.submit(received, job, late) {
            Ok(fut) => {
                let (done, id3) = (done.clone(), id.clone());
                tokio::spawn(async move {
                    let finished = fut.await;
                    let _ = done.send((req_id, id3, finished)).await;
                });
                (id, None)
            }
            Err(busy) => {
                self.report.failed += 1;
                self.report.busy += 1;
                tracing::info!("request {id} refused: {busy}");
                (
                    id,
                    Some(SolveCommandResponse::error("busy", busy.to_string())),
                )
            }
        }
    }

    /// The reply of a request that went through the pool.
    fn finished(
        &mut self,
        id: &str,
        f: Finished<Result<Solved, SolveFailure>>,
    ) -> SolveCommandResponse {
        if let Some((kind, message)) = f.refusal() {
            self.report.failed += 1;
            self.report.timeouts += u64::from(kind == "timeout");
            tracing::info!("request {id}: {kind}: {message}");
            return SolveCommandResponse::error(kind, message);
        }
        match f {
            Finished::Done { value: Ok(s), .. } => self.solved(s, id),
            Finished::Done { value: Err(e), .. } => self.failed(id, &e),
            // refusal() covered the rest
            _ => SolveCommandResponse::error("internal", "no result"),
        }
    }

    fn failed(&mut self, id: &str, e: &SolveFailure) -> SolveCommandResponse {
        self.report.failed += 1;
        tracing::info!("request {id} failed ({}): {e}", e.kind());
        SolveCommandResponse::error(e.kind(), e.to_string())
    }

    /// Publish, keep and answer a solution (a cached one under the request's own id).
    fn solved(&mut self, s: Solved, id: &str) -> SolveCommandResponse {
        self.report.solved += 1;
        self.report.cached += u64::from(matches!(s, Solved::Cached(_)));
        let sol = s.into_reply(id);
        tracing::info!(
            "solved {id}: {} t_n = {:.4} s, {} switches, pmp {}, {:.0} us",
            sol.method,
            sol.arrival_time,
            sol.switch_times.len(),
            sol.pmp,
            sol.solve_time_us
        );
        if self.solutions.publish(sol.clone()).is_err() {
            tracing::warn!("publishing solution {id} refused (send window full)");
        }
        let resp = SolveCommandResponse::from_solution(&sol);
        self.store.insert(sol);
        resp
    }
}
