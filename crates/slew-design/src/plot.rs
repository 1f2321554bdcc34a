//! SVG plots with `plotters`: commands with their simulated responses, and insensitivity curves.

use crate::insensitivity::{Curve, WIDTH_THRESHOLD_PERCENT};
use crate::residual::Response;
use crate::{AnalysisError, Designed};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use slew_model::Model;
use std::path::Path;

fn err<E: std::fmt::Display>(e: E) -> AnalysisError {
    AnalysisError::Plot(e.to_string())
}

fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// A panel of `f64` against `f64` drawn into an SVG file.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one series as a 2 px line in palette colour `i`, with a legend entry `label`.
fn draw_labelled(
    chart: &mut Chart,
    points: impl IntoIterator<Item = (f64, f64)>,
    i: usize,
    label: String,
) -> Result<(), AnalysisError> {
    let col = color(i);
    chart
        .draw_series(LineSeries::new(points, col.stroke_width(2)))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    Ok(())
}

/// Draws the legend of the labelled series at `position`, on a translucent white box.
fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
) -> Result<(), AnalysisError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// The time window shown for commands: the longest move plus three periods of the slowest
/// non-rigid root, bounded to between half and three times the longest move.
pub fn horizon(model: &Model, cmds: &[&Designed]) -> f64 {
    let longest = cmds.iter().map(|c| c.move_time).fold(0.0, f64::max);
    let slowest = model
        .poles
        .iter()
        .filter(|p| !p.is_origin())
        .map(|p| p.value.norm() / (2.0 * std::f64::consts::PI))
        .fold(f64::INFINITY, f64::min);
    let settle = if slowest.is_finite() {
        3.0 / slowest
    } else {
        0.0
    };
    let cap = if longest > 0.0 {
        3.0 * longest
    } else {
        f64::INFINITY
    };
    let t = longest + settle.min(cap).max(0.5 * longest);
    if t > 0.0 {
        t
    } else {
        1.0
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = 0.08 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Two panels: the commands `u(t)` and the simulated outputs `y(t)` (analytic response), one
/// line per command, with `dy` marked.
pub fn plot_commands(
    path: &Path,
    title: &str,
    model: &Model,
    dy: f64,
    cmds: &[&Designed],
) -> Result<(), AnalysisError> {
    let t_end = horizon(model, cmds);
    let n = 1500;
    let ts: Vec<f64> = (0..=n).map(|i| t_end * i as f64 / n as f64).collect();
    let us: Vec<Vec<(f64, f64)>> = cmds
        .iter()
        .map(|c| ts.iter().map(|&t| (t, c.command.value_at(t))).collect())
        .collect();
    let ys: Vec<Vec<(f64, f64)>> = cmds
        .iter()
        .map(|c| {
            let r = Response::new(model, &c.atoms());
            ts.iter().map(|&t| (t, r.at(t))).collect()
        })
        .collect();
    let root = SVGBackend::new(path, (1100, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let panels = root.split_evenly((2, 1));
    for (p, (data, ylabel)) in panels.iter().zip([
        (&us, "command u [actuator units]"),
        (&ys, "output y [output units]"),
    ]) {
        let (lo, hi) = range(data.iter().flatten().map(|x| x.1).chain([0.0, dy]));
        let mut chart = ChartBuilder::on(p)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(ylabel)
            .draw()
            .map_err(err)?;
        for (i, (series, c)) in data.iter().zip(cmds).enumerate() {
            draw_labelled(&mut chart, series.iter().copied(), i, c.kind.to_string())?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    }
    root.present().map_err(err)
}

/// One panel per uncertain root: residual (% of move) against the frequency ratio, one line
/// per command kind, with the 5 % threshold drawn.
pub fn plot_curves(
    path: &Path,
    title: &str,
    sets: &[(String, Vec<Curve>)],
) -> Result<(), AnalysisError> {
    let items = sets.first().map_or(0, |s| s.1.len()).max(1);
    let cols = if items > 3 { 2 } else { 1 };
    let rows = items.div_ceil(cols);
    let root =
        SVGBackend::new(path, (560 * cols as u32 + 40, 300 * rows as u32 + 60)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let panels = root.split_evenly((rows, cols));
    for (k, panel) in panels.iter().enumerate().take(items) {
        let curves: Vec<(&String, &Curve)> = sets
            .iter()
            .filter_map(|(name, cs)| cs.get(k).map(|c| (name, c)))
            .collect();
        let Some((_, first)) = curves.first() else {
            continue;
        };
        let (x0, x1) = (first.ratios[0], *first.ratios.last().unwrap_or(&1.5));
        let ymax = curves
            .iter()
            .flat_map(|(_, c)| c.residual_percent.iter().copied())
            .filter(|v| v.is_finite())
            .fold(2.0 * WIDTH_THRESHOLD_PERCENT, f64::max)
            * 1.05;
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{} (zeta {:.3})", first.item.label(), first.item.zeta),
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, 0.0..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("frequency / nominal frequency")
            .y_desc("residual [% of move]")
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                [(x0, WIDTH_THRESHOLD_PERCENT), (x1, WIDTH_THRESHOLD_PERCENT)],
                BLACK.mix(0.4),
            ))
            .map_err(err)?;
        for (i, (name, c)) in curves.iter().enumerate() {
            let points = c
                .ratios
                .iter()
                .copied()
                .zip(c.residual_percent.iter().map(|v| v.min(ymax)));
            draw_labelled(&mut chart, points, i, name.to_string())?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperMiddle)?;
    }
    root.present().map_err(err)
}

/// The time-fuel trade-off: the shortest arrival against the fuel budget, one marker per
/// solved budget (the bang-bang command at the right end).
pub fn plot_fuel_sweep(
    path: &Path,
    title: &str,
    points: &[slew_solver::limited::FuelPoint],
) -> Result<(), AnalysisError> {
    let solved: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| p.arrival_time.map(|t| (p.budget, t)))
        .collect();
    let (x0, x1) = range(solved.iter().map(|p| p.0).chain([0.0]));
    let (y0, y1) = range(solved.iter().map(|p| p.1).chain([0.0]));
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0.max(0.0)..x1, y0.max(0.0)..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("fuel budget ∫|u| dt [actuator units · s]")
        .y_desc("shortest move time [s]")
        .draw()
        .map_err(err)?;
    draw_labelled(
        &mut chart,
        solved.iter().copied(),
        0,
        "time-optimal under the budget".into(),
    )?;
    chart
        .draw_series(solved.iter().map(|&p| Circle::new(p, 4, color(0).filled())))
        .map_err(err)?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(err)
}
