//! A client of the solver service (`/slew/solve`) on its own participant, for `slew demo` and
//! the multi-process tests, and waits for matches that cannot miss them.
//!
//! **Issue 14, "a fresh client participant never matches the solver service"** (about 1 run in
//! 20; docs/discovery-flake.md has the evidence and `examples/discovery_repro.rs` reproduces it
//! against ros2-client alone). The match did happen: RustDDS matched both endpoints and
//! ros2-client's spinner recorded it in the node's match tables; only the waiting future missed
//! it. In ros2-client 0.12.1 each `wait_for_*` future reads the tables once when created and
//! then only re-reads them when a graph event of its kind (`EntityDeclared` of a subscription
//! for a writer, of a publisher for a reader) arrives on its own status channel, which holds 8
//! events; the spinner forwards a whole burst of DDS match events without yielding and drops,
//! unreported, whatever does not fit (`Spinner::send_status_event`). A participant joining a bus
//! of several participants gets bursts of dozens (every remote participant's five built-in
//! discovery endpoints count too); when the service's match falls beyond the 8th of the last
//! burst of its kind, `Client::wait_for_service` waits forever.
//!
//! So every wait here is [`rearmed`]: a new ros2-client future every [`REARM`], each reading the
//! tables again, so a match is seen within [`REARM`] whether or not its event got through
//! ([`wait_for_service`], [`wait_for_subscription`]). [`SolveClient::connect`] keeps its
//! fallback of a new participant after [`SolveClient::WAIT`] (up to [`SolveClient::ATTEMPTS`])
//! for a bus that is really slow, and records in [`SolveCaller::attempts`] how many it took: 1
//! unless something is wrong, which the multi-process tests assert.

use std::future::Future;
use std::time::Duration;

use ros2_client::service::{CallServiceError, RmwRequestId};
use ros2_client::{Client, Node, Publisher};
use slew_msgs::{SolveCommandRequest, SolveCommandResponse};
use tokio::time::Instant;

use crate::config::BusConfig;
use crate::dds::{self, DdsError, SolveRequest, SolveResponse};
use crate::serve;

/// How often a [`rearmed`] wait makes a new ros2-client future (which reads the match tables).
pub const REARM: Duration = Duration::from_millis(100);

/// Wait at most `limit` for a future of `wait` to resolve, making a new one every [`REARM`];
/// `true` if one did. For ros2-client's `wait_for_*` futures, which can miss the event of a
/// match and never resolve, while a new one sees the match at once (module doc).
pub async fn rearmed<F, Fut>(limit: Duration, mut wait: F) -> bool
where
    F: FnMut() -> Fut,
    Fut: Future<Output = ()>,
{
    let end = Instant::now() + limit;
    loop {
        let now = Instant::now();
        if now >= end {
            return false;
        }
        if tokio::time::timeout(REARM.min(end - now), wait())
            .await
            .is_ok()
        {
            return true;
        }
    }
}

/// Wait at most `limit` until `client` is matched with a service (a reader of its requests and
/// a writer of its replies): `Client::wait_for_service`, [`rearmed`]. `true` if it is.
pub async fn wait_for_service<Q, P>(client: &Client<Q, P>, node: &Node, limit: Duration) -> bool
where
    Q: ros2_client::Message + 'static,
    P: ros2_client::Message + 'static,
{
    rearmed(limit, || client.wait_for_service(node)).await
}

/// Wait at most `limit` until `publisher` is matched with a subscription:
/// `Publisher::wait_for_subscription` (the same flaw as `wait_for_service`), [`rearmed`].
pub async fn wait_for_subscription<M: serde::Serialize>(
    publisher: &Publisher<M>,
    node: &Node,
    limit: Duration,
) -> bool {
    rearmed(limit, || publisher.wait_for_subscription(node)).await
}

/// How long the number of subscriptions a publisher is matched with must stay the same before
/// [`wait_for_playback`] takes discovery as settled ...
pub const SETTLED: Duration = Duration::from_millis(500);
/// ... and with DDS Security, where each remote participant is matched only after its
/// authentication handshake, one after the other (a debug build's recorder matched a new
/// client more than 0.5 s after the playback did, and missed its Play).
pub const SETTLED_SECURE: Duration = Duration::from_secs(2);

/// [`SETTLED`], or [`SETTLED_SECURE`] when `cfg` configures DDS Security.
pub fn settle_time(cfg: &BusConfig) -> Duration {
    if cfg.dds.security.is_some() {
        SETTLED_SECURE
    } else {
        SETTLED
    }
}

/// Wait at most `limit` until a playback is there to take a Play: `play` is matched with at
/// least `min_subscriptions` subscriptions (1 is taken for 0), `status` with a publisher (the
/// playback's status writer), and the number of `play`'s subscriptions has not changed for
/// [`SETTLED`] ([`SETTLED_SECURE`] when `cfg` configures DDS Security). A Play topic has more
/// readers than the playback (the recorder), and on a volatile topic a sample published before
/// a reader matched is never delivered to it: publishing at the first match lost a Play once,
/// when the recorder had matched first, and on lossy links a reader's discovery repaired after
/// the settling time lost the recorder a Play (a multi-host run with 1 % loss): a caller that
/// knows how many readers there are says so in `min_subscriptions` (`ros2 topic pub
/// --wait-matching-subscriptions`). `true` if settled in time.
pub async fn wait_for_playback<M: serde::Serialize, S: 'static>(
    play: &Publisher<M>,
    status: &ros2_client::Subscription<S>,
    node: &Node,
    limit: Duration,
    cfg: &BusConfig,
    min_subscriptions: usize,
) -> bool {
    let settled = settle_time(cfg);
    let until = Instant::now() + limit;
    if !wait_for_subscription(play, node, limit).await
        || !rearmed(until.saturating_duration_since(Instant::now()), || {
            status.wait_for_publisher(node)
        })
        .await
    {
        return false;
    }
    let mut count = play.get_subscription_count(node);
    let mut since = Instant::now();
    while Instant::now() < until {
        tokio::time::sleep(REARM).await;
        let now = play.get_subscription_count(node);
        if now != count {
            (count, since) = (now, Instant::now());
        } else if count >= min_subscriptions && since.elapsed() >= settled {
            return true;
        }
    }
    false
}

/// Errors of [`SolveClient::connect`].
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("cannot create the service client: {0}")]
    Client(String),
    #[error("the solver service did not appear within {attempts} x {secs} s")]
    NoService { attempts: u32, secs: u64 },
}

/// A node with a solver-service client, matched with the service.
pub struct SolveClient<T> {
    pub node: Node,
    pub client: SolveCaller,
    /// What the caller added to the node before its spinner started.
    pub extra: T,
}

/// The `/slew/solve` client of a [`SolveClient`].
pub struct SolveCaller {
    inner: Client<SolveRequest, SolveResponse>,
    /// How many participants [`SolveClient::connect`] built until this one matched the
    /// service: 1 unless discovery failed (issue 14), at most [`SolveClient::ATTEMPTS`]. (Here
    /// rather than on [`SolveClient`], whose callers destructure it field by field.)
    pub attempts: u32,
}

impl SolveCaller {
    /// One call of `/slew/solve`.
    pub async fn call(
        &self,
        request: SolveCommandRequest,
    ) -> Result<SolveCommandResponse, CallServiceError<()>> {
        self.inner
            .async_call_service(SolveRequest(request))
            .await
            .map(|r| r.0)
    }

    /// Send a request without waiting for its reply (for many requests in flight on one
    /// client: `call` takes every reply off the reader and keeps only its own).
    pub async fn send(
        &self,
        request: SolveCommandRequest,
    ) -> Result<RmwRequestId, ros2_client::WriteError<()>> {
        self.inner.async_send_request(SolveRequest(request)).await
    }

    /// The next reply on the reader, of any request of this client (`None`: none yet).
    pub fn try_receive(
        &self,
    ) -> Result<Option<(RmwRequestId, SolveCommandResponse)>, ros2_client::ReadError> {
        self.inner
            .receive_response()
            .map(|r| r.map(|(id, SolveResponse(resp))| (id, resp)))
    }
}

impl<T> SolveClient<T> {
    /// How long one participant waits for the service ([`wait_for_service`]) ...
    pub const WAIT: Duration = Duration::from_secs(20);
    /// ... and how many participants are tried.
    pub const ATTEMPTS: u32 = 3;

    /// A participant with node `name`, the client, and whatever `extra` adds to the node
    /// (publishers, subscriptions); returns once the service is matched, with the number of
    /// participants it took in [`SolveCaller::attempts`] (logged).
    pub async fn connect(
        cfg: &BusConfig,
        name: &str,
        extra: impl Fn(&mut Node) -> Result<T, DdsError>,
    ) -> Result<SolveClient<T>, ClientError> {
        for attempt in 1..=Self::ATTEMPTS {
            let ctx = dds::context(cfg)?;
            let mut node = dds::node(&ctx, name)?;
            let q = dds::qos(&cfg.qos.service);
            let client = node
                .create_client::<SolveRequest, SolveResponse>(
                    dds::service_mapping(cfg.dds.service_mapping),
                    &dds::ros_name(&cfg.topics.solve_service)?,
                    &serve::service_type(),
                    q.clone(),
                    q,
                )
                .map_err(|e| ClientError::Client(format!("{e:?}")))?;
            let extra = extra(&mut node)?;
            dds::spawn_spinner(&mut node)?;
            let t0 = Instant::now();
            if wait_for_service(&client, &node, Self::WAIT).await {
                let ms = t0.elapsed().as_secs_f64() * 1e3;
                if attempt == 1 {
                    tracing::info!("{name}: solver service matched in {ms:.0} ms (attempt 1)");
                } else {
                    tracing::warn!(
                        "{name}: solver service matched in {ms:.0} ms on attempt {attempt} of {}",
                        Self::ATTEMPTS
                    );
                }
                // (the node holds the participant's context)
                return Ok(SolveClient {
                    node,
                    client: SolveCaller {
                        inner: client,
                        attempts: attempt,
                    },
                    extra,
                });
            }
            if attempt < Self::ATTEMPTS {
                tracing::warn!(
                    "the solver service did not appear within {} s: new client participant ({}/{})",
                    Self::WAIT.as_secs(),
                    attempt + 1,
                    Self::ATTEMPTS
                );
            }
        }
        Err(ClientError::NoService {
            attempts: Self::ATTEMPTS,
            secs: Self::WAIT.as_secs(),
        })
    }
}
