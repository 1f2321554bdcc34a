//! Linear SISO models for slew.
//!
//! A [`SystemSpec`] (the `[system]` table of a problem file) becomes a [`Model`]
//! (poles, zeros with multiplicity, gain), which realizes as a well-scaled
//! [`StateSpace`] with an exact zero-order-hold discretisation [`Zoh`].
//!
//! ```
//! use slew_model::{SystemSpec, Mode};
//! let spec = SystemSpec { modes: Some(vec![Mode { hz: 1.55, zeta: 0.04 }]), ..Default::default() };
//! let model = spec.to_model().unwrap();
//! let plant = model.realize().zoh(0.002);
//! let mut x = nalgebra::DVector::zeros(2);
//! plant.step(&mut x, 1.0);
//! ```

mod error;
pub mod linalg;
mod model;
pub mod poly;
mod realize;
mod spec;
mod state_space;

pub use error::ModelError;
pub use model::{Model, Root};
pub use num_complex::Complex64;
pub use spec::{Mode, SystemSpec};
pub use state_space::{StateSpace, Zoh};
