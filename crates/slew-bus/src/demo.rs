//! `slew demo`: the four nodes on the bus (loopback, one process), every command kind of the
//! scenario solved through `/slew/solve`, played through `/slew/play`, the plant's response
//! recorded, then a table and an SVG plot computed from the recording.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;

use crate::analysis::{self, CommandRow};
use crate::client::SolveClient;
use crate::command::CommandProfile;
use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use crate::{plant, playback, recorder, serve, solve};
use slew_msgs::{Play, PlaybackStatus, SolveCommandRequest};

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
    Analysis(#[from] analysis::AnalysisError),
    #[error(transparent)]
    Model(#[from] solve::ModelConfigError),
}

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    pub recording: PathBuf,
    pub rows: Vec<(String, CommandRow, f64)>,
    pub failures: Vec<(String, String)>,
}

/// `recordings/demo-<UTC time>.mcap`.
pub fn default_out() -> PathBuf {
    let secs = crate::rt::system_now_ns() / 1_000_000_000;
    let (d, s) = (secs / 86_400, secs % 86_400);
    let (y, m, dd) = civil_from_days(d as i64);
    PathBuf::from(format!(
        "recordings/demo-{y:04}{m:02}{dd:02}-{:02}{:02}{:02}.mcap",
        s / 3600,
        (s / 60) % 60,
        s % 60
    ))
}

/// Days since 1970-01-01 to (year, month, day) (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Run the demo with `cfg`, recording to `out` (the plot is drawn from the recording by the
/// caller: `slew` uses slew-recording's `slew plot`).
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
    } = SolveClient::connect(&cfg, "demo", |node| {
        Ok((
            dds::publisher::<Play>(node, &cfg.topics.play, &cfg.qos.play)?,
            dds::subscription::<PlaybackStatus>(node, &cfg.topics.status, &cfg.qos.status)?,
        ))
    })
    .await?;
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
            method: cmd.method.clone().unwrap_or_default(),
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
        if let Some(sol) = resp.solution(cmd.method.as_deref().unwrap_or("time_optimal")) {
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
        let limit = Duration::from_secs_f64(resp.arrival_time + cfg.demo.settle_s + 10.0);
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
    let rec = analysis::load(&summary.path, &cfg)?;
    let (ss, dc) = solve::realize_table(&cfg.plant.truth)?;
    let dt = 1.0 / cfg.playback.rate_hz;
    let all_rows = analysis::command_rows(&rec, dc, dt);
    let mut rows = Vec::new();
    for (name, id) in &played {
        if let Some(row) = all_rows.iter().find(|r| &r.command_id == id) {
            let sim = profiles
                .iter()
                .find(|(pid, _)| pid == id)
                .and_then(|(_, s)| CommandProfile::from_msg(s).ok().map(|p| (p, s.final_value)))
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
    Ok(DemoReport {
        recording: summary.path,
        rows,
        failures,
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
    for (name, r, sim) in &rep.rows {
        s.push_str(&format!(
            "{:34} {:>8.4} {:>13.4} {:>12.2e} {:>9.3} {:>6} {:>5} {:>5} {:>5} {:>7.0}us {:>7.0}us\n",
            name,
            r.move_time,
            r.peak_residual.to_degrees() * 1e3,
            sim.to_degrees() * 1e3,
            r.settle_time,
            r.ticks_sent,
            r.ticks_late,
            r.ticks_skipped,
            r.lost,
            r.latency_p50_us,
            r.latency_p99_us
        ));
    }
    s.push_str("resid: max |y - target| on /joint_states after t_n + 2 ms (from the recording); sim: the same\n");
    s.push_str("by offline simulation of the truth model with the 2 ms sampled command (no bus): with truth =\n");
    s.push_str("design model (config/mace.toml) it is the residual of the sampling itself.\n");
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
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(20_454), (2026, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert!(default_out()
            .to_string_lossy()
            .starts_with("recordings/demo-"));
    }
}
