//! `slew identify RECORDING.mcap`.
//!
//! Exit codes: 0 success; 2 bad input (unreadable file, bad option, data that cannot be
//! fitted), one line on stderr or `{"error":{"kind","message"}}` on stdout with `--json`; 1
//! when the fit fails or `--out` cannot be written.

use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use slew_recording::analysis::{decode, AnalyzeOptions};
use slew_recording::read::Recording;
use slew_solver::{Limits, Move, Problem};

use crate::{identify, DataOptions, FitOptions, IdentifyError, ProblemBase};

/// `slew identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// The recording (setpoints and joint states: slew's own, or written by rosbag2/rosbags).
    pub file: PathBuf,
    /// The joint, by name (the joint states' `name`) or index (default: the one that moves most).
    #[arg(long)]
    pub joint: Option<String>,
    /// The number of modes (default: chosen by BIC, up to --max-modes).
    #[arg(long)]
    pub modes: Option<usize>,
    /// The most modes the order search tries.
    #[arg(long, default_value_t = 8)]
    pub max_modes: usize,
    /// START:END in seconds from the recording's start (the plant at rest at START).
    #[arg(long, value_parser = parse_window)]
    pub window: Option<(f64, f64)>,
    /// The band searched for modes, LOW:HIGH in Hz (default: 2/duration to a tenth of the sample rate).
    #[arg(long, value_parser = parse_window)]
    pub band: Option<(f64, f64)>,
    /// A problem file whose limits, move and design the problem written takes.
    #[arg(long, conflicts_with_all = ["u_max", "dy"])]
    pub template: Option<PathBuf>,
    /// Symmetric actuator limit of the problem written (with --dy).
    #[arg(long, requires = "dy")]
    pub u_max: Option<f64>,
    /// The move of the problem written (with --u-max).
    #[arg(long, requires = "u_max")]
    pub dy: Option<f64>,
    /// Write the identified problem file here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Setpoint topic (std_msgs/msg/Float64MultiArray).
    #[arg(long, default_value = "/gimbal/commands")]
    pub commands_topic: String,
    /// Measured positions (sensor_msgs/msg/JointState).
    #[arg(long, default_value = "/joint_states")]
    pub states_topic: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("{s:?}: expected A:B (two numbers)"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("{x:?} in {s:?}: expected a number"))
    };
    let (a, b) = (num(a)?, num(b)?);
    if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b) {
        return Err(format!("{s:?}: expected 0 <= A < B"));
    }
    Ok((a, b))
}

/// Why `slew identify` stopped, with its exit code.
enum Failure {
    Input(String),
    Fit(String),
    Write(String),
}

fn run_inner(a: &IdentifyArgs) -> Result<String, Failure> {
    let rec = Recording::read(&a.file).map_err(|e| Failure::Input(e.to_string()))?;
    let topics = AnalyzeOptions {
        commands_topic: a.commands_topic.clone(),
        states_topic: a.states_topic.clone(),
        ..Default::default()
    };
    let joint = match &a.joint {
        None => None,
        Some(j) => Some(match j.parse::<usize>() {
            Ok(i) => i,
            Err(_) => {
                let names = decode(&rec, &topics).joint_names;
                names.iter().position(|n| n == j).ok_or_else(|| {
                    Failure::Input(format!(
                        "joint {j:?}: the joint states name {names:?} (or give an index)"
                    ))
                })?
            }
        }),
    };
    if a.modes == Some(0) || a.max_modes == 0 {
        return Err(Failure::Input(
            "--modes and --max-modes: expected at least 1".into(),
        ));
    }
    let base = match (&a.template, a.u_max, a.dy) {
        (Some(t), _, _) => {
            let text = std::fs::read_to_string(t)
                .map_err(|e| Failure::Input(format!("{}: {e}", t.display())))?;
            ProblemBase::Template(Box::new(
                Problem::from_toml_str(&text)
                    .map_err(|e| Failure::Input(format!("{}: {e}", t.display())))?,
            ))
        }
        (None, Some(u), Some(dy)) => {
            if !(u.is_finite() && u > 0.0 && dy.is_finite() && dy != 0.0) {
                return Err(Failure::Input(format!(
                    "--u-max {u} --dy {dy}: expected a finite limit > 0 and a finite nonzero move"
                )));
            }
            ProblemBase::Given(Limits::amplitude(-u, u), Move { dy })
        }
        _ => ProblemBase::FromData,
    };
    let s = crate::from_recording(
        &rec,
        &DataOptions {
            topics,
            joint,
            window: a.window,
        },
    )
    .map_err(|e| Failure::Input(e.to_string()))?;
    let o = FitOptions {
        modes: a.modes,
        max_modes: a.max_modes,
        band_hz: a.band,
    };
    let id = identify(&s, &o, &base).map_err(|e| match e {
        IdentifyError::Data(m) => Failure::Input(m),
        IdentifyError::Fit(m) => Failure::Fit(m),
    })?;
    if let (Some(out), Some(text)) = (&a.out, &id.problem_toml) {
        std::fs::write(out, text).map_err(|e| Failure::Write(format!("{}: {e}", out.display())))?;
    }
    Ok(if a.json {
        serde_json::to_string_pretty(&id).map_err(|e| Failure::Write(e.to_string()))?
    } else {
        let mut t = format!("identify {}\n{}", a.file.display(), id.to_text());
        if let Some(out) = &a.out {
            t += &format!("problem file: {}\n", out.display());
        }
        t
    })
}

/// Run `slew identify`.
pub fn run(a: &IdentifyArgs) -> ExitCode {
    match run_inner(a) {
        Ok(out) => {
            let _ = writeln!(std::io::stdout(), "{}", out.trim_end());
            ExitCode::SUCCESS
        }
        Err(f) => {
            let (kind, code, m) = match f {
                Failure::Input(m) => ("input", 2, m),
                Failure::Fit(m) => ("fit", 1, m),
                Failure::Write(m) => ("write", 1, m),
            };
            if a.json {
                let _ = writeln!(
                    std::io::stdout(),
                    "{}",
                    serde_json::json!({"error": {"kind": kind, "message": m}})
                );
            } else {
                eprintln!("error: {}", m.replace('\n', " "));
            }
            ExitCode::from(code)
        }
    }
}
