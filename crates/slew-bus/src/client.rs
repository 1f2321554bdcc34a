//! A client of the solver service (`/slew/solve`) on its own participant, for `slew demo` and
//! the multi-process tests.
//!
//! About once in twenty runs a fresh participant never matches the service, although pub/sub
//! discovery in the same run works (ros2-client 0.12.1 / RustDDS 0.15.1, not root-caused);
//! [`SolveClient::connect`] therefore gives each participant [`SolveClient::WAIT`] and builds a
//! new one, up to [`SolveClient::ATTEMPTS`] times.

use std::time::Duration;

use ros2_client::service::{CallServiceError, RmwRequestId};
use ros2_client::{Client, Node};
use slew_msgs::{SolveCommandRequest, SolveCommandResponse};

use crate::config::BusConfig;
use crate::dds::{self, DdsError, SolveRequest, SolveResponse};
use crate::serve;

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
pub struct SolveCaller(Client<SolveRequest, SolveResponse>);

impl SolveCaller {
    /// One call of `/slew/solve`.
    pub async fn call(
        &self,
        request: SolveCommandRequest,
    ) -> Result<SolveCommandResponse, CallServiceError<()>> {
        self.0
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
        self.0.async_send_request(SolveRequest(request)).await
    }

    /// The next reply on the reader, of any request of this client (`None`: none yet).
    pub fn try_receive(
        &self,
    ) -> Result<Option<(RmwRequestId, SolveCommandResponse)>, ros2_client::ReadError> {
        self.0
            .receive_response()
            .map(|r| r.map(|(id, SolveResponse(resp))| (id, resp)))
    }
}

impl<T> SolveClient<T> {
    /// How long one participant waits for the service ...
    pub const WAIT: Duration = Duration::from_secs(20);
    /// ... and how many participants are tried.
    pub const ATTEMPTS: u32 = 3;

    /// A participant with node `name`, the client, and whatever `extra` adds to the node
    /// (publishers, subscriptions); returns once the service is matched.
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
            if tokio::time::timeout(Self::WAIT, client.wait_for_service(&node))
                .await
                .is_ok()
            {
                // (the node holds the participant's context)
                return Ok(SolveClient {
                    node,
                    client: SolveCaller(client),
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
