//! `plot`: setpoints and measured response against time, one panel per move (SVG).

use std::path::Path;

use serde::Serialize;

use crate::analysis::{self, AnalyzeOptions, Series};
use crate::error::ReplayError;
use crate::read::Recording;
use crate::writer::create_parent_dir;

/// What was drawn.
#[derive(Clone, Debug, Serialize)]
pub struct PlotSummary {
    pub output: String,
    pub panels: usize,
    pub topics: Vec<String>,
}

/// Plot `path` into the SVG `out`. `topics` chooses what is drawn among the setpoint topic
/// (`std_msgs/msg/Float64MultiArray`) and the joint state topic (`sensor_msgs/msg/JointState`);
/// empty = both default topics (`/gimbal/commands`, `/joint_states`). One panel per move
/// (see [`crate::analysis::moves`]); the whole recording in one panel when no move is found.
pub fn plot_recording(
    path: &Path,
    out: &Path,
    topics: &[String],
) -> Result<PlotSummary, ReplayError> {
    let rec = Recording::read(path)?;
    let mut o = AnalyzeOptions::default();
    let mut chosen: Vec<String> = Vec::new();
    for t in topics {
        let Some(c) = rec.channel_of(t) else {
            return Err(ReplayError::UnknownTopic {
                topic: t.clone(),
                recording: path.display().to_string(),
            });
        };
        match rec.type_of(c.id) {
            "std_msgs/msg/Float64MultiArray" => o.commands_topic = t.clone(),
            "sensor_msgs/msg/JointState" => o.states_topic = t.clone(),
            other => {
                return Err(ReplayError::NotPlottable {
                    topic: t.clone(),
                    ty: other.to_string(),
                })
            }
        }
        chosen.push(t.clone());
    }
    let show_sp = topics.is_empty() || chosen.contains(&o.commands_topic);
    let show_y = topics.is_empty() || chosen.contains(&o.states_topic);
    let (mut moves, sp, ys) = analysis::plot_data(&rec, &o);
    // every joint whose setpoints change gets its own pair of lines (one joint: as before)
    let d = analysis::decode(&rec, &o);
    let moving = analysis::samples::moving_joints(&d);
    let per_joint: Vec<(String, Series, Series)> = if moving.len() > 1 {
        moving
            .iter()
            .map(|&j| {
                let oj = AnalyzeOptions {
                    joint: Some(j),
                    ..o.clone()
                };
                let (_, sp, ys) = analysis::plot_data(&rec, &oj);
                let name = d
                    .joint_names
                    .get(j)
                    .cloned()
                    .unwrap_or_else(|| j.to_string());
                (format!(" [{name}]"), sp, ys)
            })
            .collect()
    } else {
        Vec::new()
    };
    let report = analysis::analyze(&rec, "", &o);
    let rec_start = rec.time_span().map(|s| s.0).unwrap_or(0);
    let mut captions: Vec<String> = report
        .moves
        .iter()
        .map(|m| {
            let mut c = format!("move {}", m.index);
            if let Some(id) = &m.command_id {
                c += &format!(" {id}");
            }
            if let Some(k) = &m.kind {
                c += &format!(" ({k})");
            }
            // a move no Play sent (found on the setpoints) has no t_n: its end is the last
            // change of the setpoint
            let end = match m.response.arrival_time_s {
                Some(t) => Some(("t_n", t)),
                None => m.response.command_end_s.map(|t| ("setpoint end", t)),
            };
            if m.source == "setpoints" {
                c += " (setpoints, no Play)";
            }
            c += &format!(": t = 0 at {:.3} s", m.start_s);
            if let Some((what, t)) = end {
                c += &format!(", {what} = {t:.4} s");
            }
            if let (Some(r), Some((what, _))) = (m.response.peak_residual_pct, end) {
                c += &format!(", peak residual after {what} {r:.3} %");
            }
            c
        })
        .collect();
    if moves.is_empty() {
        let lo = sp.t_ns.first().copied().min(ys.t_ns.first().copied());
        let lo = lo.or(sp.t_ns.first().copied()).or(ys.t_ns.first().copied());
        let hi = sp.t_ns.last().copied().max(ys.t_ns.last().copied());
        match (lo, hi) {
            (Some(a), Some(b)) => {
                moves.push((a, b + 1));
                captions = vec![format!(
                    "whole recording (no move found), t = 0 at {:.3} s",
                    a.saturating_sub(rec_start) as f64 / 1e9
                )];
            }
            _ => {
                return Err(ReplayError::NothingToPlot {
                    recording: path.display().to_string(),
                    commands: o.commands_topic.clone(),
                    states: o.states_topic.clone(),
                })
            }
        }
    }
    let joints: Vec<(&str, &Series, &Series)> = if per_joint.is_empty() {
        vec![("", &sp, &ys)]
    } else {
        per_joint
            .iter()
            .map(|(n, a, b)| (n.as_str(), a, b))
            .collect()
    };
    draw(out, &moves, &captions, &joints, show_sp, show_y, &o)?;
    Ok(PlotSummary {
        output: out.display().to_string(),
        panels: moves.len(),
        topics: [
            show_sp.then(|| o.commands_topic.clone()),
            show_y.then(|| o.states_topic.clone()),
        ]
        .into_iter()
        .flatten()
        .collect(),
    })
}

fn window(s: &Series, a: u64, b: u64, t0: u64) -> Vec<(f64, f64)> {
    s.t_ns
        .iter()
        .zip(&s.v)
        .filter(|(t, v)| **t >= a && **t < b && v.is_finite())
        .map(|(t, v)| ((i128::from(*t) - i128::from(t0)) as f64 / 1e9, *v))
        .collect()
}

/// One panel per move: for each joint of `joints` (label suffix, setpoints, positions) its
/// setpoint line (if `show_sp`) and measured line (if `show_y`), each joint in its own pair of
/// colours.
fn draw(
    out: &Path,
    moves: &[(u64, u64)],
    captions: &[String],
    joints: &[(&str, &Series, &Series)],
    show_sp: bool,
    show_y: bool,
    o: &AnalyzeOptions,
) -> Result<(), ReplayError> {
    use plotters::prelude::*;
    let perr = |e: &dyn std::fmt::Display| ReplayError::Plot(e.to_string());
    create_parent_dir(out).map_err(|source| ReplayError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let n = moves.len().max(1);
    let root = SVGBackend::new(out, (1000, 260 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| perr(&e))?;
    let panels = root.split_evenly((n, 1));
    let pre = 100_000_000u64; // 0.1 s before t = 0
    for (i, ((start, end), area)) in moves.iter().zip(panels.iter()).enumerate() {
        let a = start.saturating_sub(pre);
        // (label, points, colour) of every line of this panel
        let palette = [(BLUE, RED), (CYAN, MAGENTA), (GREEN, BLACK)];
        let mut lines = Vec::new();
        for (k, (suffix, sp, ys)) in joints.iter().enumerate() {
            let (c_sp, c_y) = palette[k % palette.len()];
            if show_sp {
                let label = format!("setpoint {}{suffix}", o.commands_topic);
                lines.push((label, window(sp, a, *end, *start), c_sp));
            }
            if show_y {
                let label = format!("measured {}{suffix}", o.states_topic);
                lines.push((label, window(ys, a, *end, *start), c_y));
            }
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, v) in lines.iter().flat_map(|l| l.1.iter()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        if !lo.is_finite() {
            (lo, hi) = (-1.0, 1.0);
        }
        let pad = (hi - lo).max(1e-9) * 0.08;
        let t_end = ((*end).min(start + 3_600_000_000_000) - start) as f64 / 1e9;
        let mut chart = ChartBuilder::on(area)
            .caption(
                captions
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("move {i}")),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.1..t_end.max(0.01), (lo - pad)..(hi + pad))
            .map_err(|e| perr(&e))?;
        chart
            .configure_mesh()
            .x_desc("time since t = 0 (s)")
            .y_desc("position")
            .draw()
            .map_err(|e| perr(&e))?;
        for (label, points, color) in lines {
            chart
                .draw_series(LineSeries::new(points, &color))
                .map_err(|e| perr(&e))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(|e| perr(&e))?;
    }
    root.present().map_err(|e| perr(&e))?;
    Ok(())
}
