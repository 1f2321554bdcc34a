//! `slew demo`: the four nodes on the bus (loopback, one process), every command kind of the
//! scenario solved through `/slew/solve`, played through `/slew/play`, the plant's response
//! recorded, then a table and an SVG plot computed from the recording (both by
//! slew-recording: its one analysis, [`slew_recording::analysis`], and its plot).
//!
//! The figures of the plant and the commands are the same on a quiet and on a loaded
//! machine: the setpoints carry the times of their ticks, the joint states the times of the
//! states they report, the analysis aligns them by those stamps, and the moves are played
//! [`DEMO_GAP_TICKS`] apart on one grid (start times on the grid), so the plant sees the same
//! setpoint sequence whatever the scheduling. Only the transport timing columns change
//! (`crates/slew-bus/tests/nodes/load.rs` runs the demo both ways and compares).

mod analysis;
mod axes;
pub mod live;
mod report;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::command;
use crate::config::BusConfig;
use crate::dds::DdsError;
use crate::session::Session;
use crate::{plant, playback, seconds};
use axes::synced_axes;
use live::{live_rows, live_segment};
use slew_msgs::{Play, Time};

pub use analysis::{
    analyze_options, analyze_options_for, analyze_recording, analyze_recording_for, AnalysisError,
};
pub use report::{format_table, svg_for, DemoReport};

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

/// Idle ticks between the last tick of one demo move and tick 0 of the next (0.5 s at
/// 500 Hz): every move after the first is played with a start time on the grid, so each
/// starts at the same tick of the stream, and from the same state of the structure, on a
/// quiet and on a loaded machine.
pub const DEMO_GAP_TICKS: u64 = 250;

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
    let mut session = Session::start(cfg.clone(), out, "demo").await?;
    // every command is solved first, then they are played one after the other on one grid:
    // each starts DEMO_GAP_TICKS after the last tick of the one before, so the structure has
    // rung for the same number of ticks before each move whatever the machine's load
    let mut failures = Vec::new();
    // (command id, joint) -> the command played, for the offline residual
    let mut profiles: Vec<((String, usize), slew_msgs::Solution)> = Vec::new();
    let mut planned: Vec<Planned> = Vec::new();
    let driven = cfg.joints.driven_index()?;
    for (i, cmd) in cfg.demo.commands.iter().enumerate() {
        if let Some(seconds) = cmd.live_shaping_s {
            planned.push(Planned::Live {
                name: cmd.name.clone(),
                seconds,
            });
            continue;
        }
        let kind = cmd.kind().to_string();
        // every move is solved by the service before anything plays (a Play then only names
        // commands, so each starts on its requested tick however loaded the machine): a move
        // of several axes as one problem per joint, each at the limit scale sync = "arrival"
        // gives it (found here, offline, as the playback would)
        let (axes, problems) = match &cmd.axes {
            Some(axes) => match synced_axes(&cfg, cmd, axes, i) {
                Ok(x) => x,
                Err(e) => {
                    failures.push((cmd.name.clone(), e));
                    continue;
                }
            },
            None => (vec![driven], vec![cfg.problem_toml(cmd)]),
        };
        // a move of several axes is named by the demo (its commands' ids may be those of
        // other moves: the service answers a repeated request from its cache)
        let move_id = cmd
            .axes
            .as_ref()
            .map(|_| format!("demo-{}-{i}", std::process::id()));
        let mut ids = Vec::new();
        let mut arrival = Duration::ZERO;
        for (&j, text) in axes.iter().zip(problems) {
            let resp = match session.solve(text, &kind).await {
                Ok(r) => r,
                Err(e) => {
                    tracing::warn!("{}: {e}", cmd.name);
                    failures.push((cmd.name.clone(), e));
                    break;
                }
            };
            tracing::info!(
                "{:34} solved: id {} t_n = {:.4} s, {} switches, {} tail terms, pmp {}",
                cmd.name,
                resp.command_id,
                resp.arrival_time,
                resp.switch_times.len(),
                resp.tail_zeros_re.len(),
                resp.pmp
            );
            // the service is a peer: its arrival time bounds the wait, so it is checked first
            match seconds::duration(
                "the response's arrival_time",
                resp.arrival_time,
                slew_command::MAX_DURATION_S,
            ) {
                Ok(t) => arrival = arrival.max(t),
                Err(e) => {
                    failures.push((cmd.name.clone(), e.to_string()));
                    break;
                }
            }
            if let Some(sol) = resp.solution(&kind) {
                let key = move_id.clone().unwrap_or_else(|| resp.command_id.clone());
                profiles.push(((key, j), sol));
            }
            ids.push(resp.command_id);
        }
        if ids.len() < axes.len() {
            continue;
        }
        let (id, play) = match (&cmd.axes, move_id) {
            (Some(names), Some(id)) => {
                let play = Play {
                    command_id: id.clone(),
                    hold_s: cfg.demo.settle_s,
                    joints: names.clone(),
                    joint_command_ids: ids,
                    ..Default::default()
                };
                (id, Some(Box::new(play)))
            }
            _ => (ids.remove(0), None),
        };
        planned.push(Planned::Play {
            name: cmd.name.clone(),
            id,
            arrival,
            play,
        });
    }

    let dt_ns = playback::LoopSettings::from_config(&cfg)?.dt_ns();
    let gap = Duration::from_nanos(DEMO_GAP_TICKS * dt_ns);
    // (name, command id, the joints it drove)
    let mut played: Vec<(String, String, Vec<usize>)> = Vec::new();
    // names of the live-shaped segments run, in order
    let mut live_run: Vec<String> = Vec::new();
    let mut off_schedule = Vec::new();
    // (the stamp of tick 0, ticks) of the last move played on the current playback's grid
    let mut last: Option<(u64, u64)> = None;
    // (topic, stamp) of the last thing the recorder must hold before it stops
    let mut last_sent: Option<(String, u64)> = None;
    for step in planned {
        let (name, id, arrival, axes_play) = match step {
            Planned::Live { name, seconds } => {
                session.stop_playback().await?;
                match live_segment(&cfg, seconds, gap).await {
                    Ok(stamp) => {
                        last_sent = Some((cfg.topics.commands.clone(), stamp));
                        live_run.push(name);
                    }
                    Err(e) => failures.push((name, e)),
                }
                last = None;
                continue;
            }
            Planned::Play {
                name,
                id,
                arrival,
                play,
            } => (name, id, arrival, play),
        };
        if !session.playback_running() {
            // after a live-shaped segment: the structure rests for the gap, then the session
            // starts a new playback for this Play
            tokio::time::sleep(gap).await;
        }
        let start = last.map(|(t0, n)| t0 + (n + DEMO_GAP_TICKS) * dt_ns);
        let start_time = start.map(Time::from_nanos).unwrap_or_default();
        let (play, joints) = match axes_play {
            Some(p) => {
                let joints = p
                    .joints
                    .iter()
                    .filter_map(|j| cfg.joints.index(j))
                    .collect();
                (Play { start_time, ..*p }, joints)
            }
            None => {
                let play = Play {
                    command_id: id.clone(),
                    hold_s: cfg.demo.settle_s,
                    start_time,
                    ..Default::default()
                };
                (play, vec![driven])
            }
        };
        // demo.settle_s is checked (1 to 600 s) when the configuration is loaded
        let limit =
            arrival + Duration::from_secs_f64(cfg.demo.settle_s) + gap + Duration::from_secs(10);
        match session.play(play, &id, limit).await {
            Ok(s) => {
                let t0 = s.start_time.to_nanos();
                if let Some(want) = start.filter(|&w| w != t0) {
                    let late = i128::from(t0) - i128::from(want);
                    tracing::warn!(
                        "{name}: tick 0 at {late} ns from its requested start: the spacing of the moves is off"
                    );
                    off_schedule.push((name.clone(), late));
                }
                last = Some((t0, s.ticks_sent + s.ticks_skipped + s.ticks_failed));
                last_sent = Some((cfg.topics.status.clone(), s.stamp.to_nanos()));
                played.push((name, id, joints));
            }
            Err(e) => failures.push((name, e)),
        }
    }
    // the last move gets the idle tail the others have before the next, and the recorder the
    // time to take what is still in flight
    tokio::time::sleep(gap + Duration::from_millis(300)).await;
    // a recorder running behind on a loaded machine is stopped only once it holds the last
    // move's final status (or a live segment's last setpoint)
    let summary = session.finish(last_sent).await?;

    // figures from the recording
    // one analysis per joint driven, one row per move and joint
    let dt = 1.0 / cfg.playback.rate_hz;
    let mut joints: Vec<usize> = played.iter().flat_map(|p| p.2.clone()).collect();
    if !live_run.is_empty() {
        // the joystick moves every joint
        joints.extend(0..cfg.joints.names.len());
    }
    joints.sort_unstable();
    joints.dedup();
    let mut analyses = Vec::new();
    for &j in &joints {
        let truth = cfg.truth_model_for(j)?;
        let a = analyze_recording_for(&summary.path, &cfg, j)?;
        analyses.push((j, a, truth.realize(), truth.dc_gain()));
    }
    let mut rows = Vec::new();
    for (name, id, drove) in &played {
        for (j, analysis, ss, dc) in analyses.iter().filter(|a| drove.contains(&a.0)) {
            let Some(row) = analysis.finished_move(id) else {
                continue;
            };
            let key = (id.clone(), *j);
            let profile = profiles.iter().find(|(k, _)| *k == key).map(|(_, s)| s);
            let sim = profile
                .and_then(|s| command::from_msg(s).ok().map(|p| (p, s.final_value)))
                .map(|(p, fv)| {
                    plant::sampling_residual(
                        ss,
                        *dc,
                        &p,
                        fv,
                        dt,
                        cfg.playback.sampling,
                        cfg.demo.settle_s,
                    )
                })
                .unwrap_or(f64::NAN);
            let label = if drove.len() > 1 || *j != driven {
                format!("{name} [{}]", cfg.joints.names[*j])
            } else {
                name.clone()
            };
            rows.push((label, row.clone(), sim));
        }
    }
    let mut notes = Vec::new();
    if let Some((_, driven_analysis, _, _)) = analyses.iter().find(|a| a.0 == driven) {
        let segments = live::explain(&summary.path, &cfg, driven_analysis)?;
        let shapers = cfg.shape.shapers(&cfg.joints, &cfg.design_model()?)?;
        for (name, seg) in live_run.iter().zip(&segments) {
            live_rows(&cfg, name, seg, &shapers, &analyses, &mut rows, &mut notes);
            if let Err(k) = seg.explained {
                failures.push((
                    name.clone(),
                    format!("setpoint {k} of the segment is no output of the [shape] shapers for the recorded targets"),
                ));
            }
        }
        if segments.len() != live_run.len() {
            failures.push((
                "live shaping".into(),
                format!(
                    "{} segments run, {} found in the recording",
                    live_run.len(),
                    segments.len()
                ),
            ));
        }
    }
    let svg = svg_for(&summary.path);
    let plot = slew_recording::plot::plot_recording(&summary.path, &svg, &[]).map(|_| svg);
    Ok(DemoReport {
        recording: summary.path,
        rows,
        notes,
        failures,
        off_schedule,
        plot,
    })
}

/// What the demo does, in order, once everything is solved.
enum Planned {
    /// A Play of a command solved by the service (`play`: the Play of a move of several
    /// axes, by its commands' ids; else one by `id`).
    Play {
        name: String,
        id: String,
        arrival: Duration,
        play: Option<Box<Play>>,
    },
    /// A live-shaped segment ([`live`]).
    Live { name: String, seconds: f64 },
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
