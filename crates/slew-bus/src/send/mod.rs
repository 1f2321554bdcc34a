//! `slew send`: the command-line client of the bus. It calls `/slew/solve` with a problem file
//! and prints the answer as `slew solve` prints its own (the same table or JSON, plus the
//! `command_id`); with `--play` it publishes a Play of the answer on `/slew/play`, and with
//! `--wait` follows `/slew/status` until the move is done (progress on stderr). A user tries
//! the service this way without ROS installed; the multi-process tests drive the nodes with it.
//!
//! `slew send --axis JOINT=PROBLEM.toml --axis ... --play` moves several joints at once: each
//! axis is solved by `/slew/solve` (its table printed, headed by the joint) and one Play names
//! the commands by joint; with `--sync arrival` the Play carries the problems instead and the
//! playback solves them, the faster axes at the limit scale that makes them arrive with the
//! slowest (its start status says the scales, printed here).
//!
//! Exit codes: 0 solved (and, with `--wait`, done); 2 the service refused the problem (its
//! `error_kind` and message, as `slew solve` reports a bad problem); 1 anything else: no
//! service, no reply within `--timeout`, the move aborted or rejected, or no final status
//! within the move's length plus `--timeout`.

mod answer;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};
use std::time::Duration;

use futures::StreamExt;
use slew_design::CommandKind;
use slew_msgs::{Play, PlaybackStatus, SolveCommandRequest, SolveCommandResponse};
use slew_solver::Problem;

use crate::client::{ClientError, SolveClient};
use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use ros2_client::{Publisher, Subscription};

pub use answer::{answer, render, Answer};

/// `slew send` options.
#[derive(clap::Args, Debug, Clone)]
pub struct SendArgs {
    /// Problem file (TOML: [system], [limits], [move], optional [design]), as for `slew solve`.
    #[arg(required_unless_present = "axis", conflicts_with = "axis")]
    pub problem: Option<PathBuf>,
    /// One move of several joints: JOINT=PROBLEM.toml (a joint of the config's joints.names),
    /// once per joint; needs --play.
    #[arg(long, value_name = "JOINT=PROBLEM", value_parser = parse_axis, requires = "play")]
    pub axis: Vec<(String, PathBuf)>,
    /// With --axis: "arrival" makes every axis arrive with the slowest (the faster ones solved
    /// by the playback at scaled limits).
    #[arg(long, requires = "axis", value_parser = ["arrival"])]
    pub sync: Option<String>,
    /// Command kind, spelt as for `slew solve --kind` (default: time-optimal).
    #[arg(long)]
    pub kind: Option<String>,
    /// Print the answer as JSON (with its command_id) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Scenario configuration (DDS domain, interfaces, topics, QoS).
    #[arg(long, default_value = "config/mace.toml")]
    pub config: PathBuf,
    /// Then publish a Play of the command on /slew/play.
    #[arg(long)]
    pub play: bool,
    /// With --play: follow /slew/status until the move is done.
    #[arg(long, requires = "play")]
    pub wait: bool,
    /// With --play: seconds the final value is streamed after arrival (default: the
    /// playback's `hold_s`).
    #[arg(long, requires = "play", value_parser = crate::seconds::parse_seconds)]
    pub hold: Option<Duration>,
    /// With --play: publish the Play once /slew/play has at least N subscriptions (the
    /// playback, a recorder, ...), as `ros2 topic pub --wait-matching-subscriptions`; the Play
    /// is volatile, a reader that matches after it is published never gets it. Default 1
    /// (the playback), and the count must have settled for 0.5 s (2 s with DDS Security).
    #[arg(long, requires = "play", value_name = "N", default_value_t = 1)]
    pub wait_matching_subscriptions: usize,
    /// How long to wait for the service, for its reply, and (beyond the move's own length)
    /// for the move's final status.
    #[arg(long, default_value = "30", value_parser = crate::seconds::parse_seconds)]
    pub timeout: Duration,
}

/// `JOINT=PATH` of `--axis`.
fn parse_axis(s: &str) -> Result<(String, PathBuf), String> {
    match s.split_once('=') {
        Some((j, p)) if !j.trim().is_empty() && !p.is_empty() => {
            Ok((j.trim().to_string(), PathBuf::from(p)))
        }
        _ => Err(format!(
            "{s:?}: expected JOINT=PROBLEM.toml (e.g. primary_gimbal_azimuth=az.toml)"
        )),
    }
}

/// Why `slew send` did not succeed.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("the solver service did not answer within {0:?}")]
    NoReply(Duration),
    #[error("the call failed: {0}")]
    Call(String),
    /// The service answered with an error (exit code 2).
    #[error("{message}")]
    Refused { kind: String, message: String },
    #[error("cannot publish the Play: {0}")]
    Publish(String),
    #[error("move {id} {state}: {message}")]
    Aborted {
        id: String,
        state: &'static str,
        message: String,
    },
    #[error("no final status of move {id} within {secs:.1} s")]
    NoStatus { id: String, secs: f64 },
    /// An --axis names a joint the config does not have, or one twice.
    #[error("--axis {joint}: {reason}")]
    Axis { joint: String, reason: String },
}

impl SendError {
    /// The process exit code: 2 for a problem the service refused, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            SendError::Refused { .. } => 2,
            _ => 1,
        }
    }

    /// The machine name printed in `--json` errors.
    pub fn kind(&self) -> &str {
        match self {
            SendError::Refused { kind, .. } => kind,
            SendError::Read { .. } => "read",
            SendError::Axis { .. } => "axis",
            SendError::Dds(_) | SendError::Client(_) => "no_service",
            SendError::NoReply(_) | SendError::NoStatus { .. } => "timeout",
            SendError::Call(_) | SendError::Publish(_) => "bus",
            SendError::Aborted { .. } => "aborted",
        }
    }
}

/// The kind and the label of the request: `--kind` parsed (an unknown one is refused here, as
/// the service would refuse it) and, for the time-optimal family, the problem's label.
fn kind_of(args: &SendArgs, text: &str) -> Result<(CommandKind, &'static str), SendError> {
    let kind = crate::solve::parse_method(args.kind.as_deref().unwrap_or("")).map_err(|e| {
        SendError::Refused {
            kind: e.kind().into(),
            message: e.to_string(),
        }
    })?;
    let label = match kind {
        CommandKind::TimeOptimal => Problem::from_toml_str(text)
            .map(|p| p.command_label())
            .unwrap_or("time-optimal"),
        _ => "",
    };
    Ok((kind, label))
}

fn read(path: &Path) -> Result<String, SendError> {
    std::fs::read_to_string(path).map_err(|source| SendError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// A client of the service and of the playback.
type Client = SolveClient<(Publisher<Play>, Subscription<PlaybackStatus>)>;

/// Connect to the service and the playback endpoints, within `--timeout`.
async fn connect(cfg: &BusConfig, args: &SendArgs) -> Result<Client, SendError> {
    tokio::time::timeout(
        args.timeout,
        SolveClient::connect(cfg, "slew_send", |node| dds::player_endpoints(node, cfg)),
    )
    .await
    .map_err(|_| SendError::NoReply(args.timeout))?
    .map_err(SendError::from)
}

/// One `/slew/solve` call; a refusal is [`SendError::Refused`].
async fn call(
    c: &Client,
    args: &SendArgs,
    problem_toml: String,
) -> Result<SolveCommandResponse, SendError> {
    let r = tokio::time::timeout(
        args.timeout,
        c.client.call(SolveCommandRequest {
            problem_toml,
            method: args.kind.clone().unwrap_or_default(),
        }),
    )
    .await
    .map_err(|_| SendError::NoReply(args.timeout))?
    .map_err(|e| SendError::Call(format!("{e:?}")))?;
    if !r.error_kind.is_empty() {
        return Err(SendError::Refused {
            kind: r.error_kind,
            message: r.error_message,
        });
    }
    Ok(r)
}

/// Run `slew send`: what to print on stdout, or why not.
pub async fn run(cfg: &BusConfig, args: &SendArgs) -> Result<String, SendError> {
    if !args.axis.is_empty() {
        return run_axes(cfg, args).await;
    }
    let Some(path) = &args.problem else {
        return Err(SendError::Call("no problem file and no --axis".into()));
    };
    let text = read(path)?;
    let (kind, label) = kind_of(args, &text)?;
    let c = connect(cfg, args).await?;
    let r = call(&c, args, text).await?;
    let out = render(&r, kind, label, args.json)?;
    if !args.play {
        return Ok(out);
    }
    let play = Play {
        command_id: r.command_id.clone(),
        hold_s: args.hold.map_or(0.0, |d| d.as_secs_f64()),
        ..Default::default()
    };
    play_and_follow(cfg, args, &c, play, r.arrival_time).await?;
    Ok(out)
}

/// `--axis`: every joint's problem solved by the service (its table printed, headed by the
/// joint) and one Play of them by joint; with `--sync arrival` one Play of the problems, which
/// the playback solves and synchronises.
async fn run_axes(cfg: &BusConfig, args: &SendArgs) -> Result<String, SendError> {
    let mut texts = Vec::with_capacity(args.axis.len());
    for (i, (joint, path)) in args.axis.iter().enumerate() {
        let reason = if !cfg.joints.names.contains(joint) {
            Some(format!("not a joint of {:?}", cfg.joints.names))
        } else if args.axis[..i].iter().any(|(j, _)| j == joint) {
            Some("named twice".into())
        } else {
            None
        };
        if let Some(reason) = reason {
            return Err(SendError::Axis {
                joint: joint.clone(),
                reason,
            });
        }
        texts.push(read(path)?);
    }
    let (kind, _) = kind_of(args, texts.first().map_or("", String::as_str))?;
    let joints: Vec<String> = args.axis.iter().map(|(j, _)| j.clone()).collect();
    let name = format!("send-{}-{}", std::process::id(), slew_msgs::system_now_ns());
    let hold_s = args.hold.map_or(0.0, |d| d.as_secs_f64());
    let c = connect(cfg, args).await?;
    let mut out = String::new();
    let (play, arrival) = if args.sync.is_some() {
        for (j, (_, path)) in joints.iter().zip(&args.axis) {
            out += &format!(
                "{j}: {} (solved by the playback, sync = arrival)\n",
                path.display()
            );
        }
        let play = Play {
            command_id: name,
            method: args.kind.clone().unwrap_or_default(),
            hold_s,
            joints,
            joint_problems_toml: texts,
            sync: "arrival".into(),
            ..Default::default()
        };
        // the arrival is the playback's to find: the wait allows for the timeout beyond it
        (play, 0.0)
    } else {
        let mut ids = Vec::with_capacity(texts.len());
        let mut arrival: f64 = 0.0;
        for (j, text) in joints.iter().zip(texts) {
            let label = kind_of(args, &text)?.1;
            let r = call(&c, args, text).await.map_err(|e| match e {
                SendError::Refused { kind, message } => SendError::Refused {
                    kind,
                    message: format!("{j}: {message}"),
                },
                other => other,
            })?;
            out += &format!("== {j}\n{}", render(&r, kind, label, args.json)?);
            arrival = arrival.max(r.arrival_time);
            ids.push(r.command_id);
        }
        let play = Play {
            command_id: name,
            hold_s,
            joints,
            joint_command_ids: ids,
            ..Default::default()
        };
        (play, arrival)
    };
    play_and_follow(cfg, args, &c, play, arrival).await?;
    Ok(out)
}

/// Publish `play` once the playback is there, and with `--wait` follow its statuses until it
/// is done (progress, and the start status's message, on stderr). `arrival`: the move's
/// arrival time if known (0 if not), for how long to wait.
async fn play_and_follow(
    cfg: &BusConfig,
    args: &SendArgs,
    c: &Client,
    play: Play,
    arrival: f64,
) -> Result<(), SendError> {
    let (publisher, status) = &c.extra;
    if !crate::client::wait_for_playback(
        publisher,
        status,
        &c.node,
        args.timeout,
        cfg,
        args.wait_matching_subscriptions,
    )
    .await
    {
        return Err(SendError::Publish(format!(
            "no playback on {} and {} within {:?} (waiting for {} subscription(s) to {})",
            cfg.topics.play,
            cfg.topics.status,
            args.timeout,
            args.wait_matching_subscriptions.max(1),
            cfg.topics.play
        )));
    }
    let mut st = std::pin::pin!(status.async_stream());
    let id = play.command_id.clone();
    publisher
        .publish(play)
        .map_err(|e| SendError::Publish(format!("{e:?}")))?;
    eprintln!("slew send: Play {id} published");
    if !args.wait {
        return Ok(());
    }
    // the move's own length (arrival, hold, a tail up to the playback's cap) plus the timeout
    let hold = args.hold.map_or(cfg.playback.hold_s, |d| d.as_secs_f64());
    let secs = arrival + hold + cfg.playback.tail_cap_s + args.timeout.as_secs_f64();
    let fin = tokio::time::timeout(Duration::from_secs_f64(secs), async {
        let mut last_tenth = -1i64;
        while let Some(s) = st.next().await {
            let Ok((s, _)) = s else { continue };
            if s.command_id != id {
                continue;
            }
            if s.state >= PlaybackStatus::STATE_DONE {
                return Some(s);
            }
            if last_tenth < 0 && !s.message.is_empty() {
                eprintln!("slew send: {id}: {}", s.message);
            }
            let tenth = (s.progress * 10.0).floor() as i64;
            if tenth != last_tenth {
                last_tenth = tenth;
                eprintln!(
                    "slew send: {id} {} {:.0} % ({} ticks)",
                    PlaybackStatus::state_name(s.state),
                    s.progress * 100.0,
                    s.ticks_sent
                );
            }
        }
        None
    })
    .await
    .ok()
    .flatten()
    .ok_or_else(|| SendError::NoStatus {
        id: id.clone(),
        secs,
    })?;
    if fin.state != PlaybackStatus::STATE_DONE {
        return Err(SendError::Aborted {
            id,
            state: PlaybackStatus::state_name(fin.state),
            message: fin.message,
        });
    }
    eprintln!(
        "slew send: {id} done: {} ticks sent, {} late, {} skipped, {} refused, max lateness {:.0} us",
        fin.ticks_sent, fin.ticks_late, fin.ticks_skipped, fin.ticks_failed, fin.max_lateness_us
    );
    Ok(())
}
