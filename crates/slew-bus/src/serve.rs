//! The solver service node: `/slew/solve` (`slew_interfaces/srv/SolveCommand`).
//!
//! Each request carries a problem file's text and a method (a command kind as `slew solve
//! --kind` names it, empty for time-optimal: [`solve::parse_method`]); the response carries the
//! command and its `command_id`, or `error_kind` + `error_message` ([`solve::SolveFailure`]). Solved commands are kept (bounded,
//! oldest dropped first) and published on `/slew/solutions` with transient-local durability, so
//! the playback node and the recorder get them even if they join later. Solving runs on a
//! blocking thread, so a slow solve never stalls the node's bus traffic.

use std::collections::VecDeque;
use std::sync::Arc;

use ros2_client::{Context, ServiceTypeName};

use crate::config::BusConfig;
use crate::dds::{self, DdsError, SolveRequest, SolveResponse};
use crate::solve;
use slew_msgs::{Solution, SolveCommandResponse};

/// The ROS 2 service type of `/slew/solve`.
pub fn service_type() -> ServiceTypeName {
    ServiceTypeName::new("slew_interfaces", "SolveCommand")
}

/// Kept solutions, by id, bounded.
#[derive(Debug, Default)]
pub struct SolutionStore {
    keep: usize,
    items: VecDeque<Solution>,
}

impl SolutionStore {
    pub fn new(keep: usize) -> Self {
        SolutionStore {
            keep: keep.max(1),
            items: VecDeque::new(),
        }
    }

    /// Keep `s`, dropping the oldest beyond the bound.
    pub fn insert(&mut self, s: Solution) {
        self.items.retain(|x| x.command_id != s.command_id);
        self.items.push_back(s);
        while self.items.len() > self.keep {
            self.items.pop_front();
        }
    }

    pub fn get(&self, id: &str) -> Option<&Solution> {
        self.items.iter().find(|s| s.command_id == id)
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// Errors of the serve node.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error("cannot create the service server: {0}")]
    Server(String),
}

/// Totals of a serve run.
#[derive(Clone, Debug, Default)]
pub struct ServeReport {
    pub requests: u64,
    pub solved: u64,
    pub failed: u64,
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
    tracing::info!("solver service ready on {}", cfg.topics.solve_service);

    let mut store = SolutionStore::new(cfg.serve.keep);
    let mut report = ServeReport::default();
    let prefix = format!("{:x}", std::process::id());
    loop {
        let (req_id, req) = tokio::select! {
            _ = stop.changed() => break,
            r = server.async_receive_request() => match r {
                Ok((id, SolveRequest(req))) => (id, req),
                Err(e) => {
                    tracing::warn!("bad request sample: {e:?}");
                    continue;
                }
            },
        };
        report.requests += 1;
        let id = format!("{prefix}-{}", report.requests);
        let id2 = id.clone();
        let r = tokio::task::spawn_blocking(move || {
            solve::solve_text(&req.problem_toml, &req.method, &id2)
        })
        .await;
        let resp = match r {
            Ok(Ok(sol)) => {
                report.solved += 1;
                tracing::info!(
                    "solved {id}: {} t_n = {:.4} s, {} switches, pmp {}, {:.0} us",
                    sol.method,
                    sol.arrival_time,
                    sol.switch_times.len(),
                    sol.pmp,
                    sol.solve_time_us
                );
                if solutions.publish(sol.clone()).is_err() {
                    tracing::warn!("publishing solution {id} refused (send window full)");
                }
                let resp = SolveCommandResponse::from_solution(&sol);
                store.insert(sol);
                resp
            }
            Ok(Err(e)) => {
                report.failed += 1;
                tracing::info!("request {id} failed ({}): {e}", e.kind());
                SolveCommandResponse::error(e.kind(), e.to_string())
            }
            Err(_) => {
                report.failed += 1;
                SolveCommandResponse::error("internal", "the solver task panicked")
            }
        };
        if let Err(e) = server
            .async_send_response(req_id, SolveResponse(resp))
            .await
        {
            tracing::warn!("sending the response failed: {e:?}");
        }
    }
    drop(server);
    drop(node);
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
