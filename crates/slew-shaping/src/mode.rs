//! A flexible (underdamped) mode as the shapers see it.

use crate::ShapingError;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A lightly damped mode: natural frequency `hz` (Hz) and damping ratio `zeta`.
///
/// Its pole is `p = -zeta*w + i*w*sqrt(1 - zeta^2)` with `w = 2*pi*hz`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// natural frequency in Hz
    pub hz: f64,
    /// damping ratio, in [0, 1)
    pub zeta: f64,
}

impl Mode {
    /// Checked constructor.
    pub fn new(hz: f64, zeta: f64) -> Result<Mode, ShapingError> {
        let m = Mode { hz, zeta };
        m.validate()?;
        Ok(m)
    }

    /// Rejects non-positive frequencies and damping outside [0, 1).
    pub fn validate(&self) -> Result<(), ShapingError> {
        if !(self.hz.is_finite() && self.hz > 0.0) {
            return Err(ShapingError::BadFrequency(self.hz));
        }
        if !(self.zeta.is_finite() && (0.0..1.0).contains(&self.zeta)) {
            return Err(ShapingError::BadDamping(self.zeta));
        }
        Ok(())
    }

    /// Natural frequency in rad/s.
    pub fn omega(&self) -> f64 {
        2.0 * PI * self.hz
    }

    /// Damped period `T_d = 2*pi / (w*sqrt(1 - zeta^2))` in seconds.
    pub fn damped_period(&self) -> f64 {
        2.0 * PI / (self.omega() * (1.0 - self.zeta * self.zeta).sqrt())
    }

    /// Half-cycle decay `K = exp(-zeta*pi/sqrt(1 - zeta^2))` (Singer & Seering 1990).
    pub fn k(&self) -> f64 {
        (-self.zeta * PI / (1.0 - self.zeta * self.zeta).sqrt()).exp()
    }

    /// The upper pole `p = -zeta*w + i*w*sqrt(1-zeta^2)`.
    pub fn pole(&self) -> Complex64 {
        let w = self.omega();
        Complex64::new(-self.zeta * w, w * (1.0 - self.zeta * self.zeta).sqrt())
    }

    /// The same mode with its natural frequency multiplied by `ratio` (damping kept).
    pub fn scaled(&self, ratio: f64) -> Mode {
        Mode {
            hz: self.hz * ratio,
            zeta: self.zeta,
        }
    }
}
