//! Analysis for slew: the analytic residual response of Tuttle's appendix A (eq. A.42/A.43),
//! insensitivity curves and widths (sec. 5.1), the comparison of command kinds (Fig. 4.16,
//! ch. 7), SVG plots, and one [`design`] entry point for every [`CommandKind`].
//!
//! ```no_run
//! use slew_design::{design, CommandKind};
//! let problem = slew_solver::Problem::from_toml_str(&std::fs::read_to_string("config/spring_mass.toml")?)?;
//! let zvd = design(&problem, &"zvd".parse::<CommandKind>()?)?;
//! println!("ZVD move: {:.3} s, {} switches", zvd.move_time, zvd.switches());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod atoms;
pub mod cli;
mod compare;
mod design;
mod designed;
mod error;
pub mod excite;
pub mod insensitivity;
mod kind;
pub mod plot;
pub mod recommend;
pub mod residual;

pub use compare::{compare, default_kinds, row, Comparison, RootRow, Row};
pub use design::{design, flexible_modes, shaper_for, solver_problem};
pub use designed::Designed;
pub use error::AnalysisError;
pub use insensitivity::{curves, Curve, Uncertain, Width};
pub use kind::{CommandKind, MultiMode};
