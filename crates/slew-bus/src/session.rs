//! The four nodes in this process and a client that solves and plays: what `slew demo` and
//! `slew tune` run on.
//!
//! Each node has a DDS participant of its own, as if it were a separate process (ros2-client
//! only reports matches with remote endpoints, so nodes sharing a participant cannot wait for
//! each other). The recorder writes every topic to one MCAP file from [`Session::start`] to
//! [`Session::finish`], which stops it only once it holds the last message the caller names.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use ros2_client::{Context, Node, Publisher, Subscription};
use tokio::task::JoinHandle;

use crate::client::{SolveCaller, SolveClient};
use crate::config::BusConfig;
use crate::demo::DemoError;
use crate::{dds, plant, playback, recorder, serve};
use slew_msgs::{Play, PlaybackStatus, SolveCommandRequest, SolveCommandResponse};
use slew_recording::writer::RecordSummary;

/// The playback node, run in this process with a stop of its own (a live-shaped segment
/// streams instead of it).
pub struct PlaybackNode {
    stop: tokio::sync::watch::Sender<bool>,
    task: JoinHandle<Result<playback::LoopReport, playback::PlaybackError>>,
}

impl PlaybackNode {
    /// Start a playback node on a participant of its own.
    pub fn start(cfg: &Arc<BusConfig>) -> Result<PlaybackNode, DemoError> {
        let (stop, rx) = tokio::sync::watch::channel(false);
        let (cfg, ctx) = (cfg.clone(), dds::context(cfg)?);
        let task = tokio::spawn(async move { playback::run(cfg, &ctx, rx).await });
        Ok(PlaybackNode { stop, task })
    }

    /// Stop it and wait for its end; its failure is an error.
    pub async fn stop(self) -> Result<(), DemoError> {
        let _ = self.stop.send(true);
        let err = |message: String| DemoError::Node {
            node: "playback",
            message,
        };
        self.task
            .await
            .map_err(|e| err(e.to_string()))?
            .map_err(|e| err(e.to_string()))?;
        Ok(())
    }
}

/// The Play publisher and status subscription in use, and the participant they live on when
/// it is not the client's own (after a restarted playback).
struct Player {
    play: Publisher<Play>,
    status: Subscription<PlaybackStatus>,
    _own: Option<(Context, Node)>,
}

/// The readers of /slew/play in a session: the playback and the session's recorder (a
/// restarted playback's Play waits for both: [`crate::client::wait_for_playback`]).
const PLAY_READERS: usize = 2;

/// Wait (at most 30 s) until a session's Play writer `play` is matched with its
/// [`PLAY_READERS`] ([`crate::client::wait_for_playback`]).
async fn wait_for_readers<S: 'static>(
    play: &Publisher<Play>,
    status: &Subscription<S>,
    node: &Node,
    cfg: &BusConfig,
) -> Result<(), DemoError> {
    let limit = Duration::from_secs(30);
    if crate::client::wait_for_playback(play, status, node, limit, cfg, PLAY_READERS).await {
        Ok(())
    } else {
        Err(DemoError::NoPlayback(30))
    }
}

/// The recorder, solver service, playback and plant nodes, and a client node.
pub struct Session {
    cfg: Arc<BusConfig>,
    stop_tx: tokio::sync::watch::Sender<bool>,
    rec_task: JoinHandle<Result<RecordSummary, recorder::RecordError>>,
    serve_task: JoinHandle<Result<serve::ServeReport, serve::ServeError>>,
    plant_task: JoinHandle<Result<plant::PlantReport, plant::PlantError>>,
    playback: Option<PlaybackNode>,
    /// The client's node (solver client, Play publisher, status subscription).
    pub node: Node,
    client: SolveCaller,
    player: Player,
}

impl Session {
    /// Start the recorder (writing to `out`), the service, the playback and the plant, and
    /// connect a client named `client_name`; returns once the recorder subscribes and the
    /// client's Play writer is matched with the playback's and the recorder's readers.
    pub async fn start(
        cfg: Arc<BusConfig>,
        out: PathBuf,
        client_name: &str,
    ) -> Result<Session, DemoError> {
        let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
        let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
        let rec_task = {
            let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
            tokio::spawn(async move { recorder::run(cfg, &ctx, out, stop, Some(ready_tx)).await })
        };
        let serve_task = {
            let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
            tokio::spawn(async move { serve::run(cfg, &ctx, stop).await })
        };
        let playback = Some(PlaybackNode::start(&cfg)?);
        let plant_task = {
            let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
            tokio::spawn(async move { plant::run(cfg, &ctx, stop).await })
        };
        let _ = ready_rx.await;
        let SolveClient {
            node,
            client,
            extra: (play, status),
        } = SolveClient::connect(&cfg, client_name, |node| dds::player_endpoints(node, &cfg))
            .await?;
        // the recorder records every Play: both readers matched before the first one
        wait_for_readers(&play, &status, &node, &cfg).await?;
        Ok(Session {
            cfg,
            stop_tx,
            rec_task,
            serve_task,
            plant_task,
            playback,
            node,
            client,
            player: Player {
                play,
                status,
                _own: None,
            },
        })
    }

    /// One `/slew/solve` call (at most 120 s); a refusal is its kind and message.
    pub async fn solve(
        &self,
        problem_toml: String,
        kind: &str,
    ) -> Result<SolveCommandResponse, String> {
        let req = SolveCommandRequest {
            problem_toml,
            method: kind.to_string(),
        };
        let resp = match tokio::time::timeout(Duration::from_secs(120), self.client.call(req)).await
        {
            Ok(Ok(r)) => r,
            Ok(Err(e)) => return Err(format!("service call failed: {e:?}")),
            Err(_) => return Err("service call timed out".into()),
        };
        if !resp.error_kind.is_empty() {
            return Err(format!("{}: {}", resp.error_kind, resp.error_message));
        }
        Ok(resp)
    }

    /// Publish `play` and wait for the final status of command `id` (done or aborted), at
    /// most `limit`; the status, or why there is none.
    pub async fn play(
        &mut self,
        play: Play,
        id: &str,
        limit: Duration,
    ) -> Result<PlaybackStatus, String> {
        if self.playback.is_none() {
            self.restart_playback().await.map_err(|e| e.to_string())?;
        }
        let mut statuses = std::pin::pin!(self.player.status.async_stream());
        if self.player.play.publish(play).is_err() {
            return Err("Play publish refused".into());
        }
        let waited = tokio::time::timeout(limit, async {
            while let Some(r) = statuses.next().await {
                if let Ok((s, _)) = r {
                    if s.command_id == id
                        && (s.state == PlaybackStatus::STATE_DONE
                            || s.state == PlaybackStatus::STATE_ABORTED)
                    {
                        return Some(s);
                    }
                }
            }
            None
        })
        .await;
        match waited {
            Ok(Some(s)) if s.state == PlaybackStatus::STATE_DONE => Ok(s),
            Ok(Some(s)) => Err(format!("aborted: {}", s.message)),
            _ => Err("no done status in time".into()),
        }
    }

    /// Whether the playback node runs.
    pub fn playback_running(&self) -> bool {
        self.playback.is_some()
    }

    /// Stop the playback node (a live-shaped segment streams instead); the next
    /// [`Session::play`] starts a new one.
    pub async fn stop_playback(&mut self) -> Result<(), DemoError> {
        match self.playback.take() {
            Some(p) => p.stop().await,
            None => Ok(()),
        }
    }

    /// A new playback (it starts where the plant holds) and, for it, a Play publisher of a
    /// new participant (the client's own may still count the stopped playback's reader as
    /// matched).
    async fn restart_playback(&mut self) -> Result<(), DemoError> {
        self.playback = Some(PlaybackNode::start(&self.cfg)?);
        let ctx = dds::context(&self.cfg)?;
        let mut n = dds::node(&ctx, "resumed_client")?;
        let (play, status) = dds::player_endpoints(&mut n, &self.cfg)?;
        dds::spawn_spinner(&mut n)?;
        wait_for_readers(&play, &status, &n, &self.cfg).await?;
        self.player = Player {
            play,
            status,
            _own: Some((ctx, n)),
        };
        Ok(())
    }

    /// Wait (at most 60 s) until the recorder holds the message stamped `stamp_ns` on
    /// `topic`; false if it does not by then.
    pub async fn wait_recorded(&mut self, topic: &str, stamp_ns: u64) -> Result<bool, DemoError> {
        let wait = Duration::from_secs(60);
        let got = recorder::wait_recorded(&mut self.node, &self.cfg, topic, stamp_ns, wait).await?;
        if !got {
            tracing::warn!(
                "the recorder has not taken the message of {stamp_ns} on {topic} after {wait:?}"
            );
        }
        Ok(got)
    }

    /// Stop every node (the recorder once it holds `last`, the last message the caller
    /// needs recorded: topic and stamp) and return what was recorded; a node's failure is an
    /// error.
    pub async fn finish(mut self, last: Option<(String, u64)>) -> Result<RecordSummary, DemoError> {
        if let Some((topic, t)) = last {
            self.wait_recorded(&topic, t).await?;
        }
        self.stop_playback().await?;
        let _ = self.stop_tx.send(true);
        let err = |node: &'static str, m: String| DemoError::Node { node, message: m };
        let summary = self
            .rec_task
            .await
            .map_err(|e| err("record", e.to_string()))?
            .map_err(|e| err("record", e.to_string()))?;
        self.serve_task
            .await
            .map_err(|e| err("serve", e.to_string()))?
            .map_err(|e| err("serve", e.to_string()))?;
        self.plant_task
            .await
            .map_err(|e| err("plant", e.to_string()))?
            .map_err(|e| err("plant", e.to_string()))?;
        Ok(summary)
    }
}
