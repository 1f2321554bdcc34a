//! The comparison table (Fig. 4.16, Figs. 7.2-7.8): one row per command kind with move time,
//! peak command, tail length, residual at +-10 % and +-20 % error of each uncertain root,
//! insensitivity width and number of switches.

use crate::insensitivity::{curves, ratio_grid, Width};
use crate::{design, AnalysisError, CommandKind, Designed, MultiMode};
use serde::Serialize;
use slew_model::Model;
use slew_shaping::{ShaperKind, DEFAULT_VTOL};
use slew_solver::Problem;

/// Residuals of one command for one uncertain root.
#[derive(Debug, Clone, Serialize)]
pub struct RootRow {
    /// the root's label
    pub label: String,
    /// peak residual (% of move) at ratios 0.8, 0.9, 1.1, 1.2
    pub residual_percent: [f64; 4],
    /// 5 % insensitivity width
    pub width: Width,
}

/// One row of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// command kind
    pub kind: String,
    /// t_n or the shaped command's length, seconds
    pub move_time: f64,
    /// largest |u|
    pub peak_command: f64,
    /// time after t_n for the tail to settle within 5 % of the smaller limit (None: no tail)
    pub tail_length: Option<f64>,
    /// number of switches (steps)
    pub switches: usize,
    /// peak residual (% of move) with the exact model (should be ~0)
    pub nominal_residual_percent: f64,
    /// per uncertain root
    pub roots: Vec<RootRow>,
}

/// The comparison: rows for the kinds that could be designed, and the failures.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// rows
    pub rows: Vec<Row>,
    /// `(kind, error)` for the kinds that failed
    pub failures: Vec<(String, String)>,
    /// the designed commands, in row order
    #[serde(skip)]
    pub designed: Vec<Designed>,
}

/// The kinds compared by default for a model.
pub fn default_kinds(model: &Model) -> Vec<CommandKind> {
    let shaper = |shaper, multi| CommandKind::Shaper { shaper, multi };
    let mut k = vec![CommandKind::TimeOptimal, CommandKind::Robust { modes: 0 }];
    if model.zeros.iter().any(|z| !z.is_origin()) {
        k.push(CommandKind::NoTail);
    }
    k.extend([
        shaper(ShaperKind::Zv, MultiMode::Joint),
        shaper(ShaperKind::Zvd, MultiMode::Joint),
        shaper(ShaperKind::Zvd, MultiMode::Convolved),
        shaper(ShaperKind::Ei { vtol: DEFAULT_VTOL }, MultiMode::Convolved),
        shaper(ShaperKind::Ei2 { vtol: DEFAULT_VTOL }, MultiMode::Convolved),
        shaper(ShaperKind::Ei3 { vtol: DEFAULT_VTOL }, MultiMode::Convolved),
        shaper(ShaperKind::UmZv, MultiMode::Convolved),
        shaper(ShaperKind::UmZvd, MultiMode::Convolved),
    ]);
    k.push(if model.rigid_body_poles() > 0 {
        CommandKind::Pulse
    } else {
        CommandKind::Step
    });
    k.push(CommandKind::Smooth { duration: 0.0 });
    k.push(CommandKind::Sampled { period: 0.002 });
    k
}

/// Builds one row.
pub fn row(problem: &Problem, model: &Model, cmd: &Designed) -> Result<Row, AnalysisError> {
    let dy = problem.motion.dy;
    let grid = ratio_grid(0.5, 1.5, 41)?;
    let cs = curves(model, cmd, dy, &grid)?;
    let at = |c: &crate::Curve, r: f64| {
        c.ratios
            .iter()
            .position(|x| (x - r).abs() < 1e-9)
            .map_or(f64::NAN, |i| c.residual_percent[i])
    };
    let u_lim = problem.limits.u_max.min(-problem.limits.u_min).abs();
    Ok(Row {
        kind: cmd.kind.to_string(),
        move_time: cmd.move_time,
        peak_command: cmd.peak_command(),
        tail_length: cmd.tail_length(0.05, u_lim),
        switches: cmd.switches(),
        nominal_residual_percent: crate::insensitivity::residual_percent(model, cmd, dy),
        roots: cs
            .iter()
            .map(|c| RootRow {
                label: c.item.label(),
                residual_percent: [at(c, 0.8), at(c, 0.9), at(c, 1.1), at(c, 1.2)],
                width: c.width,
            })
            .collect(),
    })
}

/// Designs every kind and tabulates it; kinds that fail are listed, not fatal.
pub fn compare(problem: &Problem, kinds: &[CommandKind]) -> Result<Comparison, AnalysisError> {
    let model = problem.system.to_model()?;
    let mut cmp = Comparison {
        rows: Vec::new(),
        failures: Vec::new(),
        designed: Vec::new(),
    };
    for kind in kinds {
        match design(problem, kind).and_then(|d| Ok((row(problem, &model, &d)?, d))) {
            Ok((r, d)) => {
                cmp.rows.push(r);
                cmp.designed.push(d);
            }
            Err(e) => cmp.failures.push((kind.to_string(), e.to_string())),
        }
    }
    Ok(cmp)
}

impl Comparison {
    /// Appends another comparison's rows and failures.
    pub fn extend(&mut self, other: Comparison) {
        self.rows.extend(other.rows);
        self.failures.extend(other.failures);
        self.designed.extend(other.designed);
    }

    /// Markdown tables: the summary, then the residuals per root.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| kind | move time [s] | peak command | tail [s] | switches | nominal residual [%] | worst residual ±10 % [%] | worst residual ±20 % [%] | min 5 % width |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            let worst = |i: [usize; 2]| {
                r.roots
                    .iter()
                    .map(|x| x.residual_percent[i[0]].max(x.residual_percent[i[1]]))
                    .fold(0.0, f64::max)
            };
            let min_w = r
                .roots
                .iter()
                .map(|x| x.width)
                .min_by(|a, b| a.width.total_cmp(&b.width));
            s += &format!(
                "| {} | {:.4} | {:.4} | {} | {} | {:.2e} | {:.2} | {:.2} | {} |\n",
                r.kind,
                r.move_time,
                r.peak_command,
                r.tail_length.map_or("-".into(), |t| format!("{t:.3}")),
                r.switches,
                r.nominal_residual_percent,
                worst([1, 2]),
                worst([0, 3]),
                min_w.map_or("-".into(), fmt_width),
            );
        }
        if let Some(first) = self.rows.first() {
            s += "\nResidual [% of move] at -20 / -10 / +10 / +20 % frequency error, and 5 % width:\n\n| kind |";
            for root in &first.roots {
                s += &format!(" {} |", root.label);
            }
            s += "\n|---|";
            s += &"---|".repeat(first.roots.len());
            s += "\n";
            for r in &self.rows {
                s += &format!("| {} |", r.kind);
                for x in &r.roots {
                    let p = x.residual_percent;
                    s += &format!(
                        " {:.1} / {:.1} / {:.1} / {:.1}; w {} |",
                        p[0],
                        p[1],
                        p[2],
                        p[3],
                        fmt_width(x.width)
                    );
                }
                s += "\n";
            }
        }
        for (k, e) in &self.failures {
            s += &format!("\n{k}: not designed: {e}\n");
        }
        s
    }
}

fn fmt_width(w: Width) -> String {
    if w.width <= 0.0 {
        return "none".into();
    }
    format!("{}{:.3}", if w.open { ">=" } else { "" }, w.width)
}
