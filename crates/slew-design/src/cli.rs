//! The `slew insensitivity | compare | recommend | plot` subcommands.
//!
//! Exit codes: 0 success; 2 bad input (unreadable or invalid problem file, unknown kind, bad
//! range, kind not applicable), with one line on stderr, or `{"error":{"kind","message"}}` on
//! stdout with `--json`; 1 when a valid problem could not be designed or written.

use crate::insensitivity::{curves, ratio_grid};
use crate::recommend::Band;
use crate::{compare, default_kinds, design, plot, AnalysisError, CommandKind};
use serde_json::json;
use slew_solver::Problem;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The analysis subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum AnalysisCommand {
    /// Insensitivity curves: peak residual (% of move) vs each pole's / zero's frequency.
    Insensitivity(InsensitivityArgs),
    /// One row per command kind: time, peak, tail, residuals at +-10/20 %, widths, switches.
    Compare(CompareArgs),
    /// The fastest command kind whose worst residual over an uncertainty band of every mode's
    /// frequency and damping stays under a tolerance (with the table it is chosen from).
    Recommend(RecommendArgs),
    /// Plot commands and their simulated responses.
    Plot(PlotArgs),
}

/// `slew insensitivity PROBLEM.toml [--kind K]... [--json] [--out curves.svg]`
#[derive(Debug, clap::Args)]
pub struct InsensitivityArgs {
    /// problem file (TOML)
    pub problem: PathBuf,
    /// command kinds to overlay (repeatable)
    #[arg(long = "kind", default_value = "time-optimal")]
    pub kinds: Vec<String>,
    /// machine-readable output
    #[arg(long)]
    pub json: bool,
    /// SVG file for the curves
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// lowest frequency ratio
    #[arg(long, default_value_t = 0.5)]
    pub from: f64,
    /// highest frequency ratio
    #[arg(long, default_value_t = 1.5)]
    pub to: f64,
    /// number of ratios
    #[arg(long, default_value_t = 101)]
    pub points: usize,
}

/// `slew compare PROBLEM.toml [--kind K]... [--json] [--out compare.svg]`
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// problem file (TOML)
    pub problem: PathBuf,
    /// kinds to compare (default: every applicable kind)
    #[arg(long = "kind")]
    pub kinds: Vec<String>,
    /// machine-readable output
    #[arg(long)]
    pub json: bool,
    /// SVG file with the commands and responses (with --fuel-sweep: the time-fuel curve)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// the shortest move time at N fuel budgets, from the bang-bang command's fuel down
    /// (systems with a rigid-body pole) instead of the command kinds
    #[arg(long, value_name = "N")]
    pub fuel_sweep: Option<usize>,
}

/// `slew recommend PROBLEM.toml [--uncertainty 10%] [--max-residual 5%] [--out FILE.svg]`
#[derive(Debug, clap::Args)]
pub struct RecommendArgs {
    /// problem file (TOML), or the output of `slew identify --json` (a `.json` file: its
    /// problem file, and the band from its standard errors unless --uncertainty is given)
    pub problem: PathBuf,
    /// relative uncertainty of every mode's natural frequency: `10%` or `0.1` (default 10 %,
    /// or from an identification's standard errors)
    #[arg(long, value_parser = parse_fraction)]
    pub uncertainty: Option<f64>,
    /// relative uncertainty of every mode's damping ratio (default: as --uncertainty)
    #[arg(long, value_parser = parse_fraction)]
    pub damping_uncertainty: Option<f64>,
    /// largest acceptable residual, % of the move: `5%` or `5`
    #[arg(long, default_value = "5%", value_parser = parse_percent)]
    pub max_residual: f64,
    /// Monte-Carlo draws of all modes at once
    #[arg(long, default_value_t = 200)]
    pub samples: usize,
    /// seed of the draws
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// kinds to consider (default: every applicable kind, as `slew compare`)
    #[arg(long = "kind")]
    pub kinds: Vec<String>,
    /// machine-readable output
    #[arg(long)]
    pub json: bool,
    /// SVG: residual against each mode's frequency ratio for the candidates (like Klipper's
    /// calibrate_shaper graph)
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn parse_fraction(s: &str) -> Result<f64, String> {
    let v = match s.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map(|v| v / 100.0),
        None => s.trim().parse::<f64>(),
    }
    .map_err(|_| format!("{s:?}: expected a percentage (10%) or a fraction (0.1)"))?;
    if !(v.is_finite() && (0.0..1.0).contains(&v)) {
        return Err(format!("{s:?}: expected 0 <= uncertainty < 100 %"));
    }
    Ok(v)
}

fn parse_percent(s: &str) -> Result<f64, String> {
    let v = s
        .strip_suffix('%')
        .unwrap_or(s)
        .trim()
        .parse::<f64>()
        .map_err(|_| format!("{s:?}: expected a percentage of the move (5% or 5)"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("{s:?}: expected a percentage > 0"));
    }
    Ok(v)
}

/// `slew plot PROBLEM.toml [--kind K]... --out FILE.svg`
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// problem file (TOML), or an MCAP recording (setpoints and response, one panel per move)
    pub problem: PathBuf,
    /// topics to plot from a recording (comma-separated; default: setpoints and joint states)
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// kinds to plot (repeatable)
    #[arg(long = "kind", default_value = "time-optimal")]
    pub kinds: Vec<String>,
    /// SVG output file
    #[arg(long)]
    pub out: PathBuf,
    /// machine-readable output
    #[arg(long)]
    pub json: bool,
}

/// Runs a subcommand and maps the outcome to an exit code (see the module docs).
pub fn run(cmd: AnalysisCommand) -> ExitCode {
    let json = match &cmd {
        AnalysisCommand::Insensitivity(a) => a.json,
        AnalysisCommand::Compare(a) => a.json,
        AnalysisCommand::Recommend(a) => a.json,
        AnalysisCommand::Plot(a) => a.json,
    };
    let result = match cmd {
        AnalysisCommand::Insensitivity(a) => insensitivity(&a),
        AnalysisCommand::Compare(a) => compare_cmd(&a),
        AnalysisCommand::Recommend(a) => recommend_cmd(&a),
        AnalysisCommand::Plot(a) => plot_cmd(&a),
    };
    match result {
        Ok(out) => {
            // a closed pipe (`| head`) is not an error worth a panic
            let _ = writeln!(std::io::stdout(), "{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            let code = if is_input_error(&e) { 2 } else { 1 };
            if json {
                let _ = writeln!(
                    std::io::stdout(),
                    "{}",
                    json!({"error": {"kind": e.kind(), "message": e.to_string()}})
                );
            } else {
                eprintln!("error: {}", e.to_string().replace('\n', " "));
            }
            ExitCode::from(code)
        }
    }
}

fn is_input_error(e: &AnalysisError) -> bool {
    match e {
        AnalysisError::Solve(s) => matches!(
            s.kind(),
            "parse" | "model" | "limits" | "move" | "rigid_body_zeros" | "unstable" | "design"
        ),
        AnalysisError::Model(_)
        | AnalysisError::BadKind(_)
        | AnalysisError::NotApplicable { .. }
        | AnalysisError::BadRange { .. } => true,
        AnalysisError::Io { path, .. } => path.ends_with(".toml"),
        AnalysisError::Shaping(_) | AnalysisError::Verification(_) | AnalysisError::Plot(_) => {
            false
        }
    }
}

/// Reads and parses a problem file.
pub fn load(path: &Path) -> Result<Problem, AnalysisError> {
    let text = std::fs::read_to_string(path).map_err(|e| AnalysisError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(Problem::from_toml_str(&text)?)
}

fn kinds(list: &[String]) -> Result<Vec<CommandKind>, AnalysisError> {
    list.iter().map(|s| s.parse()).collect()
}

fn title(path: &Path) -> String {
    path.file_stem()
        .map_or("problem".into(), |s| s.to_string_lossy().into_owned())
}

fn insensitivity(a: &InsensitivityArgs) -> Result<String, AnalysisError> {
    let problem = load(&a.problem)?;
    let model = problem.system.to_model()?;
    let grid = ratio_grid(a.from, a.to, a.points)?;
    let mut sets = Vec::new();
    for k in kinds(&a.kinds)? {
        let d = design(&problem, &k)?;
        sets.push((k.to_string(), curves(&model, &d, problem.motion.dy, &grid)?));
    }
    if let Some(out) = &a.out {
        plot::plot_curves(out, &format!("{}: insensitivity", title(&a.problem)), &sets)?;
    }
    if a.json {
        let v: Vec<_> = sets
            .iter()
            .map(|(k, c)| json!({"kind": k, "curves": c}))
            .collect();
        return Ok(serde_json::Value::Array(v).to_string());
    }
    let mut s = String::from("| kind | root | 5 % band | width |\n|---|---|---|---|\n");
    for (k, cs) in &sets {
        for c in cs {
            s += &format!(
                "| {k} | {} | {:.3} .. {:.3} | {}{:.3} |\n",
                c.item.label(),
                c.width.lo,
                c.width.hi,
                if c.width.open { ">=" } else { "" },
                c.width.width
            );
        }
    }
    Ok(s)
}

/// Kinds drawn in the compare figure when no `--kind` is given (the full set is unreadable).
const PLOTTED_BY_DEFAULT: [&str; 8] = [
    "time-optimal",
    "robust",
    "no-tail",
    "zvd",
    "ei",
    "step",
    "pulse",
    "smooth",
];

fn compare_cmd(a: &CompareArgs) -> Result<String, AnalysisError> {
    let problem = load(&a.problem)?;
    if let Some(n) = a.fuel_sweep {
        return fuel_sweep_cmd(a, &problem, n);
    }
    let model = problem.system.to_model()?;
    let explicit = !a.kinds.is_empty();
    let mut cmp = if explicit {
        compare(&problem, &kinds(&a.kinds)?)?
    } else {
        compare(&problem, &default_kinds(&model))?
    };
    if !explicit {
        // Tail-limited commands at a half and a quarter of the time-optimal tail length (5.2).
        let tail = cmp
            .rows
            .iter()
            .find(|r| r.kind == "time-optimal")
            .and_then(|r| r.tail_length)
            .filter(|t| t.is_finite() && *t > 0.0);
        if let Some(t) = tail {
            let extra: Vec<CommandKind> = [0.5, 0.25]
                .iter()
                .map(|f| CommandKind::TailLimited {
                    time: ((t * f) * 10.0).round() / 10.0,
                })
                .collect();
            cmp.extend(compare(&problem, &extra)?);
        }
    }
    if let Some(out) = &a.out {
        let refs: Vec<_> = cmp
            .designed
            .iter()
            .filter(|d| explicit || PLOTTED_BY_DEFAULT.contains(&d.kind.to_string().as_str()))
            .collect();
        plot::plot_commands(
            out,
            &format!("{}: commands and responses", title(&a.problem)),
            &model,
            problem.motion.dy,
            &refs,
        )?;
    }
    if a.json {
        return Ok(serde_json::to_string(&cmp).unwrap_or_default());
    }
    Ok(cmp.to_markdown())
}

/// `slew compare --fuel-sweep N`: the table (or JSON) of budgets, fuel spent and arrival
/// times, and the curve as an SVG with `--out`.
fn fuel_sweep_cmd(a: &CompareArgs, problem: &Problem, n: usize) -> Result<String, AnalysisError> {
    let points = slew_solver::limited::fuel_sweep(problem, n)?;
    if let Some(out) = &a.out {
        plot::plot_fuel_sweep(
            out,
            &format!("{}: shortest move time against fuel", title(&a.problem)),
            &points,
        )?;
    }
    if a.json {
        return Ok(serde_json::to_string(&points).unwrap_or_default());
    }
    let mut text = String::from(
        "| fuel budget | fuel spent | move time [s] | switches |\n|---:|---:|---:|---:|\n",
    );
    for p in &points {
        match (p.fuel, p.arrival_time, p.switches) {
            (Some(f), Some(t), Some(n)) => {
                text += &format!("| {:.6} | {f:.6} | {t:.6} | {n} |\n", p.budget)
            }
            _ => {
                text += &format!(
                    "| {:.6} | - | - | {} |\n",
                    p.budget,
                    p.error.as_deref().unwrap_or("unsolved")
                )
            }
        }
    }
    Ok(text)
}

/// The problem and, for an identification's JSON, the band its standard errors leave open.
fn recommend_input(path: &Path) -> Result<(Problem, Option<Band>), AnalysisError> {
    if path.extension().is_none_or(|e| e != "json") {
        return Ok((load(path)?, None));
    }
    let io = |message: String| AnalysisError::Io {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| io(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| io(e.to_string()))?;
    let toml = v["problem_toml"].as_str().ok_or_else(|| {
        io("no \"problem_toml\" string (expected the output of slew identify --json)".into())
    })?;
    let band = Band::from_identify_json(&v).map_err(io)?;
    Ok((Problem::from_toml_str(toml)?, Some(band)))
}

fn recommend_cmd(a: &RecommendArgs) -> Result<String, AnalysisError> {
    let (problem, identified) = recommend_input(&a.problem)?;
    let model = problem.system.to_model()?;
    let list = if a.kinds.is_empty() {
        default_kinds(&model)
    } else {
        kinds(&a.kinds)?
    };
    let band = match (a.uncertainty, identified) {
        (Some(f), _) => Band {
            frequency: f,
            damping: a.damping_uncertainty.unwrap_or(f),
        },
        (None, Some(b)) => Band {
            damping: a.damping_uncertainty.unwrap_or(b.damping),
            ..b
        },
        (None, None) => Band {
            frequency: 0.1,
            damping: a.damping_uncertainty.unwrap_or(0.1),
        },
    };
    let r = crate::recommend::recommend(&problem, &list, band, a.max_residual, a.samples, a.seed)?;
    let mut text = String::new();
    if identified.is_some() && a.uncertainty.is_none() {
        text += &format!(
            "band from the identification's standard errors ({} of the least certain mode, at least {:.0} % / {:.0} %)\n",
            crate::recommend::SIGMAS,
            crate::recommend::MIN_FREQUENCY_BAND * 100.0,
            crate::recommend::MIN_DAMPING_BAND * 100.0
        );
    }
    text += &r.to_text();
    if let Some(out) = &a.out {
        // the recommended kind, time-optimal and every other kind within the tolerance (at
        // most six), against each mode's frequency ratio over twice the band
        let f = band.frequency.max(0.05);
        let grid = ratio_grid((1.0 - 2.0 * f).max(0.05), 1.0 + 2.0 * f, 81)?;
        let mut shown: Vec<&str> = r
            .candidates
            .iter()
            .filter(|c| c.within_tolerance || c.kind == "time-optimal")
            .map(|c| c.kind.as_str())
            .take(6)
            .collect();
        if shown.is_empty() {
            shown = r
                .candidates
                .iter()
                .map(|c| c.kind.as_str())
                .take(6)
                .collect();
        }
        let mut sets = Vec::new();
        for k in shown {
            let d = design(&problem, &k.parse()?)?;
            let cs = curves(&model, &d, problem.motion.dy, &grid)?
                .into_iter()
                .filter(|c| c.item.what == "pole")
                .collect();
            sets.push((k.to_string(), cs));
        }
        plot::plot_curves(
            out,
            &format!(
                "{}: residual vs mode frequency (tolerance {} %)",
                title(&a.problem),
                a.max_residual
            ),
            &sets,
        )?;
        text += &format!("plot: {}\n", out.display());
    }
    if a.json {
        return Ok(serde_json::to_string(&r).unwrap_or_default());
    }
    Ok(text)
}

fn plot_cmd(a: &PlotArgs) -> Result<String, AnalysisError> {
    let problem = load(&a.problem)?;
    let model = problem.system.to_model()?;
    let designed = kinds(&a.kinds)?
        .iter()
        .map(|k| design(&problem, k))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<_> = designed.iter().collect();
    plot::plot_commands(
        &a.out,
        &format!("{}: command and response", title(&a.problem)),
        &model,
        problem.motion.dy,
        &refs,
    )?;
    Ok(if a.json {
        json!({"written": a.out.display().to_string()}).to_string()
    } else {
        format!("wrote {}", a.out.display())
    })
}
