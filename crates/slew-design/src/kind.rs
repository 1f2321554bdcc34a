//! The command kinds slew can design, parsed from strings such as `time-optimal`, `zvd`,
//! `ei:0.05`, `tail:12`, `sampled:0.002`: the one spelling of the CLI (`--kind`) and of the
//! bus service (`SolveCommand.method`). The legacy `time_optimal` is an alias of
//! `time-optimal`; [`CommandKind`]'s `Display` always prints the canonical name.

use crate::excite::Excitation;
use crate::AnalysisError;
use serde::Serialize;
use slew_shaping::{ShaperKind, DEFAULT_VTOL};
use std::fmt;
use std::str::FromStr;

/// How a shaper covers several modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MultiMode {
    /// all modes' constraints solved together (shortest; ZV/ZVD/ZVDD)
    Joint,
    /// single-mode shapers convolved
    Convolved,
}

/// A kind of command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum CommandKind {
    /// `slew_solver::solve` on the problem as given (its `[design]` included)
    TimeOptimal,
    /// robust time-optimal (5.1.1): one extra copy of each selected non-rigid pole (pair).
    /// `modes` is a bit set over the model's non-rigid poles in ascending natural frequency
    /// (`robust:1,2` = the two slowest); 0 means every one, unless the problem already lists
    /// `design.robust`, which is then used as given
    Robust {
        /// bit i set: pole (pair) i+1 in frequency order
        modes: u32,
    },
    /// tail-length limited (5.2, eq. 5.7): tail within 5 % of the limit `time` s after t_n
    TailLimited {
        /// settle time in seconds
        time: f64,
    },
    /// time-optimal for the poles only (no tail, `design.zeros = "ignore"`)
    NoTail,
    /// the positive staircase of thesis 5.3 (`design.staircase = true`)
    Staircase,
    /// an input shaper applied to the minimum-time rigid-body profile (or the step)
    Shaper {
        /// the shaper row
        shaper: ShaperKind,
        /// multi-mode construction
        multi: MultiMode,
    },
    /// the plain step (systems without rigid-body poles)
    Step,
    /// the single pulse / bang-bang rigid-body profile (systems with rigid-body poles)
    Pulse,
    /// the s-curve baseline; `duration` 0 means "two periods of the slowest mode"
    Smooth {
        /// minimum duration in seconds
        duration: f64,
    },
    /// the shortest zero-order-hold sample sequence reaching rest exactly
    Sampled {
        /// hold period in seconds
        period: f64,
    },
    /// an excitation for identification (chirp or PRBS inside the limits), not a move
    Excite {
        /// the signal and its parameters
        signal: Excitation,
    },
}

fn param(s: &str, default: f64, whole: &str) -> Result<f64, AnalysisError> {
    if s.is_empty() {
        return Ok(default);
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(AnalysisError::BadKind(whole.to_string())),
    }
}

impl FromStr for CommandKind {
    type Err = AnalysisError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        let (name, arg) = lower.split_once(':').unwrap_or((lower.as_str(), ""));
        let shaper = |shaper, multi| Ok(CommandKind::Shaper { shaper, multi });
        let vtol = || -> Result<f64, AnalysisError> {
            let v = param(arg, DEFAULT_VTOL, s)?;
            if v < 1.0 {
                Ok(v)
            } else {
                Err(AnalysisError::BadKind(s.to_string()))
            }
        };
        if !arg.is_empty()
            && !matches!(
                name,
                "robust"
                    | "tail"
                    | "tail-limited"
                    | "ei"
                    | "ei2"
                    | "ei3"
                    | "smooth"
                    | "sampled"
                    | "excite"
            )
        {
            return Err(AnalysisError::BadKind(s.to_string()));
        }
        match name {
            // `time_optimal` is the legacy spelling of the bus service's `method` (before the
            // service took every kind); accepted here, the one parser, and never printed.
            "time-optimal" | "time_optimal" => Ok(CommandKind::TimeOptimal),
            "robust" => {
                let mut modes = 0u32;
                for part in arg.split(',').filter(|p| !p.is_empty()) {
                    match part.trim().parse::<u32>() {
                        Ok(i) if (1..=32).contains(&i) => modes |= 1 << (i - 1),
                        _ => return Err(AnalysisError::BadKind(s.to_string())),
                    }
                }
                Ok(CommandKind::Robust { modes })
            }
            "tail" | "tail-limited" => Ok(CommandKind::TailLimited {
                time: param(arg, 6.0, s)?,
            }),
            "no-tail" => Ok(CommandKind::NoTail),
            "staircase" => Ok(CommandKind::Staircase),
            "zv" => shaper(ShaperKind::Zv, MultiMode::Joint),
            "zvd" => shaper(ShaperKind::Zvd, MultiMode::Joint),
            "zvdd" => shaper(ShaperKind::Zvdd, MultiMode::Joint),
            "zv-conv" => shaper(ShaperKind::Zv, MultiMode::Convolved),
            "zvd-conv" => shaper(ShaperKind::Zvd, MultiMode::Convolved),
            "zvdd-conv" => shaper(ShaperKind::Zvdd, MultiMode::Convolved),
            "ei" => shaper(ShaperKind::Ei { vtol: vtol()? }, MultiMode::Convolved),
            "ei2" => shaper(ShaperKind::Ei2 { vtol: vtol()? }, MultiMode::Convolved),
            "ei3" => shaper(ShaperKind::Ei3 { vtol: vtol()? }, MultiMode::Convolved),
            "um-zv" => shaper(ShaperKind::UmZv, MultiMode::Convolved),
            "um-zvd" => shaper(ShaperKind::UmZvd, MultiMode::Convolved),
            "step" => Ok(CommandKind::Step),
            "pulse" => Ok(CommandKind::Pulse),
            "smooth" => Ok(CommandKind::Smooth {
                duration: if arg.is_empty() {
                    0.0
                } else {
                    param(arg, 0.0, s)?
                },
            }),
            "sampled" => Ok(CommandKind::Sampled {
                period: param(arg, 0.002, s)?,
            }),
            "excite" => Ok(CommandKind::Excite {
                signal: Excitation::parse(arg, s)?,
            }),
            _ => Err(AnalysisError::BadKind(s.to_string())),
        }
    }
}

impl fmt::Display for CommandKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CommandKind::TimeOptimal => write!(f, "time-optimal"),
            CommandKind::Robust { modes: 0 } => write!(f, "robust"),
            CommandKind::Robust { modes } => {
                let list: Vec<String> = (0..32)
                    .filter(|i| modes & (1 << i) != 0)
                    .map(|i| (i + 1).to_string())
                    .collect();
                write!(f, "robust:{}", list.join(","))
            }
            CommandKind::TailLimited { time } => write!(f, "tail:{time}"),
            CommandKind::NoTail => write!(f, "no-tail"),
            CommandKind::Staircase => write!(f, "staircase"),
            CommandKind::Shaper { shaper, multi } => {
                let conv = matches!(
                    (shaper, multi),
                    (
                        ShaperKind::Zv | ShaperKind::Zvd | ShaperKind::Zvdd,
                        MultiMode::Convolved
                    )
                );
                write!(f, "{}{}", shaper.name(), if conv { "-conv" } else { "" })?;
                match shaper {
                    ShaperKind::Ei { vtol }
                    | ShaperKind::Ei2 { vtol }
                    | ShaperKind::Ei3 { vtol }
                        if *vtol != DEFAULT_VTOL =>
                    {
                        write!(f, ":{vtol}")
                    }
                    _ => Ok(()),
                }
            }
            CommandKind::Step => write!(f, "step"),
            CommandKind::Pulse => write!(f, "pulse"),
            CommandKind::Smooth { duration } if *duration > 0.0 => write!(f, "smooth:{duration}"),
            CommandKind::Smooth { .. } => write!(f, "smooth"),
            CommandKind::Sampled { period } => write!(f, "sampled:{period}"),
            CommandKind::Excite { signal } => write!(f, "excite:{signal}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_round_trip() {
        for s in [
            "time-optimal",
            "robust",
            "robust:1,2",
            "tail:12",
            "no-tail",
            "staircase",
            "zv",
            "zvd",
            "zvdd",
            "zvd-conv",
            "ei",
            "ei:0.1",
            "ei2",
            "ei3",
            "um-zv",
            "um-zvd",
            "step",
            "pulse",
            "smooth",
            "smooth:3",
            "sampled:0.002",
            "excite:chirp:0.5:12:20:0.5",
            "excite:prbs:0.02:7:0.5",
        ] {
            let k: CommandKind = s.parse().unwrap();
            assert_eq!(k.to_string(), s);
        }
        assert_eq!(
            "time_optimal".parse::<CommandKind>().unwrap().to_string(),
            "time-optimal"
        );
        assert_eq!(
            "excite:chirp".parse::<CommandKind>().unwrap().to_string(),
            "excite:chirp:0:0:8:0.5"
        );
        for bad in ["zx", "ei:2", "zv:1", "sampled:-1", "excite", "excite:sine"] {
            assert!(
                matches!(bad.parse::<CommandKind>(), Err(AnalysisError::BadKind(_))),
                "{bad}"
            );
        }
    }
}
