//! `slew demo`: the four nodes on the bus (loopback, one process), every command kind of the
//! scenario solved through `/slew/solve`, played through `/slew/play`, the plant's response
//! recorded, then a table and an SVG plot computed from the recording (both by
//! slew-recording: its one analysis, [`slew_recording::analysis`], and its plot).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;

use crate::client::SolveClient;
use crate::command;
use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use crate::{plant, playback, recorder, seconds, serve};
use slew_msgs::{Play, PlaybackStatus, SolveCommandRequest};
use slew_recording::analysis::{analyze, Analysis, AnalyzeOptions, MoveReport};
use slew_recording::read::Recording;
use slew_recording::ReplayError;

/// Errors analysing a recording of the bus.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Recording(#[from] ReplayError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{path}: {count} messages on {topic} could not be decoded")]
    Decode {
        path: String,
        topic: String,
        count: u64,
    },
}

/// The options of the recording analysis for a run with `cfg`: its topics, the setpoint
/// period 1 / `playback.rate_hz`, the driven joint and the DC gain of the truth model.
pub fn analyze_options(cfg: &BusConfig) -> Result<AnalyzeOptions, AnalysisError> {
    let dc_gain = cfg.plant.truth_model()?.dc_gain();
    let t = &cfg.topics;
    Ok(AnalyzeOptions {
        commands_topic: t.commands.clone(),
        states_topic: t.joint_states.clone(),
        status_topic: t.status.clone(),
        solutions_topic: t.solutions.clone(),
        period_s: 1.0 / cfg.playback.rate_hz,
        dc_gain,
        joint: Some(cfg.joints.driven_index()?),
        ..Default::default()
    })
}

/// The analysis of a recording made with `cfg` (what `slew analyze` reports, with the
/// options of [`analyze_options`]); a message that does not decode is an error.
pub fn analyze_recording(path: &Path, cfg: &BusConfig) -> Result<Analysis, AnalysisError> {
    let rec = Recording::read(path)?;
    let a = analyze(&rec, &path.display().to_string(), &analyze_options(cfg)?);
    if let Some((topic, &count)) = a.decode_errors.iter().next() {
        return Err(AnalysisError::Decode {
            path: a.file.clone(),
            topic: topic.clone(),
            count,
        });
    }
    Ok(a)
}

/// Errors of the demo.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Dds(#[from] DdsError),
    #[error(transparent)]
    Client(#[from] crate::client::ClientError),
    #[error("the playback node did not appear within {0} s")]
    NoPlayback(u64),
    #[error("node {node} failed: {message}")]
    Node { node: &'static str, message: String },
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    pub recording: PathBuf,
    /// Per played command: its name, its move in the recording's analysis, and the
    /// simulated sampling residual (rad).
    pub rows: Vec<(String, MoveReport, f64)>,
    pub failures: Vec<(String, String)>,
    /// The SVG drawn next to the recording ([`svg_for`]), or why it was not.
    pub plot: Result<PathBuf, ReplayError>,
}

/// `recordings/demo-<UTC time>.mcap`.
pub fn default_out() -> PathBuf {
    PathBuf::from(format!(
        "recordings/demo-{}.mcap",
        slew_recording::timestamp::file_stamp(crate::rt::system_now_ns())
    ))
}

/// Run the demo with `cfg`, recording to `out`; the table's figures and the plot come from
/// the recording.
pub async fn run(cfg: Arc<BusConfig>, out: PathBuf) -> Result<DemoReport, DemoError> {
    // One DDS participant per node, as if they were separate processes (ros2-client only
    // reports matches with remote endpoints, so nodes sharing a participant cannot wait for
    // each other).
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);

    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let rec_task = {
        let (cfg, ctx, stop, out) = (
            cfg.clone(),
            dds::context(&cfg)?,
            stop_rx.clone(),
            out.clone(),
        );
        tokio::spawn(async move { recorder::run(cfg, &ctx, out, stop, Some(ready_tx)).await })
    };
    let serve_task = {
        let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
        tokio::spawn(async move { serve::run(cfg, &ctx, stop).await })
    };
    let play_task = {
        let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
        tokio::spawn(async move { playback::run(cfg, &ctx, stop).await })
    };
    let plant_task = {
        let (cfg, ctx, stop) = (cfg.clone(), dds::context(&cfg)?, stop_rx.clone());
        tokio::spawn(async move { plant::run(cfg, &ctx, stop).await })
    };
    let _ = ready_rx.await;

    // the demo's own node: solver client, Play publisher, status subscription
    let SolveClient {
        node,
        client,
        extra: (play_pub, status_sub),
    } = SolveClient::connect(&cfg, "demo", |node| dds::player_endpoints(node, &cfg)).await?;
    tokio::time::timeout(
        Duration::from_secs(5),
        play_pub.wait_for_subscription(&node),
    )
    .await
    .map_err(|_| DemoError::NoPlayback(5))?;
    let mut statuses = std::pin::pin!(status_sub.async_stream());

    let mut played: Vec<(String, String)> = Vec::new(); // (name, command id)
    let mut failures = Vec::new();
    let mut profiles = Vec::new();
    for cmd in &cfg.demo.commands {
        let req = SolveCommandRequest {
            problem_toml: cfg.problem_toml(cmd),
            method: cmd.kind().to_string(),
        };
        let resp = match tokio::time::timeout(Duration::from_secs(120), client.call(req)).await {
            Ok(Ok(r)) => r,
            Ok(Err(e)) => {
                failures.push((cmd.name.clone(), format!("service call failed: {e:?}")));
                continue;
            }
            Err(_) => {
                failures.push((cmd.name.clone(), "service call timed out".into()));
                continue;
            }
        };
        if !resp.error_kind.is_empty() {
            eprintln!("{}: {} ({})", cmd.name, resp.error_message, resp.error_kind);
            failures.push((
                cmd.name.clone(),
                format!("{}: {}", resp.error_kind, resp.error_message),
            ));
            continue;
        }
        eprintln!(
            "{:34} solved: id {} t_n = {:.4} s, {} switches, {} tail terms, pmp {}",
            cmd.name,
            resp.command_id,
            resp.arrival_time,
            resp.switch_times.len(),
            resp.tail_zeros_re.len(),
            resp.pmp
        );
        // the service is a peer: its arrival time bounds the wait, so it is checked first
        let arrival = match seconds::duration(
            "the response's arrival_time",
            resp.arrival_time,
            slew_command::MAX_DURATION_S,
        ) {
            Ok(t) => t,
            Err(e) => {
                failures.push((cmd.name.clone(), e.to_string()));
                continue;
            }
        };
        if let Some(sol) = resp.solution(&cmd.kind().to_string()) {
            profiles.push((resp.command_id.clone(), sol));
        }
        let play = Play {
            command_id: resp.command_id.clone(),
            hold_s: cfg.demo.settle_s,
            ..Default::default()
        };
        if play_pub.publish(play).is_err() {
            failures.push((cmd.name.clone(), "Play publish refused".into()));
            continue;
        }
        // demo.settle_s is checked (1 to 600 s) when the configuration is loaded
        let limit = arrival + Duration::from_secs_f64(cfg.demo.settle_s) + Duration::from_secs(10);
        let waited = tokio::time::timeout(limit, async {
            while let Some(r) = statuses.next().await {
                if let Ok((s, _)) = r {
                    if s.command_id == resp.command_id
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
            Ok(Some(s)) if s.state == PlaybackStatus::STATE_DONE => {
                played.push((cmd.name.clone(), resp.command_id.clone()))
            }
            Ok(Some(s)) => failures.push((cmd.name.clone(), format!("aborted: {}", s.message))),
            _ => failures.push((cmd.name.clone(), "no done status in time".into())),
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = stop_tx.send(true);
    let join_err = |node: &'static str, m: String| DemoError::Node { node, message: m };
    let summary = rec_task
        .await
        .map_err(|e| join_err("record", e.to_string()))?
        .map_err(|e| join_err("record", e.to_string()))?;
    for (name, r) in [
        (
            "serve",
            serve_task
                .await
                .map(|r| r.map(|_| ()).map_err(|e| e.to_string())),
        ),
        (
            "playback",
            play_task
                .await
                .map(|r| r.map(|_| ()).map_err(|e| e.to_string())),
        ),
        (
            "plant",
            plant_task
                .await
                .map(|r| r.map(|_| ()).map_err(|e| e.to_string())),
        ),
    ] {
        match r {
            Ok(Ok(())) => {}
            Ok(Err(m)) => return Err(join_err(name, m)),
            Err(e) => return Err(join_err(name, e.to_string())),
        }
    }
    drop(node);

    // figures from the recording
    let analysis = analyze_recording(&summary.path, &cfg)?;
    let truth = cfg.plant.truth_model()?;
    let (ss, dc) = (truth.realize(), truth.dc_gain());
    let dt = 1.0 / cfg.playback.rate_hz;
    let mut rows = Vec::new();
    for (name, id) in &played {
        if let Some(row) = analysis.finished_move(id) {
            let sim = profiles
                .iter()
                .find(|(pid, _)| pid == id)
                .and_then(|(_, s)| command::from_msg(s).ok().map(|p| (p, s.final_value)))
                .map(|(p, fv)| {
                    plant::sampling_residual(
                        &ss,
                        dc,
                        &p,
                        fv,
                        dt,
                        cfg.playback.sampling,
                        cfg.demo.settle_s,
                    )
                })
                .unwrap_or(f64::NAN);
            rows.push((name.clone(), row.clone(), sim));
        }
    }
    let svg = svg_for(&summary.path);
    let plot = slew_recording::plot::plot_recording(&summary.path, &svg, &[]).map(|_| svg);
    Ok(DemoReport {
        recording: summary.path,
        rows,
        failures,
        plot,
    })
}

/// The demo's table (angles in millidegrees: the move is 1 deg = 1000 mdeg).
pub fn format_table(rep: &DemoReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:34} {:>8} {:>13} {:>12} {:>9} {:>6} {:>5} {:>5} {:>5} {:>9} {:>9}\n",
        "command",
        "t_n [s]",
        "resid [mdeg]",
        "sim [mdeg]",
        "settle[s]",
        "sent",
        "late",
        "skip",
        "lost",
        "lat p50",
        "lat p99"
    ));
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    for (name, m, sim) in &rep.rows {
        let (r, st) = (&m.response, &m.stream);
        s.push_str(&format!(
            "{:34} {:>8.4} {:>13.4} {:>12.2e} {:>9.3} {:>6} {:>5} {:>5} {:>5} {:>7.0}us {:>7.0}us\n",
            name,
            nan(r.arrival_time_s),
            nan(r.peak_residual).to_degrees() * 1e3,
            sim.to_degrees() * 1e3,
            nan(r.settling_time_2pct_s),
            st.ticks_sent.unwrap_or(0),
            st.ticks_late_reported.unwrap_or(0),
            st.ticks_skipped_reported.unwrap_or(0),
            st.setpoints_lost.unwrap_or(0),
            nan(st.end_to_end_latency_us.p50),
            nan(st.end_to_end_latency_us.p99)
        ));
    }
    s.push_str("resid: max |y - target| on /joint_states after t_n + 2 ms (from the recording); sim: the same\n");
    s.push_str("by offline simulation of the truth model with the 2 ms sampled command (no bus): with truth =\n");
    s.push_str("design model (config/mace.toml) it is the residual of the sampling itself.\n");
    s.push_str("settle: from t = 0 until |y - target| stays within 2 % of the move; lat: setpoint publish ->\n");
    s.push_str("recorder's receipt of the plant's answer (nearest-rank percentiles; slew analyze reports the same).\n");
    for (name, why) in &rep.failures {
        s.push_str(&format!("FAILED {name}: {why}\n"));
    }
    s
}

/// The SVG next to the recording: `x.mcap` -> `x.svg`.
pub fn svg_for(out: &Path) -> PathBuf {
    out.with_extension("svg")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_out_is_a_dated_file_in_recordings() {
        let p = default_out().to_string_lossy().into_owned();
        assert!(p.starts_with("recordings/demo-20"), "{p}");
        assert_eq!(p.len(), "recordings/demo-YYYYMMDD-HHMMSS.mcap".len(), "{p}");
    }
}
