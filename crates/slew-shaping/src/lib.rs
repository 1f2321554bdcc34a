//! Input shaping for slew: the shaper table, multi-mode shapers, shaped and smooth moves,
//! causal shaping filters, and sampled rest-to-rest commands.
//!
//! ```
//! use slew_shaping::{underdamped, Mode, ShaperKind, MoveSpec, shaped_move};
//! let mode = underdamped(Mode::new(1.55, 0.04))?;
//! let zvd = ShaperKind::Zvd.design(mode)?;
//! assert!(zvd.residual_vibration(mode) < 1e-12);
//! let spec = MoveSpec { rigid_body_poles: 0, dc_gain: 1.0, u_min: -2.0, u_max: 2.0, dy: 1.0 };
//! let cmd = shaped_move(&spec, &zvd)?;
//! assert!((cmd.final_value() - 1.0).abs() < 1e-12);
//! # Ok::<(), slew_shaping::ShapingError>(())
//! ```
//!
//! References: N. C. Singer & W. P. Seering, "Preshaping command inputs to reduce system
//! vibration", ASME JDSMC 1990; W. Singhose, W. Seering & N. Singer, "Residual vibration
//! reduction using vector diagrams to generate shaped inputs", ASME J. Mech. Design 1994;
//! W. Singhose, L. Porter, T. Tuttle & N. Singer, "Vibration reduction using multi-hump input
//! shapers", ASME JDSMC 1997; W. Singhose, W. Seering & N. Singer, "Time-optimal negative input
//! shapers", ASME JDSMC 1997; T. Tuttle, thesis, sec. 2.4 and 5.

mod error;
mod filter;
mod joint;
mod mode;
mod moves;
mod newton;
mod sampled;
mod sequence;
mod shaper;

pub use error::ShapingError;
pub use filter::{DelayMode, ShaperFilter};
pub use joint::joint;
pub use mode::underdamped;
pub use moves::{rigid_body_profile, shaped_move, smooth_move, MoveSpec};
pub use sampled::{rest_state, shortest_sampled, SampledCommand, SampledPlant};
pub use sequence::Shaper;
pub use shaper::{convolved, ShaperKind, DEFAULT_VTOL};
/// The command, impulse and mode types the shapers use (slew's one of each).
pub use slew_command::{Command, Impulse, PolyPiece, Step};
pub use slew_model::Mode;
