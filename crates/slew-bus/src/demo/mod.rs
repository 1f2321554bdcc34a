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
//! (`crates/slew-bus/tests/load.rs` runs the demo both ways and compares).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use crate::command;
use crate::config::BusConfig;
use crate::dds::{self, DdsError};
use crate::session::Session;
use crate::{plant, playback, seconds, shape};
use slew_msgs::{Play, Time};
use slew_recording::analysis::{analyze, Analysis, AnalyzeOptions, MoveReport};
use slew_recording::read::Recording;
use slew_recording::ReplayError;

pub mod live;

/// Errors analysing a recording of the bus.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error(transparent)]
    Recording(#[from] ReplayError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("the shapers of [shape]: {0}")]
    Shaping(#[from] slew_shaping::ShapingError),
    #[error("{path}: {count} messages on {topic} could not be decoded")]
    Decode {
        path: String,
        topic: String,
        count: u64,
    },
}

/// The options of the recording analysis for a run with `cfg`: its topics, the setpoint
/// period 1 / `playback.rate_hz`, the driven joint and the DC gain of its truth model.
pub fn analyze_options(cfg: &BusConfig) -> Result<AnalyzeOptions, AnalysisError> {
    analyze_options_for(cfg, cfg.joints.driven_index()?)
}

/// [`analyze_options`] for joint `joint` (an index of `joints.names`).
pub fn analyze_options_for(cfg: &BusConfig, joint: usize) -> Result<AnalyzeOptions, AnalysisError> {
    let dc_gain = cfg.truth_model_for(joint)?.dc_gain();
    let t = &cfg.topics;
    Ok(AnalyzeOptions {
        commands_topic: t.commands.clone(),
        states_topic: t.joint_states.clone(),
        status_topic: t.status.clone(),
        solutions_topic: t.solutions.clone(),
        play_topic: t.play.clone(),
        period_s: 1.0 / cfg.playback.rate_hz,
        dc_gain,
        joint: Some(joint),
        ..Default::default()
    })
}

/// The analysis of a recording made with `cfg` (what `slew analyze` reports, with the
/// options of [`analyze_options`]); a message that does not decode is an error.
pub fn analyze_recording(path: &Path, cfg: &BusConfig) -> Result<Analysis, AnalysisError> {
    analyze_recording_for(path, cfg, cfg.joints.driven_index()?)
}

/// [`analyze_recording`] of joint `joint`'s moves.
pub fn analyze_recording_for(
    path: &Path,
    cfg: &BusConfig,
    joint: usize,
) -> Result<Analysis, AnalysisError> {
    let rec = Recording::read(path)?;
    let a = analyze(
        &rec,
        &path.display().to_string(),
        &analyze_options_for(cfg, joint)?,
    );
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

/// Idle ticks between the last tick of one demo move and tick 0 of the next (0.5 s at
/// 500 Hz): every move after the first is played with a start time on the grid, so each
/// starts at the same tick of the stream, and from the same state of the structure, on a
/// quiet and on a loaded machine.
pub const DEMO_GAP_TICKS: u64 = 250;

/// What the demo produced.
#[derive(Debug)]
pub struct DemoReport {
    pub recording: PathBuf,
    /// Per played command: its name, its move in the recording's analysis, and the
    /// simulated sampling residual (rad).
    pub rows: Vec<(String, MoveReport, f64)>,
    /// Lines under the table (the live-shaped segments: what was checked, the unshaped
    /// comparison).
    pub notes: Vec<String>,
    pub failures: Vec<(String, String)>,
    /// Moves whose tick 0 was not at the start time asked for (the Play came too late), and
    /// by how much (ns): their figures may differ from run to run.
    pub off_schedule: Vec<(String, i128)>,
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

/// One live-shaped segment: the shaping node in this process streams instead of the
/// (stopped) playback, from where the plant holds; `seconds` of joystick targets, then the
/// shapers' delay, `demo.settle_s` and `gap` of hold. The stamp of the last setpoint it sent.
async fn live_segment(cfg: &Arc<BusConfig>, seconds: f64, gap: Duration) -> Result<u64, String> {
    tokio::time::sleep(gap).await;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let task = {
        let (cfg, ctx) = (cfg.clone(), dds::context(cfg).map_err(|e| e.to_string())?);
        tokio::spawn(async move { shape::run(cfg, &ctx, stop_rx, Some(ready_tx)).await })
    };
    let held = match tokio::time::timeout(Duration::from_secs(60), ready_rx).await {
        Ok(Ok(v)) => Ok(v),
        _ => Err("the shaping node was not streaming within 60 s".to_string()),
    };
    let published = match &held {
        Ok(h) => live::publish_joystick(cfg, seconds, h).await,
        Err(e) => Err(e.clone()),
    };
    if published.is_ok() {
        let delay = cfg
            .shape
            .shapers(&cfg.joints, &cfg.design_model().map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?
            .iter()
            .flatten()
            .map(slew_shaping::Shaper::duration)
            .fold(0.0, f64::max);
        tokio::time::sleep(Duration::from_secs_f64(delay + cfg.demo.settle_s) + gap).await;
    }
    let _ = stop_tx.send(true);
    let report = task
        .await
        .map_err(|e| format!("the shaping node: {e}"))?
        .map_err(|e| format!("the shaping node: {e}"))?;
    let n = published?;
    tracing::info!(
        "live shaping: {n} targets published, {} taken, {} rejected; {} ticks, {} late, {} refused",
        report.stream.targets,
        report.rejected,
        report.stream.ticks,
        report.stream.late,
        report.stream.refused
    );
    Ok(report.stream.last_stamp_ns)
}

/// The table rows of live-shaped segment `seg` (one per joint it moved, from that joint's
/// analysis: the move no Play sent that starts with the segment) and its notes.
fn live_rows(
    cfg: &BusConfig,
    name: &str,
    seg: &live::LiveSegment,
    shapers: &[Option<slew_shaping::Shaper>],
    analyses: &[(usize, Analysis, slew_model::StateSpace, f64)],
    rows: &mut Vec<(String, MoveReport, f64)>,
    notes: &mut Vec<String>,
) {
    let dt_ns = (1e9 / cfg.shape.rate_hz).round() as u64;
    let mdeg = |x: f64| x.to_degrees() * 1e3;
    notes.push(format!(
        "{name}: {} recorded targets landed on {} ticks; the {} setpoints are {} the [shape] shapers' output for them",
        seg.targets,
        seg.landed,
        seg.ticks,
        if seg.explained.is_ok() { "bit for bit" } else { "NOT" }
    ));
    for (j, analysis, _, _) in analyses {
        let Some(m) = analysis.moves.iter().find(|m| {
            m.source == "setpoints"
                && m.start_ns + dt_ns >= seg.start_ns
                && m.start_ns <= seg.start_ns + dt_ns
        }) else {
            continue;
        };
        let joint = &cfg.joints.names[*j];
        let shaped = shapers.get(*j).and_then(Option::as_ref);
        let how = match (shaped, cfg.shape.shapers.get(joint)) {
            (Some(s), Some(kind)) => format!("{kind}, {} impulses", s.impulses().len()),
            _ => "unshaped".to_string(),
        };
        rows.push((format!("{name} [{joint}, {how}]"), m.clone(), seg.sim[*j]));
        if shaped.is_some() {
            notes.push(format!(
                "{name} [{joint}]: the same targets unshaped (held on the ticks they landed on) would leave {:.4} mdeg (sim; shaped {:.4})",
                mdeg(seg.unshaped[*j]),
                mdeg(seg.sim[*j])
            ));
        }
    }
}

/// The problems of demo move `i` of several axes, one per joint of `axes` (its joint's problem
/// with the move's design options), as TOML for the service: with `sync = "arrival"` each at
/// the limit scale that makes it arrive with the slowest ([`crate::solve::solve_parsed_axes`],
/// deterministic: the service's solve of the scaled problem is the command found here).
fn synced_axes(
    cfg: &BusConfig,
    cmd: &crate::config::DemoCommand,
    axes: &[String],
    i: usize,
) -> Result<(Vec<usize>, Vec<String>), String> {
    let joints: Vec<usize> = axes.iter().filter_map(|a| cfg.joints.index(a)).collect();
    let parsed: Vec<_> = joints
        .iter()
        .map(|&j| (cmd.problem(cfg.problem_for(j)), cmd.kind()))
        .collect();
    // without sync every axis is solved at its own limits: nothing to find here
    let scales: Vec<f64> = if cmd.sync.as_deref() == Some("arrival") {
        let id = |k: usize| format!("demo-{i}/{k}");
        tokio::task::block_in_place(|| crate::solve::solve_parsed_axes(&parsed, id, true))
            .map_err(|(k, e)| format!("{}: {e}", axes[k]))?
            .into_iter()
            .map(|(scale, _)| scale)
            .collect()
    } else {
        vec![1.0; parsed.len()]
    };
    let texts = parsed
        .iter()
        .zip(&scales)
        .map(|((p, _), scale)| {
            toml::to_string(&crate::solve::scaled(p, *scale)).map_err(|e| e.to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((joints, texts))
}

/// The demo's table (angles in millidegrees: the move is 1 deg = 1000 mdeg).
///
/// The columns up to `lost` are figures of the data: the plant's response and the command,
/// on the stamps of the recorded setpoints (their ticks) and joint states (the ticks they
/// belong to), so they do not depend on the machine's load ([`slew_recording::analysis`]).
/// The last four are transport timing: ticks the playback woke late for or skipped, and the
/// end-to-end latency (a setpoint's tick to the recorder's receipt of the state stamped with
/// it).
pub fn format_table(rep: &DemoReport) -> String {
    let mut s = String::new();
    let w = rep.rows.iter().map(|r| r.0.len()).fold(34, usize::max);
    s.push_str(&format!(
        "{:w$} {:>8} {:>8} {:>13} {:>12} {:>9} {:>6} {:>5} | {:>5} {:>5} {:>9} {:>9}\n",
        "command",
        "t_n [s]",
        "end [s]",
        "resid [mdeg]",
        "sim [mdeg]",
        "settle[s]",
        "sent",
        "lost",
        "late",
        "skip",
        "lat p50",
        "lat p99"
    ));
    let nan = |x: Option<f64>| x.unwrap_or(f64::NAN);
    // "-": not reported (a move no Play sent has no playback counts)
    fn count<T: ToString>(x: Option<T>) -> String {
        x.map_or_else(|| "-".to_string(), |n| n.to_string())
    }
    for (name, m, sim) in &rep.rows {
        let (r, st) = (&m.response, &m.stream);
        s.push_str(&format!(
            "{:w$} {:>8.4} {:>8.4} {:>13.4} {:>12.2e} {:>9} {:>6} {:>5} | {:>5} {:>5} {:>7.0}us {:>7.0}us\n",
            name,
            nan(r.arrival_time_s),
            nan(r.command_end_s),
            nan(r.peak_residual).to_degrees() * 1e3,
            sim.to_degrees() * 1e3,
            // "-": not within 2 % by the end of the recorded window
            r.settling_time_2pct_s
                .map_or_else(|| "-".to_string(), |t| format!("{t:.3}")),
            count(st.ticks_sent),
            count(st.setpoints_lost),
            count(st.ticks_late_reported),
            count(st.ticks_skipped_reported),
            nan(st.end_to_end_latency_us.p50),
            nan(st.end_to_end_latency_us.p99)
        ));
    }
    s.push_str("resid: max |y - target| on /joint_states from t_n + 2 ms (from the recording); sim: the same\n");
    s.push_str("by offline simulation of the truth model with the 2 ms sampled command (no bus): with truth =\n");
    s.push_str("design model (config/mace.toml) it is the residual of the sampling itself. end: the last change of\n");
    s.push_str("the setpoint; settle: from t = 0 until |y - target| stays within 2 % of the move (-: not by the\nend of the window). These figures are\n");
    s.push_str("on the stamps (setpoint = its tick, joint state = the tick it belongs to): load does not change them.\n");
    s.push_str("After the bar, transport timing: late/skip as the playback reports them; lat: a setpoint's tick ->\n");
    s.push_str("recorder's receipt of the state stamped with it (nearest-rank percentiles; slew analyze reports the same).\n");
    s.push_str("A live-shaped row (no t_n): resid from its setpoint's last change; sim: the recorded stream simulated;
");
    s.push_str("its figures depend on the tick each target landed on (a live stream), the check below does not.
");
    for n in &rep.notes {
        s.push_str(n);
        s.push('\n');
    }
    for (name, late) in &rep.off_schedule {
        s.push_str(&format!(
            "OFF SCHEDULE {name}: tick 0 {:.3} ms from its requested start (the figures of this move depend on it)\n",
            *late as f64 / 1e6
        ));
    }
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
